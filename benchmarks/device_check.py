"""One prepared check of masctl on an accelerator (a GPU), in at most 6 minutes.

It writes ``device_check.json`` and ``summary.txt`` into OUTDIR and measures:

* the devices JAX sees, the jax / jaxlib versions and the layout `masctl.simulate_batch`
  chooses there;
* correctness: the paper scenario (30 s, seeds 0-7) in float32 and in float64 against the CPU
  results stored beside this script (``device_check_reference.json``): per seed and agent, MAE
  within 0.5% and update counts within 3% (bit-identity with the CPU is not expected:
  docs/performance.md, "On a GPU");
* whether a run's result depends on the call it sits in (the first batch's runs again at the
  head of the next, larger batch);
* throughput at a short horizon (default 5 s; runs/s scaled to the full 30 s are reported
  beside it), float32 and float64, one compiled call per batch from 2,048 runs up by x4 until a
  batch does not fit (the memory check or the device refuses it) or the phase's time runs short;
  compile time apart; the device's peak memory after each batch;
* one ``masctl sweep`` and one ``masctl search`` through the command line (a subprocess each,
  short horizon), end to end.

Each precision runs in a child process (JAX's x64 mode is process-wide; each child's memory
peak is its own), one after the other: a process that holds a GPU takes most of its memory.
Every phase has a deadline; a child past it is killed and what it had written is kept::

    PYTHONPATH=. python benchmarks/device_check.py OUTDIR          # on the GPU machine
    python benchmarks/device_check.py OUTDIR --dry-run             # tiny, CPU backend, in-process
    python benchmarks/device_check.py --write-reference            # CPU: the stored reference

``--dry-run`` runs every phase in this process on the CPU backend with tiny batches and
0.05 s horizons (tests/test_device_check.py runs it), so the script cannot rot while no GPU is
at hand. Exit status 0 when every phase ran and every check passed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
REFERENCE = HERE / "device_check_reference.json"
PRECISIONS = ("float32", "float64")
#: Correctness tolerances, per seed and agent: relative MAE and relative update count.
MAE_TOLERANCE = 0.005
UPDATES_TOLERANCE = 0.03
#: The reference runs: the paper scenario's defaults, these noise seeds.
SEEDS = tuple(range(8))
#: Reference cases: the full paper horizon (the device check) and the dry run's.
CASES = {"full": 30.0, "dry": 0.05}


@dataclass(frozen=True)
class Plan:
    """What one check runs: horizons, batches, repeats and the seconds of each phase."""

    case: str  # the reference case the correctness phase compares with
    horizon: float  # throughput runs
    batches: tuple[int, ...]
    repeats: int
    cli_horizon: float
    sweep_runs: int
    search_batch: int
    search_budget: int
    budget: float  # seconds for the whole check
    #: the phases in order, each with the fraction of ``budget`` at which it must end
    phases: tuple[tuple[str, float], ...] = (
        ("float32", 0.42),
        ("sweep", 0.53),
        ("search", 0.64),
        ("float64", 1.0),
    )


def plan_for(args: argparse.Namespace) -> Plan:
    if args.dry_run:
        return Plan("dry", CASES["dry"], (32, 64), 1, CASES["dry"], 64, 64, 128, args.budget)
    batches = tuple(2048 * 4**k for k in range(8))  # 2,048 .. 33,554,432
    return Plan("full", args.horizon, batches, 2, 2.0, 8192, 2048, 8192, args.budget)


# --------------------------------------------------------------------------------------------
# the comparison (host side)


def compare(reference: dict, got: dict) -> dict[str, Any]:
    """Per seed and agent: relative MAE and update-count deltas of ``got`` against
    ``reference`` (each ``{"mae": [[...]], "triggers": [[...]]}``, seeds x agents), their
    maxima per agent (inf where either is NaN) and whether each is within its tolerance."""
    import numpy as np

    out: dict[str, Any] = {}
    for name, tolerance, floor in (
        ("mae", MAE_TOLERANCE, 1e-300),
        ("triggers", UPDATES_TOLERANCE, 1.0),
    ):
        ref = np.asarray(reference[name], np.float64)
        new = np.asarray(got[name], np.float64)
        if ref.shape != new.shape:
            raise ValueError(f"{name}: shape {new.shape}, the reference's is {ref.shape}")
        with np.errstate(invalid="ignore"):
            rel = np.abs(new - ref) / np.maximum(np.abs(ref), floor)
        rel = np.where(np.isfinite(ref) & np.isfinite(new), rel, np.inf)
        per_agent = rel.max(axis=0)
        out[name] = {
            "max_rel_per_agent": per_agent.tolist(),
            "tolerance": tolerance,
            "within": bool(np.all(per_agent <= tolerance)),
        }
    out["bit_identical"] = all(reference[k] == got[k] for k in ("mae", "triggers"))
    out["ok"] = out["mae"]["within"] and out["triggers"]["within"]
    return out


def _per_seed_agent(metrics: dict) -> dict[str, list[list[float]]]:
    import numpy as np

    return {
        name: np.asarray(metrics[name], dtype=np.float64).tolist() for name in ("mae", "triggers")
    }


# --------------------------------------------------------------------------------------------
# one precision's phase (a child process on the device; in-process for --dry-run)


def devices_info() -> dict[str, Any]:
    import jax
    import jaxlib

    from masctl.base.cpu import configured
    from masctl.engine.runner import runs_per_device
    from masctl.experiments.bench import device_description

    local = jax.local_devices()
    plugins = {}
    with contextlib.suppress(Exception):
        from importlib import metadata

        for dist in metadata.distributions():
            name = dist.metadata["Name"] or ""
            if name.lower().startswith("jax"):
                plugins[name] = dist.version
    return {
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "packages": plugins,
        "default_backend": jax.default_backend(),
        "description": device_description(),
        "devices": [
            {
                "id": d.id,
                "platform": d.platform,
                "kind": str(d.device_kind),
                "memory_stats": _memory(d),
            }
            for d in local
        ],
        "runs_per_device": runs_per_device(local[0].platform),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "cpu_settings_applied": configured(),
    }


def _memory(device: Any) -> dict[str, int] | None:
    try:
        stats = device.memory_stats()
    except Exception:
        return None
    keys = ("bytes_limit", "bytes_in_use", "peak_bytes_in_use", "largest_alloc_size")
    return {k: int(stats[k]) for k in keys if k in stats} if stats else None


def _host_peak() -> int:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def correctness(precision: str, case: str) -> dict[str, Any]:
    """The reference case's runs on this device, compared with the stored CPU results."""
    import numpy as np

    from masctl.engine.runner import simulate_batch
    from masctl.experiments.bench import compile_timer
    from masctl.model.scenario import paper_scenario

    reference = json.loads(REFERENCE.read_text())["cases"][case]
    scenario = paper_scenario(horizon=reference["horizon"])
    start = time.perf_counter()
    with compile_timer() as compiling:
        out = simulate_batch(
            scenario, {}, seeds=np.asarray(reference["seeds"]), x64=precision == "float64"
        )
    got = _per_seed_agent(out.metrics)
    return {
        "horizon": reference["horizon"],
        "seeds": reference["seeds"],
        "seconds": time.perf_counter() - start,
        "compile_seconds": compiling[0],
        "diverged": int(np.sum(out.diverged)),
        **compare(reference[precision], got),
        "got": got,
    }


