"""Sweep files (TOML): parsing, validation before anything runs, and design expansion.

A sweep file has the tables ``[scenario]``, ``[parameters]``, ``[grid]``, ``[random]`` and
``[run]`` (docs/sweeps.md). Every problem is a `SweepError` naming the file, the key and what is
allowed. The design is the Cartesian product of the grid axes (file order, the last axis
varying fastest) crossed with the random samples (inner), so point ``p = g * samples + r``; each
point is replicated over ``seeds`` noise seeds, run ``r = p * seeds + k`` with seed
``base_seed + k`` (common random numbers: replicate k of every point sees the same noise).

A search file (docs/search.md) has ``[search]`` instead of ``[grid]`` and ``[random]``: its axes
are checked here as random axes, its other keys by `masctl.search.spec`, and its points come from
the search (`SweepSpec.design_values`).
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from masctl.config import Checker, ConfigError, parse_toml, read_toml
from masctl.paper import mechanism_H
from masctl.params import ParameterError, check_value, spec_of
from masctl.scenario import Scenario, ScenarioError, scenario_from_mapping
from masctl.sweep.sobol import MAX_DIMENSIONS, sobol


class SweepError(ConfigError):
    """A sweep file, design or results directory that masctl refuses."""


TABLES = ("scenario", "parameters", "grid", "random", "run", "search")
AXIS_FORMS = ("values", "linspace", "logspace")
RANDOM_KEYS = ("samples", "method", "seed", "skip", "axes")
RANDOM_AXIS_KEYS = ("low", "high", "log")
RUN_KEYS = ("seeds", "base_seed")
CATEGORICAL = {"trigger": ("FT", "RT", "ST"), "observer": (True, False)}
_AGENT = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*)\[(?P<agent>\d+)\]$")


@dataclass(frozen=True)
class Axis:
    """One swept quantity: a parameter (all agents, or one agent when ``agent`` is set, 1-based),
    a whole per-agent vector (``vector``), or a categorical ``trigger`` / ``observer``."""

    key: str
    name: str
    values: tuple
    agent: int | None = None
    vector: bool = False

    def columns(self, n_agents: int) -> list[str]:
        """Results-table column names of this axis."""
        if self.vector:
            return [f"{self.name}[{i}]" for i in range(1, n_agents + 1)]
        return [self.key]


@dataclass(frozen=True)
class RandomAxis:
    """A continuous axis of the random design, uniform on [low, high) or log-uniform."""

    key: str
    name: str
    low: float
    high: float
    log: bool = False
    agent: int | None = None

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
    #: by `masctl.search.spec`; None for a sweep file.
    search: dict | None = field(default=None, compare=False)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def n_grid(self) -> int:
        return math.prod(len(axis.values) for axis in self.grid)

    @property
    def n_points(self) -> int:
        self._not_a_search()
        return self.n_grid * max(self.samples, 1)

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
        """The swept columns of the results table, in file order (grid, then random)."""
        M = self.scenario.n_agents
        out = [c for axis in self.grid for c in axis.columns(M)]
        return out + [axis.key for axis in self.random_axes]

    def unit_samples(self) -> np.ndarray:
        """The random design in the unit cube, ``(samples, n_random_axes)``."""
        d = len(self.random_axes)
        if not self.samples:
            return np.zeros((1, 0))
        if self.method == "sobol":
            return sobol(self.samples, d, self.skip)
        rng = np.random.default_rng(self.random_seed)
        return rng.random((self.skip + self.samples, d))[self.skip :]

    def design(self, points: np.ndarray | None = None) -> Design:
        """Swept values of the given point ids (default: all), as table columns and as batched
        simulator parameters."""
        self._not_a_search()
        points = np.arange(self.n_points) if points is None else np.asarray(points, np.int64)
        return _design(self, points)

    def design_values(self, values: np.ndarray) -> Design:
        """The design of explicit values of the random axes, ``(P, n_random_axes)`` in axis
        order, on top of the base parameters (no grid): a search's points."""
        values = np.asarray(values, np.float64).reshape(-1, len(self.random_axes))
        return _design(self, np.arange(len(values)), values)

    def runs(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run ids ``start .. stop-1`` with their point ids and seeds."""
        run = np.arange(start, stop, dtype=np.int64)
        return run, run // self.seeds, self.base_seed + run % self.seeds


@dataclass
class Design:
    """Columns for the results table (``columns``, values as written) and the simulator's
    batched parameters (``batched``: name -> ``(P,)`` or ``(P, M)``) for a set of points."""

    columns: dict[str, np.ndarray]
    batched: dict[str, np.ndarray]


def _design(spec: SweepSpec, points: np.ndarray, random_values: np.ndarray | None = None) -> Design:
    M = spec.scenario.n_agents
    n_samples = max(spec.samples, 1)
    grid_index, sample_index = points // n_samples, points % n_samples
    sizes = [len(axis.values) for axis in spec.grid]
    columns: dict[str, np.ndarray] = {}
    batched: dict[str, np.ndarray] = {}
    trigger = None

    def set_value(name: str, agent: int | None, values: np.ndarray) -> None:
        if agent is None and values.ndim == 1:
            if name in batched and batched[name].ndim == 2:  # a per-agent axis came first
                batched[name][:, :] = values[:, None]
            else:
                batched[name] = values.astype(np.float64)
            return
        if name not in batched or batched[name].ndim == 1:
            base = batched.get(name)
            if base is None:
                full = np.broadcast_to(spec.base_params[name], (M,))
                batched[name] = np.tile(full, (len(points), 1)).astype(np.float64)
            else:
                batched[name] = np.repeat(base[:, None], M, axis=1).astype(np.float64)
        if agent is None:
            batched[name][:, :] = values
        else:
            batched[name][:, agent - 1] = values

    remainder = grid_index.copy()
    digits = []
    for size in reversed(sizes):  # mixed-radix digits, the last axis fastest
        digits.append(remainder % size)
        remainder //= size
    digits.reverse()
    for axis, digit in zip(spec.grid, digits):
        if axis.name == "trigger":
            trigger = np.asarray(axis.values, dtype=object)[digit]
            columns[axis.key] = trigger
            continue
        values = np.asarray(axis.values, dtype=np.float64)[digit]
        if axis.vector:
            for i in range(M):
                columns[f"{axis.name}[{i + 1}]"] = values[:, i]
        else:
            columns[axis.key] = values
        set_value(axis.name, axis.agent, values)
    if spec.random_axes:
        if random_values is None:
            unit = spec.unit_samples()[sample_index]
            random_values = np.stack(
                [a.scale(unit[:, j]) for j, a in enumerate(spec.random_axes)], axis=1
            )
        for j, random_axis in enumerate(spec.random_axes):
            columns[random_axis.key] = random_values[:, j]
            set_value(random_axis.name, random_axis.agent, random_values[:, j])
    if trigger is not None:  # FT / RT fix H, ST keeps the point's H (swept or fixed)
        H = batched.get("H")
        H = (
            np.broadcast_to(spec.base_params["H"], (len(points),)).astype(np.float64)
            if H is None
            else H.copy()
        )
        fixed = {m: mechanism_H(m) for m in ("FT", "RT")}
        for mech, value in fixed.items():
            mask = trigger == mech
            if H.ndim == 2:
                H[mask, :] = value
            else:
                H[mask] = value
        batched["H"] = H
    return Design(columns, batched)


# --- parsing and validation -------------------------------------------------------------------


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file; raises `SweepError` naming the file and the key."""
    text, doc = read_toml(path, SweepError, "sweep file")
    return _Parser(str(path)).parse(doc, text)


def parse_sweep(text: str, source: str = "<string>") -> SweepSpec:
    """Validate sweep-file text (TOML) into a `SweepSpec`; ``source`` names it in errors."""
    return _Parser(source).parse(parse_toml(text, source, SweepError), text)


class _Parser(Checker):
    def __init__(self, source: str):
        super().__init__(source, SweepError)

    def parse(self, doc: Mapping, text: str) -> SweepSpec:
        for key in doc:
            if key not in TABLES:
                self.fail(key, f"unknown table; allowed: {', '.join(f'[{t}]' for t in TABLES)}")
        try:
            scenario = scenario_from_mapping(self.table(doc, "scenario"))
        except (ScenarioError, ParameterError, TypeError) as err:
            self.fail("[scenario]", str(err))
        self.M, self.n = scenario.n_agents, scenario.n_states
        base = scenario.default_params()
        for name, value in self.table(doc, "parameters").items():
            key = f"[parameters] {name}"
            base_name, agent = self.param_name(key, name)
            checked = self.check(key, base_name, value, agent)
            if agent is None:
                base[base_name] = checked
            else:
                vector = np.array(np.broadcast_to(base[base_name], (self.M,)), np.float64)
                vector[agent - 1] = checked
                base[base_name] = vector
        grid = tuple(
            self.grid_axis(f"[grid] {key}", key, value)
            for key, value in self.table(doc, "grid").items()
        )
        random = self.table(doc, "random")
        for key in random:
            if key not in RANDOM_KEYS:
                self.fail(f"[random] {key}", f"unknown key; allowed: {', '.join(RANDOM_KEYS)}")
        axes: tuple[RandomAxis, ...] = ()
        samples, method, rseed, skip = 0, "sobol", 0, 0
        if random:
            samples = self.integer("[random] samples", random.get("samples"), 1)
            method = random.get("method", "sobol")
            if method not in ("sobol", "uniform"):
                self.fail("[random] method", f"{method!r}; allowed: 'sobol', 'uniform'")
            rseed = self.integer("[random] seed", random.get("seed", 0), 0)
            skip = self.integer("[random] skip", random.get("skip", 0), 0)
            axes = self.random_axes("[random]", random.get("axes"))
            if method == "sobol" and len(axes) > MAX_DIMENSIONS:
                self.fail(
                    "[random] axes",
                    f"{len(axes)} axes; Sobol supports at most "
                    f"{MAX_DIMENSIONS} (use method = 'uniform')",
                )
        search = None
        if "search" in doc:
            for table_name in ("grid", "random"):
                if table_name in doc:
                    self.fail(
                        f"[{table_name}]",
                        "a search file has [search] instead of [grid] and [random]",
                    )
            search = dict(self.table(doc, "search"))
            axes = self.random_axes("[search]", search.pop("axes", None))
        self.no_conflicts(grid, axes, "[random] axes" if search is None else "[search] axes")
        run = self.table(doc, "run")
        for key in run:
            if key not in RUN_KEYS:
                self.fail(f"[run] {key}", f"unknown key; allowed: {', '.join(RUN_KEYS)}")
        seeds = self.integer("[run] seeds", run.get("seeds", 1), 1)
        base_seed = self.integer("[run] base_seed", run.get("base_seed", 0), 0)
        if base_seed + seeds > 2**32:
            self.fail("[run] base_seed", "base_seed + seeds must stay below 2**32")
        return SweepSpec(
            self.source,
            text,
            scenario,
            base,
            grid,
            axes,
            samples,
            method,
            rseed,
            skip,
            seeds,
            base_seed,
            search,
        )

    def random_axes(self, where: str, table: Any) -> tuple[RandomAxis, ...]:
        """The ``axes`` table of ``[random]`` or ``[search]``: at least one continuous axis."""
        if not isinstance(table, dict) or not table:
            self.fail(
                f"{where} axes",
                "needs at least one axis, e.g. axes = { c1 = "
                "{ low = 5.0, high = 30.0, log = true } }",
            )
        return tuple(self.random_axis(f"{where} axes.{k}", k, v) for k, v in table.items())

    def check(self, key: str, name: str, value: Any, agent: int | None = None) -> np.ndarray:
        try:
            if agent is not None:
                if isinstance(value, list):
                    self.fail(key, "one agent's value must be a number")
                probe = np.asarray(np.broadcast_to(value, (self.M,)), dtype=np.float64)
                check_value(name, probe, self.M, self.n)
                return np.asarray(value, dtype=np.float64)
            return check_value(name, value, self.M, self.n)
        except (ParameterError, TypeError, ValueError) as err:
            if isinstance(err, SweepError):
                raise
            self.fail(key, str(err))

    def param_name(self, key: str, name: str) -> tuple[str, int | None]:
        """Split ``name[agent]``; check the name and the agent index (1..M)."""
        match = _AGENT.match(name)
        base, agent = (match["name"], int(match["agent"])) if match else (name, None)
        try:
            spec_of(base, self.n)
        except ParameterError as err:
            self.fail(key, str(err))
        if agent is not None and not 1 <= agent <= self.M:
            self.fail(key, f"agent {agent}; allowed: 1..{self.M} (agents are numbered from 1)")
        return base, agent

    def grid_axis(self, key: str, name: str, value: Any) -> Axis:
        if isinstance(value, list):
            value = {"values": value}
        if not isinstance(value, dict):
            self.fail(
                key,
                "an axis is a table with one of values = [...], linspace = [lo, hi, "
                "n], logspace = [lo, hi, n]",
            )
        forms = [k for k in value if k in AXIS_FORMS]
        unknown = [k for k in value if k not in AXIS_FORMS]
        if unknown:
            self.fail(f"{key}.{unknown[0]}", f"unknown key; allowed: {', '.join(AXIS_FORMS)}")
        if len(forms) != 1:
            self.fail(key, f"give exactly one of {', '.join(AXIS_FORMS)}")
        form = forms[0]
        if name in CATEGORICAL:
            return self.categorical_axis(f"{key}.{form}", name, form, value[form])
        base, agent = self.param_name(key, name)
        if form == "values":
            raw = value["values"]
            if not isinstance(raw, list) or not raw:
                self.fail(f"{key}.values", "empty axis; allowed: a non-empty list of values")
            vector = any(isinstance(v, list) for v in raw)
            if vector and agent is not None:
                self.fail(f"{key}.values", "a per-agent axis name[i] takes numbers, not lists")
            checked = [self.check(f"{key}.values", base, v, agent) for v in raw]
            if vector and any(np.ndim(v) != 1 for v in checked):
                self.fail(
                    f"{key}.values",
                    f"mix of scalars and vectors; give every value as a list of {self.M} numbers",
                )
            values = tuple(tuple(float(x) for x in v) if vector else float(v) for v in checked)
            return Axis(name, base, values, agent, vector)
        spaced = self.spaced(f"{key}.{form}", form, value[form])
        for v in (spaced[0], spaced[-1]):
            self.check(f"{key}.{form}", base, float(v), agent)
        return Axis(name, base, tuple(float(v) for v in spaced), agent)

    def spaced(self, key: str, form: str, raw: Any) -> np.ndarray:
        if (
            not isinstance(raw, list)
            or len(raw) != 3
            or any(isinstance(x, bool) or not isinstance(x, int | float) for x in raw)
        ):
            self.fail(
                key, f"{raw!r}; allowed: [lo, hi, n] with numbers lo < hi and an integer n >= 1"
            )
        lo, hi, n = raw
        if not isinstance(n, int) or n < 1:
            self.fail(key, f"n = {n!r}: empty axis; allowed: an integer n >= 1")
        if (
            not (math.isfinite(lo) and math.isfinite(hi))
            or (n > 1 and not lo < hi)
            or (n == 1 and lo > hi)
        ):
            self.fail(key, f"bad bounds lo = {lo}, hi = {hi}; allowed: finite lo < hi")
        if form == "logspace":
            if lo <= 0:
                self.fail(
                    key,
                    f"bad bounds lo = {lo}: logspace takes values (not exponents) "
                    f"and needs 0 < lo < hi",
                )
            return np.geomspace(lo, hi, n) if n > 1 else np.asarray([float(lo)])
        return np.linspace(lo, hi, n)

    def categorical_axis(self, key: str, name: str, form: str, raw: Any) -> Axis:
        allowed = CATEGORICAL[name]
        shown = ", ".join(repr(a) if isinstance(a, str) else str(a).lower() for a in allowed)
        if form != "values":
            self.fail(key, f"{name} is categorical; allowed: values = [{shown}]")
        if not isinstance(raw, list) or not raw:
            self.fail(key, f"empty axis; allowed: a non-empty subset of [{shown}]")
        values = []
        for v in raw:
            if name == "trigger":
                ok = isinstance(v, str) and v.upper() in allowed
                v = v.upper() if ok else v
            else:
                ok = isinstance(v, bool) or v in (0, 1)
                v = float(v) if ok else v
            if not ok:
                self.fail(key, f"{v!r}; allowed: {shown}")
            values.append(v)
        if len(set(values)) != len(values):
            self.fail(key, f"repeated value in {raw!r}")
        return Axis(name, name, tuple(values))

    def random_axis(self, key: str, name: str, value: Any) -> RandomAxis:
        if name in CATEGORICAL:
            self.fail(key, f"{name} is categorical: put it in [grid]")
        base, agent = self.param_name(key, name)
        if not isinstance(value, dict):
            self.fail(key, "allowed: { low = number, high = number, log = true|false }")
        for k in value:
            if k not in RANDOM_AXIS_KEYS:
                self.fail(f"{key}.{k}", f"unknown key; allowed: {', '.join(RANDOM_AXIS_KEYS)}")
        low = self.number(f"{key}.low", value.get("low"))
        high = self.number(f"{key}.high", value.get("high"))
        log = value.get("log", False)
        if not low < high:
            self.fail(key, f"bad bounds low = {low}, high = {high}; allowed: low < high")
        if not isinstance(log, bool):
            self.fail(f"{key}.log", f"{log!r}; allowed: true, false")
        if log and low <= 0:
            self.fail(key, f"bad bounds low = {low}: log = true needs 0 < low < high")
        self.check(f"{key}.low", base, float(low), agent)
        self.check(f"{key}.high", base, float(high), agent)
        return RandomAxis(name, base, float(low), float(high), log, agent)

    def no_conflicts(
        self,
        grid: tuple[Axis, ...],
        axes: tuple[RandomAxis, ...],
        random_where: str = "[random] axes",
    ) -> None:
        seen: dict[str, str] = {}
        swept: list[Axis | RandomAxis] = [*grid, *axes]
        for axis in swept:
            where = "[grid]" if isinstance(axis, Axis) else random_where
            targets = (
                [axis.key]
                if axis.agent is not None
                else [axis.name] + [f"{axis.name}[{i}]" for i in range(1, self.M + 1)]
            )
            if axis.name == "trigger":
                targets = ["trigger"]
            for target in targets:
                if target in seen:
                    self.fail(
                        f"{where} {axis.key}",
                        f"also swept as {seen[target]}; sweep each parameter (or agent) once",
                    )
                seen[target] = f"{where} {axis.key}"
