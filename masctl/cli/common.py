"""Arguments shared by the subcommands that build a scenario and a parameter set.

Importing this module imports no JAX (``masctl --help`` starts fast): the model's modules are
imported by the functions that use them, after the arguments are parsed.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, TypeVar

from masctl.base.config import SEED_LIMIT, listed
from masctl.model.integrators import INTEGRATORS

if TYPE_CHECKING:
    from masctl.model.scenario import Scenario
    from masctl.model.scenario_file import Overrides

T = TypeVar("T")


SCENARIO_HELP = "scenario file (TOML, docs/scenarios.md), e.g. scenarios/paper.toml"
HORIZON_HELP = "simulated time in seconds (default: the scenario's; the paper's is 30 s)"


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """--scenario --preset --horizon --dt --integrator --no-noise --x64."""
    group = parser.add_argument_group("scenario")
    group.add_argument("--scenario", metavar="FILE", default=None, help=SCENARIO_HELP)
    group.add_argument(
        "--preset", default=None, help="scenario preset (default: paper; or give --scenario)"
    )
    group.add_argument("--horizon", type=float, default=None, metavar="T", help=HORIZON_HELP)
    group.add_argument("--dt", type=float, default=None, help="time step (default: 1e-3 s)")
    group.add_argument(
        "--integrator",
        choices=INTEGRATORS.names(),
        default=None,
        help=f"integration scheme (default: {INTEGRATORS.names()[0]})",
    )
    group.add_argument("--no-noise", action="store_true", help="noise amplitude 0")
    group.add_argument("--x64", action="store_true", help="simulate in float64")


def add_parameter_arguments(parser: argparse.ArgumentParser) -> None:
    """--trigger --no-observer --set NAME=VALUE."""
    group = parser.add_argument_group("parameters")
    group.add_argument(
        "--trigger",
        type=_trigger,
        default=None,
        metavar="NAME",
        help=LazyHelp(lambda: f"trigger: {_trigger_help()}; see docs/model.md §4"),
    )
    group.add_argument(
        "--no-observer", action="store_true", help="switch the disturbance observer off (D̂ ≡ 0)"
    )
    group.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a parameter (repeatable); comma-separated values give "
        "one value per agent, e.g. --set c1=12 --set Gamma_bar=0.3,1,1,1",
    )


class LazyHelp(str):
    """A help text made when argparse formats it (``--help``), not when the parser is built:
    the trigger names come from the mechanism registry, imported only then."""

    def __new__(cls, make: Callable[[], str]) -> LazyHelp:
        text = super().__new__(cls, "(see --help)")
        text._make = make  # type: ignore[attr-defined]
        return text

    def __mod__(self, params):  # argparse expands every help text with ``help % params``
        return self._make() % params  # type: ignore[attr-defined]


def _trigger_help() -> str:
    from masctl.mechanisms import trigger_help

    return trigger_help()


def argument_type(parse: Callable[[str], T]) -> Callable[[str], T]:
    """An argparse type from a parser that raises ValueError (`ParameterError` included): its
    message becomes argparse's error for the argument."""

    def convert(text: str) -> T:
        try:
            return parse(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    convert.__name__ = parse.__name__
    return convert


def _trigger(text: str) -> str:
    """The --trigger type: `masctl.mechanisms.trigger_name` (imported when the option is
    given)."""
    from masctl.mechanisms import trigger_name

    return argument_type(trigger_name)(text)


def add_quiet_argument(parser: argparse.ArgumentParser) -> None:
    """--quiet (every command, `masctl.cli`): no progress bar on stderr; results, notes and
    errors still print."""
    parser.add_argument("--quiet", action="store_true", help="no progress bar on stderr")


def add_figure_arguments(parser: argparse.ArgumentParser) -> None:
    """--format and --dpi, on every command that writes figures (`masctl.analysis.plots.canvas`)."""
    group = parser.add_argument_group("figures")
    group.add_argument(
        "--format",
        choices=("png", "pdf", "svg"),
        default=None,
        help="figure format (default: png, or the extension of a figure path given)",
    )
    group.add_argument(
        "--dpi",
        type=_positive_float,
        default=None,
        metavar="N",
        help="figure resolution in dots per inch (default: each figure's own, 110-120)",
    )


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r}: allowed: a number > 0")
    return value