def throughput(
    precision: str, plan: Plan, deadline: float, save: Any, rows: list, notes: list
) -> None:
    """Rows of runs/s by batch (one compiled call each), until one does not fit or the time
    left would not cover the next (its calls estimated linear in the batch, an upper bound)."""
    import jax
    import numpy as np

    from masctl.engine import limits
    from masctl.engine.runner import batch_layout, check_batch
    from masctl.experiments.bench import measure_throughput, sweep_params
    from masctl.model.scenario import paper_scenario

    x64 = precision == "float64"
    scenario = paper_scenario(horizon=plan.horizon)
    first = sweep_params(plan.batches[0])
    previous: dict | None = None
    previous_metrics: dict = {}
    for batch in plan.batches:
        left = deadline - time.time()
        if previous is not None:
            calls = (1 + plan.repeats) * previous["seconds_per_call"] * batch / previous["batch"]
            needed = previous["compile_seconds"] + calls
            if needed > left:
                notes.append(
                    f"{precision}: batch {batch:,} skipped: needs ~{needed:.0f} s, "
                    f"{left:.0f} s left"
                )
                break
        try:
            check_batch(scenario, batch, x64=x64, max_batch=batch)
        except limits.LimitError as err:
            notes.append(f"{precision}: batch {batch:,} does not fit (estimate): {err}")
            break
        batched = {k: np.resize(v, batch) for k, v in first.items()}  # row i: first's i % n
        try:
            r = measure_throughput(
                batch,
                plan.horizon,
                x64=x64,
                repeats=plan.repeats,
                batched=batched,
                max_batch=batch,
                keep_metrics=True,
            )
        except Exception as err:  # out of device memory, or anything else the device says
            notes.append(f"{precision}: batch {batch:,} failed: {type(err).__name__}: {err}"[:600])
            break
        metrics = r.pop("metrics")
        if previous is not None:  # the previous batch's runs head this one: same bits?
            n = previous["batch"]
            same = all(
                np.array_equal(previous_metrics[k], metrics[k][:n], equal_nan=True) for k in metrics
            )
            r["same_bits_as_previous_batch"] = bool(same)
        previous, previous_metrics = r, metrics
        r.pop("times")
        b = 8 if x64 else 4
        r["estimated_call_bytes"] = sum(limits.call_bytes(scenario, batch, b).values())
        r["default_layout"] = dict(zip(("devices", "call", "padded"), batch_layout(batch)))
        r["runs_per_second_30s"] = r["runs_per_second"] * plan.horizon / 30.0
        r["device_memory"] = _memory(jax.local_devices()[0])
        r["host_peak_rss_bytes"] = _host_peak()
        rows.append(r)
        save()


