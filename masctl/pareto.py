"""Pareto fronts and hypervolumes of two minimised objectives: the one implementation that
`masctl pareto` (`masctl.fronts`), `masctl tune` and `masctl search` share.

A point is dominated when another is no worse in both coordinates and strictly better in one;
identical points do not dominate each other. The hypervolume is the area dominated by a point
set inside the box up to a reference point (larger is better); two sets compare by it only
against the same reference point.
"""

from __future__ import annotations

import math

import numpy as np

#: The default reference point is this factor times the worst value on each axis.
REFERENCE_MARGIN = 1.1


def pareto_front(x, y) -> np.ndarray:
    """Indices of the non-dominated points minimising both ``x`` and ``y``, sorted by ``x``.

    A point is dominated when another is no worse in both coordinates and strictly better in
    one; identical points do not dominate each other (all copies stay). O(n log n).
    """
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(
            f"pareto_front: x and y must be 1-D of equal length, got {x.shape}, {y.shape}"
        )
    if np.isnan(x).any() or np.isnan(y).any():
        raise ValueError("pareto_front: NaN coordinates (drop diverged runs first)")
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
