"""masctl: batched JAX simulator of observer-based, event-triggered, fault-tolerant bipartite
consensus of nonlinear multi-agent systems.

Importing masctl changes nothing in the process and imports no JAX: each public name is
imported from its module on first use (so ``masctl --help`` and ``masctl pareto`` start without
JAX). For the speed and the rounding of the command line, call `masctl.configure_cpu()` before
the first JAX computation (one XLA device per core and masctl's code-generation flags; see
`masctl.cpu`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any


def _version() -> str:
    """The version of pyproject.toml, its one source: the installed distribution's metadata,
    or in a source tree that is not installed, the ``[project]`` table of its pyproject.toml."""
    from importlib import metadata

    try:
        return metadata.version(__name__)
    except metadata.PackageNotFoundError:
        import tomllib
        from pathlib import Path

        try:
            with open(Path(__file__).resolve().parents[1] / "pyproject.toml", "rb") as f:
                return str(tomllib.load(f)["project"]["version"])
        except (OSError, ValueError, KeyError):
            return "unknown"


__version__ = _version()

#: Public name -> the module that defines it (imported on first use, PEP 562).
_EXPORTS = {
    "configure_cpu": "masctl.cpu",
    "enable_compilation_cache": "masctl.compilation_cache",
    "mechanism_H": "masctl.paper",
    "PARAMETERS": "masctl.params",
    "MasctlError": "masctl.errors",
    "ParameterError": "masctl.params",
    "default_params": "masctl.params",
    "parameter_names": "masctl.params",
    "with_overrides": "masctl.params",
    "BatchResult": "masctl.runner",
    "RunResult": "masctl.runner",
    "run": "masctl.runner",
    "simulate": "masctl.runner",
    "simulate_batch": "masctl.runner",
    "Faults": "masctl.scenario",
    "Scenario": "masctl.scenario",
    "ScenarioError": "masctl.scenario",
    "paper_scenario": "masctl.scenario",
    "preset": "masctl.scenario",
    "RECORDABLE": "masctl.simulation",
    "simulate_structures": "masctl.structures",
    "network_family": "masctl.structures",
    "fault_placements": "masctl.structures",
    "TopologyError": "masctl.topology",
    "TopologyMode": "masctl.topology",
    "hierarchy": "masctl.topology",
    "random_signed_topology": "masctl.networks",
    "switching_tables": "masctl.topology",
    "load_results": "masctl.frames",
    "load_scenario": "masctl.scenario_file",
    "from_networkx": "masctl.netx",
    "to_networkx": "masctl.netx",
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
    from masctl.compilation_cache import enable_compilation_cache
    from masctl.cpu import configure_cpu
    from masctl.errors import MasctlError
    from masctl.frames import load_results
    from masctl.networks import random_signed_topology
    from masctl.netx import from_networkx, to_networkx
    from masctl.paper import mechanism_H
    from masctl.params import (
        PARAMETERS,
        ParameterError,
        default_params,
        parameter_names,
        with_overrides,
    )
    from masctl.runner import BatchResult, RunResult, run, simulate, simulate_batch
    from masctl.scenario import Faults, Scenario, ScenarioError, paper_scenario, preset
    from masctl.scenario_file import load_scenario
    from masctl.simulation import RECORDABLE
    from masctl.structures import fault_placements, network_family, simulate_structures
    from masctl.topology import TopologyError, TopologyMode, hierarchy, switching_tables
