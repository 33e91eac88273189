"""``masctl scenario FILE``: the resolved network of a scenario file (docs/scenarios.md)."""

from __future__ import annotations

import argparse

#: Up to this many agents the text output lists every agent.
LISTED_AGENTS = 64
#: Edges off the spanning tree named in the text output (--json lists every one).
UNUSED_LISTED = 10


def register(sub) -> None:
    parser = sub.add_parser(
        "scenario",
        help="check a scenario file and show its network: agents, layers, parents, camps, modes",
        description="Read and validate a scenario file (TOML, docs/scenarios.md) and print what "
        "the hierarchical algorithm makes of each topology mode: its layers, every agent's "
        "parent, gain a_i, group and target gain, the camps X1 / X2 and structural balance; "
        "the faults and the horizon. Nothing is simulated.",
    )
    parser.add_argument("file", metavar="FILE", help="scenario file, e.g. scenarios/paper.toml")
    parser.add_argument("--horizon", type=float, default=None, metavar="T", help="override T")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument(
        "--plot",
        metavar="PNG",
        default=None,
        help="draw the topology figure (one panel per mode; by layers beyond 16 agents, up to "
        "1000), .png, .pdf or .svg; an existing file is replaced only if it is a topology "
        "figure of masctl",
    )
    parser.add_argument(
        "--export",
        metavar="PATH",
        default=None,
        help="write the network: edges.csv (the edges_csv format), graph.graphml or graph.json "
        "(networkx node-link); one file per mode, STEM.modeK.SUFFIX, for several modes",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="let --plot and --export replace an existing file that masctl did not write",
    )
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from masctl.base.jsonutil import dumps
    from masctl.cli.common import target_gains
    from masctl.model.networks import summary
    from masctl.model.scenario import ScenarioError
    from masctl.model.scenario_file import load_scenario

    changes = {} if args.horizon is None else {"horizon": args.horizon}
    scenario = load_scenario(args.file, **changes)
    target_gains(scenario, force=True)  # a warning on stderr outside the band; nothing runs
    modes = summary(scenario.topology)
    if args.plot and scenario.n_agents > (drawn := _drawn_agents()):
        raise ScenarioError(
            f"--plot: {scenario.n_agents} agents; the figure draws up to {drawn} agents "
            f"by layers; export the network instead (--export graph.graphml) for a graph tool"
        )
    figure = _figure(args.plot, args.force) if args.plot else None
    if args.json:
        print(dumps({"scenario": scenario.describe(), "modes": modes}))
    else:
        print_network(scenario, modes)
    if args.export is not None:
        from masctl.files.export import export_and_report

        export_and_report(scenario, args.export, args.force, quiet=args.json)
    if figure is not None:
        from masctl.analysis.plots import plot_topologies, topology_panels

        saved = plot_topologies(topology_panels(scenario), figure)
        if not args.json:
            print(f"figure: {saved}")
    return 0


def _figure(path: str, force: bool):
    """The --plot file, checked before anything is printed: a figure extension, and no file
    replaced that is not a topology figure of masctl (unless ``force``)."""
    from masctl.analysis.plots.topology import TOPOLOGY_TITLE
    from masctl.files.outputs import claim_file, figure_file, figure_of

    out = figure_file(path, "--plot")
    ours = figure_of(TOPOLOGY_TITLE)
    return claim_file(out, ours, "a topology figure of masctl", force, "--plot")


def _drawn_agents() -> int:
    from masctl.analysis.plots.topology import DRAWN_AGENTS

    return DRAWN_AGENTS


def _agents(numbers: list[int]) -> str:
    if len(numbers) <= 12:
        return "{" + ", ".join(map(str, numbers)) + "}"
    return f"{len(numbers)} agents"


def print_network(scenario, modes: list[dict]) -> None:
    from masctl.base.config import listed

    f = scenario.faults
    print(
        f"scenario {scenario.name}: {scenario.n_agents} agents x {scenario.n_states} states, "
        f"T = {scenario.horizon:g} s, dt = {scenario.dt:g} s, {len(modes)} mode(s), "
        f"noise amplitude {scenario.noise_amplitude:g}"
    )
    for kind, onsets in (("sensor", f.sensor_onset), ("actuator", f.actuator_onset)):
        faulty = [(i + 1, t) for i, t in enumerate(onsets) if t != float("inf")]
        times = sorted({t for _, t in faulty})
        shown = ", ".join(
            f"t > {t:g} s: {_agents([i for i, s in faulty if s == t])}" for t in times
        )
        print(f"{kind} faults: {shown or 'none'}")
    for k, mode in enumerate(modes):
        balanced = "structurally balanced" if mode["structurally_balanced"] else "not balanced"
        print(
            f"mode {k + 1} from t = {mode['start']:g} s: {mode['edges']} edges + "
            f"{mode['leader_edges']} leader edge(s), {mode['layers']} layers"
            f"{' ' + str(mode['agents_per_layer']) if mode['layers'] <= 12 else ''}, "
            f"X1 (track y_d) {_agents(mode['X1'])}, X2 (track -y_d) {_agents(mode['X2'])}, "
            f"{balanced}, |kappa_i| {mode['target_range'][0]:.3g} .. "
            f"{mode['target_range'][1]:.3g}"
        )
        unused = mode["unused_edges"]
        if unused:
            named = listed((f"{j} -> {i}" for j, i, _ in unused), UNUSED_LISTED)
            print(
                f"  {len(unused)} edge(s) off the spanning tree, not read by the hierarchical "
                f"scheme (each agent follows its parent only): {named}"
            )
        if scenario.n_agents <= LISTED_AGENTS:
            print(f"  {'agent':>5} {'layer':>5} {'parent':>6} {'a_i':>8} {'s_i':>4} {'kappa_i':>9}")
            for i in range(scenario.n_agents):
                parent = mode["parent"][i]
                print(
                    f"  {i + 1:>5} {mode['layer'][i]:>5} {parent or 'y_d':>6} "
                    f"{mode['gain'][i]:>8g} {mode['sign'][i]:>+4d} {mode['target'][i]:>9g}"
                )
