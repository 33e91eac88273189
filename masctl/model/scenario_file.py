"""Scenario files (TOML): a whole `masctl.model.scenario.Scenario` as data (docs/scenarios.md).

Every scalar field of `Scenario` is a top-level key of the same name (``horizon``, ``dt``,
``noise_amplitude``, ``rbf_width`` ...); the structured fields have their own tables:
``agents`` and ``states``, ``[leader]`` and ``[disturbance]`` (sums of sinusoids),
``[initial]``, ``[faults]`` and one ``[[modes]]`` per topology mode (an edge list, a CSV file of
edges, or a generator of `masctl.model.networks`). Agents are numbered from 1, as in the paper.

The ``[scenario]`` table of a sweep, search or tuning file names a scenario one of three ways
(`scenario_from_table`): ``file = "..."`` (relative to the file that names it), the same keys
inline, or ``preset = "paper"``; each with overrides of the scalar fields. Every problem is a
`ScenarioFileError` naming the file, the key, the value and the rule, before anything runs.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from masctl.base.config import DECIMAL, Checker, ConfigError, read_text, read_toml, shown_value
from masctl.model import networks
from masctl.model.scenario import (
    MAX_STATES,
    OVERRIDES,
    Faults,
    Scenario,
    ScenarioError,
    Sinusoid,
    apply_overrides,
    field_refusal,
)
from masctl.model.scenario import SCALAR_FIELDS as SCALARS
from masctl.model.scenario import scenario_from_mapping as preset_from_mapping
from masctl.model.topology import (
    MAGNITUDE_LIMIT,
    MAX_AGENTS,
    TopologyError,
    TopologyMode,
    weight_refusal,
)


class ScenarioFileError(ConfigError):
    """A scenario file (or inline ``[scenario]`` table) that masctl refuses."""


#: An agent range ``"first-last"``, ASCII digits only (`str.isdigit` accepts ``"²"`` and
#: ``"١"``, which `int` then reads or refuses).
_RANGE = re.compile(r"\s*([0-9]+)\s*-\s*([0-9]+)\s*")
#: A CSV cell read as an agent number: ASCII digits (a weight: `masctl.base.config.DECIMAL`).
_INTEGER = re.compile(r"[+-]?[0-9]+")


TABLES = ("leader", "disturbance", "initial", "faults", "modes")
#: Keys of a ``[scenario]`` table that names a preset (its overrides included).
PRESET_KEYS = {"preset", "noise", *OVERRIDES}
TOP_KEYS = ("agents", "states", "plant", *SCALARS, *TABLES)
MODE_KEYS = (
    "start",
    "edges",
    "leader_edges",
    "edges_csv",
    "generate",
    "seed",
    "extra_edges",
    "weight",
    "camps",
)
SENSOR_KEYS = ("agents", "onset", "gain", "bias")
ACTUATOR_KEYS = ("agents", "onset", "efficiency", "bias")
SINUSOID_KEYS = ("amplitude", "frequency", "phase")


def plant_names() -> tuple[str, ...]:
    """The plants a file may name (``plant``): the registry's (`masctl.plants`)."""
    from masctl import plants

    return plants.names()


def load_scenario(path: str | Path, **overrides: Any) -> Scenario:
    """Read and validate a scenario file; ``overrides``: scalar fields set on top (the
    command line's ``--horizon``). Raises `ScenarioFileError` naming the file and the key."""
    _, doc = read_toml(path, ScenarioFileError, "scenario file")
    scenario = parse_scenario(doc, str(path), Path(path).parent)
    if overrides:
        try:
            scenario = scenario.replace(**overrides)
        except ScenarioError as err:
            raise ScenarioFileError(f"{path}: {err}") from None
    return scenario


def parse_scenario(
    doc: Mapping[str, Any], source: str, base_dir: Path, where: str = ""
) -> Scenario:
    """A scenario from a parsed file (``where``: the key prefix of an inline table)."""
    return _Reader(source, base_dir, where).scenario(doc)