def run_phase(precision: str, plan: Plan, deadline: float, path: Path) -> dict[str, Any]:
    """One precision: devices, correctness, throughput; written to ``path`` after each step."""
    result: dict[str, Any] = {"precision": precision, "notes": [], "throughput": []}

    def save() -> None:
        _write(path, result)

    result["devices"] = devices_info()
    save()
    try:
        result["correctness"] = correctness(precision, plan.case)
    except Exception as err:
        result["notes"].append(f"correctness failed: {type(err).__name__}: {err}"[:600])
    save()
    throughput(precision, plan, deadline, save, result["throughput"], result["notes"])
    result["complete"] = True
    save()
    return result


# --------------------------------------------------------------------------------------------
# the command line end to end


#: The [scenario] table of both files: the paper scenario at a short horizon.
SCENARIO = """[scenario]
preset = "paper"
horizon = {horizon}
dt = 1e-3
"""

SWEEP = (
    SCENARIO
    + """
[grid]
c1 = {c1}

[run]
seeds = {seeds}
"""
)

SEARCH = (
    SCENARIO
    + """
[search]
budget = {budget}
batch = {batch}
agent = 1
x = "triggers"
y = "mae"
seed = 0
method = "surrogate"

[search.axes]
c1 = {{ low = 5.0, high = 40.0, log = true }}
varpi1 = {{ low = 0.01, high = 0.4, log = true }}

[run]
seeds = 1
"""
)


