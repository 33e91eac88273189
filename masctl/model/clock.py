"""Everything in the loop that depends on time only (docs/model.md §1-§2), computed ahead of
the steps.

The leader y_d(t), the deterministic disturbance, the fault biases' sin/cos, the fault onsets
and the topology mode in force are the same for every run of a batch. Computed inside the step
they would be fused into every per-run elementwise loop and recomputed per element (scalar
sin/cos calls that keep XLA's CPU loops from vectorising); so the simulation computes them for
a whole block of steps at once, at the instants the integrator needs, and the step reads them.

Switching instants (fault onsets, topology modes) are decided on the host, in float64, with
the literal instant ``t = s·dt + offset·dt`` of docs/model.md §5: inside compiled code XLA may
contract that into one fused multiply-add, which rounds differently and, when an onset falls on
the time grid (the paper's 10 s and 15 s do), moves a switch by a whole RK4 stage. The compiled
step only compares integer step indices against the host's table, so the switch instants are
exactly the reference's, whatever the dtype or the compiler.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from masctl.model.scenario import Scenario, Sinusoid
from masctl.model.structure import Structure, structure_of
from masctl.model.topology import switching_tables


def sinusoids(terms: Sequence[Sinusoid], t):
    """``Σ A sin(ω t + φ)`` and its time derivative, for a time ``t`` (scalar or array)."""
    value = sum(term.amplitude * jnp.sin(term.frequency * t + term.phase) for term in terms)
    rate = sum(
        term.amplitude * term.frequency * jnp.cos(term.frequency * t + term.phase) for term in terms
    )
    return value, rate


def leader(scenario: Scenario, t):
    """Leader output y_d(t) and its analytic derivative ẏ_d(t) (docs/model.md §1)."""
    return sinusoids(scenario.leader, t)


#: Fractions of dt at which one step evaluates the loop: RK4 needs t, t + dt/2 and t + dt
#: (stages 2 and 3 share t + dt/2); Euler reads only the first.
STAGE_OFFSETS = (0.0, 0.5, 1.0)


class Clock(NamedTuple):
    """Time-only signals at one instant ``t`` (per agent ones are ``(M, 1)``)."""

    t: jnp.ndarray
    y_d: jnp.ndarray  # leader output y_d(t)
    y_d_rate: jnp.ndarray  # its analytic derivative ẏ_d(t)
    disturbance: jnp.ndarray  # deterministic part of d_{i,k}(t) per state k, (n,)
    bias_sin: jnp.ndarray  # sin(ω_f t) of the fault biases
    bias_cos: jnp.ndarray  # cos(ω_f t)
    sensor_on: jnp.ndarray  # t > sensor onset, (M, 1) bool
    actuator_on: jnp.ndarray  # t > actuator onset, (M, 1) bool
    gains: jnp.ndarray  # hierarchical gains a_i of the mode in force, (M, 1)
    targets: jnp.ndarray  # target gains κ_i of the mode in force, (M, 1)
    parents: Any  # parent index per agent (leader = M), (M,) int; None in the weighted form
    leader_weight: jnp.ndarray  # a_i where the leader is i's parent, else 0, (M, 1)
    parent_weights: Any  # a_i where `parent_agents[j]` is i's parent, (P, M, 1); None when the
    # tree is read by a gather instead (more than `MAX_WEIGHTED_PARENTS` parents)
    parent_agents: Any  # the weighted form's `ParentAgents` (static); None in the copy form


@jax.tree_util.register_static
@dataclass(frozen=True)
class ParentAgents:
    """The weighted reference's parent agents (0-based): static, so that each is read as a
    row at a fixed place, a slice, and every vmap, scan and stage passes it through."""

    indices: tuple[int, ...]


class SwitchSteps(NamedTuple):
    """First step index whose instant ``s·dt + offset·dt`` is past each switch, per stage offset
    (rows follow `STAGE_OFFSETS`); a switch never reached has the value ``steps``."""

    sensor: np.ndarray  # (3, M): first s with t > sensor onset
    actuator: np.ndarray  # (3, M): first s with t > actuator onset
    modes: np.ndarray  # (3, modes): first s with t >= mode start


#: Up to this many distinct parent agents (over all modes), a reference ρ_{i,0} is assembled as
#: a_i y_d [leader] + Σ_j a_i [p(i) = j] π_{j,1}: plain arithmetic, vectorised, at a cost that
#: grows with the count (the paper's network has one parent agent). Beyond it, the parents'
#: rows are copied (`masctl.model.dynamics.parent_rows`), at a cost independent of the count.
MAX_WEIGHTED_PARENTS = 1


def parent_agents(scenario: Scenario) -> tuple[int, ...]:
    """The agents (0-based) that are a parent of some agent in some mode."""
    parents = switching_tables(scenario.topology).parents
    return tuple(sorted({int(q) for q in np.unique(parents) if q != scenario.n_agents}))


def first_step_past(bound: float, offset: float, dt: float, steps: int, strict: bool) -> int:
    """The first step index ``s`` in ``0..steps-1`` whose instant ``s·dt + offset·dt`` (float64,
    rounded exactly as docs/model.md §5 writes it) is past ``bound`` (``>``, or ``>=`` unless
    ``strict``); ``steps`` if none is.

    The instant is non-decreasing in ``s`` (each rounding is monotone), so a bisection over the
    step indices finds the same index as comparing every instant, without a table of ``steps``
    instants."""
    shift = offset * dt

    def past(s: int) -> bool:
        t = float(s) * dt + shift
        return t > bound if strict else t >= bound

    lo, hi = 0, steps  # the answer lies in [lo, hi]
    while lo < hi:
        mid = (lo + hi) // 2
        if past(mid):
            hi = mid
        else:
            lo = mid + 1
    return lo


@functools.lru_cache(maxsize=64)
def switch_steps(scenario: Scenario, steps: int) -> SwitchSteps:
    """The switching instants of ``scenario`` over step indices ``0..steps-1`` (host, float64;
    `first_step_past` per switch, so nothing here grows with ``steps``)."""
    starts = switching_tables(scenario.topology).starts
    faults, dt = scenario.faults, scenario.dt

    def table(bounds, strict):
        return np.asarray(
            [
                [first_step_past(float(b), o, dt, steps, strict) for b in bounds]
                for o in STAGE_OFFSETS
            ],
            dtype=np.int32,
        ).reshape(len(STAGE_OFFSETS), len(bounds))

    return SwitchSteps(
        table(faults.sensor_onset, True), table(faults.actuator_onset, True), table(starts, False)
    )


def step_clocks(
    scenario: Scenario,
    s,
    dtype,
    horizon_steps: int | None = None,
    structure: Structure | None = None,
) -> Clock:
    """The clocks of step ``s`` at ``t_s + offset·dt`` for each of `STAGE_OFFSETS`, stacked on
    a leading axis of 3 (continuous signals in ``dtype``, switches and the tree of the mode in
    force from ``structure``, `masctl.model.structure.Structure`; default: ``scenario``'s own, as
    constants).

    ``horizon_steps`` bounds the step indices ``s`` may take (default: the scenario's steps
    plus one block of padding); it only applies to the default structure."""
    if structure is None:
        structure = structure_of(scenario, dtype, horizon_steps)
    return with_tree(_clocks(scenario, s, dtype, structure), structure)


def _clocks(scenario: Scenario, s, dtype, structure: Structure) -> Clock:
    """`step_clocks` but the parents of a tree every mode shares (`with_tree`)."""
    s = jnp.asarray(s, jnp.int32)
    dt = scenario.dt
    t = jnp.stack([s.astype(dtype) * dt + offset * dt for offset in STAGE_OFFSETS])
    y_d, y_d_rate = leader(scenario, t)
    disturbance = jnp.stack(
        [sinusoids(scenario.disturbance_terms(k), t)[0] for k in range(scenario.n_states)],
        axis=-1,
    )
    omega = scenario.faults.bias_frequency
    mode = jnp.sum(s >= jnp.asarray(structure.mode_steps), axis=1) - 1  # (3,)
    agents = structure.layout.weighted
    weighted = agents is not None
    sources = None if agents is None else ParentAgents(agents)
    return Clock(
        t=t,
        y_d=jnp.asarray(y_d, dtype) + jnp.zeros_like(t),
        y_d_rate=jnp.asarray(y_d_rate, dtype) + jnp.zeros_like(t),
        disturbance=jnp.asarray(disturbance, dtype) + jnp.zeros_like(t)[:, None],
        bias_sin=jnp.sin(omega * t).astype(dtype),
        bias_cos=jnp.cos(omega * t).astype(dtype),
        sensor_on=(s >= jnp.asarray(structure.sensor_steps))[..., None],
        actuator_on=(s >= jnp.asarray(structure.actuator_steps))[..., None],
        gains=jnp.asarray(structure.gains, dtype)[mode],
        targets=jnp.asarray(structure.targets, dtype)[mode],
        parents=None
        if weighted or structure.layout.shared_tree
        else jnp.asarray(structure.parents)[mode],
        leader_weight=jnp.asarray(structure.leader_weight, dtype)[mode],
        parent_weights=jnp.asarray(structure.parent_weights, dtype)[mode] if weighted else None,
        parent_agents=sources,
    )


def block_clocks(
    scenario: Scenario,
    steps,
    dtype,
    horizon_steps: int | None = None,
    structure: Structure | None = None,
    shared: bool = False,
) -> Clock:
    """`step_clocks` for every step of ``steps`` ``(K,)``: leaves ``(K, 3, ...)``; with
    ``shared``, without the parents of a tree every mode shares (the step adds them,
    `with_tree`)."""
    if structure is None:
        structure = structure_of(scenario, dtype, horizon_steps)
    clocks = jax.vmap(lambda s: _clocks(scenario, s, dtype, structure))(steps)
    if shared:
        return clocks
    return jax.vmap(lambda clock: with_tree(clock, structure))(clocks)


def with_tree(clocks: Clock, structure: Structure) -> Clock:
    """``clocks`` (one step's, leaves ``(3, ...)``) with the parents of a tree every mode
    shares: loop-invariant data, read by the step rather than sliced per step from the block's
    clocks (a gather whose indices are the same at every step)."""
    if structure.layout.weighted is not None or not structure.layout.shared_tree:
        return clocks
    parents = jnp.asarray(structure.parents)[0]
    return clocks._replace(parents=jnp.broadcast_to(parents, (len(STAGE_OFFSETS),) + parents.shape))


def stage(clocks: Clock, index: int) -> Clock:
    """One instant of a step's stacked clocks (index into `STAGE_OFFSETS`)."""
    return jax.tree_util.tree_map(lambda leaf: leaf[index], clocks)
