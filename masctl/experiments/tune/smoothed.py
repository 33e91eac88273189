"""The hard objective of `masctl tune` on the tuning seeds, its smoothed gradient and the final
selection (docs/tuning.md, "Gradient estimators" and "Selection").

``J(u) = mean over the tuning seeds [ mae(agents) + lambda * triggers / N_s ]`` of the *hard*
model at the point ``x = exp(u)`` (log coordinates where `Tuned.log`). Its derivative does not
exist (the update count is a step function of the gains), and the relaxed model's truncated
derivative is chaotic at low temperature: its entries reach 1e4-1e7, flip sign between noise
seeds and change with the rounding of the compiled code. What this module differentiates
instead is the Gaussian smoothing ``J_sigma(u) = E[J(u + sigma * eps)]``, ``eps ~ N(0, I)``,
a smooth function of u whose gradient is estimated from ``P`` antithetic pairs:

    g = 1 / (2 sigma P) * sum_k [ J(u + sigma eps_k) - J(u - sigma eps_k) ] eps_k

(Gaussian smoothing: Nesterov & Spokoiny 2017; antithetic or "mirrored" sampling: Salimans et
al. 2017). Both halves of a pair run on the same seeds (common random numbers), so their
difference carries the effect of the perturbation and little of the noise. Every half of
every pair on every seed is one run of one batch: ``L * 2P * S`` runs per step. The
directions come from NumPy's PCG64 seeded by ``(direction_seed, step)``: the same on every
machine and after a resume.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from masctl.experiments.tune.spec import TuneSpec


def hard_metrics(
    spec: TuneSpec, X: np.ndarray, simulate: Callable | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Hard runs of the points ``X`` (``(K, P)`` physical values) on every tuning seed, in one
    batch per training network: per point the means over the seeds (and the networks) of MAE
    and of updates over the agent set (NaN where a run diverged). ``simulate``:
    `masctl.engine.points.simulate_points` (the default) or a function with its arguments and
    results (a Dask pool's, `masctl.experiments.sweep.dask_pool.Pool.simulate_points`)."""
    from masctl.engine.points import simulate_points

    S, K = len(spec.seeds), X.shape[0]
    points = {name: X[:, j] for j, name in enumerate(spec.names)}
    run = simulate or simulate_points
    agents = list(spec.agents)
    maes, trigs = [], []
    for scenario in spec.training():  # one batch per training network (one without networks)
        metrics = run(scenario, points, spec.seeds, params=spec.base, x64=spec.x64)
        maes.append(metrics["mae"][:, agents].mean(axis=1).reshape(K, S).mean(axis=1))
        trigs.append(metrics["triggers"][:, agents].mean(axis=1).reshape(K, S).mean(axis=1))
    if len(maes) == 1:
        return maes[0].astype(np.float64), trigs[0].astype(np.float64)
    mae = np.mean(np.asarray(maes, np.float64), axis=0)  # over the networks
    return mae, np.mean(np.asarray(trigs, np.float64), axis=0)


def objective(spec: TuneSpec, mae, triggers, lambdas):
    """``J = mae + lambda * triggers / N_s`` of the tuning scenario."""
    return mae + np.asarray(lambdas, np.float64) * triggers / spec.scenario.n_steps


def directions(spec: TuneSpec, step: int, rows: int) -> np.ndarray:
    """The ``(rows, pairs, P)`` standard normal directions of one step (machine-independent)."""
    rng = np.random.default_rng([spec.direction_seed, step])
    return rng.standard_normal((rows, spec.pairs, len(spec.tuned)))


def smoothed_step(
    spec: TuneSpec, U: np.ndarray, step: int, simulate: Callable | None = None
) -> dict:
    """The antithetic estimate of ``grad J_sigma`` at each row of ``U`` (``(L, P)``), with the
    estimates of J_sigma, MAE and updates (means over the ``2 * pairs`` perturbed points).

    Perturbed points are clipped to the bounds, so every run is a valid parameter set."""
    L, pairs = U.shape[0], spec.pairs
    eps = directions(spec, step, L)
    lo, hi = (np.asarray(b) for b in zip(*(t.bounds_u() for t in spec.tuned)))
    points = np.concatenate([U[:, None] + spec.sigma * eps, U[:, None] - spec.sigma * eps], 1)
    points = np.clip(points, lo, hi).reshape(L * 2 * pairs, -1)
    runs = hard_metrics(spec, physical(spec, points), simulate)
    mae, trig = (m.reshape(L, 2 * pairs) for m in runs)
    J = objective(spec, mae, trig, np.asarray(spec.lambdas)[:, None])
    G = np.einsum("lk,lkp->lp", J[:, :pairs] - J[:, pairs:], eps) / (2 * spec.sigma * pairs)
    return {"G": G, "J": J.mean(axis=1), "mae": mae.mean(axis=1), "triggers": trig.mean(axis=1)}


def select(
    spec: TuneSpec, iterates: np.ndarray, last: np.ndarray, simulate: Callable | None = None
) -> list[dict]:
    """The result of each lambda row: among its iterates ``iterates[0 .. last[i], i]`` (the
    start first), the one with the lowest hard J on the tuning seeds; the start unless an
    iterate is strictly lower (all candidates in one batch). Per row: ``step``,
    ``parameters``, ``J`` and the start's ``start_J``."""
    start = np.asarray([t.start for t in spec.tuned], np.float64)  # exact, not exp(log(start))
    owners = [(i, s) for i in range(len(spec.lambdas)) for s in range(1, int(last[i]) + 1)]
    X = np.stack([start] + [physical(spec, iterates[s, i]) for i, s in owners])
    mae, trig = hard_metrics(spec, X, simulate)
    results = []
    for i, lam in enumerate(spec.lambdas):
        J = objective(spec, mae, trig, lam)
        candidates = [(0, 0)] + [(s, k + 1) for k, (row, s) in enumerate(owners) if row == i]
        finite = [c for c in candidates if np.isfinite(J[c[1]])]
        step, best = min(finite, key=lambda c: (J[c[1]], c[0] != 0)) if finite else (0, 0)
        results.append(
            {
                "step": step,
                "parameters": dict(zip(spec.names, X[best].tolist())),
                "J": float(J[best]),
                "start_J": float(J[0]),
            }
        )
    return results


def physical(spec: TuneSpec, U: np.ndarray) -> np.ndarray:
    """Parameter values from optimisation coordinates (exp where `Tuned.log`)."""
    is_log = np.asarray([t.log for t in spec.tuned])
    return np.where(is_log, np.exp(U), U)
