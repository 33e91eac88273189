"""The paper's Section 4 as masctl uses it, against values written out here by hand from the
paper (its Section 4 text and Table 2) and, where the paper is silent or garbled, from our
documented readings (docs/model.md §7, marked [choice]): gains, the known constants Γ̄ and η̄,
faults, the initial state, RBF layout, leader and disturbance terms, the topologies of Fig. 1
and Fig. 3, Table 2 and its ratios. Also checks that the float64 reference's adapter
(tests/test_reference.py), which reads the scenario from masctl, gets these same values, and so
agrees with the reference's own literal configuration (tests/reference.py `paper_cfg`).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference import paper_cfg
from test_reference import cfg_for

import masctl
from masctl import plants
from masctl.model import paper
from masctl.model.clock import sinusoids
from masctl.model.scenario import PAPER_HORIZON
from masctl.model.topology import LEADER, figure1_example, switching_tables
from masctl.params import default_params, parameter_names, spec_of

INF = math.inf

#: Section 4, "the initial values of the design parameter": c_{i1} = 15, c_{i2} = 20,
#: a_{i1} = 100, a_{i2} = 1, ν_{i,1} = ν_{i,2} = 15, ρ̄ = 0.05, h_{i,1} = 5, h_{i,2} = 8,
#: h_ϕ = 12, h_r = 4, γ_θ{i,1} = 0.15 (agents 1-3; agent 4 [choice] the same),
#: γ_θ{i,2} = 0.08, γ_r = 0.008, ϖ̄_{i,1} = 0.08, ϖ̄_{i,2} = 0.15, H = 0.6, g = 0.005;
#: Δ(0) = 0.5. [choice]: γ_ϕ = 0.15 (not given), Γ̄ = 0.34 for agent 1 and 1 for the others,
#: η̄ = 0.5 (the faults' gain and efficiency read as known constants).
GAINS = {
    "c1": 15.0,
    "c2": 20.0,
    "filter_a1": 100.0,
    "filter_a2": 1.0,
    "nu1": 15.0,
    "nu2": 15.0,
    "rho_bar": 0.05,
    "h1": 5.0,
    "h2": 8.0,
    "h_phi": 12.0,
    "h_r": 4.0,
    "gamma_theta1": 0.15,
    "gamma_theta2": 0.08,
    "gamma_phi": 0.15,
    "gamma_r": 0.008,
    "varpi1": 0.08,
    "varpi2": 0.15,
    "H": 0.6,
    "g": 0.005,
    "Delta0": 0.5,
    "Gamma_bar": [0.34, 1.0, 1.0, 1.0],
    "eta_bar": 0.5,
    "observer": 1.0,
}
#: y^f = ι_{1,1} for t <= 15 s, 0.34 ι_{1,1} + 0.28 sin(t) after (follower 1 only);
#: u_i = v_i for t <= 10 s, 0.5 v_i + 0.5 sin(t) after (every follower).
FAULTS = {
    "sensor_onset": [15.0, INF, INF, INF],
    "sensor_gain": [0.34, 1.0, 1.0, 1.0],
    "sensor_bias": [0.28, 0.0, 0.0, 0.0],
    "actuator_onset": [10.0, 10.0, 10.0, 10.0],
    "actuator_efficiency": [0.5, 0.5, 0.5, 0.5],
    "actuator_bias": [0.5, 0.5, 0.5, 0.5],
}
#: ι_1(0) = [0.2, 0.2], ι_2(0) = [0.15, 0.2], ι_3(0) = [0.1, 0.3], ι_4(0) = [0.15, 0.3]
#: ([choice] signs as printed); θ̂(0) = 0.05 every weight [choice], ϕ̂(0) = 0.1, r̂(0) = 0.1.
IOTA0 = [[0.2, 0.2], [0.15, 0.2], [0.1, 0.3], [0.15, 0.3]]
#: Φ: ζ = 2, seven nodes, centres [choice] -3, ..., 3.
CENTERS, WIDTH = [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0], 2.0
#: Fig. 3: the leader feeds follower 1, follower 1 feeds 2, 3, 4; a_21 = 1, a_31 = a_41 = -1
#: before the switch at t = 19 s, a_21 = -1, a_31 = 1, a_41 = -1 after [choice: signs].
MODES = [
    (0.0, {(1, 0): 1.0, (2, 0): -1.0, (3, 0): -1.0}, [1.0, 1.0, -1.0, -1.0]),
    (19.0, {(1, 0): -1.0, (2, 0): 1.0, (3, 0): -1.0}, [1.0, -1.0, 1.0, -1.0]),
]
#: Table 2 (follower 1) and the no-observer MAE of Section 4.2.
TABLE2 = {
    "FT": (1295, 0.012613),
    "RT": (2339, 0.012056),
    "ST": (1407, 0.011986),
    "ST-no-observer": (None, 0.014141),
}


def test_registry_defaults_are_the_papers_gains():
    defaults = default_params(4, 2)
    for name, value in GAINS.items():
        np.testing.assert_array_equal(np.broadcast_to(defaults[name], (4,)), value, err_msg=name)
    neutral = {"sensor_gain": 1.0, "sensor_bias": 0.0, "actuator_efficiency": 1.0}
    for name, value in (neutral | {"actuator_bias": 0.0}).items():
        assert defaults[name] == value, name  # fault magnitudes come from the scenario
    # every registry value that claims to be the paper's is one of the values above
    claimed = [n for n in parameter_names(2) if spec_of(n, 2).paper]
    assert set(claimed) <= set(GAINS), set(claimed) - set(GAINS)


def test_paper_scenario_is_section_4():
    scn = masctl.paper_scenario()
    assert (scn.n_agents, scn.n_states, scn.horizon, scn.dt) == (4, 2, 30.0, 1e-3)
    assert scn.integrator == "rk4" and scn.noise_amplitude == 0.05
    np.testing.assert_array_equal(scn.initial_state, IOTA0)
    assert (scn.theta0, scn.phi_hat0, scn.r_hat0) == (0.05, 0.1, 0.1)
    assert list(scn.rbf_centers) == CENTERS and scn.rbf_width == WIDTH
    for name, value in FAULTS.items():
        assert list(getattr(scn.faults, name)) == value, name
    assert scn.faults.bias_frequency == 1.0  # sin(t)
    params = scn.default_params()
    for name in ("sensor_gain", "sensor_bias", "actuator_efficiency", "actuator_bias"):
        np.testing.assert_array_equal(params[name], FAULTS[name])
    for name, value in GAINS.items():
        np.testing.assert_array_equal(np.broadcast_to(params[name], (4,)), value, err_msg=name)


def test_leader_disturbance_and_nonlinearity_are_the_papers():
    """y_d = 0.8 sin t + 0.2 sin 3t; d_1 = 0.8 sin 2t + 0.1 sin 5t; d_2 = 0.4 cos 1.2t +
    0.1 cos 4t; f_1 = 0, f_2 = -ι_1 exp(-ι_1) - 0.5 ι_2 [choice: signs]."""
    scn = masctl.paper_scenario()
    t = np.linspace(0.0, 30.0, 301)
    with jax.enable_x64(True):
        tt = jnp.asarray(t, jnp.float64)
        y_d, y_d_rate = (np.asarray(a) for a in sinusoids(scn.leader, tt))
        d1 = np.asarray(sinusoids(scn.disturbance_terms(0), tt)[0])
        d2 = np.asarray(sinusoids(scn.disturbance_terms(1), tt)[0])
    np.testing.assert_allclose(y_d, 0.8 * np.sin(t) + 0.2 * np.sin(3 * t), atol=1e-12)
    np.testing.assert_allclose(y_d_rate, 0.8 * np.cos(t) + 0.6 * np.cos(3 * t), atol=1e-12)
    np.testing.assert_allclose(d1, 0.8 * np.sin(2 * t) + 0.1 * np.sin(5 * t), atol=1e-12)
    np.testing.assert_allclose(d2, 0.4 * np.cos(1.2 * t) + 0.1 * np.cos(4 * t), atol=1e-12)
    iota = [jnp.asarray([0.2, -0.7, 1.3]), jnp.asarray([0.5, 0.1, -2.0])]
    f1, f2 = (np.asarray(f) for f in plants.get("paper").nonlinearity(iota))
    x1, x2 = (np.asarray(i) for i in iota)
    np.testing.assert_array_equal(f1, 0.0)
    np.testing.assert_allclose(f2, -x1 * np.exp(-x1) - 0.5 * x2, rtol=1e-6)


def test_topologies_are_figure_1_and_figure_3():
    tables = switching_tables(masctl.paper_scenario().topology)
    np.testing.assert_array_equal(tables.starts, [m[0] for m in MODES])
    for k, (_, edges, gains) in enumerate(MODES):
        A, lw = masctl.paper_scenario().topology[k].arrays()
        np.testing.assert_array_equal(lw, [1.0, 0.0, 0.0, 0.0])
        expected = np.zeros((4, 4))
        for (i, j), a in edges.items():
            expected[i, j] = a
        np.testing.assert_array_equal(A, expected)
        np.testing.assert_array_equal(tables.gains[k], gains)
        np.testing.assert_array_equal(tables.targets[k], gains)  # a_i κ_{p(i)}, κ_1 = 1
        np.testing.assert_array_equal(tables.parents[k], [4, 0, 0, 0])  # leader encoded as M
    # Fig. 1: l = [1, 1, 0, 0]; a_31 = 1, a_32 = -3, a_41 = 3, a_42 = -1
    A, lw = figure1_example()
    expected = np.zeros((4, 4))
    expected[2, 0], expected[2, 1], expected[3, 0], expected[3, 1] = 1.0, -3.0, 3.0, -1.0
    np.testing.assert_array_equal(A, expected)
    np.testing.assert_array_equal(lw, [1.0, 1.0, 0.0, 0.0])
    h = masctl.hierarchy(A, lw)
    np.testing.assert_array_equal(h.gains, [1.0, 1.0, -3.0, 3.0])  # "a = [1, 1, -3, 3]"
    np.testing.assert_array_equal(h.parents, [LEADER, LEADER, 1, 0])
    assert h.groups == ((0, 1, 3), (2,))  # X1 = {y_d, x1, x2, x4}, X2 = {x3}


def test_table2_mechanisms_and_ratios():
    assert {k: (v["triggers"], v["mae"]) for k, v in paper.TABLE2.items()} == TABLE2
    assert paper.MECHANISM_H == {"FT": 0.0, "RT": INF, "ST": 0.6}
    assert [(d.name, d.H, d.observer) for d in paper.DESIGNS] == [
        ("FT", 0.0, 1.0),
        ("RT", INF, 1.0),
        ("ST", 0.6, 1.0),
        ("ST-no-observer", 0.6, 0.0),
    ]
    stated = {r.key: r.paper_stated for r in paper.RATIOS}
    assert stated["st_vs_rt_triggers"] == 39.8  # "reduces the triggering count by 39.8 %"
    assert stated["st_vs_ft_mae"] == 5.0  # "decreases the average tracking error by 5.0 %"
    assert stated["observer_vs_none_mae"] == 15.2  # "reduces the average tracking error by 15.2 %"
    # the stated ratios follow from the table to the paper's rounding
    assert 100 * (2339 - 1407) / 2339 == pytest.approx(39.8, abs=0.05)
    assert 100 * (0.012613 - 0.011986) / 0.012613 == pytest.approx(5.0, abs=0.05)
    assert 100 * (0.014141 - 0.011986) / 0.014141 == pytest.approx(15.2, abs=0.05)
    assert PAPER_HORIZON == 30.0 == masctl.paper_scenario().horizon


def test_reference_adapter_gets_the_papers_values():
    """`cfg_for` reads topology tables, gains and faults from masctl; they must be the values
    above and the reference's own literal paper configuration."""
    scn = masctl.paper_scenario()
    cfg = cfg_for(scn, scn.default_params())
    literal = paper_cfg(noise_amplitude=0.05)
    assert set(cfg) == set(literal)
    for key in literal:
        np.testing.assert_array_equal(np.asarray(cfg[key]), np.asarray(literal[key]), err_msg=key)
    assert cfg["mode_starts"] == [0.0, 19.0]
    assert cfg["gains"] == [m[2] for m in MODES] and cfg["targets"] == [m[2] for m in MODES]
    assert cfg["parents"] == [[-1, 0, 0, 0], [-1, 0, 0, 0]]
    for key, value in FAULTS.items():
        assert list(cfg[key]) == value, key
    assert [cfg["c"], cfg["nu"], cfg["h"]] == [[15.0, 20.0], [15.0, 15.0], [5.0, 8.0]]
    np.testing.assert_array_equal(cfg["gamma_theta"], [[0.15, 0.08]] * 4)
    assert cfg["Gamma_bar"] == GAINS["Gamma_bar"] and cfg["eta_bar"] == [0.5] * 4
    np.testing.assert_array_equal(cfg["iota0"], IOTA0)
    assert cfg["centers"] == CENTERS and cfg["width"] == WIDTH


def test_the_numpy_ports_values_are_these():
    """`benchmarks/numpy_baseline.py`, the NumPy port that masctl's speed is measured against,
    writes the paper's values out on its own; they must be the ones above, or the speed-up
    would compare two models."""
    from test_numpy_baseline import baseline

    port = baseline.PAPER_PARAMS
    for name, value in GAINS.items():
        np.testing.assert_array_equal(np.asarray(port[name], np.float64), value, err_msg=name)