def cli_commands(plan: Plan, out: Path, work: Path) -> dict[str, list[str]]:
    """The sweep and search files, written into ``out``, and their command lines, which write
    into ``work`` (results CSVs of thousands of rows that the report only counts)."""
    points = 8
    c1 = [round(5.0 + 35.0 * i / (points - 1), 6) for i in range(points)]
    (out / "sweep.toml").write_text(
        SWEEP.format(horizon=plan.cli_horizon, c1=c1, seeds=plan.sweep_runs // points)
    )
    (out / "search.toml").write_text(
        SEARCH.format(horizon=plan.cli_horizon, budget=plan.search_budget, batch=plan.search_batch)
    )
    return {
        "sweep": [
            "sweep",
            str(out / "sweep.toml"),
            "--out",
            str(work / "sweep"),
            "--chunk-size",
            str(plan.sweep_runs),
            "--quiet",
        ],
        "search": [
            "search",
            str(out / "search.toml"),
            "--out",
            str(work / "search"),
            "--quiet",
            "--no-plot",
        ],
    }


def run_cli(name: str, argv: list[str], work: Path, timeout: float, dry: bool) -> dict[str, Any]:
    """``masctl ARGV`` in a subprocess (in this process for a dry run), with what it wrote into
    ``work / name``: its row count and the rates of its manifest and session log."""
    start = time.perf_counter()
    if dry:
        from masctl import cli

        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            rc = cli.main(argv)
        text, err = stdout.getvalue(), stderr.getvalue()
    else:
        code = "import sys; from masctl.cli import main; sys.exit(main())"
        try:
            done = subprocess.run(
                [sys.executable, "-c", code, *argv],
                cwd=ROOT,
                env=_child_env(),
                capture_output=True,
                text=True,
                timeout=max(timeout, 1.0),
            )
            rc, text, err = done.returncode, done.stdout, done.stderr
        except subprocess.TimeoutExpired as expired:
            rc, text, err = None, _text(expired.stdout), _text(expired.stderr) + "\n[timed out]"
    record: dict[str, Any] = {
        "argv": ["masctl", *argv],
        "returncode": rc,
        "seconds": time.perf_counter() - start,
        "stdout_tail": text[-1500:],
        "stderr_tail": err[-1500:],
    }
    folder = work / name
    results = folder / "results.csv"
    if results.exists():
        record["results_rows"] = max(0, len(results.read_text().splitlines()) - 1)
    for sessions in (folder / "parts" / "sessions.json", folder / "manifest.json"):
        if sessions.exists():
            with contextlib.suppress(ValueError):
                record[sessions.name] = _rates(json.loads(sessions.read_text()))
    return record


def _rates(document: Any) -> Any:
    """The ``runs``, ``runs_per_second`` and ``devices`` entries of a manifest or session log."""
    if isinstance(document, list):
        return [_rates(d) for d in document]
    if isinstance(document, dict):
        keep = {k: document[k] for k in ("runs", "runs_per_second", "devices") if k in document}
        for key, value in document.items():
            if isinstance(value, dict | list) and key not in keep:
                inner = _rates(value)
                if inner:
                    keep[key] = inner
        return keep
    return None


def _text(value: Any) -> str:
    return value.decode(errors="replace") if isinstance(value, bytes) else (value or "")


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env["MASCTL_CACHE_DIR"] = "off"  # compile times as a first run sees them
    env.setdefault("MPLBACKEND", "Agg")
    return env


# --------------------------------------------------------------------------------------------
# the whole check


def run_check(out: Path, plan: Plan, dry: bool) -> dict[str, Any]:
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="masctl-device-check-") as work:
        return _run_phases(out, Path(work), plan, dry)


