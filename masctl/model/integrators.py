"""One step of the continuous states with the held input and the step's noise (docs/model.md §5).

Both integrators take the signals already evaluated at the step start (``sig0``: they do not
depend on v) and assemble every derivative with the v that results from this step's trigger
decision, so no stage reuses a derivative of the previous v.
"""

from __future__ import annotations

from typing import Any

from masctl.base.registry import Registry
from masctl.lazy import LazyModule

# Imported on first use, so that `masctl.Scenario` reads the integrator names without JAX.
dynamics: Any = LazyModule("masctl.model.dynamics")
clock_mod: Any = LazyModule("masctl.model.clock")


def euler(scenario, p, x, sig0, v, clocks, noise):
    """Explicit Euler: x + dt f(t_s, x)."""
    k1 = dynamics.derivative(scenario, p, x, sig0, v, clock_mod.stage(clocks, 0), noise)
    return dynamics.tree_axpy(scenario.dt, k1, x)


def rk4(scenario, p, x, sig0, v, clocks, noise):
    """Classical RK4 with v and the noise held; ``clocks`` holds the step's instants t,
    t + dt/2, t + dt (`masctl.model.clock.step_clocks`). The stages are written out: a `fori_loop`
    over stages 2-4 is slower (its carry copies dominate)."""
    dt = scenario.dt
    k1 = dynamics.derivative(scenario, p, x, sig0, v, clock_mod.stage(clocks, 0), noise)
    total, k_prev = k1, k1
    for offset, weight, instant in ((0.5, 2.0, 1), (0.5, 2.0, 1), (1.0, 1.0, 2)):
        x_stage = dynamics.tree_axpy(offset * dt, k_prev, x)
        clock = clock_mod.stage(clocks, instant)
        sig = dynamics.evaluate(scenario, p, x_stage, clock)
        k_prev = dynamics.derivative(scenario, p, x_stage, sig, v, clock, noise)
        total = dynamics.tree_axpy(weight, k_prev, total)
    return dynamics.tree_axpy(dt / 6.0, total, x)


#: The integrators by `masctl.Scenario.integrator` name, the default first.
INTEGRATORS: Registry = Registry("integrator", [("rk4", rk4), ("euler", euler)])
