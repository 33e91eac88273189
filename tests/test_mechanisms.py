"""Trigger mechanisms in the closed loop (docs/model.md §4.3-§4.4): periodic, continuous and
dynamic runs beside FT / RT / ST in one compiled program, mixed batches, and refused input."""

from __future__ import annotations

import math

import numpy as np
import pytest

import masctl
from masctl import mechanisms
from masctl.experiments.sweep import SweepError, parse_sweep
from masctl.mechanisms import check_timing
from masctl.mechanisms.dynamic import dynamic_theta_bound
from masctl.params import ParameterError, check_value

PERIODIC, DYNAMIC, CONTINUOUS = map(mechanisms.code_of, ("periodic", "dynamic", "continuous"))
SHORT = masctl.paper_scenario(horizon=0.5)  # the start-up fires at every step until ~0.25 s
N = SHORT.n_steps
DT = SHORT.dt
RECORD = ("triggered", "v", "w", "Delta", "eta")
METRICS = ("mae", "mae_true", "triggers", "min_inter_event", "mean_inter_event")
THETA_BOUND = float(dynamic_theta_bound(10.0, DT))

# One batch: (name, batched values); the shared H is the paper's 0.6 (ST) unless set.
RUNS = [
    ("FT", {"H": 0.0}),
    ("RT", {"H": math.inf}),
    ("ST", {}),
    ("periodic-1", {"mechanism": PERIODIC, "trigger_period": DT}),
    ("continuous", {"mechanism": CONTINUOUS}),
    ("periodic-3", {"mechanism": PERIODIC, "trigger_period": 3 * DT}),
    ("periodic-7", {"mechanism": PERIODIC, "trigger_period": 7 * DT}),
    ("periodic-11", {"mechanism": PERIODIC, "trigger_period": 11 * DT}),
    ("dynamic-inf", {"mechanism": DYNAMIC, "trigger_theta": math.inf}),
    ("dynamic-big", {"mechanism": DYNAMIC, "trigger_theta": 1e4}),
    ("dynamic", {"mechanism": DYNAMIC, "trigger_beta": 10.0, "trigger_theta": 0.01}),
    (
        "dynamic-bound",
        {
            "mechanism": DYNAMIC,
            "trigger_beta": 10.0,
            "trigger_theta": THETA_BOUND,
            "trigger_eta0": 0.05,
        },
    ),
]
INDEX = {name: i for i, (name, _) in enumerate(RUNS)}


def batched(runs) -> dict[str, np.ndarray]:
    base = SHORT.default_params()
    names = sorted({"mechanism", *(key for _, values in runs for key in values)})
    return {
        key: np.asarray([values.get(key, float(base[key])) for _, values in runs], np.float64)
        for key in names
    }


@pytest.fixture(scope="module")
def mixed():
    # one seed for all: the runs share their noise, so runs of equal arithmetic are equal
    return masctl.simulate_batch(SHORT, batched(RUNS), seeds=0, record=RECORD)


def metrics_of(result, i) -> dict[str, np.ndarray]:
    return {name: result.metrics[name][i] for name in METRICS}


def test_continuous_fires_at_every_step_and_equals_periodic_one_step(mixed):
    i = INDEX["continuous"]
    fired = mixed.trajectory["triggered"][:, i]
    assert not fired[0].any() and fired[1:].all()  # step 0's update is the initial transmission
    v, w = mixed.trajectory["v"][:, i], mixed.trajectory["w"][:, i]
    np.testing.assert_array_equal(v[1:], w[1:])  # v = w at every step: the held input is w
    np.testing.assert_array_equal(mixed.metrics["triggers"][i], N)
    one = INDEX["periodic-1"]
    np.testing.assert_array_equal(mixed.trajectory["v"][:, one], v)
    for name in METRICS:
        np.testing.assert_array_equal(mixed.metrics[name][one], mixed.metrics[name][i])


