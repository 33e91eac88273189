"""``masctl tune FILE --out DIR``: optax gain tuning on the relaxed model, hard re-simulation."""

from __future__ import annotations

import argparse
import sys

from masctl.cli.common import (
    add_dask_argument,
    add_figure_arguments,
    add_override_arguments,
    dask_target,
    overrides_from_args,
    target_gains,
)


def register(sub) -> None:
    parser = sub.add_parser(
        "tune",
        help="tune gains and thresholds with optax on a smoothed-gradient (or relaxed) objective",
        description="Tune the parameters listed in a TOML file (see sweeps/paper.tune.toml) with "
        "an optax optimiser on J = mae + lambda * triggers / N_steps, averaged over the "
        "tuning seeds: by default on the gradient of the Gaussian-smoothed hard model "
        "(antithetic pairs of batched runs), or of the relaxed (smooth-trigger) model. "
        "Each lambda's result is the iterate with the lowest hard J on the tuning seeds; "
        "start and results are re-simulated with the hard trigger on held-out seeds. "
        "Writes DIR/tuned.json, DIR/history.csv, DIR/tuning.png; DIR/checkpoint.npz after "
        "every step, so that --resume continues a killed tune to the same result.",
    )
    parser.add_argument("file", metavar="FILE", help="tuning file (TOML)")
    parser.add_argument("--out", metavar="DIR", required=True, help="output directory")
    parser.add_argument(
        "--horizon",
        type=float,
        default=None,
        metavar="T",
        help="tuning horizon in seconds (default: the file's, 30 s for paper.tune.toml)",
    )
    parser.add_argument(
        "--eval-horizon",
        type=float,
        default=None,
        metavar="T",
        help="horizon of the hard re-simulation (default: the file's "
        "[evaluate] horizon, else the tuning horizon)",
    )
    parser.add_argument(
        "--steps", type=int, default=None, help="optimiser steps (default: the file's)"
    )
    parser.add_argument(
        "--front",
        metavar="DIR",
        default=None,
        help="sweep directory whose front.csv is drawn under the tuning path",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the tune checkpointed in DIR (refused for other settings)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace the outputs of a non-empty DIR (refused without it)"
        ", and run a scenario whose target gains |kappa_i| lie outside the band "
        "(docs/scenarios.md)",
    )
    add_figure_arguments(parser)
    add_dask_argument(parser, "the hard-trigger batches")
    add_override_arguments(parser, horizon=False)
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from masctl.experiments import tune

    dask = dask_target(args.dask)
    spec = tune.load_spec(
        args.file,
        overrides_from_args(args, horizon=False),
        horizon=args.horizon,
        eval_horizon=args.eval_horizon,
        steps=args.steps,
    )
    kappa = target_gains(spec.scenario, args.force)
    print(f"{args.file}: scenario {spec.scenario.name}, {kappa}")
    try:
        doc = tune.tune(
            spec,
            args.out,
            front_dir=args.front,
            progress=not args.quiet,
            resume=args.resume,
            force=args.force,
            dask=dask,
        )
    except KeyboardInterrupt:
        print(
            f"\nmasctl tune: interrupted; the finished steps are in {args.out}/checkpoint.npz: "
            f"continue with the same command and --resume",
            file=sys.stderr,
        )
        return 130
    assert doc is not None  # only a max_steps hook stops before the end
    print_summary(spec, doc, args.out, _figure_name(args))
    if doc.get("figure_error"):
        print(
            f"masctl tune: could not draw {args.out}/{_figure_name(args)} "
            f"({doc['figure_error']}); "
            f"tuned.json and history.csv are written",
            file=sys.stderr,
        )
        return 1
    return 0


def _fmt(summary: dict, agent: int) -> str:
    mae, trig = summary["mae"], summary["triggers"]
    m, s = mae["mean"][agent], mae["std"][agent]
    t, ts = trig["mean"][agent], trig["std"][agent]
    if m is None or t is None:
        return "diverged"
    return f"MAE {m:.6f} ± {s:.1e}, triggers {t:8.1f} ± {ts:.1f}"


