"""Sweep files' data model: the validated `SweepSpec` with its grid `Axis` and `RandomAxis`
objects, the run layout, and the `Design` of a set of points.

A sweep file has the tables ``[scenario]``, ``[parameters]``, ``[grid]``, ``[random]`` and
``[run]`` (docs/sweeps.md), read by `masctl.experiments.sweep.parse`. The design
(`masctl.experiments.sweep.design`) is the Cartesian product of the grid axes (file order, the
last axis varying fastest) crossed with the random samples (inner), so point
``p = g * samples + r``; each point is replicated over ``seeds`` noise seeds, run
``r = p * seeds + k`` with seed ``base_seed + k`` (common random numbers: replicate k of every
point sees the same noise).

A search file (docs/search.md) has ``[search]`` instead of ``[grid]`` and ``[random]``: its axes
are checked as random axes, its other keys by `masctl.experiments.search.spec`, and its points
come from the search (`SweepSpec.design_values`).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from masctl import mechanisms
from masctl.base.config import ConfigError
from masctl.experiments.sweep import structure
from masctl.experiments.sweep.sobol import sobol_at
from masctl.experiments.sweep.structure import StructureAxis
from masctl.model.scenario import Scenario

if TYPE_CHECKING:
    from masctl.experiments.sweep.design import Design


class SweepError(ConfigError):
    """A sweep file, design or results directory that masctl refuses."""


CATEGORICAL = {"trigger": mechanisms.TRIGGERS, "observer": (True, False)}


@dataclass(frozen=True)
class Axis:
    """One swept quantity: a parameter (all agents, or one agent when ``agent`` is set, 1-based),
    a whole per-agent vector (``vector``), or a categorical ``trigger`` / ``observer``.

    A ``trigger`` axis may carry ``branches``: per trigger value, its own sub-grid of parameter
    axes (``[grid.trigger.periodic]`` ...), so that each mechanism is swept over its own
    parameters; the axis then has one position per point of every sub-grid."""

    key: str
    name: str
    values: tuple
    agent: int | None = None
    vector: bool = False
    branches: tuple[tuple[Axis, ...], ...] = ()

    @property
    def size(self) -> int:
        """Positions along this axis (the grid is the product of the axes' sizes)."""
        if self.branches:
            return sum(math.prod(len(a.values) for a in sub) for sub in self.branches)
        return len(self.values)

    def columns(self, n_agents: int) -> list[str]:
        """Results-table column names of this axis (a branched axis: then its sub-axes')."""
        if self.vector:
            return [f"{self.name}[{i}]" for i in range(1, n_agents + 1)]
        out = [self.key]
        for sub in self.branches:
            out += [c for a in sub for c in a.columns(n_agents) if c not in out]
        return out


@dataclass(frozen=True)
class RandomAxis:
    """A continuous axis of the random design, uniform on [low, high) or log-uniform."""

    key: str
    name: str
    low: float
    high: float
    log: bool = False
    agent: int | None = None
    #: A random axis is one number per point, never a whole per-agent vector.
    vector: ClassVar[bool] = False

    def columns(self, n_agents: int) -> list[str]:
        """Results-table column names of this axis: its key."""
        return [self.key]

    def scale(self, u: np.ndarray) -> np.ndarray:
        if self.log:
            value = np.exp(np.log(self.low) + u * (np.log(self.high) - np.log(self.low)))
        else:
            value = self.low + u * (self.high - self.low)
        return np.clip(value, self.low, self.high)  # rounding must not leave [low, high]

    def unit(self, value: np.ndarray) -> np.ndarray:
        """The inverse of `scale`: a value's position in the unit interval (outside [0, 1] for
        a value outside [low, high]; NaN for a value <= 0 on a log axis)."""
        value = np.asarray(value, np.float64)
        if self.log:
            with np.errstate(divide="ignore", invalid="ignore"):
                return (np.log(value) - np.log(self.low)) / (np.log(self.high) - np.log(self.low))
        return (value - self.low) / (self.high - self.low)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: scenario, fixed parameters, grid axes, random design and seeds."""

    source: str
    text: str
    scenario: Scenario
    base_params: dict = field(compare=False)
    grid: tuple[Axis, ...] = ()
    random_axes: tuple[RandomAxis, ...] = ()
    samples: int = 0
    method: str = "sobol"
    random_seed: int = 0
    skip: int = 0
    seeds: int = 1
    base_seed: int = 0
    #: A search file's ``[search]`` table without its axes (which are ``random_axes``), checked
    #: by `masctl.experiments.search.spec`; None for a sweep file.
    search: dict | None = field(default=None, compare=False)
    #: ``[random] scramble``: Sobol points scrambled from ``random_seed``
    #: (`masctl.experiments.sweep.sobol`).
    scramble: bool = False
    #: ``[structure]``: axes over the network, faults, mode starts and initial states
    #: (`masctl.experiments.sweep.structure`), crossed outermost with the gain points.
    structure: tuple[StructureAxis, ...] = ()
    #: The ``[parameters]`` entries as given, ``(name, agent or None, value)`` in file order: a
    #: structure's fixed parameters are its scenario's defaults with these on top.
    fixed: tuple[tuple[str, int | None, Any], ...] = field(default=(), compare=False)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def n_grid(self) -> int:
        return math.prod(axis.size for axis in self.grid)

    @property
    def n_gain_points(self) -> int:
        """Points of ``[grid]`` x ``[random]``: what every structure runs."""
        self._not_a_search()
        return self.n_grid * max(self.samples, 1)

    @property
    def n_structures(self) -> int:
        return structure.size(self.structure)

    @property
    def n_points(self) -> int:
        return self.n_structures * self.n_gain_points

    def _not_a_search(self) -> None:
        if self.search is not None:
            raise SweepError(
                f"{self.source}: a search file ([search] table): its points come from the "
                f"search; run it with masctl search {self.source} --out DIR"
            )

    @property
    def n_runs(self) -> int:
        return self.n_points * self.seeds

    def columns(self) -> list[str]:
        """The swept columns of the results table: structure, then grid and random in file
        order."""
        M = self.scenario.n_agents
        out = structure.columns(self.structure) + [c for axis in self.grid for c in axis.columns(M)]
        return out + [axis.key for axis in self.random_axes]

    def unit_samples(self, index: np.ndarray | None = None) -> np.ndarray:
        """Rows ``index`` (default: all) of the random design in the unit cube,
        ``(len(index), n_random_axes)``; only the rows asked for (and, for ``uniform``, the span
        between the smallest and the largest) are generated."""
        d = len(self.random_axes)
        if not self.samples:
            return np.zeros((1, 0))
        index = np.arange(self.samples) if index is None else np.asarray(index, np.int64)
        if self.method == "sobol":
            return sobol_at(self.skip + index, d, scramble=self.scramble, seed=self.random_seed)
        if not index.size:
            return np.zeros((0, d))
        lo, hi = int(index.min()), int(index.max()) + 1
        bits = np.random.PCG64(self.random_seed)  # what default_rng(seed) uses
        bits.advance((self.skip + lo) * d)  # one 64-bit draw per double
        return np.random.Generator(bits).random((hi - lo, d))[index - lo]

    def design(self, points: np.ndarray | None = None) -> Design:
        """Swept values of the given point ids (default: all), as table columns and as batched
        simulator parameters."""
        self._not_a_search()
        points = np.arange(self.n_points) if points is None else np.asarray(points, np.int64)
        from masctl.experiments.sweep.design import expand_design

        if not self.structure:
            return expand_design(self, points)
        design = expand_design(self, points % self.n_gain_points)
        columns = structure.column_values(self.structure, points // self.n_gain_points)
        design.columns = {**columns, **design.columns}
        return design

    def scenario_of(self, s: int) -> Scenario:
        """The scenario of structure point ``s`` (the sweep's own without ``[structure]``)."""
        if not self.structure:
            return self.scenario
        return structure.scenario_at(self.scenario, self.structure, s, self.source)

    def params_of(self, s: int) -> dict:
        """The fixed parameters of structure point ``s``: its scenario's defaults (known
        bounds from its faults) with the file's ``[parameters]`` on top."""
        return self.setting(s)[1]

    def setting(self, s: int) -> tuple[Scenario, dict]:
        """Structure point ``s``'s scenario and fixed parameters (`scenario_of`, `params_of`),
        the scenario built once."""
        if not self.structure:
            return self.scenario, self.base_params
        scenario = self.scenario_of(s)
        return scenario, with_fixed(scenario.default_params(), self.fixed, scenario.n_agents)

    def design_values(self, values: np.ndarray) -> Design:
        """The design of explicit values of the random axes, ``(P, n_random_axes)`` in axis
        order, on top of the base parameters (no grid): a search's points."""
        values = np.asarray(values, np.float64).reshape(-1, len(self.random_axes))
        from masctl.experiments.sweep.design import expand_design

        return expand_design(self, np.arange(len(values)), values)

    def runs(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run ids ``start .. stop-1`` with their point ids and seeds."""
        run = np.arange(start, stop, dtype=np.int64)
        return run, run // self.seeds, self.base_seed + run % self.seeds


def with_fixed(base: dict, fixed: Sequence[tuple[str, int | None, Any]], n_agents: int) -> dict:
    """``base`` (a parameter dict) with the file's ``[parameters]`` entries ``(name, agent or
    None, value)`` written in, in order: a whole value, or one agent's (1-based) in the
    ``n_agents`` vector."""
    for name, agent, value in fixed:
        if agent is None:
            base[name] = value
        else:
            vector = np.array(np.broadcast_to(base[name], (n_agents,)), np.float64)
            vector[agent - 1] = value
            base[name] = vector
    return base
