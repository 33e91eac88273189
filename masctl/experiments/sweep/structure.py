"""Axes over a scenario's structure: the ``[structure]`` table of a sweep file (docs/studies.md).

A structure point is one network, fault placement, fault onset, set of mode start times and
initial state; the structure axes are crossed with each other in the order of `KEYS`, whatever
the file's order (network first, so that mode starts apply to its modes; the last fastest; the
results columns in that order), and, outermost, with the gain points of ``[grid]`` and
``[random]``, so that every structure runs every gain point: point ``p = s * G + g`` of
structure ``s`` and gain point ``g``. Every axis keeps the shape of the scenario (agents,
states, modes); one that would change it is refused, naming the axis. A value given twice is
refused too: it would run twice and weigh twice in ``pareto --across``.

- ``network``: a list of scenario files (each gives its ``[[modes]]``, with the sweep
  scenario's agents; a path relative to the sweep file, or the file's content as a table,
  which is how ``DIR/sweep.toml`` records them so that a run folder reads back anywhere), or a
  generator ``{ generate = "tree", samples = N, seed = S, ... }`` (the keys of a generated
  ``[[modes]]`` table; ``seed`` only for ``tree`` and ``digraph``, whose sample ``j`` is drawn
  with seed ``S + j``, so a network is reproduced from the file alone). A value replaces the
  scenario's modes.
- ``sensor_agents`` / ``actuator_agents``: ``"each"`` (one point per agent) or a list of agent
  numbers or lists of them. The scenario's fault of that kind (its first faulty agent's onset,
  magnitude and bias) moves to those agents; every other agent is healthy.
- ``sensor_onset`` / ``actuator_onset``: fault onsets [s] of every agent with that fault, at
  most the horizon (a later one never strikes); or per value one onset per agent (``inf``:
  healthy), which places the fault as well (results column ``"t1+inf+..."``).
- ``mode_start``: the start times [s] of modes 2..K, increasing, at most the horizon: a list of
  numbers (K = 2) or of lists (the results column ``"t2+t3"``, every digit kept).
- ``initial``: ``{ low = [...], high = [...], samples = N, seed = S }``, every agent's initial
  state drawn uniformly in the box (NumPy's PCG64 from ``S``; sample ``j`` is the j-th draw),
  or a list of states: ``[x1, .., xn]`` for every agent, or one such row per agent.

The fault magnitudes are traced parameters already (``sensor_gain``, ``actuator_efficiency``
and their biases, per agent in ``[grid]``). Each structure's fixed parameters are its own
scenario's defaults (the known bounds Γ̄, η̄ follow its faults, `Scenario.known_bounds`) with
the file's ``[parameters]`` on top.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from masctl.base.config import Checker, ConfigError, listed, shown_value
from masctl.model import networks
from masctl.model.edgelist import file_edges
from masctl.model.scenario import Scenario, ScenarioError
from masctl.model.topology import MAGNITUDE_LIMIT, TopologyError, TopologyMode

#: The keys of ``[structure]``, in the order their columns appear.
KEYS = (
    "network",
    "sensor_agents",
    "actuator_agents",
    "sensor_onset",
    "actuator_onset",
    "mode_start",
    "initial",
)
#: At most this many values per structure axis (the design's run count is checked as well).
MAX_VALUES = 100_000
#: The keys of a ``network`` generator (those of a generated ``[[modes]]`` table, and
#: ``samples``).
GENERATOR_KEYS = ("generate", "samples", "seed", "camps", "weight", "extra_edges")
INITIAL_KEYS = ("low", "high", "samples", "seed")
#: Drawn values (generated networks, initial states) checked before any run: the first ones
#: (a generator's recipe is checked by them; a draw is valid by construction).
CHECKED_DRAWS = 100


@dataclass(frozen=True)
class Generated:
    """``samples`` networks of one generator: sample ``j`` is the generated mode of ``table``
    with ``seed + j`` (random generators) for ``agents`` agents."""

    table: tuple[tuple[str, Any], ...]
    samples: int
    seed: int
    agents: int

    def mode(self, j: int, source: str) -> TopologyMode:
        from masctl.model.scenario_file import generated_mode

        table = dict(self.table)
        if table["generate"] in networks.RANDOM_KINDS:
            table["seed"] = self.seed + j
        return generated_mode(table, self.agents, source, "[structure] network")


@dataclass(frozen=True)
class StructureAxis:
    """One structure axis: its key (`KEYS`) and its values, resolved (modes, agent tuples,
    onsets, start times, initial states) or, for a generated network or initial state, the
    recipe (`Generated`, `InitialBox`) that reproduces them."""

    key: str
    values: tuple[Any, ...] | Generated | InitialBox

    @property
    def size(self) -> int:
        if isinstance(self.values, Generated | InitialBox):
            return self.values.samples
        return len(self.values)

    def value(self, j: int, source: str) -> Any:
        if isinstance(self.values, Generated):
            return (self.values.mode(j, source),)
        if isinstance(self.values, InitialBox):
            return self.values.state(j)
        return self.values[j]

    def column(self, j: int) -> Any:
        """The results-table value of position ``j``: a network's or a draw's index, agents as
        ``"1+11"``, times as numbers (several as ``"10+20"``)."""
        if self.key in ("network", "initial"):
            return float(j)
        value = self.values[j]  # type: ignore[index]
        if self.key.endswith("_agents"):
            return "+".join(str(i + 1) for i in value)
        if self.key == "mode_start" or isinstance(value, tuple):  # starts, per-agent onsets
            return float(value[0]) if len(value) == 1 else "+".join(repr(t) for t in value)
        return float(value)


@dataclass(frozen=True)
class InitialBox:
    """``samples`` initial states of ``agents`` agents, each state uniform in [low, high)."""

    low: tuple[float, ...]
    high: tuple[float, ...]
    samples: int
    seed: int
    agents: int

    def state(self, j: int) -> tuple[tuple[float, ...], ...]:
        n = len(self.low)
        bits = np.random.PCG64(self.seed)
        bits.advance(j * self.agents * n)  # one 64-bit draw per double
        u = np.random.Generator(bits).random((self.agents, n))
        lo, hi = np.asarray(self.low), np.asarray(self.high)
        rows = np.clip(lo + u * (hi - lo), lo, hi)
        return tuple(tuple(float(x) for x in row) for row in rows)


def size(axes: Sequence[StructureAxis]) -> int:
    """Structure points: the product of the axes' sizes (1 without axes)."""
    return math.prod(axis.size for axis in axes)


