"""The NumPy baseline of benchmarks/ simulates the same closed loop as masctl (SPEC §5 tolerances).

A noise-free short run in float64, batch 3 with different gains per run: MAE within 1e-3
relative, update counts within a few percent (single decisions flip under rounding while the
input chatters), and the per-run Python loop equal to the batched NumPy version.
"""

import importlib.util
import pathlib

import numpy as np
import pytest

import masctl

HORIZON = 0.25
BATCH = {
    "c1": np.array([15.0, 12.0, 18.0]),
    "nu1": np.array([15.0, 10.0, 20.0]),
    "varpi1": np.array([0.08, 0.1, 0.06]),
    "H": np.array([0.6, 0.0, np.inf]),
}


def _load_baseline():
    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "numpy_baseline.py"
    spec = importlib.util.spec_from_file_location("numpy_baseline", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


baseline = _load_baseline()


@pytest.fixture(scope="module")
def numpy_metrics():
    return baseline.simulate_numpy(BATCH, HORIZON, noise=False)


def test_numpy_baseline_matches_masctl(numpy_metrics):
    scenario = masctl.paper_scenario(horizon=HORIZON, noise_amplitude=0.0)
    ours = masctl.simulate_batch(scenario, BATCH, x64=True).metrics
    assert not numpy_metrics["diverged"].any() and not ours["diverged"].any()
    for name in ("mae", "mae_true"):
        np.testing.assert_allclose(numpy_metrics[name], ours[name], rtol=1e-3)
    counts, reference = numpy_metrics["triggers"], ours["triggers"]
    assert counts.shape == reference.shape == (3, 4)
    assert np.all(np.abs(counts - reference) <= 0.03 * reference + 2)
    # the runs differ, so the check is not passing on three copies of one run
    assert len({tuple(row) for row in reference}) == 3


def test_python_loop_matches_numpy(numpy_metrics):
    for run in (0, 2):
        params = {name: float(values[run]) for name, values in BATCH.items()}
        loop = baseline.simulate_python_loop(params, HORIZON, noise=False)
        for name in ("mae", "mae_true", "mean_inter_event"):
            np.testing.assert_allclose(loop[name], numpy_metrics[name][run], rtol=1e-9)
        np.testing.assert_array_equal(loop["triggers"], numpy_metrics["triggers"][run])


def test_numpy_baseline_noise_and_euler_run():
    out = baseline.simulate_numpy({"c1": 15.0}, 0.05, noise=True, batch=2, seed=1)
    assert out["mae"].shape == (2, 4) and np.isfinite(out["mae"]).all()
    euler = baseline.simulate_numpy({}, 0.05, integrator="euler")
    assert euler["triggers"].shape == (1, 4) and (euler["triggers"] >= 1).all()
