"""The noise ξ of docs/model.md §1: counter-based standard normals, one per agent, state and step.

A draw is the Threefry-2x32 hash of (the run's key, the step, the word) turned into a normal,
so it depends on the seed and the step only: never on the batch, its order, the chunking, the
devices or the noise block size (docs/model.md §5). Runs that share a seed share their noise
(common random numbers).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from masctl.model.scenario import Scenario


def seed_keys(seeds) -> jnp.ndarray:
    """Raw threefry key data ``(B, 2)`` of ``jax.random.key(seed)`` for each seed."""
    seeds = jnp.asarray(seeds, dtype=jnp.uint32)
    return jax.vmap(lambda s: jax.random.key_data(jax.random.key(s)))(seeds)


#: Threefry-2x32 rotation constants, alternating per group of four rounds (Salmon et al. 2011).
THREEFRY_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def threefry2x32(key0, key1, count0, count1):
    """The Threefry-2x32 hash with 20 rounds (Salmon et al., SC 2011): the bits of JAX's
    ``threefry2x32_p``, written out as straight-line uint32 arithmetic (exact, so the same bits).

    JAX lowers its primitive on CPU as a loop of 5 iterations over whole arrays, which XLA runs
    as a runtime loop copying each ``(K, n*M/2, B)`` operand per iteration; written out, the
    hash fuses into the kernels that turn its bits into normals: no loop, no copies (about a
    third less time per noise block).
    """
    keys = (key0, key1, key0 ^ key1 ^ np.uint32(0x1BD11BDA))
    x0, x1 = count0 + keys[0], count1 + keys[1]
    for group in range(5):
        for rotation in THREEFRY_ROTATIONS[group % 2]:
            x0 = x0 + x1
            x1 = (x1 << np.uint32(rotation)) | (x1 >> np.uint32(32 - rotation))
            x1 = x0 ^ x1
        x0 = x0 + keys[(group + 1) % 3]
        x1 = x1 + keys[(group + 2) % 3] + np.uint32(group + 1)
    return x0, x1


def noise_block(scenario: Scenario, key_data, first_step, steps: int, dtype):
    """ξ for ``steps`` steps from ``first_step``, ``(steps, n, M, B)``, batch-last.

    Counter-based: the Threefry-2x32 hash of (run key, step, word) gives each draw, so a draw
    depends on the seed and the step only: never on the batch, its order, the chunking, the
    devices or the block size. Uniform bits become normals by ``√2 erf⁻¹(u)``, u ∈ (-1, 1).
    """
    M, n = scenario.n_agents, scenario.n_states
    batch = key_data.shape[0]
    if scenario.noise_amplitude == 0.0:
        return jnp.zeros((steps, n, M, batch), dtype)
    words = n * M
    step = (first_step + jnp.arange(steps, dtype=jnp.int32)).astype(jnp.uint32)
    pair = jnp.arange((words + 1) // 2, dtype=jnp.uint32)
    k0, k1 = key_data[:, 0][None, None, :], key_data[:, 1][None, None, :]
    hi, lo = threefry2x32(*jnp.broadcast_arrays(k0, k1, step[:, None, None], pair[None, :, None]))
    # Normals of each half, then joined: joining the bits first puts the concatenation inside
    # the hash's fused kernel, whose per-element operand choice LLVM does not vectorise (same
    # bits either way; this order is the faster one).
    normal = jnp.concatenate([bits_to_normal(hi, dtype), bits_to_normal(lo, dtype)], axis=1)
    return normal[:, :words].reshape(steps, n, M, batch)


def bits_to_normal(bits, dtype):
    """Standard normals from uniform uint32 bits: ``√2 erf⁻¹(u)``, u on a symmetric grid."""
    mantissa = (bits >> 9).astype(dtype) * (2.0**-23)  # [0, 1) on a 2^-23 grid
    u = 2.0 * mantissa - (1.0 - 2.0**-23)  # symmetric in (-1, 1)
    return math.sqrt(2.0) * lax.erf_inv(u)  # a Python float stays weakly typed


def draw_noise(scenario: Scenario, seed: int, n_steps: int | None = None, dtype=jnp.float32):
    """The standard-normal draws ξ a run with ``seed`` sees, ``(steps, M, n)`` (for checks)."""
    n_steps = scenario.n_steps if n_steps is None else n_steps
    unit = scenario.replace(noise_amplitude=1.0)
    block = noise_block(unit, seed_keys([seed]), 0, n_steps, dtype)[..., 0]
    return np.asarray(block).transpose(0, 2, 1)
