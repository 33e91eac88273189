"""Structure as data (masctl/model/structure.py): one compiled program per shape, the structure
traced."""

import dataclasses

import numpy as np
import pytest

import masctl
from masctl.model import networks
from masctl.model.scenario import Faults
from masctl.model.structure import Layout, same_shape, shape_of, structure_of
from masctl.model.topology import TopologyMode

#: The paper's network with its faults and switch inside a 0.12 s horizon, so that no fault
#: table is one value throughout (`masctl.model.structure.splats`): its variants below share a
#: program.
EARLY = masctl.paper_scenario(horizon=0.12).replace(
    faults=dataclasses.replace(
        Faults.paper(4), sensor_onset=(0.05, 9.0, 9.0, 9.0), actuator_onset=(0.04,) * 4
    ),
    topology=tuple(
        TopologyMode(start, mode.edges, mode.leader_weights)
        for start, mode in zip((0.0, 0.08), masctl.paper_scenario().topology)
    ),
)


def _variants():
    """Scenarios of EARLY's shape and layout that differ in each part of the structure."""
    f = EARLY.faults
    yield (
        "fault on agent 3",
        EARLY.replace(faults=dataclasses.replace(f, sensor_onset=(9.0, 9.0, 0.03, 9.0))),
    )
    yield (
        "actuator onsets",
        EARLY.replace(faults=dataclasses.replace(f, actuator_onset=(0.02, 0.05, 0.07, 0.1))),
    )
    yield "initial state", EARLY.replace(initial_state=((0.3, 0.1),) * 2 + ((0.1, 0.0),) * 2)
    modes = EARLY.topology
    yield (
        "switch instant",
        EARLY.replace(
            topology=(modes[0], TopologyMode(0.05, modes[1].edges, modes[1].leader_weights))
        ),
    )
    weights = ((1, 0, 2.0), (2, 0, -1.0), (3, 0, 3.0))  # other gains, agent 1 still the parent
    yield "gains", EARLY.replace(topology=(modes[0], TopologyMode(0.08, weights, (1.0, 0, 0, 0))))


def _via_agent_two():
    """EARLY with agent 2 as the parent agent in both modes: another layout (the weighted
    reference reads the parent's row at a fixed place)."""
    via_two = ((0, 1, 1.0), (2, 1, -1.0), (3, 1, 1.0))  # agent 2 follows the leader, the rest it
    flipped = tuple((i, j, -w) for i, j, w in via_two)
    second = (
        TopologyMode(0.0, via_two, (0, 1.0, 0, 0)),
        TopologyMode(0.08, flipped, (0, 1.0, 0, 0)),
    )
    return EARLY.replace(topology=second)


def test_scenarios_of_one_shape_share_the_static_argument():
    """Host side: every variant has EARLY's shape and layout, so the same static argument and
    the same pytree structure, while its traced leaves differ."""
    base = structure_of(EARLY, np.float32)
    assert base.layout == Layout(2, (0,), True, splats=base.layout.splats)  # signs change
    for label, scenario in _variants():
        assert same_shape(EARLY, scenario) is None, label
        assert shape_of(scenario) == shape_of(EARLY), label
        other = structure_of(scenario, np.float32)
        assert other.layout == base.layout, label
        leaves = zip(base.tree_flatten()[0], other.tree_flatten()[0])
        assert any(not np.array_equal(a, b) for a, b in leaves), label


def test_a_shape_change_is_named():
    assert same_shape(EARLY, EARLY.replace(horizon=0.2)) == "horizon"
    star = networks.star(4)
    assert same_shape(EARLY, EARLY.replace(topology=(star,))) == "topology modes"
    tree = EARLY.replace(topology=(networks.tree(4, 2),))  # parents: two agents, a copy
    assert same_shape(tree, EARLY.replace(topology=(star,))) == "parent form"
    wide = EARLY.replace(initial_state=((0.1, 0.2, 0.3),) * 4)
    assert same_shape(EARLY, wide) == "states"
    assert same_shape(EARLY, _via_agent_two()) == "parent form"


def test_a_table_of_one_value_stays_a_constant():
    """Fault schedules that never switch within the run are one value throughout: they stay
    constants of the program (as every table was before structure became data)."""
    late = structure_of(masctl.paper_scenario(horizon=0.12), np.float32)
    constant = {entry[0] for entry in late.layout.splats}
    assert {1, 2} <= constant  # sensor_steps, actuator_steps
    traced = late.tree_flatten()[0]
    assert not any(leaf is late.sensor_steps or leaf is late.actuator_steps for leaf in traced)
    early = structure_of(EARLY, np.float32)
    assert not {1, 2} & {entry[0] for entry in early.layout.splats}


def test_a_second_scenario_of_one_shape_compiles_nothing():
    """simulate_batch on scenarios that differ in network, fault placement, onsets, switch
    instant and initial state: one compiled program (JAX's own cache count), and each
    variant's own numbers."""
    from masctl.engine.runner import _compiled

    c1 = {"c1": [10.0, 20.0]}
    base = masctl.simulate_batch(EARLY, c1, seeds=[0, 1]).metrics
    before = _compiled._cache_size()
    for label, scenario in _variants():
        out = masctl.simulate_batch(scenario, c1, seeds=[0, 1]).metrics
        assert _compiled._cache_size() == before, label
        assert not np.array_equal(out["mae"], base["mae"]), label


