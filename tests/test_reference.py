"""The JAX step function against the slow, literal float64 loop in tests/reference.py."""

import math

import numpy as np
import pytest
from reference import reference_run

import masctl
from masctl.engine.noise import draw_noise
from masctl.model.topology import TopologyMode, switching_tables

RECORD = ("tau1", "v", "w", "Delta", "triggered", "iota", "D_hat")


def cfg_for(scenario, params):
    """The reference's configuration for a masctl scenario and parameter set."""
    tables = switching_tables(scenario.topology)
    M = scenario.n_agents
    parents = np.where(tables.parents == M, -1, tables.parents)
    per_agent = {k: np.broadcast_to(np.asarray(v, float), (M,)) for k, v in params.items()}
    n = scenario.n_states
    f = scenario.faults
    return dict(
        M=M,
        n=n,
        dt=scenario.dt,
        mode_starts=list(tables.starts),
        parents=parents.tolist(),
        gains=tables.gains.tolist(),
        targets=tables.targets.tolist(),
        c=[float(params[f"c{k}"]) for k in range(1, n + 1)],
        nu=[float(params[f"nu{k}"]) for k in range(1, n + 1)],
        h=[float(params[f"h{k}"]) for k in range(1, n + 1)],
        gamma_theta=np.stack([per_agent[f"gamma_theta{k}"] for k in range(1, n + 1)], 1),
        **{
            k: float(params[k])
            for k in (
                "filter_a1",
                "filter_a2",
                "rho_bar",
                "h_phi",
                "h_r",
                "gamma_phi",
                "gamma_r",
                "varpi1",
                "varpi2",
                "H",
                "g",
                "Delta0",
            )
        },
        Gamma_bar=list(per_agent["Gamma_bar"]),
        eta_bar=list(per_agent["eta_bar"]),
        observer=bool(params["observer"]),
        centers=list(scenario.rbf_centers),
        width=scenario.rbf_width,
        sensor_onset=list(f.sensor_onset),
        actuator_onset=list(f.actuator_onset),
        sensor_gain=list(per_agent["sensor_gain"]),
        sensor_bias=list(per_agent["sensor_bias"]),
        actuator_efficiency=list(per_agent["actuator_efficiency"]),
        actuator_bias=list(per_agent["actuator_bias"]),
        noise_amplitude=scenario.noise_amplitude,
        plant=scenario.plant,
        iota0=np.asarray(scenario.initial_state),
        theta0=scenario.theta0,
        phi_hat0=scenario.phi_hat0,
        r_hat0=scenario.r_hat0,
    )


def compare(scenario, overrides=(), seed=3):
    params = masctl.with_overrides(
        scenario.default_params(), dict(overrides), scenario.n_agents, scenario.n_states
    )
    ours = masctl.simulate(scenario, params, seed=seed, x64=True, record=RECORD)
    noise = draw_noise(scenario, seed, dtype=np.float64) if scenario.noise_amplitude else None
    ref = reference_run(cfg_for(scenario, params), noise, scenario.n_steps, scenario.integrator)
    return ours, ref


def early_events_scenario(**changes):
    """The paper case with faults at 0.08 s / 0.12 s and the switch at 0.15 s (short runs)."""
    base = masctl.paper_scenario()
    modes = tuple(
        TopologyMode.from_arrays(t, m.adjacency, m.leader_weights)
        for t, m in zip((0.0, 0.15), base.topology)
    )
    faults = masctl.Faults.paper(4)
    faults = masctl.Faults(
        sensor_onset=(0.12,) + faults.sensor_onset[1:],
        actuator_onset=(0.08,) * 4,
        sensor_gain=faults.sensor_gain,
        sensor_bias=faults.sensor_bias,
        actuator_efficiency=faults.actuator_efficiency,
        actuator_bias=faults.actuator_bias,
    )
    return base.replace(topology=modes, faults=faults, horizon=0.25, **changes)


