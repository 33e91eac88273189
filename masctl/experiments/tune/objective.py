"""The relaxed objective of `masctl tune` and its compiled gradient (docs/tuning.md).

For one lambda, ``J = mean over seeds [ mae(agents) + lambda * triggers / N_s ]`` (MAE and update
count averaged over the chosen agents) on the relaxed model (`masctl.model.relaxed`: sigmoid trigger
and |v| < H switch with temperature T). Several lambdas are rows of one batch: the rows are
independent, so the gradient of the summed objective is each row's own gradient.

The loop chatters (the trigger fires every few steps), so the exact derivative of a long relaxed
horizon explodes. ``window = W > 0`` truncates backpropagation: the state's gradient is cut
every W steps, so each step's error and trigger are differentiated through at most W steps of
the past; the forward pass still covers the whole horizon, and `jax.checkpoint` per noise block
keeps memory flat. ``window = 0`` is the exact gradient.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from masctl.engine.noise import seed_keys
from masctl.engine.points import layout
from masctl.engine.simulation import LoopOptions, simulate_core
from masctl.experiments.tune.spec import TuneSpec
from masctl.model.scenario import Scenario
from masctl.params import expand_params


def relaxed_metrics(scenario: Scenario, leaves, key_data, window: int = 0) -> dict:
    """Metrics of the relaxed model; ``window > 0`` cuts the state's gradient every ``window``
    steps (truncated backpropagation; the forward values are unchanged)."""
    options = LoopOptions(law="relaxed", remat=True, grad_window=max(window, 0))
    return simulate_core(scenario, leaves, key_data, options)[0]


def make_objective(spec: TuneSpec):
    """``f(U, lambdas, T) -> (Σ_rows J, (J, mae, triggers) per row)``; U is ``(L, P)`` in the
    optimisation space (log where `Tuned.log`), one row per lambda."""
    scn, S, L = spec.scenario, len(spec.seeds), len(spec.lambdas)
    dtype = jnp.float64 if spec.x64 else jnp.float32
    seeds = layout(L, np.asarray(spec.seeds, dtype=np.uint32))[1]  # point-major, as every batch
    key_data = seed_keys(seeds)  # the keys simulate_batch uses for these seeds
    agents = np.asarray(spec.agents)
    is_log = np.asarray([t.log for t in spec.tuned])

    def objective(U, lambdas, temperature):
        X = jnp.where(is_log, jnp.exp(U), U)
        batched = {name: jnp.repeat(X[:, j], S) for j, name in enumerate(spec.names)}
        leaves = expand_params(scn, spec.base, L * S, dtype, batched)
        leaves["temperature"] = jnp.full((L * S, scn.n_agents), temperature, dtype)
        m = relaxed_metrics(scn, leaves, key_data, spec.window)
        mae = jnp.mean(m["mae"][:, agents], axis=1).reshape(L, S).mean(axis=1)
        trig = jnp.mean(m["triggers"][:, agents], axis=1).reshape(L, S).mean(axis=1)
        J = mae + lambdas * trig / scn.n_steps
        return jnp.sum(J), (J, mae, trig)

    return objective, dtype


def compiled_gradient(spec: TuneSpec):
    """The jitted value-and-gradient, compiled once; returns it with its compile time and the
    compiler's memory analysis (bytes of temporaries, arguments, outputs)."""
    objective, dtype = make_objective(spec)
    fn = jax.jit(jax.value_and_grad(objective, has_aux=True))
    U = jnp.zeros((len(spec.lambdas), len(spec.tuned)), dtype)
    start = time.perf_counter()
    compiled = fn.lower(U, jnp.asarray(spec.lambdas, dtype), jnp.asarray(1.0, dtype)).compile()
    seconds = time.perf_counter() - start
    memory = {}
    try:
        analysis = compiled.memory_analysis()
        assert analysis is not None
        memory = {
            "temp_bytes": int(analysis.temp_size_in_bytes),
            "argument_bytes": int(analysis.argument_size_in_bytes),
            "output_bytes": int(analysis.output_size_in_bytes),
        }
    except (AssertionError, AttributeError, NotImplementedError, TypeError):  # not every
        # backend reports it
        pass
    return compiled, seconds, memory, dtype
