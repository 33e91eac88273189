"""A time-regularised event trigger: eq. (10) with a minimum dwell time.

Time regularisation (Tabuada 2007; Heemels, Donkers & Teel 2013): the held input v takes w when
the paper's rule |σ| >= threshold (eq. 10, ST's threshold with the run's H) holds AND at least
``trigger_dwell`` seconds have passed since the last update, so every inter-event time is at
least T_d (the initial transmission at step 0 counts as an update), so Zeno behaviour is
excluded by construction; ``trigger_dwell = 0`` is ST.

    masctl --plugin examples/dwell.py simulate --trigger dwell --set trigger_dwell=0.004
"""

import jax.numpy as jnp

from masctl import Mechanism, ParamSpec


class Dwell(Mechanism):
    name = "dwell"
    label = "eq. (10) after a minimum dwell time T_d"
    parameters = (
        ParamSpec("trigger_dwell", "T_d", "—", "minimum time between updates [s] (dwell)",
                  0.005, domain="nonnegative", paper=False),
    )  # fmt: skip

    def initial(self, p, shape, dtype):
        return jnp.zeros(shape, jnp.int32)  # steps since the last update (0 at step 0)

    def fires(self, p, since, step):
        since = jnp.where(step.s > 0, since + 1, 0)
        dwell = jnp.ceil(p.trigger_dwell / step.dt - 1e-6)  # whole steps, at least T_d
        return (jnp.abs(step.sigma) >= step.level) & (since >= dwell), since

    def advance(self, p, since, mask, step, v, after, active):
        return jnp.where(mask, 0, since)

    def header(self, trigger, value):
        return f"{trigger} (T_d = {value('trigger_dwell'):g} s on eq. (10), H = {value('H'):g})"


MECHANISMS = [Dwell()]
