"""Tests for gradient tuning: relaxed gradients, the T -> 0 limit, the smoothed (antithetic)
estimator, selection on the tuning seeds, the optax loop, bounds and log space, checkpoint and
resume, the output directory, the tuning file's validation, fronts. Horizons are 0.05-0.3 s."""

from __future__ import annotations

import copy
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from strict_json import loads as strict_loads

from masctl.engine.noise import seed_keys
from masctl.engine.runner import simulate_batch
from masctl.engine.simulation import LoopOptions, simulate_core
from masctl.experiments import tune
from masctl.model.scenario import paper_scenario
from masctl.params import expand_params

DOC = {
    "scenario": {"preset": "paper", "horizon": 0.1, "integrator": "euler"},
    "objective": {"agents": [1], "lambda": 0.0, "seeds": [0]},
    "tune": {"c1": {"lower": 14.5, "upper": 40.0}, "rho_bar": {"lower": 0.01, "upper": 1.0}},
    "optimizer": {"name": "adam", "learning_rate": 0.05, "steps": 5},
    "temperature": {"start": 0.1, "end": 0.05},
    "gradient": {"estimator": "relaxed", "window": 0},
    "evaluate": {"seeds": [7]},
}

#: The default estimator on the same scenario: 2 lambdas x 2 x 4 pairs x 1 seed = 16 hard runs
#: per step (one compiled shape for every hard batch of these tests).
SMOOTHED = copy.deepcopy(DOC) | {
    "objective": {"agents": [1], "lambda": [0.0, 0.1], "seeds": [0]},
    "optimizer": {"name": "adam", "learning_rate": 0.05, "steps": 4},
    "gradient": {"estimator": "smoothed", "pairs": 4, "sigma": 0.05},
}


def _keys(seeds):
    return seed_keys(seeds)


# --- the relaxed model --------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", ["euler", pytest.param("rk4", marks=pytest.mark.slow)])
def test_relaxed_gradient_matches_central_differences(integrator):
    """Exact (untruncated) reverse-mode gradient of the relaxed objective vs central
    differences of the same relaxed model, in float64 (one compiled value-and-gradient)."""
    with jax.enable_x64(True):
        scn = paper_scenario(horizon=0.05, integrator=integrator)
        base = scn.default_params()
        names = ("c1", "nu2")

        def J(logx):
            batched = {n: jnp.exp(logx[i])[None] for i, n in enumerate(names)}
            leaves = expand_params(scn, base, 1, jnp.float64, batched)
            leaves["temperature"] = jnp.full((1, 4), 0.5, jnp.float64)
            m = tune.relaxed_metrics(scn, leaves, _keys([0]), window=0)
            return m["mae"][0, 0] + 0.1 * m["triggers"][0, 0] / scn.n_steps

        f = jax.jit(jax.value_and_grad(J))
        x0 = jnp.log(jnp.asarray([15.0, 15.0]))
        grad = np.asarray(f(x0)[1])
        eps = 1e-6  # float64: truncation error ~eps², far below rtol; roundoff ~1e-10
        fd = [
            float(f(x0.at[i].add(eps))[0] - f(x0.at[i].add(-eps))[0]) / (2 * eps) for i in range(2)
        ]
        np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-9)
        assert np.all(np.abs(grad) > 1e-4)  # the test is not vacuous


