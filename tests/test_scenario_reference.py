"""masctl against the float64 reference on scenarios loaded from files (tests/scenarios/).

The reference reads each file with plain tomllib and its own literal hierarchy
(`reference.scenario_cfg`), not masctl's scenario or topology tables; only the traced
parameters (the paper's gains) and the noise draws are shared."""

import tomllib
from pathlib import Path

import numpy as np
from reference import reference_run, scenario_cfg
from test_reference import cfg_for

import masctl
from masctl.engine.noise import draw_noise
from masctl.model.scenario_file import load_scenario

HERE = Path(__file__).parent / "scenarios"
RECORD = ("tau1", "triggered")


def compare_file(name: str, seed: int = 1):
    path = HERE / name
    scenario = load_scenario(path)
    params = scenario.default_params()
    ours = masctl.simulate(scenario, params, seed=seed, x64=True, record=RECORD)
    with open(path, "rb") as fh:
        doc = tomllib.load(fh)
    own = scenario_cfg(doc)
    cfg = {**cfg_for(scenario, params), **own}  # every scenario-derived key from the file
    noise = draw_noise(scenario, seed, dtype=np.float64)
    ref = reference_run(cfg, noise, int(round(doc["horizon"] / own["dt"])))
    return scenario, ours, ref


def check_against_reference(ours, ref):
    np.testing.assert_array_equal(ours.trajectory["triggered"], ref["triggered"])
    np.testing.assert_allclose(ours.trajectory["tau1"], ref["tau1"], rtol=0, atol=1e-5)
    m, r = ours.metrics, ref["metrics"]
    np.testing.assert_array_equal(m["triggers"], r["triggers"])
    for key in ("mae", "mae_true", "mean_inter_event", "min_inter_event"):
        np.testing.assert_allclose(m[key], r[key], rtol=1e-5, err_msg=key)
    assert not ours.diverged


def test_six_agents_from_a_file_match_the_reference_trigger_for_trigger():
    scenario, ours, ref = compare_file("six.toml")
    assert scenario.n_agents == 6 and len(scenario.topology) == 2
    check_against_reference(ours, ref)


def test_twenty_agents_three_modes_from_a_file_match_the_reference():
    scenario, ours, ref = compare_file("twenty.toml")
    assert scenario.n_agents == 20 and len(scenario.topology) == 3
    check_against_reference(ours, ref)
