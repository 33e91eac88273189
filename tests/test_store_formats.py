"""Run folders written by an earlier layout of the package stay readable: `tests/data/
run_before_layers` is a sweep's folder (with its front, from ``masctl pareto --by trigger``)
written before the modules moved into layered folders. Today's code reads it to the same table
and the same front, byte for byte."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

import masctl
from masctl.experiments.fronts import run_pareto

FOLDER = Path(__file__).resolve().parent / "data" / "run_before_layers"


@pytest.fixture
def folder(tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(FOLDER, copy)
    return copy


def test_pareto_writes_the_same_front_from_a_folder_of_the_earlier_layout(folder):
    before = (folder / "front.csv").read_bytes()
    (folder / "front.csv").unlink()
    run_pareto(folder, by="trigger", plot=False)
    assert (folder / "front.csv").read_bytes() == before


def test_load_results_reads_the_earlier_layouts_table_cell_for_cell(folder):
    pytest.importorskip("pandas")
    frame = masctl.load_results(folder)
    with open(folder / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(frame) == len(rows) == 8
    for column in ("run", "seed", "trigger_period", "mae_1", "triggers_4"):
        expected = [row[column] for row in rows]
        got = frame[column].tolist()
        for g, e in zip(got, expected, strict=True):
            if e == "":
                assert g is None or np.isnan(g)
            else:
                assert float(g) == float(e)
    assert frame["trigger"].tolist() == [row["trigger"] for row in rows]
