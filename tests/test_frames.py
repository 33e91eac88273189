"""Results as pandas DataFrames (`masctl.files.frames`): the docs' notebook snippet against
results.csv, the tidy form, tune folders, old column names, the frames and reprs of results."""

from __future__ import annotations

import csv
import itertools
import re
from pathlib import Path

import numpy as np
import pytest

import masctl
from masctl.model.metrics import METRIC_NAMES

pd = pytest.importorskip("pandas")

ROOT = Path(__file__).resolve().parents[1]
M = 4


def write_results(folder: Path, old_names: bool = False) -> Path:
    """A thresholds-like results.csv by hand: 3 H values x 2 Delta0, 2 seeds, one diverged."""
    rng = np.random.default_rng(5)
    head = ["run", "point", "seed", "H", "Delta0"]
    head += [f"{m}_{i}" for m in METRIC_NAMES for i in range(1, M + 1)] + ["diverged"]
    rows = []
    for run, (point, seed) in enumerate(itertools.product(range(6), range(2))):
        H, Delta0 = (0.0, 0.6, float("inf"))[point // 2], (0.1, 0.5)[point % 2]
        diverged = run == 7
        cells = [str(run), str(point), str(seed), repr(H), repr(Delta0)]
        for m in METRIC_NAMES:
            values = rng.integers(100, 999, M) if m == "triggers" else rng.random(M)
            cells += ["nan" if diverged else f"{v:.9g}" for v in values]
        rows.append(cells + ["1" if diverged else "0"])
    if old_names:
        head = [c.replace("triggers", "updates") for c in head]
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "results.csv", "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows([head, *rows])
    return folder


def snippet() -> str:
    text = (ROOT / "docs" / "sweeps.md").read_text()
    section = text[text.index("### Results in pandas") :]
    return re.search(r"```python\n(.*?)```", section, re.S)[1]


def test_the_docs_snippet_runs_and_its_frames_match_results_csv(tmp_path):
    folder = write_results(tmp_path / "runs" / "thresholds")
    namespace: dict = {}
    code = snippet().replace('"runs/thresholds', f'"{tmp_path}/runs/thresholds')
    exec(compile(code, "docs/sweeps.md", "exec"), namespace)
    assert (folder / "by_H.png").stat().st_size > 0
    with open(folder / "results.csv", newline="") as f:
        head, *rows = list(csv.reader(f))
    runs, tidy = namespace["runs"], namespace["tidy"]
    assert list(runs.columns) == head and len(runs) == len(rows)  # wide: the file as it is
    for j, name in enumerate(head):
        np.testing.assert_array_equal(runs[name].to_numpy(float), [float(r[j]) for r in rows])
    assert len(tidy) == M * len(rows)  # tidy: run-major, agents 1..M
    assert list(tidy.columns) == [*head[:5], "agent", *METRIC_NAMES, "diverged"]
    for r, i in [(0, 1), (3, 4), (11, 2)]:
        row = tidy.iloc[r * M + i - 1]
        assert row.run == r and row.agent == i
        for m in METRIC_NAMES:
            want = float(rows[r][head.index(f"{m}_{i}")])
            assert row[m] == want or (np.isnan(row[m]) and np.isnan(want))
    by_H = namespace["by_H"]  # the mean over the runs that did not diverge, by hand
    good = [r for r in rows if r[-1] == "0" and float(r[3]) == 0.6]
    want = np.mean([float(r[head.index("mae_2")]) for r in good])
    got = by_H[(by_H.H == 0.6) & (by_H.agent == 2)].mae.item()
    assert got == pytest.approx(want, rel=1e-12)


def test_old_update_columns_read_as_triggers(tmp_path):
    old = masctl.load_results(write_results(tmp_path / "old", old_names=True))
    new = masctl.load_results(write_results(tmp_path / "new"))
    assert list(old.columns) == list(new.columns) and "triggers_1" in old.columns
    pd.testing.assert_frame_equal(old, new)


def test_tune_folder(tmp_path):
    (tmp_path / "history.csv").write_text(
        "step,lambda,J,mae,triggers,grad_norm,c1\n0,0.1,0.5,0.03,400.5,0.1,15\n"
        "1,0.1,0.4,0.02,390.25,0.1,16\n"
    )
    (tmp_path / "tuned.json").write_text('{"agents": [1, 2]}')
    wide = masctl.load_results(tmp_path)
    assert list(wide.c1) == [15, 16] and list(wide.triggers) == [400.5, 390.25]
    long = masctl.load_results(tmp_path, long=True)
    assert list(long.agent) == ["1,2", "1,2"] and list(long.mae) == [0.03, 0.02]


def test_missing_results_and_missing_pandas(tmp_path, monkeypatch):
    with pytest.raises(masctl.MasctlError, match="no results.csv"):
        masctl.load_results(tmp_path)
    import builtins

    real = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas":
            raise ImportError("No module named 'pandas'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match=r'pip install "masctl\[frames\]"'):
        masctl.load_results(write_results(tmp_path / "r"))


def test_result_frames_and_short_reprs():
    """Host side: results built by hand (no simulation)."""
    from masctl.engine.runner import BatchResult, RunResult

    metrics = {m: np.arange(6, dtype=float).reshape(3, 2) + k for k, m in enumerate(METRIC_NAMES)}
    metrics["diverged"] = np.array([False, True, False])
    batch = BatchResult(metrics)
    frame = batch.to_dataframe()
    assert list(frame.run) == [0, 0, 1, 1, 2, 2] and list(frame.agent) == [1, 2] * 3
    assert list(frame.mae) == list(range(6)) and list(frame.diverged) == [0, 0, 1, 1, 0, 0]
    assert repr(batch) == "BatchResult(3 runs x 2 agents, 1 diverged)"
    scenario = masctl.paper_scenario(horizon=0.003)
    time = np.array([0.0, 0.001, 0.002])
    y = np.arange(12, dtype=float).reshape(3, 4)
    z = np.arange(24, dtype=float).reshape(3, 2, 4)
    one = {m: np.arange(4, dtype=float) for m in METRIC_NAMES}
    run = RunResult(scenario, {}, one, False, 7, {"y": y, "z": z}, time)
    traj = run.to_dataframe()
    assert traj.index.name == "t" and list(traj.index) == list(time)
    assert list(traj["y_3"]) == list(y[:, 2]) and list(traj["z_2_1"]) == list(z[:, 1, 0])
    text = repr(run)
    assert text.startswith("RunResult(paper, 4 agents, T = 0.003 s, seed 7") and len(text) < 200
    assert "recorded: y, z" in text
    with pytest.raises(ValueError, match="recorded no signals"):
        RunResult(scenario, {}, one, False, 0).to_dataframe()
