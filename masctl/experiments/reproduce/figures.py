"""The paper's Figures 1 and 3-18 from the seed-0 trajectories of `masctl reproduce`.

Each figure has a name (the keys of `FIGURES`) and the paper's file name; Fig. 2, the block
diagram, has no simulation counterpart. Per-follower figures are named by the follower.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from masctl.analysis import plots
from masctl.model.paper import DESIGNS
from masctl.model.topology import figure1_example

#: The paper's figures that `figures` draws: name -> file, in the paper's numbering.
FIGURES = {
    "topology_example": "fig01_topology_example.png",
    "topology_paper": "fig03_topology_paper.png",
    "outputs": "fig04_outputs.png",
    "tracking_errors": "fig05_tracking_errors.png",
    "observer": "fig06_observer.png",
    **{f"control_follower{i}": f"fig{6 + i:02d}_control_follower{i}.png" for i in range(1, 5)},
    **{
        f"inter_event_follower{i}": f"fig{10 + i:02d}_inter_event_follower{i}.png"
        for i in range(1, 5)
    },
    "inter_event_follower1_RT": "fig15_inter_event_follower1_RT.png",
    "inter_event_follower1_FT": "fig16_inter_event_follower1_FT.png",
    "tau11_mechanisms": "fig17_tau11_mechanisms.png",
    "tau11_observer": "fig18_tau11_observer.png",
}

#: The paper's figure number of each figure (for the titles).
NUMBERS = {name: int(file[3:5]) for name, file in FIGURES.items()}

#: Signals recorded (every step) for the seed-0 trajectories.
TRAJECTORY_SIGNALS = (
    "y",
    "y_measured",
    "target",
    "y_d",
    "tau1",
    "w",
    "v",
    "triggered",
    "D_hat",
    "D_true",
)


def figures(out: Path, scenario, traj, metrics, tick=lambda n=1: None) -> list[Path]:
    """Write `FIGURES` from the seed-0 trajectory batch (designs in `DESIGNS` order) and the
    metrics of every seed (for the update counts in the titles); returns the paths."""
    index = {d.name: k for k, d in enumerate(DESIGNS)}
    time = traj.time
    tr = traj.trajectory

    def sig(name, design):
        if name == "target":  # κ_i y_d is the same in every run: take the first run's
            return np.asarray(tr[name][:, 0])
        return np.asarray(tr[name][:, index[design]])

    def upd(design, agent):
        return int(metrics[design]["triggers"][0, agent])

    dt, M = scenario.dt, scenario.n_agents
    T = scenario.horizon
    paths = []

    def add(path):
        paths.append(path)
        tick(1)

    def file(name):
        return out / FIGURES[name]

    A, lw = figure1_example()
    add(
        plots.plot_topologies(
            [("paper Figure 1 example", A, lw)],
            file("topology_example"),
            title="Fig. 1: hierarchical decomposition (the paper's example)",
        )
    )
    add(
        plots.plot_topologies(
            plots.topology_panels(scenario),
            file("topology_paper"),
            title="Fig. 3: paper scenario before and after the topology switch",
        )
    )
    tag = "ST, seed 0"
    add(
        plots.plot_outputs(
            time,
            sig("y", "ST"),
            sig("target", "ST"),
            scenario,
            file("outputs"),
            y_d=sig("y_d", "ST")[:, 0],
            y_measured=sig("y_measured", "ST"),
            title=f"Fig. 4: outputs of all followers against $\\pm y_d$ ({tag})",
        )
    )
    add(
        plots.plot_tracking_errors(
            time,
            sig("tau1", "ST"),
            scenario,
            file("tracking_errors"),
            title=f"Fig. 5: tracking errors $\\tau_{{i,1}}$ ({tag})",
        )
    )
    add(
        plots.plot_observer(
            time,
            sig("D_hat", "ST"),
            sig("D_true", "ST"),
            scenario,
            file("observer"),
            title=f"Fig. 6: observer estimate $\\hat D_{{i,k}}$ vs true lumped "
            f"disturbance $D_{{i,k}}$ ({tag})",
        )
    )
    for i in range(M):
        add(
            plots.plot_control(
                time,
                sig("w", "ST")[:, i],
                sig("v", "ST")[:, i],
                scenario,
                file(f"control_follower{i + 1}"),
                agent=i,
                title=f"Fig. {NUMBERS[f'control_follower{i + 1}']}: follower {i + 1}, "
                f"continuous law $w_{{{i + 1}}}$ and held input $v_{{{i + 1}}}$ ({tag})",
            )
        )
    for i in range(M):
        add(
            plots.plot_inter_event(
                sig("triggered", "ST")[:, i],
                dt,
                scenario,
                file(f"inter_event_follower{i + 1}"),
                agent=i,
                updates=upd("ST", i),
                title=f"Fig. {NUMBERS[f'inter_event_follower{i + 1}']}: follower {i + 1}, "
                f"inter-event times under ST ({upd('ST', i)} updates, seed 0)",
            )
        )
    for k, design in enumerate(("RT", "FT")):
        add(
            plots.plot_inter_event(
                sig("triggered", design)[:, 0],
                dt,
                scenario,
                file(f"inter_event_follower1_{design}"),
                agent=0,
                updates=upd(design, 0),
                color=plots.AGENT_COLORS[1 + k],
                title=f"Fig. {NUMBERS[f'inter_event_follower1_{design}']}: follower 1, "
                f"inter-event times under {design} ({upd(design, 0)} updates, seed 0)",
            )
        )
    zoom = (24.0, 27.0) if T >= 27.0 else None

    def mae(design):
        return float(metrics[design]["mae"][0, 0])

    curves = {f"{d} (MAE {mae(d):.6f})": sig("tau1", d)[:, 0] for d in ("ST", "FT", "RT")}
    add(
        plots.plot_compare(
            time,
            curves,
            scenario,
            file("tau11_mechanisms"),
            title="Fig. 17: $\\tau_{1,1}$ under the three trigger mechanisms (seed 0)",
            ylabel="$\\tau_{1,1}$ [-]",
            difference=True,
        )
    )
    curves = {
        f"with observer (MAE {mae('ST'):.6f})": sig("tau1", "ST")[:, 0],
        f"without observer (MAE {mae('ST-no-observer'):.6f})": sig("tau1", "ST-no-observer")[:, 0],
    }
    add(
        plots.plot_compare(
            time,
            curves,
            scenario,
            file("tau11_observer"),
            title="Fig. 18: $\\tau_{1,1}$ with and without the disturbance observer (ST, seed 0)",
            ylabel="$\\tau_{1,1}$ [-]",
            zoom=zoom,
        )
    )
    return paths
