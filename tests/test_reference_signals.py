"""Recorded signals against the float64 reference (tests/reference.py), beyond the paper case
of tests/test_reference.py: the true lumped disturbance ``D_true`` (what Fig. 6 draws against the
observer's estimate) through both faults and the switch, with RBF centres that are not
symmetric about 0, and every state's error z of a three-state plant."""

from __future__ import annotations

import numpy as np
from reference import reference_run
from test_reference import cfg_for, early_events_scenario

import masctl
from masctl.engine.noise import draw_noise

#: Centres not symmetric about 0: with the paper's -3..3 a sign slip in (π - ς_j) only
#: relabels the nodes and changes nothing.
SHIFTED_CENTERS = (-2.5, -1.5, -0.5, 0.5, 1.5, 2.5, 3.5)


def test_recorded_lumped_disturbance_matches_the_reference():
    """D = dπ/dt - π_{k+1} - F: through the actuator fault, the sensor fault (whose bias rate
    enters dπ₁/dt) and the switch; and the metrics, summed over four noise blocks."""
    scenario = early_events_scenario(
        integrator="euler", rbf_centers=SHIFTED_CENTERS, noise_block=64
    )
    params = scenario.default_params()
    record = ("D_true", "triggered", "tau1")
    ours = masctl.simulate(scenario, params, seed=2, x64=True, record=record)
    noise = draw_noise(scenario, 2, dtype=np.float64)
    ref = reference_run(cfg_for(scenario, params), noise, scenario.n_steps, "euler")
    np.testing.assert_array_equal(ours.trajectory["triggered"], ref["triggered"])
    np.testing.assert_allclose(ours.trajectory["tau1"], ref["tau1"], rtol=0, atol=1e-6)
    D_ours = ours.trajectory["D_true"]  # (steps, n, M)
    D_ref = ref["D_true"].transpose(0, 2, 1)
    assert np.abs(D_ref).max() > 1.0  # the start-up and the faults move it: not a zero check
    for k in range(scenario.n_states):
        # the held input enters D_n: |v| ~ 1e2 at start-up, so tolerances scale per state
        scale = np.abs(D_ref[:, k]).max()
        np.testing.assert_allclose(D_ours[:, k], D_ref[:, k], rtol=0, atol=1e-6 * scale)
    sensor = int(0.12 / scenario.dt) + 1  # after the sensor fault of agent 1: its bias rate
    np.testing.assert_allclose(D_ours[sensor:, 0, 0], D_ref[sensor:, 0, 0], rtol=1e-7, atol=1e-9)
    for name in ("mae", "mae_true", "min_inter_event", "mean_inter_event"):
        np.testing.assert_allclose(ours.metrics[name], ref["metrics"][name], rtol=1e-7)
    np.testing.assert_array_equal(ours.metrics["triggers"], ref["metrics"]["triggers"])


def test_three_state_errors_match_the_reference():
    """z_{i,k} of every state k = 1..3 (the middle state's compensation δ₂ couples to both
    neighbours, eq. 15), step by step over 0.1 s."""
    base = masctl.paper_scenario()
    initial = tuple(row + (0.1,) for row in base.initial_state)
    scenario = base.replace(initial_state=initial, horizon=0.1, integrator="euler")
    params = masctl.with_overrides(scenario.default_params(), {"c3": 20.0}, 4, 3)
    ours = masctl.simulate(scenario, params, seed=1, x64=True, record=("z", "triggered"))
    noise = draw_noise(scenario, 1, dtype=np.float64)
    ref = reference_run(cfg_for(scenario, params), noise, scenario.n_steps, "euler")
    steps = 60  # before the chattering amplifies rounding
    np.testing.assert_array_equal(ours.trajectory["triggered"][:steps], ref["triggered"][:steps])
    z_ref = ref["z"].transpose(0, 2, 1)[:steps]  # (steps, n, M)
    scale = np.abs(z_ref).max(axis=(0, 2), keepdims=True)
    np.testing.assert_allclose(ours.trajectory["z"][:steps] / scale, z_ref / scale, atol=1e-7)
