"""Slow, literal float64 reference of the closed loop in SPEC.md (pure Python / NumPy, no JAX).

Written directly from the SPEC equations, per agent and per state, favouring literal
correspondence over speed. It is an independent oracle for the JAX implementation in masctl and
imports nothing from it.

    reference_run(cfg, noise, n_steps, integrator="rk4") -> dict
    paper_cfg(noise_amplitude=0.05) -> cfg dict of the paper scenario

State layout (float64): iota (M, n), Q (M, n) [Q-hat], theta (M, n, N), phi_hat (M,), r_hat (M,),
delta (M, n), rho (M, n-1), rho_p (M, n-1) [rho'].  Without the observer the Q states are still
integrated by eq. (9) (the SPEC allows frozen or integrated); they are unused since D-hat == 0.
"""

import math

import numpy as np

STATE_KEYS = ("iota", "Q", "theta", "phi_hat", "r_hat", "delta", "rho", "rho_p")


# ----------------------------------------------------------------------------- schedules
def _mode(cfg, t):
    """SPEC §2: the mode in force at t is the last one with t_start <= t."""
    m = 0
    for j, t_start in enumerate(cfg["mode_starts"]):
        if t_start <= t:
            m = j
    return m


def _leader(t):
    """SPEC §1: y_d and its analytic derivative."""
    return (0.8 * math.sin(t) + 0.2 * math.sin(3 * t), 0.8 * math.cos(t) + 0.6 * math.cos(3 * t))


def _sensor(cfg, i, t):
    """SPEC §1 sensor fault: y^f = Gamma(t) iota_1 + phi(t); faulty for t > onset (strict)."""
    if t > cfg["sensor_onset"][i]:
        return cfg["sensor_gain"][i], cfg["sensor_bias"][i] * math.sin(t)
    return 1.0, 0.0


def _actuator(cfg, i, t):
    """SPEC §1 actuator fault: u = eta(t) v + varpi(t); faulty for t > onset (strict)."""
    if t > cfg["actuator_onset"][i]:
        return cfg["actuator_efficiency"][i], cfg["actuator_bias"][i] * math.sin(t)
    return 1.0, 0.0


def _disturbance(k, t):
    """SPEC §1 deterministic part of d_{i,k} (k 0-based: k = 0 is the paper's d_1)."""
    if k % 2 == 0:  # odd 1-based state: the d_1 formula
        return 0.8 * math.sin(2 * t) + 0.1 * math.sin(5 * t)
    return 0.4 * math.cos(1.2 * t) + 0.1 * math.cos(4 * t)  # even: the d_2 formula


def _f_n(plant, io):
    """f_{i,n} of the plant (SPEC §1; f_k = 0 for k < n in both): the paper's, or the
    single-link manipulator's -(m g l / J) sin q - (B / J) q' with m g l / J = 1, B / J = 0.5."""
    n = len(io)
    if plant == "paper":
        return -io[0] * float(np.exp(-io[0])) - 0.5 * io[n - 1]
    if plant == "manipulator":
        assert n == 2
        return -1.0 * math.sin(io[0]) - 0.5 * io[1]
    raise ValueError(f"reference: no plant {plant!r}")


def _rbf(xbar, centers, zeta):
    """SPEC §3: Phi_{k,j}(x) = exp(-||x - c_j 1_k||^2 / zeta^2), x in R^k."""
    out = np.empty(len(centers))
    ones = np.ones(len(xbar))
    for j, cj in enumerate(centers):
        diff = xbar - cj * ones
        out[j] = math.exp(-float(np.dot(diff, diff)) / zeta**2)
    return out


def _coeffs(cfg, i, k):
    """SPEC §3 constants for agent i, state k (0-based): Lambda, mu, G, m, b."""
    gb = cfg["Gamma_bar"][i]
    if k == 0:
        return gb, gb**2, 0.0, 1.0, 0.0
    return 1.0, 2.0, gb, 0.0, 1.0