def test_relaxed_tends_to_hard_as_temperature_goes_to_zero():
    """Start-up phase (0.05 s): the relaxed metrics converge to the hard ones as T -> 0.
    (Over longer horizons single decisions in chattering phases flip, so the gap stops
    shrinking at ~0.2% in MAE and ~1% in updates; see README.md, "Gradient tuning".)"""
    scn = paper_scenario(horizon=0.05, integrator="euler")
    base = scn.default_params()
    hard = simulate_batch(scn, params=base, seeds=[0]).metrics

    @jax.jit
    def relaxed(T):
        leaves = expand_params(scn, base, 1, jnp.float32)
        leaves["temperature"] = jnp.full((1, 4), T, jnp.float32)
        return simulate_core(scn, leaves, _keys([0]), LoopOptions(law="relaxed"))[0]

    mae_err, trig_err = [], []
    for T in (1.0, 0.1, 0.01, 0.001):
        m = relaxed(T)
        mae_err.append(
            float(np.max(np.abs(np.asarray(m["mae"][0]) - hard["mae"][0]) / hard["mae"][0]))
        )
        trig_err.append(float(np.max(np.abs(np.asarray(m["triggers"][0]) - hard["triggers"][0]))))
    # Not monotone step by step (a soft decision can land near the hard one by chance at
    # large T), but the limit is the hard model: the same updates and MAE to float32 noise.
    assert mae_err[0] > 1e-4 and trig_err[0] > 0.1, (mae_err, trig_err)  # T = 1 is soft
    assert mae_err[-1] < mae_err[0] / 20 and mae_err[-1] < 1e-4, mae_err
    assert trig_err[-1] < 0.5, trig_err


def test_truncated_loop_matches_simulate_core():
    """tune.relaxed_metrics mirrors simulate_core's loop (blocks, noise): same forward values
    with and without the gradient cut (a guard against the two loops drifting apart)."""
    scn = paper_scenario(horizon=0.05, noise_block=20, integrator="euler")
    leaves = expand_params(scn, scn.default_params(), 2, jnp.float32)
    leaves["temperature"] = jnp.full((2, 4), 0.1, jnp.float32)
    exact = simulate_core(scn, leaves, _keys([0, 1]), LoopOptions(law="relaxed"))[0]
    cut = jax.jit(lambda lv: tune.relaxed_metrics(scn, lv, _keys([0, 1]), window=10))(leaves)
    for name in ("mae", "mae_true", "triggers"):
        np.testing.assert_allclose(exact[name], cut[name], rtol=1e-5)


# --- the optimisation loop ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_run():
    """Two lambda rows on one smooth objective: a constant temperature (so J is one function over
    the run) soft enough that the exact 0.1 s gradient predicts a 2 % step (measured: at T = 2
    d J / d log c1 is 0.025 by AD and 0.019 by central differences with a 1e-2 step; at T = 0.5
    the local slope is -0.13 but the 1e-2 difference quotient +0.019: the chattering start-up is
    rough, and descent on it need not lower J)."""
    doc = copy.deepcopy(DOC)
    doc["objective"]["lambda"] = [0.0, 0.05]
    doc["temperature"] = {"start": 2.0, "end": 2.0, "schedule": "constant"}
    doc["optimizer"]["learning_rate"] = 0.02
    spec = tune.parse_spec(doc)
    return spec, tune.optimise(spec, progress=False)


def test_short_tuning_lowers_J(short_run):
    """The lambda = 0 row (J = MAE, smooth at this temperature) lowers J; in every row
    J = mae + lambda * triggers / N_s, and history.csv has one record per step and row."""
    spec, run = short_run
    assert run.stopped is None and run.finished(spec)
    for i, lam in enumerate(spec.lambdas):
        J = run.J[:, i]
        assert len(J) == spec.steps and np.all(np.isfinite(J))
        if lam == 0.0:
            assert J[-1] < J[0], J
        expect = run.mae[:, i] + lam * run.triggers[:, i] / spec.scenario.n_steps
        np.testing.assert_allclose(J, expect, rtol=1e-5)
    history = run.history(spec)
    assert len(history) == spec.steps * len(spec.lambdas)
    assert {"step", "lambda", "temperature", "J", "c1", "rho_bar"} <= set(history[0])
    assert run.gradient["seconds_per_eval"] > 0 and run.gradient["peak_rss_bytes"] > 0


