"""The closed loop of SPEC.md in plain NumPy: what a careful user would write instead of masctl.

Two versions of the paper scenario (SPEC §1-§5: 4 agents, 2 states, faults at 10 s / 15 s, the
topology switch at 19 s, RK4 with the first stage recomputed after the trigger decision, the exact
Δ update):

- `simulate_numpy`: vectorised over a batch of parameter sets, the way one ports the paper's
  MATLAB code: state arrays ``(B, M, n)`` (RBF weights ``(B, M, n, N)``), one Python loop over
  the time steps and the RK4 stages, every agent and run in one NumPy expression.
- `simulate_python_loop`: one run, scalar code per agent and state (``math`` on floats), the
  straightforward transcription.

Both return masctl's metrics (SPEC §5): mae, mae_true, triggers, min_inter_event,
mean_inter_event, diverged. They import nothing from masctl; the ``__main__`` block times them
against `masctl.simulate_batch` in the same process::

    python benchmarks/numpy_baseline.py            # batches 1, 64, 512, horizon 1 s
    python benchmarks/numpy_baseline.py --quick    # smoke test
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections.abc import Mapping

import numpy as np

M_AGENTS, N_STATES = 4, 2
CENTERS = np.arange(-3.0, 4.0)  # RBF centres ς_j = -3..3 [choice]
ZETA = 2.0  # RBF width ζ
INITIAL_STATE = ((0.2, 0.2), (0.15, 0.2), (0.1, 0.3), (0.15, 0.3))
THETA0, PHI_HAT0, R_HAT0 = 0.05, 0.1, 0.1
NOISE_AMPLITUDE = 0.05
DIVERGENCE_BOUND = 1e6

# Fault schedule (SPEC §1): agent 1's sensor after 15 s, every actuator after 10 s (strictly).
SENSOR_ONSET = np.array([15.0, math.inf, math.inf, math.inf])
ACTUATOR_ONSET = np.full(M_AGENTS, 10.0)

# Topology (SPEC §2, Figure 3): the leader feeds agent 1, agent 1 feeds agents 2-4; the leader
# is parent index M. Mode 2 (t >= 19 s) flips the signs of the edges to agents 2 and 3.
PARENTS = np.array([M_AGENTS, 0, 0, 0])
MODE_START = 19.0
GAINS = (np.array([1.0, 1.0, -1.0, -1.0]), np.array([1.0, -1.0, 1.0, -1.0]))
TARGETS = GAINS  # κ_i = a_i κ_{p(i)} with κ_1 = a_1 = 1

#: The paper's parameters (SPEC §5) under masctl's canonical names; per-agent ones are (M,).
PAPER_PARAMS: dict[str, object] = {
    "c1": 15.0,
    "c2": 20.0,
    "nu1": 15.0,
    "nu2": 15.0,
    "filter_a1": 100.0,
    "filter_a2": 1.0,
    "rho_bar": 0.05,
    "h1": 5.0,
    "h2": 8.0,
    "h_phi": 12.0,
    "h_r": 4.0,
    "gamma_theta1": 0.15,
    "gamma_theta2": 0.08,
    "gamma_phi": 0.15,
    "gamma_r": 0.008,
    "varpi1": 0.08,
    "varpi2": 0.15,
    "H": 0.6,
    "g": 0.005,
    "Delta0": 0.5,
    "Gamma_bar": (0.34, 1.0, 1.0, 1.0),
    "eta_bar": 0.5,
    "observer": 1.0,
    "sensor_gain": (0.34, 1.0, 1.0, 1.0),
    "sensor_bias": (0.28, 0.0, 0.0, 0.0),
    "actuator_efficiency": (0.5,) * 4,
    "actuator_bias": (0.5,) * 4,
}

METRICS = ("mae", "mae_true", "triggers", "min_inter_event", "mean_inter_event")


# --------------------------------------------------------------------------- batched NumPy
class _Params:
    """Every parameter as a ``(B, M)`` array (scalars and per-run values broadcast)."""

    def __init__(self, batch_params: Mapping[str, object], batch: int | None):
        unknown = sorted(set(batch_params) - set(PAPER_PARAMS))
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; known: {sorted(PAPER_PARAMS)}")
        sizes = {np.shape(v)[0] for v in batch_params.values() if np.ndim(v) >= 1}
        if batch is None:
            batch = max(sizes) if sizes else 1
        if not sizes <= {batch}:
            raise ValueError(
                f"batched parameters have batch sizes {sorted(sizes)}, expected {batch}"
            )
        self.batch = batch
        for name, default in PAPER_PARAMS.items():
            if name in batch_params:  # user values: scalar, (B,) per run or (B, M)
                value = np.asarray(batch_params[name], dtype=np.float64)
                value = value[:, None] if value.ndim == 1 else value
            else:  # paper defaults: scalar or (M,) per agent
                value = np.asarray(default, dtype=np.float64)
            setattr(self, name, np.broadcast_to(value, (batch, M_AGENTS)).copy())


def _controller(P: _Params, st, t: float):
    """Measurements, RBF, observer, references, errors and virtual controls at time t."""
    iota, q_hat, theta, phi_hat, r_hat, delta, rho, rho_p = st
    sensor_on = t > SENSOR_ONSET
    gam = np.where(sensor_on, P.sensor_gain, 1.0)
    bias = np.where(sensor_on, P.sensor_bias * math.sin(t), 0.0)
    pi1 = gam * iota[..., 0] + bias
    pi2 = iota[..., 1]
    d1 = (pi1[..., None] - CENTERS) ** 2  # (B, M, N)
    d2 = d1 + (pi2[..., None] - CENTERS) ** 2
    phi1 = np.exp(-d1 / ZETA**2)
    phi2 = np.exp(-d2 / ZETA**2)
    F1 = np.sum(theta[:, :, 0] * phi1, axis=-1)
    F2 = np.sum(theta[:, :, 1] * phi2, axis=-1)
    D1 = P.observer * (q_hat[..., 0] + P.nu1 * pi1)
    D2 = P.observer * (q_hat[..., 1] + P.nu2 * pi2)

    yd = 0.8 * math.sin(t) + 0.2 * math.sin(3 * t)
    yd_rate = 0.8 * math.cos(t) + 0.6 * math.cos(3 * t)
    mode = 1 if t >= MODE_START else 0
    psi = pi2 + F1 + D1  # the parent's transmitted rate estimate
    lead = np.ones((P.batch, 1))
    source = np.concatenate([pi1, yd * lead], axis=1)
    source_rate = np.concatenate([psi, yd_rate * lead], axis=1)
    rho0 = GAINS[mode] * source[:, PARENTS]
    rho0_rate = GAINS[mode] * source_rate[:, PARENTS]

    tau1 = pi1 - rho0
    tau2 = pi2 - rho
    z1 = tau1 - delta[..., 0]
    z2 = tau2 - delta[..., 1]
    gb = P.Gamma_bar
    alpha1 = (
        -gb * F1 - 0.5 * gb * gb * z1 - gb * D1 + rho0_rate - P.c1 * tau1 - 0.5 * z1 * phi_hat
    ) / gb
    alpha2 = -F2 - z2 - D2 + P.filter_a1 * rho_p - P.c2 * tau2 - gb * tau1 - 0.5 * z2 * r_hat
    return dict(
        pi1=pi1,
        pi2=pi2,
        phi1=phi1,
        phi2=phi2,
        F1=F1,
        F2=F2,
        tau1=tau1,
        z1=z1,
        z2=z2,
        alpha1=alpha1,
        alpha2=alpha2,
        yd=yd,
        target=TARGETS[mode],
    )


def _control_law(P: _Params, c, v):
    """w, eq. (11); the regime (Δ̄, ϖ̄) is chosen by the held input v."""
    relative = np.abs(v) < P.H
    delta_bar = np.where(relative, P.Delta0, 0.0)
    varpi_bar = np.where(relative, P.varpi1, P.varpi2)
    a, z = c["alpha2"], c["z2"]
    return -((delta_bar + 1.0) / P.eta_bar) * (
        a * np.tanh(z * a / P.rho_bar) + varpi_bar * np.tanh(z * varpi_bar / P.rho_bar)
    )


def _derivative(P: _Params, st, t: float, v, xi, c=None):
    """d/dt of every continuous state with the held command v and the noise draw xi."""
    iota, q_hat, theta, phi_hat, r_hat, delta, rho, rho_p = st
    c = _controller(P, st, t) if c is None else c
    gb, a1 = P.Gamma_bar, P.filter_a1
    e = c["alpha1"] - rho
    d_rho = a1 * rho_p
    d_rho_p = -2.0 * P.filter_a2 * a1 * rho_p + a1 * e
    d_delta = np.stack(
        [
            -P.c1 * delta[..., 0] + gb * delta[..., 1] - gb * e,
            -P.c2 * delta[..., 1] - delta[..., 0],
        ],
        axis=-1,
    )
    d_theta = np.stack(
        [
            (P.gamma_theta1 * gb * c["z1"])[..., None] * c["phi1"]
            - P.h1[..., None] * theta[:, :, 0],
            (P.gamma_theta2 * c["z2"])[..., None] * c["phi2"] - P.h2[..., None] * theta[:, :, 1],
        ],
        axis=2,
    )
    d_phi_hat = 0.5 * P.gamma_phi * c["z1"] ** 2 - P.h_phi * phi_hat
    d_r_hat = 0.5 * P.gamma_r * c["z2"] ** 2 - P.h_r * r_hat
    d_q_hat = np.stack(
        [
            -P.nu1 * (c["pi2"] + c["F1"] + P.nu1 * c["pi1"] + q_hat[..., 0]),
            -P.nu2 * (v + c["F2"] + P.nu2 * c["pi2"] + q_hat[..., 1]),
        ],
        axis=-1,
    )
    actuator_on = t > ACTUATOR_ONSET
    eta = np.where(actuator_on, P.actuator_efficiency, 1.0)
    varpi = np.where(actuator_on, P.actuator_bias * math.sin(t), 0.0)
    u = eta * v + varpi
    dist1 = 0.8 * math.sin(2 * t) + 0.1 * math.sin(5 * t) + xi[..., 0]
    dist2 = 0.4 * math.cos(1.2 * t) + 0.1 * math.cos(4 * t) + xi[..., 1]
    x1, x2 = iota[..., 0], iota[..., 1]
    d_iota = np.stack([x2 + dist1, u - x1 * np.exp(-x1) - 0.5 * x2 + dist2], axis=-1)
    return (d_iota, d_q_hat, d_theta, d_phi_hat, d_r_hat, d_delta, d_rho, d_rho_p)


def _axpy(a, dx, x):
    return tuple(xi + a * di for xi, di in zip(x, dx))


def simulate_numpy(
    batch_params: Mapping[str, object] | None = None,
    horizon: float = 1.0,
    dt: float = 1e-3,
    noise: bool = False,
    *,
    batch: int | None = None,
    seed: int = 0,
    integrator: str = "rk4",
) -> dict[str, np.ndarray]:
    """Simulate a batch of parameter sets of the paper scenario with NumPy.

    Arguments:
        batch_params: canonical masctl names -> scalars, ``(B,)`` (one value per run) or
            ``(B, M)``; unnamed parameters take the paper's values.
        horizon, dt: simulated time and step (``round(horizon / dt)`` step starts).
        noise: add the 0.05 ξ white noise (NumPy's generator, seeded by ``seed``; not the same
            draws as masctl); off for checks against masctl.
        batch: batch size when every given parameter is a scalar (default 1).
        integrator: ``rk4`` or ``euler``.

    Returns metrics ``(B, M)`` (mae, mae_true, triggers, min_inter_event, mean_inter_event;
    NaN for a diverged run) and ``diverged`` ``(B,)``.
    """
    if integrator not in ("rk4", "euler"):
        raise ValueError(f"integrator {integrator!r}: allowed rk4, euler")
    P = _Params(batch_params or {}, batch)
    B, M, n, N = P.batch, M_AGENTS, N_STATES, CENTERS.size
    n_steps = int(round(horizon / dt))
    rng = np.random.default_rng(seed)
    st = (
        np.broadcast_to(np.asarray(INITIAL_STATE), (B, M, n)).copy(),
        np.zeros((B, M, n)),
        np.full((B, M, n, N), THETA0),
        np.full((B, M), PHI_HAT0),
        np.full((B, M), R_HAT0),
        np.zeros((B, M, n)),
        np.zeros((B, M)),
        np.zeros((B, M)),
    )
    st = st[:6] + (_controller(P, st, 0.0)["alpha1"], st[7])  # ρ(0) = α(0)
    v = _control_law(P, _controller(P, st, 0.0), np.zeros((B, M)))  # v(0) = w(0) with v = 0
    Delta = P.Delta0.copy()

    abs_tau = np.zeros((B, M))
    abs_true = np.zeros((B, M))
    triggers = np.ones((B, M))  # the initial transmission
    last_event = np.zeros((B, M), dtype=np.int64)
    min_gap = np.full((B, M), np.iinfo(np.int64).max)
    gaps = np.zeros((B, M), dtype=np.int64)
    diverged = np.zeros(B, dtype=bool)
    zero_noise = np.zeros((B, M, n))

    with np.errstate(all="ignore"):
        for s in range(n_steps):
            t = s * dt
            largest = np.max(np.abs(v), axis=1)
            for x in st:
                largest = np.fmax(largest, np.abs(x).reshape(B, -1).max(axis=1))
            diverged |= ~(largest <= DIVERGENCE_BOUND)  # NaN counts as diverged

            c = _controller(P, st, t)
            w = _control_law(P, c, v)
            sigma = w - v
            threshold = np.where(np.abs(v) < P.H, Delta * np.abs(v) + P.varpi1, P.varpi2)
            fired = np.abs(sigma) >= threshold
            v = np.where(fired, w, v)

            abs_tau += np.abs(c["tau1"])
            abs_true += np.abs(st[0][..., 0] - c["target"] * c["yd"])
            triggers += fired
            distinct = fired & (s > last_event)
            min_gap = np.where(distinct, np.minimum(min_gap, s - last_event), min_gap)
            gaps += distinct
            last_event = np.where(distinct, s, last_event)

            xi = NOISE_AMPLITUDE * rng.standard_normal((B, M, n)) if noise else zero_noise
            k1 = _derivative(P, st, t, v, xi, c)  # stage 1 with the new v (c is v-free)
            if integrator == "euler":
                st = _axpy(dt, k1, st)
            else:
                k2 = _derivative(P, _axpy(0.5 * dt, k1, st), t + 0.5 * dt, v, xi)
                k3 = _derivative(P, _axpy(0.5 * dt, k2, st), t + 0.5 * dt, v, xi)
                k4 = _derivative(P, _axpy(dt, k3, st), t + dt, v, xi)
                st = tuple(
                    x + (dt / 6.0) * (a + 2.0 * b + 2.0 * c_ + d)
                    for x, a, b, c_, d in zip(st, k1, k2, k3, k4)
                )
            Delta = Delta * np.exp(-P.g * (w - v) ** 2 * dt)  # σ after the decision

    has_gap = gaps > 0
    out = {
        "mae": abs_tau / n_steps,
        "mae_true": abs_true / n_steps,
        "triggers": triggers,
        "min_inter_event": np.where(has_gap, min_gap * dt, np.nan),
        "mean_inter_event": np.where(has_gap, last_event * dt / np.maximum(gaps, 1), np.nan),
    }
    out = {k: np.where(diverged[:, None], np.nan, val) for k, val in out.items()}
    out["diverged"] = diverged
    return out


# --------------------------------------------------------------------------- per-run loop
def simulate_python_loop(
    params: Mapping[str, object] | None = None,
    horizon: float = 1.0,
    dt: float = 1e-3,
    noise: bool = False,
    *,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """One run of the paper scenario, scalar Python per agent and state (``math`` on floats).

    ``params``: canonical names -> scalars or ``(M,)`` per-agent values. Returns metrics
    ``(M,)`` and ``diverged`` (a bool).
    """
    M, N = M_AGENTS, CENTERS.size
    centers = [float(x) for x in CENTERS]
    p = dict(PAPER_PARAMS)
    p.update(params or {})
    unknown = sorted(set(p) - set(PAPER_PARAMS))
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown}")
    P = {
        k: ([float(x) for x in np.broadcast_to(np.asarray(val, dtype=float), (M,))])
        for k, val in p.items()
    }  # every parameter as a per-agent list
    inv_z2 = 1.0 / ZETA**2
    rng = np.random.default_rng(seed)

    def controller(x, t):
        """Per agent: pi1, pi2, phi1, phi2, F1, F2, D1, D2, tau1, z1, z2, alpha1, alpha2."""
        mode = 1 if t >= MODE_START else 0
        yd = 0.8 * math.sin(t) + 0.2 * math.sin(3 * t)
        yd_rate = 0.8 * math.cos(t) + 0.6 * math.cos(3 * t)
        meas = []
        for i in range(M):
            iota1, iota2, q1, q2 = x["iota"][i][0], x["iota"][i][1], x["q"][i][0], x["q"][i][1]
            if t > SENSOR_ONSET[i]:
                pi1 = P["sensor_gain"][i] * iota1 + P["sensor_bias"][i] * math.sin(t)
            else:
                pi1 = iota1
            pi2 = iota2
            phi1 = [math.exp(-((pi1 - cj) ** 2) * inv_z2) for cj in centers]
            phi2 = [phi1[j] * math.exp(-((pi2 - cj) ** 2) * inv_z2) for j, cj in enumerate(centers)]
            F1 = sum(w * f for w, f in zip(x["theta"][i][0], phi1))
            F2 = sum(w * f for w, f in zip(x["theta"][i][1], phi2))
            obs = P["observer"][i]
            D1 = obs * (q1 + P["nu1"][i] * pi1)
            D2 = obs * (q2 + P["nu2"][i] * pi2)
            meas.append([pi1, pi2, phi1, phi2, F1, F2, D1, D2])
        out = []
        for i in range(M):
            pi1, pi2, phi1, phi2, F1, F2, D1, D2 = meas[i]
            a_i, q = GAINS[mode][i], PARENTS[i]
            if q == M:
                rho0, rho0_rate = a_i * yd, a_i * yd_rate
            else:
                parent = meas[q]
                rho0, rho0_rate = a_i * parent[0], a_i * (parent[1] + parent[4] + parent[6])
            gb = P["Gamma_bar"][i]
            tau1 = pi1 - rho0
            tau2 = pi2 - x["rho"][i]
            z1 = tau1 - x["delta"][i][0]
            z2 = tau2 - x["delta"][i][1]
            alpha1 = (
                -gb * F1
                - 0.5 * gb * gb * z1
                - gb * D1
                + rho0_rate
                - P["c1"][i] * tau1
                - 0.5 * z1 * x["phi_hat"][i]
            ) / gb
            alpha2 = (
                -F2
                - z2
                - D2
                + P["filter_a1"][i] * x["rho_p"][i]
                - P["c2"][i] * tau2
                - gb * tau1
                - 0.5 * z2 * x["r_hat"][i]
            )
            out.append(
                dict(
                    pi1=pi1,
                    pi2=pi2,
                    phi1=phi1,
                    phi2=phi2,
                    F1=F1,
                    F2=F2,
                    tau1=tau1,
                    z1=z1,
                    z2=z2,
                    alpha1=alpha1,
                    alpha2=alpha2,
                    yd=yd,
                    target=TARGETS[mode][i],
                )
            )
        return out

    def control_law(c, v, i):
        if abs(v) < P["H"][i]:
            delta_bar, varpi_bar = P["Delta0"][i], P["varpi1"][i]
        else:
            delta_bar, varpi_bar = 0.0, P["varpi2"][i]
        a, z, rb = c["alpha2"], c["z2"], P["rho_bar"][i]
        return -((delta_bar + 1.0) / P["eta_bar"][i]) * (
            a * math.tanh(z * a / rb) + varpi_bar * math.tanh(z * varpi_bar / rb)
        )

    def derivative(x, t, v, xi, ctrl=None):
        ctrl = controller(x, t) if ctrl is None else ctrl
        d = {key: [None] * M for key in x}
        for i in range(M):
            c = ctrl[i]
            gb, a1, nu1, nu2 = P["Gamma_bar"][i], P["filter_a1"][i], P["nu1"][i], P["nu2"][i]
            e = c["alpha1"] - x["rho"][i]
            d["rho"][i] = a1 * x["rho_p"][i]
            d["rho_p"][i] = -2.0 * P["filter_a2"][i] * a1 * x["rho_p"][i] + a1 * e
            dl = x["delta"][i]
            d["delta"][i] = [-P["c1"][i] * dl[0] + gb * dl[1] - gb * e, -P["c2"][i] * dl[1] - dl[0]]
            g1 = P["gamma_theta1"][i] * gb * c["z1"]
            g2 = P["gamma_theta2"][i] * c["z2"]
            th = x["theta"][i]
            d["theta"][i] = [
                [g1 * c["phi1"][j] - P["h1"][i] * th[0][j] for j in range(N)],
                [g2 * c["phi2"][j] - P["h2"][i] * th[1][j] for j in range(N)],
            ]
            d["phi_hat"][i] = (
                0.5 * P["gamma_phi"][i] * c["z1"] ** 2 - P["h_phi"][i] * x["phi_hat"][i]
            )
            d["r_hat"][i] = 0.5 * P["gamma_r"][i] * c["z2"] ** 2 - P["h_r"][i] * x["r_hat"][i]
            q = x["q"][i]
            d["q"][i] = [
                -nu1 * (c["pi2"] + c["F1"] + nu1 * c["pi1"] + q[0]),
                -nu2 * (v[i] + c["F2"] + nu2 * c["pi2"] + q[1]),
            ]
            if t > ACTUATOR_ONSET[i]:
                u = P["actuator_efficiency"][i] * v[i] + P["actuator_bias"][i] * math.sin(t)
            else:
                u = v[i]
            x1, x2 = x["iota"][i]
            d1 = 0.8 * math.sin(2 * t) + 0.1 * math.sin(5 * t) + xi[i][0]
            d2 = 0.4 * math.cos(1.2 * t) + 0.1 * math.cos(4 * t) + xi[i][1]
            d["iota"][i] = [x2 + d1, u - x1 * math.exp(-x1) - 0.5 * x2 + d2]
        return d

    def axpy(a, dx, x):
        def combine(xv, dv):
            if isinstance(xv, list):
                return [combine(xe, de) for xe, de in zip(xv, dv)]
            return xv + a * dv

        return {key: combine(x[key], dx[key]) for key in x}

    x = {
        "iota": [list(row) for row in INITIAL_STATE],
        "q": [[0.0, 0.0] for _ in range(M)],
        "theta": [[[THETA0] * N, [THETA0] * N] for _ in range(M)],
        "phi_hat": [PHI_HAT0] * M,
        "r_hat": [R_HAT0] * M,
        "delta": [[0.0, 0.0] for _ in range(M)],
        "rho": [0.0] * M,
        "rho_p": [0.0] * M,
    }
    x["rho"] = [c["alpha1"] for c in controller(x, 0.0)]
    ctrl0 = controller(x, 0.0)
    v = [control_law(ctrl0[i], 0.0, i) for i in range(M)]
    Delta = list(P["Delta0"])
    n_steps = int(round(horizon / dt))
    abs_tau, abs_true = [0.0] * M, [0.0] * M
    triggers, events = [1] * M, [[0] for _ in range(M)]
    diverged = False

    def flat(val):
        return [e for item in val for e in flat(item)] if isinstance(val, list) else [val]

    for s in range(n_steps):
        t = s * dt
        values = [e for key in x for e in flat(x[key])] + v
        if not all(abs(e) <= DIVERGENCE_BOUND for e in values):
            diverged = True
            break  # a diverged run reports NaN metrics
        ctrl = controller(x, t)
        sigmas = []
        for i in range(M):
            w = control_law(ctrl[i], v[i], i)
            if abs(v[i]) < P["H"][i]:
                threshold = Delta[i] * abs(v[i]) + P["varpi1"][i]
            else:
                threshold = P["varpi2"][i]
            if abs(w - v[i]) >= threshold:
                v[i] = w
                triggers[i] += 1
                if s > events[i][-1]:
                    events[i].append(s)
            sigmas.append(w - v[i])
            abs_tau[i] += abs(ctrl[i]["tau1"])
            abs_true[i] += abs(x["iota"][i][0] - ctrl[i]["target"] * ctrl[i]["yd"])
        if noise:
            xi = (NOISE_AMPLITUDE * rng.standard_normal((M, N_STATES))).tolist()
        else:
            xi = [[0.0, 0.0] for _ in range(M)]
        k1 = derivative(x, t, v, xi, ctrl)
        k2 = derivative(axpy(0.5 * dt, k1, x), t + 0.5 * dt, v, xi)
        k3 = derivative(axpy(0.5 * dt, k2, x), t + 0.5 * dt, v, xi)
        k4 = derivative(axpy(dt, k3, x), t + dt, v, xi)
        total = axpy(2.0, k2, k1)
        total = axpy(2.0, k3, total)
        total = axpy(1.0, k4, total)
        x = axpy(dt / 6.0, total, x)
        for i in range(M):
            Delta[i] *= math.exp(-P["g"][i] * sigmas[i] ** 2 * dt)

    out = {
        "mae": np.asarray(abs_tau) / n_steps,
        "mae_true": np.asarray(abs_true) / n_steps,
        "triggers": np.asarray(triggers, dtype=float),
    }
    gaps = [np.diff(np.asarray(ev)) * dt for ev in events]
    out["min_inter_event"] = np.asarray([g.min() if g.size else np.nan for g in gaps])
    out["mean_inter_event"] = np.asarray([g.mean() if g.size else np.nan for g in gaps])
    if diverged:
        out = {k: np.full(M, np.nan) for k in out}
    out["diverged"] = diverged
    return out


# --------------------------------------------------------------------------- timing
def _timed(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Time the NumPy baseline (batched and per-run Python loop) against masctl "
        "in the same process, on the paper scenario, equal batch sizes and horizon."
    )
    parser.add_argument(
        "--batches", default="1,64,512", help="comma-separated batch sizes (default 1,64,512)"
    )
    parser.add_argument(
        "--horizon",
        type=float,
        default=1.0,
        help="simulated seconds per run for every implementation (default 1)",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="masctl timing repeats (median; NumPy runs once) (default 3)",
    )
    parser.add_argument("--no-noise", action="store_true", help="noise off in both")
    parser.add_argument("--no-loop", action="store_true", help="skip the per-run Python loop")
    parser.add_argument("--x64", action="store_true", help="masctl in float64 (NumPy always is)")
    parser.add_argument(
        "--quick", action="store_true", help="smoke test: batches 1,8, horizon 0.05 s, 1 repeat"
    )
    parser.add_argument("--json", action="store_true", help="print the rows as one JSON object")
    args = parser.parse_args(argv)
    import masctl

    masctl.configure_cpu()  # the command line's XLA CPU settings, before JAX starts
    if args.quick:
        args.batches, args.horizon, args.repeats = "1,8", 0.05, 1
    batches = [int(b) for b in args.batches.split(",")]

    import masctl
    from masctl.experiments.bench import (  # the same parameter sets as masctl bench
        compile_timer,
        sweep_params,
    )

    noise = not args.no_noise
    scenario = masctl.paper_scenario(
        horizon=args.horizon, **({} if noise else {"noise_amplitude": 0.0})
    )
    rows = []
    for batch in batches:
        params = sweep_params(batch)
        seeds = np.arange(batch)

        def run_masctl(params=params, seeds=seeds):
            masctl.simulate_batch(scenario, params, seeds=seeds, x64=args.x64)

        with compile_timer() as compiling:
            run_masctl()
        t_masctl = _timed(run_masctl, args.repeats)
        start = time.perf_counter()
        simulate_numpy(params, args.horizon, noise=noise)
        t_numpy = time.perf_counter() - start
        rows.append(
            {
                "batch": batch,
                "numpy_s": t_numpy,
                "masctl_s": t_masctl,
                "masctl_compile_s": compiling[0],
                "numpy_runs_per_s": batch / t_numpy,
                "masctl_runs_per_s": batch / t_masctl,
                "speedup": t_numpy / t_masctl,
            }
        )
        print(f"  batch {batch}: numpy {t_numpy:.3f} s, masctl {t_masctl:.4f} s", file=sys.stderr)
    loop = None
    if not args.no_loop:
        start = time.perf_counter()
        simulate_python_loop(None, args.horizon, noise=noise)
        t_loop = time.perf_counter() - start
        t_one = next((r["masctl_s"] for r in rows if r["batch"] == 1), None)
        loop = {
            "batch": 1,
            "python_loop_s": t_loop,
            "runs_per_s": 1.0 / t_loop,
            "masctl_speedup": (t_loop / t_one) if t_one else None,
        }

    dtype = "float64" if args.x64 else "float32"
    if args.json:
        print(
            json.dumps(
                {
                    "horizon": args.horizon,
                    "noise": noise,
                    "masctl_dtype": dtype,
                    "rows": rows,
                    "python_loop": loop,
                }
            )
        )
        return 0
    print(
        f"paper scenario, T = {args.horizon:g} s, dt = 1e-3, RK4, noise "
        f"{'on' if noise else 'off'}; NumPy float64, masctl {dtype} (median of "
        f"{args.repeats}, compile excluded)"
    )
    header = (
        f"{'batch':>6} {'numpy [s]':>10} {'masctl [s]':>11} {'numpy runs/s':>13} "
        f"{'masctl runs/s':>14} {'speed-up':>9} {'compile [s]':>12}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['batch']:>6} {r['numpy_s']:>10.3f} {r['masctl_s']:>11.4f} "
            f"{r['numpy_runs_per_s']:>13.2f} {r['masctl_runs_per_s']:>14.1f} "
            f"{r['speedup']:>8.1f}x {r['masctl_compile_s']:>12.2f}"
        )
    if loop:
        ratio = (
            f", masctl batch 1 is {loop['masctl_speedup']:.1f}x faster"
            if loop["masctl_speedup"]
            else ""
        )
        print(
            f"per-run Python loop (batch 1): {loop['python_loop_s']:.3f} s, "
            f"{loop['runs_per_s']:.3f} runs/s{ratio}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