# ----------------------------------------------------------------------------- controller
def _controller(cfg, st, t, v):
    """All controller quantities of every agent at time t, state st, held inputs v (SPEC §3)."""
    M, n = cfg["M"], cfg["n"]
    a1 = cfg["filter_a1"]
    nu, c = cfg["nu"], cfg["c"]
    pi = np.zeros((M, n))
    Phi = [[None] * n for _ in range(M)]
    F = np.zeros((M, n))
    Dhat = np.zeros((M, n))
    psi = np.zeros(M)

    # measurements pi, NN terms F, observer D-hat (eq. 9) and transmitted rate psi
    for i in range(M):
        Gam, phi_t = _sensor(cfg, i, t)
        pi[i, 0] = Gam * st["iota"][i, 0] + phi_t
        for k in range(1, n):
            pi[i, k] = st["iota"][i, k]
        for k in range(n):
            Phi[i][k] = _rbf(pi[i, : k + 1], cfg["centers"], cfg["width"])
            F[i, k] = float(np.dot(st["theta"][i, k], Phi[i][k]))
            Dhat[i, k] = st["Q"][i, k] + nu[k] * pi[i, k] if cfg["observer"] else 0.0
        psi[i] = pi[i, 1] + F[i, 0] + Dhat[i, 0]

    m = _mode(cfg, t)
    yd, yd_dot = _leader(t)
    rho0 = np.zeros(M)
    rhodot0 = np.zeros(M)
    tau = np.zeros((M, n))
    z = np.zeros((M, n))
    alpha = np.zeros((M, n))
    e = np.zeros((M, max(n - 1, 0)))
    w = np.zeros(M)
    for i in range(M):
        # reference from the parent in the current mode
        q = cfg["parents"][m][i]
        a_i = cfg["gains"][m][i]
        if q < 0:
            rho0[i], rhodot0[i] = a_i * yd, a_i * yd_dot
        else:
            rho0[i], rhodot0[i] = a_i * pi[q, 0], a_i * psi[q]
        rho_full = [rho0[i]] + [st["rho"][i, k] for k in range(n - 1)]  # rho_{i,0..n-1}
        rhodot_full = [rhodot0[i]] + [a1 * st["rho_p"][i, k] for k in range(n - 1)]  # (14)

        tau_prev = 0.0  # tau_{i,0} := 0
        for k in range(n):
            # errors (eq. 16)
            tau[i, k] = pi[i, k] - rho_full[k]
            z[i, k] = tau[i, k] - st["delta"][i, k]
            # virtual controls (eq. 17)
            Lam, mu, G, mk, bk = _coeffs(cfg, i, k)
            alpha[i, k] = (1.0 / Lam) * (
                -Lam * F[i, k]
                - (mu / 2.0) * z[i, k]
                - Lam * Dhat[i, k]
                + rhodot_full[k]
                - c[k] * tau[i, k]
                - G * tau_prev
                - (mk / 2.0) * z[i, k] * st["phi_hat"][i]
                - (bk / 2.0) * z[i, k] * st["r_hat"][i]
            )
            tau_prev = tau[i, k]
        # filter input e_{i,k} = alpha_{i,k} - rho_{i,k} (eq. 14)
        for k in range(n - 1):
            e[i, k] = alpha[i, k] - st["rho"][i, k]

        # continuous control law (eq. 11), regime chosen by the held v
        if abs(v[i]) < cfg["H"]:
            Dbar, vpbar = cfg["Delta0"], cfg["varpi1"]
        else:
            Dbar, vpbar = 0.0, cfg["varpi2"]
        an, zn, rb = alpha[i, n - 1], z[i, n - 1], cfg["rho_bar"]
        eta_bar = cfg["eta_bar"][i] if isinstance(cfg["eta_bar"], list) else cfg["eta_bar"]
        w[i] = -((Dbar + 1.0) / eta_bar) * (
            an * math.tanh(zn * an / rb) + vpbar * math.tanh(zn * vpbar / rb)
        )

    return dict(
        pi=pi,
        Phi=Phi,
        F=F,
        Dhat=Dhat,
        psi=psi,
        rho0=rho0,
        rhodot0=rhodot0,
        tau=tau,
        z=z,
        alpha=alpha,
        e=e,
        w=w,
        mode=m,
    )


