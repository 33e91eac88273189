"""The step function and the scan over the horizon (docs/model.md §4-§5).

Layout: inside the compiled loop every array carries the batch as its *last* axis, so that the
per-run arithmetic vectorises across runs; the public functions take and return the batch as
the *first* axis with plain ``vmap`` semantics (`simulate_batch` equals `jax.vmap(run)`).

The horizon is scanned in blocks of ``scenario.noise_block`` steps: the block's noise
(`masctl.engine.noise`) and time-only signals (`masctl.model.clock`) are computed at once, and the
error sums are folded per block (pairwise-style summation keeps float32 metrics accurate over 30,000
steps). The integrators are `masctl.model.integrators`; the smooth trigger for gradients is
`masctl.model.relaxed`.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from masctl.engine.noise import noise_block
from masctl.model import dynamics, metrics, trigger
from masctl.model import relaxed as soft
from masctl.model.clock import Clock, block_clocks, stage, step_clocks, with_tree
from masctl.model.dynamics import ContinuousState
from masctl.model.integrators import INTEGRATORS
from masctl.model.loop_params import LoopParams, loop_params
from masctl.model.scenario import Scenario
from masctl.model.structure import Structure, structure_of

#: Signals a trajectory run can record (each per step start, after the trigger decision).
#: The values per agent each holds: 1, or "n" (one per state k).
RECORDABLE: dict[str, int | str] = {
    "y": 1,
    "y_measured": 1,
    "target": 1,
    "y_d": 1,
    "tau1": 1,
    "z": "n",
    "w": 1,
    "v": 1,
    "Delta": 1,
    "triggered": 1,
    **{name: 1 for name in trigger.signal_names()},
    "D_hat": "n",
    "D_true": "n",
    "iota": "n",
    "alpha": "n",
    "beyond_bound": 1,
}


def signal_values(name: str, n_agents: int, n_states: int) -> int:
    """Values one step of the recorded signal ``name`` holds per run."""
    return n_agents * (n_states if RECORDABLE[name] == "n" else 1)


class Carry(NamedTuple):
    x: ContinuousState
    trig: trigger.TriggerState
    acc: metrics.Accumulators


def initial_state(
    scenario: Scenario, p: LoopParams, batch: int, dtype, structure: Structure | None = None
):
    """x(0), v(0), Δ(0) and η_d(0) (docs/model.md §5): ρ(0) = α(0) in order k = 1..n-1,
    then v(0) = w(0) evaluated with v = 0; ι(0) and the tree from ``structure`` (default:
    ``scenario``'s own)."""
    M, n, N = scenario.n_agents, scenario.n_states, len(scenario.rbf_centers)
    shape = (M, batch)
    if structure is None:
        structure = structure_of(scenario, dtype)
    iota0 = jnp.asarray(structure.initial_state, dtype)
    x = ContinuousState(
        iota=jnp.broadcast_to(iota0, (n,) + shape),
        q_hat=jnp.zeros((n,) + shape, dtype),
        theta=jnp.full((n, N) + shape, scenario.theta0, dtype),
        phi_hat=jnp.full(shape, scenario.phi_hat0, dtype),
        r_hat=jnp.full(shape, scenario.r_hat0, dtype),
        delta=jnp.zeros((n,) + shape, dtype),
        rho=jnp.zeros((n - 1,) + shape, dtype),
        rho_prime=jnp.zeros((n - 1,) + shape, dtype),
    )
    clock0 = stage(step_clocks(scenario, 0, dtype, structure=structure), 0)
    for k in range(n - 1):  # α_k(0) depends on ρ_{k-1}(0): fill the filter outputs in order
        sig = dynamics.evaluate(scenario, p, x, clock0)
        x = x._replace(rho=x.rho.at[k].set(sig.alpha[k]))
    sig = dynamics.evaluate(scenario, p, x, clock0)
    v0 = dynamics.control_input(p, sig, jnp.zeros(shape, dtype))
    Delta0 = jnp.broadcast_to(p.Delta0, shape).astype(dtype)
    return x, trigger.initial_state(p, v0, Delta0, shape, dtype)


def _largest_magnitude(x: ContinuousState, trig: trigger.TriggerState):
    """max |state| per run (NaN if any entry is NaN), over every state and the held input."""
    leaves = list(x) + [trig.v]
    per_leaf = [_max_rows(jnp.abs(leaf).reshape(-1, leaf.shape[-1])) for leaf in leaves]
    return functools.reduce(jnp.maximum, per_leaf)


#: Elements of the largest reduce that XLA's CPU backend compiles into the loop's own code: from
#: 4,096 input elements it offloads a max-reduce to a YNNPACK fusion, which keeps the step loop
#: from being compiled as one function and doubles the cost of every run-step.
INLINE_REDUCE_ELEMENTS = 4095


def _max_rows(x):
    """``max(x, axis=0)`` of a ``(rows, B)`` array: rows halved with elementwise maxima until
    at most `INLINE_REDUCE_ELEMENTS` elements are left, then one reduce (NaN propagates, and a
    maximum is exact in any order: the same value as one reduction). A small leaf is one
    reduce, as a plain ``jnp.max``; a large network's leaves stay out of YNNPACK, so the step
    loop is one function at any M."""
    while x.shape[0] > 1 and x.size > INLINE_REDUCE_ELEMENTS:
        half = x.shape[0] // 2
        top = jnp.maximum(x[:half], x[half : 2 * half])
        if x.shape[0] % 2:
            top = jnp.maximum(top, x[2 * half :])  # the odd row, against every row (idempotent)
        x = top
    return jnp.max(x, axis=0)


class HardLaw:
    """The reported model: eq. (11)'s law and the registered mechanisms' hard decisions."""

    name = "hard"

    @staticmethod
    def control_input(p, sig, v):
        return dynamics.control_input(p, sig, v)

    @staticmethod
    def decide(p, trig, w, s, dt):
        return trigger.decide(p, trig, w, s, dt)


HARD = HardLaw()

#: The law of a loop by name: the hard model, or the smooth one of `masctl.model.relaxed`.
LAWS = {"hard": HARD, "relaxed": soft.RELAXED}


@dataclass(frozen=True)
class LoopOptions:
    """Static choices of one compiled loop (hashable; one program per value).

    ``record``: signals of `RECORDABLE` to record; ``every``: keep every ``every``-th step of
    them; ``law``: ``"hard"`` or ``"relaxed"`` (the smooth trigger for gradients: needs a
    ``temperature`` leaf, reports fractional ``triggers``); ``remat``: `jax.checkpoint` each
    noise block, so reverse-mode gradients store one carry per block instead of every step;
    ``grad_window > 0``: stop the state's gradient every ``grad_window`` steps (truncated
    backpropagation for tuning; forward values are unchanged)."""

    record: tuple[str, ...] = ()
    every: int = 1
    law: str = "hard"
    remat: bool = False
    grad_window: int = 0

    @property
    def strategy(self) -> Any:
        return LAWS[self.law]


def step(
    scenario: Scenario,
    p: LoopParams,
    carry: Carry,
    s,
    noise,
    clocks: Clock,
    options: LoopOptions = LoopOptions(),
):
    """One step s (docs/model.md §5): controller at t_s, trigger and v update, metrics, advance, Δ.

    ``clocks`` are the step's time-only signals (`masctl.model.clock.step_clocks`); ``options.law``
    picks the hard model or the smooth trigger of `masctl.model.relaxed` (for gradients only).
    """
    x, trig, acc = carry
    held = trig
    bad = ~(_largest_magnitude(x, trig) <= scenario.divergence_bound)
    clock = stage(clocks, 0)
    sig = dynamics.evaluate(scenario, p, x, clock)
    law = options.strategy
    w = law.control_input(p, sig, trig.v)
    trig, fired, sigma = law.decide(p, trig, w, s, scenario.dt)
    valid = s < scenario.n_steps
    abs_true = jnp.abs(x.iota[0] - sig.target * sig.y_d)
    acc = metrics.accumulate(acc, jnp.abs(sig.tau[0]), abs_true, fired, s, valid, bad)
    out = _record(scenario, p, x, sig, trig, w, fired, clock, noise, options.record, held)
    x_next = INTEGRATORS[scenario.integrator](scenario, p, x, sig, trig.v, clocks, noise)
    Delta = trigger.advance_threshold(p, trig.Delta, sigma, scenario.dt)
    return Carry(x_next, trig._replace(Delta=Delta), acc), out


def _beyond_bound(scenario: Scenario, x: ContinuousState, held: trigger.TriggerState):
    """Per agent ``(M, B)``: any of its states or its held input non-finite or beyond the
    divergence bound at the step start (the run's divergence test, agent by agent)."""
    M, B = held.v.shape
    leaves = [jnp.abs(leaf).reshape(-1, M, B) for leaf in x] + [jnp.abs(held.v)[None]]
    largest = functools.reduce(jnp.maximum, [jnp.max(leaf, axis=0) for leaf in leaves])
    return ~(largest <= scenario.divergence_bound)


def _record(scenario, p, x, sig, trig, w, fired, clock, noise, record, held):
    available = {
        "y": lambda: x.iota[0],
        "y_measured": lambda: sig.pi[0],
        "target": lambda: jnp.broadcast_to(sig.target * sig.y_d, x.iota[0].shape),
        "y_d": lambda: jnp.broadcast_to(sig.y_d, x.iota[0].shape),
        "tau1": lambda: sig.tau[0],
        "z": lambda: jnp.stack(sig.z),
        "w": lambda: w,
        "v": lambda: trig.v,
        "Delta": lambda: trig.Delta,
        "triggered": lambda: fired,
        **trigger.signals(trig),
        "D_hat": lambda: jnp.stack(sig.D_hat),
        "D_true": lambda: dynamics.lumped_disturbance(scenario, p, x, sig, trig.v, clock, noise),
        "iota": lambda: x.iota,
        "alpha": lambda: jnp.stack(sig.alpha),
        "beyond_bound": lambda: _beyond_bound(scenario, x, held),
    }
    return {name: available[name]() for name in record}


def initial_carry(
    scenario: Scenario,
    leaves: Mapping[str, jnp.ndarray],
    relaxed: bool = False,
    structure: Structure | None = None,
) -> tuple[LoopParams, Carry]:
    """The loop's parameters (batch last) and its carry at step 0 for ``(B, M)`` leaves (what
    `masctl.engine.limits` sizes with `jax.eval_shape`)."""
    first = next(iter(leaves.values()))
    dtype, batch = first.dtype, first.shape[0]
    temperature = leaves["temperature"].T if relaxed else None
    p = loop_params({k: v.T for k, v in leaves.items()}, scenario.n_states, temperature)
    x, trig = initial_state(scenario, p, batch, dtype, structure)
    return p, Carry(x, trig, metrics.initial((scenario.n_agents, batch), dtype))


def simulate_core(
    scenario: Scenario,
    leaves: Mapping[str, jnp.ndarray],
    key_data,
    options: LoopOptions = LoopOptions(),
    structure: Structure | None = None,
):
    """Simulate a batch; ``leaves`` are ``(B, M)`` arrays, ``key_data`` the ``(B, ...)`` raw
    PRNG key data, ``options`` the loop's static choices (`LoopOptions`), ``structure`` the
    tree, switch steps and initial state shared by the batch (`masctl.model.structure`; default:
    ``scenario``'s own, as constants of the program). Returns metrics ``(B, M)``
    (``diverged`` ``(B,)``) and the recorded signals with time first and batch second.
    """
    if structure is None:
        structure = structure_of(scenario, next(iter(leaves.values())).dtype)
    p, carry0 = initial_carry(scenario, leaves, options.law == "relaxed", structure)
    dtype = carry0.trig.v.dtype
    K = scenario.noise_block
    n_blocks = -(-scenario.n_steps // K)

    def block(carry: Carry, b):
        steps = b * K + jnp.arange(K, dtype=jnp.int32)
        noise = noise_block(scenario, key_data, b * K, K, dtype) * _loop_fence(b, dtype)
        clocks = block_clocks(scenario, steps, dtype, structure=structure, shared=True)
        body = functools.partial(_scan_step, scenario, p, options, structure)
        inner = carry._replace(acc=metrics.clear_sums(carry.acc))
        inner, out = lax.scan(body, inner, (steps, noise, clocks))
        return inner._replace(acc=metrics.merge_sums(carry.acc, inner.acc)), out

    block_fn = jax.checkpoint(block) if options.remat else block
    carry, out = lax.scan(block_fn, carry0, jnp.arange(n_blocks, dtype=jnp.int32))
    result = {
        name: value.T
        for name, value in metrics.finalize(carry.acc, scenario.n_steps, scenario.dt).items()
    }
    trajectory = {
        name: _time_batch(value, scenario.n_steps, options.every) for name, value in out.items()
    }
    return result, trajectory


def _loop_fence(b, dtype):
    """Exactly 1, from a 1x1 Cholesky factorisation: a LAPACK custom call, which XLA's CPU pass
    that compiles small while loops as one function never applies to a loop containing one.

    Multiplying each noise block by it keeps the block loop a runtime loop while the step
    loop inside it is compiled as one function (`masctl.base.cpu`). With the block loop compiled as
    one function too, a run's rounding depends on the device count (a moved trigger instant
    within a second); with the fence results are bit-identical for any batch, call size or
    device count (tests/test_runner.py). ``b`` keeps the call inside the loop (a constant
    operand would be hoisted out of it)."""
    one = b.astype(dtype) * 0.0 + 1.0
    return lax.linalg.cholesky(jnp.full((1, 1), one, dtype))[0, 0]


def _scan_step(scenario, p, options, structure, carry, inputs):
    s, noise, clocks = inputs
    clocks = with_tree(clocks, structure)  # the block's clocks are shared by the batch
    if options.grad_window > 0:
        cut = s % options.grad_window == 0
        x, trig = jax.tree_util.tree_map(
            lambda a: jnp.where(cut, lax.stop_gradient(a), a), (carry.x, carry.trig)
        )
        carry = carry._replace(x=x, trig=trig)
    return step(scenario, p, carry, s, noise, clocks, options)


def _time_batch(value, n_steps, every):
    """(blocks, K, ..., B) -> (steps / every, B, ...): time first, batch second."""
    flat = value.reshape((-1,) + value.shape[2:])[:n_steps:every]
    return jnp.moveaxis(flat, -1, 1)