def _run_phases(out: Path, work: Path, plan: Plan, dry: bool) -> dict[str, Any]:
    t0 = time.time()
    report: dict[str, Any] = {
        "script": "benchmarks/device_check.py",
        "dry_run": dry,
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t0)),
        "plan": asdict(plan),
        "phases": {},
        "cli": {},
    }
    commands = cli_commands(plan, out, work)
    for name, end in plan.phases:
        deadline = t0 + end * plan.budget
        if name in PRECISIONS:
            path = out / f"phase-{name}.json"
            child = None if dry else _child_phase(name, plan, deadline, path)
            if dry:
                run_phase(name, plan, deadline, path)
            phase = json.loads(path.read_text()) if path.exists() else {"notes": ["no output"]}
            if child is not None:
                phase["child"] = child
            report["phases"][name] = phase
        else:
            report["cli"][name] = run_cli(name, commands[name], work, deadline - time.time(), dry)
        _write(out / "device_check.json", report)
    report["seconds"] = time.time() - t0
    report["ok"] = _ok(report)
    _write(out / "device_check.json", report)
    (out / "summary.txt").write_text(summary(report))
    return report


def _child_phase(precision: str, plan: Plan, deadline: float, path: Path) -> dict[str, Any]:
    """Run one precision's phase in a child process; returns its exit status, seconds and the
    tail of its stderr (the whole of it goes to ``phase-NAME.stderr.txt``)."""
    cmd = [sys.executable, str(Path(__file__).resolve()), str(path.parent)]
    cmd += ["--phase", precision, "--deadline", repr(deadline)]
    cmd += ["--horizon", repr(plan.horizon), "--budget", repr(plan.budget)]
    start = time.perf_counter()
    # the child stops growing batches at the deadline; past it (a call that ran long) it is
    # killed, and what it wrote so far stays in ``path``
    try:
        done = subprocess.run(
            cmd,
            cwd=ROOT,
            env=_child_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            timeout=max(deadline - time.time(), 1) + 10,
        )
        rc, err = done.returncode, done.stderr
    except subprocess.TimeoutExpired as expired:
        rc, err = None, _text(expired.stderr) + "\n[killed at the deadline]"
    path.with_suffix(".stderr.txt").write_text(err)
    return {"returncode": rc, "seconds": time.perf_counter() - start, "stderr_tail": err[-3000:]}


def _ok(report: dict) -> bool:
    phases = report["phases"]
    for name in PRECISIONS:
        phase = phases.get(name, {})
        if not phase.get("complete") or not phase.get("correctness", {}).get("ok"):
            return False
        if not all(r.get("same_bits_as_previous_batch", True) for r in phase["throughput"]):
            return False
        if not phase["throughput"]:
            return False
    return all(c["returncode"] == 0 for c in report["cli"].values())


def summary(report: dict) -> str:
    """The short text beside the JSON: one line per finding."""
    f32 = report["phases"].get("float32", {})
    info = f32.get("devices") or report["phases"].get("float64", {}).get("devices") or {}
    lines = [
        "masctl device check"
        + (" (dry run: CPU backend, tiny batches)" if report["dry_run"] else ""),
        f"devices: {info.get('description', '?')}; jax {info.get('jax', '?')}, "
        f"jaxlib {info.get('jaxlib', '?')}; "
        f"default runs per device {info.get('runs_per_device', '?')}",
    ]
    for name in PRECISIONS:
        phase = report["phases"].get(name, {})
        c = phase.get("correctness")
        if c:
            lines.append(
                f"{name} correctness (T = {c['horizon']:g} s, {len(c['seeds'])} seeds): "
                f"MAE max rel "
                f"{max(c['mae']['max_rel_per_agent']):.2e} (<= {MAE_TOLERANCE:g}), updates max rel "
                f"{max(c['triggers']['max_rel_per_agent']):.2e} (<= {UPDATES_TOLERANCE:g}), "
                f"bit-identical to the CPU: {c['bit_identical']}: {'PASS' if c['ok'] else 'FAIL'}"
            )
        else:
            lines.append(f"{name} correctness: not run")
        for r in phase.get("throughput", []):
            memory = r.get("device_memory") or {}
            peak = memory.get("peak_bytes_in_use")
            lines.append(
                f"  {name} batch {r['batch']:>9,}: {r['runs_per_second']:>10.1f} runs/s at "
                f"T = {r['horizon']:g} s ({r['runs_per_second_30s']:.1f} at 30 s, scaled), "
                f"compile {r['compile_seconds']:.1f} s, "
                + (f"device peak {peak / 2**30:.2f} GiB" if peak else "no device memory stats")
                + (
                    f", same bits as the smaller batch: {r['same_bits_as_previous_batch']}"
                    if "same_bits_as_previous_batch" in r
                    else ""
                )
            )
        lines += [f"  note: {n}" for n in phase.get("notes", [])]
        child = phase.get("child") or {"returncode": 0}
        if child["returncode"] is None:
            lines.append(f"  note: {name}: killed at its deadline, after {child['seconds']:.0f} s")
        elif child["returncode"]:
            last = (child["stderr_tail"].strip().splitlines() or ["(no stderr)"])[-1]
            lines.append(f"  note: {name}: exit {child['returncode']}: {last[:300]}")
    for name, c in report["cli"].items():
        rows = f", {c['results_rows']:,} result rows" if "results_rows" in c else ""
        status = "timed out" if c["returncode"] is None else f"exit {c['returncode']}"
        lines.append(f"masctl {name}: {status}, {c['seconds']:.1f} s{rows}")
    lines.append(
        f"total {report.get('seconds', 0):.0f} s of {report['plan']['budget']:g}: "
        + ("ALL OK" if report.get("ok") else "NOT ALL OK (see device_check.json)")
    )
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# the stored CPU reference


