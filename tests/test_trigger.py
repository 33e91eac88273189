"""The trigger family of eq. (10): FT, RT and ST through one code path; the exact Δ update."""

from types import SimpleNamespace

import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from masctl import trigger

P = {"varpi1": jnp.asarray(0.08), "varpi2": jnp.asarray(0.15), "g": jnp.asarray(0.005)}


def params(**changes):
    """The fields of `masctl.params.LoopParams` the trigger reads."""
    return SimpleNamespace(**{**P, **changes})


rng = np.random.default_rng(0)
V = jnp.asarray(rng.normal(0, 2, 2000))
W = V + jnp.asarray(rng.normal(0, 0.3, 2000))
DELTA = jnp.asarray(rng.uniform(0.01, 0.5, 2000))


def fired(H):
    _, out, _ = trigger.decide(params(H=jnp.asarray(H)), trigger.TriggerState(V, DELTA), W)
    return np.asarray(out)


def test_H_zero_is_a_pure_fixed_threshold():
    np.testing.assert_array_equal(fired(0.0), np.abs(W - V) >= 0.15)


def test_H_inf_is_a_pure_relative_threshold():
    np.testing.assert_array_equal(fired(np.inf), np.abs(W - V) >= DELTA * np.abs(V) + 0.08)


def test_finite_H_switches_on_the_held_input():
    small = np.abs(V) < 0.6
    expected = np.where(small, np.abs(W - V) >= DELTA * np.abs(V) + 0.08, np.abs(W - V) >= 0.15)
    np.testing.assert_array_equal(fired(0.6), expected)
    assert small.any() and (~small).any()


def test_trigger_holds_or_takes_w_and_reports_post_decision_sigma():
    p = params(H=jnp.asarray(0.6))
    state, hit, sigma = trigger.decide(p, trigger.TriggerState(V, DELTA), W)
    np.testing.assert_array_equal(np.asarray(state.v), np.where(np.asarray(hit), W, V))
    np.testing.assert_array_equal(np.asarray(sigma)[np.asarray(hit)], 0.0)
    np.testing.assert_array_equal(np.asarray(state.Delta), DELTA)


@settings(max_examples=200, deadline=None)
@given(
    sigma=st.one_of(st.floats(-1e30, 1e30), st.sampled_from([1e6, 1e19, -3e18])),
    delta=st.floats(1e-6, 0.999),
    g=st.floats(0, 10),
    dt=st.sampled_from([1e-4, 1e-3, 1e-2]),
)
def test_dynamic_threshold_stays_in_zero_delta0(sigma, delta, g, dt):
    for dtype in (jnp.float32,):
        d = jnp.asarray(delta, dtype)
        out = float(
            trigger.advance_threshold(
                params(g=jnp.asarray(g, dtype)), d, jnp.asarray(sigma, dtype), dt
            )
        )
        assert 0.0 < out <= float(d)


def test_dynamic_threshold_is_the_exact_exponential_step():
    d = trigger.advance_threshold(
        params(g=0.5), jnp.asarray(0.4, jnp.float32), jnp.asarray(2.0, jnp.float32), 0.1
    )
    np.testing.assert_allclose(float(d), 0.4 * np.exp(-0.5 * 4.0 * 0.1), rtol=1e-6)
