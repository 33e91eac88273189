"""``front.csv`` of `masctl pareto` against a brute-force front of a hand-written results.csv:
seeds aggregated by hand (mean of the runs that did not diverge, or the worst case), every
non-dominated point and only those, with its swept columns, objectives and run count."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from masctl.analysis.fronts import run_pareto
from masctl.files.results import read_csv

METRICS = ("mae", "mae_true", "triggers", "min_inter_event", "mean_inter_event")
SEEDS = 3


def brute_front(points: dict[int, tuple[float, float]]) -> set[int]:
    """Points that no other point beats: no worse in both, strictly better in one."""
    return {
        p
        for p, (x, y) in points.items()
        if not any(
            (qx <= x and qy <= y) and (qx < x or qy < y) for q, (qx, qy) in points.items() if q != p
        )
    }


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    """16 points x 3 seeds, 2 agents; integer-valued objectives so that ties and identical
    points occur; point 5 diverges on every seed, points 2 and 9 on one."""
    rng = np.random.default_rng(11)
    rows, runs = [], []
    for point, seed in itertools.product(range(16), range(SEEDS)):
        diverged = point == 5 or (point, seed) in ((2, 1), (9, 0))
        values = {
            "mae": rng.integers(1, 5, 2) / 100.0,
            "mae_true": rng.integers(1, 5, 2) / 100.0,
            "triggers": rng.integers(10, 14, 2).astype(float),
            "min_inter_event": np.full(2, 0.001),
            "mean_inter_event": np.full(2, 0.002),
        }
        if point == 13:  # identical to point 12: both stay on the front if either does
            values = runs[12 * SEEDS + seed][4]
        runs.append((len(runs), point, seed, diverged, values))
        cells = [str(len(runs) - 1), str(point), str(seed), "FT" if point % 2 else "ST"]
        cells.append(repr(10.0 + point))
        for m in METRICS:
            cells += ["nan" if diverged else f"{v:.9g}" for v in values[m]]
        rows.append(",".join(cells + ["1" if diverged else "0"]))
    head = ["run", "point", "seed", "trigger", "c1"]
    head += [f"{m}_{i}" for m in METRICS for i in (1, 2)] + ["diverged"]
    out = tmp_path_factory.mktemp("front")
    (out / "results.csv").write_text(",".join(head) + "\n" + "\n".join(rows) + "\n")
    return out, runs


def aggregate_by_hand(runs, x_of, y_of, worst_case):
    """point -> (x, y, runs): mean over the runs that did not diverge, or (worst case) the
    maximum over all seeds, the point dropped if any seed diverged."""
    out = {}
    for point in sorted({r[1] for r in runs}):
        mine = [r for r in runs if r[1] == point]
        good = [r for r in mine if not r[3]]
        if not good or (worst_case and len(good) < len(mine)):
            continue
        xs = [x_of(r[4]) for r in good]
        ys = [y_of(r[4]) for r in good]
        if worst_case:
            out[point] = (max(xs), max(ys), len(mine))
        else:
            out[point] = (sum(xs) / len(xs), sum(ys) / len(ys), len(good))
    return out


CASES = {
    "agent 1, mean": (dict(agent=1), lambda v: v["triggers"][0], lambda v: v["mae"][0], False),
    "agent 2, mean, mae_true": (
        dict(agent=2, y="mae_true"),
        lambda v: v["triggers"][1],
        lambda v: v["mae_true"][1],
        False,
    ),
    "all agents, worst case": (
        dict(agent="all", worst_case=True),
        lambda v: v["triggers"].sum(),
        lambda v: v["mae"].mean(),
        True,
    ),
}


@pytest.mark.parametrize("case", CASES)
def test_front_csv_is_the_brute_force_front(table, case):
    out, runs = table
    options, x_of, y_of, worst = CASES[case]
    report = run_pareto(out, plot=False, **options)
    points = aggregate_by_hand(runs, x_of, y_of, worst)
    front = brute_front({p: (x, y) for p, (x, y, _) in points.items()})
    assert 5 not in points and (worst or {2, 9} <= set(points))
    head, rows = read_csv(out / "front.csv", comments=True)  # a view other than agent 1's
    y_name = options.get("y", "mae")
    assert head == ["point", "trigger", "c1", "triggers", y_name, "runs"]
    assert {int(r[0]) for r in rows} == front
    assert len(rows) == len(front)  # each once
    xs = [float(r[3]) for r in rows]
    assert xs == sorted(xs)  # sorted by the communication axis
    for row in rows:
        p = int(row[0])
        x, y, n = points[p]
        assert row[1] == ("FT" if p % 2 else "ST") and float(row[2]) == 10.0 + p
        assert float(row[3]) == pytest.approx(x, rel=1e-8)
        assert float(row[4]) == pytest.approx(y, rel=1e-8)
        assert int(row[5]) == n
    assert report.points.dropped_runs == sum(r[3] for r in runs)
    if {12, 13} & front:
        assert {12, 13} <= front


def test_front_csv_records_its_agent_view(table):
    """The default view (agent 1, mean) writes plain CSV; any other names itself on a first
    comment line, which `read_front` returns; an old ``updates`` column reads as triggers."""
    from masctl.files.results import DEFAULT_VIEW, read_front

    out, _ = table
    run_pareto(out, plot=False)
    text = (out / "front.csv").read_text()
    assert text.startswith("point,") and read_front(out / "front.csv").view == DEFAULT_VIEW
    run_pareto(out, agent="all", worst_case=True, plot=False)
    first, rest = (out / "front.csv").read_text().split("\n", 1)
    assert first == "# view: agent = all, worst case over seeds" and rest.startswith("point,")
    front = read_front(out / "front.csv")
    assert front.view == "agent = all, worst case over seeds" and front.x_name == "triggers"
    (out / "old.csv").write_text(rest.replace("triggers", "updates"))
    old = read_front(out / "old.csv")
    assert old.x_name == "triggers" and np.array_equal(old.x, front.x)