def write_reference(path: Path = REFERENCE) -> dict:
    """The reference cases on this machine's CPU backend, float32 first (before x64 mode)."""
    import numpy as np

    from masctl.engine.runner import simulate_batch
    from masctl.experiments.bench import machine_description
    from masctl.model.scenario import paper_scenario

    cases: dict[str, dict] = {c: {"horizon": h, "seeds": list(SEEDS)} for c, h in CASES.items()}
    for precision in PRECISIONS:
        for case in cases.values():
            out = simulate_batch(
                paper_scenario(horizon=case["horizon"]),
                {},
                seeds=np.asarray(SEEDS),
                x64=precision == "float64",
            )
            case[precision] = _per_seed_agent(out.metrics)
    machine = machine_description()
    document = {
        "what": "masctl's CPU results of the paper scenario's defaults, per seed (rows) and "
        "agent (columns), for benchmarks/device_check.py",
        "written_by": "python benchmarks/device_check.py --write-reference",
        "machine": {k: machine[k] for k in ("cpu", "cores", "jax", "devices", "xla_flags")},
        "cases": cases,
    }
    _write(path, document)
    return document


def _write(path: Path, document: Any) -> None:
    from masctl.base.jsonutil import dumps

    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(dumps(document, indent=1) + "\n")
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", nargs="?", type=Path, help="folder for the JSON and the summary")
    parser.add_argument("--dry-run", action="store_true", help="tiny, CPU backend, in-process")
    parser.add_argument("--write-reference", action="store_true", help=f"write {REFERENCE.name}")
    parser.add_argument("--horizon", type=float, default=5.0, help="throughput horizon [s]")
    parser.add_argument("--budget", type=float, default=330.0, help="seconds for the whole check")
    parser.add_argument("--phase", choices=PRECISIONS, help=argparse.SUPPRESS)
    parser.add_argument("--deadline", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.write_reference or args.dry_run:
        os.environ.setdefault("JAX_PLATFORMS", "cpu")
        os.environ.setdefault("MASCTL_CACHE_DIR", "off")  # the CLI phases would turn it on
    import masctl

    masctl.configure_cpu()  # as the command line does: must not hinder an accelerator
    if args.write_reference:
        write_reference()
        print(f"wrote {REFERENCE}")
        return 0
    if args.out is None:
        parser.error("OUTDIR is required")
    plan = plan_for(args)
    if args.phase:  # a child of run_check on the device
        run_phase(args.phase, plan, args.deadline, args.out / f"phase-{args.phase}.json")
        return 0
    report = run_check(args.out, plan, args.dry_run)
    sys.stdout.write(summary(report))
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
