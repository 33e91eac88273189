"""The closed loop at one instant: plant + faults + every agent's controller (docs/model.md §1-§3).

`evaluate` computes all controller signals from the continuous state and the time-only signals
of a `masctl.model.clock.Clock` (nothing in it depends on the held input v except through the
state); `derivative` assembles the right-hand side of every continuous state for a given held v. The
trigger's w is `control_law` of those signals. Arrays carry the batch as the last axis.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from masctl import plants
from masctl.model import plant
from masctl.model.clock import Clock
from masctl.model.controller import backstepping, filter, observer, rbf
from masctl.model.loop_params import LoopParams
from masctl.model.scenario import Scenario


class ContinuousState(NamedTuple):
    """Every continuously integrated state; per-state parts are stacked on the leading axis."""

    iota: jnp.ndarray  # plant ι, (n, M, B)
    q_hat: jnp.ndarray  # observer Q̂, (n, M, B)
    theta: jnp.ndarray  # RBF weights θ̂, (n, N, M, B)
    phi_hat: jnp.ndarray  # sensor-bias estimate ϕ̂, (M, B)
    r_hat: jnp.ndarray  # estimate r̂, (M, B)
    delta: jnp.ndarray  # compensation δ, (n, M, B)
    rho: jnp.ndarray  # command-filter output ρ, (n-1, M, B)
    rho_prime: jnp.ndarray  # command-filter second state ρ', (n-1, M, B)


class Signals(NamedTuple):
    """Controller quantities at one instant (lists over k of ``(M, B)`` arrays)."""

    faults: plant.FaultState
    pi: list
    phi: list
    F: list
    D_hat: list
    tau: list
    z: list
    alpha: list
    target: jnp.ndarray  # κ_i of the mode in force, (M, 1)
    y_d: jnp.ndarray


def evaluate(scenario: Scenario, p: LoopParams, x: ContinuousState, clock: Clock) -> Signals:
    """Measurements, RBF estimates, observer, references and virtual controls at the clock's t."""
    dtype = x.iota.dtype
    faults = plant.faults_at(scenario, p, clock)
    pi = plant.measurements(list(x.iota), faults)
    phi = rbf.basis(pi, scenario.rbf_centers, scenario.rbf_width)
    F = [rbf.approximate(x.theta[k], phi[k]) for k in range(len(pi))]
    D_hat = observer.estimate(list(x.q_hat), pi, p.nu, p.observer)

    # Reference from the parent (docs/model.md §3): its measured output and the observer-based rate
    # estimate ψ_q = π_{q,2} + F_{q,1} + D̂_{q,1}; parent M is the leader.
    psi = pi[1] + F[0] + D_hat[0]
    lead = jnp.ones((1, pi[0].shape[-1]), dtype)
    rho0 = _from_parents(scenario, clock, pi[0], lead * clock.y_d)
    rho0_rate = _from_parents(scenario, clock, psi, lead * clock.y_d_rate)

    tau, z = backstepping.tracking_errors(pi, rho0, list(x.rho), list(x.delta))
    reference_rates = [rho0_rate] + filter.rates(list(x.rho_prime), p.filter_a1)
    alpha = backstepping.virtual_controls(p, F, D_hat, z, tau, reference_rates, x.phi_hat, x.r_hat)
    return Signals(faults, pi, phi, F, D_hat, tau, z, alpha, clock.targets, clock.y_d)


def _from_parents(scenario: Scenario, clock: Clock, agents, leader):
    """a_i times the parent's row of ``agents`` ``(M, B)``, or of ``leader`` ``(1, B)`` where the
    leader is the parent, for the mode in force (see `masctl.model.clock.MAX_WEIGHTED_PARENTS`)."""
    if clock.parent_weights is not None:
        out = clock.leader_weight * leader
        for j, agent in enumerate(clock.parent_agents.indices):
            out = out + clock.parent_weights[j] * agents[agent : agent + 1]
        return out
    return clock.gains * parent_rows(jnp.concatenate([agents, leader], axis=0), clock.parents)


def parent_rows(rows, parents):
    """``rows[parents]``, the parent's row for each agent, as a gather between two copies that
    are scatters into place. XLA's CPU backend fuses a gather with its producers and consumers,
    where its indirect loads keep the whole fused kernel (most of a stage's arithmetic) from
    being vectorised; it never fuses a scatter. So the rows are computed by vectorised kernels,
    the gather is a small kernel of its own, and the arithmetic that reads it stays vectorised
    (docs/performance.md, "Agents"). An exact copy: the same values as ``rows[parents]``."""

    def place(values):
        into = jnp.arange(values.shape[0])
        return (
            jnp.zeros_like(values)
            .at[into]
            .set(values, indices_are_sorted=True, unique_indices=True)
        )

    return place(place(rows)[parents])


def control_input(p: LoopParams, sig: Signals, v):
    """The continuous law w_i, eq. (11), evaluated with the currently held v_i."""
    return backstepping.control_law(p, sig.alpha[-1], sig.z[-1], v)


def derivative(
    scenario: Scenario, p: LoopParams, x: ContinuousState, sig: Signals, v, clock: Clock, noise
) -> ContinuousState:
    """d/dt of every continuous state with the held command ``v`` and this step's noise."""
    n = x.iota.shape[0]
    rho, rho_prime = list(x.rho), list(x.rho_prime)
    e = filter.errors(sig.alpha[: n - 1], rho)
    d_rho, d_rho_prime = filter.derivative(rho_prime, e, p.filter_a1, p.filter_a2)
    d_delta = backstepping.compensation_derivative(p, list(x.delta), e)
    d_theta, d_phi_hat, d_r_hat = backstepping.adaptive_derivatives(
        p, list(x.theta), sig.phi, sig.z, x.phi_hat, x.r_hat
    )
    d_q_hat = observer.derivative(list(x.q_hat), sig.pi, sig.F, p.nu, v)

    iota = list(x.iota)
    f = plants.get(scenario.plant).nonlinearity(iota)
    d = plant.disturbance(scenario, clock, noise)
    d_iota = plant.plant_derivative(iota, plant.applied_input(v, sig.faults), f, d)
    return ContinuousState(
        jnp.stack(d_iota),
        jnp.stack(d_q_hat),
        jnp.stack(d_theta),
        d_phi_hat,
        d_r_hat,
        jnp.stack(d_delta),
        jnp.stack(d_rho),
        jnp.stack(d_rho_prime),
    )


def lumped_disturbance(
    scenario: Scenario, p: LoopParams, x: ContinuousState, sig: Signals, v, clock: Clock, noise
) -> jnp.ndarray:
    """What the observer estimates: D_k = dπ_k/dt - π_{k+1} - F_k (π_{n+1} := v), ``(n, M, B)``.

    For recording only (Fig. 6); with a sensor fault dπ₁/dt = Γ dι₁/dt + dϕ/dt.
    """
    d_iota = derivative(scenario, p, x, sig, v, clock, noise).iota
    rate = [sig.faults.sensor_gain * d_iota[0] + sig.faults.sensor_bias_rate] + list(d_iota[1:])
    nxt = list(sig.pi[1:]) + [v]
    return jnp.stack([rate[k] - nxt[k] - sig.F[k] for k in range(len(rate))])


def tree_axpy(a, x, y):
    """``a * x + y`` over two pytrees of the same structure."""
    return jax.tree_util.tree_map(lambda xi, yi: a * xi + yi, x, y)