# ----------------------------------------------------------------------------- dynamics
def _deriv(cfg, st, t, v, xi):
    """Time derivative of every continuous state at (st, t) with held v and noise draw xi."""
    M, n = cfg["M"], cfg["n"]
    a1, a2 = cfg["filter_a1"], cfg["filter_a2"]
    nu, c, h = cfg["nu"], cfg["c"], cfg["h"]
    C = _controller(cfg, st, t, v)
    pi, F, z, e, Phi = C["pi"], C["F"], C["z"], C["e"], C["Phi"]
    d = {key: np.zeros_like(st[key]) for key in STATE_KEYS}
    amp = cfg["noise_amplitude"]
    for i in range(M):
        # plant (SPEC §1) with the faulty applied input u = eta v + varpi
        eta, varpi = _actuator(cfg, i, t)
        u = eta * v[i] + varpi
        io = st["iota"][i]
        for k in range(n):
            f = 0.0 if k < n - 1 else _f_n(cfg.get("plant", "paper"), io)
            dist = _disturbance(k, t) + amp * xi[i, k]
            nxt = io[k + 1] if k < n - 1 else u
            d["iota"][i, k] = nxt + f + dist
        # disturbance observer (eq. 9), pi_{i,n+1} := v_i
        for k in range(n):
            p_next = pi[i, k + 1] if k < n - 1 else v[i]
            d["Q"][i, k] = -nu[k] * (p_next + F[i, k] + nu[k] * pi[i, k] + st["Q"][i, k])
        # command filter (eq. 14)
        for k in range(n - 1):
            d["rho"][i, k] = a1 * st["rho_p"][i, k]
            d["rho_p"][i, k] = -2.0 * a2 * a1 * st["rho_p"][i, k] + a1 * e[i, k]
        # compensation signals (eq. 15)
        dl = st["delta"][i]
        Lam1 = cfg["Gamma_bar"][i]
        for k in range(n):
            if k == 0:
                d["delta"][i, k] = -c[0] * dl[0] + Lam1 * dl[1] - Lam1 * e[i, 0]
            elif k < n - 1:
                d["delta"][i, k] = -c[k] * dl[k] + dl[k + 1] - e[i, k] - dl[k - 1]
            else:
                d["delta"][i, k] = -c[k] * dl[k] - dl[k - 1]
        # adaptive laws (eqs. 18-20)
        for k in range(n):
            Lam = _coeffs(cfg, i, k)[0]
            d["theta"][i, k] = (
                cfg["gamma_theta"][i][k] * Lam * z[i, k] * Phi[i][k] - h[k] * st["theta"][i, k]
            )
        d["phi_hat"][i] = cfg["gamma_phi"] / 2.0 * z[i, 0] ** 2 - cfg["h_phi"] * st["phi_hat"][i]
        d["r_hat"][i] = cfg["gamma_r"] / 2.0 * z[i, n - 1] ** 2 - cfg["h_r"] * st["r_hat"][i]
    return d


def _lumped_disturbance(cfg, C, d, v, t):
    """SPEC §3 what the observer estimates: D_{i,k} = dpi_{i,k}/dt - pi_{i,k+1} - F_{i,k}
    (pi_{i,n+1} := v_i), with dpi_1/dt = Gamma diota_1/dt + dphi/dt (phi = bias sin t)."""
    M, n = cfg["M"], cfg["n"]
    out = np.zeros((M, n))
    for i in range(M):
        gain, _ = _sensor(cfg, i, t)
        bias_rate = cfg["sensor_bias"][i] * math.cos(t) if t > cfg["sensor_onset"][i] else 0.0
        for k in range(n):
            rate = gain * d["iota"][i, 0] + bias_rate if k == 0 else d["iota"][i, k]
            nxt = C["pi"][i, k + 1] if k < n - 1 else v[i]
            out[i, k] = rate - nxt - C["F"][i, k]
    return out


def _axpy(st, a, d):
    return {key: st[key] + a * d[key] for key in STATE_KEYS}


def _initial_state(cfg):
    """SPEC §5 initial state (rho is filled in afterwards from alpha(0))."""
    M, n, N = cfg["M"], cfg["n"], len(cfg["centers"])
    return dict(
        iota=np.array(cfg["iota0"], dtype=np.float64).reshape(M, n).copy(),
        Q=np.zeros((M, n)),
        theta=np.full((M, n, N), float(cfg["theta0"])),
        phi_hat=np.full(M, float(cfg["phi_hat0"])),
        r_hat=np.full(M, float(cfg["r_hat0"])),
        delta=np.zeros((M, n)),
        rho=np.zeros((M, n - 1)),
        rho_p=np.zeros((M, n - 1)),
    )


