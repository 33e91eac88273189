"""``masctl pareto``: the communication–accuracy front of a sweep's results directory."""

from __future__ import annotations

import argparse
import sys

from masctl.cli.common import add_figure_arguments


def _agent(text: str):
    if text == "all":
        return "all"
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give an agent number (from 1) or 'all'"
        ) from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: agents are numbered from 1")
    return value


def register(sub) -> None:
    parser = sub.add_parser(
        "pareto",
        help="Pareto front (triggers vs MAE) of a sweep's results",
        description="Aggregate the seeds of every point of DIR/results.csv (mean, or worst "
        "case), drop diverged runs, and find the points that no other point beats "
        "on both triggers (control updates) and MAE. Writes DIR/front.csv and a figure (or, "
        "with --out, both there), prints the front and its hypervolume.",
    )
    parser.add_argument("dir", metavar="DIR", help="results directory of masctl sweep")
    parser.add_argument(
        "--agent",
        type=_agent,
        default=1,
        metavar="N|all",
        help="agent (from 1; default 1), or 'all': triggers summed over the agents, MAE averaged",
    )
    parser.add_argument(
        "--x",
        choices=("triggers",),
        default="triggers",
        help="communication axis (default: triggers = control updates)",
    )
    parser.add_argument(
        "--y", choices=("mae", "mae_true"), default="mae", help="accuracy axis (default mae)"
    )
    parser.add_argument(
        "--worst-case",
        action="store_true",
        help="worst case over seeds instead of the mean (a point with any "
        "diverged seed is dropped)",
    )
    parser.add_argument(
        "--ref",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        default=None,
        help="hypervolume reference point (default: 1.1 x the largest x and y "
        "of the points); use the same one to compare sweeps",
    )
    parser.add_argument(
        "--out",
        metavar="FILE",
        default=None,
        help="figure path, .png, .pdf or .svg, or .html for an interactive page (default "
        "DIR/front.png, or front.FORMAT with --format); the front table is written beside it "
        "(FILE with .csv; default DIR/front.csv), so DIR is only read; an existing table or "
        "figure is replaced only if masctl pareto wrote it",
    )
    parser.add_argument(
        "--by",
        metavar="COLUMN",
        default=None,
        help="one front per value of a swept column, e.g. --by trigger: one front per "
        "mechanism (FT, RT, ST, periodic, dynamic, continuous), each hypervolume against one "
        "common reference point",
    )
    parser.add_argument(
        "--color-by",
        metavar="COLUMN",
        default=None,
        help="colour every point of the figure by a swept column, e.g. --color-by H",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an existing front table or figure that masctl pareto did not write",
    )
    parser.add_argument("--no-plot", action="store_true", help="skip the figure")
    add_figure_arguments(parser)
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from pathlib import Path

    from masctl.analysis.fronts import format_front, run_pareto
    from masctl.files.store import names

    folder = Path(args.dir)
    table = folder / names.RESULTS
    if not (table.exists() or table.is_symlink()):  # anything in its place: run_pareto refuses it
        if (folder / names.PARTS / names.record_name("search")).exists():
            hint = (
                f"an unfinished search: continue it with masctl search "
                f"{folder / names.RUN_FILE} --out {folder} --resume"
            )
        else:
            hint = f"run masctl sweep, or masctl sweep --merge {folder}"
        print(f"masctl pareto: error: {folder}: no {names.RESULTS} ({hint})", file=sys.stderr)
        return 2
    if args.out and args.format and not args.no_plot:
        suffix = Path(args.out).suffix.lower().lstrip(".")
        if suffix != args.format:
            print(
                f"masctl pareto: error: --out {args.out} and --format {args.format}: choose one "
                f"(the extension names the format)",
                file=sys.stderr,
            )
            return 2
    try:
        report = run_pareto(
            args.dir,
            agent=args.agent,
            x=args.x,
            y=args.y,
            worst_case=args.worst_case,
            out=args.out,
            ref=args.ref,
            plot=not args.no_plot,
            by=args.by,
            color_by=args.color_by,
            force=args.force,
        )
    except ValueError as err:  # SweepError included; also malformed numbers in results.csv
        print(f"masctl pareto: error: {err}", file=sys.stderr)
        return 2
    for note in report.notes:
        print(note)
    if report.points.labels:
        print(
            "paper settings in this sweep: "
            + ", ".join(f"{mech} = point {pid}" for mech, pid in report.points.labels.items())
        )
    print(format_front(report, args.x, args.y))
    print(f"front: {report.front_csv}")
    if report.figure:
        print(f"figure: {report.figure}")
    return 0
