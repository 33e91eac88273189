"""``masctl simulate`` from the command line: JSON output, the table, clear errors."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from strict_json import loads as strict_loads
from test_docs_commands import ROOT, RUNNABLE, RUNNABLE_IDS

from masctl.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_is_one_object_with_the_documented_keys(capsys):
    code, out, _ = run_cli(
        capsys,
        "simulate",
        "--horizon",
        "0.05",
        "--json",
        "--trigger",
        "FT",
        "--set",
        "c1=12",
        "--seed",
        "3",
    )
    assert code == 0
    data = strict_loads(out)  # exactly one strict JSON document on stdout
    assert set(data) >= {"agents", "diverged", "parameters", "scenario"}
    assert [a["agent"] for a in data["agents"]] == [1, 2, 3, 4]
    for row in data["agents"]:
        assert set(row) == {
            "agent",
            "mae",
            "mae_true",
            "triggers",
            "min_inter_event",
            "mean_inter_event",
        }
        assert row["mae"] > 0 and row["triggers"] >= 1
    assert data["parameters"]["H"] == 0.0 and data["parameters"]["c1"] == 12.0
    assert data["diverged"] is False and data["scenario"]["steps"] == 50
    assert data["trigger"] == "FT" and data["parameters"]["mechanism"] == 0.0


def test_table_has_one_row_per_agent(capsys):
    code, out, _ = run_cli(capsys, "simulate", "--horizon", "0.05", "--no-noise", "--no-observer")
    assert code == 0
    rows = [line for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert len(rows) == 4 and "mae_true" in out


@pytest.mark.parametrize(
    "setting,fragment",
    [
        ("cc1=3", "unknown parameter 'cc1'. Did you mean 'c1'?"),
        ("Delta0=2", "parameter 'Delta0' = 2.0: allowed values are a number in the open interval"),
        ("c1", "expected NAME=VALUE"),
        ("Gamma_bar=1,2", "one value per agent (4 values)"),
    ],
)
def test_bad_set_exits_nonzero_naming_the_parameter(capsys, setting, fragment):
    code, out, err = run_cli(capsys, "simulate", "--horizon", "0.05", "--set", setting)
    assert code == 2 and out == ""
    assert fragment in err


def test_bad_scenario_value_is_refused(capsys):
    code, _, err = run_cli(capsys, "simulate", "--horizon", "-1")
    assert code == 2 and "horizon = -1.0" in err


def test_cache_directory_follows_the_environment(tmp_path):
    from masctl.base.compilation_cache import cache_dir

    assert cache_dir({"MASCTL_CACHE_DIR": "off", "JAX_COMPILATION_CACHE_DIR": "/j"}) is None
    assert cache_dir({"MASCTL_CACHE_DIR": str(tmp_path)}) == tmp_path
    assert cache_dir({"JAX_COMPILATION_CACHE_DIR": "/j", "XDG_CACHE_HOME": "/x"}) == Path("/j")
    assert cache_dir({"XDG_CACHE_HOME": "/x"}) == Path("/x/masctl/xla")
    assert cache_dir({}) == Path("~/.cache/masctl/xla").expanduser()


#: Runs ``masctl.cli.main(argv)`` and prints JAX's persistent-cache events as JSON on stderr.
COUNT_CACHE_EVENTS = """
import json, sys
import jax.monitoring
counts = {}
jax.monitoring.register_event_listener(lambda e, **_: counts.__setitem__(e, counts.get(e, 0) + 1))
from masctl.cli import main
code = main(sys.argv[1:])
print(json.dumps(counts), file=sys.stderr)
sys.exit(code)
"""


def test_compiled_programs_are_written_once_and_read_back(tmp_path):
    """Two `masctl simulate` processes on one cache: the first writes every program it compiles
    (cache misses), the second reads every one back (cache hits, no miss: nothing recompiled)
    and prints the same numbers."""
    cache = tmp_path / "cache"
    env = dict(
        os.environ, MASCTL_CACHE_DIR=str(cache), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0"
    )
    argv = ["simulate", "--horizon", "0.02", "--integrator", "euler", "--json"]
    cmd = [sys.executable, "-c", COUNT_CACHE_EVENTS, *argv]
    runs = [subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)]
    written = sorted(path.name for path in cache.iterdir())
    assert any(name.startswith("jit__compiled") for name in written), written
    runs.append(subprocess.run(cmd, env=env, capture_output=True, text=True, check=True))
    first, second = (strict_loads(r.stderr.strip().splitlines()[-1]) for r in runs)
    hits, misses = "/jax/compilation_cache/cache_hits", "/jax/compilation_cache/cache_misses"
    assert first.get(hits, 0) == 0 and first[misses] >= 1, first
    assert second[hits] == first[misses] and second.get(misses, 0) == 0, second
    assert sorted(path.name for path in cache.iterdir()) == written
    assert strict_loads(runs[1].stdout) == strict_loads(runs[0].stdout)


def test_an_uncreatable_cache_directory_leaves_the_cache_off(tmp_path, capsys):
    import jax

    from masctl.base.compilation_cache import enable_compilation_cache

    blocker = tmp_path / "file"
    blocker.write_text("")
    before = jax.config.jax_compilation_cache_dir
    assert enable_compilation_cache(blocker / "cache") is None
    assert jax.config.jax_compilation_cache_dir == before
    assert "compilation cache off: cannot create" in capsys.readouterr().err


@pytest.mark.parametrize("page,argv", RUNNABLE, ids=RUNNABLE_IDS)
def test_documented_commands_run(page, argv, tmp_path, monkeypatch, capsys):
    """The cheap commands of README.md and docs/ (tests/test_docs_commands.py) run as written,
    at this file's short horizon."""
    monkeypatch.chdir(tmp_path)  # anything they write lands in a temporary folder
    argv = [str(ROOT / a) if (ROOT / a).is_file() else a for a in argv]
    code, out, _ = run_cli(capsys, *argv)
    assert code == 0, f"{page}: masctl {' '.join(argv)}"
    assert out.strip()