def test_bound_is_respected_in_log_space():
    """A step far larger than the box [14.9, 15.1] around the start: whichever way the gradient
    points, every iterate stays in the box and the run ends on one of its bounds."""
    doc = copy.deepcopy(DOC)
    doc["tune"] = {"c1": {"lower": 14.9, "upper": 15.1}, "rho_bar": {"lower": 0.01, "upper": 1.0}}
    doc["optimizer"] = {"name": "sgd", "learning_rate": 50.0, "steps": 3}
    spec = tune.parse_spec(doc)
    run = tune.optimise(spec, progress=False)
    c1 = np.exp(run.iterates[:, 0, 0])
    assert np.all((c1 >= 14.9 * (1 - 1e-6)) & (c1 <= 15.1 * (1 + 1e-6))), c1
    assert np.isclose(c1[-1], 14.9, rtol=1e-5) or np.isclose(c1[-1], 15.1, rtol=1e-5), c1
    rho = np.exp(run.iterates[:, 0, 1])
    assert np.all((rho >= 0.01 * (1 - 1e-6)) & (rho <= 1.0 * (1 + 1e-6))), rho


def test_log_space_mapping():
    spec = tune.parse_spec(DOC)
    c1, rho = spec.tuned
    assert c1.log and rho.log
    assert np.allclose(c1.bounds_u(), np.log([14.5, 40.0]))
    lin = copy.deepcopy(DOC)
    lin["tune"]["c1"]["log"] = False
    assert tune.parse_spec(lin).tuned[0].bounds_u() == (14.5, 40.0)
    real = copy.deepcopy(DOC)
    real["tune"] = {"actuator_bias": {"lower": -1.0, "upper": 1.0}}
    assert not tune.parse_spec(real).tuned[0].log  # a real-valued parameter stays linear


def test_lambda_list_and_temperature_schedule():
    doc = copy.deepcopy(DOC)
    doc["objective"]["lambda"] = [0.0, 0.1, 1.0]
    doc["optimizer"]["steps"] = 3
    spec = tune.parse_spec(doc)
    assert spec.lambda_list and spec.lambdas == (0.0, 0.1, 1.0)
    assert np.allclose(spec.temperatures(), [0.1, 0.1 * 0.5**0.5, 0.05])
    doc["temperature"]["schedule"] = "linear"
    assert np.allclose(tune.parse_spec(doc).temperatures(), [0.1, 0.075, 0.05])
    doc["objective"]["lambda"] = 0.1
    assert not tune.parse_spec(doc).lambda_list


# --- the smoothed estimator and the selection ---------------------------------------------------


def _fake_hard(monkeypatch, f):
    """Replace the hard runs by ``f(X) -> mae`` (updates 0): the estimator's arithmetic alone."""
    from masctl.experiments.tune import smoothed

    monkeypatch.setattr(smoothed, "hard_metrics", lambda spec, X: (f(X), np.zeros(len(X))))


def test_smoothed_gradient_of_a_quadratic(monkeypatch):
    """For a quadratic the antithetic difference is exact: (f(u + s e) - f(u - s e)) / 2s =
    grad f . e, so the estimate is (1/P) sum_k e_k e_k^T grad f with the step's directions,
    and it tends to grad f as P grows (hand-derived; wide bounds, so no clipping)."""
    from masctl.experiments.tune.smoothed import directions

    doc = copy.deepcopy(SMOOTHED)
    doc["tune"] = {
        "c1": {"lower": 1.0, "upper": 1000.0, "start": 30.0},
        "rho_bar": {"lower": 1e-4, "upper": 1.0, "start": 0.1},
    }
    doc["objective"]["lambda"] = 0.0
    A = np.asarray([[2.0, 0.5], [0.5, 1.0]])
    centre = np.log([20.0, 0.05])

    def quadratic(X):
        d = np.log(X) - centre
        return 0.5 * np.einsum("ki,ij,kj->k", d, A, d) + 0.3 * d[:, 0]

    _fake_hard(monkeypatch, quadratic)
    U = np.log([[30.0, 0.1]])
    exact = A @ (U[0] - centre) + [0.3, 0.0]
    for pairs in (3, 4000):
        spec = tune.parse_spec(doc | {"gradient": {"pairs": pairs, "sigma": 0.1}})
        G = tune.smoothed_step(spec, U, step=5)["G"][0]
        eps = directions(spec, 5, 1)[0]
        np.testing.assert_allclose(G, eps.T @ (eps @ exact) / pairs, rtol=1e-9)
    np.testing.assert_allclose(G, exact, rtol=0.05)  # (1/P) sum e e^T -> I
    # the same step's directions again, other steps' differ
    assert np.array_equal(directions(spec, 5, 1), directions(spec, 5, 1))
    assert not np.allclose(directions(spec, 5, 1), directions(spec, 6, 1))


