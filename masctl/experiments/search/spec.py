"""Search files (``*.search.toml``): a sweep file with a ``[search]`` table instead of ``[grid]``
and ``[random]`` (docs/search.md).

The ``[scenario]``, ``[parameters]`` and ``[run]`` tables and the axes are parsed and checked by
the sweep-file parser (`masctl.experiments.sweep.parse`), so names, bounds and messages are the
same; this module checks the rest of ``[search]``. Every problem is a `SearchError` naming the file,
the key, the value and what is allowed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from masctl.base.config import Checker, read_toml
from masctl.experiments.sweep.parse import SweepParser
from masctl.experiments.sweep.spec import CATEGORICAL, SweepError, SweepSpec
from masctl.model.metrics import ACCURACY, COMMUNICATION
from masctl.model.scenario_file import Overrides


class SearchError(SweepError):
    """A search file, option or results directory that `masctl search` refuses."""


#: The keys of ``[search]`` (``axes`` is parsed as the random axes of a sweep file).
SEARCH_KEYS = ("budget", "batch", "agent", "x", "y", "seed", "method", "reference", "axes")
DEFAULTS: dict[str, Any] = {
    "batch": 256,
    "agent": 1,
    "x": "triggers",
    "y": "mae",
    "seed": 0,
    "method": "surrogate",
}


@dataclass(frozen=True)
class SearchSpec:
    """A validated search: the sweep part (scenario, base parameters, axes, seeds) and the
    ``[search]`` settings. ``reference`` None means 1.1 x the base point's objectives."""

    sweep: SweepSpec
    budget: int
    batch: int
    agent: int | str
    x: str
    y: str
    seed: int
    method: str
    reference: tuple[float, float] | None

    @property
    def source(self) -> str:
        return self.sweep.source

    @property
    def axes(self):
        return self.sweep.random_axes

    @property
    def runs_per_point(self) -> int:
        """Every point runs every seed on every structure (``[structure]``)."""
        return self.sweep.seeds * self.sweep.n_structures

    @property
    def points_per_generation(self) -> int:
        return self.batch // self.runs_per_point

    @property
    def generations(self) -> int:
        return self.budget // self.batch

    def base_values(self) -> np.ndarray:
        """The base design's value on every axis, ``(n_axes,)``: point 0 of every search."""
        out = []
        for axis in self.axes:
            value = np.ravel(self.sweep.base_params[axis.name])
            out.append(float(value[0] if axis.agent is None else value[axis.agent - 1]))
        return np.asarray(out)

    def with_budget(self, budget: int) -> SearchSpec:
        """This search with another budget (``masctl search --budget``), checked like the file's."""
        _check_budget(Checker(self.source, SearchError), "--budget", budget, self.batch)
        return replace(self, budget=budget)


def load_search(path: str | Path, overrides: Overrides | None = None) -> SearchSpec:
    """Read and validate a search file, with the command line's ``overrides`` (``--scenario``,
    ``--horizon``, ``--set``); raises `SearchError` naming the file and the key."""
    text, doc = read_toml(path, SearchError, "search file")
    if overrides is None:
        return _parse(doc, text, str(path))
    return _parse(overrides.apply(doc), text, str(path), overrides.set_names)


def parse_search(text: str, source: str = "<string>") -> SearchSpec:
    """Validate search-file text (TOML) into a `SearchSpec`; ``source`` names it in errors."""
    from masctl.base.config import parse_toml

    return _parse(parse_toml(text, source, SearchError), text, source)


def _trigger_fixing() -> str:
    """How [parameters] fixes a trigger, from the registry (``H = 0, inf or ST's level for FT,
    RT, ST; mechanism = 1, 2 or 3 for periodic, dynamic, continuous``)."""
    from masctl import mechanisms

    def either(items: list[str]) -> str:
        return ", ".join(items[:-1]) + " or " + items[-1] if len(items) > 1 else items[0]

    by_key: dict[str, dict[str, str]] = {}
    for name, code in mechanisms.triggers().items():
        a = mechanisms.alias(name)
        pinned = {**a.fixed, **a.default}
        key = ", ".join(pinned) if pinned else "mechanism"
        shown = ", ".join(f"{v:g}" for v in pinned.values()) if pinned else str(code)
        by_key.setdefault(key, {})[name] = shown
    return "; ".join(
        f"{key} = {either(list(values.values()))} for {', '.join(values)}"
        for key, values in by_key.items()
    )


