"""Smooth relaxation of the hybrid trigger, for gradients only (the reported model stays hard).

The two discontinuities of the loop, the trigger decision ``|σ| >= threshold`` (eq. 10) and the
``|v| < H`` switch of (Δ̄, ϖ̄) (eq. 11), are replaced by logistic sigmoids of their margins with
temperature ``T = p.temperature`` (same units as the margin): a soft decision
``q = sigmoid((|σ| - threshold) / T)`` blends the held input, ``v ← v + q (w - v)``, and counts
``q`` as a fractional trigger. As ``T → 0`` both tend to the hard model.

A mechanism is relaxed when its registry entry declares a relaxed form
(`masctl.mechanisms.Mechanism.relaxed`): of the shipped ones only the paper's event mechanism
(FT / RT / ST, any ``H``), whose form is in `masctl.mechanisms.event`. With one relaxed form the
relaxed step reads neither ``mechanism`` nor the other mechanisms' parameters (`unrelaxed`), so
it models every run as eq. (10). `check_relaxable` refuses a parameter set that asks for a
mechanism without one.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from masctl import mechanisms
from masctl.model.controller import backstepping
from masctl.params import ParameterError


def unrelaxed() -> tuple[str, ...]:
    """``mechanism`` and the parameters of the mechanisms without a relaxed form, which the
    relaxation ignores (`masctl.mechanisms.unrelaxed_parameters`)."""
    return mechanisms.unrelaxed_parameters()


def check_relaxable(params: Mapping[str, Any]) -> None:
    """Raise `ParameterError` unless every ``mechanism`` value is a mechanism with a relaxed
    form (the paper's event mechanism, eq. 10, and plug-ins that declare one)."""
    allowed = mechanisms.relaxable()
    code = np.asarray(params.get("mechanism", allowed[0]), np.float64)
    bad = ~np.isin(code, allowed)
    if np.any(bad):
        name = mechanisms.names()[int(code.flat[int(np.argmax(bad))])]
        shown = ", ".join(f"{c} ({mechanisms.names()[c]})" for c in allowed)
        event = mechanisms.registered()[allowed[0]]
        kinds = " / ".join(a.name for a in event.names())
        raise ParameterError(
            f"parameter 'mechanism' = {name}: the relaxed trigger (gradient tuning) models the "
            f"paper's {event.name} mechanism only ({kinds}) and mechanisms that declare a "
            f"relaxed form; allowed: {shown}"
        )


def control_input(p, sig, v):
    """w of eq. (11) with the |v| < H switch relaxed."""
    relative = backstepping.relative_weight(p, v)
    delta_bar = relative * p.Delta0
    varpi_bar = relative * p.varpi1 + (1.0 - relative) * p.varpi2
    return backstepping.law_with_thresholds(p, sig.alpha[-1], sig.z[-1], delta_bar, varpi_bar)


def decide(p, state, w, s=None, dt=None):
    """The relaxed forms of the registered mechanisms, the run's selected by its code (with one
    relaxed mechanism, its form alone): the blended state, the fractional trigger and the
    residual σ."""
    forms = [(c, mechanisms.registered()[c].relaxed) for c in mechanisms.relaxable()]
    out = forms[0][1].decide(p, state, w)
    for c, form in forms[1:]:
        other = form.decide(p, state, w)
        out = jax.tree_util.tree_map(
            lambda a, b, c=c: jnp.where(p.mechanism == c, a, b), other, out
        )
    return out


class RelaxedLaw:
    """The smooth loop for gradients: `control_input` and `decide` of this module."""

    name = "relaxed"
    control_input = staticmethod(control_input)
    decide = staticmethod(decide)


RELAXED = RelaxedLaw()
