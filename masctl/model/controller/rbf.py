"""RBF neural networks (docs/model.md §3): Φ_k(x) = [exp(-‖x - ς_j 1_k‖² / ζ²)]_j and F = θ̂ᵀ Φ."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np


def basis(pi: Sequence[jnp.ndarray], centers: Sequence[float], width: float) -> list:
    """Φ_k(π̄_{i,k}) for k = 1..n, each ``(N, M, B)``.

    ‖x - ς_j 1_k‖² is a sum over the k coordinates, so Φ_k is the product of one-dimensional
    Gaussians and Φ_k = Φ_{k-1} · exp(-(π_k - ς_j)²/ζ²): n·N exponentials instead of n(n+1)N/2.
    """
    c = jnp.asarray(np.asarray(centers)[:, None, None], pi[0].dtype)
    inv_width_sq = 1.0 / (width * width)
    out, running = [], None
    for pi_k in pi:
        factor = jnp.exp(-jnp.square(pi_k[None] - c) * inv_width_sq)
        running = factor if running is None else running * factor
        out.append(running)
    return out


def approximate(theta_k: jnp.ndarray, phi_k: jnp.ndarray) -> jnp.ndarray:
    """F_{i,k} = θ̂_{i,k}ᵀ Φ_k(π̄_{i,k}): a sum over the N nodes, ``(N, M, B) -> (M, B)``.

    Written out as adds in node order: elementwise code that fuses with its neighbours, where a
    reduce is a kernel of its own on CPU."""
    total = theta_k[0] * phi_k[0]
    for j in range(1, theta_k.shape[0]):
        total = total + theta_k[j] * phi_k[j]
    return total
