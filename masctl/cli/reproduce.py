"""``masctl reproduce``: the paper's Table 2 and Figures 1, 3-18, beside the paper's numbers."""

from __future__ import annotations

import argparse
import math

from masctl.cli.common import add_figure_arguments


def register(sub) -> None:
    parser = sub.add_parser(
        "reproduce",
        help="re-create the paper's Table 2 and figures into a folder",
        description="Simulate the paper scenario under FT, RT and ST and ST without the "
        "observer, over K noise seeds each (30 s horizon), and write Table 2 "
        "(CSV and Markdown, beside the paper's reported values) and the paper's "
        "Figures 1 and 3-18 (PNG) into DIR.",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="output folder (new, empty, or an earlier reproduce folder)",
    )
    parser.add_argument("--force", action="store_true", help="write into any non-empty folder")
    parser.add_argument(
        "--seeds", type=int, default=8, metavar="K", help="noise seeds per design (default 8)"
    )
    parser.add_argument("--x64", action="store_true", help="simulate in float64")
    # --quiet's old name here (deprecated, hidden): scripts that pass it keep working
    parser.add_argument("--no-progress", dest="quiet", action="store_true", help=argparse.SUPPRESS)
    # Advanced: a shorter horizon (tests, smoke runs); the paper's events need the full 30 s.
    parser.add_argument("--horizon", type=float, default=None, help=argparse.SUPPRESS)
    add_figure_arguments(parser)
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from masctl.engine.runner import check_batch
    from masctl.experiments.reproduce import TRAJECTORY_SIGNALS, reproduce
    from masctl.files.outputs import claim_folder
    from masctl.model.paper import DESIGNS
    from masctl.model.scenario import paper_scenario
    from masctl.params import ParameterError

    if args.seeds < 1:
        raise ParameterError(f"--seeds {args.seeds}: allowed values are integers >= 1")
    if args.horizon is not None and not (math.isfinite(args.horizon) and args.horizon > 0):
        raise ParameterError(f"--horizon {args.horizon}: allowed values are numbers > 0")
    horizon = {} if args.horizon is None else {"horizon": args.horizon}
    scenario = paper_scenario(**horizon)  # both batches checked before the first one runs
    check_batch(scenario, args.seeds, x64=args.x64)
    check_batch(scenario, len(DESIGNS), x64=args.x64, record=TRAJECTORY_SIGNALS)
    claim_folder(args.out, "masctl reproduce", args.force)
    summary = reproduce(
        args.out,
        seeds=args.seeds,
        horizon=args.horizon,
        progress=not args.quiet,
        x64=args.x64,
    )
    print(summary["out_dir"].joinpath("table2.md").read_text())
    print(
        f"wrote {len(summary['files'])} files to {summary['out_dir']} in {summary['wall_s']:.1f} s"
    )
    return 0