# ----------------------------------------------------------------------------- main loop
def reference_run(cfg, noise, n_steps, integrator="rk4"):
    M, n, dt = cfg["M"], cfg["n"], float(cfg["dt"])
    H = cfg["H"]
    if integrator not in ("rk4", "euler"):
        raise ValueError(integrator)
    st = _initial_state(cfg)

    # SPEC §5: rho(0) = alpha(0), in order k = 1..n-1 (alpha_k(0) needs rho_{k-1}(0)); rho'(0) = 0
    v_zero = np.zeros(M)
    for k in range(n - 1):
        C = _controller(cfg, st, 0.0, v_zero)
        st["rho"][:, k] = C["alpha"][:, k]
    # v(0) = w(0) evaluated with v = 0: the initial transmission (one update)
    v = _controller(cfg, st, 0.0, v_zero)["w"].copy()
    v0 = v.copy()
    Delta = np.full(M, float(cfg["Delta0"]))  # dynamic threshold, Delta(0) = Delta0

    rec = {key: np.zeros((n_steps, M)) for key in ("tau1", "true_err", "w", "v", "Delta")}
    rec["triggered"] = np.zeros((n_steps, M), dtype=bool)
    for key in ("iota", "Dhat", "D_true", "z", "alpha"):
        rec[key] = np.zeros((n_steps, M, n))
    diverged = False
    zero_noise = np.zeros((M, n))

    with np.errstate(all="ignore"):
        for s in range(n_steps):
            t = s * dt
            xi = zero_noise if noise is None else np.asarray(noise[s], dtype=np.float64)
            for key in STATE_KEYS:
                if not np.all(np.isfinite(st[key])) or np.any(np.abs(st[key]) > 1e6):
                    diverged = True

            # (1) measurements and controller at t_s with the held v
            C = _controller(cfg, st, t, v)
            w = C["w"].copy()

            # (2) switching-threshold trigger (eq. 10) and v update
            trig = np.zeros(M, dtype=bool)
            for i in range(M):
                sigma = w[i] - v[i]
                if abs(v[i]) < H:
                    thr = Delta[i] * abs(v[i]) + cfg["varpi1"]
                else:
                    thr = cfg["varpi2"]
                if abs(sigma) >= thr:
                    trig[i] = True
                    v[i] = w[i]

            # (3) record at t_s (after the decision; Delta before its update)
            yd = _leader(t)[0]
            kappa = cfg["targets"][C["mode"]]
            rec["tau1"][s] = C["tau"][:, 0]
            rec["true_err"][s] = [st["iota"][i, 0] - kappa[i] * yd for i in range(M)]
            rec["w"][s] = w
            rec["v"][s] = v
            rec["Delta"][s] = Delta
            rec["triggered"][s] = trig
            rec["iota"][s] = st["iota"]
            rec["Dhat"][s] = C["Dhat"]
            rec["z"][s] = C["z"]
            rec["alpha"][s] = C["alpha"]

            # (4) advance t_s -> t_s + dt with the new v and the noise draw held;
            #     the first stage is recomputed with the new v
            k1 = _deriv(cfg, st, s * dt, v, xi)
            rec["D_true"][s] = _lumped_disturbance(cfg, C, k1, v, t)
            if integrator == "rk4":
                k2 = _deriv(cfg, _axpy(st, 0.5 * dt, k1), s * dt + 0.5 * dt, v, xi)
                k3 = _deriv(cfg, _axpy(st, 0.5 * dt, k2), s * dt + 0.5 * dt, v, xi)
                k4 = _deriv(cfg, _axpy(st, dt, k3), s * dt + 1.0 * dt, v, xi)
                st = {
                    key: st[key] + dt / 6.0 * (k1[key] + 2 * k2[key] + 2 * k3[key] + k4[key])
                    for key in STATE_KEYS
                }
            else:
                st = _axpy(st, dt, k1)

            # (5) exact dynamic-threshold update with sigma taken after the decision
            for i in range(M):
                sigma = w[i] - v[i]
                Delta[i] = Delta[i] * math.exp(-cfg["g"] * sigma**2 * dt)

    final = {key: st[key].copy() for key in STATE_KEYS}
    final["Delta"] = Delta.copy()
    final["v"] = v.copy()
    rec["v0"] = v0
    rec["final"] = final
    rec["metrics"] = _metrics(rec, dt, diverged)
    return rec


