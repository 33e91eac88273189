"""The step function, integrators and the scan over the horizon (SPEC §4-§5).

Layout: inside the compiled loop every array carries the batch as its *last* axis, so that the
per-run arithmetic vectorises across runs; the public functions take and return the batch as
the *first* axis with plain ``vmap`` semantics (`simulate_batch` equals `jax.vmap(run)`).

The horizon is scanned in blocks of ``scenario.noise_block`` steps: the block's noise is drawn
at once, counter-based (a draw depends on the seed and the step only, never on the batch,
chunking, devices or block size), and the error sums are folded per block (pairwise-style
summation keeps float32 metrics accurate over 30,000 steps).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from masctl import dynamics, metrics, trigger
from masctl.clock import Clock, block_clocks, stage, step_clocks
from masctl.dynamics import ContinuousState
from masctl.params import PARAMETERS, parameter_names
from masctl.scenario import Scenario

#: Signals a trajectory run can record (each per step start, after the trigger decision).
RECORDABLE = (
    "y",
    "y_measured",
    "target",
    "y_d",
    "tau1",
    "z",
    "w",
    "v",
    "Delta",
    "triggered",
    "D_hat",
    "D_true",
    "iota",
    "alpha",
)


class Carry(NamedTuple):
    x: ContinuousState
    trig: trigger.TriggerState
    acc: metrics.Accumulators


def seed_keys(seeds) -> jnp.ndarray:
    """Raw threefry key data ``(B, 2)`` of ``jax.random.key(seed)`` for each seed."""
    seeds = jnp.asarray(seeds, dtype=jnp.uint32)
    return jax.vmap(lambda s: jax.random.key_data(jax.random.key(s)))(seeds)


def gather_params(scenario: Scenario, leaves: Mapping[str, jnp.ndarray]) -> dict:
    """Group the flat leaves for the controller: per-state names become lists over k."""
    n = scenario.n_states
    p: dict[str, Any] = {}
    for spec in PARAMETERS:
        if spec.per_state:
            p[spec.name] = [leaves[f"{spec.name}{k}"] for k in range(1, n + 1)]
        else:
            p[spec.name] = leaves[spec.name]
    return p


def initial_state(scenario: Scenario, p: dict, batch: int, dtype):
    """x(0), v(0) and Δ(0) (SPEC §5): ρ(0) = α(0) in order k = 1..n-1, v(0) = w(0) with v = 0."""
    M, n, N = scenario.n_agents, scenario.n_states, len(scenario.rbf_centers)
    shape = (M, batch)
    iota0 = jnp.asarray(np.asarray(scenario.initial_state).T[:, :, None], dtype)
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
    clock0 = stage(step_clocks(scenario, 0, dtype), 0)
    for k in range(n - 1):  # α_k(0) depends on ρ_{k-1}(0): fill the filter outputs in order
        sig = dynamics.evaluate(scenario, p, x, clock0)
        x = x._replace(rho=x.rho.at[k].set(sig.alpha[k]))
    sig = dynamics.evaluate(scenario, p, x, clock0)
    v0 = dynamics.control_input(p, sig, jnp.zeros(shape, dtype))
    Delta0 = jnp.broadcast_to(p["Delta0"], shape).astype(dtype)
    return x, trigger.TriggerState(v0, Delta0)


def _euler(scenario, p, x, sig0, v, clocks, noise):
    k1 = dynamics.derivative(scenario, p, x, sig0, v, stage(clocks, 0), noise)
    return dynamics.tree_axpy(scenario.dt, k1, x)


def _rk4(scenario, p, x, sig0, v, clocks, noise):
    """Classical RK4 with v and the noise held; stage 1 reuses the step-start signals (they do
    not depend on v) but is assembled with the new v. ``clocks`` holds the step's instants t,
    t + dt/2, t + dt (`masctl.clock.step_clocks`). The stages are written out: measured here,
    that is 2.3x faster than a `fori_loop` over stages 2-4 (whose carry copies dominate)."""
    dt = scenario.dt
    k1 = dynamics.derivative(scenario, p, x, sig0, v, stage(clocks, 0), noise)
    total, k_prev = k1, k1
    for offset, weight, instant in ((0.5, 2.0, 1), (0.5, 2.0, 1), (1.0, 1.0, 2)):
        x_stage = dynamics.tree_axpy(offset * dt, k_prev, x)
        clock = stage(clocks, instant)
        sig = dynamics.evaluate(scenario, p, x_stage, clock)
        k_prev = dynamics.derivative(scenario, p, x_stage, sig, v, clock, noise)
        total = dynamics.tree_axpy(weight, k_prev, total)
    return dynamics.tree_axpy(dt / 6.0, total, x)


INTEGRATORS = {"rk4": _rk4, "euler": _euler}


def _largest_magnitude(x: ContinuousState, trig: trigger.TriggerState):
    """max |state| per run (NaN if any entry is NaN), over every state and the held input."""
    leaves = list(x) + [trig.v]
    per_leaf = [jnp.max(jnp.abs(leaf).reshape(-1, leaf.shape[-1]), axis=0) for leaf in leaves]
    return functools.reduce(jnp.maximum, per_leaf)


def step(
    scenario: Scenario,
    p: dict,
    carry: Carry,
    s,
    noise,
    clocks: Clock,
    record: Sequence[str] = (),
    relaxed: bool = False,
):
    """One step s (SPEC §5): controller at t_s, trigger and v update, metrics, advance, Δ.

    ``clocks`` are the step's time-only signals (`masctl.clock.step_clocks`); ``relaxed`` swaps
    in the smooth trigger of `masctl.relaxed` (for gradients only).
    """
    x, trig, acc = carry
    bad = ~(_largest_magnitude(x, trig) <= scenario.divergence_bound)
    clock = stage(clocks, 0)
    sig = dynamics.evaluate(scenario, p, x, clock)
    if relaxed:
        from masctl import relaxed as soft

        w = soft.control_input(p, sig, trig.v)
        trig, fired, sigma = soft.decide(p, trig, w)
    else:
        w = dynamics.control_input(p, sig, trig.v)
        trig, fired, sigma = trigger.decide(p, trig, w)
    valid = s < scenario.n_steps
    abs_true = jnp.abs(x.iota[0] - sig.target * sig.y_d)
    acc = metrics.accumulate(acc, jnp.abs(sig.tau[0]), abs_true, fired, s, valid, bad)
    out = _record(scenario, p, x, sig, trig, w, fired, clock, noise, record)
    x_next = INTEGRATORS[scenario.integrator](scenario, p, x, sig, trig.v, clocks, noise)
    Delta = trigger.advance_threshold(p, trig.Delta, sigma, scenario.dt)
    return Carry(x_next, trig._replace(Delta=Delta), acc), out


def _record(scenario, p, x, sig, trig, w, fired, clock, noise, record):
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
        "D_hat": lambda: jnp.stack(sig.D_hat),
        "D_true": lambda: dynamics.lumped_disturbance(scenario, p, x, sig, trig.v, clock, noise),
        "iota": lambda: x.iota,
        "alpha": lambda: jnp.stack(sig.alpha),
    }
    return {name: available[name]() for name in record}


#: Threefry-2x32 rotation constants, alternating per group of four rounds (Salmon et al. 2011).
THREEFRY_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def threefry2x32(key0, key1, count0, count1):
    """The Threefry-2x32 hash with 20 rounds (Salmon et al., SC 2011): the bits of JAX's
    ``threefry2x32_p``, written out as straight-line uint32 arithmetic (exact, so the same bits).

    JAX lowers its primitive on CPU as a loop of 5 iterations over whole arrays, which XLA runs
    as a runtime loop copying each ``(K, n*M/2, B)`` operand per iteration; written out, the
    hash fuses into the kernels that turn its bits into normals: no loop, no copies (the noise
    of a block of 250 steps x 32 runs: 0.70 vs 1.08 ms on one core).
    """
    keys = (key0, key1, key0 ^ key1 ^ np.uint32(0x1BD11BDA))
    x0, x1 = count0 + keys[0], count1 + keys[1]
    for group in range(5):
        for rotation in THREEFRY_ROTATIONS[group % 2]:
            x0 = x0 + x1
            x1 = (x1 << np.uint32(rotation)) | (x1 >> np.uint32(32 - rotation))
            x1 = x0 ^ x1
        x0 = x0 + keys[(group + 1) % 3]
        x1 = x1 + keys[(group + 2) % 3] + np.uint32(group + 1)
    return x0, x1


def _noise_block(scenario: Scenario, key_data, first_step, steps: int, dtype):
    """ξ for ``steps`` steps from ``first_step``, ``(steps, n, M, B)``, batch-last.

    Counter-based: the Threefry-2x32 hash of (run key, step, word) gives each draw, so a draw
    depends on the seed and the step only: never on the batch, its order, the chunking, the
    devices or the block size. Uniform bits become normals by ``√2 erf⁻¹(u)``, u ∈ (-1, 1).
    """
    M, n = scenario.n_agents, scenario.n_states
    batch = key_data.shape[0]
    if scenario.noise_amplitude == 0.0:
        return jnp.zeros((steps, n, M, batch), dtype)
    words = n * M
    step = (first_step + jnp.arange(steps, dtype=jnp.int32)).astype(jnp.uint32)
    pair = jnp.arange((words + 1) // 2, dtype=jnp.uint32)
    k0, k1 = key_data[:, 0][None, None, :], key_data[:, 1][None, None, :]
    hi, lo = threefry2x32(*jnp.broadcast_arrays(k0, k1, step[:, None, None], pair[None, :, None]))
    # Normals of each half, then joined: joining the bits first put the concatenation inside
    # the hash's fused kernel, whose per-element operand choice LLVM does not vectorise
    # (measured 1323 vs 1115 ns per run-step on one core, same bits).
    normal = jnp.concatenate([_bits_to_normal(hi, dtype), _bits_to_normal(lo, dtype)], axis=1)
    return normal[:, :words].reshape(steps, n, M, batch)


def _bits_to_normal(bits, dtype):
    """Standard normals from uniform uint32 bits: ``√2 erf⁻¹(u)``, u on a symmetric grid."""
    mantissa = (bits >> 9).astype(dtype) * (2.0**-23)  # [0, 1) on a 2^-23 grid
    u = 2.0 * mantissa - (1.0 - 2.0**-23)  # symmetric in (-1, 1)
    return math.sqrt(2.0) * lax.erf_inv(u)  # a Python float stays weakly typed


def simulate_core(
    scenario: Scenario,
    leaves: Mapping[str, jnp.ndarray],
    key_data,
    record: Sequence[str] = (),
    every: int = 1,
    relaxed: bool = False,
    remat: bool = False,
    grad_window: int = 0,
):
    """Simulate a batch; ``leaves`` are ``(B, M)`` arrays, ``key_data`` the ``(B, ...)`` raw
    PRNG key data. Returns metrics ``(B, M)`` (``diverged`` ``(B,)``) and the recorded signals
    with time first and batch second.

    ``relaxed`` uses the smooth trigger (needs a ``temperature`` leaf and reports fractional
    ``triggers``); ``remat`` wraps each noise block in `jax.checkpoint`, so reverse-mode
    gradients through the horizon store one carry per block instead of every step;
    ``grad_window > 0`` stops the state's gradient every ``grad_window`` steps (truncated
    backpropagation for tuning; forward values are unchanged).
    """
    first = next(iter(leaves.values()))
    dtype, batch = first.dtype, first.shape[0]
    p = gather_params(scenario, {name: value.T for name, value in leaves.items()})
    if relaxed:
        p["temperature"] = leaves["temperature"].T
    x, trig = initial_state(scenario, p, batch, dtype)
    acc = metrics.initial((scenario.n_agents, batch), dtype)
    K = scenario.noise_block
    n_blocks = -(-scenario.n_steps // K)

    def block(carry: Carry, b):
        steps = b * K + jnp.arange(K, dtype=jnp.int32)
        noise = _noise_block(scenario, key_data, b * K, K, dtype) * _loop_fence(b, dtype)
        clocks = block_clocks(scenario, steps, dtype)  # once per block, shared by the batch
        body = functools.partial(_scan_step, scenario, p, record, relaxed, grad_window)
        inner = carry._replace(acc=metrics.clear_sums(carry.acc))
        inner, out = lax.scan(body, inner, (steps, noise, clocks))
        return inner._replace(acc=metrics.merge_sums(carry.acc, inner.acc)), out

    block_fn = jax.checkpoint(block) if remat else block
    carry, out = lax.scan(block_fn, Carry(x, trig, acc), jnp.arange(n_blocks, dtype=jnp.int32))
    result = {
        name: value.T
        for name, value in metrics.finalize(carry.acc, scenario.n_steps, scenario.dt).items()
    }
    trajectory = {name: _time_batch(value, scenario.n_steps, every) for name, value in out.items()}
    return result, trajectory


def _loop_fence(b, dtype):
    """Exactly 1, from a 1x1 Cholesky factorisation: a LAPACK custom call, which XLA's CPU pass
    that compiles small while loops as one function never applies to a loop containing one.

    Multiplying each noise block by it keeps the block loop a runtime loop while the step
    loop inside it is compiled as one function (`masctl._xla`). Measured: with the block loop
    compiled as one function too, a run's results depend on the device count (three runs
    over two devices against the same run alone: 3-8 triggers apart after 0.6 s); with the
    fence they are bit-identical for any batch, call size or device count (tests). ``b``
    keeps the call inside the loop (a constant operand would be hoisted out of it)."""
    one = b.astype(dtype) * 0.0 + 1.0
    return lax.linalg.cholesky(jnp.full((1, 1), one, dtype))[0, 0]


def _scan_step(scenario, p, record, relaxed, grad_window, carry, inputs):
    s, noise, clocks = inputs
    if grad_window > 0:
        cut = s % grad_window == 0
        x, trig = jax.tree_util.tree_map(
            lambda a: jnp.where(cut, lax.stop_gradient(a), a), (carry.x, carry.trig)
        )
        carry = carry._replace(x=x, trig=trig)
    return step(scenario, p, carry, s, noise, clocks, record, relaxed)


def _time_batch(value, n_steps, every):
    """(blocks, K, ..., B) -> (steps / every, B, ...): time first, batch second."""
    flat = value.reshape((-1,) + value.shape[2:])[:n_steps:every]
    return jnp.moveaxis(flat, -1, 1)


def expand_params(
    scenario: Scenario,
    params: Mapping[str, object],
    batch: int,
    dtype,
    batched: Mapping[str, object] | None = None,
    xp: Any = jnp,
) -> dict:
    """Broadcast every leaf to ``(batch, M)``: shared leaves are scalars or ``(M,)``, leaves in
    ``batched`` have a leading batch axis: ``(batch,)`` or ``(batch, M)``.

    ``xp=numpy`` builds host arrays (no eager JAX ops to compile for each new batch size);
    the default works on traced values too."""
    M = scenario.n_agents
    out = {}
    batched = dict(batched or {})
    for name in parameter_names(scenario.n_states):
        if name in batched:
            value = xp.asarray(batched[name], dtype)
            value = value[:, None] if value.ndim == 1 else value
        else:
            value = xp.asarray(params[name], dtype)
        out[name] = xp.broadcast_to(value, (batch, M))
    return out


def draw_noise(scenario: Scenario, seed: int, n_steps: int | None = None, dtype=jnp.float32):
    """The standard-normal draws ξ a run with ``seed`` sees, ``(steps, M, n)`` (for checks)."""
    n_steps = scenario.n_steps if n_steps is None else n_steps
    unit = scenario.replace(noise_amplitude=1.0)
    block = _noise_block(unit, seed_keys([seed]), 0, n_steps, dtype)[..., 0]
    return np.asarray(block).transpose(0, 2, 1)
