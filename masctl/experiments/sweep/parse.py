"""Sweep files (TOML): parsing and validation before anything runs, into a `SweepSpec`.

Every problem is a `SweepError` naming the file, the key and what is allowed (docs/sweeps.md
has the schema).
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from masctl import mechanisms
from masctl.base.config import Checker, ConfigError, parse_toml, read_toml
from masctl.engine.limits import MAX_AXIS_VALUES, MAX_RUNS
from masctl.experiments.sweep.sobol import MAX_DIMENSIONS, SOBOL_POINTS
from masctl.experiments.sweep.spec import (
    CATEGORICAL,
    Axis,
    RandomAxis,
    SweepError,
    SweepSpec,
    with_fixed,
)
from masctl.experiments.sweep.structure import StructureAxis, StructureReader, check_scenarios
from masctl.mechanisms import check_timing
from masctl.model.scenario import ScenarioError
from masctl.model.scenario_file import (
    PRESET_KEYS,
    Overrides,
    resolved_text,
    scenario_from_table,
    toml_text,
)
from masctl.params import ParameterError, check_value, spec_of

TABLES = ("scenario", "parameters", "structure", "grid", "random", "run", "search")
AXIS_FORMS = ("values", "linspace", "logspace")
RANDOM_KEYS = ("samples", "method", "seed", "skip", "scramble", "axes")
RANDOM_AXIS_KEYS = ("low", "high", "log")
RUN_KEYS = ("seeds", "base_seed")
#: Parameters whose values are codes or whole steps: grid axes only, never random ones (from
#: the mechanism registry).
DISCRETE = mechanisms.DISCRETE
_AGENT = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*)\[(?P<agent>\d+)\]$")


def _axis_size(form: str, raw: Any) -> int | None:
    """The length of a grid axis as its file gives it (None where the form is malformed)."""
    if not isinstance(raw, list):
        return None
    if form == "values":
        return len(raw)
    n = raw[2] if len(raw) == 3 else None
    return n if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else None


def load_sweep(path: str | Path, overrides: Overrides | None = None) -> SweepSpec:
    """Read and validate a sweep file, with the command line's ``overrides`` (``--scenario``,
    ``--horizon``, ``--set``); raises `SweepError` naming the file and the key."""
    text, doc = read_toml(path, SweepError, "sweep file")
    if overrides is None or overrides == Overrides():
        return SweepParser(str(path)).parse(doc, text)
    return SweepParser(str(path), overrides.set_names, True).parse(overrides.apply(doc), text)


def parse_sweep(text: str, source: str = "<string>") -> SweepSpec:
    """Validate sweep-file text (TOML) into a `SweepSpec`; ``source`` names it in errors."""
    return SweepParser(source).parse(parse_toml(text, source, SweepError), text)


class SweepParser(Checker):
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
            resolved = self.overridden or not table.keys() <= PRESET_KEYS
            if resolved:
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
        fixed = []
        for name, value in self.table(doc, "parameters").items():
            key = f"[parameters] {name}"
            base_name, agent = self.param_name(key, name)
            fixed.append((base_name, agent, self.check(key, base_name, value, agent)))
        base = with_fixed(base, fixed, self.M)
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
        axes_of_structure, network = self.structure(doc, scenario)
        if network is not None:  # network files: DIR/sweep.toml holds their scenarios
            doc = {**doc, "structure": {**doc["structure"], "network": network}}
            text = resolved_text(doc, scenario) if resolved else toml_text(doc)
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
            axes_of_structure,
            tuple(fixed),
        )
        if spec.search is None and spec.n_runs > MAX_RUNS:
            self.fail(
                "[structure]",
                f"{spec.n_runs:,} runs ({spec.n_structures:,} structures x "
                f"{spec.n_gain_points:,} points x {spec.seeds:,} seeds); allowed: at most "
                f"{MAX_RUNS:,} runs per sweep",
            )
        if axes_of_structure:  # every value on the scenario, once the design's size is known
            check_scenarios(scenario, axes_of_structure, self.source, SweepError)
        self.check_timing(spec)
        return spec

    def structure(
        self, doc: Mapping, scenario
    ) -> tuple[tuple[StructureAxis, ...], list[dict] | None]:
        """The ``[structure]`` axes (`masctl.experiments.sweep.structure`; `check_scenarios`
        checks each value on the scenario) and a ``network`` list of files as
        ``DIR/sweep.toml`` records it (`StructureReader.recorded`; None without one)."""
        if "structure" not in doc:
            return (), None
        table = self.table(doc, "structure")
        if not table:
            self.fail("[structure]", 'empty; give an axis, e.g. sensor_agents = "each"')
        reader = StructureReader(self.source, SweepError, scenario, Path(self.source).parent)
        try:
            axes = reader.axes(table)
        except ConfigError as err:
            if isinstance(err, SweepError):
                raise
            raise SweepError(f"{self.source}: {err}") from None
        return axes, reader.recorded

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