def generated_mode(
    table: Mapping[str, Any], n_agents: int, source: str, where: str
) -> TopologyMode:
    """The mode of a generated ``[[modes]]`` table (``generate``, ``seed``, ``camps``,
    ``weight``, ``extra_edges``) for ``n_agents`` agents, starting at 0, checked as a scenario
    file's (`ScenarioFileError` naming ``where``'s keys)."""
    reader = _Reader(source, Path("."), "")
    reader.M = n_agents
    try:  # a generator's own refusal (extra_edges beyond the agents' pairs) names no key
        mode = reader.generated(where, dict(table), 0.0)
        mode.hierarchy()
    except TopologyError as err:
        reader.fail(where, str(err))
    return mode


def scenario_from_table(table: Mapping[str, Any], source: str, base_dir: Path) -> Scenario:
    """The ``[scenario]`` table of a sweep, search or tuning file ``source``: ``file = PATH``
    (relative to ``base_dir``) or the keys of a scenario file inline or ``preset = NAME``,
    each with scalar overrides (and ``noise = false``). Raises `ScenarioError` whose message
    starts with ``[scenario]``."""
    table = dict(table)
    inline = {"agents", "modes"} & table.keys()
    if "file" in table:
        name = table.pop("file")
        clash = [k for k in ("preset", "agents", "states", *TABLES) if k in table]
        if clash:
            raise ScenarioError(
                f"[scenario] {clash[0]}: with file = {shown_value(name)} only overrides of the "
                f"scalar fields are allowed ({', '.join(OVERRIDES)}, noise)"
            )
        if not isinstance(name, str) or not name:
            raise ScenarioError(f"[scenario] file = {name!r}: allowed: a path to a TOML file")
        path = base_dir / name
        try:
            base = load_scenario(path)
        except ConfigError as err:
            raise ScenarioError(f"[scenario] file = {name!r}: {err}") from None
        return apply_overrides(base, table)
    if inline:
        if "preset" in table:
            raise ScenarioError(
                "[scenario] preset: a scenario held inline (agents, modes) takes no preset"
            )
        try:
            return parse_scenario(table, source, base_dir, "[scenario] ")
        except ScenarioFileError as err:
            raise ScenarioError(str(err).removeprefix(f"{source}: ")) from None
    return preset_from_mapping(table)


def scenario_table(scenario: Scenario) -> dict[str, Any]:
    """The scenario-file document of ``scenario`` (agents 1-based): `parse_scenario` of it is
    ``scenario`` again. Faults are grouped by equal (onset, magnitude, bias); an agent that
    never faults with the healthy magnitudes is left out."""
    doc: dict[str, Any] = {"agents": scenario.n_agents, "states": scenario.n_states}
    doc["plant"] = scenario.plant
    for key in SCALARS:
        value = getattr(scenario, key)
        doc[key] = list(value) if isinstance(value, tuple) else value
    doc["leader"] = {"terms": [_term(t) for t in scenario.leader]}
    doc["disturbance"] = {"terms": [[_term(t) for t in k] for k in scenario.disturbance]}
    doc["initial"] = {"state": [list(row) for row in scenario.initial_state]}
    f = scenario.faults
    faults: dict[str, Any] = {"bias_frequency": f.bias_frequency}
    for kind, magnitude, key in (
        ("sensor", f.sensor_gain, "gain"),
        ("actuator", f.actuator_efficiency, "efficiency"),
    ):
        groups: dict[tuple[float, float, float], list[int]] = {}
        for i, entry in enumerate(
            zip(getattr(f, f"{kind}_onset"), magnitude, getattr(f, f"{kind}_bias"))
        ):
            if entry != (math.inf, 1.0, 0.0):
                groups.setdefault(entry, []).append(i + 1)
        faults[kind] = [
            {"agents": agents, "onset": onset, key: m, "bias": bias}
            for (onset, m, bias), agents in groups.items()
        ]
    doc["faults"] = faults
    doc["modes"] = [
        {
            "start": mode.start,
            "leader_edges": [[i + 1, w] for i, w in enumerate(mode.leader_weights) if w != 0],
            "edges": [[j + 1, i + 1, w] for i, j, w in mode.edges],
        }
        for mode in scenario.topology
    ]
    return doc


