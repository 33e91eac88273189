"""The same runs on many structures (networks, fault schedules, switch instants, initial states)
of one shape: `simulate_structures`.

Each device of a compiled call holds one structure and its runs (`masctl.engine.runner._compiled`
takes one `masctl.model.structure.Structure` per device), so the parents' gather reads indices that
are the same across that device's runs, and a call of ``devices`` chunks serves ``devices``
structures at once. Structures of another `masctl.model.structure.Layout` (a star against a tree, a
fault schedule that never switches) run as a program of their own: scenarios are grouped into
one program per shape and layout, never refused for it. Only a different number of agents or
states is refused, since the results would not stack.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from masctl.base.config import shown_value
from masctl.engine.noise import seed_keys
from masctl.engine.runner import BatchResult, _compiled, prepare_runs, stacked
from masctl.model.scenario import Scenario, ScenarioError
from masctl.model.structure import shape_of, structure_of
from masctl.params import ParameterError


def simulate_structures(
    scenarios: Sequence[Scenario],
    batched: Mapping[str, Any] | None = None,
    *,
    params: Mapping[str, Any] | None = None,
    seeds: Any = 0,
    x64: bool = False,
    devices: int | None = None,
) -> list[BatchResult]:
    """The runs of `masctl.simulate_batch` (``batched``, ``params``, ``seeds``) on each of
    ``scenarios``, one `BatchResult` per scenario, with the numbers `masctl.simulate_batch`
    gives each (bit for bit).

    Arguments:
        scenarios: scenarios with the same number of agents and states; the others of each
            scenario's fields may differ (scenarios of one shape share one compiled program).
        batched, params, seeds, x64: as `masctl.simulate_batch` (``params`` defaults to each
            scenario's own `Scenario.default_params`, whose known bounds follow its faults).
        devices: how many local devices a call spans, one structure per device (default:
            all).

    Raises:
        ScenarioError: a scenario of another number of agents or states, or no scenario.
    """
    scenarios = _checked(scenarios)
    if devices is not None and (
        isinstance(devices, bool) or not isinstance(devices, int | np.integer) or devices < 1
    ):
        raise ParameterError(
            f"devices = {shown_value(devices)}: allowed: an integer >= 1 (or None: all)"
        )
    import jax

    local = len(jax.local_devices())
    runs = [prepare_runs(s, batched, params, seeds, x64, (), 1, 1, None) for s in scenarios]
    chunks = [(k, start) for k, r in enumerate(runs) for start in range(0, r.padded, r.call)]
    n_dev = min(int(devices or local), local, len(chunks))
    dtype = next(iter(runs[0].leaves.values())).dtype
    structures = [structure_of(s, dtype) for s in scenarios]
    groups: dict[Any, list[tuple[int, int]]] = {}
    for k, start in chunks:
        groups.setdefault((shape_of(scenarios[k]), structures[k].layout), []).append((k, start))
    out: dict[tuple[int, int], dict[str, np.ndarray]] = {}
    for (shape, _), members in groups.items():
        for i in range(0, len(members), n_dev):
            part = members[i : i + n_dev]
            part = part + [part[-1]] * (n_dev - len(part))  # a short call repeats its last chunk
            result = _call(shape, part, runs, structures, n_dev)
            for j, chunk in enumerate(part[: len(members) - i]):
                out[chunk] = {name: value[j] for name, value in result.items()}
    results = []
    for k, r in enumerate(runs):
        pieces = [out[(k, start)] for start in range(0, r.padded, r.call)]
        metrics = {name: np.concatenate([p[name] for p in pieces])[: r.size] for name in pieces[0]}
        results.append(BatchResult(metrics))
    return results


def network_family(
    base: Scenario,
    count: int,
    seed: int = 0,
    *,
    camps: Sequence[Sequence[int]] | None = None,
    extra_edges: int = 0,
    mixed: bool = False,
) -> list[Scenario]:
    """``count`` scenarios like ``base`` (its M agents, faults, initial state, every other
    field) on random signed networks: network k is `masctl.model.networks.digraph` (a random tree
    plus ``extra_edges`` edges; ``mixed``: weights ±{1, 2, 3}) drawn with seed ``seed + k``, so
    that each is reproduced from its seed and named ``network-<seed>``; with ``camps`` (two
    lists of 1-based agents) each is re-signed so that its groups are those camps."""
    from masctl.model import networks

    for label, value, low in (("count", count, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise ScenarioError(f"{label} = {shown_value(value)}: allowed: an integer >= {low}")
    M = base.n_agents
    signs = None if camps is None else networks.camp_signs(camps, M)
    out = []
    for k in range(int(count)):
        mode = networks.digraph(M, int(seed) + k, extra_edges, mixed=mixed)
        if signs is not None:
            mode = networks.with_camps(mode, signs)
        out.append(base.replace(topology=(mode,), name=f"network-{int(seed) + k}"))
    return out


def fault_placements(
    base: Scenario,
    onset: float,
    *,
    kind: str = "sensor",
    agents: Sequence[int] | None = None,
) -> list[Scenario]:
    """One scenario per agent of ``agents`` (1-based; default: every agent): ``base`` with a
    ``kind`` (``"sensor"`` or ``"actuator"``) fault on that agent alone, from ``onset`` (s), and
    none of that kind on the others. The fault's magnitudes (gain and bias, or efficiency and
    bias) are those of ``base``'s first agent with a fault of that kind (the paper's when it
    has none); the other agents are healthy in that kind, the other kind is ``base``'s. Named
    ``<kind>-fault-<agent>``."""
    if kind not in ("sensor", "actuator"):
        raise ScenarioError(f"kind = {shown_value(kind)}: allowed: 'sensor', 'actuator'")
    M = base.n_agents
    chosen = list(range(1, M + 1)) if agents is None else list(agents)
    for agent in chosen:
        if (
            isinstance(agent, bool)
            or not isinstance(agent, int | np.integer)
            or not 1 <= agent <= M
        ):
            raise ScenarioError(f"agents: {shown_value(agent)}; allowed: agents 1 .. {M}")
    out = []
    for agent in chosen:
        faults = base.faults.moved(kind, (agent - 1,), onset)
        out.append(base.replace(faults=faults, name=f"{kind}-fault-{agent}"))
    return out


def _call(shape, part, runs, structures, n_dev) -> dict[str, np.ndarray]:
    """One compiled call: ``part`` holds one chunk ``(scenario, first run)`` per device; the
    metrics come back per chunk, ``(n_dev, call, ...)``."""
    call = runs[part[0][0]].call
    leaves = {
        name: np.concatenate([runs[k].leaves[name][start : start + call] for k, start in part])
        for name in runs[part[0][0]].leaves
    }
    seeds = np.concatenate([runs[k].seeds[start : start + call] for k, start in part])
    structure = stacked([structures[k] for k, _ in part])
    metrics, _ = _compiled(shape, leaves, seed_keys(seeds), structure, runs[0].options, n_dev)
    return {name: np.asarray(v).reshape((n_dev, call) + v.shape[1:]) for name, v in metrics.items()}


def _checked(scenarios: Any) -> list[Scenario]:
    """``scenarios`` as a non-empty list of valid scenarios of one number of agents and states."""
    if (
        isinstance(scenarios, Scenario | str | bytes)
        or not isinstance(scenarios, Sequence)
        or not scenarios
    ):
        raise ScenarioError(
            f"scenarios: {type(scenarios).__name__}; allowed: a non-empty list of "
            f"masctl.Scenario of one number of agents and states"
        )
    first = scenarios[0]
    for k, scenario in enumerate(scenarios):
        if not isinstance(scenario, Scenario):
            raise ScenarioError(
                f"scenarios[{k}]: {type(scenario).__name__}; allowed: a masctl.Scenario"
            )
        scenario.validated()
        for label, mine, theirs in (
            ("agents", scenario.n_agents, first.n_agents),
            ("states", scenario.n_states, first.n_states),
        ):
            if mine != theirs:
                raise ScenarioError(
                    f"scenarios[{k}]: {mine} {label}, scenarios[0] {theirs}; allowed: "
                    f"scenarios of one number of agents and states (their results stack)"
                )
    return list(scenarios)


__all__ = ["fault_placements", "network_family", "simulate_structures"]
