"""``masctl pareto DIR --out front.html``: one self-contained page (plotly embedded, no network)
whose embedded rows equal front.csv, with the groups of ``--by``, the colours of
``--color-by`` and per point its swept values, seeds and run ids; no replaced user file; empty
and diverged fronts refused. Synthetic results.csv, nothing compiles."""

from __future__ import annotations

import re

import numpy as np
import pytest

from masctl.analysis.fronts import run_pareto
from masctl.analysis.plots.html import embedded_rows
from masctl.cli import main
from masctl.files.results import read_csv, results_header, write_csv


def write_results(out, columns: dict, x, y, seeds: int = 2, diverged=()) -> None:
    """A one-agent results.csv: every point ``seeds`` times (seed k's x, y spread by ±1 %);
    the runs in ``diverged`` are flagged diverged."""
    names = list(columns)
    rows = []
    for p in range(len(x)):
        for k in range(seeds):
            run = p * seeds + k
            jitter = 1.0 + (0.01 if k else -0.01)
            cells = [str(run), str(p), str(k), *(str(columns[n][p]) for n in names)]
            metrics = [y[p] * jitter, 0.0, x[p] * jitter, 0.001, 0.002]
            rows.append(cells + [repr(float(m)) for m in metrics] + [str(int(run in diverged))])
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "results.csv", results_header(names, 1), rows)


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


@pytest.fixture
def sweep(tmp_path):
    rng = np.random.default_rng(5)
    names = np.array(["ST"] * 8 + ["periodic"] * 6, dtype=object)
    x = rng.uniform(1000, 9000, len(names)).round()
    y = rng.uniform(0.02, 0.03, len(names))
    columns = {"trigger": names, "H": np.linspace(0.1, 1.3, len(names))}
    write_results(tmp_path / "sweep", columns, x, y, diverged={3})
    return tmp_path / "sweep"


def test_embedded_rows_equal_front_csv(sweep, tmp_path):
    page = tmp_path / "front.html"
    report = run_pareto(sweep, by="trigger", color_by="H", out=page)
    text = page.read_text()
    assert text.startswith("<!doctype html>") and "plotly.js" in text
    tags = re.findall(r"<script[^>]*>", text)  # works offline: every script is inline
    assert tags and not any("src" in tag for tag in tags)
    outside = re.sub(r"<script[^>]*>.*?</script>", "", text, flags=re.S)
    assert "http" not in outside and "<link" not in outside
    head, rows = read_csv(tmp_path / "front.csv")
    embedded = embedded_rows(page)
    assert [str(r["point"]) for r in embedded] == [r[0] for r in rows]
    for row, cells in zip(embedded, rows):
        record = dict(zip(head, cells))
        assert row["trigger"] == record["trigger"] and row["runs"] == int(record["runs"])
        assert (
            f"{row['triggers']:.9g}" == record["triggers"] and f"{row['mae']:.9g}" == record["mae"]
        )
        assert f"{row['H']}" == record["H"]
        p = row["point"]
        assert row["run_ids"] == [r for r in (2 * p, 2 * p + 1) if r != 3]  # run 3 diverged
        assert row["runs"] == len(row["run_ids"])
    assert report.figure == page


def test_page_shows_groups_colours_and_hover(sweep, tmp_path):
    from masctl.analysis.plots.html import front_page
    from masctl.files.results import load_results

    report = run_pareto(sweep, by="trigger", color_by="trigger", plot=False)
    table = load_results(sweep / "results.csv")
    colours = ("trigger", report.points.columns["trigger"])
    page = front_page(report, table, "triggers", "mae", 1, False, colours)
    names = [trace.name for trace in page.figure.data]
    assert names == [
        "trigger = ST",
        "trigger = periodic",
        "front: trigger = ST",
        "front: trigger = periodic",
    ]
    st_front = page.figure.data[2]
    group = report.groups[0]
    np.testing.assert_array_equal(st_front.x, report.points.x[group.front])
    hover = page.figure.data[0].text[1]
    assert "point 1<br>trigger = ST<br>H = " in hover
    assert "seeds: 1 (runs 2; diverged: 3)" in hover


def test_cli_html_no_replaced_file_and_refusals(sweep, tmp_path, capsys):
    page = tmp_path / "front.html"
    assert run(capsys, "pareto", sweep, "--out", page, "--by", "trigger")[0] == 0
    assert run(capsys, "pareto", sweep, "--out", page)[0] == 0  # its own page: replaced
    mine = tmp_path / "mine.html"
    mine.write_text("<html>notes</html>")
    code, _, err = run(capsys, "pareto", sweep, "--out", mine)
    assert code == 2 and "was not written by masctl pareto" in err
    assert mine.read_text() == "<html>notes</html>" and not (tmp_path / "mine.csv").exists()
    (tmp_path / "dir.html").mkdir()
    code, _, err = run(capsys, "pareto", sweep, "--out", tmp_path / "dir.html")
    assert code == 2 and "is a folder" in err
    code, _, err = run(capsys, "pareto", sweep, "--out", page, "--format", "svg")
    assert code == 2 and "choose one" in err
    dead = tmp_path / "dead"
    write_results(
        dead, {"H": np.array([0.1, 0.2])}, [10.0, 20.0], [0.1, 0.2], diverged={0, 1, 2, 3}
    )
    code, _, err = run(capsys, "pareto", dead, "--out", tmp_path / "dead.html")
    assert code == 2 and "no point left" in err and not (tmp_path / "dead.html").exists()


def test_without_plotly_the_page_is_refused_before_any_file(sweep, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("masctl.analysis.plots.html._plotly", lambda: None)
    code, _, err = run(capsys, "pareto", sweep, "--out", tmp_path / "f.html")
    assert code == 2 and "pip install 'masctl[html]'" in err
    assert not (tmp_path / "f.csv").exists()
