"""The optax loop of `masctl tune` (docs/tuning.md, "The loop").

One optimiser state per lambda row (`vmap` of optax's ``update``) on the gradient of the chosen
estimator: the smoothed hard objective (`masctl.experiments.tune.smoothed`, the default) or the
relaxed model (`masctl.experiments.tune.objective`). Bounds are enforced by clipping in the
optimisation space after every update (log space where `Tuned.log`); a row whose gradient or
objective becomes non-finite is frozen. `TuneRun` is the loop's whole state:
`masctl.experiments.tune.checkpoint` saves it after every step, and a loop continued from it
computes the same iterates.
"""

from __future__ import annotations

import functools
import resource
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from masctl.experiments.tune.smoothed import physical, smoothed_step
from masctl.experiments.tune.spec import TuneSpec


def peak_rss_bytes() -> int:
    """Peak resident memory of this process so far (Linux reports KiB)."""
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


@dataclass
class TuneRun:
    """The loop's state and record: ``iterates[s]`` (``(L, P)``, optimisation coordinates) is
    the point each lambda row evaluated at step s (the last one is the final update); ``J``,
    ``mae``, ``triggers``, ``grad_norm`` and ``recorded`` (the row was active) are ``(steps,
    L)``; ``active`` (``(L,)``) says which rows are not frozen. ``done`` steps of
    ``spec.steps`` are finished."""

    iterates: np.ndarray
    J: np.ndarray
    mae: np.ndarray
    triggers: np.ndarray
    grad_norm: np.ndarray
    recorded: np.ndarray
    active: np.ndarray
    opt_state: list
    stopped: str | None = None
    seconds: list[float] = field(default_factory=list)
    gradient: dict = field(default_factory=dict)

    @property
    def done(self) -> int:
        return self.J.shape[0]

    def finished(self, spec: TuneSpec) -> bool:
        return self.done >= spec.steps or not self.active.any()

    def last_step(self) -> np.ndarray:
        """Per row the last step whose iterate it reached (a frozen row: the step it froze at)."""
        return np.where(self.active, self.done, np.sum(self.recorded, axis=0) - 1)

    def history(self, spec: TuneSpec) -> list[dict]:
        """One record per step and active row (the rows of ``history.csv``)."""
        records, temperatures = [], spec.temperatures()
        for s in range(self.done):
            X = physical(spec, self.iterates[s])
            for i in np.flatnonzero(self.recorded[s]):
                row = {"step": s, "lambda": spec.lambdas[i]}
                if spec.estimator == "relaxed":
                    row["temperature"] = float(temperatures[s])
                row |= {
                    "J": self.J[s, i],
                    "mae": self.mae[s, i],
                    "triggers": self.triggers[s, i],
                    "grad_norm": self.grad_norm[s, i],
                }
                records.append(row | {name: X[i, j] for j, name in enumerate(spec.names)})
        return records


