"""`masctl tune`'s hard re-evaluation and report: the held-out seeds and horizon, per-agent
means and standard deviations over the seeds that did not diverge, ``point_of``, the hard J,
``dominates_start``, the hypervolume beyond the start point and strict JSON output.

Expected numbers come from `masctl.simulate` of each point and held-out seed. The report tests
hand `tune` a fixed optimisation and selection in place of `optimise` and `select` (the loop,
tested in tests/test_tune.py and tests/test_gradient_window.py), so that what is checked here,
what `tune` does with a result, runs on known points in seconds.
"""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest
from strict_json import loads

import masctl
from masctl.cli import main
from masctl.experiments import tune
from masctl.experiments.tune.optimise import TuneRun
from masctl.experiments.tune.spec import TuneError
from masctl.model.metrics import METRIC_NAMES

TUNING_FILE = """\
[scenario]
preset = "paper"
horizon = 0.02
integrator = "euler"

[objective]
agents = [1, 2]
lambda = [0.0, 0.5, 1.0]
seeds = [0, 1]

[tune.c1]
lower = 5.0
upper = 40.0

[tune.nu1]
lower = 5.0
upper = 40.0

[tune.filter_a1]
lower = 50.0
upper = 2e5

[optimizer]
name = "adam"
learning_rate = 0.05
steps = 1

[evaluate]
seeds = [7, 8]
horizon = 0.03
"""
START = {"c1": 15.0, "nu1": 15.0, "filter_a1": 100.0}
BEST = [  # one per lambda: dominates the start / lower MAE, same updates / diverges
    {"c1": 15.0, "nu1": 25.0, "filter_a1": 100.0},
    {"c1": 20.0, "nu1": 15.0, "filter_a1": 100.0},
    {"c1": 15.0, "nu1": 15.0, "filter_a1": 1e5},
]
AGENTS = [0, 1]
EVAL = masctl.paper_scenario(horizon=0.03, integrator="euler")  # written out, not spec's


@pytest.fixture(scope="module")
def spec():
    return tune.parse_spec(tomllib.loads(TUNING_FILE))


def simulated(spec, point):
    """Metrics of ``point`` on each held-out seed at the evaluation horizon, ``(seeds, M)``."""
    runs = [masctl.simulate(EVAL, spec.base, overrides=point, seed=seed).metrics for seed in (7, 8)]
    return {name: np.stack([r[name] for r in runs]) for name in (*METRIC_NAMES, "diverged")}


def expected_point(spec, point):
    """(updates, MAE) over agents 1 and 2 and the seeds that did not diverge (NaN if none)."""
    m = simulated(spec, point)
    ok = ~m["diverged"].astype(bool)
    if not ok.any():
        return math.nan, math.nan
    return tuple(float(m[name][ok][:, AGENTS].mean()) for name in ("triggers", "mae"))


def test_evaluate_uses_the_held_out_seeds_and_horizon(spec):
    points = [START, BEST[0]]
    summaries = tune.evaluate(spec, points)
    for point, summary in zip(points, summaries):
        m = simulated(spec, point)
        assert summary["seeds"] == [7, 8] and summary["diverged"] == 0
        for name in METRIC_NAMES:
            np.testing.assert_allclose(summary[name]["mean"], m[name].mean(axis=0), rtol=1e-6)
            np.testing.assert_allclose(summary[name]["std"], m[name].std(axis=0), rtol=1e-5)
        assert tune.point_of(spec, summary) == pytest.approx(expected_point(spec, point))
    # a tuning seed gives other numbers: the comparison above can fail
    tuning = masctl.simulate(spec.eval_scenario, spec.base, overrides=START, seed=0).metrics
    assert not np.allclose(tuning["mae"], summaries[0]["mae"]["mean"], rtol=1e-4)


def test_evaluate_reports_a_diverged_point_as_null(spec):
    (summary,) = tune.evaluate(spec, [BEST[2]])
    assert summary["diverged"] == 2
    assert summary["mae"]["mean"] == [None] * 4 and summary["triggers"]["std"] == [None] * 4
    x, y = tune.point_of(spec, summary)
    assert math.isnan(x) and math.isnan(y)


def test_evaluate_means_over_the_seeds_that_did_not_diverge(spec, monkeypatch):
    """A point that diverges on one held-out seed (seed 7 made NaN, as a diverged run is
    reported) and not on the other: its mean is the other seed's value, its spread 0."""
    import masctl.engine.runner

    expected = simulated(spec, START)  # before the patch: seed 7 and seed 8, unchanged
    real = masctl.engine.runner.simulate_batch

    def first_run_diverged(*args, **kwargs):
        out = real(*args, **kwargs)
        for name in METRIC_NAMES:
            out.metrics[name] = np.array(out.metrics[name], np.float64)
            out.metrics[name][0] = np.nan
        out.metrics["diverged"] = np.array(out.metrics["diverged"])
        out.metrics["diverged"][0] = True
        return out

    monkeypatch.setattr(masctl.engine.runner, "simulate_batch", first_run_diverged)
    (summary,) = tune.evaluate(spec, [START])
    assert summary["diverged"] == 1
    for name in METRIC_NAMES:
        np.testing.assert_allclose(summary[name]["mean"], expected[name][1], rtol=1e-6)
        np.testing.assert_allclose(summary[name]["std"], 0.0, atol=0.0)


