"""Non-dominated filter and hypervolume (masctl.analysis.pareto), aggregation over seeds and the
end-to-end sweep + pareto commands (masctl.analysis.fronts)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strict_json import loads as strict_loads

from masctl.analysis.fronts import Points, aggregate, paper_labels, reported_points
from masctl.analysis.pareto import (
    default_reference,
    hypervolume,
    hypervolume_improvement,
    pareto_front,
    pareto_ranks,
)
from masctl.analysis.plots import plot_front
from masctl.experiments.sweep import parse_sweep

coords = st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=0, max_size=40)
real_coords = st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), max_size=40)


def brute_front(points) -> set[int]:
    keep = set()
    for i, (xi, yi) in enumerate(points):
        dominated = any(
            xj <= xi and yj <= yi and (xj < xi or yj < yi)
            for j, (xj, yj) in enumerate(points)
            if j != i
        )
        if not dominated:
            keep.add(i)
    return keep


@settings(max_examples=100, deadline=None)
@given(coords)
def test_ranks_peel_brute_force_fronts(points):
    """Rank r is the brute-force front of the points left after removing ranks < r."""
    x = np.asarray([p[0] for p in points], dtype=float)
    y = np.asarray([p[1] for p in points], dtype=float)
    ranks = pareto_ranks(x, y)
    left, r = list(range(len(points))), 0
    while left:
        front = {left[i] for i in brute_front([points[j] for j in left])}
        assert {i for i in left if ranks[i] == r} == front
        left, r = [i for i in left if i not in front], r + 1
    assert len(ranks) == len(points) and (not len(ranks) or ranks.max() == r - 1)


@settings(max_examples=60, deadline=None)
@given(coords, coords)
def test_improvement_is_the_hypervolume_a_candidate_adds(points, candidates):
    x = np.asarray([p[0] for p in points], dtype=float)
    y = np.asarray([p[1] for p in points], dtype=float)
    cx = np.asarray([c[0] - 0.5 for c in candidates], dtype=float)
    cy = np.asarray([c[1] for c in candidates], dtype=float)
    ref = (5.5, 5.0)
    gain = hypervolume_improvement(x, y, cx, cy, ref)
    before = hypervolume(x, y, ref)
    want = [hypervolume(np.append(x, a), np.append(y, b), ref) - before for a, b in zip(cx, cy)]
    np.testing.assert_allclose(gain, want, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.one_of(coords, real_coords))
def test_front_equals_brute_force(points):
    x = np.asarray([p[0] for p in points], dtype=float)
    y = np.asarray([p[1] for p in points], dtype=float)
    front = pareto_front(x, y)
    assert set(front.tolist()) == brute_front(points)
    assert len(set(front.tolist())) == len(front)
    assert np.all(np.diff(x[front]) >= 0)  # sorted by x


@settings(max_examples=100, deadline=None)
@given(coords, st.integers(1, 8), st.integers(1, 8))
def test_hypervolume_equals_cell_count(points, rx, ry):
    """With integer coordinates the dominated area is the number of dominated unit cells."""
    x = np.asarray([p[0] for p in points], dtype=float)
    y = np.asarray([p[1] for p in points], dtype=float)
    cells = sum(any(px <= a and py <= b for px, py in points) for a in range(rx) for b in range(ry))
    assert hypervolume(x, y, (rx, ry)) == pytest.approx(cells)


def test_hypervolume_hand_cases():
    assert hypervolume([1.0], [1.0], (3.0, 3.0)) == 4.0
    assert hypervolume([1.0, 2.0], [2.0, 1.0], (3.0, 3.0)) == 3.0  # 2 + 2 - overlap 1
    assert hypervolume([1.0, 2.0, 2.5], [2.0, 1.0, 2.5], (3.0, 3.0)) == 3.0  # dominated: 0
    assert hypervolume([4.0, 1.0], [1.0, 5.0], (3.0, 3.0)) == 0.0  # outside the box
    assert hypervolume([], [], (1.0, 1.0)) == 0.0
    assert hypervolume([0.0], [0.0], (2.0, 0.5)) == 1.0
    assert default_reference([1.0, 10.0], [0.5, 0.1]) == pytest.approx((11.0, 0.55))


def test_front_rejects_nan():
    with pytest.raises(ValueError, match="NaN"):
        pareto_front([1.0, np.nan], [1.0, 2.0])


def _table():
    """Two agents, three points x two seeds; point 1 has one diverged seed."""
    nan = np.nan
    return {
        "run": np.arange(6.0),
        "point": np.array([0, 0, 1, 1, 2, 2.0]),
        "seed": np.array([0, 1, 0, 1, 0, 1.0]),
        "c1": np.array([10, 10, 20, 20, 30, 30.0]),
        "mae_1": np.array([0.1, 0.3, 0.2, nan, 0.4, 0.4]),
        "mae_2": np.array([0.5, 0.5, 0.1, nan, 0.2, 0.2]),
        "mae_true_1": np.zeros(6),
        "mae_true_2": np.zeros(6),
        "triggers_1": np.array([100, 200, 50, nan, 10, 30.0]),
        "triggers_2": np.array([1, 1, 2, nan, 3, 3.0]),
        "diverged": np.array([0, 0, 0, 1, 0, 0.0]),
    }


def test_aggregate_mean_worst_case_and_agents():
    mean = aggregate(_table(), agent=1)
    np.testing.assert_array_equal(mean.point, [0, 1, 2])
    np.testing.assert_allclose(mean.x, [150, 50, 20])
    np.testing.assert_allclose(mean.y, [0.2, 0.2, 0.4])
    assert mean.dropped_runs == 1 and mean.dropped_points == 0
    np.testing.assert_array_equal(mean.runs, [2, 1, 2])
    np.testing.assert_array_equal(mean.columns["c1"], [10, 20, 30])
    assert "mae_1" not in mean.columns and "seed" not in mean.columns
    worst = aggregate(_table(), agent=1, worst_case=True)
    np.testing.assert_array_equal(worst.point, [0, 2])  # the diverged seed drops point 1
    np.testing.assert_allclose(worst.x, [200, 30])
    np.testing.assert_allclose(worst.y, [0.3, 0.4])
    assert worst.dropped_points == 1
    both = aggregate(_table(), agent="all")
    np.testing.assert_allclose(both.x, [151, 52, 23])  # updates summed over agents
    np.testing.assert_allclose(both.y, [0.35, 0.15, 0.3])  # MAE averaged over agents
    with pytest.raises(ValueError, match="agent 3"):
        aggregate(_table(), agent=3)


def test_paper_labels_found_or_absent():
    spec = parse_sweep('[grid]\ntrigger = ["FT", "RT", "ST"]\nobserver = [true, false]\n')
    assert paper_labels(spec, np.arange(spec.n_points)) == {"FT": 0, "RT": 2, "ST": 4}
    assert paper_labels(spec, np.array([1, 3, 5])) == {}  # observer off: not the paper's
    other = parse_sweep("[grid]\nc1 = [10.0, 30.0]\n")
    assert paper_labels(other, np.arange(2)) == {}
    with_default = parse_sweep("[grid]\nc1 = [10.0, 15.0]\n")
    assert paper_labels(with_default, np.arange(2)) == {"ST": 1}


def test_plot_with_paper_values(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.uniform(1000, 2500, 50)
    y = rng.uniform(0.0115, 0.013, 50)
    points = Points(np.arange(50), x, y, np.ones(50), {}, labels={"FT": 3, "ST": 7})
    path = plot_front(
        points, pareto_front(x, y), tmp_path / "f.png", horizon=30.0, paper=reported_points()
    )
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_end_to_end_sweep_and_pareto(tmp_path, capsys):
    """masctl sweep then masctl pareto on a tiny sweep (the compilation is shared with
    tests/test_sweep.py: same scenario and chunk size)."""
    from masctl.cli import main

    sweep = tmp_path / "tiny.toml"
    sweep.write_text(
        '[scenario]\nhorizon = 0.02\nintegrator = "euler"\n\n[grid]\n'
        'trigger = { values = ["FT", "RT", "ST"] }\n'
        "observer = { values = [true, false] }\n\n[run]\nseeds = 2\n"
    )
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--chunk-size", "2"]) == 0
    captured = capsys.readouterr()
    assert "12 runs" in captured.out and "runs/s" in captured.out
    assert "runs/s" in captured.err and "compile included" in captured.err  # the progress bar
    assert "\r" not in captured.err  # stderr is not a terminal here: whole lines
    manifest = strict_loads((out / "manifest.json").read_text())
    assert manifest["runs"] == 12 and manifest["runs_per_second"] > 0
    assert main(["pareto", str(out)]) == 0
    text = capsys.readouterr().out
    assert "0 diverged run(s) dropped" in text and "hypervolume" in text
    assert "FT = point 0" in text and "reference point" in text
    head = (out / "front.csv").read_text().splitlines()[0]
    assert head == "point,trigger,observer,triggers,mae,runs"
    assert (out / "front.png").read_bytes()[:4] == b"\x89PNG"
    fig = tmp_path / "all.png"
    assert (
        main(
            [
                "pareto",
                str(out),
                "--agent",
                "all",
                "--y",
                "mae_true",
                "--worst-case",
                "--ref",
                "1000",
                "1",
                "--out",
                str(fig),
            ]
        )
        == 0
    )
    assert fig.exists() and "(1000, 1)" in capsys.readouterr().out
    assert main(["pareto", str(tmp_path)]) == 2  # no results.csv


# --- one front per mechanism (--by) -------------------------------------------------------------


def _write_results(out, columns: dict, x: np.ndarray, y: np.ndarray, seeds: int = 2):
    """A one-agent results.csv: every point ``seeds`` times, the seeds' x and y spread by ±1%
    around the given means; ``columns`` are the swept columns (one value per point)."""
    from masctl.files.results import results_header, write_csv

    names = list(columns)
    rows = []
    for p in range(len(x)):
        for k in range(seeds):
            jitter = 1.0 + (0.01 if k else -0.01)
            cells = [str(p * seeds + k), str(p), str(k)]
            cells += [str(columns[n][p]) for n in names]
            metrics = [y[p] * jitter, 0.0, x[p] * jitter, 0.001, 0.002]
            rows.append(cells + [repr(float(m)) for m in metrics] + ["0"])
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "results.csv", results_header(names, 1), rows)


def test_by_trigger_fronts_share_one_reference_point(tmp_path, capsys):
    from masctl.analysis.fronts import run_pareto
    from masctl.cli import main
    from masctl.files.results import read_csv

    rng = np.random.default_rng(3)
    names = np.array(["ST"] * 12 + ["periodic"] * 9 + ["dynamic"] * 7, dtype=object)
    x = rng.uniform(1000, 9000, len(names)).round()
    y = rng.uniform(0.02, 0.03, len(names))
    _write_results(tmp_path, {"trigger": names, "c1": np.arange(len(names)) + 10.0}, x, y)
    report = run_pareto(tmp_path, by="trigger", plot=True)
    assert [g.name for g in report.groups] == ["ST", "periodic", "dynamic"]  # TRIGGERS order
    reference = default_reference(x, y)  # seed means are x, y: the jitter cancels
    assert report.reference == pytest.approx(reference)
    written = []
    for g in report.groups:
        members = np.flatnonzero(names == g.name)
        np.testing.assert_array_equal(np.sort(g.members), members)
        expected = {int(members[i]) for i in brute_front(list(zip(x[members], y[members])))}
        assert set(g.front.tolist()) == expected
        assert g.hypervolume == pytest.approx(hypervolume(x[members], y[members], reference))
        written += sorted(expected, key=lambda i: x[i])
    head, rows = read_csv(tmp_path / "front.csv")
    assert head == ["point", "trigger", "c1", "triggers", "mae", "runs"]
    assert [int(r[0]) for r in rows] == written
    assert [r[1] for r in rows] == [names[i] for i in written]
    assert (tmp_path / "front.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["pareto", str(tmp_path), "--by", "trigger", "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert "trigger = periodic:" in text and "hypervolume per trigger" in text
    assert main(["pareto", str(tmp_path), "--by", "c9"]) == 2
    assert "--by c9: not a swept column" in capsys.readouterr().err


def test_by_trigger_without_a_trigger_axis_reads_the_sweep_file(tmp_path):
    from masctl.analysis.fronts import run_pareto

    (tmp_path / "sweep.toml").write_text(
        "[scenario]\nhorizon = 0.1\n[grid]\nH = [0.0, 0.6, inf, 0.3]\n"
    )
    x, y = np.array([10.0, 20.0, 30.0, 15.0]), np.array([4.0, 3.0, 1.0, 2.0])
    columns = {"H": np.array([0.0, 0.6, np.inf, 0.3])}
    from masctl.files.results import results_header, write_csv

    rows = []
    for p in range(4):
        metrics = []
        for name in ("mae", "mae_true", "triggers", "min_inter_event", "mean_inter_event"):
            value = {"mae": y[p], "triggers": x[p]}.get(name, 0.0)
            metrics += [repr(float(value))] * 4
        rows.append([str(p), str(p), "0", repr(float(columns["H"][p]))] + metrics + ["0"])
    write_csv(tmp_path / "results.csv", results_header(["H"], 4), rows)
    report = run_pareto(tmp_path, by="trigger", plot=False)
    assert {g.name: sorted(g.members.tolist()) for g in report.groups} == {
        "FT": [0],
        "RT": [2],
        "ST": [1, 3],
    }
    st = next(g for g in report.groups if g.name == "ST")
    assert st.front.tolist() == [3]  # (15, 2) dominates (20, 3)
    assert list(report.points.columns["trigger"]) == ["FT", "ST", "RT", "ST"]
