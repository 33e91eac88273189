"""The figure canvas every masctl plot draws on: matplotlib's Agg canvas, used directly.

Figures are `matplotlib.figure.Figure` objects with an Agg canvas attached, never pyplot's
global figure manager, so that masctl neither selects nor changes the process's matplotlib
backend (a notebook keeps its own) and no figure is left open. Colours and resolution shared by
all figures live here too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from masctl.plots.drawn import SavedFigure
from masctl.results import atomic_open

#: Resolution of the PNG files.
DPI = 110

AGENT_COLORS = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
)


def agent_color(i: int) -> str:
    """The colour of agent ``i`` (0-based) in every figure."""
    return AGENT_COLORS[i % len(AGENT_COLORS)]


def new_figure(**kwargs: Any) -> Figure:
    """A figure on its own Agg canvas (``kwargs`` as for `matplotlib.figure.Figure`)."""
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, dpi=None, **kwargs: Any):
    """``(figure, axes)`` like ``pyplot.subplots``, without pyplot."""
    fig = new_figure(figsize=figsize, dpi=dpi)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def save(
    fig: Figure,
    path: Path | str,
    dpi: float | None = DPI,
    title: str | None = None,
    data: dict[str, Any] | None = None,
) -> SavedFigure:
    """Write ``fig`` as PNG to ``path`` (parent folders created; atomically, so a failure leaves
    the old file), stamped ``Software: masctl`` and ``title`` (`png_text` reads them back);
    returns the path with what the figure draws and the plot function's ``data``
    (`masctl.plots.drawn.SavedFigure`)."""
    metadata = {"Software": "masctl", **({"Title": title} if title else {})}
    with atomic_open(path, binary=True) as f:
        fig.savefig(f, dpi=dpi, format="png", metadata=metadata)
    return SavedFigure.of(path, fig, data)


def png_text(path: Path | str) -> dict[str, str]:
    """The text chunks (``tEXt``) of a PNG file before its image data; empty for anything
    else (not a PNG, unreadable)."""
    out: dict[str, str] = {}
    try:
        with open(path, "rb") as f:
            if f.read(8) != b"\x89PNG\r\n\x1a\n":
                return out
            while len(head := f.read(8)) == 8 and head[4:] not in (b"IDAT", b"IEND"):
                body = f.read(int.from_bytes(head[:4], "big"))
                f.read(4)  # CRC
                if head[4:] == b"tEXt":
                    key, _, value = body.partition(b"\0")
                    out[key.decode("latin-1")] = value.decode("latin-1")
    except OSError:
        return {}
    return out
