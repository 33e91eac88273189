"""Figures of signed topologies: the layered tree of the hierarchical algorithm
(docs/model.md §2)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.patches import Circle, FancyArrowPatch

from masctl.analysis.plots.canvas import save, subplots
from masctl.analysis.plots.drawn import SavedFigure
from masctl.model.topology import LEADER, Hierarchy, TopologyError, hierarchy

# ---------------------------------------------------------------------------------------------
# topology: layered signed graphs


def _layout(h) -> dict[int, tuple[float, float]]:
    """Node positions: layer ℓ at y = -ℓ; within a layer ordered by the parent's x, then index.
    Node ``LEADER`` is the leader."""
    pos = {LEADER: (0.0, 0.0)}
    for layer in range(1, int(h.layers.max()) + 1):
        members = [int(i) for i in np.flatnonzero(h.layers == layer)]
        members.sort(key=lambda i: (pos[int(h.parents[i])][0], i))
        width = len(members)
        for rank, i in enumerate(members):
            pos[i] = (rank - (width - 1) / 2.0, -float(layer))
    return pos


@dataclass(frozen=True)
class TopologyDrawing:
    """What a topology panel draws: the tree (`masctl.model.topology.Hierarchy`), node positions
    (``LEADER`` = the leader) and every edge ``(source, receiver, weight, on_tree)``."""

    hierarchy: Hierarchy
    positions: dict[int, tuple[float, float]]
    edges: tuple[tuple[int, int, float, bool], ...]


def topology_data(adjacency, leader_weights) -> TopologyDrawing:
    """The panel of one mode ``(A, l)``: its hierarchy, the layered layout and the edges, leader
    edges first, then ``j -> i`` in row order; ``on_tree`` marks ``j = p(i)``."""
    A, lw = np.asarray(adjacency, dtype=float), np.asarray(leader_weights, dtype=float)
    h = hierarchy(A, lw)
    M = A.shape[0]
    edges = [(LEADER, i, float(lw[i])) for i in range(M) if lw[i] != 0]
    rows, cols = np.nonzero(A)  # row-major: receiver i, then sender j
    edges += [(int(j), int(i), float(A[i, j])) for i, j in zip(rows, cols)]
    marked = tuple((src, dst, w, int(h.parents[dst]) == src) for src, dst, w in edges)
    return TopologyDrawing(h, _layout(h), marked)


def draw_topology(ax, adjacency, leader_weights, title: str = "") -> TopologyDrawing:
    """Draw one mode as a layered signed graph on ``ax``; returns what it drew.

    Nodes are placed in the BFS layers of the hierarchical algorithm (leader on top); every
    edge ``j -> i`` (agent i receives from j, weight ``a_ij``; the leader's ``l_i``) is drawn
    solid green if positive and dashed red if negative, with its weight; the spanning-tree
    edges (``i``'s parent) are thick, the others thin and faded. Node colour = group X1 (tracks
    y_d) or X2 (tracks -y_d); the hierarchical gain a_i and target κ_i are written beside.
    """
    drawing = topology_data(adjacency, leader_weights)
    h, pos = drawing.hierarchy, drawing.positions
    radius = 0.2
    for src, dst, weight, tree in drawing.edges:
        (x0, y0), (x1, y1) = pos[src], pos[dst]
        same_layer_or_up = y1 >= y0
        rad = 0.0 if tree else (0.35 if same_layer_or_up else 0.18)
        color = "tab:green" if weight > 0 else "tab:red"
        arrow = FancyArrowPatch(
            (x0, y0),
            (x1, y1),
            arrowstyle="-|>",
            mutation_scale=16 if tree else 11,
            connectionstyle=f"arc3,rad={rad}",
            color=color,
            linewidth=3.0 if tree else 1.2,
            linestyle="-" if weight > 0 else (0, (5, 3)),
            alpha=1.0 if tree else 0.45,
            shrinkA=radius * 95,
            shrinkB=radius * 95,
            zorder=2 if tree else 1,
        )
        ax.add_patch(arrow)
        # label near the middle, pushed sideways for curved edges
        mx, my = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        dx, dy = x1 - x0, y1 - y0
        norm = math.hypot(dx, dy) or 1.0
        off = rad * norm / 2.0 + 0.09
        lx, ly = mx - dy / norm * off, my + dx / norm * off
        ax.text(
            lx,
            ly,
            f"{weight:+g}",
            color=color,
            fontsize=9,
            ha="center",
            va="center",
            fontweight="bold" if tree else "normal",
            alpha=1.0 if tree else 0.7,
            bbox=dict(boxstyle="round,pad=0.12", fc="white", ec="none", alpha=0.8),
            zorder=4,
        )
    group_color = {1: "#cfe2ff", -1: "#ffd9c2"}
    for node, (x, y) in pos.items():
        if node == LEADER:
            fc, text = "#e0e0e0", "$y_d$"
        else:
            fc, text = group_color[int(h.signs[node])], f"$x_{{{node + 1}}}$"
        ax.add_patch(Circle((x, y), radius, fc=fc, ec="black", linewidth=1.2, zorder=3))
        ax.text(x, y, text, ha="center", va="center", fontsize=12, zorder=5)
        if node != LEADER:
            ax.text(
                x + radius * 1.15,
                y - radius * 0.9,
                f"$a_{{{node + 1}}}$={h.gains[node]:+g}, $\\kappa$={h.targets[node]:+g}",
                fontsize=7.5,
                ha="left",
                va="top",
                color="0.2",
                zorder=5,
            )
    xs = [p[0] for p in pos.values()]
    layers = int(h.layers.max())
    ax.set_xlim(min(xs) - 0.9, max(xs) + 1.3)
    ax.set_ylim(-layers - 0.6, 0.55)
    ax.set_yticks([-ell for ell in range(layers + 1)])
    ax.set_yticklabels([f"layer {ell}" for ell in range(layers + 1)])
    ax.set_xticks([])
    ax.set_aspect("equal", adjustable="box")
    for side in ("top", "right", "bottom"):
        ax.spines[side].set_visible(False)
    group1, group2 = h.groups
    group_text = (
        "X1 = {y_d"
        + "".join(f", x{i + 1}" for i in group1)
        + "},  X2 = {"
        + ", ".join(f"x{i + 1}" for i in group2)
        + "}"
    )
    ax.set_title(f"{title}\n{group_text}" if title else group_text, fontsize=10)
    return drawing


#: Up to this many agents a panel draws every node with its name, every edge with its weight,
#: and each agent's gain a_i and target κ_i (`draw_topology`); beyond it, `draw_layers`.
DETAILED_AGENTS = 16
#: The most agents a topology figure draws (by layers); a larger network is exported
#: (``masctl scenario FILE --export graph.graphml``) and viewed in a graph tool.
DRAWN_AGENTS = 1000
#: Up to this many agents `draw_layers` writes each agent's number beside its node.
NUMBERED_AGENTS = 64
#: Off-tree edges `draw_layers` draws (faint) at most; beyond it they are only counted.
DRAWN_OFF_TREE = 3000


#: Node colours of `draw_layers` (X1, X2): darker than `draw_topology`'s, for small dots.
LAYER_FACES = ("#5b8fd9", "#f08a4b")


def _spread(h) -> dict[int, tuple[float, float]]:
    """`_layout` with every layer spread over the same width [-0.5, 0.5], so that a layer of
    hundreds of agents and one of a few share one panel (order within a layer kept)."""
    pos = _layout(h)
    out = {LEADER: (0.0, 0.0)}
    for layer in range(1, int(h.layers.max()) + 1):
        members = sorted(np.flatnonzero(h.layers == layer).tolist(), key=lambda i: pos[i][0])
        for rank, i in enumerate(members):
            out[int(i)] = ((rank + 0.5) / len(members) - 0.5, -float(layer))
    return out


def _bowed(a, b, scale, bend: float = 0.2, points: int = 9) -> np.ndarray:
    """A quadratic arc from ``a`` to ``b`` bowed sideways by ``bend`` of its length (measured
    in the panel's proportions, ``scale``: the x and y spans), so that an off-tree edge along a
    column of nodes (a ring's closing edge) does not hide under the tree."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.asarray(scale, dtype=float)
    d = (b - a) / scale
    control = (a + b) / 2 + bend * np.array([-d[1], d[0]]) * scale
    t = np.linspace(0.0, 1.0, points)[:, None]
    return (1 - t) ** 2 * a + 2 * (1 - t) * t * control + t**2 * b


def draw_layers(ax, adjacency, leader_weights, title: str = "") -> TopologyDrawing:
    """Draw one mode of up to `DRAWN_AGENTS` agents by layers on ``ax``: the leader on top,
    layer ℓ at height -ℓ (its agent count on the axis), each agent a dot coloured by its group,
    the spanning-tree edges as lines (green +, red -), the other edges faint (up to
    `DRAWN_OFF_TREE`), agent numbers up to `NUMBERED_AGENTS` agents."""
    from matplotlib.collections import LineCollection

    drawing = topology_data(adjacency, leader_weights)
    h = drawing.hierarchy
    pos = _spread(h)
    drawing = TopologyDrawing(h, pos, drawing.edges)
    M = h.n_agents
    tree = [(pos[s], pos[d], w) for s, d, w, on in drawing.edges if on]
    off = [(pos[s], pos[d]) for s, d, _, on in drawing.edges if not on]
    if len(off) <= DRAWN_OFF_TREE:
        ax.add_collection(
            LineCollection(
                [_bowed(a, b, (1.1, h.layers.max() + 1.2)) for a, b in off],
                colors="0.4",
                linewidths=0.5,
                alpha=0.4,
            )
        )
    colors = ["tab:green" if w > 0 else "tab:red" for *_, w in tree]
    width = 1.4 if M <= NUMBERED_AGENTS else 0.5
    ax.add_collection(
        LineCollection([[a, b] for a, b, _ in tree], colors=colors, linewidths=width, alpha=0.8)
    )
    xy = np.array([pos[i] for i in range(M)])
    face = np.where(h.signs > 0, *LAYER_FACES)
    size = float(np.clip(3000.0 / M, 4.0, 60.0))
    ax.scatter(xy[:, 0], xy[:, 1], s=size, c=face, edgecolors="black", linewidths=0.3, zorder=3)
    ax.scatter([0.0], [0.0], s=120, marker="*", color="black", zorder=4)
    if M <= NUMBERED_AGENTS:
        for i in range(M):
            ax.annotate(
                str(i + 1), xy[i], xytext=(4, 2), textcoords="offset points", fontsize=7, zorder=5
            )
    layers = int(h.layers.max())
    counts = np.bincount(h.layers, minlength=layers + 1)
    step = max(1, -(-layers // 25))  # at most ~25 labelled layers
    shown = [ell for ell in range(0, layers + 1) if ell % step == 0]
    ax.set_yticks([-ell for ell in shown])
    ax.set_yticklabels(["leader $y_d$" if ell == 0 else f"{ell} ({counts[ell]})" for ell in shown])
    ax.set_ylabel("layer (agents in it)")
    ax.set_xlim(-0.55, 0.55)
    ax.set_ylim(-layers - 0.6, 0.6)
    ax.set_xticks([])
    for side in ("top", "right", "bottom"):
        ax.spines[side].set_visible(False)
    x1, x2 = h.groups
    shown_off = "grey arcs" if len(off) <= DRAWN_OFF_TREE else "not drawn"
    off_text = f"{len(off)} off-tree edge(s) ({shown_off})" if off else "no off-tree edge"
    summary = f"{M} agents, {layers} layers; X1 {len(x1)}, X2 {len(x2)} agents; {off_text}"
    ax.set_title(f"{title}\n{summary}" if title else summary, fontsize=10)
    return drawing


def _topology_legend(fig, faces: tuple[str, str] = ("#cfe2ff", "#ffd9c2")) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [
        Line2D([], [], color="tab:green", linewidth=2, label="cooperative edge (+)"),
        Line2D(
            [],
            [],
            color="tab:red",
            linewidth=2,
            linestyle=(0, (5, 3)),
            label="antagonistic edge (−)",
        ),
        Line2D([], [], color="0.3", linewidth=3.0, label="spanning-tree edge (parent)"),
        Line2D([], [], color="0.3", linewidth=1.0, alpha=0.45, label="other edge"),
        Patch(fc=faces[0], ec="black", label="X1: tracks $y_d$"),
        Patch(fc=faces[1], ec="black", label="X2: tracks $-y_d$"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)


#: The title of `plot_topologies`'s figure, stamped into the file
#: (`masctl.analysis.plots.canvas.save`).
TOPOLOGY_TITLE = "Hierarchical decomposition of the signed topology"


def plot_topologies(
    panels: Sequence[tuple[str, object, object]],
    path,
    title: str = TOPOLOGY_TITLE,
) -> SavedFigure:
    """Figs. 1 and 3: one layered-graph panel per ``(panel title, A, l)``, side by side; the
    returned path carries each panel's `TopologyDrawing` as ``data["panels"]``. Up to
    `DETAILED_AGENTS` agents each panel is `draw_topology`, up to `DRAWN_AGENTS` `draw_layers`;
    more is refused (`TopologyError`, naming the export to use instead)."""
    agents = max(len(np.asarray(lw)) for _, _, lw in panels)
    if agents > DRAWN_AGENTS:
        raise TopologyError(
            f"the topology figure draws up to {DRAWN_AGENTS} agents, this network has "
            f"{agents}; export it (masctl scenario FILE --export graph.graphml) for a graph tool"
        )
    draw = draw_topology if agents <= DETAILED_AGENTS else draw_layers
    size = 5.6 if agents <= DETAILED_AGENTS else 7.0
    fig, axes = subplots(1, len(panels), figsize=(size * len(panels), size), squeeze=False)
    drawings = [draw(ax, A, lw, label) for ax, (label, A, lw) in zip(axes[0], panels)]
    _topology_legend(fig) if draw is draw_topology else _topology_legend(fig, LAYER_FACES)
    fig.suptitle(title, fontsize=12)
    fig.tight_layout(rect=(0, 0.1, 1, 0.96))
    return save(fig, path, title=title, data={"panels": drawings})


def topology_panels(scenario) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """One ``(title, A, l)`` per mode of a scenario's switching topology."""
    modes = scenario.topology
    out = []
    for k, mode in enumerate(modes):
        end = modes[k + 1].start if k + 1 < len(modes) else None
        span = f"{mode.start:g} s <= t < {end:g} s" if end is not None else f"t >= {mode.start:g} s"
        A, lw = mode.arrays()
        out.append((f"mode {k + 1}: {span}", A, lw))
    return out
