"""The figure canvas every masctl plot draws on: matplotlib's Agg canvas, used directly.

Figures are `matplotlib.figure.Figure` objects with an Agg canvas attached, never pyplot's
global figure manager, so that masctl neither selects nor changes the process's matplotlib
backend (a notebook keeps its own) and no figure is left open. Colours and resolution shared by
all figures live here too.

Every plot function saves through `save`: the file's format is its extension (``.png``,
``.pdf``, ``.svg``), or the one `set_figure_options` chose (the CLI's ``--format``, which
replaces the extension), at the plot's resolution or ``--dpi``. The returned
`masctl.analysis.plots.drawn.SavedFigure` carries the ``figure``; with ``path=None`` a plot function
saves nothing and returns the `Figure` itself.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from masctl.analysis.plots.drawn import SavedFigure
from masctl.base.atomic import atomic_open

#: Resolution of the PNG files.
DPI = 110

#: The formats `save` writes (matplotlib's name is the extension).
FORMATS = ("png", "pdf", "svg")

#: The process's figure options (`set_figure_options`): a format replacing every figure's
#: extension, and a resolution replacing every plot's own.
_OPTIONS: dict[str, Any] = {"format": None, "dpi": None}


def set_figure_options(format: str | None = None, dpi: float | None = None) -> dict[str, Any]:
    """Write every figure as ``format`` (one of `FORMATS`; None: each path's own extension) at
    ``dpi`` (None: each plot's own); returns the previous options (``set_figure_options(
    **previous)`` restores them)."""
    if format is not None and format not in FORMATS:
        raise ValueError(f"figure format {format!r}; allowed: {', '.join(FORMATS)}")
    if dpi is not None and not dpi > 0:
        raise ValueError(f"figure resolution {dpi!r}; allowed: a number > 0 (dots per inch)")
    previous = dict(_OPTIONS)
    _OPTIONS.update(format=format, dpi=dpi)
    return previous


def figure_path(path: Path | str) -> Path:
    """Where a figure meant for ``path`` is written: with the extension of the chosen format."""
    path = Path(path)
    return path.with_suffix(f".{_OPTIONS['format']}") if _OPTIONS["format"] else path


def figure_format(path: Path | str) -> str:
    """The format of a figure file: its extension if one of `FORMATS`, else PNG."""
    suffix = Path(path).suffix.lower().lstrip(".")
    return suffix if suffix in FORMATS else "png"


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


def corner_note(ax: Any, text: str) -> None:
    """A small grey note in the axes' lower right corner (what the view leaves out)."""
    ax.text(
        0.99, 0.02, text, transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="0.3"
    )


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
    path: Path | str | None,
    dpi: float | None = DPI,
    title: str | None = None,
    data: dict[str, Any] | None = None,
) -> Any:
    """Write ``fig`` to ``path`` (`figure_path`: PNG, PDF or SVG by extension; parent folders
    created; atomically, so a failure leaves the old file), stamped ``masctl`` and ``title``
    (`figure_title` reads it back); returns the path with the figure, what it draws and the plot
    function's ``data`` (`masctl.analysis.plots.drawn.SavedFigure`). ``path=None``: returns
    ``fig``."""
    if path is None:
        return fig
    path = figure_path(path)
    fmt = figure_format(path)
    if fmt == "png":
        metadata = {"Software": "masctl", **({"Title": title} if title else {})}
    else:
        metadata = {"Creator": "masctl", **({"Title": title} if title else {})}
    with atomic_open(path, binary=True) as f:
        fig.savefig(f, dpi=_OPTIONS["dpi"] or dpi, format=fmt, metadata=metadata)
    return SavedFigure.of(path, fig, data)


def figure_title(path: Path | str) -> str | None:
    """The title `save` stamped into a figure file (PNG, PDF or SVG); None if it has none or
    is not readable."""
    fmt = figure_format(path)
    if fmt == "png":
        return png_text(path).get("Title")
    try:
        head = Path(path).read_bytes()[: 1 << 20] if fmt == "svg" else Path(path).read_bytes()
    except OSError:
        return None
    pattern = rb"<dc:title>(.*?)</dc:title>" if fmt == "svg" else rb"/Title \((.*?)\)"
    found = re.search(pattern, head, re.S)
    return found[1].decode("latin-1") if found else None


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
