"""``method = "nsga2"``: NSGA-II (Deb et al. 2002) over the archive.

The population of each generation is the best points of the whole archive by non-dominated rank,
then crowding distance (an archive-elitist NSGA-II: nothing evaluated is forgotten); parents are
drawn by binary tournament on (rank, crowding), paired by simulated binary crossover (SBX) and
changed by polynomial mutation, the distribution indices and rates of the original paper.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from masctl.analysis.pareto import pareto_ranks
from masctl.experiments.search.methods.base import Archive, initial_design

#: SBX: pair crossover probability, per-coordinate exchange probability, distribution index.
CROSSOVER, EXCHANGE, ETA_CROSSOVER = 0.9, 0.5, 15.0
#: Polynomial mutation: distribution index (the rate is 1 / d per coordinate).
ETA_MUTATION = 20.0


def crowding_distance(F: np.ndarray) -> np.ndarray:
    """NSGA-II's crowding distance of points of one rank (objectives scaled by their range;
    the extremes of each objective get inf)."""
    out = np.zeros(len(F))
    for k in range(F.shape[1]):
        order = np.argsort(F[:, k], kind="stable")
        v = F[order, k]
        span = v[-1] - v[0]
        out[order[[0, -1]]] = np.inf
        if len(F) > 2 and span > 0:
            out[order[1:-1]] += (v[2:] - v[:-2]) / span
    return out


def sbx(a: np.ndarray, b: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One child of each pair of rows of ``a`` and ``b`` by simulated binary crossover."""
    u = rng.random(a.shape)
    e = 1.0 / (ETA_CROSSOVER + 1.0)
    beta = np.where(u <= 0.5, (2.0 * u) ** e, (0.5 / (1.0 - u)) ** e)
    first = 0.5 * ((1.0 + beta) * a + (1.0 - beta) * b)
    second = 0.5 * ((1.0 - beta) * a + (1.0 + beta) * b)
    child = np.where(rng.random(a.shape) < 0.5, first, second)
    exchange = (rng.random(a.shape) < EXCHANGE) & (rng.random((len(a), 1)) < CROSSOVER)
    return np.where(exchange, child, a)


def polynomial_mutation(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Polynomial mutation of each coordinate with probability 1 / d, clipped to [0, 1]."""
    u = rng.random(x.shape)
    e = 1.0 / (ETA_MUTATION + 1.0)
    delta = np.where(u < 0.5, (2.0 * u) ** e - 1.0, 1.0 - (2.0 * (1.0 - u)) ** e)
    mutate = rng.random(x.shape) < 1.0 / x.shape[1]
    return np.clip(x + np.where(mutate, delta, 0.0), 0.0, 1.0)


class NSGA2:
    """Archive-elitist NSGA-II with SBX and polynomial mutation (module docstring)."""

    name: ClassVar[str] = "nsga2"

    def ask(self, archive: Archive, n: int, rng: np.random.Generator) -> np.ndarray:
        usable = np.flatnonzero(archive.usable)
        if not len(usable):  # every run so far diverged: screen further
            return initial_design(n, archive.unit.shape[1], rng, skip=len(archive))
        F = archive.objectives[usable] / np.asarray(archive.reference)
        rank = pareto_ranks(F[:, 0], F[:, 1])
        crowd = np.zeros(len(usable))
        for r in np.unique(rank):
            members = np.flatnonzero(rank == r)
            crowd[members] = crowding_distance(F[members])
        order = np.lexsort((-crowd, rank))[: max(n, 2)]  # the population, best first
        # binary tournaments: of two population members the earlier (better) one wins
        winners = rng.integers(len(order), size=(2, 2, n)).min(axis=1)
        unit = archive.unit[usable[order]]
        return polynomial_mutation(sbx(unit[winners[0]], unit[winners[1]], rng), rng)