def _term(term: Sinusoid) -> dict[str, float]:
    return {"amplitude": term.amplitude, "frequency": term.frequency, "phase": term.phase}


def toml_text(doc: Mapping[str, Any]) -> str:
    """TOML text of a document of tables, lists, strings, numbers and booleans (a list of
    tables at a table's top level is an array of tables ``[[...]]``), that `tomllib` reads back
    to ``doc`` (floats written with ``repr``: the same bits)."""
    lines: list[str] = []
    _table_lines(lines, [], doc)
    return "\n".join(lines).lstrip("\n") + "\n"


def _table_lines(lines: list[str], path: list[str], table: Mapping[str, Any]) -> None:
    def nested(value: Any) -> bool:
        return isinstance(value, dict) or (
            isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)
        )

    for key, value in table.items():
        if not nested(value):
            lines.append(f"{_key(key)} = {_value(value)}")
    for key, value in table.items():
        if isinstance(value, dict):
            lines += ["", f"[{'.'.join(_key(k) for k in path + [key])}]"]
            _table_lines(lines, path + [key], value)
        elif nested(value):
            for item in value:
                lines += ["", f"[[{'.'.join(_key(k) for k in path + [key])}]]"]
                _table_lines(lines, path + [key], item)


def _key(key: str) -> str:
    bare = key.replace("_", "a").replace("-", "a")
    return key if bare.isascii() and bare.isalnum() else _string(key)


def _string(text: str) -> str:
    """A TOML basic string: any Unicode text as itself (the file is UTF-8), with only the
    quote, the backslash and the control characters escaped, as JSON escapes them (TOML's
    ``\\uXXXX`` are scalar values, so JSON's surrogate pairs beyond U+FFFF are not TOML)."""
    return '"' + "".join(_TOML_ESCAPES.get(c) or _escaped(c) for c in text) + '"'


#: The short escapes TOML and JSON share.
_TOML_ESCAPES = {
    '"': '\\"',
    "\\": "\\\\",
    "\b": "\\b",
    "\t": "\\t",
    "\n": "\\n",
    "\f": "\\f",
    "\r": "\\r",
}


def _escaped(c: str) -> str:
    return f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)  # inf, -inf, nan
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, np.generic):
        return _value(value.item())
    raise TypeError(f"no TOML form for {value!r}")


def resolved_text(doc: Mapping[str, Any], scenario: Scenario) -> str:
    """A sweep, search or tuning document as TOML text with its ``[scenario]`` written out in
    full: it reads back to the same scenario wherever it is stored (no relative path, no
    command-line override left out)."""
    return toml_text({**doc, "scenario": scenario_table(scenario)})


@dataclass(frozen=True)
class Overrides:
    """The command line's ``--scenario FILE``, ``--horizon T`` and ``--set NAME=VALUE``, applied
    to a sweep, search or tuning document before it is checked, so that they meet the file's
    own rules (an override of a swept parameter is refused by the file's parser)."""

    scenario: str | None = None
    horizon: float | None = None
    sets: tuple[tuple[str, str], ...] = ()

    @property
    def set_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.sets)

    def apply(self, doc: Mapping[str, Any]) -> dict[str, Any]:
        """A copy of ``doc``: ``[scenario]`` replaced by ``file = FILE`` (an absolute path),
        its ``horizon`` set, and each ``--set`` written into ``[parameters]``."""
        out = dict(doc)
        scenario = dict(out.get("scenario", {})) if isinstance(out.get("scenario"), dict) else {}
        if self.scenario is not None:
            scenario = {"file": str(Path(self.scenario).resolve())}
        if self.horizon is not None:
            scenario["horizon"] = self.horizon
        if self.scenario is not None or self.horizon is not None:
            out["scenario"] = scenario
        if self.sets:
            parameters = out.get("parameters", {})
            parameters = dict(parameters) if isinstance(parameters, dict) else {}
            for name, text in self.sets:
                parameters[name] = toml_value(text)
            out["parameters"] = parameters
        return out


