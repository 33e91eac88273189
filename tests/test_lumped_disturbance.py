"""The recorded true lumped disturbance (``D_true``, what Fig. 6 draws against the observer's
estimate) against the float64 reference's D = dπ/dt - π_{k+1} - F (tests/reference.py),
through the actuator fault, the sensor fault (whose bias rate enters dπ₁/dt) and the switch."""

from __future__ import annotations

import numpy as np
from reference import reference_run
from test_reference import cfg_for, early_events_scenario

import masctl
from masctl.noise import draw_noise


def test_recorded_lumped_disturbance_matches_the_reference():
    scenario = early_events_scenario(integrator="euler")
    params = scenario.default_params()
    ours = masctl.simulate(scenario, params, seed=2, x64=True, record=("D_true", "triggered"))
    noise = draw_noise(scenario, 2, dtype=np.float64)
    ref = reference_run(cfg_for(scenario, params), noise, scenario.n_steps, "euler")
    np.testing.assert_array_equal(ours.trajectory["triggered"], ref["triggered"])
    D_ours = ours.trajectory["D_true"]  # (steps, n, M)
    D_ref = ref["D_true"].transpose(0, 2, 1)
    assert np.abs(D_ref).max() > 1.0  # the start-up and the faults move it: not a zero check
    for k in range(scenario.n_states):
        # the held input enters D_n: |v| ~ 1e2 at start-up, so tolerances scale per state
        scale = np.abs(D_ref[:, k]).max()
        np.testing.assert_allclose(D_ours[:, k], D_ref[:, k], rtol=0, atol=1e-6 * scale)
    sensor = int(0.12 / scenario.dt) + 1  # after the sensor fault of agent 1: its bias rate
    np.testing.assert_allclose(D_ours[sensor:, 0, 0], D_ref[sensor:, 0, 0], rtol=1e-7, atol=1e-9)
