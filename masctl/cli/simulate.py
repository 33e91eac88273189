"""``masctl simulate``: one run, a per-agent table or one JSON object."""

from __future__ import annotations

import argparse
import sys

from masctl.cli.common import (
    add_figure_arguments,
    add_parameter_arguments,
    add_scenario_arguments,
    params_from_args,
    scenario_from_args,
    seed,
    target_gains,
)


def register(sub) -> None:
    parser = sub.add_parser(
        "simulate",
        help="simulate one run and print per-agent metrics",
        description="Simulate one closed-loop run of a scenario and print "
        "per-agent metrics (MAE, triggers = control updates, inter-event times).",
    )
    add_scenario_arguments(parser)
    add_parameter_arguments(parser)
    parser.add_argument(
        "--seed", type=seed, default=0, help="noise seed, 0 .. 2**32 - 1 (default 0)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument(
        "--plot",
        metavar="DIR",
        default=None,
        help="write standard figures of the run (PNG) into DIR (new, empty, or an earlier "
        "--plot folder)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="let --plot write into any non-empty folder, and run a scenario whose target "
        "gains |kappa_i| lie outside the band of docs/scenarios.md#target-gains",
    )
    add_figure_arguments(parser)
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """The result is printed (table or JSON) before the figures are drawn: a failing figure
    is reported on stderr (exit status 1) and loses nothing else."""
    from masctl.base.jsonutil import dumps
    from masctl.engine.runner import divergence, simulate

    scenario = scenario_from_args(args)
    kappa = target_gains(scenario, args.force)
    params = params_from_args(scenario, args)
    record: tuple[str, ...] = ()
    if args.plot:
        from masctl.analysis import plots
        from masctl.engine.runner import check_batch
        from masctl.files.outputs import claim_folder

        record = plots.RUN_SIGNALS
        check_batch(scenario, 1, x64=args.x64, record=record)  # before the folder is made
        claim_folder(args.plot, "masctl simulate --plot", args.force, flag="--plot")
    result = simulate(scenario, params, seed=args.seed, x64=args.x64, record=record)
    where = divergence(result, x64=args.x64)
    if args.json:
        print(dumps(result_json(result, where)), flush=True)
    else:
        print_table(result, where, kappa)
    if args.plot:
        try:
            written = plots.run_figures(result, args.plot)
        except Exception as err:  # the figures are optional: the result is already printed
            print(f"masctl simulate: error: figures not written: {err}", file=sys.stderr)
            return 1
        if not args.json:
            print(f"figures: {', '.join(str(p) for p in written)}")
    return 0


def result_json(result, where: dict | None = None) -> dict:
    """The ``--json`` document (non-finite numbers become null when written); ``where`` is
    `masctl.engine.runner.divergence` of a diverged run; ``target_gain_range`` the smallest and
    largest |κ_i|."""
    from masctl.model.topology import switching_tables, target_gain_range

    return {
        "agents": result.agents(),
        "diverged": result.diverged,
        **({"divergence": where} if where is not None else {}),
        "target_gain_range": list(target_gain_range(switching_tables(result.scenario.topology))),
        "parameters": result.parameters,
        "scenario": result.scenario.describe(),
        "seed": result.seed,
        "trigger": _trigger_name(result.parameters),
    }


def _trigger_name(params) -> str:
    """The run's trigger by name (FT, RT, ST, periodic, dynamic, ...), as ``--trigger`` and
    sweep files spell it: agent 1's ``mechanism`` with the largest H."""
    from masctl import mechanisms

    pinned = {name: _value(params, name) for name in mechanisms.fixed_parameters()}
    return mechanisms.trigger_label(int(_value(params, "mechanism")), pinned)


def _value(params, name: str) -> float:
    """Agent 1's value of a parameter; for H the largest entry, which names FT / RT / ST."""
    import numpy as np

    entries = np.ravel(params[name])
    return float(np.max(entries) if name == "H" else entries[0])


def _trigger_text(params) -> str:
    """The run's trigger and what sets it, e.g. ``ST (H = 0.6)``, ``periodic (every 0.005 s)``
    (each mechanism's `masctl.mechanisms.Mechanism.header`)."""
    from masctl import mechanisms

    code = int(_value(params, "mechanism"))
    return mechanisms.registered()[code].header(_trigger_name(params), lambda n: _value(params, n))


def print_table(result, where: dict | None = None, kappa: str = "") -> None:
    scn = result.scenario
    print(
        f"scenario {scn.name}: {scn.n_agents} agents x {scn.n_states} states, "
        f"T = {scn.horizon:g} s, dt = {scn.dt:g} s, {scn.integrator}, seed {result.seed}, "
        f"trigger {_trigger_text(result.parameters)}" + (f", {kappa}" if kappa else "")
    )
    header = (
        f"{'agent':>5} {'mae':>10} {'mae_true':>10} {'triggers':>8} {'min gap [s]':>12} "
        f"{'mean gap [s]':>13}"
    )
    print(header)
    print("-" * len(header))
    for row in result.agents():
        print(
            f"{row['agent']:>5} {row['mae']:>10.6f} {row['mae_true']:>10.6f} "
            f"{row['triggers']:>8} {row['min_inter_event']:>12.4f} "
            f"{row['mean_inter_event']:>13.4f}"
        )
    if result.diverged:
        print(f"DIVERGED: {divergence_text(result.scenario, where)}")


def divergence_text(scn, where: dict | None) -> str:
    """What diverged and when, for the table: the time, the first agents and how many."""
    what = "a state became non-finite or exceeded the divergence bound"
    if not where or where["step"] is None:
        return what
    return (
        f"{what} {scn.divergence_bound:g} at t = {where['time']:.6g} s (step {where['step']}): "
        f"first {_listed(where['first_agents'])}; {len(where['agents'])} of {scn.n_agents} "
        f"agents left the bound"
    )


def _listed(agents: list[int]) -> str:
    """'agent 3' / 'agents 3, 4' / 'agents 1, 2, ... and 12 more'."""
    from masctl.base.config import listed

    return f"agent{'s' if len(agents) > 1 else ''} {listed(agents, 8)}"
