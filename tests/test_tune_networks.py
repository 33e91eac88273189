"""Tuning across networks: ``[objective] networks`` trains on the mean over a family of
networks, ``[evaluate] networks`` checks the result on held-out ones. Host-side: the simulator
is replaced by a function whose metrics name the network they ran on."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from masctl.experiments.tune import TuneError, evaluate, hard_metrics, parse_spec
from masctl.model import networks

TEXT = """
[scenario]
preset = "paper"
horizon = 0.1

[objective]
agents = "all"
lambda = [0.1]
seeds = [0, 1]
networks = { generate = "digraph", samples = 3, seed = 0, camps = [2, 2] }

[tune.c1]
lower = 2.0
upper = 80.0

[optimizer]
steps = 2

[evaluate]
seeds = [7, 8]
networks = { generate = "digraph", samples = 2, seed = 100, camps = [2, 2] }
"""


def spec_of(text: str = TEXT):
    return parse_spec(tomllib.loads(text), source="t.tune.toml")


def family(seed: int, count: int) -> list:
    """The networks drawn independently: digraph k with seed + k, re-signed to the camps."""
    signs = networks.camp_signs([[1, 2], [3, 4]], 4)
    return [(networks.with_camps(networks.digraph(4, seed + k, 0), signs),) for k in range(count)]


def test_the_training_and_held_out_networks_are_the_generators_draws():
    spec = spec_of()
    assert list(spec.networks) == family(0, 3)
    assert list(spec.eval_networks) == family(100, 2)
    assert [s.topology for s in spec.training()] == family(0, 3)
    assert [s.topology for s in spec.evaluation()] == family(100, 2)
    assert all(s.faults == spec.scenario.faults for s in spec.training())


def fake_simulate(spec, calls: list):
    """A simulator whose MAE of every run is its network's number (1, 2, ...) plus the point's
    c1 / 100, and whose updates are 10 x that number; it records the scenarios it ran."""
    numbers = {net: k + 1 for k, net in enumerate(spec.networks + spec.eval_networks)}

    def simulate(scenario, points, seeds, *, params=None, x64=False, devices=None):
        calls.append(scenario)
        k = numbers.get(scenario.topology, 0)
        c1 = np.repeat(np.asarray(points["c1"], np.float64), len(seeds))
        runs = len(c1)
        mae = np.repeat((k + c1 / 100)[:, None], 4, axis=1)
        return {
            "mae": mae,
            "triggers": np.full((runs, 4), 10.0 * k),
            "diverged": np.zeros(runs),
            **{m: mae for m in ("mae_true", "min_inter_event", "mean_inter_event")},
        }

    return simulate


def test_the_objective_is_the_mean_over_the_training_networks():
    spec = spec_of()
    calls: list = []
    X = np.asarray([[10.0], [30.0]])
    mae, trig = hard_metrics(spec, X, fake_simulate(spec, calls))
    assert [s.topology for s in calls] == family(0, 3)  # one batch per training network
    np.testing.assert_allclose(mae, [2.0 + 0.1, 2.0 + 0.3])  # mean of networks 1, 2, 3
    np.testing.assert_allclose(trig, [20.0, 20.0])


def test_the_result_is_checked_on_the_held_out_networks():
    spec = spec_of()
    calls: list = []
    summaries = evaluate(spec, [{"c1": 10.0}, {"c1": 50.0}], fake_simulate(spec, calls))
    assert [s.topology for s in calls] == family(100, 2)
    for summary, c1 in zip(summaries, (10.0, 50.0), strict=True):
        assert summary["networks"] == 2 and summary["seeds"] == [7, 8]
        # held-out networks 4 and 5, 2 seeds each, pooled per point
        np.testing.assert_allclose(summary["mae"]["mean"], [4.5 + c1 / 100] * 4)
        np.testing.assert_allclose(summary["mae"]["std"], [0.5] * 4)
        np.testing.assert_allclose(summary["triggers"]["mean"], [45.0] * 4)


def test_without_networks_the_tune_runs_its_scenario_once():
    text = TEXT.replace(
        'networks = { generate = "digraph", samples = 3, seed = 0, camps = [2, 2] }\n', ""
    ).replace('networks = { generate = "digraph", samples = 2, seed = 100, camps = [2, 2] }\n', "")
    spec = spec_of(text)
    calls: list = []
    hard_metrics(spec, np.asarray([[10.0]]), fake_simulate(spec, calls))
    evaluate(spec, [{"c1": 10.0}], fake_simulate(spec, calls))
    assert calls == [spec.scenario, spec.eval_scenario]


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("seed = 100", "seed = 0", "also training networks"),
        ("[tune.c1]", '[gradient]\nestimator = "relaxed"\n[tune.c1]', "relaxed estimator"),
        ('networks = { generate = "digraph", samples = 3, seed = 0, camps = [2, 2] }', "", "need"),
        ("samples = 3, seed = 0, camps = [2, 2]", "samples = 3, camps = [3, 3]", "camps"),
        ("samples = 3, seed = 0", "samples = 0, seed = 0", "samples"),
        ('{ generate = "digraph", samples = 3', '{ generate = "digrap", samples = 3', "digraph"),
    ],
)
def test_bad_networks_are_refused_naming_the_table(old, new, message):
    assert old in TEXT
    with pytest.raises(TuneError) as info:
        spec_of(TEXT.replace(old, new, 1))
    assert message in str(info.value)
    assert "networks" in str(info.value)


def test_held_out_networks_overlapping_the_training_seeds_or_of_another_mode_count_are_refused(
    tmp_path,
):
    """A held-out family whose seeds overlap the training ones shares a network (named by its
    position); a held-out network with another mode count is not of the training family."""
    overlap = TEXT.replace("samples = 2, seed = 100", "samples = 2, seed = 2")
    with pytest.raises(TuneError, match=r"\[evaluate\] networks\[1\]: 1 of the held-out"):
        spec_of(overlap)
    two = tmp_path / "two.toml"
    two.write_text(
        'agents = 4\n[initial]\ndefault = [0.1, 0.1]\n[[modes]]\ngenerate = "tree"\nseed = 1\n'
        '[[modes]]\ngenerate = "tree"\nseed = 3\nstart = 0.05\n'
    )
    held_out = TEXT.replace(
        '{ generate = "digraph", samples = 2, seed = 100, camps = [2, 2] }', '["two.toml"]'
    )
    with pytest.raises(TuneError, match=r"networks\[1\]: 2 mode\(s\); allowed: the training"):
        parse_spec(tomllib.loads(held_out), source=str(tmp_path / "t.tune.toml"))