def test_selection_takes_the_lowest_hard_J_and_else_the_start(monkeypatch):
    """Per row: the iterate with the lowest hard J on the tuning seeds; a diverged (NaN) one
    never; the exact start where no iterate is strictly lower (a tie keeps the start); a frozen
    row only up to its last step; a diverged start loses to any finite iterate."""
    spec = tune.parse_spec(SMOOTHED)  # lambdas 0 and 0.1 (updates are 0 here); c1, rho_bar
    table = {15.0: 0.15, 16.0: 0.20, 17.0: np.nan, 18.0: 0.10, 19.0: 0.05, 20.0: 0.15}

    def by_c1(X):
        return np.asarray([table[round(x[0])] for x in X])

    _fake_hard(monkeypatch, by_c1)
    c1 = [[15.0, 15.0], [16.0, 20.0], [17.0, 17.0], [18.0, 19.0]]  # step x row
    iterates = np.log([[[c, 0.05] for c in step] for step in c1])
    rows = tune.select(spec, iterates, last=np.asarray([3, 2]))
    assert rows[0]["step"] == 3 and np.isclose(rows[0]["parameters"]["c1"], 18.0)
    assert rows[0]["J"] == pytest.approx(0.10) and rows[0]["start_J"] == pytest.approx(0.15)
    assert rows[1]["step"] == 0 and rows[1]["parameters"] == {"c1": 15.0, "rho_bar": 0.05}
    rows = tune.select(spec, iterates, last=np.asarray([3, 3]))
    assert rows[1]["step"] == 3 and np.isclose(rows[1]["parameters"]["c1"], 19.0)
    table[15.0] = np.nan  # the start diverges
    rows = tune.select(spec, iterates, last=np.asarray([1, 1]))
    assert [row["step"] for row in rows] == [1, 1]


def test_hard_metrics_are_means_over_the_agents_and_tuning_seeds_of_simulate():
    """`hard_metrics` of K points: per point the mean over the tuning seeds of the mean over
    the objective's agents, each run as `masctl.simulate` gives it (two agents, two seeds,
    so that a mix-up of points and seeds or a dropped agent set shows)."""
    from masctl import simulate
    from masctl.experiments.tune.smoothed import hard_metrics

    doc = copy.deepcopy(SMOOTHED)
    doc["objective"] |= {"agents": [1, 3], "seeds": [0, 5]}
    spec = tune.parse_spec(doc)
    X = np.asarray([[15.0, 0.05], [30.0, 0.5], [20.0, 0.2]])  # c1, rho_bar
    mae, triggers = hard_metrics(spec, X)
    for k, point in enumerate(X):
        runs = [
            simulate(spec.scenario, spec.base, overrides=dict(zip(spec.names, point)), seed=seed)
            for seed in (0, 5)
        ]
        for got, name in ((mae[k], "mae"), (triggers[k], "triggers")):
            want = np.mean([run.metrics[name][[0, 2]].mean() for run in runs])
            assert got == pytest.approx(want, rel=1e-6), (k, name)
    assert len(set(np.round(mae, 9))) == 3  # the points differ, so a mix-up cannot agree


def test_smoothed_perturbations_stay_inside_the_bounds(monkeypatch):
    """Every perturbed point of a step at a bound (large sigma) is a valid parameter set."""
    seen = []

    def record(X):
        seen.append(np.array(X))
        return np.zeros(len(X))

    _fake_hard(monkeypatch, record)
    spec = tune.parse_spec(SMOOTHED | {"gradient": {"pairs": 16, "sigma": 2.0}})
    U = np.log([[40.0, 0.01], [14.5, 1.0]])  # c1 at its upper / lower, rho_bar at the others
    tune.smoothed_step(spec, U, step=0)
    X = np.concatenate(seen)
    assert X.shape == (2 * 2 * 16, 2)
    assert X[:, 0].min() >= 14.5 and X[:, 0].max() <= 40.0
    assert X[:, 1].min() >= 0.01 and X[:, 1].max() <= 1.0
    assert np.isclose(X[:, 0], 40.0).any() and np.isclose(X[:, 1], 0.01).any()  # clipped