def _parse(
    doc: Mapping[str, Any], text: str, source: str, set_names: tuple[str, ...] = ()
) -> SearchSpec:
    from masctl.experiments.search.methods import METHODS

    check = Checker(source, SearchError)
    if "search" not in doc:
        check.fail("[search]", "missing table (a sweep file without one runs with masctl sweep)")
    check.table(doc, "search")
    check.known(doc["search"], SEARCH_KEYS, "[search]")
    axes = doc["search"].get("axes")
    for name in axes if isinstance(axes, dict) else ():
        if name in CATEGORICAL:
            fixed = _trigger_fixing() if name == "trigger" else "observer = 0 or 1"
            check.fail(
                f"[search] axes.{name}",
                f"{name} is categorical and a search's axes are continuous; fix it in "
                f"[parameters] ({fixed}) and run one search per value",
            )
    try:
        sweep = SweepParser(source, set_names).parse(doc, text)
    except SweepError as err:
        raise SearchError(str(err)) from None
    table = {**DEFAULTS, **(sweep.search or {})}
    if "budget" not in table:
        check.fail("[search] budget", "missing; give the hard-trigger runs to spend, e.g. 1024")
    seeds = sweep.seeds * sweep.n_structures  # the runs of one point
    batch = check.integer("[search] batch", table["batch"], 1)
    if batch % seeds:
        each, where = f"[run] seeds = {sweep.seeds}", ""
        if sweep.structure:
            each, where = f"{each} x {sweep.n_structures} structures", " on every structure"
        check.fail(
            "[search] batch",
            f"{batch} runs is not a multiple of {each} (every point runs every seed{where}); "
            f"allowed: a multiple of {seeds}, e.g. {seeds * max(1, batch // seeds)}",
        )
    budget = _check_budget(check, "[search] budget", table["budget"], batch)
    agent = table["agent"]
    M = sweep.scenario.n_agents
    if agent != "all" and (isinstance(agent, bool) or not isinstance(agent, int)):
        check.fail("[search] agent", f"{agent!r}; allowed: an agent number 1..{M} or 'all'")
    if agent != "all" and not 1 <= agent <= M:
        check.fail("[search] agent", f"{agent}; allowed: 1..{M} (agents from 1) or 'all'")
    x = check.choice("[search] x", table["x"], COMMUNICATION)
    y = check.choice("[search] y", table["y"], ACCURACY)
    seed = check.integer("[search] seed", table["seed"], 0, 2**32 - 1)
    method = check.choice("[search] method", table["method"], METHODS)
    reference = None
    if "reference" in table:
        raw = table["reference"]
        if not isinstance(raw, list) or len(raw) != 2:
            check.fail(
                "[search] reference",
                f"{raw!r}; allowed: [x, y], two numbers > 0 (default: 1.1 x the base point's)",
            )
        rx = check.number("[search] reference", raw[0], 0.0, strict=True)
        ry = check.number("[search] reference", raw[1], 0.0, strict=True)
        reference = (rx, ry)
    for axis in sweep.random_axes:
        value = np.ravel(sweep.base_params[axis.name])
        if axis.agent is None and not np.all(value == value[0]):
            check.fail(
                f"[search] axes.{axis.key}",
                f"the base value of {axis.name} differs between agents ({value.tolist()}); the "
                f"search's point 0 is the base design and needs one value: set {axis.name} in "
                f"[parameters] or search {axis.name}[i] per agent",
            )
    return SearchSpec(sweep, budget, batch, agent, x, y, seed, method, reference)


def _check_budget(check: Checker, key: str, budget: Any, batch: int) -> int:
    from masctl.engine.limits import MAX_RUNS

    budget = check.integer(key, budget, 1)
    if budget > MAX_RUNS:
        check.fail(
            key, f"{budget:,} runs; allowed: at most {MAX_RUNS:,} runs (as a sweep's design)"
        )
    if budget < batch:
        check.fail(key, f"{budget} runs is less than batch = {batch}; allowed: >= {batch}")
    if budget % batch:
        low, high = budget // batch * batch, (budget // batch + 1) * batch
        check.fail(
            key,
            f"{budget} runs is not a whole number of generations of batch = {batch} runs; "
            f"allowed: a multiple of {batch}, e.g. {low} or {high}",
        )
    return budget
