"""The batch API (`masctl.engine.runner`): vmap semantics, bit-identical results whatever the batch,
call size or device count, divergence isolation, compilation reuse."""

import re

import jax
import jax.numpy as jnp
import numpy as np

import masctl
from masctl.params import expand_params

SHORT = masctl.paper_scenario(horizon=0.12)
METRICS = ("mae", "mae_true", "triggers", "min_inter_event", "mean_inter_event")


def test_batch_equals_vmap_of_run_and_runs_one_by_one():
    c1 = np.array([12.0, 15.0, 18.0])
    seeds = np.array([0, 1, 2])
    batch = masctl.simulate_batch(SHORT, {"c1": c1}, seeds=seeds)
    for i in range(3):
        one = masctl.simulate(SHORT, overrides={"c1": c1[i]}, seed=int(seeds[i]))
        for name in METRICS:
            # The batch pads every run into full SIMD lanes: bit-identical to a single run.
            np.testing.assert_array_equal(batch.metrics[name][i], one.metrics[name])

    # vmap(run) is the same function with the batch laid out first instead of last, so XLA
    # rounds differently; in float64 that stays far below any trigger decision on this run.
    wide = masctl.simulate_batch(SHORT, {"c1": c1}, seeds=seeds, x64=True)
    with jax.enable_x64(True):
        params = {k: jnp.asarray(v, jnp.float64) for k, v in SHORT.default_params().items()}
        axes = {k: None for k in params}
        axes["c1"] = 0
        params["c1"] = jnp.asarray(c1, jnp.float64)
        keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, jnp.uint32))
        run = jax.jit(jax.vmap(lambda p, k: masctl.run(SHORT, p, k), in_axes=(axes, 0)))
        vmapped, _ = run(params, keys)
        # Same trigger decisions everywhere; continuous metrics to float64 rounding (amplified
        # ~1e7-fold by the start-up transient, so 1e-7 rather than 1e-15).
        np.testing.assert_array_equal(np.asarray(vmapped["triggers"]), wide.metrics["triggers"])
        for name in METRICS:
            np.testing.assert_allclose(np.asarray(vmapped[name]), wide.metrics[name], rtol=1e-7)


def test_noise_depends_on_seed_and_step_only():
    from masctl.engine.noise import noise_block, seed_keys

    keys = seed_keys([100, 100, 7, 100])
    a = np.asarray(noise_block(SHORT, keys, 0, 40, jnp.float32))
    np.testing.assert_array_equal(a[..., 0], a[..., 1])
    np.testing.assert_array_equal(a[..., 0], a[..., 3])
    assert not np.array_equal(a[..., 0], a[..., 2])
    b = np.asarray(noise_block(SHORT, keys[2:3], 25, 15, jnp.float32))  # another block cut
    np.testing.assert_array_equal(b[..., 0], a[25:, ..., 2])
    assert abs(a.mean()) < 0.1 and abs(a.std() - 1) < 0.1


def test_written_out_threefry_gives_the_bits_of_jax_and_of_random123():
    from jax.extend.random import threefry2x32_p

    from masctl.engine.noise import threefry2x32

    rng = np.random.default_rng(0)
    words = [jnp.asarray(rng.integers(0, 2**32, 4096, dtype=np.uint64), jnp.uint32) for _ in "abcd"]
    ours, jaxs = jax.jit(threefry2x32)(*words), threefry2x32_p.bind(*words)
    for mine, theirs in zip(ours, jaxs, strict=True):
        np.testing.assert_array_equal(np.asarray(mine), np.asarray(theirs))
    # Known-answer vectors of Random123 (kat_vectors, threefry2x32 with 20 rounds):
    # counter, key -> output.
    known = [
        ((0, 0), (0, 0), (0x6B200159, 0x99BA4EFE)),
        ((0xFFFFFFFF,) * 2, (0xFFFFFFFF,) * 2, (0x1CB996FC, 0xBB002BE7)),
        ((0x243F6A88, 0x85A308D3), (0x13198A2E, 0x03707344), (0xC4923A9C, 0x483DF7A0)),
    ]
    for counter, key, expected in known:
        as_u32 = [jnp.asarray([v], jnp.uint32) for v in key + counter]
        assert tuple(int(x[0]) for x in threefry2x32(*as_u32)) == expected


