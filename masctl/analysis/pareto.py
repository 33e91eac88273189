"""Pareto fronts and hypervolumes of two minimised objectives: the one implementation that
`masctl pareto` (`masctl.analysis.fronts`), `masctl tune` and `masctl search` share.

A point is dominated when another is no worse in both coordinates and strictly better in one;
identical points do not dominate each other. The hypervolume is the area dominated by a point
set inside the box up to a reference point (larger is better); two sets compare by it only
against the same reference point.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

#: The default reference point is this factor times the worst value on each axis.
REFERENCE_MARGIN = 1.1


def _coordinates(x, y, who: str) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"{who}: x and y must be 1-D of equal length, got {x.shape}, {y.shape}")
    if np.isnan(x).any() or np.isnan(y).any():
        raise ValueError(f"{who}: NaN coordinates (drop diverged runs first)")
    return x, y


def pareto_front(x, y) -> np.ndarray:
    """Indices of the non-dominated points minimising both ``x`` and ``y``, sorted by ``x``.

    A point is dominated when another is no worse in both coordinates and strictly better in
    one; identical points do not dominate each other (all copies stay). O(n log n).
    """
    x, y = _coordinates(x, y, "pareto_front")
    order = np.lexsort((y, x))
    keep, best = [], math.inf  # best: the smallest y among points strictly before the group
    i = 0
    while i < len(order):
        j = i
        while j < len(order) and x[order[j]] == x[order[i]] and y[order[j]] == y[order[i]]:
            j += 1
        if y[order[i]] < best:
            keep.extend(order[i:j].tolist())
        best = min(best, y[order[i]])
        i = j
    return np.asarray(keep, dtype=np.int64)


def hypervolume(x, y, ref) -> float:
    """Area dominated by the points ``(x, y)`` (minimisation) and bounded by ``ref = (rx, ry)``.

    Points outside the box ``x < rx, y < ry`` contribute nothing; the points need not be
    non-dominated. Larger is better.
    """
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    rx, ry = map(float, ref)
    inside = (x < rx) & (y < ry)
    x, y = x[inside], y[inside]
    if not len(x):
        return 0.0
    idx = pareto_front(x, y)
    fx, fy = x[idx], y[idx]
    edges = np.append(fx[1:], rx)
    return float(np.sum((edges - fx) * (ry - fy)))


def default_reference(x, y) -> tuple[float, float]:
    """`REFERENCE_MARGIN` times the largest x and y of the (aggregated, non-diverged) points."""
    return (REFERENCE_MARGIN * float(np.max(x)), REFERENCE_MARGIN * float(np.max(y)))


def pareto_ranks(x, y) -> np.ndarray:
    """Non-dominated sorting: rank 0 is `pareto_front`, rank 1 the front of the rest, and so on
    (domination as in `pareto_front`). O(n log n) for two objectives: in (x, y) order, a point's
    rank is the first rank whose latest point does not dominate it."""
    x, y = _coordinates(x, y, "pareto_ranks")
    ranks = np.zeros(len(x), dtype=np.int64)
    lowest: list[float] = []  # per rank: the y of its latest point, the smallest so far
    at_x: list[float] = []  # per rank: the x of that point
    for i in np.lexsort((y, x)).tolist():
        xi, yi = x[i], y[i]
        r = bisect.bisect_left(lowest, yi)  # ranks with a smaller y dominate the point
        while r < len(lowest) and lowest[r] == yi and at_x[r] < xi:
            r += 1
        if r == len(lowest):
            lowest.append(yi)
            at_x.append(xi)
        else:
            lowest[r], at_x[r] = yi, xi
        ranks[i] = r
    return ranks


def hypervolume_improvement(x, y, cand_x, cand_y, ref) -> np.ndarray:
    """What each candidate point alone would add to the hypervolume of the points ``(x, y)``:
    ``hypervolume(points + [c]) - hypervolume(points)`` for every candidate ``c``, vectorised."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    cx, cy = np.asarray(cand_x, np.float64), np.asarray(cand_y, np.float64)
    rx, ry = map(float, ref)
    inside = (x < rx) & (y < ry)
    idx = pareto_front(x[inside], y[inside]) if inside.any() else np.zeros(0, np.int64)
    fx, fy = x[inside][idx], y[inside][idx]
    # Segment j spans [edges[j], edges[j + 1]); there the points dominate every y above level[j].
    edges = np.concatenate([[-np.inf], fx, [rx]])
    level = np.concatenate([[ry], fy])
    lo = np.maximum(cx[:, None], edges[None, :-1])
    width = np.minimum(edges[None, 1:], rx) - lo
    height = np.clip(level[None, :] - cy[:, None], 0.0, None)
    # A segment left of the candidate has width <= 0, one above it height 0: a candidate outside
    # the box adds nothing, as `hypervolume` counts it.
    return np.sum(np.where(width > 0, width * height, 0.0), axis=1)