def digits(axes: Sequence[StructureAxis], s: int) -> list[int]:
    """Each axis' position at structure point ``s`` (the last axis varying fastest)."""
    out = []
    for axis in reversed(axes):
        out.append(s % axis.size)
        s //= axis.size
    return out[::-1]


def scenario_at(base: Scenario, axes: Sequence[StructureAxis], s: int, source: str) -> Scenario:
    """The scenario of structure point ``s``: ``base`` with every axis' value applied."""
    changes: dict[str, Any] = {}
    faults = base.faults
    for axis, j in zip(axes, digits(axes, s)):
        value = axis.value(j, source)
        if axis.key == "network":
            changes["topology"] = value
        elif axis.key == "initial":
            changes["initial_state"] = value
        elif axis.key == "mode_start":
            modes = changes.get("topology", base.topology)
            changes["topology"] = (modes[0],) + tuple(
                dataclasses.replace(m, start=float(t)) for m, t in zip(modes[1:], value)
            )
        elif axis.key.endswith("_agents"):
            faults = faults.moved(axis.key.removesuffix("_agents"), value)
        else:
            kind = axis.key.removesuffix("_onset")
            if isinstance(value, tuple):  # one onset per agent: inf = healthy
                faults = faults.moved(kind, [i for i, v in enumerate(value) if math.isfinite(v)])
                per_agent = value
            else:
                onsets = getattr(faults, f"{kind}_onset")
                per_agent = tuple(value if math.isfinite(v) else v for v in onsets)
            moved: dict[str, Any] = {f"{kind}_onset": per_agent}
            faults = dataclasses.replace(faults, **moved)
    if faults is not base.faults:
        changes["faults"] = faults
    return base.replace(**changes)


