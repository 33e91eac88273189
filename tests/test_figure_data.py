"""The numbers each figure draws (read back from the figure's artists, `SavedFigure.axes`):
the paper's figures as `masctl reproduce` composes them, the figures of ``simulate --plot`` and
the topology drawings, checked against the signals they should show.

The trajectory batches are synthetic (distinct random arrays per design and signal, no
simulation), so a figure that draws the wrong design, agent, state or signal, or zeros, fails.
"""

from __future__ import annotations

import numpy as np
import pytest

import masctl
from masctl.analysis import plots
from masctl.engine.runner import BatchResult, RunResult
from masctl.experiments.reproduce.figures import FIGURES, TRAJECTORY_SIGNALS, figures
from masctl.model.paper import DESIGNS
from masctl.model.topology import LEADER, TopologyMode

STEPS = 60


def _scenario():
    """The paper case at 0.06 s with its events moved inside: actuator fault 0.02 s, sensor
    fault of agent 1 at 0.03 s, topology switch at 0.04 s."""
    base = masctl.paper_scenario()
    modes = tuple(
        TopologyMode.from_arrays(t, m.adjacency, m.leader_weights)
        for t, m in zip((0.0, 0.04), base.topology)
    )
    f = masctl.Faults.paper(4)
    faults = masctl.Faults(
        (0.03,) + f.sensor_onset[1:],
        (0.02,) * 4,
        f.sensor_gain,
        f.sensor_bias,
        f.actuator_efficiency,
        f.actuator_bias,
    )
    return base.replace(topology=modes, faults=faults, horizon=STEPS * base.dt)


def _signal(rng, name, batch, M, n):
    if name == "triggered":
        return rng.random((STEPS, batch, M)) < 0.2
    if name in ("D_hat", "D_true"):
        return rng.normal(size=(STEPS, batch, n, M))
    return rng.normal(size=(STEPS, batch, M))


def expected_gaps(triggered, dt):
    """(instants, gaps) of the updates after the first, written out: the initial transmission
    at t = 0 counts, a re-trigger at step 0 adds no gap."""
    instants = [0.0]
    for s in range(len(triggered)):
        if triggered[s] and s * dt != instants[-1]:
            instants.append(s * dt)
    return np.asarray(instants[1:]), np.diff(instants)


def line(ax, word):
    """The one line on ``ax`` whose legend label contains ``word``."""
    found = [ln for ln in ax.lines if word in ln.label]
    assert len(found) == 1, (word, [ln.label for ln in ax.lines])
    return found[0]


def assert_line(ax, word, x, y):
    drawn = line(ax, word)
    np.testing.assert_array_equal(drawn.x, x, err_msg=word)
    np.testing.assert_array_equal(drawn.y, y, err_msg=word)
    return drawn