def test_periodic_updates_are_ceil_n_over_k(mixed):
    for k in (3, 7, 11):
        i = INDEX[f"periodic-{k}"]
        assert not mixed.diverged[i]
        np.testing.assert_array_equal(mixed.metrics["triggers"][i], math.ceil(N / k))
        steps = np.flatnonzero(mixed.trajectory["triggered"][:, i, 0])
        np.testing.assert_array_equal(steps, np.arange(k, N, k))
        np.testing.assert_allclose(mixed.metrics["min_inter_event"][i], k * DT, rtol=1e-6)
        np.testing.assert_allclose(mixed.metrics["mean_inter_event"][i], k * DT, rtol=1e-6)
        v = mixed.trajectory["v"][:, i]
        held = np.diff(v, axis=0) != 0
        assert not held[np.setdiff1d(np.arange(N - 1), steps - 1)].any()  # v only moves on updates


def test_dynamic_with_theta_to_infinity_is_the_static_threshold(mixed):
    st, inf, big = INDEX["ST"], INDEX["dynamic-inf"], INDEX["dynamic-big"]
    for name in METRICS:  # theta = inf is eq. (10) exactly
        np.testing.assert_array_equal(mixed.metrics[name][inf], mixed.metrics[name][st])
    np.testing.assert_array_equal(mixed.trajectory["v"][:, inf], mixed.trajectory["v"][:, st])
    # theta = 1e4: eta <= eta0 + level * t stays tiny against theta * margin; over 0.5 s the
    # updates agree with ST to within 2% per agent
    ours, static = mixed.metrics["triggers"][big], mixed.metrics["triggers"][st]
    assert np.all(np.abs(ours - static) <= 0.02 * static)


def test_dynamic_trigger_follows_girards_rule_and_keeps_eta_nonnegative(mixed):
    """Replays each recorded decision and eta step in float64 from the recorded w, v, Delta."""
    for name in ("dynamic", "dynamic-bound"):
        i = INDEX[name]
        values = RUNS[i][1]
        beta, theta = values["trigger_beta"], values["trigger_theta"]
        traj = {k: mixed.trajectory[k][:, i].astype(np.float64) for k in RECORD}
        fired = mixed.trajectory["triggered"][:, i]
        eta = traj["eta"]  # after step s's decision and update
        assert (eta >= 0).all() and eta.max() > 0
        # the accumulated budget saves updates against the static rule it is built on
        assert 1 + fired[1:].sum() < 0.9 * mixed.metrics["triggers"][INDEX["ST"]].sum()

        def level(v, Delta):
            return np.where(np.abs(v) < 0.6, Delta * np.abs(v) + 0.08, 0.15)

        decay, gain = math.exp(-beta * DT), -math.expm1(-beta * DT) / beta
        for s in range(1, N):
            v_before, v_after, w, Delta = (
                traj["v"][s - 1],
                traj["v"][s],
                traj["w"][s],
                traj["Delta"][s],
            )
            margin = level(v_before, Delta) - np.abs(w - v_before)
            rule = margin <= -eta[s - 1] / theta
            near = np.abs(margin + eta[s - 1] / theta) < 1e-5
            assert np.all((rule == fired[s]) | near), s
            after = level(v_after, Delta) - np.abs(w - v_after)
            expected = np.maximum(decay * eta[s - 1] + gain * after, 0.0)
            np.testing.assert_allclose(eta[s], expected, rtol=1e-4, atol=1e-7)


def test_mixed_batch_equals_runs_one_by_one_and_never_recompiles(mixed):
    """Each run in a call of its own (two copies: the two-device program of the mixed batch;
    that a run's bits do not depend on the batch or device count is tests/test_runner.py's)."""
    from masctl.engine.runner import _compiled

    for name in ("FT", "ST", "periodic-3", "continuous", "dynamic"):
        i = INDEX[name]
        alone = masctl.simulate_batch(SHORT, batched([RUNS[i]] * 2), seeds=0, record=RECORD)
        for metric in METRICS:
            np.testing.assert_array_equal(alone.metrics[metric][0], mixed.metrics[metric][i])
        np.testing.assert_array_equal(alone.trajectory["v"][:, 0], mixed.trajectory["v"][:, i])
    before = _compiled._cache_size()
    shuffled = [RUNS[i] for i in np.random.default_rng(1).permutation(len(RUNS))]
    changed = [
        (n, {**v, "trigger_period": 5 * DT}) if "periodic" in n else (n, v) for n, v in shuffled
    ]
    masctl.simulate_batch(SHORT, batched(changed), seeds=np.arange(len(RUNS)), record=RECORD)
    masctl.simulate_batch(SHORT, batched(RUNS[3:5]), seeds=0, record=RECORD)
    assert _compiled._cache_size() == before


