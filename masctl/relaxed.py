"""Smooth relaxation of the hybrid trigger, for gradients only (the reported model stays hard).

The two discontinuities of the loop, the trigger decision ``|σ| >= threshold`` (eq. 10) and the
``|v| < H`` switch of (Δ̄, ϖ̄) (eq. 11), are replaced by logistic sigmoids of their margins with
temperature ``T = p.temperature`` (same units as the margin): a soft decision
``q = sigmoid((|σ| - threshold) / T)`` blends the held input, ``v ← v + q (w - v)``, and counts
``q`` as a fractional trigger. As ``T → 0`` both tend to the hard model.

Only the paper's event mechanism is relaxed (FT / RT / ST, any ``H``): the relaxed step reads
neither ``mechanism`` nor the periodic and dynamic triggers' parameters (`UNRELAXED`), so it
models every run as eq. (10). `check_relaxable` refuses a parameter set that asks for another
mechanism.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from masctl import trigger
from masctl.controller import backstepping
from masctl.params import ParameterError

#: Parameters of the periodic, dynamic and continuous triggers, which the relaxation ignores.
UNRELAXED = ("mechanism", "trigger_period", "trigger_beta", "trigger_theta", "trigger_eta0")


def check_relaxable(params: Mapping[str, Any]) -> None:
    """Raise `ParameterError` unless every ``mechanism`` value is the event mechanism (eq. 10),
    the only one the relaxed trigger models."""
    code = np.asarray(params.get("mechanism", trigger.EVENT), np.float64)
    if np.any(code != trigger.EVENT):
        name = trigger.MECHANISMS[int(code.flat[int(np.argmax(code != trigger.EVENT))])]
        raise ParameterError(
            f"parameter 'mechanism' = {name}: the relaxed trigger (gradient tuning) models the "
            f"paper's event mechanism only (FT / RT / ST); allowed: 0 (event)"
        )


def _soft_below(a, b, temperature):
    """≈ 1 where a < b, ≈ 0 where a > b (a sigmoid of the margin)."""
    return jax.nn.sigmoid((b - a) / temperature)


def _relative_weight(p, v):
    """Soft version of ``|v| < H`` (exactly 1 for H = ∞, where the sigmoid would give NaN)."""
    relative = _soft_below(jnp.abs(v), p.H, p.temperature)
    return jnp.where(jnp.isinf(p.H), 1.0, relative)


def control_input(p, sig, v):
    """w of eq. (11) with the |v| < H switch relaxed."""
    relative = _relative_weight(p, v)
    delta_bar = relative * p.Delta0
    varpi_bar = relative * p.varpi1 + (1.0 - relative) * p.varpi2
    return backstepping.law_with_thresholds(p, sig.alpha[-1], sig.z[-1], delta_bar, varpi_bar)


def decide(p, state: trigger.TriggerState, w):
    """Soft trigger: returns the blended state, the fractional trigger and the residual σ."""
    relative = _relative_weight(p, state.v)
    level = relative * (state.Delta * jnp.abs(state.v) + p.varpi1) + (1 - relative) * p.varpi2
    sigma = w - state.v
    fired = jax.nn.sigmoid((jnp.abs(sigma) - level) / p.temperature)
    v = state.v + fired * sigma
    return state._replace(v=v), fired, w - v
