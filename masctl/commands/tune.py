"""``masctl tune FILE --out DIR``: optax gain tuning on the relaxed model, hard re-simulation."""

from __future__ import annotations

import argparse


def register(sub) -> None:
    parser = sub.add_parser(
        "tune",
        help="tune gains by gradient descent on the relaxed (smooth-trigger) model",
        description="Tune the parameters listed in a TOML file (see sweeps/paper.tune.toml) with "
        "an optax optimiser on J = mae + lambda * triggers / N_steps of the relaxed "
        "model, then re-simulate start and result with the hard trigger on "
        "held-out seeds. Writes DIR/tuned.json, DIR/history.csv, DIR/tuning.png.",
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
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from masctl import tune

    spec = tune.load_spec(
        args.file, horizon=args.horizon, eval_horizon=args.eval_horizon, steps=args.steps
    )
    doc = tune.tune(spec, args.out, front_dir=args.front, progress=not args.quiet)
    print_summary(spec, doc, args.out)
    return 0


def _fmt(summary: dict, agent: int) -> str:
    mae, trig = summary["mae"], summary["triggers"]
    m, s = mae["mean"][agent], mae["std"][agent]
    t, ts = trig["mean"][agent], trig["std"][agent]
    if m is None or t is None:
        return "diverged"
    return f"MAE {m:.6f} ± {s:.1e}, updates {t:8.1f} ± {ts:.1f}"


def print_summary(spec, doc: dict, out) -> None:
    grad = doc["gradient"]
    mem = grad.get("temp_bytes")
    mem_text = f", compiled temporaries {mem / 2**20:.1f} MiB" if mem is not None else ""
    print(
        f"gradient: {grad['seconds_per_eval']:.2f} s per evaluation (batch {grad['batch']}, "
        f"horizon {grad['horizon']:g} s, window {grad['window']}){mem_text}, peak RSS "
        f"{grad['peak_rss_bytes'] / 2**20:.0f} MiB; compile {grad['compile_seconds']:.1f} s"
    )
    ev = doc["evaluation"]
    print(f"hard re-simulation, {len(ev['seeds'])} held-out seeds, {ev['horizon']:g} s:")
    entries = doc["tuned"] if isinstance(doc["tuned"], list) else [doc["tuned"]]
    for agent in spec.agents:
        print(f"  agent {agent + 1} start            : {_fmt(doc['start']['metrics'], agent)}")
        for entry in entries:
            flag = "  dominates start" if entry["dominates_start"] else ""
            print(
                f"  agent {agent + 1} lambda={entry['lambda']:<9g}: "
                f"{_fmt(entry['metrics'], agent)}{flag}"
            )
    hv = doc["hypervolume"]
    extra = f", sweep front {hv['front']:.4g}" if "front" in hv else ""
    print(f"hypervolume beyond the start point: tuned {hv['tuned']:.4g}{extra}")
    if doc.get("front_message"):
        print(doc["front_message"])
    if doc.get("stopped"):
        print(f"stopped early: {doc['stopped']}")
    print(f"wrote {out}/tuned.json, {out}/history.csv, {out}/tuning.png")
