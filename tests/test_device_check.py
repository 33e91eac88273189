"""benchmarks/device_check.py (its reference, its comparison, its report; the dry run itself is
in test_bench.py, which compiles the same float32 program) and the code paths an accelerator
takes: the call layout, the device-memory limit, the device report.

The accelerator paths are checked host-side with stand-in devices (no GPU here): what
`jax.local_devices` returns decides the platform, the call size and the memory limit."""

from __future__ import annotations

import json
import math

import jax
import pytest
from benchmark_scripts import load_benchmark

from masctl.engine import limits, runner
from masctl.model.scenario import paper_scenario

device_check = load_benchmark("device_check")


def test_reference_matches_the_cases():
    """The stored reference holds both cases, both precisions, 8 seeds x 4 agents."""
    cases = json.loads(device_check.REFERENCE.read_text())["cases"]
    assert {c: cases[c]["horizon"] for c in cases} == device_check.CASES
    for case in cases.values():
        for precision in ("float32", "float64"):
            for name in ("mae", "triggers"):
                values = case[precision][name]
                assert len(values) == len(device_check.SEEDS)
                assert all(len(row) == 4 and all(math.isfinite(v) for v in row) for row in values)


def test_compare_holds_the_tolerances():
    ref = {"mae": [[0.02, 0.01], [0.03, 0.01]], "triggers": [[1000.0, 500.0], [900.0, 0.0]]}

    def scaled(mae, triggers, extra=0.0):
        return {
            "mae": [[v * mae for v in row] for row in ref["mae"]],
            "triggers": [[v * triggers + extra for v in row] for row in ref["triggers"]],
        }

    same = device_check.compare(ref, ref)
    assert same["ok"] and same["bit_identical"]
    near = device_check.compare(ref, scaled(1.004, 1.02))
    assert near["ok"] and not near["bit_identical"]
    assert near["mae"]["max_rel_per_agent"] == pytest.approx([0.004, 0.004])
    assert not device_check.compare(ref, scaled(1.006, 1.0))["ok"]
    far = device_check.compare(ref, scaled(1.0, 1.04))
    assert not far["ok"] and far["mae"]["within"] and not far["triggers"]["within"]
    assert not device_check.compare(ref, scaled(1.0, 1.0, extra=1.0))["ok"]  # 1 update off 0
    nan = scaled(1.0, 1.0)
    nan["mae"][1][0] = float("nan")
    assert device_check.compare(ref, nan)["mae"]["max_rel_per_agent"][0] == math.inf
    with pytest.raises(ValueError, match="shape"):
        device_check.compare(ref, {"mae": [[0.02]], "triggers": [[1.0]]})


def test_partial_report_is_summarised_and_not_ok():
    """A child killed after its device report, a failed CLI command: the summary still reads,
    and the check is not OK."""
    plan = device_check.plan_for(
        device_check.argparse.Namespace(dry_run=False, horizon=5.0, budget=330.0)
    )
    report = {
        "dry_run": False,
        "plan": device_check.asdict(plan),
        "phases": {
            "float32": {
                "devices": {"description": "1 x GPU"},
                "notes": ["correctness failed"],
                "child": {"returncode": None, "seconds": 150.0, "stderr_tail": ""},
            },
            "float64": {"child": {"returncode": 1, "seconds": 2.0, "stderr_tail": "E: no GPU\n"}},
        },
        "cli": {"sweep": {"returncode": None, "seconds": 40.0}},
        "seconds": 340.0,
    }
    assert not device_check._ok(report)
    text = device_check.summary(report)
    assert "devices: 1 x GPU" in text and "float32 correctness: not run" in text
    assert "note: correctness failed" in text and "float32: killed at its deadline" in text
    assert "note: float64: exit 1: E: no GPU" in text
    assert "masctl sweep: timed out" in text and "NOT ALL OK" in text
    assert plan.batches[:3] == (2048, 8192, 32768) and plan.horizon == 5.0