def _metrics(rec, dt, diverged):
    """SPEC §5 metrics per agent. `diverged` is reported but metrics are not NaN-ed here."""
    n_steps, M = rec["tau1"].shape
    mae = np.mean(np.abs(rec["tau1"]), axis=0)
    mae_true = np.mean(np.abs(rec["true_err"]), axis=0)
    triggers = 1 + np.sum(rec["triggered"], axis=0)
    min_ie = np.full(M, np.nan)
    mean_ie = np.full(M, np.nan)
    for i in range(M):
        steps = [0] + [s for s in range(n_steps) if rec["triggered"][s, i]]
        distinct = sorted(set(steps))  # a re-trigger at t = 0 adds no gap
        if len(distinct) >= 2:
            times = np.array([s * dt for s in distinct])
            gaps = np.diff(times)
            min_ie[i] = gaps.min()
            mean_ie[i] = gaps.mean()
    return dict(
        mae=mae,
        mae_true=mae_true,
        triggers=triggers.astype(np.int64),
        min_inter_event=min_ie,
        mean_inter_event=mean_ie,
        diverged=bool(diverged),
    )


# ----------------------------------------------------------------------------- scenarios
def paper_cfg(noise_amplitude=0.05):
    """The paper scenario (SPEC §1, §2 Figure 3, §5)."""
    inf = float("inf")
    M, n = 4, 2
    return dict(
        M=M,
        n=n,
        dt=1e-3,
        mode_starts=[0.0, 19.0],
        parents=[[-1, 0, 0, 0], [-1, 0, 0, 0]],
        gains=[[1.0, 1.0, -1.0, -1.0], [1.0, -1.0, 1.0, -1.0]],
        targets=[[1.0, 1.0, -1.0, -1.0], [1.0, -1.0, 1.0, -1.0]],
        c=[15.0, 20.0],
        nu=[15.0, 15.0],
        filter_a1=100.0,
        filter_a2=1.0,
        rho_bar=0.05,
        h=[5.0, 8.0],
        h_phi=12.0,
        h_r=4.0,
        gamma_theta=np.tile([0.15, 0.08], (M, 1)),
        gamma_phi=0.15,
        gamma_r=0.008,
        varpi1=0.08,
        varpi2=0.15,
        H=0.6,
        g=0.005,
        Delta0=0.5,
        Gamma_bar=[0.34, 1.0, 1.0, 1.0],
        eta_bar=0.5,
        observer=True,
        centers=[-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0],
        width=2.0,
        sensor_onset=[15.0, inf, inf, inf],
        sensor_gain=[0.34, 1.0, 1.0, 1.0],
        sensor_bias=[0.28, 0.0, 0.0, 0.0],
        actuator_onset=[10.0] * M,
        actuator_efficiency=[0.5] * M,
        actuator_bias=[0.5] * M,
        noise_amplitude=noise_amplitude,
        plant="paper",
        iota0=np.array([[0.2, 0.2], [0.15, 0.2], [0.1, 0.3], [0.15, 0.3]]),
        theta0=0.05,
        phi_hat0=0.1,
        r_hat0=0.1,
    )


if __name__ == "__main__":
    import time

    t0 = time.time()
    out = reference_run(paper_cfg(0.0), None, 2000)
    print("elapsed %.1fs" % (time.time() - t0))
    print("v0 =", out["v0"])
    for key, val in out["metrics"].items():
        print(key, val)


