"""Hostile input at the boundary (masctl/base/config.py, scenario_file.py, scenario.py, topology.py,
networks.py, runner.py): every case ends in a valid `Scenario` or in one masctl error whose
message is one line, before any work. Host side: nothing here compiles a run."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import masctl
from masctl.base import config
from masctl.base.config import ConfigError, read_toml
from masctl.model import networks
from masctl.model.scenario import OVERRIDES, ScenarioError, paper_scenario
from masctl.model.scenario_file import (
    PRESET_KEYS,
    ScenarioFileError,
    load_scenario,
    scenario_from_table,
    toml_text,
)
from masctl.model.topology import TopologyError, TopologyMode
from masctl.params import ParameterError

ROOT = Path(__file__).parent.parent

SMALL = {
    "agents": 3,
    "horizon": 1.0,
    "initial": {"default": [0.1, 0.2]},
    "modes": [{"start": 0.0, "leader_edges": [[1, 1.0]], "edges": [[1, 2, 1.0], [2, 3, -1.0]]}],
}


def write_doc(tmp_path: Path, doc: dict, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(toml_text(doc))
    return path


def refused(path: Path, error: type[Exception] = ScenarioFileError) -> str:
    """The one-line message of ``error`` that loading ``path`` raises."""
    with pytest.raises(error) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message and len(message) < 400, message
    return message


def with_mode(**mode) -> dict:
    return {**SMALL, "modes": [{"start": 0.0, "leader_edges": [[1, 1.0]], **mode}]}


# --- numbers: finite and within float32's reach ------------------------------------------------


@pytest.mark.parametrize(
    "change,fragment",
    [
        ({"theta0": math.nan}, "theta0: nan; allowed: finite numbers of magnitude <= 1e+06"),
        ({"phi_hat0": math.inf}, "phi_hat0: inf; allowed: finite numbers"),
        ({"r_hat0": -1e30}, "r_hat0: -1e+30; allowed: finite numbers"),
        ({"initial": {"default": [1e300, 0.2]}}, "initial_state: 1e+300; allowed"),
        ({"initial": {"default": [5.0, 0.2]}, "divergence_bound": 1.0}, "below divergence_bound"),
        ({"rbf_width": 1e-9}, "rbf_width = 1e-09: allowed: 0.001 .. 1e+06"),
        ({"divergence_bound": 1e300}, "divergence_bound = 1e+300: allowed: at most 1e+30"),
        ({"leader": {"terms": [[1e30, 1.0]]}}, "leader terms[1].amplitude: 1e+30"),
        ({"faults": {"bias_frequency": 1e39}}, "faults.bias_frequency: 1e+39; allowed"),
        ({"rbf_centers": [0.0, math.nan]}, "rbf_centers[2]: nan; allowed: a finite number"),
    ],
)
def test_a_number_beyond_its_bounds_is_refused_in_a_file(tmp_path, change, fragment):
    assert fragment in refused(write_doc(tmp_path, {**SMALL, **change}))


@pytest.mark.parametrize("weight", [1e30, 1e39, -1e7, math.inf])
def test_a_weight_beyond_1e6_is_refused_in_a_file_and_in_python(tmp_path, weight):
    doc = with_mode(edges=[[1, 2, weight], [2, 3, -1.0]])
    assert "modes[1].edges[1]: weight " in refused(write_doc(tmp_path, doc))
    with pytest.raises(TopologyError, match="magnitude <= 1e"):
        TopologyMode(0.0, ((1, 0, weight),), (1.0, 0.0))
    with pytest.raises(TopologyError, match="l_1"):
        TopologyMode(0.0, (), (weight,))
    with pytest.raises(TopologyError, match="weight"):
        networks.with_magnitude(networks.chain(3), abs(weight))


@pytest.mark.parametrize(
    "field,value,fragment",
    [
        ("theta0", math.nan, "theta0: nan"),
        ("phi_hat0", math.inf, "phi_hat0: inf"),
        ("r_hat0", -1e30, "r_hat0: -1e+30"),
        ("initial_state", ((1e300, 0.0),) * 4, "initial_state: 1e+300"),
        ("initial_state", 5, "initial_state = 5: allowed: a tuple"),
        ("initial_state", [[0.1, 0.2]] * 4, "allowed: a tuple of one tuple"),
        ("topology", [], "topology = []: allowed: a non-empty tuple"),
        ("faults", masctl.Faults(*([[1.0] * 4] * 6)), "allowed: a masctl.Faults of tuples"),
        ("theta0", "0.1", "theta0 = '0.1': allowed: a number"),
    ],
)
def test_the_python_scenario_refuses_what_a_file_refuses(field, value, fragment):
    with pytest.raises(ScenarioError, match=None) as info:
        paper_scenario().replace(**{field: value})
    assert fragment in str(info.value)


def test_scenario_tables_of_sweeps_refuse_non_finite_overrides(tmp_path):
    net = write_doc(tmp_path, SMALL, "net.toml")
    for table in (
        {"preset": "paper", "theta0": math.nan},
        {"file": net.name, "r_hat0": -1e30},
        {**SMALL, "phi_hat0": math.inf},
    ):
        with pytest.raises(ScenarioError) as info:
            scenario_from_table(table, str(tmp_path / "s.toml"), tmp_path)
        assert "allowed: finite numbers" in str(info.value)


@pytest.mark.parametrize("text", ["1_0", "١", "１", "0x10", "1e", "in f"])
def test_set_reads_ascii_decimals_only(text):
    with pytest.raises(ParameterError, match=f"cannot read {text!r} as a number"):
        masctl.with_overrides(masctl.default_params(4, 2), {"c1": text}, 4, 2)
    assert masctl.with_overrides(masctl.default_params(4, 2), {"H": "inf"}, 4, 2)["H"] == math.inf


@pytest.mark.parametrize(
    "edges,weights",
    [((("a", 0, 1.0),), (1.0, 0.0)), (((1, 0, "x"),), (1.0, 0.0)), ((), ("l",)), (5, (1.0,))],
)
def test_a_mode_of_wrong_types_is_a_topology_error(edges, weights):
    with pytest.raises(TopologyError, match="allowed: a start time, edges"):
        TopologyMode(0.0, edges, weights)


# --- ranges and shapes -------------------------------------------------------------------------


def test_a_reversed_range_and_a_bare_initial_agents_are_refused(tmp_path):
    fault = {"sensor": [{"agents": "3-1", "onset": 0.5}]}
    message = refused(write_doc(tmp_path, {**SMALL, "faults": fault}))
    assert "agents: '3-1': a reversed range; allowed: first <= last" in message
    for agents in ("1-²", "١-3", "2-"):
        fault = {"sensor": [{"agents": agents, "onset": 0.5}]}
        assert 'allowed: "all", "first-last"' in refused(
            write_doc(tmp_path, {**SMALL, "faults": fault})
        )
    doc = {**SMALL, "initial": {"default": [0.1, 0.2], "agents": 5}}
    assert "[initial] agents: 5; allowed: a list of rows" in refused(write_doc(tmp_path, doc))


# --- text files --------------------------------------------------------------------------------

CSV = "from,to,weight\n1,2,1.0\n2,3,-1\n"


def csv_scenario(tmp_path: Path, data: bytes) -> Path:
    (tmp_path / "e.csv").write_bytes(data)
    return write_doc(tmp_path, with_mode(edges_csv="e.csv"))


@pytest.mark.parametrize(
    "data",
    [
        CSV.encode(),
        b"\xef\xbb\xbf" + CSV.encode(),
        CSV.replace("\n", "\r\n").encode(),
        b"\xef\xbb\xbf" + CSV.replace("\n", "\r\n").encode(),
        b"from , to , weight\n 1 , 2 , 1.0 \n\n2,3,-1e0\n",
    ],
)
def test_utf8_csv_with_a_bom_or_crlf_reads_the_same_edges(tmp_path, data):
    plain = load_scenario(write_doc(tmp_path, SMALL, "plain.toml"))
    assert load_scenario(csv_scenario(tmp_path, data)).topology == plain.topology


@pytest.mark.parametrize(
    "data,fragment",
    [
        (CSV.encode("utf-16"), "e.csv: UTF-16 text; save the CSV file as UTF-8"),
        (CSV.encode("utf-16-be"), "a NUL byte at offset 0, not text (UTF-16?)"),
        ((CSV + "# é\n").encode("latin-1"), "not UTF-8 text (invalid byte at offset 32)"),
        (CSV.replace("1.0", "1_0").encode(), "line 2: weight = '1_0'; allowed: a number"),
        (CSV.replace("1,2", "١,2").encode(), "line 2: from = '١'; allowed: an agent number"),
        (CSV.replace("1.0", "abc").encode(), "line 2: weight = 'abc'; allowed: a number"),
        (CSV.replace("1.0", "nan").encode(), "line 2: weight = 'nan'"),
        (CSV.replace("1,2,1.0", "1,2").encode(), "line 2: 2 cells; allowed: from,to,weight"),
        (b"1,2,1.0\n", "line 1: '1,2,1.0'; the first line must be the header from,to,weight"),
        (b"", "line 1: ''; the first line must be the header"),
    ],
)
def test_a_csv_that_is_not_plain_utf8_numbers_is_refused_by_line(tmp_path, data, fragment):
    assert fragment in refused(csv_scenario(tmp_path, data))


def test_toml_files_with_a_bom_read_and_utf16_ones_are_refused(tmp_path):
    text = toml_text(SMALL)
    (tmp_path / "bom.toml").write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    assert load_scenario(tmp_path / "bom.toml") == load_scenario(write_doc(tmp_path, SMALL))
    (tmp_path / "u16.toml").write_bytes(text.encode("utf-16"))
    assert "u16.toml: UTF-16 text; save the scenario file as UTF-8" in refused(
        tmp_path / "u16.toml"
    )
    sweep = tmp_path / "sweep.toml"
    sweep.write_bytes(b"\xef\xbb\xbf[grid]\nc1 = [1, 2]\n")
    assert read_toml(sweep)[1] == {"grid": {"c1": [1, 2]}}


# --- bounded reads -----------------------------------------------------------------------------


def test_devices_folders_and_large_files_are_refused_before_reading(tmp_path, monkeypatch):
    os.mkfifo(tmp_path / "pipe.csv")  # opening it for reading would wait for a writer
    for target, fragment in (
        ("/dev/zero", "not a regular file"),
        ("pipe.csv", "pipe.csv: not a regular file"),
        (str(tmp_path), "a folder"),
    ):
        start = time.monotonic()
        message = refused(write_doc(tmp_path, with_mode(edges_csv=target)))
        assert fragment in message and time.monotonic() - start < 5
    with pytest.raises(ConfigError, match="not a regular file"):
        read_toml("/dev/zero")
    path = csv_scenario(tmp_path, (CSV + "\n" * 300).encode())
    load_scenario(path)  # under the limit it reads
    monkeypatch.setattr(config, "MAX_TEXT_BYTES", 200)
    assert "e.csv: 330 bytes; allowed: a CSV file of at most 200 bytes" in refused(path)
    assert "allowed: a scenario file of at most 200 bytes" in refused(
        write_doc(tmp_path, {**SMALL, "name": "x" * 200})
    )


def test_huge_sizes_are_refused_within_seconds(tmp_path):
    start = time.monotonic()
    doc = {**SMALL, "agents": 10_000_000, "modes": [{"generate": "chain"}]}
    assert "agents: 10000000; allowed: an integer <= 100000" in refused(write_doc(tmp_path, doc))
    assert "states: 1000" in refused(write_doc(tmp_path, {**SMALL, "states": 1000}))
    with pytest.raises(
        TopologyError, match=r"agents = 10000000: allowed: an integer 1 \.\. 100,000"
    ):
        networks.chain(10_000_000)
    with pytest.raises(TopologyError, match=r"extra_edges = 10000000000: allowed: .* 1,000,000"):
        networks.digraph(100_000, 0, 10**10)
    assert time.monotonic() - start < 5


def test_a_message_naming_many_agents_names_five_and_counts_the_rest(tmp_path):
    doc = {**SMALL, "agents": 2000, "modes": [{"leader_edges": [[1, 1.0]], "edges": []}]}
    message = refused(write_doc(tmp_path, doc))
    assert "agents 2, 3, 4, 5, 6 and 1,994 more cannot be reached" in message
    camps = with_mode(generate="chain", camps=[[1], [2]])
    del camps["modes"][0]["leader_edges"]
    assert "camps: agents 3 are in no camp" in refused(write_doc(tmp_path, camps))
    hostile = {**SMALL, "integrator": "x" * 10_000}
    assert "10,002 characters" in refused(write_doc(tmp_path, hostile))


# --- messages that point at the right thing ----------------------------------------------------


def test_a_bad_horizon_and_modes_out_of_order_are_named_as_such(tmp_path):
    message = refused(write_doc(tmp_path, {**SMALL, "horizon": -1.0}))
    assert message.endswith("horizon = -1.0: allowed values are finite numbers > 0")
    first = {"start": 0.5, "leader_edges": [[1, 1.0]], "edges": []}
    second = {"start": 0.0, "leader_edges": [[1, 1.0], [2, 1.0], [3, 1.0]], "edges": []}
    doc = {**SMALL, "modes": [first, second]}
    assert "modes[2].start: 0: the modes must be listed in order of start; modes[1] starts at " in (
        refused(write_doc(tmp_path, doc))
    )
    doc = {**SMALL, "modes": [{**second, "start": 0.5}]}
    assert "modes[1].start: 0.5: the first mode must start at 0 or before" in refused(
        write_doc(tmp_path, doc)
    )


def test_every_key_an_unknown_key_message_allows_is_accepted(tmp_path):
    with pytest.raises(ScenarioError) as info:
        scenario_from_table({"horizn": 1.0}, "s.toml", tmp_path)
    allowed = str(info.value).split("allowed: ")[1].split(", ")
    assert set(allowed) == {"preset", "file", "noise", *OVERRIDES}
    valid = {"horizon": 1.0, "dt": 1e-3, "integrator": "euler", "noise_amplitude": 0.0}
    valid |= {"rbf_centers": [-1.0, 1.0], "rbf_width": 1.0, "theta0": 0.0, "phi_hat0": 0.0}
    valid |= {"r_hat0": 0.0, "divergence_bound": 10.0, "noise_block": 10, "plant": "paper"}
    valid |= {"noise": False, "preset": "paper"}
    assert PRESET_KEYS == set(valid) == set(allowed) - {"file"}
    for key, value in valid.items():
        scenario_from_table({key: value}, "s.toml", tmp_path)
    net = write_doc(tmp_path, SMALL, "net.toml")
    got = scenario_from_table({"file": net.name, "rbf_centers": [0.0, 1.0]}, "s.toml", tmp_path)
    assert got.rbf_centers == (0.0, 1.0)
    for key in ("leader", "disturbance"):
        with pytest.raises(ScenarioError, match=rf"\[scenario\] {key}: set it in a scenario"):
            scenario_from_table({key: 1}, "s.toml", tmp_path)


# --- the Python API: masctl's own errors -------------------------------------------------------


@pytest.mark.parametrize(
    "call,error,fragment",
    [
        (lambda s: masctl.simulate_batch(s, [("c1", [1.0])]), ParameterError, "batched: list"),
        (lambda s: masctl.simulate_batch("paper", {}), ScenarioError, "scenario: str 'paper'"),
        (lambda s: masctl.simulate(s, every=1.5), ParameterError, "every = 1.5"),
        (lambda s: masctl.simulate_batch(s, every=True), ParameterError, "every = True"),
        (lambda s: masctl.simulate(s, params=[1]), ParameterError, "params: list"),
        (lambda s: masctl.simulate(s, overrides=[1]), ParameterError, "overrides: list"),
        (lambda s: masctl.simulate(s, seed="a"), ParameterError, "seed = 'a'"),
        (lambda s: masctl.simulate_batch(s, {5: [1.0]}), ParameterError, "parameter name 5"),
        (lambda s: masctl.simulate_batch(s, record="y"), ParameterError, "record: 'y'"),
        (lambda s: masctl.simulate_batch(s, devices=0.5), ParameterError, "devices = 0.5"),
        (lambda s: masctl.simulate_batch(s, x64="no"), ParameterError, "x64 = 'no'"),
        (lambda s: masctl.run(s, [], None), ParameterError, "params: list"),
        (
            lambda s: masctl.simulate(
                masctl.Scenario(s.topology, s.initial_state, s.faults, theta0=math.nan)
            ),
            ScenarioError,
            "theta0: nan",
        ),
    ],
)
def test_the_api_raises_masctls_errors_for_wrong_types(call, error, fragment):
    with pytest.raises(error) as info:
        call(paper_scenario(horizon=0.01))
    assert fragment in str(info.value)


# --- property: generated files end in a valid scenario or one masctl error ----------------------

HOSTILE_NUMBERS = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, 1e39, -1e30, 0, -1])
NUMBERS = st.one_of(st.floats(-10, 10, allow_nan=False), HOSTILE_NUMBERS)
VALUES = st.one_of(NUMBERS, st.integers(-5, 5), st.booleans(), st.text(max_size=4), st.just([]))
CELLS = st.one_of(
    st.sampled_from(["1", "2", "3", "4", "0", "-1", "1.5", "1_0", "١", "abc", "nan", "", " 2 "]),
    st.text(max_size=3),
)


BENIGN = st.floats(-1, 1, allow_nan=False)
WEIGHTS = st.floats(0.1, 3).map(lambda w: round(w, 3)) | st.floats(-3, -0.1).map(
    lambda w: round(w, 3)
)
#: Hostile values per place in a document (a path of keys and indices, and what to put there).
HOSTILE = {
    ("agents",): st.sampled_from([0, -1, 10_000_000, "3", 2.5, True]),
    ("horizon",): st.sampled_from([-1.0, 0.0, math.nan, math.inf, 0.0015, "1"]),
    ("initial", "default", 0): VALUES,
    ("modes", 0, "start"): st.sampled_from([0.5, -1.0, math.nan, math.inf, "0"]),
    ("modes", 0, "leader_edges", 0, 1): VALUES,
    ("modes", 0, "edges", 0, 2): VALUES,
    ("modes", 0, "edges", 1, 0): VALUES,
    ("theta0",): VALUES,
    ("r_hat0",): VALUES,
    ("rbf_width",): VALUES,
    ("faults", "sensor", 0, "agents"): st.sampled_from(["3-1", "1-9", "x", 5, [2, 2], "١-3"]),
    ("faults", "sensor", 0, "onset"): VALUES,
}


@st.composite
def documents(draw):
    """A valid scenario document of 3 agents, and up to two of its values made hostile."""
    doc = {
        "agents": 3,
        "horizon": 1.0,
        "theta0": draw(BENIGN),
        "r_hat0": draw(BENIGN),
        "rbf_width": draw(st.floats(0.5, 3)),
        "initial": {"default": [draw(BENIGN), draw(BENIGN)]},
        "faults": {"sensor": [{"agents": "1-3", "onset": draw(st.floats(0, 2))}]},
        "modes": [
            {
                "start": 0.0,
                "leader_edges": [[1, draw(WEIGHTS)]],
                "edges": [[1, 2, draw(WEIGHTS)], [2, 3, draw(WEIGHTS)]],
            }
        ],
    }
    for path in draw(st.sets(st.sampled_from(sorted(HOSTILE, key=str)), max_size=2)):
        place = doc
        for key in path[:-1]:
            place = place[key]
        place[path[-1]] = draw(HOSTILE[path])
    return doc


@st.composite
def csv_files(draw):
    """A CSV edge list of 3 agents in a random encoding, BOM and line end, some cells hostile."""
    rows = [["from", "to", "weight"], ["1", "2", "1.0"], ["2", "3", "-1"]]
    for _ in range(draw(st.integers(0, 3))):
        rows[draw(st.integers(0, 2))][draw(st.integers(0, 2))] = draw(CELLS)
    end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    text = end.join(",".join(r) for r in rows) + end
    encoding = draw(st.sampled_from(["utf-8", "utf-8", "utf-8-sig", "utf-16", "latin-1"]))
    return text.encode(encoding, errors="replace")


def _check_outcome(path: Path) -> None:
    try:
        scenario = load_scenario(path)
    except ConfigError as err:
        message = str(err)
        assert "\n" not in message and len(message) < 400, message
        return
    params = scenario.default_params()
    assert all(math.isfinite(float(v)) for value in params.values() for v in value.ravel())
    assert scenario.validated() is scenario


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(doc=documents())
def test_property_generated_scenario_files_end_valid_or_in_one_line(tmp_path, doc):
    _check_outcome(write_doc(tmp_path, doc))


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=csv_files())
def test_property_generated_csv_edge_lists_end_valid_or_in_one_line(tmp_path, data):
    _check_outcome(csv_scenario(tmp_path, data))


# --- the command line, as a user runs it -------------------------------------------------------


def test_masctl_scenario_refuses_hostile_files_with_one_line_and_exit_2(tmp_path):
    bad = write_doc(tmp_path, {**SMALL, "theta0": math.nan}, "nan.toml")
    zero = write_doc(tmp_path, with_mode(edges_csv="/dev/zero"), "zero.toml")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for path, fragment in ((bad, "theta0: nan"), (zero, "/dev/zero: not a regular file")):
        done = subprocess.run(
            [sys.executable, "-m", "masctl.cli", "scenario", str(path)],
            capture_output=True, text=True, timeout=60, env=env,
        )  # fmt: skip
        assert done.returncode == 2 and fragment in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


@pytest.mark.parametrize(
    "call,error,fragment",
    [
        (lambda: masctl.default_params("4", 2), ParameterError, "n_agents = '4'"),
        (lambda: masctl.parameter_names(-1), ParameterError, "n_states = -1"),
        (lambda: masctl.paper_scenario(foo=1), ScenarioError, "'foo': not a field of Scenario"),
        (lambda: masctl.preset("paper", foo=1), ScenarioError, "'foo': not a field"),
        (lambda: masctl.switching_tables(5), TopologyError, "modes: 5; allowed: a sequence"),
        (lambda: masctl.switching_tables([5]), TopologyError, "modes: [5]; allowed"),
        (lambda: masctl.random_signed_topology(4, "a"), TopologyError, "seed = 'a'"),
        (lambda: masctl.random_signed_topology(4, -1), TopologyError, "seed = -1"),
        (lambda: masctl.Faults.none("3"), ScenarioError, "n_agents = '3'"),
    ],
)
def test_the_public_functions_raise_masctls_errors_for_wrong_types(call, error, fragment):
    with pytest.raises(error) as info:
        call()
    assert fragment in str(info.value)