# --- refused input ------------------------------------------------------------------------------


def test_bad_mechanism_parameters_are_refused_naming_the_parameter():
    M, n = SHORT.n_agents, SHORT.n_states
    for name, value, allowed in [
        ("trigger_beta", -1.0, ">= 0"),
        ("trigger_theta", -0.5, "> 0 or inf"),
        ("trigger_theta", 0.0, "> 0 or inf"),
        ("trigger_eta0", -0.1, ">= 0"),
        ("trigger_period", 0.0, "> 0"),
        ("trigger_period", -0.01, "> 0"),
        ("mechanism", 4.0, "3 (continuous)"),
        ("mechanism", 1.5, "0 (event)"),
    ]:
        with pytest.raises(ParameterError, match=name) as info:
            check_value(name, value, M, n)
        assert allowed in str(info.value)
    base = SHORT.default_params()
    named = masctl.with_overrides(base, {"mechanism": "dynamic"}, M, n)  # --set mechanism=NAME
    assert named["mechanism"] == DYNAMIC
    periodic = {**base, "mechanism": float(PERIODIC)}
    with pytest.raises(ParameterError) as info:
        check_timing(DT, {**periodic, "trigger_period": 0.0125})
    message = str(info.value)
    assert "'trigger_period' = 0.0125" in message and "dt = 0.001" in message
    assert "0.012 s = 12 steps or 0.013 s = 13 steps" in message
    with pytest.raises(ParameterError, match="0.001 s = 1 step"):
        check_timing(DT, {**periodic, "trigger_period": 0.0004})
    check_timing(DT, {**periodic, "trigger_period": 0.003})  # 2.9999999999999996 steps: whole
    check_timing(DT, {**base, "trigger_period": 0.0125})  # not periodic: not read, not checked
    dynamic = {**base, "mechanism": float(DYNAMIC), "trigger_beta": 10.0}
    with pytest.raises(
        ParameterError, match=r"'trigger_theta' = 0.001 s.* = 0.00100502 s \(trigger_beta = 10"
    ):
        check_timing(DT, {**dynamic, "trigger_theta": 0.001})
    check_timing(DT, {**dynamic, "trigger_theta": THETA_BOUND})
    batch = {
        "mechanism": np.array([0.0, 1.0, 1.0]),
        "trigger_period": np.array([0.0125, 0.002, 0.0025]),
    }
    with pytest.raises(ParameterError, match=r"\(run 2\)"):
        masctl.simulate_batch(SHORT, batch)


def test_unknown_trigger_names_suggest_the_closest(capsys):
    from masctl.cli import main
    from masctl.mechanisms import trigger_name

    assert trigger_name("st") == "ST" and trigger_name("Periodic") == "periodic"
    with pytest.raises(ParameterError, match="Did you mean 'periodic'"):
        trigger_name("periodc")
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--trigger", "dynamc"])
    assert info.value.code == 2
    assert "Did you mean 'dynamic'" in capsys.readouterr().err
    assert main(["simulate", "--trigger", "periodic", "--set", "trigger_period=0.0125"]) == 2
    err = capsys.readouterr().err
    assert "trigger_period" in err and "dt = 0.001" in err and "Traceback" not in err
    with pytest.raises(SweepError, match="Did you mean 'continuous'"):
        parse_sweep('[grid]\ntrigger = ["ST", "continous"]\n', "bad.toml")


