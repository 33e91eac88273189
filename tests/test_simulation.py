"""Numerics of the simulation loop: metrics, integrators, n = 3, topology paths, flags."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import masctl
from masctl.engine.simulation import initial_state
from masctl.model import dynamics
from masctl.model.clock import stage, step_clocks
from masctl.model.integrators import rk4
from masctl.model.loop_params import loop_params
from masctl.params import expand_params

SHORT = masctl.paper_scenario(horizon=0.12)
METRICS = ("mae", "mae_true", "triggers", "min_inter_event", "mean_inter_event")

#: Gains under which a 3-state chain stays bounded (the paper's n = 2 gains do not carry over:
#: with them the n = 3 start-up transient diverges); found by a random search over 256 sets.
THREE_STATE_GAINS = {
    "c1": 18.0,
    "c2": 18.0,
    "c3": 21.0,
    "nu1": 12.0,
    "nu2": 2.0,
    "nu3": 11.0,
    "filter_a1": 250.0,
    "rho_bar": 0.4,
    "gamma_theta3": 0.001,
    "h3": 4.6,
}


def test_metrics_follow_their_definitions_from_the_recorded_signals():
    run = masctl.simulate(SHORT, seed=1, record=("tau1", "y", "target", "triggered"))
    tr, m = run.trajectory, run.metrics
    np.testing.assert_allclose(m["mae"], np.abs(tr["tau1"]).mean(0), rtol=1e-5)
    np.testing.assert_allclose(m["mae_true"], np.abs(tr["y"] - tr["target"]).mean(0), rtol=1e-5)
    np.testing.assert_array_equal(m["triggers"], 1 + tr["triggered"].sum(0))
    for i in range(SHORT.n_agents):
        instants = np.unique(np.r_[0, np.nonzero(tr["triggered"][:, i])[0]]) * SHORT.dt
        gaps = np.diff(instants)
        np.testing.assert_allclose(m["min_inter_event"][i], gaps.min(), rtol=1e-5)
        np.testing.assert_allclose(m["mean_inter_event"][i], gaps.mean(), rtol=1e-5)


def _held_input_solution(dt, horizon):
    """Integrate the closed loop with the held input frozen at v(0): a smooth vector field."""
    scenario = masctl.paper_scenario(dt=dt, horizon=horizon, noise_amplitude=0.0)
    with jax.enable_x64(True):
        leaves = expand_params(scenario, scenario.default_params(), 1, jnp.float64)
        p = loop_params({k: v.T for k, v in leaves.items()}, scenario.n_states)
        x, trig = initial_state(scenario, p, 1, jnp.float64)
        noise = jnp.zeros((2, 4, 1))

        @jax.jit
        def advance(x, s):
            clocks = step_clocks(scenario, s, jnp.float64)
            sig = dynamics.evaluate(scenario, p, x, stage(clocks, 0))
            return rk4(scenario, p, x, sig, trig.v, clocks, noise)

        for s in range(scenario.n_steps):
            x = advance(x, jnp.float64(s))
        return np.asarray(x.iota), np.asarray(x.theta)


def test_rk4_error_shrinks_16x_per_halving_on_a_smooth_case():
    horizon = 0.016
    exact = _held_input_solution(5e-4 / 8, horizon)
    errors = []
    for dt in (5e-4, 2.5e-4, 1.25e-4):
        iota, theta = _held_input_solution(dt, horizon)
        errors.append(max(np.abs(iota - exact[0]).max(), np.abs(theta - exact[1]).max()))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 12) & (ratios < 20)), (errors, ratios)


def test_euler_and_rk4_agree_on_the_paper_case():
    """Stated tolerance: over 2 s, MAE within 5 % and update counts within 10 %. Euler is first
    order at dt = 1e-3 and moves trigger instants: the independent float64 reference loop
    (tests/reference.py) shows the same gap, 3.0 % in follower 2's MAE and 4.4 % in
    follower 1's update count, noise-free."""
    scenario = masctl.paper_scenario(horizon=2.0)
    rk4 = masctl.simulate_batch(scenario, {}, seeds=[0, 1])
    euler = masctl.simulate_batch(scenario.replace(integrator="euler"), {}, seeds=[0, 1])
    np.testing.assert_allclose(euler.metrics["mae"], rk4.metrics["mae"], rtol=0.05)
    np.testing.assert_allclose(euler.metrics["triggers"], rk4.metrics["triggers"], rtol=0.10)


def test_three_state_closed_loop_stays_bounded():
    base = masctl.paper_scenario()
    scenario = base.replace(
        initial_state=tuple(r + (0.0,) for r in base.initial_state), horizon=3.0
    )
    run = masctl.simulate(scenario, overrides=THREE_STATE_GAINS, seed=2, record=("iota",), every=10)
    assert not run.diverged
    late = run.time > 2.0  # after the start-up transient (|ι| reaches ~100 in it)
    assert np.abs(run.trajectory["iota"][late]).max() < 20.0  # a diverging run hits 1e6
    assert np.all(run.metrics["mae"] < 0.1)


def test_trajectory_decimation_and_shapes():
    run = masctl.simulate(SHORT, record=("v", "z", "D_true"), every=4)
    steps = len(range(0, SHORT.n_steps, 4))
    assert run.trajectory["v"].shape == (steps, 4)
    assert run.trajectory["z"].shape == (steps, 2, 4)
    assert run.time.shape == (steps,) and run.time[1] == pytest.approx(4 * SHORT.dt)