# ----------------------------------------------------------------------------- scenario files
def _hierarchy(M, leader_edges, edges):
    """SPEC §2, literally: layer 1 = agents with l_i != 0; layer k+1 = agents not yet placed
    that receive from layer k; parent = the layer-k sender with the largest |a_ij| (ties: the
    lowest j); gain a_i = a_{i,p(i)} (l_i in layer 1); target κ_i = a_i κ_{p(i)}, κ_leader = 1.
    Agents 0-based, parent -1 = the leader."""
    l = [0.0] * M
    for agent, w in leader_edges:
        l[agent - 1] = float(w)
    a = [[0.0] * M for _ in range(M)]
    for sender, receiver, w in edges:
        a[receiver - 1][sender - 1] = float(w)
    parent, gain, target = [None] * M, [0.0] * M, [0.0] * M
    layer = [i for i in range(M) if l[i] != 0]
    for i in layer:
        parent[i], gain[i], target[i] = -1, l[i], l[i]
    while layer:
        nxt = []
        for i in range(M):
            if parent[i] is not None:
                continue
            best = None
            for j in layer:  # ascending j: a strictly larger |a_ij| wins, ties keep the first
                if a[i][j] != 0 and (best is None or abs(a[i][j]) > abs(a[i][best])):
                    best = j
            if best is not None:
                parent[i], gain[i] = best, a[i][best]
                nxt.append(i)
        for i in nxt:
            target[i] = gain[i] * target[parent[i]]
        layer = nxt
    assert None not in parent, "the leader must reach every agent (Assumption 1)"
    return parent, gain, target


def _agent_numbers(M, agents):
    if agents == "all":
        return list(range(M))
    if isinstance(agents, str):
        first, last = agents.split("-")
        return list(range(int(first) - 1, int(last)))
    return [a - 1 for a in agents]


def scenario_cfg(doc):
    """The scenario part of a cfg from a scenario file's TOML document (plain dicts, as
    ``tomllib.load`` gives it; edge-list modes only, the paper's leader and disturbance)."""
    assert "leader" not in doc and "disturbance" not in doc, "the reference uses the paper's"
    M, n = doc["agents"], doc.get("states", 2)
    init = doc["initial"]
    if "state" in init:
        iota0 = [list(row) for row in init["state"]]
    else:
        iota0 = [list(init["default"]) for _ in range(M)]
        for row in init.get("agents", []):
            iota0[row[0] - 1] = list(row[1:])
    inf = float("inf")
    out = dict(
        M=M,
        n=n,
        dt=doc.get("dt", 1e-3),
        noise_amplitude=doc.get("noise_amplitude", 0.05),
        iota0=np.array(iota0, dtype=np.float64),
        centers=list(doc.get("rbf_centers", [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0])),
        width=doc.get("rbf_width", 2.0),
        theta0=doc.get("theta0", 0.05),
        phi_hat0=doc.get("phi_hat0", 0.1),
        r_hat0=doc.get("r_hat0", 0.1),
        sensor_onset=[inf] * M,
        sensor_gain=[1.0] * M,
        sensor_bias=[0.0] * M,
        actuator_onset=[inf] * M,
        actuator_efficiency=[1.0] * M,
        actuator_bias=[0.0] * M,
    )
    faults = doc.get("faults", {})
    for kind, magnitude, key in (
        ("sensor", "sensor_gain", "gain"),
        ("actuator", "actuator_efficiency", "efficiency"),
    ):
        for entry in faults.get(kind, []):
            for i in _agent_numbers(M, entry["agents"]):
                out[f"{kind}_onset"][i] = float(entry["onset"])
                out[magnitude][i] = float(entry.get(key, 1.0))
                out[f"{kind}_bias"][i] = float(entry.get("bias", 0.0))
    # the known bounds: a faulty agent's fault magnitude, 1 for a healthy one
    out["Gamma_bar"] = [
        g if t != inf else 1.0 for t, g in zip(out["sensor_onset"], out["sensor_gain"])
    ]
    out["eta_bar"] = [
        e if t != inf else 1.0 for t, e in zip(out["actuator_onset"], out["actuator_efficiency"])
    ]
    trees = [_hierarchy(M, m["leader_edges"], m["edges"]) for m in doc["modes"]]
    out["mode_starts"] = [float(m.get("start", 0.0)) for m in doc["modes"]]
    out["parents"] = [t[0] for t in trees]
    out["gains"] = [t[1] for t in trees]
    out["targets"] = [t[2] for t in trees]
    return out