def test_sweep_files_refuse_bad_periods_and_continuous_period_axes():
    with pytest.raises(SweepError, match=r"\[grid\].*trigger_period' = 0.0025 s \(point 1\)"):
        parse_sweep("[grid.trigger.periodic]\ntrigger_period = [0.002, 0.0025]\n", "bad.toml")
    with pytest.raises(SweepError, match=r"axes.trigger_period.*put it in \[grid\]"):
        parse_sweep(
            '[grid]\ntrigger = ["periodic"]\n[random]\nsamples = 4\n'
            "axes = { trigger_period = { low = 0.001, high = 0.01 } }\n",
            "bad.toml",
        )
    with pytest.raises(SweepError, match="trigger_theta"):
        parse_sweep("[grid.trigger.dynamic]\ntrigger_beta = [10.0]\ntrigger_theta = [0.001]\n")
    with pytest.raises(SweepError, match="also swept"):
        parse_sweep('[grid]\ntrigger = ["ST", "FT"]\nmechanism = [0.0, 1.0]\n')
    with pytest.raises(SweepError, match="also swept"):
        parse_sweep("[grid]\nvarpi1 = [0.1]\n[grid.trigger.ST]\nvarpi1 = [0.2]\n")


def test_sweep_trigger_axis_with_sub_grids():
    spec = parse_sweep(
        "[parameters]\nH = 0.9\n"
        "[grid]\nc1 = [10.0, 20.0]\n"
        "[grid.trigger.periodic]\ntrigger_period = [0.002, 0.004, 0.006]\n"
        "[grid.trigger.dynamic]\ntrigger_beta = [1.0, 10.0]\ntrigger_theta = [0.01, 0.1]\n"
        "[grid.trigger.FT]\n"
        "[grid.trigger.ST]\nvarpi2 = [0.1, 0.3]\n"
    )
    assert spec.n_points == 2 * (3 + 4 + 1 + 2)
    assert spec.columns() == [
        "c1",
        "trigger",
        "trigger_period",
        "trigger_beta",
        "trigger_theta",
        "varpi2",
    ]
    d = spec.design()
    names = list(d.columns["trigger"][:10])
    assert names == ["periodic"] * 3 + ["dynamic"] * 4 + ["FT"] + ["ST"] * 2
    np.testing.assert_array_equal(d.columns["c1"], [10.0] * 10 + [20.0] * 10)
    codes = {"periodic": 1.0, "dynamic": 2.0, "FT": 0.0, "ST": 0.0}
    np.testing.assert_array_equal(d.batched["mechanism"], [codes[t] for t in d.columns["trigger"]])
    np.testing.assert_array_equal(d.batched["H"][:10], [0.9] * 7 + [0.0] + [0.9] * 2)
    np.testing.assert_array_equal(
        d.batched["trigger_period"][:10], [0.002, 0.004, 0.006] + [0.01] * 7
    )
    np.testing.assert_array_equal(d.batched["trigger_beta"][3:7], [1.0, 1.0, 10.0, 10.0])
    np.testing.assert_array_equal(d.batched["trigger_theta"][3:7], [0.01, 0.1, 0.01, 0.1])
    np.testing.assert_array_equal(d.batched["varpi2"][:10], [0.15] * 8 + [0.1, 0.3])
    np.testing.assert_array_equal(d.columns["varpi2"][:10], [0.15] * 8 + [0.1, 0.3])
    # the same parameters and points, one by one, as a plain grid would give them
    part = spec.design(np.array([14, 18]))
    assert list(part.columns["trigger"]) == ["dynamic", "ST"]
    assert part.batched["trigger_theta"][0] == 0.1 and part.batched["varpi2"][1] == 0.1


def test_relaxed_trigger_refuses_other_mechanisms():
    from masctl.model.relaxed import check_relaxable

    base = SHORT.default_params()
    check_relaxable(base)
    check_relaxable({**base, "H": math.inf})
    with pytest.raises(ParameterError, match="'mechanism' = periodic.*event mechanism only"):
        check_relaxable({**base, "mechanism": np.array([0.0, 1.0, 0.0, 0.0])})
