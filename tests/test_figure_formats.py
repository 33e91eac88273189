"""Figures for papers (host side, no simulation): PNG / PDF / SVG by extension or --format,
--dpi, the Figure returned, group legends and colours, the search figure's generations, the
tuning figure's λ legend."""

from __future__ import annotations

import matplotlib.colors
import numpy as np
import pytest

from masctl.analysis.fronts import Points
from masctl.analysis.plots import plot_front, plot_search, plot_tuning
from masctl.analysis.plots.canvas import figure_title, set_figure_options
from masctl.analysis.plots.front import FRONT_TITLE


@pytest.fixture
def options():
    previous = set_figure_options()
    yield set_figure_options
    set_figure_options(**previous)


def points() -> Points:
    x = np.array([10.0, 20.0, 30.0, 12.0, 25.0, 40.0])
    y = np.array([0.5, 0.3, 0.2, 0.45, 0.35, 0.1])
    c1 = np.array([8.0, 8.0, 8.0, 12.0, 12.0, 12.0])
    return Points(np.arange(6), x, y, np.ones(6), {"c1": c1}, n_agents=2)


GROUPS = [("8", np.arange(3), np.arange(3)), ("12", np.arange(3, 6), np.array([3, 5]))]


def test_no_path_returns_the_figure_and_a_saved_one_carries_it(tmp_path):
    from matplotlib.figure import Figure

    p = points()
    fig = plot_front(p, np.array([0, 1, 2]), None)
    assert isinstance(fig, Figure)
    saved = plot_front(p, np.array([0, 1, 2]), tmp_path / "f.png")
    assert isinstance(saved.figure, Figure) and saved.axes[0].xlabel.startswith("triggers")
    assert "units of y" not in saved.axes[0].ylabel


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_format_by_extension_or_option(tmp_path, options, fmt):
    p, front = points(), np.array([0, 1, 2])
    by_extension = plot_front(p, front, tmp_path / f"a.{fmt}")
    assert by_extension.suffix == f".{fmt}" and figure_title(by_extension) == FRONT_TITLE
    options(format=fmt)
    chosen = plot_front(p, front, tmp_path / "b.png")  # --format replaces the extension
    assert chosen == tmp_path / f"b.{fmt}" and chosen.exists()
    assert not (tmp_path / "b.png").exists() and figure_title(chosen) == FRONT_TITLE
    head = chosen.read_bytes()[:5]
    assert head == b"%PDF-" if fmt == "pdf" else b"<?xml" in chosen.read_bytes()[:100]


def test_dpi_sets_the_pixels(tmp_path, options):
    from matplotlib.image import imread

    p, front = points(), np.array([0, 1, 2])
    options(dpi=50)
    small = imread(plot_front(p, front, tmp_path / "s.png"))
    options(dpi=100)
    large = imread(plot_front(p, front, tmp_path / "l.png"))
    assert abs(large.shape[0] / small.shape[0] - 2) < 0.05
    with pytest.raises(ValueError, match="allowed"):
        options(format="jpg")


def test_groups_are_named_and_never_grey(tmp_path):
    saved = plot_front(points(), np.array([0, 1, 2]), tmp_path / "g.png", groups=GROUPS, by="c1")
    labels = [line.label for line in saved.axes[0].lines if not line.label.startswith("_")]
    assert labels == ["c1 = 8 (3 points)", "c1 = 12 (3 points)"]
    ax = saved.figure.axes[0]
    grey = matplotlib.colors.to_rgba("C7")
    for line in ax.get_lines():
        color = matplotlib.colors.to_rgba(line.get_color())
        assert color != grey and len(set(np.round(color[:3], 3))) > 1  # a colour, not a grey


def test_color_by_a_column(tmp_path):
    p = points()
    saved = plot_front(p, np.array([0, 1, 2]), tmp_path / "c.png", color_by=("c1", p.columns["c1"]))
    assert set(saved.axes[0].points) >= {"c1 = 8.0", "c1 = 12.0"}


def test_search_generations_are_whole_colours_and_the_front_stays_in_view(tmp_path):
    px = np.array([1.0, 2.0, 3.0, 4.0])
    py = np.array([9.0, 3.0, 2.0, 1.0])  # point 0 is far above 1.25 x the reference
    saved = plot_search(
        tmp_path / "s.png",
        {"m": ([64, 128, 192], [1.0, 2.0, 2.5])},
        points=(px, py, np.array([0, 0, 1, 2])),
        front=np.arange(4),
        reference=(5.0, 4.0),
    )
    ax, bar = saved.figure.axes[1], saved.figure.axes[2]
    assert ax.get_ylim()[1] >= 9.0
    ticks = [t for t in bar.get_yticks() if -0.5 <= t <= 2.5]
    assert ticks == [0, 1, 2]
    scatter = ax.collections[0]
    assert scatter.cmap.N == 3  # one colour per generation
    assert len(saved.figure.axes[0].get_xticks()) > 2


def test_search_axes_fit_a_narrow_front(tmp_path):
    px = np.array([100.0, 150.0, 200.0])
    py = np.array([0.051, 0.0505, 0.050])  # MAE within 2 %: flat on an axis from 0
    saved = plot_search(
        tmp_path / "s.png",
        {"m": ([8, 16], [1.0, 2.0])},
        points=(px, py, np.array([0, 1, 1])),
        front=np.arange(3),
        base=(180.0, 0.0512),
        reference=(210.0, 0.0515),
    )
    low, high = saved.figure.axes[1].get_ylim()
    assert 0.049 < low < 0.050 and 0.0512 < high < 0.0515
    assert saved.figure.axes[1].get_xlim()[0] > 50
    assert "reference point (210, 0.0515) beyond the view" in saved.axes[1].texts


def test_tuning_legend_names_each_lambda_and_paths_have_arrows(tmp_path):
    paths = {0.1: ([10.0, 9.0, 8.0, 7.0], [1.0, 1.1, 1.2, 1.3]), 0.4: ([10.0, 8.0], [1.0, 2.0])}
    saved = plot_tuning(tmp_path / "t.png", paths, {0.1: (7.0, 1.3)}, (10.0, 1.0))
    labels = [t.get_text() for t in saved.figure.legends[0].get_texts()]
    assert "λ = 0.1: path" in labels and "λ = 0.4: path" in labels
    assert "λ = 0.1: tuned (hard)" in labels and not any("lambda" in t for t in labels)
    arrows = [a for a in saved.figure.axes[0].texts if a.arrow_patch is not None]
    assert len(arrows) >= 2
