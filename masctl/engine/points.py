"""The one points x seeds runner: every caller that simulates parameter points on seeds (sweep
chunks, search generations, tune's smoothed estimator and hard re-simulation, the periodic
match of `masctl reproduce`) lays its runs out and calls the simulator here.

Runs are point-major: run ``k * S + s`` is point ``k`` on seed ``s`` (`layout`). `simulate_runs`
owns the padding (a short batch is filled up to ``pad_to`` runs by repeating its last run, so
every chunk of a sweep has one compiled shape) and hands the device count to
`masctl.engine.runner.simulate_batch`, which shards each call over that many local devices. A run's
noise depends only on its seed, so the results do not depend on the padding, the batch size or
the device count.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def layout(n_points: int, seeds: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point index, seed) of every run of ``n_points`` points on every one of ``seeds``,
    point-major: ``(n_points * S,)`` each."""
    seeds = np.asarray(seeds)
    return np.repeat(np.arange(n_points), len(seeds)), np.tile(seeds, n_points)


def simulate_runs(
    scenario,
    batched: Mapping[str, np.ndarray],
    seeds: np.ndarray,
    *,
    params: Mapping[str, Any] | None = None,
    x64: bool = False,
    devices: int | None = None,
    pad_to: int | None = None,
) -> dict[str, np.ndarray]:
    """The metrics of one run per row of ``batched`` (each ``(R,)`` or ``(R, M)``) and
    ``seeds`` (``(R,)``), padded to ``pad_to`` runs by repeating the last one (the padding's
    rows are dropped from the result)."""
    from masctl.engine.runner import simulate_batch

    n = len(seeds)
    pad = 0 if pad_to is None else pad_to - n
    if pad > 0:
        batched = {
            k: np.concatenate([v, np.repeat(v[-1:], pad, axis=0)]) for k, v in batched.items()
        }
        seeds = np.concatenate([seeds, np.repeat(seeds[-1:], pad)])
    out = simulate_batch(scenario, batched, params=params, seeds=seeds, x64=x64, devices=devices)
    return {k: v[:n] for k, v in out.metrics.items()}


def simulate_points(
    scenario,
    points: Mapping[str, np.ndarray],
    seeds: Sequence[int] | np.ndarray,
    *,
    params: Mapping[str, Any] | None = None,
    x64: bool = False,
    devices: int | None = None,
) -> dict[str, np.ndarray]:
    """The metrics of every point (each entry of ``points`` ``(K,)`` or ``(K, M)``) on every
    one of ``seeds``, in one batch laid out by `layout`: ``(K * S, ...)`` per metric."""
    n_points = len(next(iter(points.values()))) if points else 1
    index, seed = layout(n_points, seeds)
    batched = {k: np.asarray(v)[index] for k, v in points.items()}
    return simulate_runs(scenario, batched, seed, params=params, x64=x64, devices=devices)


def point_major(parts: Sequence[np.ndarray], n_points: int) -> np.ndarray:
    """Runs of several batches of the same points (one per structure or network), each
    point-major over its seeds: every point's runs of every batch together, point-major (the
    one batch itself when there is one)."""
    if len(parts) == 1:
        return np.asarray(parts[0])
    shaped = [np.asarray(p).reshape(n_points, -1, *np.shape(p)[1:]) for p in parts]
    joined = np.concatenate(shaped, axis=1)
    return joined.reshape(-1, *joined.shape[2:])