def test_results_do_not_depend_on_batch_size_or_devices():
    seeds = np.array([0, 1, 2, 1, 1])
    full = masctl.simulate_batch(SHORT, {"c1": np.linspace(12, 18, 5)}, seeds=seeds)
    part = masctl.simulate_batch(
        SHORT, {"c1": np.linspace(12, 18, 5)[1:3]}, seeds=seeds[1:3], devices=1
    )
    same = masctl.simulate_batch(SHORT, {"c1": [15.0] * 4}, seeds=[1, 1, 1, 1])
    # Calls of 32 and of 64 runs (the step loop compiled as one function) against one call of
    # 128 (the step loop as runtime kernel calls): different programs, the same numbers.
    c1 = np.linspace(12, 18, 100)
    calls = [
        masctl.simulate_batch(SHORT, {"c1": c1}, seeds=np.arange(100), devices=1, max_batch=size)
        for size in (32, 64, 128)
    ]
    for name in METRICS:
        for other in calls[1:]:
            np.testing.assert_array_equal(calls[0].metrics[name], other.metrics[name])
    for name in METRICS:
        assert (same.metrics[name] == same.metrics[name][0]).all()
    for name in METRICS:
        np.testing.assert_array_equal(part.metrics[name], full.metrics[name][1:3])


def test_step_loop_is_one_function_and_the_block_loop_is_not():
    """The speed of `masctl.base.cpu`'s small-loop option and the fence that keeps results
    independent of the device count, read from the compiled program."""
    from masctl.engine.noise import seed_keys
    from masctl.engine.runner import RUNS_PER_DEVICE, _compiled, compiled_args
    from masctl.engine.simulation import LoopOptions

    scenario = SHORT.replace(noise_block=40)  # three blocks: a block loop XLA keeps as a loop
    leaves = expand_params(scenario, scenario.default_params(), RUNS_PER_DEVICE, jnp.float32)
    keys = seed_keys(np.arange(RUNS_PER_DEVICE))
    args = compiled_args(scenario, leaves, keys, LoopOptions(), 1)
    text = _compiled.lower(*args).compile().as_text()
    loops = len(re.findall(r"\bwhile\(", text))
    one_function = len(re.findall(r"\bcall\(.*xla_cpu_small_call", text))
    assert one_function == 1  # the step loop (the noise hash is straight-line code)
    assert loops == 2  # and the block loop around it stays a runtime loop


def test_unstable_parameter_set_is_flagged_and_isolated():
    scenario = masctl.paper_scenario(horizon=0.3)
    out = masctl.simulate_batch(scenario, {"filter_a1": [100.0, 1e5, 100.0]}, seeds=[0, 0, 0])
    np.testing.assert_array_equal(out.diverged, [False, True, False])
    assert np.isnan(out.metrics["mae"][1]).all() and np.isnan(out.metrics["triggers"][1]).all()
    alone = masctl.simulate(scenario, seed=0).metrics
    for i in (0, 2):
        np.testing.assert_array_equal(out.metrics["mae"][i], alone["mae"])


def test_no_recompile_for_new_parameter_values():
    from masctl.engine.runner import _compiled

    masctl.simulate_batch(SHORT, {"c1": [10.0, 11.0]}, seeds=[0, 1])
    before = _compiled._cache_size()
    masctl.simulate_batch(SHORT, {"c1": [20.0, 25.0]}, seeds=[3, 4])
    masctl.simulate_batch(SHORT, {"nu1": [5.0, 9.0]}, seeds=[3, 4])
    assert _compiled._cache_size() == before


def test_float32_runs_still_work_after_a_float64_run():
    """x64 is a global JAX switch: a float32 run after an x64 run must stay float32."""
    masctl.simulate(SHORT, x64=True)
    run = masctl.simulate(SHORT, record=("v",))
    assert run.metrics["mae"].dtype == np.float32 and run.trajectory["v"].dtype == np.float32
