"""The truncated gradient that `masctl tune` uses (``window = 50``) against central differences
of the same truncated objective, in float64.

With a window W the state's gradient is cut at every step s with s % W == 0 (docs/tuning.md):
the gradient is that of J_W(p') = Σ over windows [c, c + W) of the window's error and update
terms, each window re-simulated with p' from the *nominal* state at c (the state of the run at
p, held fixed). That function is written out below with `masctl.engine.simulation.step`, one scan
per window, and differentiated by central differences; its value at p is the run's J.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from masctl.engine.noise import noise_block, seed_keys
from masctl.engine.simulation import Carry, LoopOptions, initial_state, step
from masctl.experiments import tune
from masctl.model import metrics
from masctl.model.clock import block_clocks
from masctl.model.loop_params import loop_params
from masctl.model.scenario import paper_scenario
from masctl.params import expand_params

WINDOW = 50  # the shipped tuning's window (sweeps/paper.tune.toml, TuneSpec default)
STEPS = 120  # windows [0, 50), [50, 100), [100, 120)
NAMES = ("c1", "nu2")
LAMBDA = 0.1
TEMPERATURE = 2.0  # soft enough that J is smooth at the difference step (tests/test_tune.py)


def objective_terms(m, n_steps):
    """J = mean over agents of MAE + λ · mean over agents of updates / N_s."""
    return jnp.mean(m["mae"][0]) + LAMBDA * jnp.mean(m["triggers"][0]) / n_steps


def leaves_at(scn, logx):
    batched = {name: jnp.exp(logx[i])[None] for i, name in enumerate(NAMES)}
    leaves = expand_params(scn, scn.default_params(), 1, jnp.float64, batched)
    leaves["temperature"] = jnp.full((1, scn.n_agents), TEMPERATURE, jnp.float64)
    return leaves


def window_terms(scn, leaves, keys, carry, start):
    """Run steps start .. start + W - 1 from ``carry`` with the relaxed trigger; returns the
    end carry and the window's Σ|τ_{i,1}| and Σ fired (steps past the horizon do not count)."""
    p = loop_params({k: v.T for k, v in leaves.items()}, scn.n_states, leaves["temperature"].T)
    steps = start + jnp.arange(WINDOW, dtype=jnp.int32)
    noise = noise_block(scn, keys, start, WINDOW, jnp.float64)
    clocks = block_clocks(scn, steps, jnp.float64)
    carry = carry._replace(acc=metrics.initial((scn.n_agents, 1), jnp.float64))

    def body(c, inputs):
        s, xi, clock = inputs
        return step(scn, p, c, s, xi, clock, LoopOptions(law="relaxed"))[0], None

    carry, _ = lax.scan(body, carry, (steps, noise, clocks))
    return carry, carry.acc.abs_tau, carry.acc.triggers - 1.0


def test_window_50_gradient_matches_central_differences_of_the_truncated_objective():
    with jax.enable_x64(True):
        scn = paper_scenario(horizon=STEPS * 1e-3, integrator="euler")
        keys = seed_keys([4])
        starts = list(range(0, STEPS, WINDOW))
        run_window = jax.jit(lambda lv, c, s: window_terms(scn, lv, keys, c, s))

        x0 = jnp.log(jnp.asarray([15.0, 15.0]))
        nominal = leaves_at(scn, x0)
        p0 = loop_params({k: v.T for k, v in nominal.items()}, scn.n_states, None)
        carry = Carry(
            *initial_state(scn, p0, 1, jnp.float64),
            metrics.initial((scn.n_agents, 1), jnp.float64),
        )
        held = []  # the nominal state at every cut
        for start in starts:
            held.append(carry)
            carry, _, _ = run_window(nominal, carry, start)

        def J_truncated(logx):
            leaves = leaves_at(scn, logx)
            tau = trig = 0.0
            for start, c in zip(starts, held):
                _, t, f = run_window(leaves, c, start)
                tau, trig = tau + t, trig + f
            return objective_terms({"mae": tau.T / STEPS, "triggers": 1.0 + trig.T}, STEPS)

        def J_tuned(logx):
            m = tune.relaxed_metrics(scn, leaves_at(scn, logx), keys, window=WINDOW)
            return objective_terms(m, scn.n_steps)

        value, grad = jax.jit(jax.value_and_grad(J_tuned))(x0)
        np.testing.assert_allclose(float(value), float(J_truncated(x0)), rtol=1e-12)
        # The start-up transient (steep tanh(z α / ρ̄) of eq. 11) curves J on a scale of ~1e-6
        # in log c1, so only a small step resolves the derivative; float64 roundoff at 1e-8 is
        # ~1e-9 of the gradient.
        eps = 1e-8
        fd = [
            (float(J_truncated(x0.at[i].add(eps))) - float(J_truncated(x0.at[i].add(-eps))))
            / (2 * eps)
            for i in range(len(NAMES))
        ]
        grad = np.asarray(grad)
        np.testing.assert_allclose(grad, fd, rtol=2e-5)
        assert np.all(np.abs(grad) > 1e-3), grad  # not a vacuous comparison
