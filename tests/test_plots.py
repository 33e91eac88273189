"""Figures: `run_figures` for one run, the topology drawing, the inter-event helper."""

from __future__ import annotations

import numpy as np
import pytest

import masctl
from masctl.analysis import plots
from masctl.model.topology import figure1_example


@pytest.fixture(scope="module")
def short_run():
    scenario = masctl.paper_scenario(horizon=0.2)
    return masctl.simulate(scenario, seed=0, record=plots.RUN_SIGNALS)


def test_run_signals_are_recordable():
    assert set(plots.RUN_SIGNALS) <= set(masctl.RECORDABLE)


def test_run_figures_writes_pngs(short_run, tmp_path):
    paths = plots.run_figures(short_run, tmp_path / "figs")
    assert len(paths) == 4
    for p in paths:
        assert p.is_file() and p.read_bytes()[:4] == b"\x89PNG"


def test_run_figures_names_missing_signals(tmp_path):
    run = masctl.simulate(masctl.paper_scenario(horizon=0.01), record=("y",))
    with pytest.raises(ValueError, match="RUN_SIGNALS"):
        plots.run_figures(run, tmp_path)


def test_topology_figure_for_figure1_example(tmp_path):
    A, lw = figure1_example()
    path = plots.plot_topologies([("Figure 1", A, lw)], tmp_path / "fig1.png")
    assert path.is_file() and path.stat().st_size > 1000


def test_topology_panels_of_paper_scenario(tmp_path):
    scenario = masctl.paper_scenario()
    panels = plots.topology_panels(scenario)
    assert [p[0] for p in panels] == ["mode 1: 0 s <= t < 19 s", "mode 2: t >= 19 s"]
    assert plots.plot_topologies(panels, tmp_path / "fig3.png").is_file()


def test_scenario_events_of_paper_scenario():
    events = plots.scenario_events(masctl.paper_scenario())
    assert [(t, kind) for t, kind, _ in events] == [
        (10.0, "actuator"),
        (15.0, "sensor"),
        (19.0, "switch"),
    ]
    assert "agent 1" in events[1][2] and "all agents" in events[0][2]


def test_inter_event_times():
    triggered = np.zeros(10, dtype=bool)
    triggered[[0, 3, 7]] = True
    instants, gaps = plots.inter_event_times(triggered, dt=0.1)
    np.testing.assert_allclose(instants, [0.3, 0.7])
    np.testing.assert_allclose(gaps, [0.3, 0.4])