def add_override_arguments(parser: argparse.ArgumentParser, horizon: bool = True) -> None:
    """--scenario FILE, --set NAME=VALUE and (with ``horizon``) --horizon T on a command that
    reads a sweep, search or tuning file: they override the file's [scenario] and
    [parameters] (`masctl.model.scenario_file.Overrides`)."""
    group = parser.add_argument_group("overrides of the file")
    group.add_argument(
        "--scenario", metavar="FILE", default=None, help=SCENARIO_HELP + " instead of [scenario]"
    )
    if horizon:
        group.add_argument("--horizon", type=float, default=None, metavar="T", help=HORIZON_HELP)
    group.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="fix a parameter as in [parameters] (repeatable; refused for a swept one)",
    )


def overrides_from_args(args: argparse.Namespace, horizon: bool = True) -> Overrides:
    """The `Overrides` of `add_override_arguments`' options."""
    from masctl.model.scenario_file import Overrides

    return Overrides(
        scenario=args.scenario,
        horizon=args.horizon if horizon else None,
        sets=tuple(parse_sets(args.set).items()),
    )


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """--scenario FILE or --preset NAME, with --horizon, --dt, --integrator, --no-noise."""
    from masctl.model.scenario import ScenarioError, preset
    from masctl.model.scenario_file import load_scenario

    changes: dict = {}
    if args.horizon is not None:
        changes["horizon"] = args.horizon
    if args.dt is not None:
        changes["dt"] = args.dt
    if args.integrator is not None:
        changes["integrator"] = args.integrator
    if args.no_noise:
        changes["noise_amplitude"] = 0.0
    if args.scenario is not None:
        if args.preset is not None:
            raise ScenarioError("give --scenario FILE or --preset NAME, not both")
        return load_scenario(args.scenario, **changes)
    return preset(args.preset or "paper", **changes)