def test_paper_start_matches_reference_step_by_step():
    scenario = masctl.paper_scenario(horizon=0.3)
    ours, ref = compare(scenario)
    # Identical trigger decisions on this stretch, continuous signals to rounding.
    np.testing.assert_array_equal(ours.trajectory["triggered"], ref["triggered"])
    np.testing.assert_allclose(ours.trajectory["tau1"], ref["tau1"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.trajectory["Delta"], ref["Delta"], rtol=1e-10)
    # w is steep (|w| ~ 1e2, tanh(z α / ρ̄)): rounding moves the held v by ~1e-5 and the plant
    # by ~1e-7 on this stretch; a structural slip moves it by orders of magnitude more.
    np.testing.assert_allclose(ours.trajectory["iota"], ref["iota"].transpose(0, 2, 1), atol=1e-6)
    np.testing.assert_allclose(ours.trajectory["D_hat"], ref["Dhat"].transpose(0, 2, 1), atol=1e-7)
    scale = np.abs(ref["w"]).max()
    np.testing.assert_allclose(ours.trajectory["w"], ref["w"], atol=1e-6 * scale)
    np.testing.assert_array_equal(ours.metrics["triggers"], ref["metrics"]["triggers"])


@pytest.mark.parametrize(
    "mechanism,observer,integrator",
    [("FT", 1.0, "rk4"), ("RT", 1.0, "rk4"), ("ST", 0.0, "rk4"), ("ST", 1.0, "euler")],
)
def test_faults_switch_and_mechanisms_match_reference(mechanism, observer, integrator):
    scenario = early_events_scenario(integrator=integrator)
    ours, ref = compare(scenario, {"H": masctl.mechanism_H(mechanism), "observer": observer})
    # Through the actuator fault (0.08 s), the sensor fault (0.12 s) and the switch (0.2 s),
    # every trigger decision is the reference's. The onsets lie on the time grid, so this also
    # checks that each RK4 stage sees a fault exactly when the reference's float64 instant
    # s·dt + offset·dt is past the onset (before the switch table, a fused multiply-add in the
    # compiled time moved one stage and the runs parted by ~1e-3).
    np.testing.assert_array_equal(ours.trajectory["triggered"], ref["triggered"])
    before = int(0.12 / scenario.dt)
    np.testing.assert_allclose(
        ours.trajectory["tau1"][:before], ref["tau1"][:before], rtol=0, atol=1e-9
    )
    # After the sensor-fault jump the steep w (tanh(z α / ρ̄), |w| ~ 1e2) amplifies rounding
    # (measured: |Δτ| <= 1e-6 by 0.25 s without the observer).
    np.testing.assert_allclose(ours.trajectory["tau1"], ref["tau1"], rtol=0, atol=1e-5)
    m, r = ours.metrics, ref["metrics"]
    for name in ("mae", "mae_true", "mean_inter_event", "min_inter_event"):
        np.testing.assert_allclose(m[name], r[name], rtol=1e-5, err_msg=name)
    np.testing.assert_array_equal(m["triggers"], r["triggers"])
    assert not ours.diverged


def test_three_states_match_reference():
    base = masctl.paper_scenario()
    initial = tuple(row + (0.1,) for row in base.initial_state)
    scenario = base.replace(initial_state=initial, horizon=0.15, noise_amplitude=0.0)
    ours, ref = compare(scenario, {"c3": 20.0})
    np.testing.assert_allclose(ours.metrics["mae"], ref["metrics"]["mae"], rtol=1e-3)
    np.testing.assert_allclose(
        ours.metrics["triggers"], ref["metrics"]["triggers"], rtol=0.03, atol=2
    )


def test_manipulator_plant_matches_reference():
    """The single-link manipulator (docs/model.md §1.2) against the reference's own f_n; the
    reference with the paper's f_n differs (the comparison sees the plant)."""
    scenario = masctl.paper_scenario(
        plant="manipulator", horizon=0.1, noise_amplitude=0.0, integrator="euler"
    )
    ours, ref = compare(scenario)
    np.testing.assert_allclose(ours.metrics["mae"], ref["metrics"]["mae"], rtol=1e-6)
    np.testing.assert_array_equal(ours.metrics["triggers"], ref["metrics"]["triggers"])
    cfg = dict(cfg_for(scenario, scenario.default_params()), plant="paper")
    paper = reference_run(cfg, None, scenario.n_steps)["metrics"]["mae"]
    assert not np.allclose(paper, ref["metrics"]["mae"], rtol=1e-6)


def test_reference_is_sensitive_to_a_structural_slip():
    """The comparison can fail: flipping one sign of eq. (15) moves the metrics visibly."""
    scenario = masctl.paper_scenario(horizon=0.3, noise_amplitude=0.0)
    params = scenario.default_params()
    cfg = cfg_for(scenario, params)
    slipped = dict(cfg, Gamma_bar=[-g for g in cfg["Gamma_bar"]])
    a = reference_run(cfg, None, scenario.n_steps)["metrics"]["mae"]
    b = reference_run(slipped, None, scenario.n_steps)["metrics"]["mae"]
    assert not np.allclose(a, b, rtol=1e-3)
    assert math.isfinite(a[0])


def sampled_structure(seed):
    """A random signed 5-agent tree (`networks.tree`; seeds 2, 3 and 7 have two or more parent
    agents and mixed signs: one program for all), a sensor fault on a sampled agent at a
    sampled instant, actuator faults at sampled onsets per agent, a sampled initial state."""
    from masctl.model import networks

    rng = np.random.default_rng(seed)
    agent = int(rng.integers(5))
    one = np.eye(5)[agent]
    faults = masctl.Faults(
        sensor_onset=tuple(np.where(one > 0, rng.uniform(0.03, 0.1), 9.0)),
        actuator_onset=tuple(rng.uniform(0.02, 0.14, 5)),
        sensor_gain=tuple(1.0 - 0.66 * one),
        sensor_bias=tuple(0.28 * one),
        actuator_efficiency=(0.5,) * 5,
        actuator_bias=(0.5,) * 5,
    )
    return masctl.Scenario(
        topology=(networks.tree(5, seed),),
        initial_state=tuple(map(tuple, rng.uniform(0.05, 0.3, (5, 2)))),
        faults=faults,
        horizon=0.15,
    ).validated()


def test_sampled_networks_and_fault_placements_match_reference():
    """Three sampled networks with sampled fault placements, onsets and initial states run as
    one compiled program (their structure is traced data), and each matches the float64
    reference: every trigger decision, the tracking error and the metrics as in the test of
    faults and the switch above."""
    from masctl.engine.runner import _compiled

    sizes = []
    for seed in (2, 3, 7):
        scenario = sampled_structure(seed)
        ours, ref = compare(scenario)
        sizes.append(_compiled._cache_size())
        np.testing.assert_array_equal(ours.trajectory["triggered"], ref["triggered"])
        np.testing.assert_allclose(ours.trajectory["tau1"], ref["tau1"], rtol=0, atol=1e-5)
        m, r = ours.metrics, ref["metrics"]
        for name in ("mae", "mae_true", "mean_inter_event", "min_inter_event"):
            np.testing.assert_allclose(m[name], r[name], rtol=1e-5, err_msg=f"{seed}: {name}")
        np.testing.assert_array_equal(m["triggers"], r["triggers"])
    assert sizes[1:] == sizes[:1] * 2  # the second and third compiled nothing
