"""Sobol' points for sweep designs, from `scipy.stats.qmc.Sobol` (SciPy is a dependency of JAX).

Unscrambled, the points are those of Joe & Kuo's ``new-joe-kuo-6.21201`` direction numbers in
Gray-code order (Antonov & Saleev) with 32-bit integers, point 0 the origin: every prefix of
2**m points puts exactly one point in each dyadic interval of length 2**-m in every dimension.
Scrambled (``scramble=True``), SciPy's linear matrix scramble and digital shift are drawn from
``seed``, so the same seed gives the same points. Up to `MAX_DIMENSIONS` dimensions and
`SOBOL_POINTS` points.

A point depends on its index only: point i is the digital shift XOR the direction numbers of
the set bits of i's Gray code, so `sobol_at` computes any subset directly from the engine's
direction numbers (SciPy's own ``fast_forward`` walks every point in between, seconds at 2**28).
A range that starts near the beginning is drawn by SciPy itself (faster). The engine's first
points are checked against the formula; a SciPy that stores them otherwise falls back to
``fast_forward``.
"""

from __future__ import annotations

import warnings

import numpy as np

#: Dimensions SciPy's direction numbers cover.
MAX_DIMENSIONS = 21201

_BITS = 32

#: Points of the sequence (indices 0 .. 2**32 - 1).
SOBOL_POINTS = 2**_BITS


def _engine(dim: int, scramble: bool, seed: int):
    from scipy.stats import qmc  # here, not at import: SciPy's import takes a second

    if not 1 <= dim <= MAX_DIMENSIONS:
        raise ValueError(f"Sobol dimension {dim}: allowed 1..{MAX_DIMENSIONS}")
    rng = np.random.default_rng(seed)
    try:
        return qmc.Sobol(dim, scramble=scramble, bits=_BITS, rng=rng)
    except TypeError:  # SciPy < 1.15 names the generator ``seed``
        return qmc.Sobol(dim, scramble=scramble, bits=_BITS, seed=rng)


def _draw(engine, n: int) -> np.ndarray:
    with warnings.catch_warnings():  # balance properties need n = 2**m: a design's choice
        warnings.simplefilter("ignore", UserWarning)
        return engine.random(n)


def _direct(engine, index: np.ndarray) -> np.ndarray:
    """Points ``index`` from the engine's direction numbers ``_sv`` ``(d, bits)`` and digital
    shift ``_shift`` ``(d,)``."""
    V = np.asarray(engine._sv, dtype=np.uint64)
    shift = np.asarray(getattr(engine, "_shift", np.zeros(V.shape[0])), dtype=np.uint64)
    i = index.astype(np.uint64)
    gray = i ^ (i >> np.uint64(1))
    out = np.broadcast_to(shift, (i.size, V.shape[0])).copy()
    for k in range(_BITS):
        bit = ((gray >> np.uint64(k)) & np.uint64(1)).astype(bool)
        out[bit] ^= V[:, k]
    return out.astype(np.float64) / 2.0**_BITS


def sobol(n: int, dim: int, skip: int = 0, *, scramble: bool = False, seed: int = 0) -> np.ndarray:
    """Points ``skip .. skip + n - 1`` of the ``dim``-dimensional Sobol' sequence, ``(n, dim)``
    floats in [0, 1)."""
    if n < 0 or skip < 0 or n + skip > SOBOL_POINTS:
        raise ValueError(f"Sobol: n = {n}, skip = {skip}; allowed: n + skip <= 2**32")
    return sobol_at(np.arange(skip, skip + n, dtype=np.int64), dim, scramble=scramble, seed=seed)


def sobol_at(index: np.ndarray, dim: int, *, scramble: bool = False, seed: int = 0) -> np.ndarray:
    """The Sobol' points of the given indices (each in 0 .. 2**32 - 1), ``(len(index), dim)``;
    any subset is computed without the points in between."""
    index = np.asarray(index, dtype=np.int64)
    engine = _engine(dim, scramble, seed)
    if not index.size:
        return np.zeros((0, dim))
    if index.min() < 0 or index.max() >= SOBOL_POINTS:
        raise ValueError(f"Sobol: indices {index.min()} .. {index.max()}; allowed: 0 .. 2**32 - 1")
    try:
        check = np.arange(4)
        if not np.array_equal(_direct(engine, check), _draw(engine, 4)):
            raise ValueError("SciPy's Sobol engine stores its direction numbers otherwise")
        lo, n = int(index[0]), index.size
        if lo <= 4 * n and np.array_equal(index, np.arange(lo, lo + n)):
            # a prefix-like range: SciPy's own loop, walking the few points before it
            fresh = _engine(dim, scramble, seed)
            return _draw(fresh.fast_forward(lo) if lo else fresh, n)
        return _direct(engine, index)
    except (AttributeError, TypeError, ValueError):  # pragma: no cover - another SciPy layout
        pass
    lo, hi = int(index.min()), int(index.max()) + 1  # pragma: no cover - the public, slow way
    fresh = _engine(dim, scramble, seed)  # pragma: no cover
    span = _draw(fresh.fast_forward(lo) if lo else fresh, hi - lo)  # pragma: no cover
    return span[index - lo]  # pragma: no cover