def test_weighted_parent_sums_equal_the_gather_of_parent_rows(monkeypatch):
    """ρ_{i,0} as a_i y_d [leader] + Σ_j a_i [p(i) = j] π_{j,1} (the weighted form) is the
    same number as a_i times the copied parent row, on a scenario whose modes change parents."""
    import masctl.model.clock as clock
    from masctl.model.topology import TopologyMode

    chain = ((0, 0, 0, 0), (1, 0, 0, 0), (0, -1, 0, 0), (0, 0, 2, 0))  # 1 -> 2 -> 3 -> 4
    base = SHORT.topology[0]
    modes = (base, TopologyMode.from_arrays(0.06, chain, (1.0, 0.0, 0.0, 0.0)))
    scenario = SHORT.replace(topology=modes)
    parents = masctl.switching_tables(scenario.topology).parents
    assert (parents[0] != parents[1]).any()  # the switch changes the tree
    assert len(clock.parent_agents(scenario)) == 3
    monkeypatch.setattr(clock, "MAX_WEIGHTED_PARENTS", 3)  # force the weighted sums
    weighted = masctl.simulate(scenario, seed=2, x64=True, record=("tau1", "w"))
    monkeypatch.setattr(clock, "MAX_WEIGHTED_PARENTS", -1)  # force the copy of parent rows
    gathered = masctl.simulate(scenario, seed=2, x64=True, record=("tau1", "w"))
    for name in ("tau1", "w"):
        np.testing.assert_allclose(weighted.trajectory[name], gathered.trajectory[name], rtol=1e-12)
    np.testing.assert_array_equal(weighted.metrics["triggers"], gathered.metrics["triggers"])


def test_switch_instants_are_the_float64_grid_instants_of_spec():
    """A switch on the time grid: each stage's first step is where s·dt + offset·dt (float64)
    first passes the onset, not where a fused multiply-add would put it."""
    import masctl.model.clock as clock

    scenario = masctl.paper_scenario(horizon=0.2)
    faults = scenario.faults
    scenario = scenario.replace(
        faults=type(faults)(**{**faults.__dict__, "sensor_onset": (0.12, 0.1, 0.05, 1.0)})
    )
    table = clock.switch_steps(scenario, 300)
    for row, offset in enumerate(clock.STAGE_OFFSETS):
        for agent, onset in enumerate(scenario.faults.sensor_onset):
            expected = next((s for s in range(300) if s * 1e-3 + offset * 1e-3 > onset), 300)
            assert table.sensor[row, agent] == expected, (offset, onset)
    assert table.sensor[2, 0] == 119  # 119·dt + dt = 0.12000000000000001 > 0.12 in float64
    assert table.sensor[0, 0] == 121  # 120·dt = 0.12 exactly: not strictly after the onset


def test_import_changes_nothing_and_configure_cpu_applies_the_settings():
    """Importing masctl leaves XLA_FLAGS alone; `configure_cpu` sets them, and since XLA reads
    them when its backend starts, `import jax` before it is fine; after the backend started it
    warns instead; a library user who never calls it is told once."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "MASCTL_NO_XLA_FLAGS")}
    env["MASCTL_CPU_DEVICES"] = "3"

    def run(code):
        return subprocess.run(
            [sys.executable, "-W", "always", "-c", code],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )

    out = run("import jax, masctl, os; print(os.environ.get('XLA_FLAGS'), len(jax.devices()))")
    assert out.stdout.split() == ["None", "1"]
    out = run(
        "import jax, masctl, os; masctl.configure_cpu(); "
        "print(len(jax.devices()), os.environ['XLA_FLAGS'])"
    )
    count, flags = out.stdout.split(" ", 1)
    assert count == "3"
    assert "xla_cpu_use_fusion_emitters=false" in flags
    late = run("import jax, masctl; jax.devices(); print(masctl.configure_cpu())")
    assert late.stdout.strip() == "False" and "already running" in late.stderr
    unset = run(
        "import masctl; s = masctl.paper_scenario(horizon=0.01); "
        "masctl.simulate(s); masctl.simulate(s)"
    )
    assert unset.stderr.count("configure_cpu()") == 1


def test_parent_rows_are_copied_in_a_kernel_of_their_own():
    """On a network with several parent agents, the parents' rows are gathered in small kernels:
    no gather is fused into the stage arithmetic (where its indirect loads would keep the whole
    kernel from being vectorised)."""
    import re

    import masctl.model.clock as clock
    from masctl.engine.noise import seed_keys
    from masctl.engine.runner import LANES, _compiled, compiled_args
    from masctl.engine.simulation import LoopOptions
    from masctl.model import networks
    from masctl.params import expand_params

    mode = networks.with_magnitude(networks.tree(6, 2), 1.0)
    scenario = masctl.Scenario(
        topology=(mode,),
        initial_state=((0.1, 0.2),) * 6,
        faults=masctl.Faults.none(6),
        horizon=0.01,
        noise_block=10,
    ).validated()
    assert len(clock.parent_agents(scenario)) > clock.MAX_WEIGHTED_PARENTS
    leaves = expand_params(scenario, scenario.default_params(), LANES, np.float32, xp=np)
    args = compiled_args(scenario, leaves, seed_keys(np.arange(LANES)), LoopOptions(), 1)
    text = _compiled.lower(*args)
    program = text.compile().as_text()
    assert " gather(" in program
    fused = [c for c in program.split("\n\n") if c.startswith("%fused")]
    roots = [re.search(r"ROOT \S+ = \S+ ([\w-]+)\(", c)[1] for c in fused if " gather(" in c]
    assert set(roots) <= {"gather"}, roots  # a gather is a kernel of its own or ends one
