"""What every search method shares: the archive it proposes from, the initial design, and the
Gaussian step of the perturbation methods.

A method is stateless: `ask` sees the archive of every point evaluated so far (unit-cube
coordinates and objectives, rebuilt from the results table) and a generator seeded from the
search's seed and the generation, and returns the next points. A search resumed from its
results therefore proposes exactly what an uninterrupted one does, and one with a larger budget
continues one with a smaller (nothing depends on the budget).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from masctl.analysis.pareto import pareto_front
from masctl.experiments.sweep.sobol import MAX_DIMENSIONS, sobol


@dataclass(frozen=True)
class Archive:
    """Every evaluated point in point order: ``unit`` ``(P, d)`` coordinates in the unit cube
    of the axes, ``objectives`` ``(P, 2)`` (x, y) aggregated over the seeds (inf where every seed
    diverged), and the hypervolume reference point."""

    unit: np.ndarray
    objectives: np.ndarray
    reference: tuple[float, float]

    def __len__(self) -> int:
        return len(self.unit)

    @property
    def usable(self) -> np.ndarray:
        """Points a method may build on: finite objectives and inside the box (the base point
        may lie outside it)."""
        inside = np.all((self.unit >= 0.0) & (self.unit <= 1.0), axis=1)
        return inside & np.all(np.isfinite(self.objectives), axis=1)

    def front(self) -> np.ndarray:
        """Indices of the non-dominated usable points inside the reference box (all
        non-dominated usable points when none is inside it), sorted by x."""
        F = self.objectives
        usable = self.usable
        inside = usable & (F[:, 0] < self.reference[0]) & (F[:, 1] < self.reference[1])
        idx = np.flatnonzero(inside if inside.any() else usable)
        return idx[pareto_front(F[idx, 0], F[idx, 1])] if len(idx) else idx


class Method(Protocol):
    """A search method: ``ask(archive, n, rng)`` returns ``(n, d)`` points in the unit cube."""

    name: ClassVar[str]

    def ask(self, archive: Archive, n: int, rng: np.random.Generator) -> np.ndarray: ...


def initial_design(n: int, d: int, rng: np.random.Generator, skip: int = 0) -> np.ndarray:
    """``n`` space-filling points of the unit cube: Sobol points ``skip ..`` shifted by one
    uniform vector modulo 1 (a Cranley-Patterson rotation, so that each search seed screens
    different points), or uniform points beyond Sobol's `MAX_DIMENSIONS`."""
    if d > MAX_DIMENSIONS:
        return rng.random((n, d))
    return (sobol(n, d, skip) + rng.random(d)) % 1.0


#: The Gaussian step's scale (unit-cube units) is ``STEP_START * sqrt(STEP_POINTS / points)``
#: clipped to [STEP_END, STEP_START], where ``points`` counts the evaluated points, times a
#: log-uniform factor in [1/e, e] drawn per child: wide steps while the front is found, fine
#: ones when it is refined, and never a function of the budget.
STEP_START, STEP_END, STEP_POINTS = 0.15, 0.005, 256


def step_scale(points: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Per-child Gaussian step scales, ``(n, 1)``."""
    centre = np.clip(STEP_START * np.sqrt(STEP_POINTS / max(points, 1)), STEP_END, STEP_START)
    return centre * np.exp(rng.uniform(-1.0, 1.0, size=(n, 1)))


def perturb(parents: np.ndarray, points: int, rng: np.random.Generator) -> np.ndarray:
    """Each parent plus an isotropic Gaussian step of `step_scale`, clipped to the unit cube
    (so that a coordinate whose best value is a bound reaches it exactly)."""
    scale = step_scale(points, len(parents), rng)
    return np.clip(parents + scale * rng.standard_normal(parents.shape), 0.0, 1.0)
