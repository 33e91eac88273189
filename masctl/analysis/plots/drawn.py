"""What a saved figure shows, read back from its artists: every axes' lines (x and y as given
to matplotlib), vertical-line collections, scatter offsets and texts (`drawn_axes`), carried by
the path `masctl.analysis.plots.canvas.save` returns (`SavedFigure`). Tests check those numbers
against the signals a figure should show."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection, PathCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D


@dataclass(frozen=True)
class DrawnLine:
    """One line as drawn: its legend label (matplotlib's ``_childN`` when it has none), the x
    and y data it was given, and its draw style (``steps-post`` for a held signal)."""

    label: str
    x: np.ndarray
    y: np.ndarray
    drawstyle: str = "default"


@dataclass(frozen=True)
class DrawnAxes:
    """What one axes of a figure shows: titles, labels, lines, the segments of vertical-line
    collections (``(k, 2, 2)`` per collection, by label), scatter offsets and texts."""

    title: str
    xlabel: str
    ylabel: str
    lines: tuple[DrawnLine, ...]
    segments: Mapping[str, np.ndarray] = field(default_factory=dict)
    points: Mapping[str, np.ndarray] = field(default_factory=dict)
    texts: tuple[str, ...] = ()

    def line(self, label: str) -> DrawnLine:
        """The one line with this legend label (KeyError if none or several)."""
        found = [line for line in self.lines if line.label == label]
        if len(found) != 1:
            raise KeyError(f"{len(found)} lines labelled {label!r} on axes {self.ylabel!r}")
        return found[0]


def drawn_axes(fig: Figure) -> tuple[DrawnAxes, ...]:
    """The data of every axes of ``fig``, in the figure's axes order (row-major for a grid)."""
    out = []
    for ax in fig.axes:
        lines = tuple(
            DrawnLine(
                str(artist.get_label()),
                np.asarray(artist.get_xdata(orig=True)),
                np.asarray(artist.get_ydata(orig=True)),
                str(artist.get_drawstyle()),
            )
            for artist in ax.get_children()
            if isinstance(artist, Line2D)
        )
        segments = {
            str(c.get_label()): np.asarray(c.get_segments())
            for c in ax.collections
            if isinstance(c, LineCollection)
        }
        points = {
            str(c.get_label()): np.asarray(c.get_offsets())
            for c in ax.collections
            if isinstance(c, PathCollection)
        }
        texts = tuple(t.get_text() for t in ax.texts)
        out.append(
            DrawnAxes(
                ax.get_title(), ax.get_xlabel(), ax.get_ylabel(), lines, segments, points, texts
            )
        )
    return tuple(out)


class SavedFigure(type(Path())):  # type: ignore[misc]
    """The path of a written figure with its matplotlib ``figure`` and the data drawn on it:
    ``axes`` (`drawn_axes`) and ``data`` (anything else the plot function reports, e.g. the
    trees of a topology figure)."""

    axes: tuple[DrawnAxes, ...]
    data: Mapping[str, Any]
    figure: Figure

    @classmethod
    def of(cls, path: Path | str, fig: Figure, data: Mapping[str, Any] | None = None):
        """``path`` with the figure, what it draws (`drawn_axes`) and the plot function's
        ``data``."""
        saved = cls(path)
        saved.figure = fig
        saved.axes = drawn_axes(fig)
        saved.data = dict(data or {})
        return saved
