"""`masctl reproduce` at a short horizon: every file, parseable tables, the paper's values."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from masctl import cli
from masctl.experiments.reproduce import FIGURES, TABLE_FILES, reproduce
from masctl.model.paper import DESIGNS, RATIOS, TABLE2

SEEDS = 2


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    return reproduce(out, seeds=SEEDS, horizon=0.2, progress=False)


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_writes_every_file(summary):
    out = summary["out_dir"]
    for name in TABLE_FILES + tuple(FIGURES.values()):
        path = out / name
        assert path.is_file() and path.stat().st_size > 0, name
    pngs = [p for p in summary["files"] if p.suffix == ".png"]
    assert len(pngs) == len(FIGURES)
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_table_csv_parses_with_paper_values_unchanged(summary):
    rows = _rows(summary["out_dir"] / "table2.csv")
    assert len(rows) == (len(DESIGNS) + 1) * 4
    assert {r["design"] for r in rows} == {d.name for d in DESIGNS} | {"periodic-matched"}
    first = {r["design"]: r for r in rows if r["follower"] == "1"}
    assert first["FT"]["paper_triggers"] == "1295" and first["FT"]["paper_mae"] == "0.012613"
    assert first["RT"]["paper_triggers"] == "2339" and first["RT"]["paper_mae"] == "0.012056"
    assert first["ST"]["paper_triggers"] == "1407" and first["ST"]["paper_mae"] == "0.011986"
    assert first["ST-no-observer"]["paper_mae"] == "0.014141"
    assert first["ST-no-observer"]["paper_triggers"] == ""
    for r in rows:
        assert r["seeds"] == str(SEEDS)
        for key in ("triggers_mean", "mae_mean", "mae_true_mean", "mae_std"):
            assert math.isfinite(float(r[key])), (key, r)
        if r["follower"] != "1" or r["design"] == "periodic-matched":
            assert r["paper_mae"] == "" and r["mae_rel_diff_pct"] == ""
        assert (r["trigger_period"] == "") == (r["design"] != "periodic-matched")
    st = first["ST"]
    expected = 100 * (float(st["mae_mean"]) - 0.011986) / 0.011986
    assert float(st["mae_rel_diff_pct"]) == pytest.approx(expected)


def test_table_matches_the_returned_metrics(summary):
    m = summary["metrics"]["RT"]
    rows = _rows(summary["out_dir"] / "table2.csv")
    rt1 = next(r for r in rows if r["design"] == "RT" and r["follower"] == "1")
    assert float(rt1["triggers_mean"]) == pytest.approx(m["triggers"][:, 0].mean())
    assert m["mae"].shape == (SEEDS, 4)
    # the seed-0 trajectory batch reproduces the seed-0 metrics of the metrics batches
    assert summary["trajectory_check"] < 1e-3


def test_ratios_csv(summary):
    rows = _rows(summary["out_dir"] / "table2_ratios.csv")
    assert [r["ratio"] for r in rows] == [r.key for r in RATIOS]
    stated = {r["ratio"]: r["paper_stated_pct"] for r in rows}
    assert stated["st_vs_rt_triggers"] == "39.8"
    assert stated["st_vs_ft_mae"] == "5.0"
    assert stated["observer_vs_none_mae"] == "15.2"
    table = {r["ratio"]: float(r["from_paper_table2_pct"]) for r in rows}
    assert table["st_vs_rt_triggers"] == pytest.approx(100 * (2339 - 1407) / 2339)
    assert table["st_vs_ft_mae"] == pytest.approx(100 * (0.012613 - 0.011986) / 0.012613)
    assert table["observer_vs_none_mae"] == pytest.approx(100 * (0.014141 - 0.011986) / 0.014141)
    for r in rows:
        assert math.isfinite(float(r["ours_pct"]))


def test_markdown_is_well_formed(summary):
    text = (summary["out_dir"] / "table2.md").read_text()
    for value in (
        "1295",
        "2339",
        "1407",
        "0.012613",
        "0.012056",
        "0.011986",
        "0.014141",
        "39.8%",
        "5.0%",
        "15.2%",
    ):
        assert value in text
    tables, current = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    assert len(tables) == 3
    for table in tables:
        widths = {line.count("|") for line in table}
        assert len(widths) == 1, table  # every row has the header's number of cells
        assert set(table[1].replace("|", "")) == {"-"}
    assert len(tables[0]) == 2 + len(TABLE2) + 1
    assert len(tables[1]) == 2 + (len(DESIGNS) + 1) * 4
    assert len(tables[2]) == 2 + len(RATIOS)


def test_periodic_row_is_the_whole_step_period_closest_to_st(summary):
    """The matched period minimises |MAE - ST's MAE| over every period tried; the coarse
    search was refined at every step between the best coarse period's neighbours."""
    from masctl.experiments.reproduce.periodic import COARSE_STEPS

    match, dt = summary["periodic"], 1e-3
    n_steps = round(0.2 / dt)
    st_mae = summary["metrics"]["ST"]["mae"][:, 0].mean()
    assert match.target == pytest.approx(st_mae, rel=1e-12)
    gaps = {k: abs(v - st_mae) for k, v in match.tried.items() if math.isfinite(v)}
    assert match.steps == min(gaps, key=gaps.get)
    assert set(COARSE_STEPS) <= set(match.tried)
    brackets = [
        (COARSE_STEPS[max(i - 1, 0)], COARSE_STEPS[min(i + 1, len(COARSE_STEPS) - 1)])
        for i in range(len(COARSE_STEPS))
    ]
    assert any(
        low <= match.steps <= high and set(range(low, high + 1)) <= set(match.tried)
        for low, high in brackets
    )
    rows = _rows(summary["out_dir"] / "table2.csv")
    row = next(r for r in rows if r["design"] == "periodic-matched" and r["follower"] == "1")
    assert float(row["trigger_period"]) == pytest.approx(match.steps * dt)
    assert float(row["triggers_mean"]) == math.ceil(n_steps / match.steps)
    assert float(row["mae_mean"]) == pytest.approx(match.tried[match.steps])
    text = (summary["out_dir"] / "table2.md").read_text()
    assert f"T_p = {match.steps * dt * 1e3:g} ms" in text and "closest to ST" in text


