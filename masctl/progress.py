"""A dependency-free progress bar on stderr: done/total, rate, time left."""

from __future__ import annotations

import sys
import time


class Progress:
    """``with Progress(total, "runs") as bar: bar.update(n)``; silent when ``enabled`` is False.

    Draws on stderr (stdout stays clean for ``--json``), at most ~10 times a second.
    """

    def __init__(
        self, total: float, unit: str = "runs", label: str = "", enabled: bool = True, stream=None
    ):
        self.total, self.unit, self.label = total, unit, label
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.done = 0.0
        self.extra = ""
        self._start = time.perf_counter()
        self._last = 0.0

    def __enter__(self) -> Progress:
        self._start = time.perf_counter()
        self._draw(force=True)
        return self

    def __exit__(self, *exc) -> None:
        self._draw(force=True)
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()

    def update(self, amount: float = 1, extra: str | None = None) -> None:
        self.done += amount
        if extra is not None:
            self.extra = extra
        self._draw()

    @property
    def rate(self) -> float:
        elapsed = time.perf_counter() - self._start
        return self.done / elapsed if elapsed > 0 else 0.0

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        frac = min(self.done / self.total, 1.0) if self.total else 1.0
        width = 28
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        rate = self.rate
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta = f"{left:6.1f}s left" if left == left else "   ?  left"
        text = (
            f"\r{self.label}[{bar}] {self.done:g}/{self.total:g} {self.unit} "
            f"{rate:8.1f} {self.unit}/s {eta} {self.extra}"
        )
        self.stream.write(text)
        self.stream.flush()
