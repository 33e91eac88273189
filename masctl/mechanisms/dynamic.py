"""Girard's dynamic trigger built on eq. (10)'s threshold (docs/model.md §4.4).

One internal variable η_d per agent: fire when ``η_d + θ (threshold - |σ|) <= 0`` (written so
that θ = ∞ is exactly eq. (10)); between decisions ``dη_d/dt = -β η_d + margin`` is stepped
exactly with the post-decision margin held.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from masctl.lazy import jnp
from masctl.mechanisms.base import Mechanism, refuse, threshold
from masctl.params import ParamSpec


def dynamic_rates(p, dt):
    """(e^{-β dt}, (1 - e^{-β dt}) / β) of the exact η_d step; the gain is dt at β = 0."""
    beta = p.trigger_beta
    positive = beta > 0
    gain = jnp.where(positive, -jnp.expm1(-beta * dt) / jnp.where(positive, beta, 1.0), dt)
    return jnp.exp(-beta * dt), gain


def advance_dynamic(p, eta, margin, dt):
    """Exact solution of dη_d/dt = -β η_d + margin over one step with the margin held."""
    decay, gain = dynamic_rates(p, dt)
    return decay * eta + gain * margin


def dynamic_theta_bound(beta: Any, dt: float) -> np.ndarray:
    """The smallest θ_d that keeps η_d >= 0: ``(e^{β dt} - 1) / β``, which is ``dt`` at β = 0."""
    beta = np.asarray(beta, np.float64)
    positive = beta > 0
    return np.where(positive, np.expm1(beta * dt) / np.where(positive, beta, 1.0), dt)


class Dynamic(Mechanism):
    name = "dynamic"
    label = "Girard's rule on ST's threshold"
    color = "C4"
    parameters = (
        ParamSpec("trigger_beta", "β_d", "§4.4", "decay rate of the dynamic trigger's η_d [1/s]",
                  1.0, domain="nonnegative", paper=False),
        ParamSpec("trigger_theta", "θ_d", "§4.4",
                  "weight of the static margin in the dynamic trigger [s]; inf = eq. (10)", 0.05,
                  domain="positive_or_inf", paper=False),
        ParamSpec("trigger_eta0", "η_d(0)", "§4.4", "initial value of the dynamic trigger's η_d",
                  0.0, domain="nonnegative", paper=False),
    )  # fmt: skip
    timing_parameters = ("trigger_beta", "trigger_theta")
    signals = {"eta": lambda eta: eta}

    def initial(self, p, shape, dtype):
        return jnp.broadcast_to(p.trigger_eta0, shape).astype(dtype)

    def fires(self, p, eta, step):
        return step.level - jnp.abs(step.sigma) <= -eta / p.trigger_theta, eta

    def advance(self, p, eta, mask, step, v, after, active):
        margin = threshold(p, v, step.Delta) - jnp.abs(after)
        # The floor only absorbs rounding: with θ >= (e^{β dt} - 1)/β the exact step stays >= 0.
        new = jnp.maximum(advance_dynamic(p, eta, margin, step.dt), 0.0)
        return jnp.where(active, new, eta)

    def check(self, dt, values, active, at):
        beta, theta = values["trigger_beta"], values["trigger_theta"]
        bound = dynamic_theta_bound(beta, dt)
        bad = active & (theta < bound)
        if bad.any():
            index, where = at(bad)
            refuse(
                "trigger_theta",
                f"{float(theta.flat[index]):g} s",
                where,
                f"the dynamic trigger needs trigger_theta >= (exp(trigger_beta dt) - 1) / "
                f"trigger_beta = {float(bound.flat[index]):.6g} s (trigger_beta = "
                f"{float(beta.flat[index]):g}, dt = {dt:g} s) to keep its variable eta_d >= 0 "
                f"(docs/model.md §4.4)",
            )

    def header(self, trigger, value):
        return (
            f"{trigger} (beta = {value('trigger_beta'):g}, theta = {value('trigger_theta'):g}, "
            f"eta0 = {value('trigger_eta0'):g})"
        )


DYNAMIC = Dynamic()
