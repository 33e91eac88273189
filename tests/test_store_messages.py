"""The store's messages point at the right thing, and every name masctl writes round-trips:
a refusal that advises only what masctl reads, an XLA_FLAGS difference shown where it
differs, a disk estimate that counts a part file per chunk, a closed stdout pipe that ends
quietly, and Unicode names through sweep.toml (property-based). All host-side."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
from test_sweep import TINY

from masctl.experiments.sweep import check_sweep, load_sweep
from masctl.experiments.sweep.spec import parse_sweep
from masctl.files.store import identity
from masctl.model.scenario_file import toml_text

ROOT = Path(__file__).resolve().parents[1]


def test_a_plug_in_difference_advises_the_flag_masctl_reads():
    shown = identity.describe([("environment.plugins", [], [{"name": "x"}])])
    assert "--plugin FILE.py" in shown and "MASCTL_PLUGINS" not in shown


def test_a_long_xla_flags_difference_is_shown_where_it_differs():
    then = " ".join(f"--xla_flag_{i}=true" for i in range(8))
    now = then.replace("flag_7=true", "flag_7=false")
    shown = identity.describe([("environment.xla_flags", then, now)])
    assert "flag_7=true" in shown and "flag_7=false" in shown


def test_the_disk_estimate_counts_one_part_file_per_chunk():
    spec = parse_sweep(TINY)
    one, all_ = (check_sweep(spec, chunk_size=c)["disk"] for c in (1, 64))
    assert one >= spec.n_runs * 4096 > all_


def test_a_closed_stdout_pipe_ends_quietly():
    """``masctl ... | head -1``: the reader has gone before the output is written."""
    read, write = os.pipe()
    os.close(read)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    code = "import sys; from masctl.cli import main; sys.exit(main())"
    argv = [sys.executable, "-c", code, "scenario", str(ROOT / "scenarios" / "paper.toml")]
    done = subprocess.run(argv, stdout=write, stderr=subprocess.PIPE, env=env, timeout=60)
    os.close(write)
    assert (done.returncode, done.stderr) == (141, b"")


#: Names as a user may write them: any Unicode text but surrogates (not Unicode scalar values).
NAMES = st.text(st.characters(exclude_categories=("Cs",)), min_size=1, max_size=12)


@settings(max_examples=60, deadline=None)
@given(name=NAMES, key=NAMES)
def test_any_unicode_name_round_trips_through_the_toml_masctl_writes(name, key):
    doc = {"scenario": {"name": name, "tags": [name, "réseau-🚀"]}, key: {"v": name}}
    assert tomllib.loads(toml_text(doc)) == doc


@settings(max_examples=8, deadline=None)
@given(name=NAMES)
def test_a_sweep_of_a_unicode_scenario_reads_back_from_its_own_sweep_toml(name, tmp_path_factory):
    """The text a sweep records as DIR/sweep.toml resolves to the same sweep."""
    folder = tmp_path_factory.mktemp("unicode")
    scenario = (ROOT / "scenarios" / "paper.toml").read_text()
    scenario = scenario.replace('name = "paper"', f"name = {toml_text({'v': name})[4:-1]}")
    (folder / "network.toml").write_text(scenario, encoding="utf-8")
    sweep = folder / "sweep.toml"
    sweep.write_text(TINY.replace("[scenario]", '[scenario]\nfile = "network.toml"'))
    spec = load_sweep(sweep)
    assert spec.scenario.name == name
    recorded = folder / "recorded.toml"
    recorded.write_text(spec.text, encoding="utf-8")
    again = load_sweep(recorded)
    skip = ("source", "text")
    assert identity.canonical(again, skip) == identity.canonical(spec, skip)
