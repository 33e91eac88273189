"""The optax loop of `masctl tune` on the relaxed objective (`masctl.tune.objective`).

One optimiser state per lambda row (`vmap` of optax's ``update``); bounds are enforced by
clipping in the optimisation space after every update (log space where `Tuned.log`); a row whose
gradient or objective becomes non-finite is frozen and keeps its best iterate so far.
"""

from __future__ import annotations

import functools
import math
import resource
import sys
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from masctl.tune.objective import compiled_gradient
from masctl.tune.spec import TuneSpec


def peak_rss_bytes() -> int:
    """Peak resident memory of this process so far (Linux reports KiB)."""
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


@dataclass
class TuneRun:
    """What `optimise` found: per lambda row the start, the best iterate and the history."""

    start: dict
    best: list[dict]
    best_J: list[float]
    best_step: list[int]
    history: list[dict]
    stopped: str | None
    gradient: dict


def optimise(spec: TuneSpec, progress: bool = True) -> TuneRun:
    """Run the optax loop on the relaxed objective; bounds are enforced by clipping in the
    optimisation space after every update; non-finite gradients freeze their row."""
    from masctl.progress import Progress

    if spec.x64 and not jax.config.read("jax_enable_x64"):
        jax.config.update("jax_enable_x64", True)
    compiled, compile_s, memory, dtype = compiled_gradient(spec)
    L = len(spec.lambdas)
    lo, hi = (np.asarray(b) for b in zip(*(t.bounds_u() for t in spec.tuned)))
    U = jnp.asarray(np.tile([t.to_u(t.start) for t in spec.tuned], (L, 1)), dtype)
    opt = spec.make_optimizer()
    state = jax.vmap(opt.init)(U)
    update = jax.jit(jax.vmap(opt.update))
    lambdas = jnp.asarray(spec.lambdas, dtype)
    active = np.ones(L, bool)
    best_J, best_U, best_step = [math.inf] * L, [np.asarray(U[i]) for i in range(L)], [0] * L
    history, stopped, times = [], None, []
    with Progress(spec.steps, "steps", "tune ", enabled=progress) as bar:
        for k, T in enumerate(spec.temperatures()):
            t0 = time.perf_counter()
            (_, (J, mae, trig)), G = compiled(U, lambdas, jnp.asarray(T, dtype))
            J, mae, trig, G = (np.asarray(a, dtype=np.float64) for a in (J, mae, trig, G))
            times.append(time.perf_counter() - t0)
            X = _physical(spec, np.asarray(U))
            for i in range(L):
                if not active[i]:
                    continue
                history.append(
                    {
                        "step": k,
                        "lambda": spec.lambdas[i],
                        "temperature": float(T),
                        "J": J[i],
                        "mae": mae[i],
                        "triggers": trig[i],
                        "grad_norm": float(np.linalg.norm(G[i])),
                        **{name: X[i, j] for j, name in enumerate(spec.names)},
                    }
                )
                if np.isfinite(J[i]) and J[i] <= best_J[i]:
                    best_J[i], best_U[i], best_step[i] = float(J[i]), np.asarray(U[i]), k
            bad = active & ~(np.isfinite(G).all(axis=1) & np.isfinite(J))
            if bad.any():
                rows = ", ".join(f"lambda={spec.lambdas[i]:g}" for i in np.flatnonzero(bad))
                stopped = (
                    f"non-finite gradient or objective at step {k} ({rows}): stopped "
                    f"that tuning; keeping the best parameters found so far"
                )
                active &= ~bad
            shown = float(np.mean(J[active])) if active.any() else math.nan
            bar.update(1, extra=f"J={shown:.4g}")
            if not active.any():
                break
            G = np.where(active[:, None] & np.isfinite(G), G, 0.0)
            updates, new_state = update(jnp.asarray(G, dtype), state, U)
            new_U = jnp.clip(U + updates, lo, hi).astype(dtype)  # optax may promote under x64
            keep = jnp.asarray(active)
            U = jnp.where(keep[:, None], new_U, U)
            state = jax.tree_util.tree_map(functools.partial(_select_rows, keep), new_state, state)
    if stopped:
        print(f"masctl tune: {stopped}", file=sys.stderr)
    start = {t.name: t.start for t in spec.tuned}
    # a row that never beat its start reports the start exactly (not its float32 round trip:
    # update counts flip under 1e-7 relative changes of a gain)
    best = [
        dict(start)
        if best_step[i] == 0
        else dict(zip(spec.names, _physical(spec, best_U[i][None])[0].tolist()))
        for i in range(L)
    ]
    gradient = {
        "compile_seconds": compile_s,
        "seconds_per_eval": float(np.median(times)),
        "evaluations": len(times),
        "window": spec.window,
        "batch": L * len(spec.seeds),
        "horizon": spec.scenario.horizon,
        **memory,
        "peak_rss_bytes": peak_rss_bytes(),
    }
    return TuneRun(start, best, best_J, best_step, history, stopped, gradient)


def _select_rows(keep, new, old):
    """Per lambda row: the new optimiser state where the row is still active."""
    if getattr(new, "ndim", 0) >= 1 and new.shape[:1] == keep.shape:
        return jnp.where(keep.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)
    return new


def _physical(spec: TuneSpec, U: np.ndarray) -> np.ndarray:
    is_log = np.asarray([t.log for t in spec.tuned])
    return np.where(is_log, np.exp(U), U)