def assert_stems(ax, instants, gaps):
    """The vertical lines of an inter-event panel: one stem per update, height = the gap."""
    (segments,) = ax.segments.values()
    np.testing.assert_allclose(segments[:, 0, 0], instants, rtol=0, atol=1e-12)
    np.testing.assert_allclose(segments[:, 1, 0], instants, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(segments[:, 0, 1], 0.0)
    np.testing.assert_allclose(segments[:, 1, 1], gaps, rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def paper_figures(tmp_path_factory):
    """`masctl.experiments.reproduce.figures` on a synthetic seed-0 batch (designs in `DESIGNS`
    order)."""
    scenario = _scenario()
    M, n = scenario.n_agents, scenario.n_states
    rng = np.random.default_rng(7)
    B = len(DESIGNS)
    trajectory = {name: _signal(rng, name, B, M, n) for name in TRAJECTORY_SIGNALS}
    time = np.arange(STEPS) * scenario.dt
    metrics = {
        d.name: {
            "triggers": rng.integers(10, 500, size=(2, M)).astype(float),
            "mae": rng.uniform(0.01, 0.02, size=(2, M)),
        }
        for d in DESIGNS
    }
    out = tmp_path_factory.mktemp("figures")
    saved = figures(out, scenario, BatchResult({}, trajectory, time), metrics)
    by_name = {name: next(p for p in saved if p.name == file) for name, file in FIGURES.items()}
    index = {d.name: k for k, d in enumerate(DESIGNS)}
    return scenario, trajectory, time, metrics, by_name, index


def test_every_paper_figure_is_written_once(paper_figures):
    *_, by_name, _ = paper_figures
    assert len(set(by_name.values())) == len(FIGURES)
    for path in by_name.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_observer_figure_draws_the_true_disturbance_and_the_estimate(paper_figures):
    """Fig. 6: panel (agent i, state k) shows D_{i,k} and D̂_{i,k} of the ST design."""
    scenario, tr, time, _, figs, index = paper_figures
    M, n, st = scenario.n_agents, scenario.n_states, index["ST"]
    axes = figs["observer"].axes
    assert len(axes) == M * n
    for i in range(M):
        for k in range(n):
            ax = axes[i * n + k]  # row-major grid: agents down, states across
            assert ax.ylabel.startswith(f"$D_{{{i + 1},{k + 1}}}$")
            assert_line(ax, "true", time, tr["D_true"][:, st, k, i])
            assert_line(ax, "estimate", time, tr["D_hat"][:, st, k, i])


def test_outputs_figure(paper_figures):
    """Fig. 4: every follower's ι_{i,1}, ±y_d and the measured output of the faulty sensor."""
    scenario, tr, time, _, figs, index = paper_figures
    st = index["ST"]
    (ax,) = figs["outputs"].axes
    assert_line(ax, "leader", time, tr["y_d"][:, st, 0])
    assert_line(ax, "$-y_d$", time, -tr["y_d"][:, st, 0])
    for i in range(scenario.n_agents):
        assert_line(ax, f"follower {i + 1}: $y", time, tr["y"][:, st, i])
    assert_line(ax, "measured", time, tr["y_measured"][:, st, 0])  # agent 1's sensor fails


def test_tracking_error_and_control_figures(paper_figures):
    """Fig. 5 (τ_{i,1} per follower) and Figs. 7-10 (w_i and the held v_i) of ST."""
    scenario, tr, time, _, figs, index = paper_figures
    st = index["ST"]
    axes = figs["tracking_errors"].axes
    for i in range(scenario.n_agents):
        assert_line(axes[i], "tau", time, tr["tau1"][:, st, i])
        for ax in figs[f"control_follower{i + 1}"].axes:
            assert_line(ax, "continuous law", time, tr["w"][:, st, i])
            held = assert_line(ax, "held input", time, tr["v"][:, st, i])
            assert held.drawstyle == "steps-post"  # a held input is a staircase


def test_inter_event_figures(paper_figures):
    """Figs. 11-16: one stem per update at its instant, as high as the gap since the previous
    update; ST for every follower, RT and FT for follower 1; counts from every seed's metrics."""
    scenario, tr, _, metrics, figs, index = paper_figures
    cases = [(f"inter_event_follower{i + 1}", "ST", i) for i in range(scenario.n_agents)]
    cases += [("inter_event_follower1_RT", "RT", 0), ("inter_event_follower1_FT", "FT", 0)]
    for name, design, agent in cases:
        (ax,) = figs[name].axes
        instants, gaps = expected_gaps(tr["triggered"][:, index[design], agent], scenario.dt)
        assert_stems(ax, instants, gaps)
        count = int(metrics[design]["triggers"][0, agent])
        assert f"({count} updates" in ax.title and f"under {design}" in ax.title, ax.title


def test_tau11_comparisons(paper_figures):
    """Fig. 17: τ_{1,1} under ST, FT, RT and their differences to ST; Fig. 18: with and
    without the observer, each labelled with its design's MAE."""
    _, tr, time, metrics, figs, index = paper_figures

    def tau11(design):
        return tr["tau1"][:, index[design], 0]

    top, diff = figs["tau11_mechanisms"].axes
    for d in ("ST", "FT", "RT"):
        drawn = assert_line(top, f"{d} (MAE", time, tau11(d))
        assert f"{metrics[d]['mae'][0, 0]:.6f}" in drawn.label
    for d in ("FT", "RT"):
        assert_line(diff, f"{d} minus ST", time, tau11(d) - tau11("ST"))
    top = figs["tau11_observer"].axes[0]  # (a zoom panel only from 27 s on)
    assert_line(top, "with observer", time, tau11("ST"))
    assert_line(top, "without observer", time, tau11("ST-no-observer"))


def test_topology_figures_draw_the_papers_trees(paper_figures):
    """Fig. 1 (the paper's example) and Fig. 3 (both modes): trees, groups and edge weights
    as the paper states them (written out here, not computed)."""
    *_, figs, _ = paper_figures
    (example,) = figs["topology_example"].data["panels"]
    h = example.hierarchy
    np.testing.assert_array_equal(h.layers, [1, 1, 2, 2])
    np.testing.assert_array_equal(h.parents, [LEADER, LEADER, 1, 0])
    np.testing.assert_array_equal(h.gains, [1, 1, -3, 3])
    assert sorted(example.edges) == sorted(
        [
            (LEADER, 0, 1.0, True),
            (LEADER, 1, 1.0, True),
            (0, 2, 1.0, False),
            (1, 2, -3.0, True),
            (0, 3, 3.0, True),
            (1, 3, -1.0, False),
        ]
    )
    (ax,) = figs["topology_example"].axes[:1]
    assert "X1 = {y_d, x1, x2, x4},  X2 = {x3}" in ax.title
    assert sorted(t for t in ax.texts if t[:1] in "+-") == ["+1", "+1", "+1", "+3", "-1", "-3"]
    before, after = figs["topology_paper"].data["panels"]
    np.testing.assert_array_equal(before.hierarchy.gains, [1, 1, -1, -1])
    np.testing.assert_array_equal(after.hierarchy.gains, [1, -1, 1, -1])
    titles = [ax.title for ax in figs["topology_paper"].axes[:2]]
    assert "X1 = {y_d, x1, x2},  X2 = {x3, x4}" in titles[0]
    assert "X1 = {y_d, x1, x3},  X2 = {x2, x4}" in titles[1]


def test_run_figures_draw_the_recorded_signals(tmp_path):
    """``masctl simulate --plot``: outputs, tracking errors, w and v, inter-event stems."""
    scenario = _scenario()
    M = scenario.n_agents
    rng = np.random.default_rng(3)
    tr = {name: _signal(rng, name, 1, M, 2)[:, 0] for name in plots.RUN_SIGNALS}
    time = np.arange(STEPS) * scenario.dt
    metrics = {"triggers": np.arange(M) + 5.0}
    params = scenario.default_params()
    run = RunResult(scenario, params, metrics, False, 0, tr, time)
    outputs, errors, control, inter = plots.run_figures(run, tmp_path)
    (ax,) = outputs.axes
    assert_line(ax, "leader", time, tr["y_d"][:, 0])
    for i in range(M):
        assert_line(ax, f"follower {i + 1}:", time, tr["y"][:, i])
        assert_line(errors.axes[i], "tau", time, tr["tau1"][:, i])
        assert_line(control.axes[i], "continuous law", time, tr["w"][:, i])
        assert_line(control.axes[i], "held input", time, tr["v"][:, i])
        assert_stems(inter.axes[i], *expected_gaps(tr["triggered"][:, i], scenario.dt))
        (label,) = inter.axes[i].segments
        assert f"{i + 5} updates" in label
