"""Public entry points: one run (`run`, pure and vmappable), a host-side run (`simulate`) and a
batch of parameter sets sharded over every local device (`simulate_batch`).

Keys: a run's noise key is ``jax.random.key(seed)`` (`masctl.engine.noise.seed_keys`). Runs that
share a seed share their noise (common random numbers), so two parameter sets are compared on
the same disturbance; the key never depends on where a run sits in a batch, chunk or device.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from masctl.base.config import SEED_LIMIT, shown_value
from masctl.base.cpu import backend_started, warn_if_unconfigured
from masctl.engine import limits
from masctl.engine.noise import seed_keys
from masctl.engine.simulation import RECORDABLE, LoopOptions, simulate_core
from masctl.mechanisms import check_timing
from masctl.mechanisms.shapes import check_shapes
from masctl.model.metrics import METRIC_NAMES
from masctl.model.scenario import Scenario, ScenarioError
from masctl.model.structure import shape_of, structure_of
from masctl.params import (
    ParameterError,
    expand_params,
    validate_batched,
    validate_params,
    with_overrides,
)

#: Runs per device are padded to a multiple of this, so every run sits in full SIMD vectors
#: and gets bit-identical arithmetic whatever the batch size or its position in the batch:
#: 16 float32 lanes of a 512-bit vector, times the 2 that LLVM interleaves in the step loop
#: compiled as one function (`masctl.base.cpu`); at 16 runs per device that loop runs scalar.
LANES = 32


#: Runs per device in one compiled call (the default ``max_batch`` is this times the device
#: count). Up to 64 runs XLA compiles the step loop as one function (float32 and float64); beyond,
#: in float32, a reduction fusion appears in it and the loop falls back to ~60 runtime kernel
#: calls per step, which is slower per run. Verdict: 64 is the fastest call size measured
#: (docs/performance.md); results do not depend on it. A single run is padded to `LANES` only.
RUNS_PER_DEVICE = 64

#: Runs per device in one compiled call on an accelerator (a GPU): there every step launches the
#: same kernels whatever the call size, and each kernel spans ``M x B`` elements, so a call
#: needs tens of thousands of runs to occupy a GPU's ~10**5 resident threads. A guess from
#: that arithmetic, not a GPU measurement (docs/performance.md, "On a GPU"); `check_batch`
#: lowers it to what fits in half of a device's free memory.
ACCELERATOR_RUNS_PER_DEVICE = 65536


def runs_per_device(platform: str) -> int:
    """Default runs per device in one compiled call on ``platform`` (``"cpu"``, ``"gpu"``...)."""
    return RUNS_PER_DEVICE if platform == "cpu" else ACCELERATOR_RUNS_PER_DEVICE


def _dtype(x64: bool):
    if x64 and not jax.config.read("jax_enable_x64"):
        jax.config.update("jax_enable_x64", True)
    return jnp.float64 if x64 else jnp.float32


def run(
    scenario: Scenario, params: Mapping[str, Any], key, record: Sequence[str] = (), every: int = 1
):
    """One closed-loop run as a pure JAX function: metrics ``(M,)`` and recorded signals.

    ``params`` has every canonical name (scalars or ``(M,)``); ``key`` is a PRNG key
    (``jax.random.key(seed)`` reproduces `simulate_batch`'s draws for that seed). This is
    the reference semantics of the batch API: ``jax.vmap(run, (None, 0, 0))`` over parameter
    sets equals `simulate_batch`.
    """
    _check_scenario(scenario)
    _check_every(every)
    if not isinstance(params, Mapping):
        raise ParameterError(
            f"params: {type(params).__name__}; allowed: a mapping of names to values"
        )
    concrete = not any(isinstance(v, jax.core.Tracer) for v in params.values())
    params = validate_params(params, scenario.n_agents, scenario.n_states, values=concrete)
    dtype = jnp.asarray(params["c1"]).dtype
    dtype = dtype if jnp.issubdtype(dtype, jnp.floating) else jnp.float32
    leaves = expand_params(scenario, params, 1, dtype)
    options = LoopOptions(record=tuple(record), every=every)
    is_key = isinstance(key, jax.Array) and jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
    if not is_key or key.shape != ():
        raise ParameterError(
            f"key = {shown_value(key)}: allowed: one typed PRNG key, jax.random.key(seed) "
            f"(inside vmap: one key per run)"
        )
    result, trajectory = simulate_core(scenario, leaves, jax.random.key_data(key)[None], options)
    return ({k: v[0] for k, v in result.items()}, {k: v[:, 0] for k, v in trajectory.items()})


@functools.partial(jax.jit, static_argnames=("scenario", "options", "n_devices"))
def _compiled(scenario, leaves, key_data, structure, options, n_devices):
    """The compiled batch: ``scenario`` is a shape (`masctl.model.structure.shape_of`),
    ``structure`` the traced tree, switch steps and initial state, one per device (a leading axis of
    ``n_devices``), shared by that device's runs."""

    def core(leaves, key_data, structure):
        own = jax.tree_util.tree_map(lambda leaf: leaf[0], structure)  # this device's
        return simulate_core(scenario, leaves, key_data, options, own)

    if n_devices == 1:
        return core(leaves, key_data, structure)
    mesh = Mesh(np.asarray(jax.local_devices()[:n_devices]), ("batch",))
    sharded = jax.shard_map(
        core,
        mesh=mesh,
        in_specs=(PartitionSpec("batch"),) * 3,
        out_specs=(PartitionSpec("batch"), PartitionSpec(None, "batch")),
        check_vma=False,
    )
    return sharded(leaves, key_data, structure)


def compiled_args(scenario: Scenario, leaves, key_data, options: LoopOptions, n_devices: int):
    """The arguments of `_compiled` for one call of `simulate_batch` on ``scenario``: its shape
    (`masctl.model.structure.shape_of`) is the static argument and its structure a traced one, so
    every scenario of one shape and layout runs one program (``_compiled.lower(*args)`` gives
    that program)."""
    structure = structure_of(scenario, next(iter(leaves.values())).dtype)
    return (
        shape_of(scenario),
        leaves,
        key_data,
        stacked([structure] * n_devices),
        options,
        n_devices,
    )


def stacked(structures: Sequence[Any]) -> Any:
    """Structures of one layout stacked on a leading axis, one per device (host arrays)."""
    return jax.tree_util.tree_map(lambda *leaves: np.stack(leaves), *structures)


@dataclass
class BatchResult:
    """Metrics of a batch (``(B, M)`` arrays, ``diverged`` ``(B,)``) and recorded signals
    (``(steps, B, ...)``), as NumPy arrays; ``time`` holds the recorded step starts."""

    metrics: dict[str, np.ndarray]
    trajectory: dict[str, np.ndarray] = field(default_factory=dict)
    time: np.ndarray | None = None

    @property
    def diverged(self) -> np.ndarray:
        return self.metrics["diverged"]

    def __repr__(self) -> str:
        B, M = np.shape(self.metrics["mae"])
        recorded = f", recorded: {', '.join(self.trajectory)}" if self.trajectory else ""
        return (
            f"BatchResult({B} runs x {M} agents, {int(np.sum(self.diverged))} diverged{recorded})"
        )

    def to_dataframe(self):
        """The metrics as a pandas DataFrame, one row per run and agent (`masctl.files.frames`)."""
        from masctl.files.frames import batch_frame

        return batch_frame(self)


def batch_layout(
    size: int,
    devices: int | None = None,
    max_batch: int | None = None,
    per_device: int | None = None,
) -> tuple[int, int, int]:
    """How `simulate_batch` runs ``size`` runs: (devices, runs per compiled call, runs after
    padding to whole calls).

    A call holds at most ``max_batch`` runs (default: ``per_device``, else `runs_per_device` of
    the platform, times the devices), padded to whole `LANES` per device. On a CPU every call of
    a large batch has that size (one program for every batch size); on an accelerator a batch
    larger than one call is cut into equal calls, so that padding never adds most of a call."""
    if devices is not None and devices < 1:
        raise ParameterError(f"devices = {devices}: allowed: an integer >= 1 (or None: all)")
    n_dev = max(1, min(devices or len(jax.local_devices()), size))
    platform = _platform(devices)
    lanes = n_dev * LANES
    if max_batch is None:
        max_batch = n_dev * (per_device or runs_per_device(platform))
    most = max(max_batch, 1)
    calls = 1 if platform == "cpu" else -(-size // most)
    call = -(-min(-(-size // calls), most) // lanes) * lanes
    return n_dev, call, -(-size // call) * call


def _platform(devices: int | None) -> str:
    """The local devices' platform. With the device count given and JAX's backend not yet
    started, ``"cpu"``, a provisional layout that starts nothing: `masctl sweep` checks a sweep
    this way before ``jax.distributed`` starts the runtime, and checks it again after."""
    if devices is not None and not backend_started():
        return "cpu"
    return jax.local_devices()[0].platform


def check_batch(
    scenario: Scenario,
    size: int,
    *,
    x64: bool = False,
    record: Sequence[str] = (),
    every: int = 1,
    devices: int | None = None,
    max_batch: int | None = None,
) -> tuple[int, int, int]:
    """The limits `simulate_batch` checks before it allocates anything (`masctl.engine.limits`:
    steps per run, memory of a call and of the host arrays), for a caller to check a batch ahead of
    other work; returns `batch_layout`. Raises `masctl.engine.limits.LimitError`."""
    memory = limits.device_memory(jax.local_devices()[: devices or None])
    per_device = None
    if memory is not None and max_batch is None:
        per_device = _runs_that_fit(scenario, x64, tuple(record), memory // 2)
    n_dev, call, padded = batch_layout(size, devices, max_batch, per_device)
    what = "this run" if size == 1 else f"a batch of {size:,} runs"
    limits.check_run(scenario, padded, call, x64, tuple(record), every, what, n_dev, memory)
    return n_dev, call, padded


def _runs_that_fit(scenario: Scenario, x64: bool, record: tuple[str, ...], memory: int) -> int:
    """Runs per device of an accelerator's default call: `ACCELERATOR_RUNS_PER_DEVICE`, fewer
    where a call's arrays (`masctl.engine.limits.call_bytes`, linear in the runs) would pass
    ``memory``; at least `LANES`."""
    b = 8 if x64 else 4
    one, two = (sum(limits.call_bytes(scenario, runs, b, record).values()) for runs in (1, 2))
    per_run = max(two - one, 1)
    fit = (memory - (one - per_run)) // per_run // LANES * LANES
    return int(max(LANES, min(ACCELERATOR_RUNS_PER_DEVICE, fit)))


def simulate_batch(
    scenario: Scenario,
    batched: Mapping[str, Any] | None = None,
    *,
    params: Mapping[str, Any] | None = None,
    seeds: Any = 0,
    x64: bool = False,
    record: Sequence[str] = (),
    every: int = 1,
    devices: int | None = None,
    max_batch: int | None = None,
) -> BatchResult:
    """Simulate many parameter sets at once, sharded over the local devices.

    Arguments:
        scenario: the static structure (`masctl.paper_scenario()` etc.).
        batched: swept parameters, each ``(B,)`` (one value per run) or ``(B, M)``.
        params: shared parameters (defaults: ``scenario.default_params()``).
        seeds: noise seed per run, an int (all runs) or ``(B,)`` ints.
        x64: simulate in float64 (enables JAX's x64 mode).
        record: names from `RECORDABLE` to record per step; ``every`` decimates them.
        devices: how many local devices to shard over (default: all that divide evenly).
        max_batch: runs per compiled call (default: `runs_per_device` per device: 64 on a CPU,
            up to 65,536 on an accelerator, `batch_layout`); a larger batch runs as a sequence
            of such calls. Results do not depend on it.
    """
    runs = prepare_runs(scenario, batched, params, seeds, x64, record, every, devices, max_batch)
    parts = []
    for start in range(0, runs.padded, runs.call):  # same shape every call: one compilation
        rows = slice(start, start + runs.call)
        call_leaves = {k: v[rows] for k, v in runs.leaves.items()}
        keys = seed_keys(runs.seeds[rows])
        args = compiled_args(scenario, call_leaves, keys, runs.options, runs.devices)
        parts.append(_compiled(*args))
    size = runs.size
    result = {k: np.concatenate([np.asarray(p[0][k]) for p in parts])[:size] for k in parts[0][0]}
    trajectory = {
        k: np.concatenate([np.asarray(p[1][k]) for p in parts], axis=1)[:, :size]
        for k in parts[0][1]
    }
    time = (np.arange(0, scenario.n_steps, every) * scenario.dt) if record else None
    return BatchResult(result, trajectory, time)


class PreparedRuns(NamedTuple):
    """A checked batch laid out for compiled calls (`prepare_runs`): parameter ``leaves`` and
    ``seeds`` of ``padded`` runs (the first ``size`` are the batch's), ``call`` runs per call
    over ``devices`` devices, the loop's ``options``."""

    leaves: dict[str, np.ndarray]
    seeds: np.ndarray
    size: int
    padded: int
    call: int
    devices: int
    options: LoopOptions


def prepare_runs(
    scenario: Scenario,
    batched: Mapping[str, Any] | None,
    params: Mapping[str, Any] | None,
    seeds: Any,
    x64: bool,
    record: Sequence[str],
    every: int,
    devices: int | None,
    max_batch: int | None,
) -> PreparedRuns:
    """`simulate_batch`'s checks (each refusal names its argument) and its host-side layout:
    padded NumPy leaves, built once and sliced per call."""
    _check_arguments(scenario, batched, record, every, x64, devices, max_batch)
    warn_if_unconfigured()
    defaults = scenario.default_params()
    M, n = scenario.n_agents, scenario.n_states
    base = defaults if params is None else validate_params(params, M, n, defaults)
    batched, size = validate_batched(scenario, batched or {})
    check_timing(scenario.dt, base, batched)
    seeds_arr = _seed_array(seeds)
    if seeds_arr.ndim != 1:
        raise ParameterError(
            f"seeds: shape {np.shape(seeds)}; allowed: an int, or shape ({size or 'batch'},)"
        )
    if seeds_arr.shape[0] == 0:
        raise ParameterError("seeds: no values; allowed: an int, or one per run")
    if size and seeds_arr.shape[0] not in (1, size):
        raise ParameterError(
            f"seeds: {seeds_arr.shape[0]} values for a batch of {size} runs; allowed: one "
            f"seed, or shape ({size},): one per run"
        )
    size = max(size, seeds_arr.shape[0], 1)
    seeds_arr = np.broadcast_to(seeds_arr, (size,))
    check_shapes(scenario, size)  # plug-ins' arrays with the run's real shapes, before compiling
    unknown = [name for name in record if name not in RECORDABLE]
    if unknown:
        raise ParameterError(
            f"record: unknown signal(s) {unknown}; allowed: {', '.join(RECORDABLE)}"
        )
    for name, value in [*base.items(), *batched.items()]:
        limits.check_representable(name, value, x64)
    n_dev, call, padded = check_batch(
        scenario, size, x64=x64, record=record, every=every, devices=devices, max_batch=max_batch
    )
    pad = padded - size
    dtype = _dtype(x64)
    batched_padded = {
        k: np.concatenate([v, np.repeat(v[-1:], pad, axis=0)]) for k, v in batched.items()
    }
    seeds_padded = np.concatenate([seeds_arr, np.repeat(seeds_arr[-1:], pad)])
    # NumPy leaves, built once and sliced per call: each call then only transfers its slice
    # (eager JAX broadcasts and re-sharding cost time per call, and at the whole padded shape
    # they would compile anew for every batch size). Keys per call: one shape, one compile.
    leaves = expand_params(scenario, base, padded, dtype, batched_padded, xp=np)
    options = LoopOptions(record=tuple(record), every=every)
    return PreparedRuns(leaves, seeds_padded, size, padded, call, n_dev, options)


def _check_scenario(scenario: Any) -> None:
    """``scenario`` is a valid `Scenario` (`Scenario.validated`, host side, before any work)."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(
            f"scenario: {type(scenario).__name__} {shown_value(scenario)}; allowed: a "
            f"masctl.Scenario (masctl.paper_scenario(), masctl.preset(NAME), "
            f"masctl.load_scenario(FILE))"
        )
    scenario.validated()


def _check_every(every: Any) -> None:
    if isinstance(every, bool) or not isinstance(every, int | np.integer) or every < 1:
        raise ParameterError(f"every = {every!r}: allowed: an integer >= 1")


def _check_arguments(
    scenario: Any,
    batched: Any,
    record: Any,
    every: Any,
    x64: Any,
    devices: Any,
    max_batch: Any,
) -> None:
    """The types of `simulate_batch`'s arguments, each refused by name with a masctl error
    (`ScenarioError`, `ParameterError`), never an AttributeError from deep inside."""
    _check_scenario(scenario)
    if batched is not None and not isinstance(batched, Mapping):
        raise ParameterError(
            f"batched: {type(batched).__name__}; allowed: a mapping of names to arrays of shape "
            f"(batch,) or (batch, M), e.g. {{'c1': [10.0, 20.0]}}"
        )
    if isinstance(record, str) or not (
        isinstance(record, Sequence) and all(isinstance(r, str) for r in record)
    ):
        raise ParameterError(
            f"record: {shown_value(record)}; allowed: a list of names of {', '.join(RECORDABLE)}"
        )
    _check_every(every)
    if not isinstance(x64, bool | np.bool_):
        raise ParameterError(f"x64 = {shown_value(x64)}: allowed: True, False")
    for label, value in (("devices", devices), ("max_batch", max_batch)):
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1
        ):
            raise ParameterError(
                f"{label} = {shown_value(value)}: allowed: an integer >= 1 (or None)"
            )


def _seed_array(seeds: Any) -> np.ndarray:
    """Seeds as int64, each checked to lie in [0, 2**32) (the noise key is 32-bit: a larger
    seed would silently wrap onto a smaller one)."""
    arr = np.atleast_1d(np.asarray(seeds))
    if arr.dtype.kind not in "iu":
        try:
            values = [int(v) for v in arr.ravel()]
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(f"seeds: {shown_value(seeds)}; allowed: integers") from None
        if any(v != w for v, w in zip(values, arr.ravel())):
            raise ParameterError(f"seeds: {shown_value(seeds)}; allowed: integers")
        bad = [v for v in values if not 0 <= v < SEED_LIMIT]
        if bad:
            _bad_seed(bad[0])
        return np.asarray(values, np.int64).reshape(arr.shape)
    if arr.size and (arr.min() < 0 or arr.max() >= SEED_LIMIT):
        _bad_seed(int(arr.min() if arr.min() < 0 else arr.max()))
    return arr.astype(np.int64)


def _bad_seed(seed: int) -> None:
    raise ParameterError(
        f"seed {seed}: allowed: integers 0 .. {SEED_LIMIT - 1} (the noise key is 32-bit)"
    )


@dataclass
class RunResult:
    """One run: per-agent metrics ``(M,)``, ``diverged``, parameters and recorded signals."""

    scenario: Scenario
    parameters: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    diverged: bool
    seed: int
    trajectory: dict[str, np.ndarray] = field(default_factory=dict)
    time: np.ndarray | None = None

    def __repr__(self) -> str:
        scn = self.scenario
        mae = ", ".join(f"{float(v):.4g}" for v in self.metrics["mae"])
        triggers = ", ".join(f"{float(v):.0f}" for v in self.metrics["triggers"])
        recorded = f", recorded: {', '.join(self.trajectory)}" if self.trajectory else ""
        return (
            f"RunResult({scn.name}, {scn.n_agents} agents, T = {scn.horizon:g} s, seed "
            f"{self.seed}, diverged={self.diverged}, mae=[{mae}], triggers=[{triggers}]"
            f"{recorded})"
        )

    def to_dataframe(self):
        """The recorded signals as a pandas DataFrame indexed by time (`masctl.files.frames`)."""
        from masctl.files.frames import trajectory_frame

        return trajectory_frame(self)

    def agents(self) -> list[dict[str, Any]]:
        """Per-agent metric rows, agents numbered from 1 as in the paper."""
        rows = []
        for i in range(self.scenario.n_agents):
            row: dict[str, Any] = {"agent": i + 1}
            for name in METRIC_NAMES:
                value = float(self.metrics[name][i])
                row[name] = int(value) if name == "triggers" and np.isfinite(value) else value
            rows.append(row)
        return rows


def simulate(
    scenario: Scenario,
    params: Mapping[str, Any] | None = None,
    *,
    seed: int = 0,
    overrides: Mapping[str, Any] | None = None,
    x64: bool = False,
    record: Sequence[str] = (),
    every: int = 1,
) -> RunResult:
    """Simulate one run of ``scenario`` (defaults: its paper parameters) and return its metrics.

    ``overrides`` maps canonical names to values or ``--set``-style strings, validated first.
    """
    _check_scenario(scenario)
    if params is not None and not isinstance(params, Mapping):
        raise ParameterError(
            f"params: {type(params).__name__}; allowed: a mapping of names to values"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ParameterError(
            f"seed = {shown_value(seed)}: allowed: an integer 0 .. {SEED_LIMIT - 1}"
        )
    base = scenario.default_params() if params is None else dict(params)
    base = with_overrides(base, overrides or {}, scenario.n_agents, scenario.n_states)
    out = simulate_batch(
        scenario, {}, params=base, seeds=seed, x64=x64, record=record, every=every, devices=1
    )
    metrics = {k: v[0] for k, v in out.metrics.items()}
    trajectory = {k: v[:, 0] for k, v in out.trajectory.items()}
    return RunResult(scenario, base, metrics, bool(metrics["diverged"]), seed, trajectory, out.time)


def divergence(result: RunResult, x64: bool = False) -> dict[str, Any] | None:
    """Where a diverged run left the bound: ``step`` and ``time`` of the first step start at
    which an agent's state or held input was non-finite or beyond the scenario's divergence
    bound, ``first_agents`` (1-based) beyond it then, and ``agents`` beyond it at any step.
    None for a run that did not diverge. Re-simulates the run with the per-agent test recorded
    (`RECORDABLE` ``beyond_bound``), so it costs one more run and its compile."""
    if not result.diverged:
        return None
    scn = result.scenario
    again = simulate(scn, result.parameters, seed=result.seed, x64=x64, record=("beyond_bound",))
    beyond = np.asarray(again.trajectory["beyond_bound"], bool)  # (steps, M)
    steps = np.flatnonzero(beyond.any(axis=1))
    if not steps.size:  # cannot happen for a diverged run; say so rather than guess
        return {"step": None, "time": None, "first_agents": [], "agents": []}
    first = int(steps[0])
    return {
        "step": first,
        "time": float(f"{first * scn.dt:.12g}"),  # t_s = s dt, without the float's tail
        "first_agents": [int(i) + 1 for i in np.flatnonzero(beyond[first])],
        "agents": [int(i) + 1 for i in np.flatnonzero(beyond.any(axis=0))],
    }