def fixed_run(spec) -> TuneRun:
    """A finished one-step optimisation of every lambda row, from the start."""
    L = len(spec.lambdas)
    start = np.asarray([t.to_u(t.start) for t in spec.tuned])
    rows = np.ones((1, L))
    return TuneRun(
        iterates=np.tile(start, (2, L, 1)),
        J=0.1 * rows,
        mae=0.1 * rows,
        triggers=20.0 * rows,
        grad_norm=rows,
        recorded=np.ones((1, L), bool),
        active=np.ones(L, bool),
        opt_state=[],
        gradient={  # as `optimise` reports it for the smoothed estimator
            "estimator": "smoothed",
            "pairs": spec.pairs,
            "sigma": spec.sigma,
            "batch": L * 2 * spec.pairs * len(spec.seeds),
            "seconds_per_eval": 0.5,
            "evaluations": 1,
            "horizon": spec.scenario.horizon,
            "peak_rss_bytes": 2**30,
        },
    )


def fixed_selection(spec, iterates, last):
    """`BEST` as each lambda's selected result (step 1)."""
    assert iterates.shape[:2] == (2, len(spec.lambdas)) and list(last) == [1] * len(BEST)
    return [
        {"step": 1, "parameters": copy.deepcopy(point), "J": 0.05, "start_J": 0.1} for point in BEST
    ]


@pytest.fixture
def fixed_optimise(monkeypatch, spec):
    """`tune` with `fixed_run` for the optimisation and `BEST` for the selection, so that what
    it does with a result runs on known points."""
    monkeypatch.setattr("masctl.experiments.tune.report.optimise", lambda s, **kwargs: fixed_run(s))
    monkeypatch.setattr("masctl.experiments.tune.report.select", fixed_selection)


def test_tune_report_dominance_hard_objective_and_hypervolume(spec, fixed_optimise, tmp_path):
    doc = tune.tune(spec, tmp_path, progress=False)
    saved = loads((tmp_path / "tuned.json").read_text())  # strict JSON: no NaN, no Infinity
    assert saved["tuned"] == doc["tuned"] and saved["hypervolume"] == doc["hypervolume"]
    sx, sy = expected_point(spec, START)
    n_eval = 30  # the evaluation horizon's steps, not the tuning horizon's 20
    assert doc["evaluation"]["seeds"] == [7, 8] and doc["evaluation"]["horizon"] == 0.03
    assert doc["hypervolume"]["reference"] == pytest.approx([sx, sy])
    dominates = []
    for entry, lam, point in zip(doc["tuned"], spec.lambdas, BEST):
        assert entry["lambda"] == lam and entry["parameters"] == point
        assert entry["selection"] == {"step": 1, "J": 0.05, "start_J": 0.1}
        tx, ty = expected_point(spec, point)
        assert entry["objective"]["start"] == pytest.approx(sy + lam * sx / n_eval)
        if math.isnan(ty):
            assert entry["objective"]["tuned"] is None
        else:
            assert entry["objective"]["tuned"] == pytest.approx(ty + lam * tx / n_eval)
        assert entry["dominates_start"] is bool(tx < sx and ty < sy)
        dominates.append(entry["dominates_start"])
    assert dominates == [True, False, False]  # better in both / in MAE only / diverged
    tx, ty = expected_point(spec, BEST[0])  # the only point inside the start's box
    assert doc["hypervolume"]["tuned"] == pytest.approx((sx - tx) * (sy - ty), rel=1e-5)


def test_cli_tune_exit_codes(spec, fixed_optimise, tmp_path, capsys):
    good = tmp_path / "t.toml"
    good.write_text(TUNING_FILE)
    assert main(["tune", str(good), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "dominates start" not in out and "hypervolume" in out
    assert out.count("dominates the start") == 1  # the set's verdict once, for λ = 0
    assert (
        "the objective's set (agents 1, 2; means over them): dominates the start at λ = 0 (" in out
    )
    assert "against its start: diverged" in out  # λ = 1's point diverges
    assert loads((tmp_path / "out" / "tuned.json").read_text())["agents"] == [1, 2]
    bad = tmp_path / "bad.toml"
    bad.write_text(TUNING_FILE.replace("seeds = [7, 8]", "seeds = [1, 9]"))  # a tuning seed
    assert main(["tune", str(bad), "--out", str(tmp_path / "o2")]) == 2
    assert "held-out" in capsys.readouterr().err
    assert main(["tune", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o3")]) == 2
    assert main(["tune", str(good), "--out", str(tmp_path / "o4"), "--steps", "0"]) == 2
    assert not (tmp_path / "o2").exists() and not (tmp_path / "o4").exists()


def test_objective_agents_all_is_every_agent():
    doc = tomllib.loads(TUNING_FILE.replace("agents = [1, 2]", 'agents = "all"'))
    assert tune.parse_spec(doc).agents == (0, 1, 2, 3)
    doc = tomllib.loads(TUNING_FILE.replace("agents = [1, 2]", 'agents = "al"'))
    with pytest.raises(TuneError, match='or "all"'):
        tune.parse_spec(doc)
