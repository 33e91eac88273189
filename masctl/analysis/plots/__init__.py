"""Figures (PNG), drawn on matplotlib's Agg canvas without pyplot (`masctl.analysis.plots.canvas`),
so plotting never changes the process's matplotlib backend.

`signals` draws recorded run signals (the paper's Figures 4-18 and ``masctl simulate
--plot``), `topology` the hierarchical trees (Figures 1 and 3), `front` the communication-accuracy
front of ``masctl pareto``, `tuning` the figure of ``masctl tune``, `search` the figure of
``masctl search``.
"""

from masctl.analysis.plots.canvas import AGENT_COLORS, DPI, agent_color
from masctl.analysis.plots.front import plot_front
from masctl.analysis.plots.search import plot_search
from masctl.analysis.plots.signals import (
    RUN_SIGNALS,
    STARTUP,
    inter_event_times,
    mark_events,
    plot_compare,
    plot_control,
    plot_inter_event,
    plot_observer,
    plot_outputs,
    plot_tracking_errors,
    run_figures,
    scenario_events,
    trigger_times,
)
from masctl.analysis.plots.topology import draw_topology, plot_topologies, topology_panels
from masctl.analysis.plots.tuning import plot_tuning

__all__ = [
    "AGENT_COLORS",
    "DPI",
    "agent_color",
    "plot_front",
    "RUN_SIGNALS",
    "STARTUP",
    "inter_event_times",
    "mark_events",
    "plot_compare",
    "plot_control",
    "plot_inter_event",
    "plot_observer",
    "plot_outputs",
    "plot_tracking_errors",
    "run_figures",
    "scenario_events",
    "trigger_times",
    "draw_topology",
    "plot_topologies",
    "topology_panels",
    "plot_search",
    "plot_tuning",
]
