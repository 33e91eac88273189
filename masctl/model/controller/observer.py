"""Disturbance observer, eq. (9) (docs/model.md §3): D̂ = Q̂ + ν π, with the RBF estimate F in
place of θ*."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp


def estimate(q_hat: Sequence[jnp.ndarray], pi: Sequence[jnp.ndarray], nu, observer_on) -> list:
    """D̂_{i,k} = Q̂_{i,k} + ν_k π_{i,k}; identically 0 when the observer is off (flag = 0)."""
    return [observer_on * (q_hat[k] + nu[k] * pi[k]) for k in range(len(pi))]


def derivative(q_hat, pi, F, nu, v) -> list:
    """dQ̂_k/dt = -ν_k (π_{k+1} + F_k + ν_k π_k + Q̂_k), with π_{n+1} := v [choice]
    (docs/model.md §3)."""
    n = len(pi)
    nxt = list(pi[1:]) + [v]
    return [-nu[k] * (nxt[k] + F[k] + nu[k] * pi[k] + q_hat[k]) for k in range(n)]
