"""Sweep files (TOML): parsing, validation before anything runs, and design expansion.

A sweep file has the tables ``[scenario]``, ``[parameters]``, ``[grid]``, ``[random]`` and
``[run]`` (docs/sweeps.md). Every problem is a `SweepError` naming the file, the key and what is
allowed. The design is the Cartesian product of the grid axes (file order, the last axis
varying fastest) crossed with the random samples (inner), so point ``p = g * samples + r``; each
point is replicated over ``seeds`` noise seeds, run ``r = p * seeds + k`` with seed
``base_seed + k`` (common random numbers: replicate k of every point sees the same noise).

A search file (docs/search.md) has ``[search]`` instead of ``[grid]`` and ``[random]``: its axes
are checked here as random axes, its other keys by `masctl.experiments.search.spec`, and its points
come from the search (`SweepSpec.design_values`).
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from masctl import mechanisms
from masctl.base.config import Checker, ConfigError, parse_toml, read_toml
from masctl.engine.limits import MAX_AXIS_VALUES, MAX_RUNS
from masctl.experiments.sweep.sobol import MAX_DIMENSIONS, SOBOL_POINTS, sobol_at
from masctl.mechanisms import check_timing
from masctl.model.scenario import Scenario, ScenarioError
from masctl.model.scenario_file import PRESET_KEYS, Overrides, resolved_text, scenario_from_table
from masctl.params import ParameterError, check_value, spec_of


class SweepError(ConfigError):
    """A sweep file, design or results directory that masctl refuses."""


TABLES = ("scenario", "parameters", "grid", "random", "run", "search")
AXIS_FORMS = ("values", "linspace", "logspace")
RANDOM_KEYS = ("samples", "method", "seed", "skip", "scramble", "axes")
RANDOM_AXIS_KEYS = ("low", "high", "log")
RUN_KEYS = ("seeds", "base_seed")
CATEGORICAL = {"trigger": mechanisms.TRIGGERS, "observer": (True, False)}
#: Parameters whose values are codes or whole steps: grid axes only, never random ones (from
#: the mechanism registry).
DISCRETE = mechanisms.DISCRETE
_AGENT = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*)\[(?P<agent>\d+)\]$")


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

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def n_grid(self) -> int:
        return math.prod(axis.size for axis in self.grid)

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


def trigger_parameters(names: np.ndarray, H: np.ndarray) -> dict[str, np.ndarray]:
    """What the categorical ``trigger`` axis sets for points with the trigger ``names`` (``(P,)``
    of `masctl.mechanisms.triggers`): ``mechanism`` ``(P,)``, and ``H`` (the points' own,
    ``(P,)`` or ``(P, M)``) with the values the names fix written in (FT's 0 and RT's inf); ST
    and the other mechanisms keep the point's ``H`` (swept or fixed)."""
    names = np.asarray(names, dtype=object)
    mechanism = np.asarray([mechanisms.triggers()[name] for name in names], dtype=np.float64)
    H = np.array(H, dtype=np.float64)
    for name in dict.fromkeys(names):
        for key, value in mechanisms.alias(name).fixed.items():
            if key == "H":
                H[names == name] = value
    return {"mechanism": mechanism, "H": H}


def _digits(index: np.ndarray, sizes: list[int]) -> list[np.ndarray]:
    """Mixed-radix digits of ``index``, the last size varying fastest."""
    digits = []
    for size in reversed(sizes):
        digits.append(index % size)
        index = index // size
    return digits[::-1]


