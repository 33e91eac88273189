"""``method = "surrogate"`` (the default): Gaussian perturbations of the front, screened by a
quadratic response surface.

Each generation draws `CANDIDATES` perturbed front points per point to evaluate, predicts their
objectives with a ridge-regularised quadratic fit of log x and log y over the unit cube (fitted
on every usable point of the archive), and evaluates the `SCREENED` share chosen greedily by
predicted hypervolume improvement (each pick joins the front before the next is chosen, so picks
spread along it) plus, for the rest, candidates drawn at random: the model steers the search
while it is right, and the random share keeps it honest where the model is wrong (divergence,
the update count's run-to-run jitter, regions it has not seen).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from masctl.analysis.pareto import hypervolume_improvement, pareto_front
from masctl.experiments.search.methods.base import Archive, initial_design, perturb

CANDIDATES = 8
SCREENED = 0.5
RIDGE = 1e-3


def quadratic_features(u: np.ndarray) -> np.ndarray:
    """``[1, u_i, u_i u_j (i <= j)]`` per row: ``1 + d + d (d + 1) / 2`` columns."""
    i, j = np.triu_indices(u.shape[1])
    return np.hstack([np.ones((len(u), 1)), u, u[:, i] * u[:, j]])


def fit_log_quadratic(unit: np.ndarray, objectives: np.ndarray):
    """A ridge fit of ``log(objectives)`` on `quadratic_features`; returns the predictor
    ``u -> objectives`` (``(n, 2)``)."""
    X = quadratic_features(unit)
    gram = X.T @ X + RIDGE * np.eye(X.shape[1])
    coef = np.linalg.solve(gram, X.T @ np.log(np.maximum(objectives, 1e-300)))
    return lambda u: np.exp(quadratic_features(u) @ coef)


def greedy_improvement(
    predicted: np.ndarray, front: np.ndarray, k: int, reference: tuple[float, float]
) -> list[int]:
    """Up to ``k`` rows of ``predicted`` chosen one at a time by the hypervolume they add to
    ``front`` plus the rows already chosen; stops early when no row adds any."""
    fx, fy = front[:, 0], front[:, 1]
    chosen: list[int] = []
    live = np.arange(len(predicted))  # a row's gain only shrinks as the front grows: once 0,
    for _ in range(k):  # it stays 0 and leaves the pool
        gain = hypervolume_improvement(fx, fy, predicted[live, 0], predicted[live, 1], reference)
        live, gain = live[gain > 0.0], gain[gain > 0.0]
        if not len(live):
            break
        best = int(np.argmax(gain))
        chosen.append(int(live[best]))
        fx, fy = np.append(fx, predicted[live[best], 0]), np.append(fy, predicted[live[best], 1])
        keep = pareto_front(fx, fy)
        fx, fy = fx[keep], fy[keep]
        live = np.delete(live, best)
    return chosen


class Surrogate:
    """Front perturbations screened by a response surface (module docstring)."""

    name: ClassVar[str] = "surrogate"

    def ask(self, archive: Archive, n: int, rng: np.random.Generator) -> np.ndarray:
        front = archive.front()
        if not len(front):  # every run so far diverged: screen further
            return initial_design(n, archive.unit.shape[1], rng, skip=len(archive))
        parents = front[rng.integers(len(front), size=CANDIDATES * n)]
        candidates = perturb(archive.unit[parents], len(archive), rng)
        usable = archive.usable
        model = fit_log_quadratic(archive.unit[usable], archive.objectives[usable])
        chosen = greedy_improvement(
            model(candidates), archive.objectives[front], int(SCREENED * n), archive.reference
        )
        rest = np.setdiff1d(np.arange(len(candidates)), chosen)
        fill = rng.permutation(rest)[: n - len(chosen)]
        return candidates[np.concatenate([np.asarray(chosen, np.int64), fill])]