def test_periodic_search_refines_between_the_best_coarse_neighbours(summary):
    from masctl.experiments.reproduce.periodic import match_periodic
    from masctl.model.scenario import paper_scenario

    scenario = paper_scenario(horizon=0.2)
    target = summary["periodic"].tried[8]  # the coarse period 8 is closest: refine 7, 9 .. 11
    match = match_periodic(scenario, scenario.default_params(), np.arange(SEEDS), target)
    assert {7, 9, 10, 11} <= set(match.tried) and 5 not in match.tried
    gaps = {k: abs(v - target) for k, v in match.tried.items() if math.isfinite(v)}
    assert match.steps == min(gaps, key=gaps.get)
    assert match.tried[8] == target  # the same seeds give the same runs in another batch
    np.testing.assert_array_equal(match.metrics["triggers"], math.ceil(200 / match.steps))


def test_cli_registers_reproduce():
    parser = cli.build_parser()
    args = parser.parse_args(["reproduce", "--out", "x", "--seeds", "3", "--horizon", "0.1"])
    assert args.seeds == 3 and args.horizon == 0.1 and args.out == "x"
    assert args.func.__module__ == "masctl.cli.reproduce"
    assert (
        "--horizon" not in parser._subparsers._group_actions[0].choices["reproduce"].format_help()
    )


def test_cli_rejects_zero_seeds(capsys):
    assert cli.main(["reproduce", "--out", "x", "--seeds", "0"]) == 2
    assert "--seeds" in capsys.readouterr().err