def test_a_variant_gives_the_numbers_of_its_own_program():
    """The shared program gives a variant the bits of a program that has its structure as
    constants (`masctl.engine.simulation.simulate_core` by default), on the same 32 lanes."""
    import jax

    from masctl.engine.noise import seed_keys
    from masctl.engine.runner import LANES
    from masctl.engine.simulation import simulate_core
    from masctl.params import expand_params

    scenario = dict(_variants())["fault on agent 3"]
    shared = masctl.simulate_batch(scenario, seeds=[3]).metrics
    leaves = expand_params(scenario, scenario.default_params(), LANES, np.float32, xp=np)
    keys = seed_keys(np.full(LANES, 3))
    alone = jax.jit(lambda leaves, keys: simulate_core(scenario, leaves, keys)[0])(leaves, keys)
    for name in ("mae", "triggers", "mae_true"):
        np.testing.assert_array_equal(shared[name][0], np.asarray(alone[name][0]), err_msg=name)


def test_many_structures_give_the_numbers_of_one_by_one():
    """simulate_structures puts one structure on each device of a call: each scenario gets the
    bits simulate_batch gives it alone, also for a scenario of another layout (its own
    program) and a batch longer than one device's share."""
    scenarios = [scenario for _, scenario in _variants()][:2] + [_via_agent_two()]
    c1 = {"c1": np.linspace(8.0, 30.0, 70)}  # 70 runs: three device chunks per scenario
    many = masctl.simulate_structures(scenarios, c1, seeds=np.arange(70) % 5)
    for scenario, result in zip(scenarios, many):
        alone = masctl.simulate_batch(scenario, c1, seeds=np.arange(70) % 5).metrics
        for name, value in alone.items():
            np.testing.assert_array_equal(result.metrics[name], value, err_msg=name)


def test_structures_of_another_size_are_refused_by_index():
    wide = EARLY.replace(initial_state=((0.1, 0.2, 0.3),) * 4)
    with pytest.raises(masctl.ScenarioError, match=r"scenarios\[1\]: 3 states, scenarios\[0\] 2"):
        masctl.simulate_structures([EARLY, wide])
    with pytest.raises(masctl.ScenarioError, match="non-empty list"):
        masctl.simulate_structures([])


@pytest.mark.parametrize(
    "call, error, match",
    [
        (
            lambda: masctl.simulate_structures([EARLY], devices=0),
            masctl.ParameterError,
            "devices = 0",
        ),
        (lambda: masctl.simulate_structures([EARLY], devices=-1), masctl.ParameterError, "-1"),
        (lambda: masctl.simulate_structures([EARLY], devices=True), masctl.ParameterError, "True"),
        (lambda: masctl.simulate_structures("paper"), masctl.ScenarioError, "scenarios: str"),
        (lambda: masctl.simulate_structures(b"x"), masctl.ScenarioError, "scenarios: bytes"),
        (
            lambda: masctl.simulate_structures([EARLY, 5]),
            masctl.ScenarioError,
            r"scenarios\[1\]: int",
        ),
        (lambda: structure_of(EARLY, "text"), masctl.ScenarioError, "dtype = 'text'"),
        (lambda: structure_of(EARLY, np.int32), masctl.ScenarioError, "a float dtype"),
    ],
)
def test_bad_structure_arguments_are_refused_by_name(call, error, match):
    """Host side, before any work: each refusal names the argument, the value and what is
    allowed (devices below 1 were once taken as all devices)."""
    with pytest.raises(error, match=match):
        call()


def test_two_networks_of_one_shape_are_two_identities():
    """A run folder's identity holds the whole scenario, structure included: two networks of one
    shape share a program but never a folder."""
    from masctl.files.store import identity

    a = masctl.Scenario(
        topology=(networks.tree(20, 1),), initial_state=((0.1, 0.2),) * 20, faults=Faults.none(20)
    )
    b = a.replace(topology=(networks.tree(20, 2),))
    assert same_shape(a, b) is None
    assert identity.differences(identity.canonical(a), identity.canonical(b))


def test_a_network_family_is_reproduced_from_its_seed():
    """Host side: network k of a family is drawn with seed + k, so a family is reproduced from
    its seed; camps re-sign every network so that its groups are the camps."""
    camps = [[1, 2], [3, 4]]
    family = masctl.network_family(EARLY, 3, seed=7, camps=camps)
    assert [s.name for s in family] == ["network-7", "network-8", "network-9"]
    again = masctl.network_family(EARLY, 1, seed=8, camps=camps)[0]
    assert again.topology == family[1].topology
    for scenario in family:
        signs = masctl.switching_tables(scenario.topology).signs[0]
        assert list(signs) == [1, 1, -1, -1]
        assert scenario.faults == EARLY.faults and scenario.initial_state == EARLY.initial_state
    with pytest.raises(masctl.ScenarioError, match="count = 0"):
        masctl.network_family(EARLY, 0)


def test_fault_placements_move_one_fault_and_share_one_program():
    """Host side: a sensor fault on each agent in turn, with the magnitudes of the base's
    faulty agent and the known bound Γ̄ following it; every placement has one shape and
    layout, so the study compiles once."""
    placements = masctl.fault_placements(EARLY, 0.06)
    assert [s.name for s in placements] == [f"sensor-fault-{i}" for i in range(1, 5)]
    for i, scenario in enumerate(placements):
        f = scenario.faults
        assert [t < 1 for t in f.sensor_onset] == [j == i for j in range(4)]
        assert f.sensor_gain[i] == 0.34 and f.sensor_bias[i] == 0.28
        assert scenario.default_params()["Gamma_bar"][i] == pytest.approx(0.34)
        assert f.actuator_onset == EARLY.faults.actuator_onset
        assert same_shape(placements[0], scenario) is None
    with pytest.raises(masctl.ScenarioError, match="agents: 5"):
        masctl.fault_placements(EARLY, 1.0, agents=[5])
    with pytest.raises(masctl.ScenarioError, match="kind = 'motor'"):
        masctl.fault_placements(EARLY, 1.0, kind="motor")
