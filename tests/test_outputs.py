"""No file the user owns is replaced (masctl.files.outputs): ``scenario --plot`` and ``pareto``'s
front table and figure, with and without ``--out``, replace only what masctl wrote there, and
anything else only with ``--force``; a folder or a non-figure extension is refused."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_frames import write_results

from masctl.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "scenarios" / "paper.toml")


def _run(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().err


def test_scenario_plot_replaces_only_its_own_figure(tmp_path, capsys):
    notes = tmp_path / "notes.png"
    notes.write_text("my notes")
    code, err = _run(capsys, "scenario", PAPER, "--plot", notes)
    assert code == 2 and err == (
        f"masctl scenario: error: --plot {notes}: exists and is not a topology figure of "
        f"masctl; refusing to overwrite it: choose another file, or pass --force\n"
    )
    assert notes.read_text() == "my notes"
    assert _run(capsys, "scenario", PAPER, "--plot", notes, "--force")[0] == 0
    assert notes.read_bytes().startswith(b"\x89PNG")
    assert _run(capsys, "scenario", PAPER, "--plot", notes)[0] == 0  # its own: replaced


@pytest.mark.parametrize("name", ["notes.txt", "folder"])
def test_scenario_plot_refuses_a_text_file_or_a_folder(tmp_path, capsys, name):
    target = tmp_path / name
    target.mkdir() if name == "folder" else target.write_text("keep")
    code, err = _run(capsys, "scenario", PAPER, "--plot", target, "--force")
    assert code == 2 and err.count("\n") == 1 and f"--plot {target}" in err
    assert target.is_dir() or target.read_text() == "keep"


@pytest.mark.parametrize("name", ["front.csv", "front.png"])
def test_pareto_without_out_replaces_only_its_own_files(tmp_path, capsys, name):
    folder = write_results(tmp_path / "sweep")
    assert _run(capsys, "pareto", folder)[0] == 0
    assert _run(capsys, "pareto", folder)[0] == 0  # its own files: replaced
    mine = folder / name
    mine.write_text("mine")
    code, err = _run(capsys, "pareto", folder)
    assert code == 2 and err == (
        f"masctl pareto: error: DIR {mine}: exists and is not a front "
        f"{'table' if name.endswith('csv') else 'figure'} of masctl pareto; refusing to "
        f"overwrite it: choose another file, or pass --force\n"
    )
    assert mine.read_text() == "mine"
    assert _run(capsys, "pareto", folder, "--force")[0] == 0
    assert mine.read_bytes() != b"mine"


def test_pareto_out_claims_the_table_beside_the_figure(tmp_path, capsys):
    folder = write_results(tmp_path / "sweep")
    table = tmp_path / "fig.csv"
    table.write_text("my table")
    code, err = _run(capsys, "pareto", folder, "--out", tmp_path / "fig.png")
    assert code == 2 and f"--out {table}: exists and is not a front table" in err
    assert table.read_text() == "my table" and not (tmp_path / "fig.png").exists()
