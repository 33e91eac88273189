"""The row of `masctl reproduce` beside Table 2: the periodic sampling that matches ST's accuracy.

`match_periodic` finds the whole-step sampling period (docs/model.md §4.3) whose follower-1 MAE,
averaged over the same seeds as the designs, is closest to a target (ST's mean). The search is
batched: one call over `COARSE_STEPS` periods x seeds, then one call over every whole step
between the best coarse period's neighbours; a period with a diverged seed is left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from masctl.mechanisms import code_of

#: Row name of the matched periodic sampling in ``table2.csv`` / ``table2.md``.
NAME = "periodic-matched"

#: Periods of the first search call, in steps; with 8 seeds they fill one call of 64 runs.
COARSE_STEPS = (1, 2, 3, 4, 6, 8, 12, 16)


@dataclass
class PeriodicMatch:
    """The matched period (``steps``, ``period`` in s), its metrics (``(seeds, M)`` arrays) and
    every period tried with its mean follower-1 MAE (NaN where a seed diverged)."""

    steps: int
    period: float
    metrics: dict[str, np.ndarray]
    target: float
    tried: dict[int, float]


def match_periodic(
    scenario, params, seeds: np.ndarray, target: float, x64: bool = False
) -> PeriodicMatch:
    """The whole-step period whose follower-1 MAE (mean over ``seeds``) is closest to
    ``target``, searched over `COARSE_STEPS` and then every step between the best one's
    neighbours (two `masctl.simulate_batch` calls at most)."""
    runs: dict[int, dict[str, np.ndarray]] = {}
    _simulate(scenario, params, seeds, COARSE_STEPS, x64, runs)
    best = _closest(runs, target)
    i = COARSE_STEPS.index(best)
    low = COARSE_STEPS[max(i - 1, 0)]
    high = COARSE_STEPS[min(i + 1, len(COARSE_STEPS) - 1)]
    finer = tuple(k for k in range(low + 1, high) if k not in runs)
    if finer:
        _simulate(scenario, params, seeds, finer, x64, runs)
        best = _closest(runs, target)
    tried = {k: _mean_mae(m) for k, m in sorted(runs.items())}
    return PeriodicMatch(best, best * scenario.dt, runs[best], target, tried)


def _simulate(scenario, params, seeds, steps, x64, runs) -> None:
    from masctl.engine.points import simulate_points

    n = len(seeds)
    period = np.asarray(steps, np.float64) * scenario.dt
    points = {
        "mechanism": np.full(len(period), float(code_of("periodic"))),
        "trigger_period": period,
    }
    metrics = simulate_points(scenario, points, seeds, params=params, x64=x64)
    for j, k in enumerate(steps):
        rows = slice(j * n, (j + 1) * n)
        runs[k] = {
            name: np.asarray(value[rows], dtype=bool if name == "diverged" else np.float64)
            for name, value in metrics.items()
        }


def _mean_mae(metrics: dict[str, np.ndarray]) -> float:
    if metrics["diverged"].any():
        return float("nan")
    return float(metrics["mae"][:, 0].mean())


def _closest(runs: dict[int, dict[str, np.ndarray]], target: float) -> int:
    """The period with the MAE closest to ``target`` (the shorter period on a tie)."""
    gaps = {k: abs(_mean_mae(m) - target) for k, m in runs.items()}
    finite = [k for k in sorted(gaps) if np.isfinite(gaps[k])]
    if not finite:
        raise ValueError("every periodic sampling period tried diverged")
    return min(finite, key=lambda k: gaps[k])
