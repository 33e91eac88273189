"""Tuning files (``*.tune.toml``): parsing and validation into a `TuneSpec` (docs/tuning.md).

Every key is checked before anything runs; a bad file is a `TuneError` naming the file, the key,
the value and what is allowed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from masctl.base.config import Checker, ConfigError, read_toml
from masctl.mechanisms import check_timing
from masctl.model.relaxed import check_relaxable
from masctl.model.scenario import Scenario, ScenarioError
from masctl.model.scenario_file import Overrides, scenario_from_table
from masctl.model.topology import TopologyMode
from masctl.params import ParameterError, check_value, spec_of


class TuneError(ConfigError):
    """A tuning file or option that `masctl tune` does not accept."""


#: Domains whose parameters are optimised as log(value) by default (when ``lower > 0``).
LOG_DOMAINS = ("positive", "unit_open", "nonnegative", "nonnegative_or_inf")
SCHEDULES = ("geometric", "linear", "constant")
#: Gradient estimators (docs/tuning.md, "Gradient estimators"): antithetic Gaussian smoothing
#: of the hard objective (`masctl.experiments.tune.smoothed`) or reverse mode through the relaxed
#: model (`masctl.experiments.tune.objective`).
ESTIMATORS = ("smoothed", "relaxed")


@dataclass(frozen=True)
class Tuned:
    """One tuned parameter: bounds, start value and whether it is optimised as log(value)."""

    name: str
    lower: float
    upper: float
    start: float
    log: bool

    def to_u(self, x):
        return np.log(x) if self.log else np.asarray(x, dtype=np.float64)

    def bounds_u(self) -> tuple[float, float]:
        return float(self.to_u(self.lower)), float(self.to_u(self.upper))


@dataclass(frozen=True)
class TuneSpec:
    """A parsed, validated tuning file (see sweeps/paper.tune.toml for every key)."""

    scenario: Scenario
    eval_scenario: Scenario
    base: dict
    tuned: tuple[Tuned, ...]
    agents: tuple[int, ...]  # 0-based
    lambdas: tuple[float, ...]
    lambda_list: bool
    seeds: tuple[int, ...]
    eval_seeds: tuple[int, ...]
    optimizer: str
    learning_rate: float
    steps: int
    options: dict = field(default_factory=dict)
    clip_norm: float | None = None
    t_start: float = 0.1
    t_end: float = 0.01
    schedule: str = "geometric"
    window: int = 50
    x64: bool = False
    estimator: str = "smoothed"
    pairs: int = 8
    sigma: float = 0.05
    direction_seed: int = 0
    #: ``[objective] networks``: the training networks (each a scenario's modes); J is the mean
    #: over them and the tuning seeds. Empty: the scenario's own network.
    networks: tuple[tuple[TopologyMode, ...], ...] = ()
    #: ``[evaluate] networks``: the held-out networks the result is checked on.
    eval_networks: tuple[tuple[TopologyMode, ...], ...] = ()

    def training(self) -> list[Scenario]:
        """The scenarios J is averaged over: the scenario on each training network."""
        return [self.scenario.replace(topology=net) for net in self.networks] or [self.scenario]

    def evaluation(self) -> list[Scenario]:
        """The scenarios the result is checked on: the evaluation scenario on each held-out
        network (on the training ones when none is held out)."""
        nets = self.eval_networks or self.networks
        return [self.eval_scenario.replace(topology=n) for n in nets] or [self.eval_scenario]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.tuned)

    def temperatures(self) -> np.ndarray:
        """T per optimisation step: geometric or linear from start to end, or constant."""
        k = np.arange(self.steps) / max(self.steps - 1, 1)
        if self.schedule == "constant":
            return np.full(self.steps, self.t_start)
        if self.schedule == "linear":
            return self.t_start + (self.t_end - self.t_start) * k
        return self.t_start * (self.t_end / self.t_start) ** k

    def make_optimizer(self):
        import optax

        opt = getattr(optax, self.optimizer)(learning_rate=self.learning_rate, **self.options)
        if self.clip_norm is not None:
            opt = optax.chain(optax.clip_by_global_norm(self.clip_norm), opt)
        return opt


#: Tables of a tuning file and their keys (None: checked by their own parser).
TABLES: dict[str, tuple[str, ...] | None] = {
    "scenario": None,  # masctl.model.scenario_file.scenario_from_table
    "parameters": None,  # fixed overrides of the base point, masctl.params
    "objective": ("agents", "lambda", "seeds", "networks"),
    "tune": None,  # one sub-table per parameter: TUNE_KEYS
    "optimizer": ("name", "learning_rate", "steps", "clip_norm", "options"),
    "temperature": ("start", "end", "schedule"),
    "gradient": ("estimator", "pairs", "sigma", "direction_seed", "window", "x64"),
    "evaluate": ("seeds", "horizon", "networks"),
}
TUNE_KEYS = ("lower", "upper", "start", "log")


def load_spec(path, overrides: Overrides | None = None, **changes) -> TuneSpec:
    """Read and validate a tuning TOML file, with the command line's ``overrides``
    (``--scenario``, ``--set``; `masctl.model.scenario_file.Overrides`) and ``changes`` as in
    `parse_spec`."""
    _, doc = read_toml(path, TuneError, "tuning file")
    if overrides is not None:
        doc = overrides.apply(doc)
    return parse_spec(doc, source=str(path), **changes)


def parse_spec(
    doc: Mapping[str, Any],
    horizon: float | None = None,
    eval_horizon: float | None = None,
    steps: int | None = None,
    source: str = "tuning file",
) -> TuneSpec:
    """Validate a tuning document; ``horizon``, ``eval_horizon``, ``steps`` override the file
    (the command line's ``--horizon``, ``--eval-horizon``, ``--steps``). A parameter both in
    ``[parameters]`` (or ``--set``) and in ``[tune]`` starts the tuning at that value."""
    check = Checker(source, TuneError)
    check.known(doc, TABLES, "")
    tables = {name: check.table(doc, name, required=name in _REQUIRED) for name in TABLES}
    for name, keys in TABLES.items():
        if keys is not None:
            check.known(tables[name], keys, f"[{name}]")

    scn_table = dict(tables["scenario"])
    if horizon is not None:
        scn_table["horizon"] = horizon
    try:
        scenario = scenario_from_table(scn_table, source, Path(source).parent)
    except ScenarioError as err:
        check.fail("[scenario]", str(err))
    ev = tables["evaluate"]
    eval_h = eval_horizon if eval_horizon is not None else ev.get("horizon", scenario.horizon)
    eval_h = check.number("[evaluate] horizon", eval_h, 0.0, strict=True)
    try:
        eval_scenario = scenario.replace(horizon=eval_h)
    except ScenarioError as err:
        check.fail("[evaluate] horizon", str(err))
    M, n = scenario.n_agents, scenario.n_states

    base = scenario.default_params()
    for name, value in tables["parameters"].items():
        try:
            base[name] = check_value(name, value, M, n)
        except ParameterError as err:
            check.fail(f"[parameters] {name}", str(err))

    if not tables["tune"]:
        check.fail("[tune]", "give at least one parameter, e.g. [tune.c1] lower = 1, upper = 50")
    tuned = tuple(
        _tuned(check, name, table, base[name] if name in base else None, M, n)
        for name, table in tables["tune"].items()
    )

    obj = tables["objective"]
    agents = obj.get("agents", [1])
    agents = list(range(1, M + 1)) if agents == "all" else agents
    agents = agents if isinstance(agents, list) else [agents]
    if not agents or any(
        not isinstance(a, int) or isinstance(a, bool) or not 1 <= a <= M for a in agents
    ):
        check.fail(
            "[objective] agents",
            f'{obj.get("agents")!r}; allowed: agent numbers 1..{M} (a number or a list) or "all"',
        )
    if "lambda" not in obj:
        check.fail("[objective] lambda", "missing; allowed: a number >= 0 or a list of them")
    lam = obj["lambda"]
    raw = lam if isinstance(lam, list) else [lam]
    if not raw:
        check.fail("[objective] lambda", "an empty list; allowed: a number >= 0 or a list")
    lambdas = tuple(check.number("[objective] lambda", v, 0.0) for v in raw)
    seeds = check.seeds("[objective] seeds", obj.get("seeds", [0]))
    eval_seeds = check.seeds("[evaluate] seeds", ev.get("seeds", []))
    shared = sorted(set(seeds) & set(eval_seeds))
    if shared:
        check.fail(
            "[evaluate] seeds",
            f"{shared} are also tuning seeds: the evaluation must use held-out seeds",
        )

    op = tables["optimizer"]
    name = op.get("name", "adam")
    _check_optimizer(check, name)
    options = op.get("options", {})
    if not isinstance(options, dict):
        check.fail("[optimizer] options", "must be a table of keyword arguments")
    clip = op.get("clip_norm")
    n_steps = op.get("steps", 30) if steps is None else steps

    temp = tables["temperature"]
    t_start = check.number("[temperature] start", temp.get("start", 0.1), 0.0, strict=True)
    t_end = check.number("[temperature] end", temp.get("end", t_start), 0.0, strict=True)
    schedule = check.choice("[temperature] schedule", temp.get("schedule", "geometric"), SCHEDULES)
    grad = tables["gradient"]
    spec = TuneSpec(
        scenario=scenario,
        eval_scenario=eval_scenario,
        base=base,
        tuned=tuned,
        agents=tuple(a - 1 for a in agents),
        lambdas=lambdas,
        lambda_list=isinstance(lam, list),
        seeds=seeds,
        eval_seeds=eval_seeds,
        optimizer=name,
        learning_rate=check.number(
            "[optimizer] learning_rate", op.get("learning_rate", 0.05), 0.0, strict=True
        ),
        steps=check.integer("[optimizer] steps", n_steps, 1),
        options=dict(options),
        clip_norm=None if clip is None else check.number("[optimizer] clip_norm", clip, 0.0, True),
        t_start=t_start,
        t_end=t_end,
        schedule=schedule,
        window=check.integer("[gradient] window", grad.get("window", 50), 0),
        x64=check.boolean("[gradient] x64", grad.get("x64", False)),
        estimator=check.choice(
            "[gradient] estimator", grad.get("estimator", "smoothed"), ESTIMATORS
        ),
        pairs=check.integer("[gradient] pairs", grad.get("pairs", 8), 1),
        sigma=check.number("[gradient] sigma", grad.get("sigma", 0.05), 0.0, strict=True),
        direction_seed=check.integer("[gradient] direction_seed", grad.get("direction_seed", 0), 0),
        networks=_networks(check, "[objective] networks", obj, scenario, source),
        eval_networks=_networks(check, "[evaluate] networks", ev, scenario, source),
    )
    if spec.networks and spec.estimator == "relaxed":
        check.fail(
            "[objective] networks",
            "the relaxed estimator differentiates one network; allowed with "
            'estimator = "smoothed" (the default)',
        )
    if spec.eval_networks and not spec.networks:
        check.fail("[evaluate] networks", "held-out networks need [objective] networks to train on")
    _check_held_out(check, spec.networks, spec.eval_networks)
    try:
        spec.make_optimizer()
    except TypeError as err:
        check.fail(f"[optimizer] {name}", str(err))
    try:
        check_timing(scenario.dt, base)
        check_timing(eval_scenario.dt, base)
        if spec.estimator == "relaxed":
            check_relaxable(base)
    except ParameterError as err:
        check.fail("[parameters]", str(err))
    return spec


#: Parameters that take discrete values (a mechanism code, a whole number of steps): swept in a
#: sweep file's grid, never tuned continuously.
from masctl.mechanisms import DISCRETE  # noqa: E402

_REQUIRED = ("objective", "tune", "optimizer", "evaluate")


def _networks(check: Checker, key: str, table: Mapping, scenario: Scenario, source: str) -> tuple:
    """``networks`` of a tuning table, in a sweep's ``[structure] network`` forms (a generator
    table, or scenario files whose modes are taken): every network's modes."""
    if "networks" not in table:
        return ()
    from masctl.experiments.sweep.structure import StructureReader

    reader = StructureReader(source, TuneError, scenario, Path(source).parent)
    try:
        axis = reader.network(key, "networks", table)
    except ConfigError as err:
        raise TuneError(str(err).replace("[structure] network", key)) from None
    return tuple(axis.value(j, source) for j in range(axis.size))