class _Columns:
    """The swept columns and batched parameters of a design under construction."""

    def __init__(self, spec: SweepSpec, n_points: int):
        self.spec, self.P, self.M = spec, n_points, spec.scenario.n_agents
        self.columns: dict[str, np.ndarray] = {}
        self.batched: dict[str, np.ndarray] = {}

    def _leaf(self, name: str, per_agent: bool) -> np.ndarray:
        """The batched leaf of ``name``, created from the base value; ``(P, M)`` when needed."""
        current = self.batched.get(name)
        if current is None:
            base = np.asarray(self.spec.base_params[name], np.float64)
            if per_agent or (base.ndim == 1 and not np.all(base == base[0])):
                current = np.tile(np.broadcast_to(base, (self.M,)), (self.P, 1))
            else:
                current = np.full(self.P, float(base.reshape(-1)[0]))
        elif per_agent and current.ndim == 1:
            current = np.repeat(current[:, None], self.M, axis=1)
        self.batched[name] = current
        return current

    def set(self, axis: Axis | RandomAxis, values: np.ndarray, rows=slice(None)) -> None:
        """Write an axis' values (for ``rows``) into its columns and its batched leaf."""
        vector = isinstance(axis, Axis) and axis.vector
        leaf = self._leaf(axis.name, axis.agent is not None or vector)
        if leaf.ndim == 1:
            leaf[rows] = values
        elif axis.agent is not None:
            leaf[rows, axis.agent - 1] = values
        else:
            leaf[rows, :] = values if vector else values[:, None]
        names = axis.columns(self.M) if isinstance(axis, Axis) else [axis.key]
        for j, name in enumerate(names):
            if name not in self.columns:
                self.columns[name] = self._base_column(axis, j)
            self.columns[name][rows] = values[:, j] if vector else values

    def _base_column(self, axis: Axis | RandomAxis, j: int) -> np.ndarray:
        """A column's value in rows the axis does not reach (another trigger's sub-grid): the
        base value, NaN for a scalar column over per-agent base values that differ."""
        base = np.broadcast_to(np.asarray(self.spec.base_params[axis.name], np.float64), (self.M,))
        if axis.agent is not None or (isinstance(axis, Axis) and axis.vector):
            value = base[(axis.agent or j + 1) - 1]
        else:
            value = base[0] if np.all(base == base[0]) else np.nan
        return np.full(self.P, value)


def _design(spec: SweepSpec, points: np.ndarray, random_values: np.ndarray | None = None) -> Design:
    n_samples = max(spec.samples, 1)
    grid_index, sample_index = points // n_samples, points % n_samples
    out = _Columns(spec, len(points))
    trigger = None
    digits = _digits(grid_index, [axis.size for axis in spec.grid])
    for axis, digit in zip(spec.grid, digits):
        if axis.name == "trigger":
            trigger = _trigger_axis(out, axis, digit)
            continue
        values = np.asarray(axis.values, dtype=np.float64)[digit]
        out.set(axis, values)
    if spec.random_axes:
        if random_values is None:  # the design's own samples (a search passes its points)
            unit = spec.unit_samples(sample_index)
            random_values = np.stack(
                [a.scale(unit[:, j]) for j, a in enumerate(spec.random_axes)], axis=1
            )
        for j, random_axis in enumerate(spec.random_axes):
            out.set(random_axis, random_values[:, j])
    columns, batched = out.columns, out.batched
    if trigger is not None:  # after every axis: FT / RT fix H, the others keep the point's H
        H = out._leaf("H", per_agent=False)
        batched.update(trigger_parameters(trigger, H))
    return Design(columns, batched)


def _trigger_axis(out: _Columns, axis: Axis, digit: np.ndarray) -> np.ndarray:
    """The trigger names of the points (``(P,)``, objects); a branched axis also writes each
    trigger's sub-grid values into its own rows. The ``trigger`` column comes first."""
    out.columns[axis.key] = names = np.empty(len(digit), dtype=object)
    if not axis.branches:
        names[:] = np.asarray(axis.values, dtype=object)[digit]
        return names
    sizes = [math.prod(len(a.values) for a in sub) for sub in axis.branches]
    starts = np.cumsum([0, *sizes])
    branch = np.searchsorted(starts, digit, side="right") - 1
    names[:] = np.asarray(axis.values, dtype=object)[branch]
    for b, sub in enumerate(axis.branches):
        rows = np.flatnonzero(branch == b)
        local = _digits(digit[rows] - starts[b], [len(a.values) for a in sub])
        for sub_axis, sub_digit in zip(sub, local):
            out.set(sub_axis, np.asarray(sub_axis.values, dtype=np.float64)[sub_digit], rows)
    return names


