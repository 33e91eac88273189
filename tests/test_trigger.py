"""The trigger mechanisms: eq. (10)'s FT, RT and ST through one code path, the exact Δ update,
and the periodic, dynamic and continuous rules of one decision (docs/model.md §4)."""

import math
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from masctl import mechanisms
from masctl.mechanisms.dynamic import advance_dynamic, dynamic_theta_bound
from masctl.model import trigger

EVENT, PERIODIC, DYNAMIC, CONTINUOUS = map(
    mechanisms.code_of, ("event", "periodic", "dynamic", "continuous")
)

P = {
    "varpi1": jnp.asarray(0.08),
    "varpi2": jnp.asarray(0.15),
    "g": jnp.asarray(0.005),
    "H": jnp.asarray(0.6),
    "mechanism": jnp.asarray(float(EVENT)),
    "trigger_period": jnp.asarray(0.01),
    "trigger_beta": jnp.asarray(1.0),
    "trigger_theta": jnp.asarray(0.05),
}
DT = 1e-3


def params(**changes):
    """The fields of `masctl.model.loop_params.LoopParams` the trigger reads."""
    return SimpleNamespace(**{**P, **{k: jnp.asarray(v) for k, v in changes.items()}})


rng = np.random.default_rng(0)
V = jnp.asarray(rng.normal(0, 2, 2000))
W = V + jnp.asarray(rng.normal(0, 0.3, 2000))
DELTA = jnp.asarray(rng.uniform(0.01, 0.5, 2000))
ETA = jnp.asarray(rng.exponential(0.002, 2000))


def state(eta=ETA, count=0):
    """The held V and DELTA; the periodic trigger's step count and the dynamic one's η_d."""
    local = {"periodic": jnp.full(V.shape, count, jnp.int32), "dynamic": eta}
    return trigger.TriggerState(V, DELTA, tuple(local.get(n, ()) for n in mechanisms.names()))


def fired(H, s=5, **changes):
    _, out, _ = trigger.decide(params(H=H, **changes), state(), W, s, DT)
    return np.asarray(out)


def periodic_steps(N, k, mechanism=PERIODIC):
    """Steps 0 .. N-1 of one run of decisions, the state carried from step to step."""
    p, now, out = params(mechanism=mechanism, trigger_period=k * DT), state(), []
    for s in range(N):
        now, hit, _ = trigger.decide(p, now, W, s, DT)
        out.append(bool(np.asarray(hit)[0]))
        assert np.asarray(hit).all() == np.asarray(hit).any()  # the mismatch plays no part
    return out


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
    for mechanism in range(len(mechanisms.names())):
        p = params(mechanism=float(mechanism), trigger_period=0.005)
        new, hit, sigma = trigger.decide(p, state(count=4), W, 10, DT)
        hit = np.asarray(hit)
        assert hit.any()
        np.testing.assert_array_equal(np.asarray(new.v), np.where(hit, W, V))
        np.testing.assert_array_equal(np.asarray(sigma)[hit], 0.0)
        np.testing.assert_array_equal(np.asarray(new.Delta), DELTA)


def test_periodic_fires_at_multiples_of_the_period_and_continuous_at_every_step():
    """Decisions at steps s = 0 .. N-1 with the initial transmission as the update at s = 0:
    a period of k steps gives ceil(N / k) updates; continuous (and k = 1) fires at s >= 1."""
    N = 50
    for k in (1, 2, 3, 7, 50, 64):
        mask = periodic_steps(N, k)
        assert [s for s in range(N) if mask[s]] == list(range(k, N, k))
        assert 1 + sum(mask) == math.ceil(N / k)
    assert periodic_steps(N, 1, CONTINUOUS) == [False] + [True] * (N - 1)


def test_dynamic_rule_is_girards_and_theta_inf_is_the_static_rule():
    level = np.where(np.abs(V) < 0.6, DELTA * np.abs(V) + 0.08, 0.15)
    margin = level - np.abs(W - V)
    for theta in (0.002, 0.05, 3.0):
        got = fired(0.6, mechanism=DYNAMIC, trigger_theta=theta)
        # Girard: fire when eta + theta (threshold - |sigma|) <= 0 (one tie at most: rounding).
        expected = np.asarray(ETA) + theta * margin <= 0
        assert np.sum(got != expected) <= 1
        assert got.sum() < fired(0.6).sum()  # the accumulated eta postpones updates
    for H in (0.0, 0.6, np.inf):
        np.testing.assert_array_equal(fired(H, mechanism=DYNAMIC, trigger_theta=np.inf), fired(H))


def test_eta_step_is_the_exact_solution_with_the_margin_held():
    """Against an independent fine RK4 integration of d eta/dt = -beta eta + m (float64)."""
    for beta, eta0, m, dt in [
        (0.0, 0.3, -0.2, 1e-3),
        (7.0, 0.1, 0.5, 1e-2),
        (300.0, 2.0, -0.4, 1e-2),
    ]:
        p = SimpleNamespace(trigger_beta=np.float64(beta))
        with jax.enable_x64(True):
            got = float(advance_dynamic(p, np.float64(eta0), np.float64(m), dt))
        eta, h = eta0, dt / 1000

        def f(e, beta=beta, m=m):
            return -beta * e + m

        for _ in range(1000):
            k1 = f(eta)
            k2 = f(eta + h / 2 * k1)
            k3 = f(eta + h / 2 * k2)
            k4 = f(eta + h * k3)
            eta += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        assert abs(got - eta) <= 1e-12 + 1e-9 * abs(eta)


@settings(max_examples=150, deadline=None)
@given(
    beta=st.one_of(st.just(0.0), st.floats(1e-3, 3e3)),
    dt=st.sampled_from([1e-4, 1e-3, 1e-2]),
    over=st.floats(1e-6, 100.0),
    eta=st.floats(0.0, 10.0),
    slack=st.floats(0.0, 1.0),
)
def test_eta_stays_nonnegative_above_the_theta_bound(beta, dt, over, eta, slack):
    """Without the floor: a step without an update (margin > -eta/theta) keeps eta >= 0 for
    every theta >= (e^{beta dt} - 1)/beta (docs/model.md §4.4)."""
    theta = float(dynamic_theta_bound(beta, dt)) * (1.0 + over)
    margin = -eta / theta * (1.0 - slack)  # the most negative margins that do not fire
    p = SimpleNamespace(trigger_beta=np.float64(beta))
    with jax.enable_x64(True):
        out = float(advance_dynamic(p, np.float64(eta), np.float64(margin), dt))
    assert out >= -1e-15 * eta


def test_below_the_theta_bound_eta_can_go_negative():
    """The bound is needed: theta = dt (the continuous-time intuition) is too small at beta > 0."""
    beta, dt, eta = 100.0, 1e-3, 1.0
    assert float(dynamic_theta_bound(beta, dt)) > dt
    p = SimpleNamespace(trigger_beta=np.float64(beta))
    margin = -eta / dt * (1 - 1e-9)  # does not fire with theta = dt
    with jax.enable_x64(True):
        assert float(advance_dynamic(p, np.float64(eta), np.float64(margin), dt)) < 0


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
