"""Sweeps: TOML sweep files (`spec`), chunked sharded execution (`execute`) and the crash-safe
results directory (`store`). docs/sweeps.md has the file schema and the results
columns."""

from masctl.experiments.sweep.cluster import distributed_initialize
from masctl.experiments.sweep.execute import (
    DEFAULT_CHUNK_SIZE,
    SweepInterrupted,
    SweepOutcome,
    check_sweep,
    merge_sweep,
    run_sweep,
)
from masctl.experiments.sweep.sobol import sobol
from masctl.experiments.sweep.spec import (
    Axis,
    Design,
    RandomAxis,
    SweepError,
    SweepSpec,
    load_sweep,
    parse_sweep,
)
from masctl.experiments.sweep.store import SweepStore

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "SweepInterrupted",
    "SweepOutcome",
    "check_sweep",
    "distributed_initialize",
    "merge_sweep",
    "run_sweep",
    "sobol",
    "Axis",
    "Design",
    "RandomAxis",
    "SweepError",
    "SweepSpec",
    "load_sweep",
    "parse_sweep",
    "SweepStore",
]