def columns(axes: Sequence[StructureAxis]) -> list[str]:
    return [axis.key for axis in axes]


def column_values(axes: Sequence[StructureAxis], structure: np.ndarray) -> dict[str, np.ndarray]:
    """The results-table columns of the structure points ``structure`` (``(P,)`` ids)."""
    out: dict[str, np.ndarray] = {}
    positions = [digits(axes, int(s)) for s in structure]
    for k, axis in enumerate(axes):
        values = [axis.column(p[k]) for p in positions]
        text = any(isinstance(v, str) for v in values)
        out[axis.key] = np.asarray(values, dtype=object if text else np.float64)
    return out


# --- parsing ----------------------------------------------------------------------------------


class StructureReader(Checker):
    """Checks of a sweep file's ``[structure]`` table against its scenario."""

    def __init__(self, source: str, error: type, scenario: Scenario, base_dir: Path):
        super().__init__(source, error)
        self.scenario, self.base_dir = scenario, base_dir
        self.M = scenario.n_agents
        #: The ``network`` list as ``DIR/sweep.toml`` records it: every file's scenario as a
        #: table, so that the folder reads back wherever it is (None: no network files).
        self.recorded: list[dict] | None = None

    def axes(self, table: Mapping[str, Any]) -> tuple[StructureAxis, ...]:
        self.known(table, KEYS, "[structure]")
        out = []
        for key in KEYS:  # a fixed order: network first, so mode_start applies to its modes
            if key in table:
                out.append(getattr(self, key.split("_")[-1])(f"[structure] {key}", key, table))
        starts = next((a for a in out if a.key == "mode_start"), None)
        if starts is not None:
            count = len(self.modes_of(out)) - 1
            given = len(starts.values[0])  # type: ignore[index]
            if count == 0:
                replaced = any(a.key == "network" for a in out)
                what = "the networks have" if replaced else "the scenario has"
                self.fail("[structure] mode_start", f"{what} one mode; nothing switches")
            if given != count:
                self.fail(
                    "[structure] mode_start",
                    f"{given} start time(s) per value; allowed: {count}, one per mode after "
                    f"the first",
                )
        return tuple(out)

    def modes_of(self, axes: Sequence[StructureAxis]) -> tuple[TopologyMode, ...]:
        for axis in axes:
            if axis.key == "network":
                return axis.value(0, self.source)
        return self.scenario.topology

    def _list(self, where: str, value: Any, allowed: str = "a non-empty list of values") -> list:
        if not isinstance(value, list) or not value:
            self.fail(where, f"{shown_value(value)}; allowed: {allowed}")
        if len(value) > MAX_VALUES:
            self.fail(where, f"{len(value):,} values; allowed: at most {MAX_VALUES:,}")
        return value

    def distinct(self, where: str, values: Sequence[Any]) -> tuple[Any, ...]:
        """``values`` unless one repeats: a repeated structure would run twice and weigh twice
        in the mean of ``pareto --across``."""
        first: dict[Any, int] = {}
        for k, value in enumerate(values):
            if value in first:
                self.fail(
                    f"{where}[{k + 1}]",
                    f"the same value as {where.split()[-1]}[{first[value] + 1}]; allowed: each "
                    f"value once",
                )
            first[value] = k
        return tuple(values)

    def network(self, where: str, key: str, table: Mapping[str, Any]) -> StructureAxis:
        value = table[key]
        if isinstance(value, dict):
            return StructureAxis(key, self.generator(where, value))
        entries = self._list(where, value, "a non-empty list of scenario files")
        self.recorded = []
        modes = [self.file_modes(f"{where}[{k + 1}]", e) for k, e in enumerate(entries)]
        counts = {len(m) for m in modes}
        if len(counts) > 1:
            self.fail(where, f"the files have {sorted(counts)} modes; allowed: one count")
        if all(isinstance(e, dict) for e in entries):
            self.recorded = None  # the text holds every network already
        return StructureAxis(key, self.distinct(where, modes))

    def file_modes(self, where: str, entry: Any) -> tuple[TopologyMode, ...]:
        """The modes of one network: a scenario file's path (relative to the sweep file) or
        a scenario file's content as a table (what ``DIR/sweep.toml`` records)."""
        from masctl.model.scenario_file import load_scenario, parse_scenario, scenario_table

        if isinstance(entry, dict):
            name = "the table"
            try:
                other = parse_scenario(entry, self.source, self.base_dir, f"{where} ")
            except ConfigError as err:  # its message names the source and the key
                raise self.error(str(err)) from None
        else:
            if not isinstance(entry, str) or not entry:
                self.fail(where, f"{shown_value(entry)}; allowed: a scenario file's path")
            name = entry
            try:
                other = load_scenario(self.base_dir / entry)
            except ConfigError as err:
                self.fail(where, str(err))
            except (OSError, ValueError) as err:  # a NUL byte, a name too long
                self.fail(where, f"{shown_value(entry)}: not a usable path ({err})")
        if other.n_agents != self.M:
            self.fail(
                where,
                f"{name}: {other.n_agents} agents; allowed: the scenario's {self.M} (a "
                f"network axis keeps the number of agents)",
            )
        assert self.recorded is not None
        self.recorded.append(entry if isinstance(entry, dict) else scenario_table(other))
        return other.topology

    def generator(self, where: str, table: dict) -> Generated:
        self.known(table, GENERATOR_KEYS, where)
        if "generate" not in table:
            self.fail(f"{where}.generate", 'missing; e.g. generate = "tree"')
        samples = self.integer(f"{where}.samples", table.get("samples", 1), 1, MAX_VALUES)
        seed = self.integer(f"{where}.seed", table.get("seed", 0), 0, 2**32 - MAX_VALUES)
        if table["generate"] not in networks.RANDOM_KINDS and samples > 1:
            self.fail(
                f"{where}.samples",
                f"{samples}: generate = {shown_value(table['generate'])} draws nothing at random; "
                f"allowed: samples = 1 (samples of tree and digraph differ by their seed)",
            )
        recipe = {k: v for k, v in table.items() if k not in ("samples",)}
        if table["generate"] in networks.RANDOM_KINDS:  # the others take no seed
            recipe["seed"] = seed
        items = tuple(sorted(recipe.items(), key=lambda kv: kv[0]))
        generated = Generated(items, samples, seed, self.M)
        try:
            generated.mode(0, self.source)  # the recipe's errors now, with its keys
        except ConfigError as err:
            raise self.error(str(err)) from None
        return generated

    def agents(self, where: str, key: str, table: Mapping[str, Any]) -> StructureAxis:
        kind = key.removesuffix("_agents")
        onsets = getattr(self.scenario.faults, f"{kind}_onset")
        if not any(math.isfinite(t) for t in onsets):
            self.fail(
                where,
                f"the scenario has no {kind} fault to move; give one in its "
                f"[[faults.{kind}]] (onset, magnitude and bias of the moved fault)",
            )
        value = table[key]
        if value == "each":
            return StructureAxis(key, tuple((i,) for i in range(self.M)))
        allowed = f'"each", or a non-empty list of agent numbers 1..{self.M} (or lists of them)'
        out = []
        for k, entry in enumerate(self._list(where, value, allowed)):
            group = entry if isinstance(entry, list) else [entry]
            at = f"{where}[{k + 1}]"
            if not group:
                self.fail(at, "[]; allowed: agent numbers (no fault at all: an onset of inf)")
            agents = []
            for a in group:
                if isinstance(a, bool) or not isinstance(a, int) or not 1 <= a <= self.M:
                    self.fail(at, f"{shown_value(a)}; allowed: agent numbers 1..{self.M}")
                agents.append(a - 1)
            if len(set(agents)) != len(agents):
                self.fail(at, f"agent {listed(sorted(a + 1 for a in agents))}: one agent twice")
            out.append(tuple(sorted(agents)))
        return StructureAxis(key, self.distinct(where, out))

    def onset(self, where: str, key: str, table: Mapping[str, Any]) -> StructureAxis:
        kind = key.removesuffix("_onset")
        if not any(math.isfinite(t) for t in getattr(self.scenario.faults, f"{kind}_onset")):
            self.fail(where, f"the scenario has no {kind} fault; give one in [[faults.{kind}]]")
        values: list[Any] = []
        for k, v in enumerate(self._list(where, table[key], "a non-empty list of onsets [s]")):
            at = f"{where}[{k + 1}]"
            if isinstance(v, list):  # one onset per agent, inf for a healthy one
                if len(v) != self.M:
                    self.fail(at, f"{len(v)} onsets; allowed: one number or {self.M} (per agent)")
                if kind + "_agents" in table:
                    self.fail(at, f"per-agent onsets name the faulty agents; drop {kind}_agents")
                onsets = tuple(self.onset_time(at, o, inf_ok=True) for o in v)
                if not any(math.isfinite(o) for o in onsets):
                    self.fail(at, "every onset inf; allowed: at least one agent with a fault")
                values.append(onsets)
            else:
                values.append(self.onset_time(at, v, inf_ok=False))
        return StructureAxis(key, self.distinct(where, values))

    def onset_time(self, at: str, value: Any, inf_ok: bool) -> float:
        """An onset [s]: >= 0, at most the horizon (a later one never strikes); ``inf`` (never)
        where ``inf_ok``."""
        if inf_ok and isinstance(value, float) and value == math.inf:
            return value
        number = self.number(at, value, 0.0)
        if number > self.scenario.horizon:
            self.fail(
                at,
                f"{shown_value(value)}; allowed: onsets <= the horizon "
                f"{self.scenario.horizon:g} s (a later one never strikes)"
                + ("; inf for a healthy agent" if inf_ok else ""),
            )
        return number

    def start(self, where: str, key: str, table: Mapping[str, Any]) -> StructureAxis:
        horizon = self.scenario.horizon
        values = []
        for k, v in enumerate(self._list(where, table[key], "a non-empty list of start times [s]")):
            at = f"{where}[{k + 1}]"
            starts = v if isinstance(v, list) else [v]
            times = tuple(self.number(at, t, 0.0, strict=True) for t in starts)
            if any(t > horizon for t in times):
                self.fail(at, f"{shown_value(v)}; allowed: starts <= the horizon {horizon:g} s")
            if any(b <= a for a, b in zip(times, times[1:])):
                self.fail(at, f"{shown_value(v)}: allowed: increasing start times")
            values.append(times)
        counts = {len(t) for t in values}
        if len(counts) > 1:
            self.fail(where, f"{sorted(counts)} start times; allowed: one count (modes 2..K)")
        return StructureAxis(key, self.distinct(where, values))

    def state_rows(self, at: str, entry: Any) -> tuple:
        """One listed initial state: ``[x1, .., xn]`` for every agent, or one such row per agent."""
        M, n = self.M, self.scenario.n_states
        rows = (
            [entry] * M
            if isinstance(entry, list) and entry and not isinstance(entry[0], list)
            else entry
        )
        if not isinstance(rows, list) or len(rows) != M:
            self.fail(
                at, f"{shown_value(entry)}; allowed: {n} numbers, or {M} rows of {n} (per agent)"
            )
        out = []
        for i, row in enumerate(rows):
            if not isinstance(row, list) or len(row) != n:
                self.fail(f"{at}[{i + 1}]", f"{shown_value(row)}; allowed: {n} numbers")
            numbers = tuple(self.number(f"{at}[{i + 1}]", v) for v in row)
            if any(abs(v) > MAGNITUDE_LIMIT for v in numbers):
                self.fail(f"{at}[{i + 1}]", f"allowed: numbers of magnitude <= {MAGNITUDE_LIMIT:g}")
            out.append(numbers)
        return tuple(out)

    def listed_states(self, where: str, entries: list) -> list:
        return [
            self.state_rows(f"{where}[{k + 1}]", entry)
            for k, entry in enumerate(self._list(where, entries, "a non-empty list of states"))
        ]

    def initial(self, where: str, key: str, table: Mapping[str, Any]) -> StructureAxis:
        box = table[key]
        if isinstance(box, list):
            return StructureAxis(key, self.distinct(where, self.listed_states(where, box)))
        if not isinstance(box, dict):
            self.fail(
                where,
                "allowed: { low = [...], high = [...], samples = N, seed = S }, or a list of "
                "initial states",
            )
        self.known(box, INITIAL_KEYS, where)
        n = self.scenario.n_states
        bounds = []
        for name in ("low", "high"):
            value = box.get(name)
            if not isinstance(value, list) or len(value) != n:
                self.fail(f"{where}.{name}", f"{shown_value(value)}; allowed: {n} numbers")
            numbers = tuple(self.number(f"{where}.{name}", v) for v in value)
            big = next((v for v in numbers if abs(v) > MAGNITUDE_LIMIT), None)
            if big is not None:
                self.fail(
                    f"{where}.{name}",
                    f"{shown_value(big)}; allowed: numbers of magnitude <= {MAGNITUDE_LIMIT:g}",
                )
            bounds.append(numbers)
        if any(h <= lo for lo, h in zip(*bounds)):
            self.fail(where, f"low {bounds[0]} and high {bounds[1]}: allowed: low < high")
        if "samples" not in box:
            self.fail(f"{where}.samples", "missing; allowed: an integer >= 1, the draws")
        samples = self.integer(f"{where}.samples", box["samples"], 1, MAX_VALUES)
        seed = self.integer(f"{where}.seed", box.get("seed", 0), 0)
        return StructureAxis(key, InitialBox(bounds[0], bounds[1], samples, seed, self.M))