def _check_held_out(check: Checker, training: tuple, held_out: tuple) -> None:
    """Held-out networks are new networks of the training family: none is a training network
    (it would test on what was trained on), and each has the training networks' mode count."""
    shared = [k for k, net in enumerate(held_out) if net in training]
    if shared:
        check.fail(
            f"[evaluate] networks[{shared[0] + 1}]",
            f"{len(shared)} of the held-out networks are also training networks; allowed: "
            f"networks not in [objective] networks (another seed or another file)",
        )
    counts = {len(net) for net in training}
    for k, net in enumerate(held_out):
        if training and len(net) not in counts:
            check.fail(
                f"[evaluate] networks[{k + 1}]",
                f"{len(net)} mode(s); allowed: the training networks' {min(counts)} (one "
                f"family of networks)",
            )


def _tuned(check: Checker, name: str, table: Any, base: Any, M: int, n: int) -> Tuned:
    """One ``[tune.NAME]`` table: bounds in the parameter's domain, start inside them."""
    where = f"[tune.{name}]"
    try:
        spec = spec_of(name, n)
    except ParameterError as err:  # an unknown name, with a suggestion
        check.fail(where, str(err))
    if name in DISCRETE:
        check.fail(where, f"{name} takes discrete values; sweep it in a sweep file's [grid]")
    if not isinstance(table, dict):
        check.fail(where, "must be a table with lower and upper")
    check.known(table, TUNE_KEYS, where)
    if "lower" not in table or "upper" not in table:
        check.fail(where, "needs both lower and upper bounds")
    lo = check.number(f"{where} lower", table["lower"])
    hi = check.number(f"{where} upper", table["upper"])
    if not lo < hi:
        check.fail(where, f"lower = {lo} must be smaller than upper = {hi}")
    for label, bound in (("lower", lo), ("upper", hi)):
        try:
            check_value(name, bound, M, n)
        except ParameterError as err:
            check.fail(f"{where} {label}", str(err))
    start_arr = np.asarray(table.get("start", base), dtype=np.float64)
    if start_arr.ndim and not np.all(start_arr == start_arr.flat[0]):
        check.fail(
            where,
            f"its base value {start_arr.tolist()} differs per agent; tuning optimises one "
            "shared value: give start = a number",
        )
    start = check.number(f"{where} start", float(start_arr.flat[0]))
    if not lo <= start <= hi:
        check.fail(where, f"start value {start} is outside [{lo}, {hi}]")
    log = check.boolean(f"{where} log", table.get("log", spec.domain in LOG_DOMAINS and lo > 0))
    if log and lo <= 0:
        check.fail(where, f"log = true needs lower > 0 (got {lo})")
    return Tuned(name, lo, hi, start, log)


def _check_optimizer(check: Checker, name: Any) -> None:
    import optax

    candidate = getattr(optax, name, None) if isinstance(name, str) else None
    if candidate is None or not callable(candidate) or name.startswith("_"):
        check.fail(
            "[optimizer] name",
            f"{name!r}: not an optax optimiser (e.g. adam, sgd, adamw, lion, rmsprop)",
        )