@pytest.fixture(scope="module")
def smoothed_out(tmp_path_factory):
    """One uninterrupted smoothed tune (4 steps) into a folder, with its document."""
    out = tmp_path_factory.mktemp("tune") / "full"
    spec = tune.parse_spec(SMOOTHED)
    return spec, out, tune.tune(spec, out, progress=False)


def test_smoothed_tune_selects_on_the_hard_model(smoothed_out):
    """The reported J of each result is the hard J of its parameters on the tuning seeds
    (recomputed here with simulate_batch), never above the start's; the history holds the
    smoothed estimates, one row per step and lambda."""
    spec, out, doc = smoothed_out
    points = [doc["start"]["parameters"]] + [entry["parameters"] for entry in doc["tuned"]]
    batched = {name: np.asarray([p[name] for p in points]) for name in spec.names}
    hard = simulate_batch(spec.scenario, batched, seeds=spec.seeds[0]).metrics  # one seed
    for i, entry in enumerate(doc["tuned"]):
        J = hard["mae"][:, 0] + entry["lambda"] * hard["triggers"][:, 0] / spec.scenario.n_steps
        sel = entry["selection"]
        assert sel["J"] == pytest.approx(float(J[i + 1]), rel=1e-6)
        assert sel["start_J"] == pytest.approx(float(J[0]), rel=1e-6)
        assert sel["J"] <= sel["start_J"]
    assert any(entry["selection"]["step"] > 0 for entry in doc["tuned"])  # not vacuous
    history = (out / "history.csv").read_text().splitlines()
    assert len(history) == 1 + spec.steps * 2 and "temperature" not in history[0]
    assert doc["gradient"]["estimator"] == "smoothed" and doc["gradient"]["batch"] == 16


def test_killed_tune_resumes_to_the_same_result(smoothed_out, tmp_path):
    """Killed after 1 and after 3 of 4 steps: the checkpoint and the history so far are there,
    and --resume ends with the same history.csv and tuned.json (but for timings) as the
    uninterrupted tune."""
    spec, full, doc = smoothed_out
    out = tmp_path / "killed"
    assert tune.tune(spec, out, progress=False, max_steps=1) is None
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint.npz", "history.csv"]
    assert len((out / "history.csv").read_text().splitlines()) == 1 + 2
    assert tune.tune(spec, out, progress=False, resume=True, max_steps=2) is None
    resumed = tune.tune(spec, out, progress=False, resume=True)
    assert (out / "history.csv").read_text() == (full / "history.csv").read_text()
    saved = strict_loads((out / "tuned.json").read_text())
    for a, b in ((saved, strict_loads((full / "tuned.json").read_text())), (resumed, doc)):
        assert {k: v for k, v in a.items() if k != "gradient"} == {
            k: v for k, v in b.items() if k != "gradient"
        }
    assert resumed["gradient"]["evaluations"] == spec.steps  # all sessions' steps counted


@pytest.mark.slow
def test_killed_relaxed_tune_resumes_to_the_same_result(tmp_path):
    """The same for the relaxed estimator (its temperature schedule is indexed by the step)."""
    doc = copy.deepcopy(DOC)
    doc["objective"]["lambda"] = [0.0, 0.05]
    spec = tune.parse_spec(doc)
    full = tune.tune(spec, tmp_path / "full", progress=False)
    assert tune.tune(spec, tmp_path / "killed", progress=False, max_steps=2) is None
    resumed = tune.tune(spec, tmp_path / "killed", progress=False, resume=True)
    assert (tmp_path / "killed" / "history.csv").read_text() == (
        tmp_path / "full" / "history.csv"
    ).read_text()
    assert full is not None and resumed is not None
    assert {k: v for k, v in full.items() if k != "gradient"} == {
        k: v for k, v in resumed.items() if k != "gradient"
    }


