"""The plant (docs/model.md §1): strict-feedback dynamics, disturbances, sensor and actuator faults.

Arrays carry the batch as their last axis: a per-agent signal is ``(M, B)``, a state is a list of
``n`` such arrays. Time-only signals (leader, deterministic disturbance, fault onsets) come in
a `masctl.model.clock.Clock` computed ahead of the step for the whole batch (the leader and the
deterministic disturbance are generated there).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax.numpy as jnp

from masctl.model.clock import Clock
from masctl.model.loop_params import LoopParams
from masctl.model.scenario import Scenario


class FaultState(NamedTuple):
    """Fault signals at one instant, each ``(M, B)``: y^f = Γ ι₁ + ϕ,  u = η v + ϖ."""

    sensor_gain: jnp.ndarray
    sensor_bias: jnp.ndarray
    sensor_bias_rate: jnp.ndarray
    actuator_efficiency: jnp.ndarray
    actuator_bias: jnp.ndarray


def faults_at(scenario: Scenario, p: LoopParams, clock: Clock) -> FaultState:
    """Γ_i(t), ϕ_i(t), η_i(t), ϖ_i(t): healthy up to each onset, faulty strictly after it."""
    dtype = p.sensor_gain.dtype
    omega = scenario.faults.bias_frequency
    zero, one = jnp.zeros((), dtype), jnp.ones((), dtype)
    sensor_on, actuator_on = clock.sensor_on, clock.actuator_on
    return FaultState(
        sensor_gain=jnp.where(sensor_on, p.sensor_gain, one),
        sensor_bias=jnp.where(sensor_on, p.sensor_bias * clock.bias_sin, zero),
        sensor_bias_rate=jnp.where(sensor_on, p.sensor_bias * omega * clock.bias_cos, zero),
        actuator_efficiency=jnp.where(actuator_on, p.actuator_efficiency, one),
        actuator_bias=jnp.where(actuator_on, p.actuator_bias * clock.bias_sin, zero),
    )


def disturbance(scenario: Scenario, clock: Clock, noise) -> list:
    """d_{i,k}(t) = deterministic sinusoids + amplitude·ξ_{i,k}; ``noise`` is ``(n, M, B)``."""
    return [
        clock.disturbance[k] + scenario.noise_amplitude * noise[k] for k in range(scenario.n_states)
    ]


def measurements(iota: Sequence[jnp.ndarray], faults: FaultState) -> list:
    """π_{i,1} = Γ_i ι_{i,1} + ϕ_i (the faulty sensor), π_{i,k} = ι_{i,k} for k >= 2."""
    return [faults.sensor_gain * iota[0] + faults.sensor_bias] + list(iota[1:])


def plant_derivative(iota, applied_input, f, d) -> list:
    """dι_k/dt = ι_{k+1} + f_k + d_k (k < n),  dι_n/dt = u + f_n + d_n (docs/model.md §1)."""
    n = len(iota)
    return [iota[k + 1] + f[k] + d[k] for k in range(n - 1)] + [applied_input + f[n - 1] + d[n - 1]]


def applied_input(v, faults: FaultState):
    """u_i = η_i(t) v_i + ϖ_i(t): the faulty actuator applied to the held command v_i."""
    return faults.actuator_efficiency * v + faults.actuator_bias


__all__ = [
    "faults_at",
    "disturbance",
    "measurements",
    "plant_derivative",
    "applied_input",
    "FaultState",
]