class FakeDevice:
    """A stand-in for `jax.Device`: platform, kind and allocator statistics."""

    def __init__(self, platform="gpu", limit=80 * 2**30, in_use=0, index=0):
        self.platform, self.id, self.device_kind = platform, index, "NVIDIA H100 80GB HBM3"
        self.stats = None if limit is None else {"bytes_limit": limit, "bytes_in_use": in_use}

    def memory_stats(self):
        return self.stats


@pytest.fixture
def on_devices(monkeypatch):
    def use(*devices):
        monkeypatch.setattr(jax, "local_devices", lambda *a, **k: list(devices))

    return use


def test_cpu_layout_unchanged(on_devices):
    """On a CPU: calls of 64 runs per device, padded to 32 lanes per device (as before)."""
    on_devices(FakeDevice("cpu", None), FakeDevice("cpu", None, index=1))
    assert runner.batch_layout(1) == (1, 32, 32)
    assert runner.batch_layout(3) == (2, 64, 64)
    assert runner.batch_layout(200) == (2, 128, 256)
    assert runner.batch_layout(2048) == (2, 128, 2048)
    assert runner.batch_layout(2048, max_batch=256) == (2, 256, 2048)


def test_accelerator_layout_fills_the_device(on_devices):
    """On a GPU a batch up to `ACCELERATOR_RUNS_PER_DEVICE` is one call; a larger one is cut
    into equal calls (padding adds less than a lane per call, not most of a call)."""
    on_devices(FakeDevice())
    cap = runner.ACCELERATOR_RUNS_PER_DEVICE
    assert runner.runs_per_device("gpu") == cap and runner.runs_per_device("cpu") == 64
    assert runner.batch_layout(1) == (1, 32, 32)
    assert runner.batch_layout(2048) == (1, 2048, 2048)
    assert runner.batch_layout(cap) == (1, cap, cap)
    assert runner.batch_layout(70_000) == (1, 35_008, 70_016)
    assert runner.batch_layout(200_000) == (1, 50_016, 200_064)
    assert runner.batch_layout(2048, max_batch=512) == (1, 512, 2048)


def test_device_memory_reads_the_allocator(on_devices):
    gpu = FakeDevice(limit=10 * 2**30, in_use=2**30)
    assert limits.device_memory([gpu]) == 9 * 2**30
    assert limits.device_memory([gpu, FakeDevice(limit=4 * 2**30)]) == 4 * 2**30
    assert limits.device_memory([FakeDevice("cpu", None)]) is None
    assert limits.device_memory([FakeDevice(limit=None)]) is None  # no statistics


def test_check_batch_fits_the_call_to_device_memory(on_devices):
    """The default call on a GPU shrinks to half the free device memory; an explicit one that
    does not fit is refused, naming one device's memory."""
    scenario = paper_scenario(horizon=1.0)
    per_run = sum(limits.call_bytes(scenario, 2, 4).values()) - sum(
        limits.call_bytes(scenario, 1, 4).values()
    )
    on_devices(FakeDevice(limit=2 * 1000 * per_run))  # about 1,000 runs in half of it
    _, call, padded = runner.check_batch(scenario, 100_000)
    assert 900 <= call <= 1000 and call % runner.LANES == 0 and padded >= 100_000
    on_devices(FakeDevice())  # 80 GiB: the default call stays at its cap
    assert runner.check_batch(scenario, 100_000)[1] == 50_016
    on_devices(FakeDevice(limit=200 * per_run))
    with pytest.raises(limits.LimitError, match=r"one device's memory"):
        runner.check_batch(scenario, 4096, max_batch=4096)


def test_bench_names_the_device(on_devices):
    from masctl.experiments.bench import device_description

    on_devices(FakeDevice(), FakeDevice(index=1))
    assert device_description() == "2 x NVIDIA H100 80GB HBM3 (gpu)"
    assert device_description(1) == "1 x NVIDIA H100 80GB HBM3 (gpu)"