def test_output_directory_is_never_silently_overwritten(smoothed_out, tmp_path):
    """A non-empty folder is refused (with or without a checkpoint); --resume needs a
    checkpoint of the same settings; --force replaces only tune's own outputs."""
    spec, full, _ = smoothed_out
    with pytest.raises(tune.TuneError, match="not empty.*--resume.*--force"):
        tune.tune(spec, full, progress=False)
    with pytest.raises(tune.TuneError, match="steps: 4 then, 5 now"):
        tune.tune(tune.parse_spec(SMOOTHED, steps=5), full, progress=False, resume=True)
    with pytest.raises(tune.TuneError, match="exclude each other"):
        tune.tune(spec, full, progress=False, resume=True, force=True)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(tune.TuneError, match="not empty \\(notes.txt\\)") as err:
        tune.tune(spec, other, progress=False)
    assert "--resume" not in str(err.value)
    with pytest.raises(tune.TuneError, match="nothing to resume"):
        tune.tune(spec, other, progress=False, resume=True)
    (other / "tuned.json").write_text("stale")
    (other / "tuning.png").write_text("stale")
    assert tune.tune(spec, other, progress=False, force=True, max_steps=1) is None
    assert sorted(p.name for p in other.iterdir()) == ["checkpoint.npz", "history.csv", "notes.txt"]


def test_cli_refuses_and_a_failing_figure_keeps_tuned_json(tmp_path, monkeypatch, capsys):
    """Exit status 2 and a message for a non-empty --out; a figure that fails is reported
    (exit status 1) after tuned.json and history.csv are written."""
    from masctl.analysis import plots
    from masctl.cli import main

    path = tmp_path / "t.tune.toml"
    path.write_text(_toml(SMOOTHED))
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "x").write_text("")
    assert main(["tune", str(path), "--out", str(tmp_path / "busy"), "--quiet"]) == 2
    assert "not empty" in capsys.readouterr().err

    def broken(*args, **kwargs):
        raise RuntimeError("no canvas")

    monkeypatch.setattr(plots, "plot_tuning", broken)
    out = tmp_path / "out"
    assert main(["tune", str(path), "--out", str(out), "--steps", "1", "--quiet"]) == 1
    assert "could not draw" in capsys.readouterr().err
    doc = strict_loads((out / "tuned.json").read_text())
    assert doc["tuning"]["steps_done"] == 1 and (out / "history.csv").exists()
    assert not (out / "tuning.png").exists()


# --- the tuning file ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.update(extra={}), "unknown key"),
        (lambda d: d["objective"].update(lamda=1.0), "unknown key"),
        (lambda d: d["tune"].update(c9={"lower": 1.0, "upper": 2.0}), "unknown parameter"),
        (lambda d: d["tune"].update(cc1={"lower": 1.0, "upper": 2.0}), "Did you mean"),
        (lambda d: d["tune"]["c1"].update(lower=50.0), "must be smaller"),
        (lambda d: d["tune"]["c1"].update(lower=-1.0, log=False), "allowed values"),
        (lambda d: d["tune"]["c1"].update(start=10.0), "outside"),
        (lambda d: d["tune"]["c1"].pop("upper"), "needs both"),
        (lambda d: d["tune"]["c1"].update(step=1), "unknown key"),
        (
            lambda d: d["tune"].update(actuator_bias={"lower": -1.0, "upper": 1.0, "log": True}),
            "lower > 0",
        ),
        (
            lambda d: d["tune"].update(sensor_bias={"lower": -1.0, "upper": 1.0}),
            "differs per agent",
        ),
        (lambda d: d["optimizer"].update(name="adamm"), "not an optax optimiser"),
        (lambda d: d["optimizer"].update(options={"bogus": 1}), "[optimizer] adam"),
        (lambda d: d["optimizer"].update(steps=0), "steps"),
        (lambda d: d["objective"].update(agents=[5]), "agent numbers"),
        (lambda d: d["objective"].update(**{"lambda": -1.0}), "lambda"),
        (lambda d: d["evaluate"].update(seeds=[0]), "held-out"),
        (lambda d: d["temperature"].update(schedule="cosine"), "schedule"),
        (lambda d: d["temperature"].update(start=0.0), "> 0"),
        (lambda d: d["scenario"].update(horizont=1.0), "unknown key"),
        (lambda d: d.pop("tune"), "missing table"),
        (lambda d: d["tune"].update(trigger_period={"lower": 0.001, "upper": 0.01}), "discrete"),
        (lambda d: d.update(parameters={"mechanism": 1.0}), "relaxed trigger"),
        (lambda d: d.update(parameters={"mechanism": 1.0, "trigger_period": 0.0015}), "whole"),
    ],
)
def test_invalid_tuning_files(change, message):
    doc = copy.deepcopy(DOC)
    change(doc)
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        tune.parse_spec(doc)