def toml_value(text: str) -> Any:
    """``--set``'s VALUE as the TOML value a file would hold: a number, ``inf``, a list
    (``0.3,1,1,1`` or ``[0.3, 1, 1, 1]``), ``true``, or else the text itself."""
    for candidate in (text, f"[{text}]"):
        try:
            return tomllib.loads(f"v = {candidate}")["v"]
        except tomllib.TOMLDecodeError:
            continue
    return text


class _Reader(Checker):
    """Checks of one scenario document; keys are named as ``modes[2].edges[3]`` (1-based)."""

    def __init__(self, source: str, base_dir: Path, where: str):
        super().__init__(source, ScenarioFileError)
        self.base_dir, self.where = base_dir, where

    def fail(self, key: str, message: str) -> NoReturn:
        if not key:  # a whole-scenario check (`Scenario.validated`): its message names the field
            raise self.error(f"{self.source}: {self.where}{message}")
        super().fail(f"{self.where}{key}", message)

    def scenario(self, doc: Mapping[str, Any]) -> Scenario:
        self.known(doc, TOP_KEYS, "")
        if "agents" not in doc:
            self.fail("agents", "missing; give the number of agents M, e.g. agents = 4")
        M = self.integer("agents", doc["agents"], 1, MAX_AGENTS)
        n = self.integer("states", doc.get("states", 2), 2, MAX_STATES)
        self.M, self.n = M, n
        fields: dict[str, Any] = {}
        for key in SCALARS:
            if key in doc:
                fields[key] = self.scalar(key, doc[key])
        plant = doc.get("plant", "paper")
        fields["plant"] = self.choice("plant", plant, plant_names())
        if "leader" in doc:
            fields["leader"] = self.sinusoids("[leader] terms", self.sub(doc, "leader", ("terms",)))
        if "disturbance" in doc:
            fields["disturbance"] = self.disturbance(self.sub(doc, "disturbance", ("terms",)))
        fields["initial_state"] = self.initial(doc.get("initial"))
        fields["faults"] = self.faults(doc.get("faults", {}))
        horizon = float(fields.get("horizon", Scenario.horizon))
        fields["topology"] = self.modes(doc.get("modes"), horizon)
        try:
            return Scenario(**fields).validated()
        except (ScenarioError, TopologyError) as err:
            self.fail("", str(err))

    # --- values -------------------------------------------------------------------------------

    def scalar(self, key: str, value: Any) -> Any:
        """A scalar field's value of the field's kind (`masctl.model.scenario.field_refusal`);
        numbers as floats, ``rbf_centers`` as a tuple of them."""
        if (allowed := field_refusal(key, value)) is not None:
            self.fail(key, f"{shown_value(value)}; allowed: {allowed}")
        if key == "rbf_centers":
            return tuple(self.number(f"{key}[{k + 1}]", v) for k, v in enumerate(value))
        if key == "noise_block":
            return self.integer(key, value, 1)
        return value if isinstance(value, str) else float(value)

    def sub(self, doc: Mapping[str, Any], name: str, keys: tuple[str, ...]) -> Any:
        table = self.table(doc, name)
        self.known(table, keys, f"[{name}]")
        if keys[0] not in table:
            self.fail(f"[{name}] {keys[0]}", "missing")
        return table[keys[0]]

    def sinusoids(self, key: str, terms: Any) -> tuple[Sinusoid, ...]:
        """``[{amplitude, frequency, phase = 0}, ...]`` or ``[[A, ω], [A, ω, φ]]``."""
        if not isinstance(terms, list):
            self.fail(
                key,
                f"{shown_value(terms)}; allowed: a list of terms {{amplitude, frequency, phase}}",
            )
        out = []
        for k, term in enumerate(terms):
            where = f"{key}[{k + 1}]"
            if isinstance(term, dict):
                self.known(term, SINUSOID_KEYS, where)
                if "amplitude" not in term or "frequency" not in term:
                    self.fail(where, "give amplitude and frequency (rad/s), phase optional (rad)")
                values = [term["amplitude"], term["frequency"], term.get("phase", 0.0)]
            elif isinstance(term, list) and len(term) in (2, 3):
                values = term + [0.0] * (3 - len(term))
            else:
                self.fail(
                    where,
                    f"{shown_value(term)}; allowed: {{amplitude, frequency, phase}} or [A, w, phi]",
                )
            a, w, phi = (
                self.number(f"{where}.{name}", v)
                for name, v in zip(("amplitude", "frequency", "phase"), values)
            )
            out.append(Sinusoid(a, w, phi))
        return tuple(out)

    def disturbance(self, terms: Any) -> tuple[tuple[Sinusoid, ...], ...]:
        if not isinstance(terms, list) or not terms:
            self.fail("[disturbance] terms", "allowed: one list of terms per state (at least one)")
        return tuple(
            self.sinusoids(f"[disturbance] terms[{k + 1}]", t) for k, t in enumerate(terms)
        )

    def agent(self, key: str, value: Any) -> int:
        """A 1-based agent number in 1..M, returned 0-based."""
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= self.M:
            self.fail(
                key,
                f"agent {shown_value(value)} does not exist; allowed: 1..{self.M} "
                f"(agents = {self.M})",
            )
        return value - 1

    def state(self, key: str, value: Any) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != self.n:
            self.fail(key, f"{shown_value(value)}; allowed: {self.n} numbers (states = {self.n})")
        return tuple(self.number(key, v) for v in value)

    def initial(self, table: Any) -> tuple[tuple[float, ...], ...]:
        """``state = [[...] per agent]``, or ``default = [...]`` with ``agents = [[i, ...]]``."""
        if table is None:
            self.fail("[initial]", "missing; give state = [[x1, x2], ...] or default = [x1, x2]")
        table = self.table({"initial": table}, "initial")
        self.known(table, ("state", "default", "agents"), "[initial]")
        if "state" in table:
            if "default" in table or "agents" in table:
                self.fail("[initial] state", "give state, or default with agents, not both")
            rows = table["state"]
            if not isinstance(rows, list) or len(rows) != self.M:
                count = len(rows) if isinstance(rows, list) else shown_value(rows)
                self.fail(
                    "[initial] state",
                    f"{count} rows; allowed: one row per agent ({self.M}); agents that do not "
                    f"exist cannot have an initial state",
                )
            return tuple(self.state(f"[initial] state[{k + 1}]", r) for k, r in enumerate(rows))
        if "default" not in table:
            self.fail("[initial] default", "missing; give default = [x1, x2] (or state)")
        out = [self.state("[initial] default", table["default"])] * self.M
        seen: set[int] = set()
        rows = table.get("agents", [])
        if not isinstance(rows, list):
            self.fail(
                "[initial] agents",
                f"{shown_value(rows)}; allowed: a list of rows [[agent, x1, .., x{self.n}], ...]",
            )
        for k, row in enumerate(rows):
            key = f"[initial] agents[{k + 1}]"
            if not isinstance(row, list) or len(row) != self.n + 1:
                self.fail(key, f"{shown_value(row)}; allowed: [agent, x1, .., x{self.n}]")
            i = self.agent(key, row[0])
            if i in seen:
                self.fail(key, f"agent {i + 1} is given twice")
            seen.add(i)
            out[i] = self.state(key, row[1:])
        return tuple(out)

    def agent_list(self, key: str, value: Any) -> list[int]:
        """``"all"``, a range ``"first-last"`` (1-based, inclusive, first <= last), a number or
        a list."""
        if value == "all":
            return list(range(self.M))
        if isinstance(value, str):
            match = _RANGE.fullmatch(value)
            if match is None:
                self.fail(key, f'{shown_value(value)}; allowed: "all", "first-last", agent numbers')
            lo, hi = self.agent(key, int(match[1])), self.agent(key, int(match[2]))
            if lo > hi:
                self.fail(
                    key,
                    f"{shown_value(value)}: a reversed range; allowed: first <= last, "
                    f'e.g. "{hi + 1}-{lo + 1}"',
                )
            return list(range(lo, hi + 1))
        values = value if isinstance(value, list) else [value]
        return [self.agent(key, v) for v in values]

    def faults(self, table: Any) -> Faults:
        """``bias_frequency``; ``[[faults.sensor]]`` (agents, onset, gain Γ, bias) and
        ``[[faults.actuator]]`` (agents, onset, efficiency η, bias): the magnitudes are the
        traced parameters' defaults."""
        table = self.table({"faults": table}, "faults")
        self.known(table, ("sensor", "actuator", "bias_frequency"), "[faults]")
        base = Faults.none(self.M)
        values: dict[str, Any] = {
            f.name: list(getattr(base, f.name))
            for f in dataclasses.fields(Faults)
            if f.name != "bias_frequency"
        }
        values["bias_frequency"] = self.number(
            "[faults] bias_frequency", table.get("bias_frequency", 1.0)
        )
        for kind, keys, gain in (
            ("sensor", SENSOR_KEYS, "sensor_gain"),
            ("actuator", ACTUATOR_KEYS, "actuator_efficiency"),
        ):
            entries = table.get(kind, [])
            if not isinstance(entries, list):
                self.fail(f"[faults] {kind}", "allowed: [[faults.sensor]] tables (a list)")
            seen: set[int] = set()
            for k, entry in enumerate(entries):
                where = f"[[faults.{kind}]] {k + 1}"
                if not isinstance(entry, dict):
                    self.fail(where, "allowed: a table (agents, onset, ...)")
                self.known(entry, keys, where)
                for key in ("agents", "onset"):
                    if key not in entry:
                        self.fail(f"{where} {key}", "missing")
                agents = self.agent_list(f"{where} agents", entry["agents"])
                onset = entry["onset"]
                ok = isinstance(onset, int | float) and not isinstance(onset, bool)
                if not ok or math.isnan(onset):
                    self.fail(
                        f"{where} onset", f"{shown_value(onset)}; allowed: a time in s (inf: never)"
                    )
                magnitude = self.number(f"{where} {keys[2]}", entry.get(keys[2], 1.0))
                bias = self.number(f"{where} bias", entry.get("bias", 0.0))
                for i in agents:
                    if i in seen:
                        self.fail(f"{where} agents", f"agent {i + 1} already has a {kind} fault")
                    seen.add(i)
                    values[f"{kind}_onset"][i] = float(onset)
                    values[gain][i] = magnitude
                    values[f"{kind}_bias"][i] = bias
        frequency = values.pop("bias_frequency")
        return Faults(**{k: tuple(v) for k, v in values.items()}, bias_frequency=frequency)

    # --- topology -----------------------------------------------------------------------------

    def modes(self, modes: Any, horizon: float) -> tuple[TopologyMode, ...]:
        if not isinstance(modes, list) or not modes:
            self.fail("[[modes]]", "missing; give at least one [[modes]] table (start, edges ...)")
        for k, mode in enumerate(modes):
            if not isinstance(mode, dict):
                self.fail(f"modes[{k + 1}]", "allowed: a table ([[modes]])")
            self.known(mode, MODE_KEYS, f"modes[{k + 1}]")
        starts = [
            self.number(f"modes[{k + 1}].start", mode.get("start", 0.0))
            for k, mode in enumerate(modes)
        ]
        self.mode_starts(starts, horizon)
        out: list[TopologyMode] = []
        for k, (mode, start) in enumerate(zip(modes, starts)):
            where = f"modes[{k + 1}]"
            try:
                out.append(self.mode(where, mode, start))
                out[-1].hierarchy()  # Assumption 1: the leader reaches every agent
            except TopologyError as err:
                self.fail(where, str(err))
        return tuple(out)

    def mode_starts(self, starts: list[float], horizon: float) -> None:
        """Modes in order of start (checked first: a mode out of place is not a late first
        mode), the first at 0 or before, none after a valid file horizon (a bad horizon is
        `Scenario.validated`'s to report, not a mode's)."""
        for k in range(1, len(starts)):
            if starts[k] <= starts[k - 1]:
                self.fail(
                    f"modes[{k + 1}].start",
                    f"{starts[k]:g}: the modes must be listed in order of start; modes[{k}] "
                    f"starts at {starts[k - 1]:g}",
                )
        if starts[0] > 0:
            self.fail("modes[1].start", f"{starts[0]:g}: the first mode must start at 0 or before")
        if not (math.isfinite(horizon) and horizon > 0) or self.where:
            return  # a file's own horizon only, not an override
        for k, start in enumerate(starts):
            if start > horizon:
                self.fail(
                    f"modes[{k + 1}].start",
                    f"{start:g}: the mode starts after the horizon {horizon:g} s; allowed: a "
                    f"start <= horizon (a mode that never starts is a typo)",
                )

    def mode(self, where: str, mode: dict, start: float) -> TopologyMode:
        sources = [key for key in ("edges", "edges_csv", "generate") if key in mode]
        if len(sources) != 1:
            self.fail(where, "give exactly one of edges, edges_csv, generate")
        if sources[0] == "generate":
            return self.generated(where, mode, start)
        for key in ("seed", "extra_edges", "weight", "camps"):
            if key in mode:
                self.fail(f"{where}.{key}", "only for a generated mode (generate = ...)")
        if "leader_edges" not in mode:
            self.fail(f"{where}.leader_edges", "missing; give [[agent, l_i], ...]")
        lw = [0.0] * self.M
        pairs = mode["leader_edges"]
        if not isinstance(pairs, list):
            self.fail(
                f"{where}.leader_edges", f"{shown_value(pairs)}; allowed: [[agent, l_i], ...]"
            )
        for e, pair in enumerate(pairs):
            key = f"{where}.leader_edges[{e + 1}]"
            if not isinstance(pair, list) or len(pair) != 2:
                self.fail(key, f"{shown_value(pair)}; allowed: [agent, l_i]")
            i = self.agent(key, pair[0])
            if lw[i]:
                self.fail(key, f"duplicate leader edge to agent {i + 1}")
            lw[i] = self.weight(key, pair[1])
        if "edges" in mode:
            rows = mode["edges"]
            if not isinstance(rows, list):
                self.fail(
                    f"{where}.edges", f"{shown_value(rows)}; allowed: [[from, to, weight], ...]"
                )
            keys = [f"{where}.edges[{e + 1}]" for e in range(len(rows))]
        else:
            keys, rows = self.csv_edges(f"{where}.edges_csv", mode["edges_csv"])
        edges: dict[tuple[int, int], float] = {}
        for key, row in zip(keys, rows):
            if not isinstance(row, list) or len(row) != 3:
                self.fail(
                    key, f"{shown_value(row)}; allowed: [from, to, weight] (agent 'to' receives)"
                )
            j, i = self.agent(key, row[0]), self.agent(key, row[1])
            if i == j:
                self.fail(
                    key, f"{shown_value(row)}: a self loop (agent {i + 1} to itself) is not allowed"
                )
            if (i, j) in edges:
                self.fail(
                    key, f"{shown_value(row)}: duplicate edge from agent {j + 1} to agent {i + 1}"
                )
            edges[(i, j)] = self.weight(key, row[2])
        return TopologyMode(start, tuple((i, j, w) for (i, j), w in edges.items()), tuple(lw))

    def weight(self, key: str, value: Any) -> float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or weight_refusal(float(value)) is not None:
            self.fail(
                key,
                f"weight {shown_value(value)}; allowed: a finite nonzero number of magnitude "
                f"<= {MAGNITUDE_LIMIT:g} (its sign: cooperative > 0, antagonistic < 0)",
            )
        return float(value)

    def csv_edges(self, key: str, name: Any) -> tuple[list[str], list[list[Any]]]:
        """Rows ``from,to,weight`` of a UTF-8 CSV file (`masctl.base.config.read_text`: a byte order
        mark skipped, CRLF or LF line ends), a header line naming them first; agents are ASCII
        integers, weights ASCII decimals (``1_0``, ``١`` and ``nan`` are refused by line)."""
        if not isinstance(name, str):
            self.fail(key, f"{shown_value(name)}; allowed: a path to a CSV file (from,to,weight)")
        path = self.base_dir / name
        try:
            text = read_text(path, ScenarioFileError, "CSV file")
        except ScenarioFileError as err:
            self.fail(key, str(err))
        try:
            lines = list(csv.reader(io.StringIO(text, newline="")))
        except csv.Error as err:
            self.fail(key, f"{path}: not a CSV file ({err})")
        header = [c.strip() for c in lines[0]] if lines else []
        if header != ["from", "to", "weight"]:
            self.fail(
                key,
                f"{path} line 1: {shown_value(','.join(header))}; the first line must be the "
                f"header from,to,weight",
            )
        keys, rows = [], []
        for number, line in enumerate(lines[1:], start=2):
            if not line or not "".join(line).strip():
                continue
            where = f"{key} {path} line {number}"
            cells = [c.strip() for c in line]
            if len(cells) != 3:
                self.fail(where, f"{len(cells)} cells; allowed: from,to,weight")
            for cell, what in zip(cells[:2], ("from", "to")):
                if not _INTEGER.fullmatch(cell):
                    self.fail(where, f"{what} = {shown_value(cell)}; allowed: an agent number")
            if not DECIMAL.fullmatch(cells[2]):
                self.fail(
                    where, f"weight = {shown_value(cells[2])}; allowed: a number such as -1.5"
                )
            keys.append(where)
            rows.append([int(cells[0]), int(cells[1]), float(cells[2])])
        return keys, rows

    def generated(self, where: str, mode: dict, start: float) -> TopologyMode:
        kind = self.choice(f"{where}.generate", mode["generate"], networks.KINDS)
        if "leader_edges" in mode:
            self.fail(f"{where}.leader_edges", "a generated mode places the leader itself")
        random = kind in networks.RANDOM_KINDS
        for key, allowed in (("seed", random), ("extra_edges", kind == "digraph")):
            if key in mode and not allowed:
                self.fail(f"{where}.{key}", f"not a parameter of generate = {kind!r}")
        if kind == "tree":
            net = networks.tree(self.M, self.integer(f"{where}.seed", mode.get("seed", 0), 0))
        elif kind == "digraph":
            seed = self.integer(f"{where}.seed", mode.get("seed", 0), 0)
            extra = self.integer(f"{where}.extra_edges", mode.get("extra_edges", 0), 0)
            net = networks.digraph(self.M, seed, extra)
        else:
            net = networks.KINDS[kind](self.M)
        if "weight" in mode:
            w = self.weight(f"{where}.weight", mode["weight"])
            net = networks.with_magnitude(net, abs(w))
        if "camps" in mode:
            net = networks.with_camps(net, self.camps(f"{where}.camps", mode["camps"]))
        return dataclasses.replace(net, start=start)

    def camps(self, key: str, value: Any) -> np.ndarray:
        """``[[agents of camp 1], [agents of camp 2]]`` or sizes ``[k, M - k]`` (in order)."""
        if (
            isinstance(value, list)
            and len(value) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        ):
            if value[0] < 0 or value[1] < 0 or sum(value) != self.M:
                self.fail(
                    key, f"{shown_value(value)}: camp sizes must be >= 0 and add up to {self.M}"
                )
            value = [list(range(1, value[0] + 1)), list(range(value[0] + 1, self.M + 1))]
        if not isinstance(value, list):
            self.fail(
                key, f"{shown_value(value)}; allowed: [[agents], [agents]] or sizes [k, M - k]"
            )
        try:
            return networks.camp_signs(value, self.M)
        except TopologyError as err:
            self.fail(key, str(err))