def check_scenarios(
    base: Scenario, axes: Sequence[StructureAxis], source: str, error: type
) -> None:
    """Every axis value on its own, applied to ``base`` (the first value of the other axes):
    a value whose scenario is refused (a mode start before its predecessor, a generated
    network that the hierarchy refuses) is named before any run."""
    for k, axis in enumerate(axes):
        stride = size(axes[k + 1 :])
        drawn = isinstance(axis.values, Generated | InitialBox)
        for j in range(min(axis.size, CHECKED_DRAWS) if drawn else axis.size):
            try:
                scenario_at(base, axes, j * stride, source)
            except (ScenarioError, TopologyError, ValueError) as err:
                raise error(f"{source}: [structure] {axis.key}[{j + 1}]: {err}") from None


# --- running a chunk --------------------------------------------------------------------------


@dataclass
class Call:
    """One simulator call of a chunk: the chunk's rows ``rows`` on one structure's scenario
    and fixed parameters."""

    rows: np.ndarray
    scenario: Scenario
    batched: dict[str, np.ndarray]
    seeds: np.ndarray
    params: dict


def chunk_inputs(spec, chunk: int, chunk_size: int) -> tuple:
    """A chunk's runs: (run ids, point ids, seeds, the design of its points)."""
    lo, hi = chunk * chunk_size, min((chunk + 1) * chunk_size, spec.n_runs)
    run, point, seed = spec.runs(lo, hi)
    return run, point, seed, spec.design(point)


