"""Parameter registry: names, defaults, parsing, validation messages."""

import math
import re

import numpy as np
import pytest

from masctl.params import ParameterError, default_params, parameter_names, with_overrides


def test_canonical_names_for_two_and_three_states():
    two = parameter_names(2)
    for name in (
        "c1 c2 nu1 nu2 filter_a1 filter_a2 rho_bar h1 h2 h_phi h_r gamma_theta1 "
        "gamma_theta2 gamma_phi gamma_r varpi1 varpi2 H g Delta0 Gamma_bar "
        "eta_bar"
    ).split():
        assert name in two
    three = parameter_names(3)
    assert {"c3", "nu3", "h3", "gamma_theta3"} <= set(three) and "c3" not in two


def test_paper_defaults():
    p = default_params(4, 2)
    assert float(p["c1"]) == 15 and float(p["c2"]) == 20 and float(p["H"]) == 0.6
    np.testing.assert_array_equal(p["Gamma_bar"], [0.34, 1, 1, 1])
    assert float(p["gamma_theta2"]) == 0.08 and float(p["Delta0"]) == 0.5


def test_overrides_parse_strings_per_agent_and_inf():
    p = with_overrides(
        default_params(4, 2),
        {"c1": "12", "H": "inf", "Gamma_bar": "0.3,1,1,1", "observer": "off"},
        4,
        2,
    )
    assert float(p["c1"]) == 12 and math.isinf(float(p["H"])) and float(p["observer"]) == 0
    np.testing.assert_array_equal(p["Gamma_bar"], [0.3, 1, 1, 1])


@pytest.mark.parametrize(
    "name,value,fragment",
    [
        ("cc1", "1", "Did you mean 'c1'"),
        ("c3", "1", "unknown parameter 'c3'"),
        ("Delta0", "1.5", "open interval (0, 1)"),
        ("c1", "-2", "> 0"),
        ("c1", "abc", "cannot read 'abc'"),
        ("Gamma_bar", "1,2", "4 values"),
        ("H", "-1", ">= 0 or inf"),
        ("observer", "0.5", "0 or 1"),
        ("nu1", "nan", "> 0"),
    ],
)
def test_bad_values_name_the_parameter_and_what_is_allowed(name, value, fragment):
    with pytest.raises(ParameterError) as err:
        with_overrides(default_params(4, 2), {name: value}, 4, 2)
    assert fragment in str(err.value) and repr(name) in str(err.value)


@pytest.mark.parametrize(
    "field,value,message",
    [
        ("initial_state", ((math.nan, 0.0),) * 4, "initial_state = "),
        ("initial_state", ((0.0, math.inf),) * 4, "allowed: finite numbers"),
        ("rbf_width", math.inf, "rbf_width = inf: allowed: a finite number > 0"),
        ("rbf_width", 0.0, "rbf_width = 0.0: allowed: a finite number > 0"),
        ("rbf_centers", (0.0, math.nan), "rbf_centers = (0.0, nan): allowed: finite numbers"),
        ("rbf_centers", (), "rbf_centers = (): allowed: finite numbers, one or more"),
    ],
)
def test_scenario_refuses_non_finite_fields(field, value, message):
    from masctl.model.scenario import ScenarioError, paper_scenario

    with pytest.raises(ScenarioError, match=re.escape(message)):
        paper_scenario().replace(**{field: value})