def optimise(
    spec: TuneSpec,
    progress: bool = True,
    resume: TuneRun | None = None,
    max_steps: int | None = None,
    on_step: Callable[[TuneRun], None] | None = None,
) -> TuneRun:
    """Run the optax loop, or continue the one in ``resume`` (a `TuneRun` of the same spec);
    ``on_step(run)`` is called after every finished step (`masctl.experiments.tune.tune` checkpoints
    there). ``max_steps`` stops after that many steps of this call (a hook for tests of kill
    and resume); `TuneRun.finished` tells whether the loop is complete."""
    from masctl.base.progress import Progress

    if spec.x64 and not jax.config.read("jax_enable_x64"):
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.float64 if spec.x64 else jnp.float32
    L = len(spec.lambdas)
    lo, hi = (np.asarray(b) for b in zip(*(t.bounds_u() for t in spec.tuned)))
    opt = spec.make_optimizer()
    start = jnp.asarray(np.tile([t.to_u(t.start) for t in spec.tuned], (L, 1)), dtype)
    treedef = jax.tree_util.tree_structure(jax.vmap(opt.init)(start))
    run = resume or _fresh(spec, np.asarray(start), jax.vmap(opt.init)(start))
    state = jax.tree_util.tree_unflatten(treedef, [jnp.asarray(a) for a in run.opt_state])
    U = jnp.asarray(run.iterates[-1], dtype)
    update = jax.jit(jax.vmap(opt.update))
    estimate, info = _estimator(spec, dtype)
    todo = spec.steps - run.done if max_steps is None else min(max_steps, spec.steps - run.done)
    with Progress(todo, "steps", "tune ", enabled=progress and todo > 0) as bar:
        for k in range(run.done, run.done + todo):
            active = run.active
            if not active.any():
                break
            t0 = time.perf_counter()
            J, mae, trig, G = estimate(U, k)
            run.seconds.append(time.perf_counter() - t0)
            bad = active & ~(np.isfinite(G).all(axis=1) & np.isfinite(J))
            if bad.any():
                rows = ", ".join(f"lambda={spec.lambdas[i]:g}" for i in np.flatnonzero(bad))
                run.stopped = (
                    f"non-finite gradient or objective at step {k} ({rows}): stopped "
                    f"that tuning; its result is selected among its iterates up to here"
                )
            norm = np.linalg.norm(G, axis=1)
            G = np.where((active & ~bad)[:, None], G, 0.0)
            updates, new_state = update(jnp.asarray(G, dtype), state, U)
            new_U = jnp.clip(U + updates, lo, hi).astype(dtype)  # optax may promote under x64
            keep = jnp.asarray(active & ~bad)
            U = jnp.where(keep[:, None], new_U, U)
            state = jax.tree_util.tree_map(functools.partial(_select_rows, keep), new_state, state)
            _append(run, U, J, mae, trig, norm, active, state)
            run.active = active & ~bad
            if on_step is not None:
                on_step(run)
            shown = float(np.mean(J[run.active])) if run.active.any() else float("nan")
            bar.update(1, extra=f"J={shown:.4g}")
    if run.stopped:
        print(f"masctl tune: {run.stopped}", file=sys.stderr)
    run.gradient = {
        **info,
        "seconds_per_eval": float(np.median(run.seconds)) if run.seconds else None,
        "evaluations": len(run.seconds),
        "horizon": spec.scenario.horizon,
        "peak_rss_bytes": peak_rss_bytes(),
    }
    return run


def _fresh(spec: TuneSpec, start: np.ndarray, state) -> TuneRun:
    L, empty = len(spec.lambdas), np.zeros((0, len(spec.lambdas)))
    return TuneRun(
        iterates=start[None].astype(np.float64),
        J=empty,
        mae=empty,
        triggers=empty,
        grad_norm=empty,
        recorded=np.zeros((0, L), bool),
        active=np.ones(L, bool),
        opt_state=[np.asarray(a) for a in jax.tree_util.tree_leaves(state)],
    )


def _append(run: TuneRun, U, J, mae, trig, grad_norm, active, state) -> None:
    """Record one finished step: its estimates, the next iterate and the optimiser state."""
    run.iterates = np.concatenate([run.iterates, np.asarray(U, np.float64)[None]])
    for name, new in (("J", J), ("mae", mae), ("triggers", trig), ("grad_norm", grad_norm)):
        setattr(run, name, np.concatenate([getattr(run, name), np.asarray(new, np.float64)[None]]))
    run.recorded = np.concatenate([run.recorded, active[None]])
    run.opt_state = [np.asarray(a) for a in jax.tree_util.tree_leaves(state)]


def _estimator(spec: TuneSpec, dtype):
    """``estimate(U, step) -> (J, mae, triggers, G)`` (NumPy float64) and its description."""
    L = len(spec.lambdas)
    if spec.estimator == "smoothed":

        def smoothed(U, k):
            out = smoothed_step(spec, np.asarray(U, np.float64), k)
            return out["J"], out["mae"], out["triggers"], out["G"]

        batch = L * 2 * spec.pairs * len(spec.seeds)
        info = {"estimator": "smoothed", "pairs": spec.pairs, "sigma": spec.sigma, "batch": batch}
        return smoothed, info

    from masctl.experiments.tune.objective import compiled_gradient

    compiled, compile_s, memory, _ = compiled_gradient(spec)
    lambdas, temperatures = jnp.asarray(spec.lambdas, dtype), spec.temperatures()

    def relaxed(U, k):
        (_, (J, mae, trig)), G = compiled(U, lambdas, jnp.asarray(temperatures[k], dtype))
        return tuple(np.asarray(a, dtype=np.float64) for a in (J, mae, trig, G))

    info = {
        "estimator": "relaxed",
        "window": spec.window,
        "batch": L * len(spec.seeds),
        "compile_seconds": compile_s,
        **memory,
    }
    return relaxed, info


def _select_rows(keep, new, old):
    """Per lambda row: the new optimiser state where the row is still active."""
    if getattr(new, "ndim", 0) >= 1 and new.shape[:1] == keep.shape:
        return jnp.where(keep.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)
    return new
