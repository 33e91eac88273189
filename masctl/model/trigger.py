"""The trigger decision of one step: when the held input v takes the continuous law's w
(docs/model.md §4).

The mechanism is the traced parameter ``mechanism`` (a code of the registry,
`masctl.mechanisms`), so one compiled program runs every registered mechanism and a batch may
mix them: each mechanism's rule is computed and the fired mask is selected with ``jnp.where``,
the first mechanism (the paper's event rule, eq. 10) being the fallback.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from masctl import mechanisms
from masctl.mechanisms import Step, threshold


class TriggerState(NamedTuple):
    """Event-held command ``v`` (what the actuator receives), the paper's dynamic threshold
    ``Δ`` (§4.2) and ``local``, each registered mechanism's own state in code order (η_d of
    the dynamic trigger, the periodic trigger's step count, ...)."""

    v: jnp.ndarray
    Delta: jnp.ndarray
    local: tuple[Any, ...]


def initial_state(p, v0, Delta0, shape, dtype) -> TriggerState:
    """The trigger state at step 0: ``v(0)``, ``Δ(0)`` and every mechanism's initial state."""
    local = tuple(m.initial(p, shape, dtype) for m in mechanisms.registered())
    return TriggerState(v0, Delta0, local)


def signals(state: TriggerState) -> dict[str, Any]:
    """The recordable signals of the mechanisms' states (``eta``: η_d of the dynamic trigger)."""
    out = {}
    for m, local in zip(mechanisms.registered(), state.local):
        out.update({name: (lambda f=f, x=local: f(x)) for name, f in m.signals.items()})
    return out


def signal_names() -> tuple[str, ...]:
    """The names of `signals`."""
    return tuple(name for m in mechanisms.registered() for name in m.signals)


def decide(p, state: TriggerState, w, s, dt) -> tuple[TriggerState, jnp.ndarray, jnp.ndarray]:
    """Trigger decision at the start of step ``s``: ``v ← w`` where the run's mechanism fires.

    Returns the state with the new ``v`` and mechanism states (``Δ`` unchanged), the trigger
    mask and the post-decision mismatch ``σ = w - v`` that drives the Δ update (0 where it
    triggered).
    """
    sigma = w - state.v
    step = Step(state.v, w, sigma, threshold(p, state.v, state.Delta), state.Delta, s, dt)
    registered = mechanisms.registered()
    decided = [m.fires(p, local, step) for m, local in zip(registered, state.local)]
    code = p.mechanism
    fired = decided[0][0]
    for c in range(len(registered) - 1, 0, -1):  # the last code innermost, the first outermost
        fired = jnp.where(code == c, decided[c][0], fired)
    v = jnp.where(fired, w, state.v)
    after = w - v
    local = tuple(
        m.advance(p, pending, mask, step, v, after, code == c)
        for c, (m, (mask, pending)) in enumerate(zip(registered, decided))
    )
    return TriggerState(v, state.Delta, local), fired, after


def advance_threshold(p, Delta, sigma, dt):
    """Exact step of the stiff dΔ/dt = -g Δ σ²: Δ ← Δ exp(-g σ² dt), so 0 < Δ <= Δ₀ always.

    The exact solution never reaches 0; floating point would (exp underflows for huge σ), so Δ
    is floored at the dtype's smallest normal number to keep the invariant Δ > 0, and σ² is
    capped at the largest finite number so that g = 0 with an overflowing σ leaves Δ alone.
    """
    sigma_sq = jnp.minimum(jnp.square(sigma), jnp.finfo(Delta.dtype).max)
    decayed = Delta * jnp.exp(-p.g * sigma_sq * dt)
    return jnp.maximum(decayed, jnp.finfo(decayed.dtype).tiny)
