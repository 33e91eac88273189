"""The equality cases of the trigger (eq. 10) and of the control law's switch (eq. 11),
constructed exactly (dyadic numbers, so |σ| equals the threshold and |v| equals H to the bit),
in float32 and in float64.

docs/model.md §4: the trigger fires when ``|σ| >= threshold`` (so equality fires), and the
relative rule applies while ``|v| < H`` (so ``|v| = H`` takes the fixed rule ϖ̄₂ and
(Δ̄, ϖ̄) = (0, ϖ̄₂) in the control law).
"""

from __future__ import annotations

import inspect

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from masctl.model import trigger
from masctl.model.controller import backstepping
from masctl.model.loop_params import loop_params
from masctl.params import default_params

# Dyadic values: every sum and product below is exact in float32 and float64.
VARPI1, VARPI2, DELTA = 0.125, 0.25, 0.5


def loop(dtype, **values):
    """`LoopParams` of one agent, paper defaults with ``values`` changed, as ``dtype`` arrays
    of shape (1, 1) (batch-last, as the compiled loop reads them)."""
    flat = default_params(1, 2)
    flat.update(varpi1=VARPI1, varpi2=VARPI2, **values)
    return loop_params({k: jnp.full((1, 1), v, dtype) for k, v in flat.items()}, 2)


def decide(dtype, v, w, H, Delta=DELTA):
    """`trigger.decide` for one agent holding ``v`` with threshold ``Delta``; the state of any
    other mechanism starts at zero, and a decide that also takes the step index and dt is
    called at step 1 of dt = 1e-3 (the paper's eq. 10 does not depend on either)."""
    p = loop(dtype, H=H)
    arr = lambda x: jnp.full((1, 1), x, dtype)  # noqa: E731
    state = trigger.initial_state(p, arr(v), arr(Delta), (1, 1), dtype)
    step = (jnp.int32(1), 1e-3) if len(inspect.signature(trigger.decide).parameters) > 3 else ()
    state, fired, sigma = trigger.decide(p, state, arr(w), *step)
    return bool(fired[0, 0]), float(state.v[0, 0]), float(sigma[0, 0])


@pytest.fixture(params=["float32", "float64"])
def dtype(request):
    if request.param == "float64":
        with jax.enable_x64(True):
            yield jnp.float64
    else:
        yield jnp.float32


def test_sigma_equal_to_the_fixed_threshold_fires(dtype):
    # |v| = 1 >= H = 0.5: fixed rule, threshold ϖ̄₂ = 0.25, |σ| = 0.25 exactly
    assert decide(dtype, v=1.0, w=1.25, H=0.5) == (True, 1.25, 0.0)
    assert decide(dtype, v=1.0, w=0.75, H=0.5) == (True, 0.75, 0.0)
    # one ulp-scale step below does not
    assert decide(dtype, v=1.0, w=1.25 - 2.0**-12, H=0.5)[0] is False


def test_sigma_equal_to_the_relative_threshold_fires(dtype):
    # |v| = 0.5 < H = 1: relative rule, threshold Δ|v| + ϖ̄₁ = 0.25 + 0.125 = 0.375
    assert decide(dtype, v=0.5, w=0.875, H=1.0) == (True, 0.875, 0.0)
    assert decide(dtype, v=-0.5, w=-0.875, H=np.inf) == (True, -0.875, 0.0)  # RT
    held = decide(dtype, v=0.5, w=0.875 - 2.0**-12, H=1.0)
    assert held == (False, 0.5, 0.375 - 2.0**-12)  # held: σ is reported for the Δ update


def test_v_equal_to_H_takes_the_fixed_rule(dtype):
    """|v| = H: the fixed threshold ϖ̄₂ = 0.25 applies, not Δ|v| + ϖ̄₁ = 0.375."""
    assert decide(dtype, v=0.5, w=0.75, H=0.5)[0] is True  # fixed: 0.25 >= 0.25
    assert decide(dtype, v=0.5, w=0.75, H=0.5 + 2.0**-10)[0] is False  # relative: 0.25 < 0.375
    assert decide(dtype, v=-0.5, w=-0.75, H=0.5)[0] is True
    # FT (H = 0): v = 0 already takes the fixed rule
    assert decide(dtype, v=0.0, w=0.25, H=0.0)[0] is True
    assert decide(dtype, v=0.0, w=0.125, H=0.0)[0] is False


def test_threshold_values_at_the_switch(dtype):
    p = loop(dtype, H=0.5)
    v = jnp.asarray([[0.5 - 2.0**-10, 0.5, -0.5, 0.75]], dtype)
    level = np.asarray(trigger.threshold(p, v, jnp.full_like(v, DELTA)))[0]
    np.testing.assert_array_equal(level, [DELTA * (0.5 - 2.0**-10) + VARPI1, 0.25, 0.25, 0.25])


def test_control_law_switches_at_v_equal_to_H(dtype):
    """Eq. (11): (Δ̄, ϖ̄) = (Δ₀, ϖ̄₁) while |v| < H, (0, ϖ̄₂) from |v| = H on."""
    H, Delta0, eta_bar = 0.5, 0.5, 0.5
    p = loop(dtype, H=H, Delta0=Delta0, eta_bar=eta_bar)
    alpha = jnp.full((1, 3), 0.3, dtype)
    z = jnp.full((1, 3), 0.02, dtype)
    v = jnp.asarray([[H - 2.0**-10, H, -H]], dtype)
    w = np.asarray(backstepping.control_law(p, alpha, z, v), np.float64)[0]
    rho_bar = float(np.asarray(p.rho_bar)[0, 0])

    def law(delta_bar, varpi_bar):  # eq. (11) written out
        a, zn = 0.3, 0.02
        bracket = a * np.tanh(zn * a / rho_bar) + varpi_bar * np.tanh(zn * varpi_bar / rho_bar)
        return -((delta_bar + 1.0) / eta_bar) * bracket

    rtol = 1e-6 if dtype == jnp.float32 else 1e-14
    np.testing.assert_allclose(w[0], law(Delta0, VARPI1), rtol=rtol)
    np.testing.assert_allclose(w[1:], law(0.0, VARPI2), rtol=rtol)


def test_dynamic_threshold_step_in_float64():
    """The exact Δ step and its floor (the float64 path of tests/test_trigger.py's check)."""
    with jax.enable_x64(True):
        p = loop(jnp.float64, g=0.5)
        d = trigger.advance_threshold(p, jnp.asarray(0.4), jnp.asarray(2.0), 0.1)
        np.testing.assert_allclose(float(d[0, 0]), 0.4 * np.exp(-0.5 * 4.0 * 0.1), rtol=1e-15)
        tiny = np.finfo(np.float64).tiny

        def step(g, sigma):
            q = loop(jnp.float64, g=g)
            out = trigger.advance_threshold(q, jnp.asarray(0.4), jnp.asarray(sigma), 1e-3)
            return float(out[0, 0])

        assert step(10.0, 1e200) == tiny  # exp underflows: floored at the smallest normal
        assert step(0.0, 1e300) == 0.4  # g = 0 with σ² overflowing leaves Δ alone
        assert tiny < step(1.0, 3e-3) < 0.4