def seed(text: str) -> int:
    """An argparse type: a noise seed, an integer in [0, 2**32)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: allowed: an integer 0 .. 2**32 - 1") from None
    if not 0 <= value < SEED_LIMIT:
        raise argparse.ArgumentTypeError(
            f"{text}: allowed: an integer 0 .. {SEED_LIMIT - 1} (the noise key is 32-bit)"
        )
    return value


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: allowed: an integer >= 1")
    return value


def add_devices_argument(parser: argparse.ArgumentParser) -> None:
    """--devices N (>= 1; default: every local device) and --x64, as sweep and search take them."""
    parser.add_argument(
        "--devices",
        type=positive_int,
        default=None,
        metavar="N",
        help="local devices to shard over (default: all)",
    )
    parser.add_argument("--x64", action="store_true", help="simulate in float64")


def add_dask_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """--dask ADDRESS: run ``what`` on a Dask cluster (docs/cluster.md)."""
    parser.add_argument(
        "--dask",
        metavar="ADDRESS",
        default=None,
        help=f"run {what} on a Dask cluster: local:N (N worker processes here), "
        "tcp://HOST:PORT of a running scheduler, or a scheduler file; needs masctl[dask] "
        "(docs/cluster.md)",
    )


def dask_target(value: str | None):
    """The parsed --dask value (None when not given), with Dask checked to be installed, so
    that a bad value is refused before any work."""
    if value is None:
        return None
    from masctl.experiments.sweep.dask_pool import parse_target, require_distributed

    target = parse_target(value)
    require_distributed()
    return target


def parse_sets(items: list[str]) -> dict[str, str]:
    from masctl.params import ParameterError

    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise ParameterError(f"--set {item!r}: expected NAME=VALUE, e.g. --set c1=12")
        out[name.strip()] = value.strip()
    return out


def params_from_args(scenario: Scenario, args: argparse.Namespace) -> dict:
    """The scenario's parameters with --trigger, --no-observer and every --set applied
    (``--set NAME[i]=VALUE`` sets agent i's entry, agents numbered from 1, as in sweep files)."""
    import numpy as np

    from masctl.mechanisms import check_timing, trigger_overrides
    from masctl.params import ParameterError, parse_value, spec_of, with_overrides

    overrides: dict = {}
    if args.trigger is not None:
        overrides.update(trigger_overrides(args.trigger))
    if args.no_observer:
        overrides["observer"] = 0.0
    entries = {}
    for name, value in parse_sets(args.set).items():
        if name.endswith("]") and "[" in name:
            entries[name] = value
        else:
            overrides[name] = value
    M, n = scenario.n_agents, scenario.n_states
    params = with_overrides(scenario.default_params(), overrides, M, n)
    for name, text in entries.items():
        base, _, index = name[:-1].partition("[")
        spec_of(base, n)  # an unknown name is refused with its suggestion
        if not index.isdigit() or not 1 <= int(index) <= M:
            raise ParameterError(
                f"--set {name}={text}: agent {index!r}; allowed: 1..{M} (agents are numbered "
                f"from 1)"
            )
        entry = parse_value(base, text)
        if entry.ndim:
            raise ParameterError(f"--set {name}={text}: one agent's value must be one number")
        vector = np.array(np.broadcast_to(params[base], (M,)), np.float64)
        vector[int(index) - 1] = entry
        params = with_overrides(params, {base: vector}, M, n)
    check_timing(scenario.dt, params)
    return params


def target_gains_of(scenarios: Sequence[Scenario], force: bool) -> str:
    """`target_gains` of every scenario (refused on the first outside the band, unless
    ``force``), as one range."""
    ranges = [_target_range(scenario, force) for scenario in scenarios]
    low, high = min(r[0] for r in ranges), max(r[1] for r in ranges)
    return f"|kappa_i| {low:.3g} .. {high:.3g}"


def target_gains(scenario: Scenario, force: bool) -> str:
    """The range of the scenario's target gains ``|κ_i|`` as text (every command that runs a
    scenario states it); outside `masctl.model.topology.TARGET_GAIN_BAND` a `ScenarioError` naming
    the first agents, unless ``force``, which warns on stderr instead."""
    return target_gains_of([scenario], force)


def _target_range(scenario: Scenario, force: bool) -> tuple[float, float]:
    """The scenario's ``(min, max)`` of ``|κ_i|``, checked against the band as `target_gains`
    says."""
    import sys

    from masctl.model.scenario import ScenarioError
    from masctl.model.topology import (
        TARGET_GAIN_BAND,
        switching_tables,
        target_gain_range,
        target_gains_outside,
    )

    tables = switching_tables(scenario.topology)
    low, high = target_gain_range(tables)
    outside = target_gains_outside(tables)
    if not outside:
        return low, high
    shown = listed(
        (
            f"agent {i + 1} kappa = {kappa:.3g}"
            + (f" (mode {k + 1})" if tables.n_modes > 1 else "")
            for k, i, kappa in outside
        ),
        3,
    )
    problem = (
        f"scenario {scenario.name}: target gains outside {TARGET_GAIN_BAND[0]:g} <= |kappa_i| "
        f"<= {TARGET_GAIN_BAND[1]:g}: {shown} (kappa_i is the product of the weights "
        f"down the tree, docs/scenarios.md#target-gains)"
    )
    if not force:
        raise ScenarioError(
            f"{problem}; allowed: weights whose products stay in the band (e.g. weight = 1 "
            f"for a generated network), or --force to run it anyway"
        )
    print(f"masctl: warning: {problem}", file=sys.stderr)
    return low, high
