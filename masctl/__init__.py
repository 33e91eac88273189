"""masctl: batched JAX simulator of observer-based, event-triggered, fault-tolerant bipartite
consensus of nonlinear multi-agent systems.

Importing masctl before JAX splits the CPU into one XLA device per core (so a batch runs on all
cores, see `masctl.runner.simulate_batch`) unless ``MASCTL_NO_XLA_FLAGS`` is set.
"""

from masctl._xla import configure_xla as _configure_xla

_configure_xla()

from masctl.compilation_cache import enable_compilation_cache  # noqa: E402
from masctl.params import (  # noqa: E402
    PARAMETERS,
    ParameterError,
    default_params,
    parameter_names,
    trigger_H,
    with_overrides,
)
from masctl.runner import BatchResult, RunResult, run, simulate, simulate_batch  # noqa: E402
from masctl.scenario import Faults, Scenario, ScenarioError, paper_scenario, preset  # noqa: E402
from masctl.simulation import RECORDABLE  # noqa: E402
from masctl.topology import (  # noqa: E402
    TopologyError,
    TopologyMode,
    hierarchy,
    random_signed_topology,
    switching_tables,
)

__version__ = "0.1.0"

__all__ = [
    "enable_compilation_cache",
    "PARAMETERS",
    "ParameterError",
    "default_params",
    "parameter_names",
    "trigger_H",
    "with_overrides",
    "BatchResult",
    "RunResult",
    "run",
    "simulate",
    "simulate_batch",
    "Faults",
    "Scenario",
    "ScenarioError",
    "paper_scenario",
    "preset",
    "RECORDABLE",
    "TopologyError",
    "TopologyMode",
    "hierarchy",
    "random_signed_topology",
    "switching_tables",
    "__version__",
]
