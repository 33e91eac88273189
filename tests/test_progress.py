"""The progress bar (host side, a fake clock) and the start-up of the command line."""

import io
import subprocess
import sys

import pytest

from masctl.base import progress
from masctl.base.progress import Progress


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    fake = Clock()
    monkeypatch.setattr(progress.time, "perf_counter", fake)
    return fake


def test_rate_leaves_out_the_first_call(clock):
    """18 runs in 6 calls of 3: the first call takes 5 s (compile), each later one 0.1 s; the
    rate is 15 runs / 0.5 s = 30 runs/s, not 18 / 5.5 s."""
    stream = io.StringIO()
    with Progress(18, "runs", stream=stream, tty=False) as bar:
        clock.now += 5.0
        bar.update(3)
        for _ in range(5):
            clock.now += 0.1
            bar.update(3)
        assert bar.rate == pytest.approx(30.0)
        assert bar.first_call == pytest.approx(5.0)
    last = stream.getvalue().splitlines()[-1]
    assert "18/18 runs" in last and "30.0 runs/s" in last and "first call 5.0 s" in last


def test_log_lines_no_carriage_return_last_line_once(clock):
    stream = io.StringIO()
    with Progress(4, "runs", stream=stream, tty=False) as bar:
        for _ in range(4):
            clock.now += 1.0
            bar.update(1)
        clock.now += progress.LOG_INTERVAL + 1  # the exit draws the same (finished) line
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert lines[0].startswith("[") and "1/4" in lines[0]  # the first update, at once
    assert len(lines) == 2 and "4/4 runs, done in 4.0 s" in lines[1]


def test_terminal_redraws_in_place_and_ends_the_line_once(clock):
    stream = io.StringIO()
    with Progress(2, "runs", stream=stream, tty=True) as bar:
        clock.now += 1.0
        bar.update(1)
        clock.now += 1.0
        bar.update(1)
    text = stream.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n")
    assert text.count("2/2 runs") == 1  # the last line drawn once


def test_disabled_bar_writes_nothing(clock):
    stream = io.StringIO()
    with Progress(2, stream=stream, enabled=False) as bar:
        bar.update(2)
    assert stream.getvalue() == ""


def main_without_jax(argv: list[str]) -> str:
    """Run ``masctl ARGV`` in a fresh interpreter, check that it succeeds without importing JAX,
    and return its output."""
    code = (
        "import sys\nfrom masctl.cli import main\ntry:\n    rc = main(sys.argv[1:])\n"
        "except SystemExit as exit:\n    rc = exit.code\n"
        "assert 'jax' not in sys.modules, 'jax imported'\nsys.exit(rc)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.mark.parametrize(
    "argv", [["--help"], ["simulate", "--help"], ["sweep", "--help"], ["pareto", "--help"]]
)
def test_help_imports_no_jax(argv):
    text = main_without_jax(argv)
    assert "usage: masctl" in text
    if argv[0] == "simulate":  # the trigger names, read from the mechanism registry
        assert "periodic" in text and "dynamic" in text


def test_a_plugin_registers_without_starting_jax(tmp_path):
    """Registering clears JAX's compiled programs only where JAX is imported: a plug-in whose
    module names ``jnp`` through `masctl.lazy` leaves ``simulate --help`` free of JAX."""
    plugin = tmp_path / "quiet_trigger.py"
    plugin.write_text(
        "from masctl.lazy import jnp\nfrom masctl.mechanisms import Mechanism\n\n"
        "class Never(Mechanism):\n    name = 'never'\n    label = 'never fires'\n\n"
        "    def fires(self, p, state, step):\n"
        "        return jnp.zeros_like(step.sigma, bool), state\n\n"
        "MECHANISMS = [Never()]\n"
    )
    assert "never" in main_without_jax(["--plugin", str(plugin), "simulate", "--help"])


def test_pareto_of_a_sweep_folder_imports_no_jax(tmp_path):
    """``masctl pareto DIR`` reads the sweep file (parameters, mechanisms, scenario) and the
    results, and draws the front, without JAX."""
    from masctl.files.results import results_header, write_csv
    from masctl.model.metrics import METRIC_NAMES

    (tmp_path / "sweep.toml").write_text("[scenario]\nhorizon = 0.1\n[grid]\nH = [0.0, 0.3, inf]\n")
    rows = []
    for p, (H, mae, triggers) in enumerate(
        [(0.0, 0.2, 30.0), (0.3, 0.3, 20.0), (float("inf"), 0.5, 10.0)]
    ):
        metrics = {"mae": mae, "triggers": triggers}
        cells = [repr(metrics.get(name, 0.0)) for name in METRIC_NAMES]
        rows.append([str(p), str(p), "0", repr(H), *cells, "0"])
    write_csv(tmp_path / "results.csv", results_header(["H"], 1), rows)
    text = main_without_jax(["pareto", str(tmp_path)])
    assert "3 of 3 points on the front" in text
    assert (tmp_path / "front.csv").exists() and (tmp_path / "front.png").exists()


def test_quiet_everywhere_and_no_progress_still_read():
    from masctl.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, command in sub.choices.items():
        assert any("--quiet" in a.option_strings for a in command._actions), name
    args = parser.parse_args(["reproduce", "--out", "x", "--no-progress"])
    assert args.quiet is True
    assert "--no-progress" not in sub.choices["reproduce"].format_help()


def test_the_cli_looks_up_the_plugin_entry_point_group():
    """`masctl.cli` checks for installed plug-ins by the group's name without importing the
    registries; it must be `masctl.plugins.ENTRY_POINT_GROUP`."""
    import inspect

    from masctl import cli, plugins

    assert f'group="{plugins.ENTRY_POINT_GROUP}"' in inspect.getsource(cli._entry_points)
