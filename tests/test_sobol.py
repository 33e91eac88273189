"""Sobol' designs from `scipy.stats.qmc`: the points of today's sweep files bit for bit against
the hand-written generator masctl used before (tests/sobol_reference.py), scrambling from a
seed, and more than 21 dimensions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sobol_reference as reference

from masctl.experiments.sweep.sobol import MAX_DIMENSIONS, sobol, sobol_at
from masctl.experiments.sweep.spec import SweepError, load_sweep, parse_sweep

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("dim", [1, 2, 6, 21])
def test_points_are_the_hand_written_generators(dim):
    index = np.r_[0:300, 2**20 - 3 : 2**20 + 5, 2**32 - 4 : 2**32]
    got = sobol_at(index, dim) if dim < 6 else sobol(1024, dim, 7)
    want = reference.sobol_at(index, dim) if dim < 6 else reference.sobol(1024, dim, 7)
    assert got.dtype == np.float64 and np.array_equal(got, want)


def test_the_shipped_sobol_sweep_keeps_its_design():
    spec = load_sweep(ROOT / "sweeps" / "gains_sobol.toml")
    assert spec.method == "sobol" and not spec.scramble
    index = np.r_[0:64, 4000:4096]
    want = reference.sobol_at(spec.skip + index, len(spec.random_axes))
    assert np.array_equal(spec.unit_samples(index), want)


FILE = """
[scenario]
horizon = 0.05
[random]
samples = 64
{extra}
axes = {{ c1 = {{ low = 5.0, high = 30.0 }}, nu1 = {{ low = 5.0, high = 40.0 }} }}
"""


def test_scramble_is_seeded_and_keeps_the_balance():
    plain = parse_sweep(FILE.format(extra=""), "plain.toml").unit_samples()
    one = parse_sweep(FILE.format(extra="scramble = true\nseed = 1"), "a.toml").unit_samples()
    again = parse_sweep(FILE.format(extra="scramble = true\nseed = 1"), "b.toml").unit_samples()
    other = parse_sweep(FILE.format(extra="scramble = true\nseed = 2"), "c.toml").unit_samples()
    assert np.array_equal(one, again) and not np.array_equal(one, other)
    assert not np.array_equal(one, plain)
    for design in (plain, one, other):  # 64 = 2**6 points: one in each interval of 1/64
        for column in design.T:
            assert sorted(np.floor(column * 64).astype(int)) == list(range(64))
    part = parse_sweep(FILE.format(extra="scramble = true\nseed = 1"), "a.toml")
    assert np.array_equal(part.unit_samples(np.arange(10, 20)), one[10:20])  # any subset


def test_scramble_needs_sobol_and_a_bool():
    with pytest.raises(SweepError, match=r"\[random\] scramble"):
        parse_sweep(FILE.format(extra='scramble = true\nmethod = "uniform"'), "u.toml")
    with pytest.raises(SweepError, match=r"\[random\] scramble"):
        parse_sweep(FILE.format(extra="scramble = 1"), "u.toml")


def test_more_than_21_dimensions():
    assert MAX_DIMENSIONS > 1000
    wide = sobol(256, 40)
    assert wide.shape == (256, 40) and np.array_equal(wide[:, :21], reference.sobol(256, 21))
    for column in wide.T:  # every dimension balanced over 2**8 points
        assert sorted(np.floor(column * 256).astype(int)) == list(range(256))
