"""The same runs on many structures (networks, fault schedules, switch instants, initial states)
of one shape: `simulate_structures`.

Each device of a compiled call holds one structure and its runs (`masctl.runner._compiled`
takes one `masctl.structure.Structure` per device), so the parents' gather reads indices that
are the same across that device's runs, and a call of ``devices`` chunks serves ``devices``
structures at once. Structures of another `masctl.structure.Layout` (a star against a tree, a
fault schedule that never switches) run as a program of their own: scenarios are grouped into
one program per shape and layout, never refused for it. Only a different number of agents or
states is refused, since the results would not stack.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from masctl.config import shown_value
from masctl.noise import seed_keys
from masctl.params import ParameterError
from masctl.runner import BatchResult, _compiled, prepare_runs, stacked
from masctl.scenario import Scenario, ScenarioError
from masctl.structure import shape_of, structure_of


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


__all__ = ["simulate_structures"]
