"""A scenario's structure as traced data: which agent follows which, the gains, when a mode
switches, when each agent's faults strike and where every agent starts (docs/model.md §5.6).

A `Scenario` splits into its *shape* (`shape_of`: M, n, plant, integrator, dt, horizon, RBF
layout, noise, leader and disturbance terms: the static argument of the compiled program) and
its *structure* (`structure_of`: arrays, a traced argument). Two scenarios of one shape and
`Layout` share one compiled program, whatever their networks, fault onsets and initial states.

Switching instants stay host decisions in float64 (docs/model.md §5.3): `structure_of` turns
them into integer step indices (`masctl.model.clock.switch_steps`), which the program compares with
the step counter; they are data of the call, not constants of the program.

The reference from the parent has two forms (`masctl.model.clock.MAX_WEIGHTED_PARENTS`): a weighted
sum over at most one parent agent (the paper's network), or the copy of parent rows. The form
(with the weighted form's parent agent), the number of modes, a tree shared by every mode and
the tables of one value are the `Layout`, part of the program's shape. Verdict: a study over
random trees shares the copy form, so it compiles once; a star and a tree of one size are two
programs (docs/performance.md, "Structure as data").
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from masctl.model.scenario import Faults, Scenario, ScenarioError
from masctl.model.topology import TopologyMode, switching_tables


@dataclass(frozen=True)
class Layout:
    """What of a structure shapes the program: ``modes`` (K); ``weighted``: the parent agents
    (0-based) of the weighted reference, at most `masctl.model.clock.MAX_WEIGHTED_PARENTS` of them,
    whose rows it reads at fixed places, or None for the copy of parent rows;
    ``shared_tree``: every mode has the same parents (read once, not per step); ``splats``:
    the leaves of `Structure` that hold one value throughout, as ``(leaf, shape, dtype,
    value)`` (`splats`), constants of the program."""

    modes: int
    weighted: tuple[int, ...] | None
    shared_tree: bool
    splats: tuple[tuple[int, tuple[int, ...], str, float], ...] = ()


def splats(leaves: dict[str, Any]) -> tuple[tuple[int, tuple[int, ...], str, float], ...]:
    """The leaves that hold one value throughout (the gains of a network
    whose weights are all 1, a fault schedule that never switches within the run), as
    ``(leaf, shape, dtype, value)``, by position in ``leaves``.

    XLA simplifies an operation with such a constant (a product with all ones is dropped), and
    the kernels around it then contract their multiply-adds differently, so a program that read
    the table as data would round differently from one that has it as a constant. Verdict: such
    a leaf is part of the program's shape, a constant as when every table was one; every other
    leaf is data."""
    out = []
    for i, leaf in enumerate(leaves.values()):
        if leaf is None or not leaf.size:
            continue
        if bool((leaf == leaf.flat[0]).all()):
            out.append((i, tuple(leaf.shape), leaf.dtype.name, leaf.flat[0].item()))
    return tuple(out)


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True, eq=False)
class Structure:
    """The traced structure of one call (shared by its runs; `layout` is static, in the
    pytree's aux data, and so are the leaves it lists as splats). Switch steps per stage
    offset (rows of `masctl.model.clock.STAGE_OFFSETS`): ``mode_steps`` (3, K), ``sensor_steps`` and
    ``actuator_steps`` (3, M), int32. Per mode, in the loop's dtype: ``gains`` a_i, ``targets``
    κ_i and ``leader_weight`` (a_i where the leader is i's parent, else 0), each (K, M, 1). The
    weighted form: ``parent_weights`` (K, P, M, 1), P = len(`Layout.weighted`); the copy form:
    ``parents`` (K, M) int32, leader = M. ``initial_state`` ι(0), (n, M, 1)."""

    layout: Layout
    mode_steps: Any
    sensor_steps: Any
    actuator_steps: Any
    gains: Any
    targets: Any
    leader_weight: Any
    parent_weights: Any
    parents: Any
    initial_state: Any

    _LEAVES = (
        "mode_steps",
        "sensor_steps",
        "actuator_steps",
        "gains",
        "targets",
        "leader_weight",
        "parent_weights",
        "parents",
        "initial_state",
    )

    def tree_flatten(self):
        constant = {entry[0] for entry in self.layout.splats}
        leaves = [getattr(self, name) for name in self._LEAVES]
        return tuple(x for i, x in enumerate(leaves) if i not in constant), self.layout

    @classmethod
    def tree_unflatten(cls, layout, children):
        constants = {i: np.full(shape, value, dtype) for i, shape, dtype, value in layout.splats}
        traced = iter(children)
        leaves = [constants[i] if i in constants else next(traced) for i in range(len(cls._LEAVES))]
        return cls(layout, *leaves)


def layout_of(scenario: Scenario) -> Layout:
    """The `Layout` of ``scenario`` (its topology and its fault tables)."""
    return structure_of(scenario, np.float32).layout


def structure_of(scenario: Scenario, dtype, horizon_steps: int | None = None) -> Structure:
    """``scenario``'s structure as NumPy arrays in ``dtype`` (host side, float64 decisions).

    ``horizon_steps`` bounds the step indices (default: the scenario's steps plus one block of
    padding, as `masctl.model.clock.step_clocks`)."""
    from masctl.model import clock

    try:
        kind = np.dtype(dtype)
    except TypeError:
        kind = None
    if kind is None or kind.kind != "f":
        raise ScenarioError(f"dtype = {dtype!r}: allowed: a float dtype (float32, float64)")
    return _structure_of(scenario, kind.name, horizon_steps, clock.MAX_WEIGHTED_PARENTS)


@functools.lru_cache(maxsize=64)
def _structure_of(
    scenario: Scenario, dtype: str, horizon_steps: int | None, most_weighted: int
) -> Structure:
    from masctl.model.clock import parent_agents, switch_steps

    if horizon_steps is None:
        horizon_steps = scenario.n_steps + scenario.noise_block + 1
    table = switch_steps(scenario, horizon_steps)
    tables = switching_tables(scenario.topology)
    sources = parent_agents(scenario)
    weighted = sources if len(sources) <= most_weighted else None
    M = scenario.n_agents
    tree = np.asarray(tables.parents)  # (K, M), leader = M
    gains = np.asarray(tables.gains, np.float64)
    leader_weight = np.where(tree == M, gains, 0.0)[..., None]
    parent_weights = parents = None
    if weighted is not None:
        parent_weights = np.zeros((tree.shape[0], 0, M))  # (K, P, M)
        if sources:  # P = 0: every agent follows the leader
            parent_weights = np.stack([np.where(tree == j, gains, 0.0) for j in sources], 1)
        parent_weights = parent_weights[..., None].astype(dtype)
    else:
        parents = tree.astype(np.int32)
    leaves = {
        "mode_steps": np.asarray(table.modes, np.int32),
        "sensor_steps": np.asarray(table.sensor, np.int32),
        "actuator_steps": np.asarray(table.actuator, np.int32),
        "gains": gains[..., None].astype(dtype),
        "targets": np.asarray(tables.targets)[..., None].astype(dtype),
        "leader_weight": leader_weight.astype(dtype),
        "parent_weights": parent_weights,
        "parents": parents,
        "initial_state": np.asarray(scenario.initial_state).T[:, :, None].astype(dtype),
    }
    assert tuple(leaves) == Structure._LEAVES
    shared_tree = bool((tree == tree[0]).all())
    layout = Layout(len(scenario.topology), weighted, shared_tree, splats(leaves))
    return Structure(layout, *(None if x is None else _frozen(x) for x in leaves.values()))


def _frozen(x: np.ndarray) -> np.ndarray:
    x.setflags(write=False)
    return x


def shape_of(scenario: Scenario) -> Scenario:
    """``scenario`` with its structure replaced by placeholders of the same M and n (one mode
    in which every agent follows the leader, no faults but the bias frequency, ι(0) = 0): the
    static argument of the compiled program, equal for every scenario of one shape. The
    compiled program reads the structure from `structure_of` only."""
    return _shape_of(
        dataclasses.replace(
            scenario,
            topology=(),
            initial_state=(),
            faults=Faults((), (), (), (), (), (), scenario.faults.bias_frequency),
            name="",
        ),
        scenario.n_agents,
        scenario.n_states,
    )


@functools.lru_cache(maxsize=64)
def _shape_of(bare: Scenario, M: int, n: int) -> Scenario:
    faults = Faults.none(M)
    return dataclasses.replace(
        bare,
        topology=(TopologyMode(0.0, (), (1.0,) * M),),
        initial_state=((0.0,) * n,) * M,
        faults=dataclasses.replace(faults, bias_frequency=bare.faults.bias_frequency),
        name="shape",
    )


def same_shape(a: Scenario, b: Scenario) -> str | None:
    """None when ``a`` and ``b`` run as one compiled program, else what differs: a field of
    the shape (``agents``, ``states``, ``horizon``, ...), ``topology modes`` (K), ``parent
    form`` (`Layout.weighted`), ``shared tree`` or the leaves that hold one value in only one
    of them (``one-valued sensor_steps``, ...)."""
    if a.n_agents != b.n_agents:
        return "agents"
    if a.n_states != b.n_states:
        return "states"
    sa, sb = shape_of(a), shape_of(b)
    for f in dataclasses.fields(Scenario):
        if f.compare and getattr(sa, f.name) != getattr(sb, f.name):
            return f.name
    la, lb = layout_of(a), layout_of(b)
    if la.modes != lb.modes:
        return "topology modes"
    if la.weighted != lb.weighted:
        return "parent form"
    if la.shared_tree != lb.shared_tree:
        return "shared tree"
    if la.splats != lb.splats:
        names = {Structure._LEAVES[entry[0]] for entry in set(la.splats) ^ set(lb.splats)}
        return "one-valued " + ", ".join(sorted(names))
    return None


__all__ = ["Layout", "Structure", "layout_of", "same_shape", "shape_of", "structure_of"]