def chunk_calls(spec, point: np.ndarray, seed: np.ndarray, batched: Mapping) -> list[Call]:
    """The calls of a chunk's runs (points ``point``, seeds ``seed``, swept ``batched``): one
    per structure it touches, in order (the sweep's one call without ``[structure]``)."""
    if not spec.structure:
        return [Call(np.arange(len(point)), spec.scenario, dict(batched), seed, spec.base_params)]
    which = np.asarray(point, np.int64) // spec.n_gain_points
    calls = []
    for s in dict.fromkeys(which.tolist()):
        rows = np.flatnonzero(which == s)
        scenario, params = spec.setting(s)
        swept = {k: np.asarray(v)[rows] for k, v in batched.items()}
        calls.append(Call(rows, scenario, swept, seed[rows], params))
    return calls


def call_size(spec, chunk_size: int) -> int:
    """The runs every call of a chunk is padded to, so that every call has one compiled shape:
    the chunk size, or a structure's runs where a chunk holds several structures."""
    if not spec.structure:
        return chunk_size
    return min(chunk_size, spec.n_gain_points * spec.seeds)


def simulate_chunk(
    spec,
    point: np.ndarray,
    seed: np.ndarray,
    batched: Mapping,
    *,
    x64: bool,
    devices: int | None,
    chunk_size: int,
) -> dict[str, np.ndarray]:
    """The metrics of a chunk's runs, call by call (`chunk_calls`), in the chunk's row order."""
    calls = chunk_calls(spec, point, seed, batched)
    return run_calls(
        calls, len(point), x64=x64, devices=devices, pad_to=call_size(spec, chunk_size)
    )


