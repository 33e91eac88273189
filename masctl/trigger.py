"""Switching-threshold event trigger, eq. (10) (docs/model.md §4).

FT (H = 0), RT (H = ∞) and ST (0 < H < ∞) are one code path: the held input's magnitude picks
the relative rule ``|σ| >= Δ|v| + ϖ̄₁`` while ``|v| < H`` and the fixed rule ``|σ| >= ϖ̄₂`` after.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp


class TriggerState(NamedTuple):
    """Event-held command ``v`` (what the actuator receives) and dynamic threshold ``Δ``."""

    v: jnp.ndarray
    Delta: jnp.ndarray


def threshold(p, v, Delta):
    """The right-hand side of eq. (10) for the currently held input ``v``."""
    return jnp.where(jnp.abs(v) < p.H, Delta * jnp.abs(v) + p.varpi1, p.varpi2)


def decide(p, state: TriggerState, w) -> tuple[TriggerState, jnp.ndarray, jnp.ndarray]:
    """Trigger decision at a step start: ``v ← w`` where ``|w - v|`` reaches the threshold.

    Returns the state with the new ``v`` (``Δ`` unchanged), the trigger mask and the
    post-decision mismatch ``σ = w - v`` that drives the Δ update (0 where it triggered).
    """
    sigma = w - state.v
    fired = jnp.abs(sigma) >= threshold(p, state.v, state.Delta)
    v = jnp.where(fired, w, state.v)
    return TriggerState(v, state.Delta), fired, w - v


def advance_threshold(p, Delta, sigma, dt):
    """Exact step of the stiff dΔ/dt = -g Δ σ²: Δ ← Δ exp(-g σ² dt), so 0 < Δ <= Δ₀ always.

    The exact solution never reaches 0; floating point would (exp underflows for huge σ), so Δ
    is floored at the dtype's smallest normal number to keep the invariant Δ > 0, and σ² is
    capped at the largest finite number so that g = 0 with an overflowing σ leaves Δ alone.
    """
    sigma_sq = jnp.minimum(jnp.square(sigma), jnp.finfo(Delta.dtype).max)
    decayed = Delta * jnp.exp(-p.g * sigma_sq * dt)
    return jnp.maximum(decayed, jnp.finfo(decayed.dtype).tiny)