def test_shipped_file_and_overrides(tmp_path):
    spec = tune.load_spec("sweeps/paper.tune.toml")
    assert spec.estimator == "smoothed" and tune.parse_spec(SMOOTHED).estimator == "smoothed"
    assert spec.scenario.horizon == 30.0 and spec.eval_scenario.horizon == 30.0
    assert set(spec.seeds).isdisjoint(spec.eval_seeds)
    quick = tune.load_spec("sweeps/paper.tune.toml", horizon=0.2, eval_horizon=0.3, steps=2)
    assert (quick.scenario.horizon, quick.eval_scenario.horizon, quick.steps) == (0.2, 0.3, 2)
    with pytest.raises(tune.TuneError, match="does not exist"):
        tune.load_spec(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[objective\n")
    with pytest.raises(tune.TuneError, match="malformed TOML"):
        tune.load_spec(bad)


# --- fronts -------------------------------------------------------------------------------------


def test_front_for_the_plot_is_read_from_front_csv(tmp_path):
    """``--front DIR`` reads DIR/front.csv by its own column names, before any work."""
    from masctl.experiments.tune.report import _front_points

    with pytest.raises(tune.TuneError, match="cannot read"):
        _front_points(tmp_path)
    (tmp_path / "front.csv").write_text("point,c1,triggers,mae,runs\n3,1,10,0.2,2\n4,2,5,0.3,2\n")
    xs, ys = _front_points(tmp_path)
    np.testing.assert_array_equal(xs, [10.0, 5.0])
    np.testing.assert_array_equal(ys, [0.2, 0.3])
    (tmp_path / "front.csv").write_text("c1,triggers_1,mae_1\n1,10,0.2\n")
    with pytest.raises(tune.TuneError, match="not a front.csv"):
        _front_points(tmp_path)


@pytest.mark.slow
def test_cli_writes_outputs(tmp_path):
    from masctl.cli import main

    path = tmp_path / "t.toml"
    path.write_text(_toml(DOC))
    assert main(["tune", str(path), "--out", str(tmp_path / "out"), "--steps", "2", "--quiet"]) == 0
    doc = strict_loads((tmp_path / "out" / "tuned.json").read_text())
    assert set(doc) >= {"start", "tuned", "gradient", "hypervolume"}
    assert set(doc["tuned"]["parameters"]) == {"c1", "rho_bar"}
    assert len(doc["start"]["metrics"]["mae"]["mean"]) == 4
    assert (tmp_path / "out" / "history.csv").read_text().count("\n") == 3
    assert (tmp_path / "out" / "tuning.png").stat().st_size > 0


def _toml(doc) -> str:
    lines = []
    for table, value in doc.items():
        if table == "tune":
            for name, sub in value.items():
                lines.append(f"[tune.{name}]")
                lines += [f"{k} = {json.dumps(v)}" for k, v in sub.items()]
            continue
        lines.append(f"[{table}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in value.items()]
    return "\n".join(lines) + "\n"