def _axis_size(form: str, raw: Any) -> int | None:
    """The length of a grid axis as its file gives it (None where the form is malformed)."""
    if not isinstance(raw, list):
        return None
    if form == "values":
        return len(raw)
    n = raw[2] if len(raw) == 3 else None
    return n if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else None


# --- parsing and validation -------------------------------------------------------------------


def load_sweep(path: str | Path, overrides: Overrides | None = None) -> SweepSpec:
    """Read and validate a sweep file, with the command line's ``overrides`` (``--scenario``,
    ``--horizon``, ``--set``); raises `SweepError` naming the file and the key."""
    text, doc = read_toml(path, SweepError, "sweep file")
    if overrides is None or overrides == Overrides():
        return _Parser(str(path)).parse(doc, text)
    return _Parser(str(path), overrides.set_names, True).parse(overrides.apply(doc), text)


def parse_sweep(text: str, source: str = "<string>") -> SweepSpec:
    """Validate sweep-file text (TOML) into a `SweepSpec`; ``source`` names it in errors."""
    return _Parser(source).parse(parse_toml(text, source, SweepError), text)


class _Parser(Checker):
    def __init__(self, source: str, set_names: tuple[str, ...] = (), overridden: bool = False):
        super().__init__(source, SweepError)
        self.set_names = set_names  # [parameters] entries that came from --set
        self.overridden = overridden  # the document carries command-line overrides

    def parse(self, doc: Mapping, text: str) -> SweepSpec:
        for key in doc:
            if key not in TABLES:
                self.fail(key, f"unknown table; allowed: {', '.join(f'[{t}]' for t in TABLES)}")
        try:
            table = self.table(doc, "scenario")
            scenario = scenario_from_table(table, self.source, Path(self.source).parent)
            if self.overridden or not table.keys() <= PRESET_KEYS:
                # a scenario file, an inline scenario or an override: the text recorded with
                # the results (DIR/sweep.toml) holds the scenario and the overrides in full
                text = resolved_text(doc, scenario)
        except (ScenarioError, ParameterError, TypeError) as err:
            text = str(err)  # messages of scenario_from_table name their key already
            if text.startswith("[scenario] "):
                raise SweepError(f"{self.source}: {text}") from None
            self.fail("[scenario]", text)
        self.design_size(doc)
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
        samples, method, rseed, skip, scramble = 0, "sobol", 0, 0, False
        if random:
            samples = self.integer("[random] samples", random.get("samples"), 1)
            method = random.get("method", "sobol")
            if method not in ("sobol", "uniform"):
                self.fail("[random] method", f"{method!r}; allowed: 'sobol', 'uniform'")
            rseed = self.integer("[random] seed", random.get("seed", 0), 0)
            skip = self.integer("[random] skip", random.get("skip", 0), 0)
            scramble = random.get("scramble", False)
            if not isinstance(scramble, bool) or (scramble and method != "sobol"):
                self.fail(
                    "[random] scramble",
                    f"{scramble!r}; allowed: true or false, true only with method = 'sobol'",
                )
            if method == "sobol" and skip + samples > SOBOL_POINTS:
                self.fail(
                    "[random] skip", f"skip + samples = {skip + samples:,}; allowed: at most 2**32"
                )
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
        self.fixed_not_swept(self.table(doc, "parameters"), grid, axes, search is not None)
        run = self.table(doc, "run")
        for key in run:
            if key not in RUN_KEYS:
                self.fail(f"[run] {key}", f"unknown key; allowed: {', '.join(RUN_KEYS)}")
        seeds = self.integer("[run] seeds", run.get("seeds", 1), 1)
        base_seed = self.integer("[run] base_seed", run.get("base_seed", 0), 0)
        if base_seed + seeds > 2**32:
            self.fail("[run] base_seed", "base_seed + seeds must stay below 2**32")
        spec = SweepSpec(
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
            scramble,
        )
        self.check_timing(spec)
        return spec

    def check_timing(self, spec: SweepSpec, chunk: int = 65536) -> None:
        """The checks that need dt (`masctl.mechanisms.check_timing`: whole-step periods, the
        dynamic trigger's bound on θ_d) over every point, before anything runs."""
        swept = {a.name for a in spec.grid} | {a.name for a in spec.random_axes}
        swept |= {sub.name for a in spec.grid for branch in a.branches for sub in branch}
        dt = spec.scenario.dt
        try:
            if not swept & {"trigger", *mechanisms.TIMING_PARAMETERS}:
                check_timing(dt, spec.base_params)
                return
            if spec.search is not None:  # a search's box: its corners bound the θ_d check
                corners = np.asarray(
                    list(itertools.product(*[(a.low, a.high) for a in spec.random_axes]))
                )
                batched = spec.design_values(corners).batched
                check_timing(dt, spec.base_params, batched, rows="corner of the box")
                return
            for start in range(0, spec.n_points, chunk):
                points = np.arange(start, min(start + chunk, spec.n_points))
                batched = spec.design(points).batched
                check_timing(dt, spec.base_params, batched, rows="point", first_row=start)
        except ParameterError as err:
            where = "[search] axes" if spec.search is not None else "[grid]"
            self.fail(where if spec.grid or spec.search is not None else "[parameters]", str(err))

    def design_size(self, doc: Mapping) -> None:
        """Refuse a design larger than `MAX_RUNS` runs, or a grid axis longer than
        `MAX_AXIS_VALUES`, from the counts in the file, before any axis is built (values the
        later checks refuse are skipped here)."""
        count, sizes = 1, []
        grid = doc.get("grid")
        for key, value in (grid if isinstance(grid, dict) else {}).items():
            raw = {"values": value} if isinstance(value, list) else value
            forms = [f for f in AXIS_FORMS if isinstance(raw, dict) and f in raw]
            size = _axis_size(forms[0], raw[forms[0]]) if len(forms) == 1 else None
            if size is None:
                continue
            if size > MAX_AXIS_VALUES:
                self.fail(
                    f"[grid] {key}",
                    f"{size:,} values; allowed: at most {MAX_AXIS_VALUES:,} per axis (use a "
                    f"[random] design to sample a dense range)",
                )
            count *= size
            sizes.append(f"{size:,}")
        for table, key in (("random", "samples"), ("run", "seeds")):
            value = doc.get(table, {}).get(key) if isinstance(doc.get(table), dict) else None
            if isinstance(value, int) and not isinstance(value, bool) and value >= 1:
                count *= value
                sizes.append(f"{value:,} {key}")
        if count > MAX_RUNS:
            self.fail(
                "design",
                f"{count:,} runs ({' x '.join(sizes)}); allowed: at most {MAX_RUNS:,} runs per "
                f"sweep (split the study into several sweep files)",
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
            if name == "mechanism":  # names, not load-order codes
                value = mechanisms.codes(value)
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
        if name == "trigger" and value and not forms:
            return self.trigger_branches(key, value)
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
        """A ``trigger`` (names of `masctl.mechanisms.triggers`, any case) or ``observer`` axis."""
        allowed = CATEGORICAL[name]
        shown = ", ".join(repr(a) if isinstance(a, str) else str(a).lower() for a in allowed)
        if form != "values":
            self.fail(key, f"{name} is categorical; allowed: values = [{shown}]")
        if not isinstance(raw, list) or not raw:
            self.fail(key, f"empty axis; allowed: a non-empty subset of [{shown}]")
        values = [self.categorical_value(key, name, v) for v in raw]
        if len(set(values)) != len(values):
            self.fail(key, f"repeated value in {raw!r}")
        return Axis(name, name, tuple(values))

    def categorical_value(self, key: str, name: str, value: Any) -> Any:
        """One value of a categorical axis, canonical: a trigger name, or observer 1.0 / 0.0."""
        shown = ", ".join(
            repr(a) if isinstance(a, str) else str(a).lower() for a in CATEGORICAL[name]
        )
        if name == "trigger":
            if not isinstance(value, str):
                self.fail(key, f"{value!r}; allowed: {shown}")
            try:
                return mechanisms.trigger_name(value)
            except ParameterError as err:
                self.fail(key, str(err))
        if not (isinstance(value, bool) or value in (0, 1)):
            self.fail(key, f"{value!r}; allowed: {shown}")
        return float(value)

    def trigger_branches(self, key: str, table: dict) -> Axis:
        """``[grid.trigger.NAME]`` tables: per trigger, a sub-grid of parameter axes (empty:
        one point) swept for that trigger only."""
        names, branches = [], []
        for raw, sub in table.items():
            where = f"{key}.{raw}"
            name = self.categorical_value(where, "trigger", raw)
            if name in names:
                self.fail(where, f"trigger {name!r} given twice")
            if not isinstance(sub, dict):
                self.fail(
                    where,
                    "a table of parameter axes (empty for one point), e.g. "
                    "[grid.trigger.periodic] with trigger_period = [0.002, 0.005]",
                )
            axes = []
            for axis_name, axis_value in sub.items():
                if axis_name in CATEGORICAL:
                    self.fail(f"{where} {axis_name}", "a categorical axis cannot be nested")
                axes.append(self.grid_axis(f"{where} {axis_name}", axis_name, axis_value))
            names.append(name)
            branches.append(tuple(axes))
        return Axis("trigger", "trigger", tuple(names), branches=tuple(branches))

    def random_axis(self, key: str, name: str, value: Any) -> RandomAxis:
        if name in CATEGORICAL:
            self.fail(key, f"{name} is categorical: put it in [grid]")
        base, agent = self.param_name(key, name)
        if base in DISCRETE:
            self.fail(
                key, f"{base} takes codes or whole steps, not a continuous range: put it in [grid]"
            )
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
        """Each parameter (or agent) is swept once: across the axes, and within each trigger's
        sub-grid together with the other axes (two sub-grids may share a parameter)."""
        seen: dict[str, str] = {}
        swept: list[Axis | RandomAxis] = [*grid, *axes]
        for axis in swept:
            where = "[grid]" if isinstance(axis, Axis) else random_where
            self.claim(seen, axis, f"{where} {axis.key}")
        for axis in grid:
            for name, sub in zip(axis.values, axis.branches):
                claimed = dict(seen)
                for sub_axis in sub:
                    self.claim(claimed, sub_axis, f"[grid] trigger.{name} {sub_axis.key}")

    def fixed_not_swept(
        self,
        fixed: Mapping[str, Any],
        grid: tuple[Axis, ...],
        axes: tuple[RandomAxis, ...],
        search: bool,
    ) -> None:
        """A parameter fixed in ``[parameters]`` (or by ``--set``) is not also swept by a grid
        or random axis: one of the two would be ignored. (A search axis's ``[parameters]``
        value is the search's base point.)"""
        swept: list[tuple[Axis | RandomAxis, str]] = [(a, f"[grid] {a.key}") for a in grid]
        if not search:  # a search's [parameters] value of an axis is its base point
            swept += [(a, f"[random] axes {a.key}") for a in axes]
        for branched in grid:
            for value, sub in zip(branched.values, branched.branches):
                swept += [(a, f"[grid.trigger.{value}] {a.key}") for a in sub]
        for name in fixed:
            base, agent = self.param_name(f"[parameters] {name}", name)
            for axis, label in swept:
                same_agent = agent is None or axis.agent is None or axis.agent == agent
                if axis.name == base and same_agent:
                    origin = f"--set {name}" if name in self.set_names else f"[parameters] {name}"
                    self.fail(origin, f"also swept by {label}; fix it or sweep it, not both")

    def claim(self, seen: dict[str, str], axis: Axis | RandomAxis, where: str) -> None:
        targets = (
            [axis.key]
            if axis.agent is not None
            else [axis.name] + [f"{axis.name}[{i}]" for i in range(1, self.M + 1)]
        )
        if axis.name == "trigger":
            targets = ["trigger"]
        elif axis.name == "mechanism":  # the trigger axis sets it
            targets.append("trigger")
        for target in targets:
            if target in seen:
                self.fail(
                    where, f"also swept as {seen[target]}; sweep each parameter (or agent) once"
                )
            seen[target] = where
