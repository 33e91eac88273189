"""``masctl search``: multi-objective search over a search file's box (docs/search.md)."""

from __future__ import annotations

import argparse
import sys

from masctl.cli.common import (
    add_devices_argument,
    add_figure_arguments,
    add_override_arguments,
    overrides_from_args,
    target_gains,
)


def register(sub) -> None:
    parser = sub.add_parser(
        "search",
        help="multi-objective search of the triggers-vs-MAE front over a box of parameters",
        description="Spend a budget of hard-trigger runs in generations of BATCH runs, each one "
        "batched simulator call, proposing each generation from every result so far. Writes "
        "DIR/results.csv (every run, as a sweep's plus a generation column), DIR/search.csv "
        "(hypervolume per generation), DIR/manifest.json and DIR/search.png; masctl pareto DIR "
        "reads it like a sweep. Finished generations are saved as they complete; --resume "
        "continues a killed search, or a finished one with a larger --budget.",
    )
    parser.add_argument("file", help="search file (TOML), e.g. sweeps/gains_box.search.toml")
    parser.add_argument("--out", metavar="DIR", help="results directory")
    parser.add_argument(
        "--budget",
        type=int,
        default=None,
        metavar="RUNS",
        help="runs to spend in all, all seeds counted (default: [search] budget); a multiple "
        "of the batch",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue the search in DIR from its last generation"
    )
    parser.add_argument(
        "--check", action="store_true", help="validate the search file, print its size and exit"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into a non-empty DIR that holds no search (refused without it)"
        ", and run a scenario whose target gains |kappa_i| lie outside the band "
        "(docs/scenarios.md)",
    )
    add_devices_argument(parser)
    add_override_arguments(parser)
    parser.add_argument("--no-plot", action="store_true", help="skip DIR/search.png")
    add_figure_arguments(parser)
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Errors are SearchError (a ValueError), reported by masctl.cli.main with exit status 2."""
    from masctl.experiments.search import SearchError, load_search, run_search
    from masctl.experiments.search.execute import check_search, with_budget
    from masctl.experiments.search.report import format_bounds, format_summary

    file_spec = load_search(args.file, overrides_from_args(args))  # validated before any work
    spec = with_budget(file_spec, args.out, args.budget, args.resume)
    axes = ", ".join(a.key for a in spec.axes)
    kappa = target_gains(spec.sweep.scenario, args.force)
    print(
        f"{spec.source}: method {spec.method}, {spec.generations} generations x {spec.batch} "
        f"runs ({spec.points_per_generation} points x {spec.sweep.seeds} seeds) = {spec.budget} "
        f"runs over {len(spec.axes)} axes ({axes}), T = {spec.sweep.scenario.horizon:g} s, "
        f"{kappa}"
    )
    check_search(spec, args.x64, args.devices)
    if args.check:
        return 0
    if not args.out:
        raise SearchError("--out DIR is required")
    out = run_search(
        file_spec,
        args.out,
        budget=args.budget,
        resume=args.resume,
        devices=args.devices,
        x64=args.x64,
        progress=not args.quiet,
        plot=not args.no_plot,
        force=args.force,
    )
    if out.note:
        print(out.note)
    print(format_summary(out.summary))
    print(
        f"{out.generations_run} generations run ({out.runs_run} runs in {out.seconds:.1f} s), "
        f"{out.generations_done} of {out.generations_total} done"
    )
    if out.results is not None and out.reference is not None:
        rx, ry = out.reference
        bounds = format_bounds(out.front_at_bounds, spec) if out.front_at_bounds else ""
        if bounds:
            print(bounds)
        print(f"results: {out.results}\nsummary: {out.out_dir / 'search.csv'}")
        print(f"front: masctl pareto {out.out_dir} --agent {spec.agent} --ref {rx!r} {ry!r}")
    if out.figure_error:
        print(
            f"masctl search: could not draw {out.out_dir / 'search.png'} ({out.figure_error}); "
            f"results.csv, search.csv and manifest.json are written",
            file=sys.stderr,
        )
        return 1
    return 0
