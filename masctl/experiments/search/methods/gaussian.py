"""``method = "gaussian"``: Gaussian perturbations of the current front, with no model."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from masctl.experiments.search.methods.base import Archive, initial_design, perturb


class Gaussian:
    """Each new point is a front point chosen uniformly, plus a Gaussian step
    (`masctl.experiments.search.methods.base.perturb`)."""

    name: ClassVar[str] = "gaussian"

    def ask(self, archive: Archive, n: int, rng: np.random.Generator) -> np.ndarray:
        front = archive.front()
        if not len(front):  # every run so far diverged: screen further
            return initial_design(n, archive.unit.shape[1], rng, skip=len(archive))
        parents = front[rng.integers(len(front), size=n)]
        return perturb(archive.unit[parents], len(archive), rng)
