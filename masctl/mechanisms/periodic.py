"""The periodic trigger (docs/model.md §4.3): ``v ← w`` at the steps s = k, 2k, 3k, ... with
``k = trigger_period / dt``; the initial transmission is the update at s = 0.

Its state counts the steps since the last update (int32; 0 at step 0): a vector integer
remainder ``s % k`` would not vectorise on CPUs.
"""

from __future__ import annotations

import math

import numpy as np

from masctl.lazy import jnp
from masctl.mechanisms.base import Mechanism, refuse
from masctl.params import ParamSpec

#: Relative tolerance of "a whole number of steps" (the quotient of two decimals in float64).
WHOLE_STEPS_RTOL = 1e-9


def period_steps(p, dt):
    """k = trigger_period / dt as an integer (exact for the whole-step periods `check`
    admits); at least 1."""
    return jnp.maximum(jnp.round(p.trigger_period / dt), 1.0).astype(jnp.int32)


class Periodic(Mechanism):
    name = "periodic"
    label = "every trigger_period s"
    color = "C0"
    parameters = (
        ParamSpec("trigger_period", "T_p", "§4.3",
                  "sampling period of the periodic trigger [s], a whole number of steps", 0.01,
                  paper=False),
    )  # fmt: skip
    timing_parameters = ("trigger_period",)
    discrete = ("trigger_period",)

    def initial(self, p, shape, dtype):
        return jnp.zeros(shape, jnp.int32)

    def fires(self, p, since, step):
        since = jnp.where(step.s > 0, since + 1, 0)
        return since >= period_steps(p, step.dt), since

    def advance(self, p, since, mask, step, v, after, active):
        return jnp.where(mask, 0, since)

    def check(self, dt, values, active, at):
        period = values["trigger_period"]
        steps = period / dt
        whole = np.round(steps)
        bad = active & (
            (np.abs(steps - whole) > WHOLE_STEPS_RTOL * np.maximum(steps, 1.0)) | (whole < 1)
        )
        if bad.any():
            index, where = at(bad)
            shown, k = float(period.flat[index]), float(steps.flat[index])
            near = sorted({max(math.floor(k), 1), max(math.ceil(k), 1)})
            refuse(
                "trigger_period",
                f"{shown:g} s",
                where,
                f"the periodic trigger needs a whole number of steps of dt = {dt:g} s (nearest: "
                + " or ".join(f"{n * dt:g} s = {n} step{'s' if n > 1 else ''}" for n in near)
                + ")",
            )

    def header(self, trigger, value):
        return f"{trigger} (every {value('trigger_period'):g} s)"


PERIODIC = Periodic()
