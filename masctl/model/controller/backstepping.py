"""Backstepping design (docs/model.md §3): errors (16), compensation (15), virtual controls (17),
adaptive laws (18)-(20) and the continuous control law (11).

Every function works state by state on lists of ``(M, B)`` arrays (k = 1..n as list index
k-1); ``Gamma_bar`` is the known sensor-gain constant Γ̄_i that sets Λ_{i,1} = Γ̄_i.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def tracking_errors(pi, rho0, rho, delta) -> tuple[list, list]:
    """τ_{i,1} = π_{i,1} - ρ_{i,0}, τ_{i,k} = π_{i,k} - ρ_{i,k-1}; z_{i,k} = τ_{i,k} - δ_{i,k}."""
    references = [rho0] + list(rho)
    tau = [pi[k] - references[k] for k in range(len(pi))]
    z = [tau[k] - delta[k] for k in range(len(pi))]
    return tau, z


def virtual_controls(p, F, D_hat, z, tau, reference_rates, phi_hat, r_hat) -> list:
    """α_{i,k}, eq. (17), with Λ, μ, G, m, b from docs/model.md §3 written out per k (no ×0 terms).

    α_k = (1/Λ_k)[-Λ_k F_k - (μ_k/2) z_k - Λ_k D̂_k + ρ̇_{k-1} - c_k τ_k - G_k τ_{k-1}
                   - (m_k/2) z_k ϕ̂ - (b_k/2) z_k r̂]
    """
    gamma_bar = p.Gamma_bar
    alpha = []
    for k in range(len(z)):
        c_k = p.c[k]
        if k == 0:  # Λ₁ = Γ̄, μ₁ = Γ̄², G₁ = 0, m₁ = 1, b₁ = 0
            lam = gamma_bar
            inner = (
                -lam * F[0]
                - (gamma_bar * gamma_bar / 2.0) * z[0]
                - lam * D_hat[0]
                + reference_rates[0]
                - c_k * tau[0]
                - 0.5 * z[0] * phi_hat
            )
            alpha.append(inner / lam)
        else:  # Λ_k = 1, μ_k = 2, G_k = Γ̄, m_k = 0, b_k = 1
            alpha.append(
                -F[k]
                - z[k]
                - D_hat[k]
                + reference_rates[k]
                - c_k * tau[k]
                - gamma_bar * tau[k - 1]
                - 0.5 * z[k] * r_hat
            )
    return alpha


def compensation_derivative(p, delta, e) -> list:
    """dδ/dt, eq. (15): δ₁ couples through Λ₁ = Γ̄, the middle states to both neighbours."""
    n, c, lam = len(delta), p.c, p.Gamma_bar
    out = [-c[0] * delta[0] + lam * delta[1] - lam * e[0]]
    for k in range(1, n - 1):
        out.append(-c[k] * delta[k] + delta[k + 1] - e[k] - delta[k - 1])
    out.append(-c[n - 1] * delta[n - 1] - delta[n - 2])
    return out


def adaptive_derivatives(p, theta, phi, z, phi_hat, r_hat) -> tuple[list, jnp.ndarray, jnp.ndarray]:
    """dθ̂_k = γ_θ,k Λ_k z_k Φ_k - h_k θ̂_k (18); dϕ̂ = (γ_ϕ/2) z₁² - h_ϕ ϕ̂ (19);
    dr̂ = (γ_r/2) z_n² - h_r r̂ (20)."""
    n = len(z)
    d_theta = []
    for k in range(n):
        drive = p.gamma_theta[k] * z[k]
        if k == 0:
            drive = drive * p.Gamma_bar
        d_theta.append(drive[None] * phi[k] - p.h[k][None] * theta[k])
    d_phi_hat = (p.gamma_phi / 2.0) * jnp.square(z[0]) - p.h_phi * phi_hat
    d_r_hat = (p.gamma_r / 2.0) * jnp.square(z[n - 1]) - p.h_r * r_hat
    return d_theta, d_phi_hat, d_r_hat


def relative_mode(p, v):
    """The switch of eqs. (10) and (11), the one definition: True while the held input is small,
    ``|v| < H`` (the relative rule: Δ|v| + ϖ̄₁ in (10), (Δ̄, ϖ̄) = (Δ₀, ϖ̄₁) in (11)), False after
    (ϖ̄₂). H = 0 never switches to it (FT), H = ∞ always (RT)."""
    return jnp.abs(v) < p.H


def relative_weight(p, v):
    """`relative_mode` made smooth for gradients (`masctl.model.relaxed`): a sigmoid of the margin
    ``(H - |v|) / T``, exactly 1 for H = ∞ (where the sigmoid would give NaN)."""
    relative = jax.nn.sigmoid((p.H - jnp.abs(v)) / p.temperature)
    return jnp.where(jnp.isinf(p.H), 1.0, relative)


def control_law(p, alpha_n, z_n, v):
    """w_i, eq. (11) [choice: sign and ϖ̄ reading], with (Δ̄, ϖ̄) = (Δ₀, ϖ̄₁) in the relative mode
    (`relative_mode` of the currently held input v) and (0, ϖ̄₂) after."""
    relative = relative_mode(p, v)
    delta_bar = jnp.where(relative, p.Delta0, 0.0)
    varpi_bar = jnp.where(relative, p.varpi1, p.varpi2)
    return law_with_thresholds(p, alpha_n, z_n, delta_bar, varpi_bar)


def law_with_thresholds(p, alpha_n, z_n, delta_bar, varpi_bar):
    """Eq. (11) for given (Δ̄, ϖ̄): -((Δ̄+1)/η̄)[α_n tanh(z_n α_n/ρ̄) + ϖ̄ tanh(z_n ϖ̄/ρ̄)]."""
    rho_bar = p.rho_bar
    bracket = alpha_n * jnp.tanh(z_n * alpha_n / rho_bar) + varpi_bar * jnp.tanh(
        z_n * varpi_bar / rho_bar
    )
    return -((delta_bar + 1.0) / p.eta_bar) * bracket
