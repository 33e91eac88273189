"""The mechanism and plant registries and plug-ins: what is derived from the registry, the
protocol checks at load time, and a plug-in mechanism (examples/dwell.py) usable like a
shipped one (docs/extending.md)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import masctl
from masctl import mechanisms, plants, plugins
from masctl.base.config import ConfigError
from masctl.params import PARAMETERS, ParameterError, parameter_names

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "dwell.py"


def test_docs_mechanism_table_is_the_registry():
    doc = (ROOT / "docs" / "model.md").read_text()
    match = re.search(
        r"<!-- mechanism table: [^>]*-->\n(.*?)\n<!-- end of mechanism table -->", doc, re.S
    )
    assert match, "docs/model.md lost its generated mechanism table"
    assert match[1].strip() == mechanisms.table_markdown()


def test_trigger_vocabulary_is_derived_from_the_registry():
    triggers = mechanisms.triggers()
    assert list(triggers) == ["FT", "RT", "ST", "periodic", "dynamic", "continuous"]
    event = mechanisms.registered()[0]
    assert {a.name for a in event.names()} == {"FT", "RT", "ST"}
    st = mechanisms.trigger_overrides("st")
    assert st["H"] == PARAMETERS[[s.name for s in PARAMETERS].index("H")].default
    assert mechanisms.trigger_label(0, {"H": 0.0}) == "FT"
    assert mechanisms.trigger_label(0, {"H": np.inf}) == "RT"
    assert mechanisms.trigger_label(0, {"H": 0.3}) == "ST"
    assert mechanisms.trigger_label(2, {"H": 0.0}) == "dynamic"
    names = parameter_names(2)
    for m in mechanisms.registered():  # every mechanism's parameters are registry parameters
        assert all(spec.name in names for spec in m.parameters)
    assert mechanisms.unrelaxed_parameters() == (
        "mechanism",
        "trigger_period",
        "trigger_beta",
        "trigger_theta",
        "trigger_eta0",
    )
    assert tuple(mechanisms.DISCRETE) == ("mechanism", "trigger_period")


def test_no_trigger_level_is_written_into_help_or_error_texts():
    for path in ("masctl/cli/common.py", "masctl/experiments/search/spec.py"):
        assert "0.6" not in (ROOT / path).read_text(), path
    from masctl.cli import build_parser

    help_text = build_parser()._subparsers._group_actions[0].choices["simulate"].format_help()
    for name in mechanisms.triggers():
        assert name in help_text


class _Broken(mechanisms.Mechanism):
    name = "broken"
    label = "no decision"


class _Clash(mechanisms.Mechanism):
    name = "clash"
    label = "reuses a parameter"
    parameters = (masctl.params.ParamSpec("trigger_period", "T", "—", "taken", 1.0),)

    def fires(self, p, state, step):
        return step.s > 0, state


def test_protocol_breaks_are_refused_naming_what_is_missing(tmp_path):
    with pytest.raises(ConfigError, match="missing 'fires"):
        mechanisms.check_protocol(_Broken())
    with pytest.raises(ConfigError, match="'trigger_period': the name is already registered"):
        mechanisms.check_protocol(_Clash())
    with pytest.raises(ConfigError, match="not a masctl.plants.Plant"):
        plants.check_protocol(object())
    empty = tmp_path / "empty.py"
    empty.write_text("X = 1\n")
    with pytest.raises(plugins.PluginError, match="neither MECHANISMS nor PLANTS"):
        plugins.load_file(empty)
    bad = tmp_path / "bad.py"
    bad.write_text(
        "from masctl.mechanisms import Mechanism\n"
        "class M(Mechanism):\n    name = 'nolabel'\n"
        "    def fires(self, p, s, step):\n        return step.s > 0, s\n"
        "MECHANISMS = [M()]\n"
    )
    with pytest.raises(ConfigError, match="missing 'label'"):
        plugins.load_file(bad)
    assert "nolabel" not in mechanisms.names() and plugins.loaded_plugins() == []


def test_cli_refuses_a_broken_plugin_with_exit_2(tmp_path, capsys):
    from masctl.cli import main

    bad = tmp_path / "bad.py"
    bad.write_text("MECHANISMS = [object()]\n")
    assert main(["--plugin", str(bad), "simulate", "--horizon", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "not a masctl.mechanisms.Mechanism" in err and "Traceback" not in err


def test_plants_are_a_validated_static_scenario_choice():
    assert plants.names()[0] == "paper" and masctl.paper_scenario().plant == "paper"
    with pytest.raises(masctl.ScenarioError, match="Did you mean 'manipulator'"):
        masctl.paper_scenario(plant="manipulatr")
    assert "plant" not in masctl.paper_scenario().describe()  # the paper's identity unchanged
    assert masctl.paper_scenario(plant="manipulator").describe()["plant"] == "manipulator"
    from masctl.experiments.sweep import SweepError, parse_sweep

    assert parse_sweep('[scenario]\nplant = "manipulator"\n').scenario.plant == "manipulator"
    with pytest.raises(SweepError, match=r"plant = 'pendulum': unknown"):
        parse_sweep('[scenario]\nplant = "pendulum"\n')
    three = tuple(row + (0.1,) for row in masctl.paper_scenario().initial_state)
    with pytest.raises(masctl.ScenarioError, match="defined for n = 2 states, not 3"):
        masctl.paper_scenario(plant="manipulator", initial_state=three)


@pytest.fixture
def dwell():
    record = plugins.load_file(EXAMPLE)
    yield record
    plugins.unload_all()


def test_example_plugin_is_usable_everywhere_a_shipped_mechanism_is(dwell):
    import hashlib

    from masctl.experiments.sweep import parse_sweep

    assert plugins.loaded_plugins() == [dwell]
    assert dwell["sha256"] == hashlib.sha256(EXAMPLE.read_bytes()).hexdigest()
    assert "trigger_dwell" in parameter_names(2)
    assert mechanisms.trigger_name("DWELL") == "dwell"
    code = mechanisms.code_of("dwell")
    spec = parse_sweep('[grid]\ntrigger = ["ST", "dwell"]\ntrigger_dwell = [0.002, 0.004]\n')
    assert list(spec.design().batched["mechanism"]) == [0.0, 0.0, code, code]
    from masctl.model.relaxed import check_relaxable

    with pytest.raises(ParameterError, match="'mechanism' = dwell"):
        check_relaxable({"mechanism": np.asarray(float(code))})


def test_example_dwell_trigger_keeps_its_dwell_and_is_st_at_zero(dwell):
    scn = masctl.paper_scenario(horizon=0.1, integrator="euler")
    code = float(mechanisms.code_of("dwell"))
    batch = {
        "mechanism": np.asarray([0.0, code, code]),
        "trigger_dwell": np.asarray([0.0, 0.0, 0.004]),
    }
    out = masctl.simulate_batch(scn, batch, seeds=0, record=("triggered",))
    for name in ("mae", "triggers", "min_inter_event"):  # T_d = 0 is ST, bit for bit
        np.testing.assert_array_equal(out.metrics[name][1], out.metrics[name][0])
    fired = out.trajectory["triggered"][:, 2]
    for agent in range(scn.n_agents):
        gaps = np.diff(np.flatnonzero(np.r_[True, fired[1:, agent]]))
        assert gaps.min() >= 4  # never two updates closer than T_d = 4 steps
    assert out.metrics["triggers"][2].sum() < out.metrics["triggers"][0].sum()


def test_front_colours_are_the_registry_entries(dwell, monkeypatch):
    """A trigger's points and front take the colour its registry entry gives (a plug-in's
    too); a name with none takes the figure's next colour."""
    from masctl.analysis.plots.front import OTHER_COLORS, group_color

    shipped = [a.name for m in mechanisms.registered()[:4] for a in m.names()]
    colours = [group_color(name, 0) for name in shipped]
    assert all(colours) and len(set(colours)) == len(shipped)  # one colour each
    assert group_color("dwell", 3) == OTHER_COLORS[3]
    monkeypatch.setattr(type(mechanisms.registered()[mechanisms.code_of("dwell")]), "color", "C6")
    assert group_color("dwell", 3) == "C6"
