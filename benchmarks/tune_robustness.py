"""Does `masctl tune` hold under another code generation? The shipped tune, per setting, judged on
held-out seeds it never saw (docs/tuning.md, "What makes the result robust").

Each setting runs ``masctl tune FILE`` in a fresh child process with its own XLA settings, then
re-simulates the start and each lambda's result with the hard trigger on ``--seeds`` in another
child with the same settings. The settings change the generated code and so the rounding of
every run, as another CPU does:

* ``default``: the command line's XLA flags (`masctl.base.cpu`);
* ``vector256``: ``XLA_FLAGS=--xla_cpu_prefer_vector_width=256`` set first (kept by
  `masctl.configure_cpu`; on a CPU without AVX-512 it is also what ``default`` generates);
* ``xla-default``: ``MASCTL_NO_XLA_FLAGS=1``, XLA's own code generation;
* ``x64``: float64 (``[gradient] x64 = true``)::

    python benchmarks/tune_robustness.py                      # all four, about 30 min on 2 cores
    python benchmarks/tune_robustness.py --settings default,x64
    python benchmarks/tune_robustness.py --quick              # smoke test (3 s, 2 steps)
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

SETTINGS = {
    "default": {},
    "vector256": {"XLA_FLAGS": "--xla_cpu_prefer_vector_width=256"},
    "xla-default": {"MASCTL_NO_XLA_FLAGS": "1"},
    "x64": {},
}


def evaluate_worker(tune_file: str, out_dir: str, seeds: list[int], horizon: float | None) -> dict:
    """Hard re-simulation of DIR/tuned.json's start and results on ``seeds`` (agent set), at
    the file's evaluation horizon or ``horizon``."""
    import dataclasses

    import masctl
    from masctl.experiments import tune

    masctl.configure_cpu()
    doc = json.loads((Path(out_dir) / "tuned.json").read_text())
    spec = tune.load_spec(tune_file, eval_horizon=horizon)
    spec = dataclasses.replace(spec, eval_seeds=tuple(seeds))
    entries = doc["tuned"] if isinstance(doc["tuned"], list) else [doc["tuned"]]
    summaries = tune.evaluate(
        spec, [doc["start"]["parameters"]] + [e["parameters"] for e in entries]
    )
    points = [tune.point_of(spec, s) for s in summaries]
    return {
        "start": points[0],
        "results": [
            {"lambda": e["lambda"], "point": p, "step": e["selection"]["step"]}
            for e, p in zip(entries, points[1:])
        ],
    }


def run_setting(name: str, args, work: Path) -> dict:
    env = {**os.environ, **SETTINGS[name]}
    tune_file = args.file
    if name == "x64":
        text = Path(args.file).read_text()
        text, count = re.subn(r"(?m)^x64\s*=\s*false", "x64 = true", text)
        if not count:
            text = text.replace("[gradient]", "[gradient]\nx64 = true", 1)
        tune_file = str(work / f"{name}.tune.toml")
        Path(tune_file).write_text(text)
    out = work / name
    quick = ["--horizon", "3", "--steps", "2", "--eval-horizon", "3"] if args.quick else []
    cmd = [sys.executable, "-m", "masctl.cli", "tune", tune_file, "--out", str(out), "--quiet"]
    subprocess.run(cmd + quick, check=True, env=env, stdout=subprocess.DEVNULL)
    seeds = ",".join(map(str, args.seeds))
    child = [sys.executable, __file__, "--worker", tune_file, str(out), "--seeds", seeds]
    child += ["--quick"] if args.quick else []
    text = subprocess.run(child, check=True, env=env, stdout=subprocess.PIPE, text=True).stdout
    return json.loads(text.strip().splitlines()[-1])


def _parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        seeds += list(range(int(lo), int(hi or lo) + 1))
    return seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--file", default="sweeps/paper.tune.toml", help="the tuning file")
    parser.add_argument(
        "--settings", default=",".join(SETTINGS), help=f"comma-separated: {', '.join(SETTINGS)}"
    )
    parser.add_argument(
        "--seeds", default="90001-90004", help="held-out seeds, e.g. 90001-90004 or 5,7"
    )
    parser.add_argument("--quick", action="store_true", help="3 s horizon, 2 steps (smoke)")
    parser.add_argument("--worker", nargs=2, metavar=("FILE", "DIR"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    args.seeds = _parse_seeds(args.seeds)
    if args.worker:
        horizon = 3.0 if args.quick else None
        print(json.dumps(evaluate_worker(*args.worker, args.seeds, horizon)))
        return 0
    names = [n.strip() for n in args.settings.split(",") if n.strip()]
    unknown = [n for n in names if n not in SETTINGS]
    if unknown:
        parser.error(f"unknown setting(s) {unknown}; allowed: {', '.join(SETTINGS)}")
    print(f"held-out seeds {args.seeds}; agent set of {args.file}; hard trigger")
    print(f"{'setting':<12} {'point':<14} {'MAE':>9} {'updates':>8} {'step':>5}  dominates")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            res = run_setting(name, args, Path(tmp))
            updates0, mae0 = res["start"]
            print(f"{name:<12} {'start':<14} {mae0:9.5f} {updates0:8.0f}")
            wins = 0
            for row in res["results"]:
                updates, mae = row["point"]
                win = updates < updates0 and mae < mae0
                wins += win
                label = f"lambda={row['lambda']:g}"
                print(
                    f"{'':<12} {label:<14} {mae:9.5f} {updates:8.0f} {row['step']:5d}  "
                    f"{'yes' if win else 'no'}"
                )
            print(f"{'':<12} {wins} of {len(res['results'])} results dominate the start")
    return 0


if __name__ == "__main__":
    sys.exit(main())
