"""masctl: batched JAX simulator of observer-based, event-triggered, fault-tolerant bipartite
consensus of nonlinear multi-agent systems.

Importing masctl changes nothing in the process and imports no JAX: each public name is
imported from its module on first use (so ``masctl --help`` and ``masctl pareto`` start without
JAX). For the speed and the rounding of the command line, call `masctl.configure_cpu()` before
the first JAX computation (one XLA device per core and masctl's code-generation flags; see
`masctl.base.cpu`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from masctl.base.version import __version__

#: Public name -> the module that defines it (imported on first use, PEP 562).
_EXPORTS = {
    "configure_cpu": "masctl.base.cpu",
    "enable_compilation_cache": "masctl.base.compilation_cache",
    "mechanism_H": "masctl.model.paper",
    "PARAMETERS": "masctl.params",
    "MasctlError": "masctl.base.errors",
    "ParameterError": "masctl.params",
    "default_params": "masctl.params",
    "parameter_names": "masctl.params",
    "with_overrides": "masctl.params",
    "BatchResult": "masctl.engine.runner",
    "RunResult": "masctl.engine.runner",
    "run": "masctl.engine.runner",
    "simulate": "masctl.engine.runner",
    "simulate_batch": "masctl.engine.runner",
    "Faults": "masctl.model.scenario",
    "Scenario": "masctl.model.scenario",
    "ScenarioError": "masctl.model.scenario",
    "paper_scenario": "masctl.model.scenario",
    "preset": "masctl.model.scenario",
    "RECORDABLE": "masctl.engine.simulation",
    "simulate_structures": "masctl.engine.structures",
    "network_family": "masctl.engine.structures",
    "fault_placements": "masctl.engine.structures",
    "TopologyError": "masctl.model.topology",
    "TopologyMode": "masctl.model.topology",
    "hierarchy": "masctl.model.topology",
    "random_signed_topology": "masctl.model.networks",
    "switching_tables": "masctl.model.topology",
    "load_results": "masctl.files.frames",
    "load_scenario": "masctl.model.scenario_file",
    "from_networkx": "masctl.model.netx",
    "to_networkx": "masctl.model.netx",
    # the extension API: what a mechanism or plant plug-in builds on (docs/extending.md)
    "Mechanism": "masctl.mechanisms",
    "Alias": "masctl.mechanisms",
    "Relaxed": "masctl.mechanisms",
    "Step": "masctl.mechanisms",
    "threshold": "masctl.mechanisms",
    "Plant": "masctl.plants",
    "ParamSpec": "masctl.params",
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'masctl' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


if TYPE_CHECKING:  # the names as mypy and editors see them
    from masctl.base.compilation_cache import enable_compilation_cache
    from masctl.base.cpu import configure_cpu
    from masctl.base.errors import MasctlError
    from masctl.engine.runner import BatchResult, RunResult, run, simulate, simulate_batch
    from masctl.engine.simulation import RECORDABLE
    from masctl.engine.structures import fault_placements, network_family, simulate_structures
    from masctl.files.frames import load_results
    from masctl.mechanisms import Alias, Mechanism, Relaxed, Step, threshold
    from masctl.model.networks import random_signed_topology
    from masctl.model.netx import from_networkx, to_networkx
    from masctl.model.paper import mechanism_H
    from masctl.model.scenario import Faults, Scenario, ScenarioError, paper_scenario, preset
    from masctl.model.scenario_file import load_scenario
    from masctl.model.topology import TopologyError, TopologyMode, hierarchy, switching_tables
    from masctl.params import (
        PARAMETERS,
        ParameterError,
        ParamSpec,
        default_params,
        parameter_names,
        with_overrides,
    )
    from masctl.plants import Plant
