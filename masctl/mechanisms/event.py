"""The paper's event mechanism, eq. (10) (docs/model.md §4.1): fire when ``|σ| >= threshold``.

FT (H = 0), RT (H = ∞) and ST (0 < H < ∞) are one code path: the held input's magnitude picks
the relative rule ``|σ| >= Δ|v| + ϖ̄₁`` while ``|v| < H`` and the fixed rule ``|σ| >= ϖ̄₂``
after. It is the registry's first mechanism (code 0), the one every other one falls back to.
"""

from __future__ import annotations

import math
from typing import Any

from masctl.lazy import LazyModule, jax, jnp
from masctl.mechanisms.base import Alias, Mechanism, Relaxed
from masctl.params import core_spec

backstepping: Any = LazyModule("masctl.model.controller.backstepping")

#: ST's switching level: the registry's default of H.
ST_LEVEL = float(core_spec("H").default)


def relaxed_decide(p, state, w):
    """Soft trigger (`masctl.model.relaxed`): ``q = sigmoid((|σ| - threshold) / T)`` blends the held
    input, ``v ← v + q (w - v)``; returns the blended state, q and the residual σ."""
    relative = backstepping.relative_weight(p, state.v)
    level = relative * (state.Delta * jnp.abs(state.v) + p.varpi1) + (1 - relative) * p.varpi2
    sigma = w - state.v
    fired = jax.nn.sigmoid((jnp.abs(sigma) - level) / p.temperature)
    v = state.v + fired * sigma
    return state._replace(v=v), fired, w - v


class Event(Mechanism):
    name = "event"
    label = "switching threshold of eq. (10)"
    aliases = (
        Alias("FT", fixed={"H": 0.0}, help="H = 0", color="C1"),
        Alias("RT", fixed={"H": math.inf}, help="H = inf", color="C2"),
        Alias("ST", default={"H": ST_LEVEL}, help=f"H = {ST_LEVEL:g}", color="C3"),
    )
    relaxed = Relaxed(relaxed_decide)

    def fires(self, p, state, step):
        return jnp.abs(step.sigma) >= step.level, state

    def header(self, trigger, value):
        return f"{trigger} (H = {value('H'):g})"


EVENT = Event()
