"""A dependency-free progress bar on stderr: done/total, rate, time left.

The first update of a bar includes the compile of the program, so the rate (and the time left)
is taken over the updates after it, the steady calls, and the first call's time is shown apart
(``first call 2.1 s, compile included``). On a terminal the bar redraws one line in place; on
anything else (a log file, a pipe) it writes whole lines, at most one per `LOG_INTERVAL`
seconds, and never a carriage return. The last line is drawn once.
"""

from __future__ import annotations

import sys
import time

#: Seconds between two lines when stderr is not a terminal.
LOG_INTERVAL = 10.0

#: Seconds between two redraws on a terminal.
TTY_INTERVAL = 0.1


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class Progress:
    """``with Progress(total, "runs") as bar: bar.update(n)``; silent when ``enabled`` is False.

    Draws on stderr (stdout stays clean for ``--json``) unless ``stream`` is given; ``tty``
    (default: ``stream.isatty()``) chooses in-place redraws or whole lines.
    """

    def __init__(
        self,
        total: float,
        unit: str = "runs",
        label: str = "",
        enabled: bool = True,
        stream=None,
        tty: bool | None = None,
    ):
        self.total, self.unit, self.label = total, unit, label
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = _is_tty(self.stream) if tty is None else tty
        self.done = 0.0
        self.extra = ""
        self._start = time.perf_counter()
        self._last = 0.0
        self._first: tuple[float, float] | None = None  # (done, time) after the first update
        self._updated = self._start  # time of the latest update
        self._drawn = ""  # the text last written, so that the last line is not written again

    def __enter__(self) -> Progress:
        self._start = time.perf_counter()
        if self.tty:
            self._draw(force=True)
        return self

    def __exit__(self, *exc) -> None:
        self._draw(force=True)
        if self.enabled and self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()

    def update(self, amount: float = 1, extra: str | None = None) -> None:
        self.done += amount
        if extra is not None:
            self.extra = extra
        self._updated = time.perf_counter()
        if self._first is None and amount > 0:
            self._first = (self.done, self._updated)
        self._draw()

    @property
    def first_call(self) -> float | None:
        """Seconds until the first update (the compile included); None before it."""
        return None if self._first is None else self._first[1] - self._start

    @property
    def rate(self) -> float:
        """Units per second over the updates after the first (0 until there are two)."""
        if self._first is None:
            return 0.0
        done, at = self._first
        elapsed = self._updated - at
        return (self.done - done) / elapsed if elapsed > 0 and self.done > done else 0.0

    def text(self) -> str:
        """The bar's line, without line ends."""
        frac = min(self.done / self.total, 1.0) if self.total else 1.0
        width = 28
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        rate = self.rate
        if self.done >= self.total:
            timing = f"done in {self._updated - self._start:.1f} s"
            timing += f", {rate:.1f} {self.unit}/s" if rate > 0 else ""
        elif rate > 0:
            timing = f"{rate:.1f} {self.unit}/s, {(self.total - self.done) / rate:.0f} s left"
        else:
            timing = "rate from the second call on"
        first = self.first_call
        if first is not None and rate > 0:
            timing += f" (first call {first:.1f} s, compile included)"
        extra = f" {self.extra}" if self.extra else ""
        return f"{self.label}[{bar}] {self.done:g}/{self.total:g} {self.unit}, {timing}{extra}"

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < (TTY_INTERVAL if self.tty else LOG_INTERVAL):
            return
        text = self.text()
        if text == self._drawn:
            return
        self._last = now
        if self.tty:
            pad = " " * max(len(self._drawn) - len(text), 0)  # clear a longer previous line
            self.stream.write(f"\r{text}{pad}")
        else:
            self.stream.write(text + "\n")
        self._drawn = text
        self.stream.flush()
