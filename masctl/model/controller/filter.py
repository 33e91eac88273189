"""Second-order command filter, eq. (14) (docs/model.md §3): states ρ_{i,k} and ρ'_{i,k},
k = 1..n-1."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp


def rates(rho_prime: Sequence[jnp.ndarray], a1) -> list:
    """ρ̇_{i,k} := a₁ ρ'_{i,k}, the filter's derivative estimate of the virtual control."""
    return [a1 * rp for rp in rho_prime]


def errors(alpha: Sequence[jnp.ndarray], rho: Sequence[jnp.ndarray]) -> list:
    """Filtering errors e_{i,k} = α_{i,k} - ρ_{i,k}, k = 1..n-1."""
    return [alpha[k] - rho[k] for k in range(len(rho))]


def derivative(rho_prime, e, a1, a2) -> tuple[list, list]:
    """dρ_k/dt = a₁ ρ'_k,  dρ'_k/dt = -2 a₂ a₁ ρ'_k + a₁ e_k."""
    d_rho = [a1 * rp for rp in rho_prime]
    d_rho_prime = [-2.0 * a2 * a1 * rho_prime[k] + a1 * e[k] for k in range(len(rho_prime))]
    return d_rho, d_rho_prime