def agent_versus(start: dict, tuned: dict, agent: int) -> str:
    """What holds for one agent: its tuned mean MAE and updates against its own start."""
    m0, t0 = start["mae"]["mean"][agent], start["triggers"]["mean"][agent]
    m, t = tuned["mae"]["mean"][agent], tuned["triggers"]["mean"][agent]
    if m is None or t is None:
        return "diverged"
    if m0 is None or t0 is None:
        return "the start diverged"
    if m < m0 and t < t0:
        return "better in both"
    if m < m0:
        return "lower MAE only"
    if t < t0:
        return "fewer updates only"
    return "better in neither"


def set_verdict(spec, start: dict, entries: list[dict]) -> str:
    """The verdict of the whole agent set, once: ``dominates_start`` compares the means over
    the set, so individual agents may still be worse; with several agents, the count of those
    better in both says how many are not."""
    agents = list(spec.agents)
    several = len(agents) > 1
    named = ", ".join(str(a + 1) for a in agents) if len(agents) <= 12 else f"{len(agents)}"
    who = f"agents {named}; means over them" if several else f"agent {named}"

    def at(entry: dict) -> str:
        text = f"λ = {entry['lambda']:g}"
        if several:
            better = sum(
                agent_versus(start, entry["metrics"], a) == "better in both" for a in agents
            )
            text += f" ({better} of {len(agents)} agents better in both)"
        return text

    yes = [at(e) for e in entries if e["dominates_start"]]
    no = [at(e) for e in entries if not e["dominates_start"]]
    parts = ([f"dominates the start at {', '.join(yes)}"] if yes else []) + (
        [f"does not at {', '.join(no)}"] if no else []
    )
    return f"  the objective's set ({who}): " + "; ".join(parts)


def print_summary(spec, doc: dict, out, figure_name: str = "tuning.png") -> None:
    grad = doc["gradient"]
    rss = f"peak RSS {grad['peak_rss_bytes'] / 2**20:.0f} MiB"
    per = grad["seconds_per_eval"]
    per_text = "no step run in this call" if per is None else f"{per:.2f} s per step"
    count = doc["tuning"].get("networks")
    nets = f" on each of {count} networks" if count else ""
    if grad["estimator"] == "smoothed":
        print(
            f"gradient: smoothed hard model ({grad['pairs']} antithetic pairs, sigma "
            f"{grad['sigma']:g}): {per_text} (batch {grad['batch']} runs{nets}, horizon "
            f"{grad['horizon']:g} s), {rss}"
        )
    else:
        mem = grad.get("temp_bytes")
        mem_text = f", compiled temporaries {mem / 2**20:.1f} MiB" if mem is not None else ""
        print(
            f"gradient: relaxed model: {per_text} (batch {grad['batch']}, horizon "
            f"{grad['horizon']:g} s, window {grad['window']}){mem_text}, {rss}; compile "
            f"{grad['compile_seconds']:.1f} s"
        )
    ev = doc["evaluation"]
    nets = ""
    if "networks" in ev:
        kind = "held-out" if ev.get("held_out_networks") else "training"
        nets = f" on {ev['networks']} {kind} networks"
    print(f"hard re-simulation, {len(ev['seeds'])} held-out seeds{nets}, {ev['horizon']:g} s:")
    entries = doc["tuned"] if isinstance(doc["tuned"], list) else [doc["tuned"]]
    start = doc["start"]["metrics"]
    for agent in spec.agents:
        print(f"  agent {agent + 1} start            : {_fmt(start, agent)}")
        for entry in entries:
            versus = agent_versus(start, entry["metrics"], agent)
            print(
                f"  agent {agent + 1} λ = {entry['lambda']:<9g}: "
                f"{_fmt(entry['metrics'], agent)}  (step {entry['selection']['step']}; "
                f"against its start: {versus})"
            )
    print(set_verdict(spec, start, entries))
    hv = doc["hypervolume"]
    extra = f", sweep front {hv['front']:.4g}" if "front" in hv else ""
    print(f"hypervolume beyond the start point: tuned {hv['tuned']:.4g}{extra}")
    if doc.get("front_message"):
        print(doc["front_message"])
    if doc.get("stopped"):
        print(f"stopped early: {doc['stopped']}")
    figure = "" if doc.get("figure_error") else f", {out}/{figure_name}"
    print(f"wrote {out}/tuned.json, {out}/history.csv{figure}")


def _figure_name(args: argparse.Namespace) -> str:
    return f"tuning.{getattr(args, 'format', None) or 'png'}"