def run_calls(
    calls: Sequence[Call], n: int, *, x64: bool, devices: int | None, pad_to: int
) -> dict[str, np.ndarray]:
    """The metrics of ``n`` runs made by ``calls`` (each padded to ``pad_to`` runs), in row
    order: what a chunk's process, or the Dask worker it went to, computes."""
    from masctl.engine.points import simulate_runs

    out: dict[str, np.ndarray] = {}
    for call in calls:
        metrics = simulate_runs(
            call.scenario,
            call.batched,
            call.seeds,
            params=call.params,
            x64=x64,
            devices=devices,
            pad_to=pad_to,
        )
        if len(calls) == 1:
            return metrics
        for name, value in metrics.items():
            if name not in out:
                out[name] = np.empty((n, *value.shape[1:]), value.dtype)
            out[name][call.rows] = value
    return out


def network_scenarios(spec) -> list[Scenario]:
    """The sweep's scenario on each of its networks (the first `CHECKED_DRAWS` of a
    generator), or the scenario alone without a ``network`` axis: what the target gains are
    stated and checked for."""
    axis = next((a for a in spec.structure if a.key == "network"), None)
    if axis is None:
        return [spec.scenario]
    count = min(axis.size, CHECKED_DRAWS) if isinstance(axis.values, Generated) else axis.size
    return [spec.scenario.replace(topology=axis.value(j, spec.source)) for j in range(count)]


def networks_text(spec) -> str | None:
    """``networks.csv`` of a sweep with a ``network`` axis: one row per edge of every network,
    ``network,mode,start,from,to,weight`` (1-based agents as a scenario file's, ``from`` 0 the
    leader), so that every row of the results can be traced to its network; None without one."""
    axis = next((a for a in spec.structure if a.key == "network"), None)
    if axis is None:
        return None
    lines = ["network,mode,start,from,to,weight\n"]
    for j in range(axis.size):
        for k, mode in enumerate(axis.value(j, spec.source)):
            edges, leader = file_edges(mode)
            rows = [(0, i, w) for i, w in leader] + [(a, b, w) for a, b, w in edges]
            lines += [f"{j},{k + 1},{mode.start!r},{a},{b},{w!r}\n" for a, b, w in rows]
    return "".join(lines)
