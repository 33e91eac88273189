"""Trigger mechanisms: when the held input v takes the continuous law's w (docs/model.md §4).

The mechanism is the traced parameter ``mechanism`` (a code of `MECHANISMS`), so one compiled
program runs every mechanism and a batch may mix them: each rule is computed and the fired mask
is selected with ``jnp.where``.

* ``event`` (0): the switching-threshold rule of eq. (10) (§4.1). FT (H = 0), RT (H = ∞) and ST
  (0 < H < ∞) are one code path: the held input's magnitude picks the relative rule
  ``|σ| >= Δ|v| + ϖ̄₁`` while ``|v| < H`` and the fixed rule ``|σ| >= ϖ̄₂`` after.
* ``periodic`` (1): v ← w at the steps s = k, 2k, 3k, ... with k = trigger_period / dt (§4.3);
  the initial transmission is the update at s = 0.
* ``dynamic`` (2): Girard's dynamic rule built on eq. (10)'s threshold, with one internal
  variable η_d per agent (§4.4).
* ``continuous`` (3): v ← w at every step s >= 1, the limit of both.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

#: Mechanism names; a mechanism's code (the value of the parameter ``mechanism``) is its index.
MECHANISMS = ("event", "periodic", "dynamic", "continuous")
EVENT, PERIODIC, DYNAMIC, CONTINUOUS = range(len(MECHANISMS))


class TriggerState(NamedTuple):
    """Event-held command ``v`` (what the actuator receives), the paper's dynamic threshold
    ``Δ`` (§4.2), the dynamic trigger's internal variable ``eta`` (η_d, §4.4) and ``since``,
    the steps since the last periodic update (int32; 0 at step 0, §4.3)."""

    v: jnp.ndarray
    Delta: jnp.ndarray
    eta: jnp.ndarray
    since: jnp.ndarray


def threshold(p, v, Delta):
    """The right-hand side of eq. (10) for the currently held input ``v``."""
    return jnp.where(jnp.abs(v) < p.H, Delta * jnp.abs(v) + p.varpi1, p.varpi2)


def period_steps(p, dt):
    """k = trigger_period / dt as an integer (exact for the whole-step periods the host admits,
    `masctl.params.check_timing`); at least 1."""
    return jnp.maximum(jnp.round(p.trigger_period / dt), 1.0).astype(jnp.int32)


def dynamic_rates(p, dt):
    """(e^{-β dt}, (1 - e^{-β dt}) / β) of the exact η_d step (§4.4); the gain is dt at β = 0."""
    beta = p.trigger_beta
    positive = beta > 0
    gain = jnp.where(positive, -jnp.expm1(-beta * dt) / jnp.where(positive, beta, 1.0), dt)
    return jnp.exp(-beta * dt), gain


def advance_dynamic(p, eta, margin, dt):
    """Exact solution of dη_d/dt = -β η_d + margin over one step with the margin held (§4.4)."""
    decay, gain = dynamic_rates(p, dt)
    return decay * eta + gain * margin


def decide(p, state: TriggerState, w, s, dt) -> tuple[TriggerState, jnp.ndarray, jnp.ndarray]:
    """Trigger decision at the start of step ``s``: ``v ← w`` where the run's mechanism fires.

    Returns the state with the new ``v`` and η_d (``Δ`` unchanged), the trigger mask and the
    post-decision mismatch ``σ = w - v`` that drives the Δ update (0 where it triggered).
    """
    sigma = w - state.v
    level = threshold(p, state.v, state.Delta)
    event = jnp.abs(sigma) >= level
    # Girard: fire when η_d + θ (level - |σ|) <= 0, written so that θ = ∞ is exactly eq. (10).
    dynamic = level - jnp.abs(sigma) <= -state.eta / p.trigger_theta
    # Steps s = k, 2k, ... counted in the state: a vector integer remainder s % k would not
    # vectorise on CPUs.
    since = jnp.where(s > 0, state.since + 1, 0)
    periodic = since >= period_steps(p, dt)
    code = p.mechanism
    fired = jnp.where(
        code == PERIODIC,
        periodic,
        jnp.where(code == DYNAMIC, dynamic, jnp.where(code == CONTINUOUS, s > 0, event)),
    )
    v = jnp.where(fired, w, state.v)
    after = w - v
    margin = threshold(p, v, state.Delta) - jnp.abs(after)
    # The floor only absorbs rounding: with θ >= (e^{β dt} - 1)/β the exact step stays >= 0.
    eta = jnp.maximum(advance_dynamic(p, state.eta, margin, dt), 0.0)
    eta = jnp.where(code == DYNAMIC, eta, state.eta)
    return TriggerState(v, state.Delta, eta, jnp.where(periodic, 0, since)), fired, after


def advance_threshold(p, Delta, sigma, dt):
    """Exact step of the stiff dΔ/dt = -g Δ σ²: Δ ← Δ exp(-g σ² dt), so 0 < Δ <= Δ₀ always.

    The exact solution never reaches 0; floating point would (exp underflows for huge σ), so Δ
    is floored at the dtype's smallest normal number to keep the invariant Δ > 0, and σ² is
    capped at the largest finite number so that g = 0 with an overflowing σ leaves Δ alone.
    """
    sigma_sq = jnp.minimum(jnp.square(sigma), jnp.finfo(Delta.dtype).max)
    decayed = Delta * jnp.exp(-p.g * sigma_sq * dt)
    return jnp.maximum(decayed, jnp.finfo(decayed.dtype).tiny)
