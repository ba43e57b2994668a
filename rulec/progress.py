"""Progress: a one-line bar on a terminal stream for long commands (``rulec simulate``,
``rulec campaign``, ``rulec replay``). Nothing is drawn on a stream that is not a terminal (a pipe,
a file), so that logs stay clean."""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO


class Progress:
    """A one-line progress bar on a stream: done/total, elapsed and remaining time.

    It is drawn only on a terminal, and only once ``delay`` seconds have passed (a short run
    leaves no trace); once drawn, it ends with its full line and a newline."""

    def __init__(
        self, total: int, stream: TextIO | None = None, label: str = "", delay: float = 0.0
    ) -> None:
        self.total, self.done, self.label, self.delay = total, 0, label, delay
        self.stream = sys.stderr if stream is None else stream
        self.t0 = self.last = time.perf_counter()
        self.shown = False
        try:
            self.live = self.stream.isatty()
        except (AttributeError, ValueError):
            self.live = False

    def advance(self, k: int = 1) -> None:
        """k more done; redraw at most 10 times a second (and at the end)."""
        self.done += k
        if not self.live:
            return
        now = time.perf_counter()
        end = self.done >= self.total
        if now - self.t0 < self.delay and not self.shown:
            return
        if now - self.last >= 0.1 or end or not self.shown:
            self.last, self.shown = now, True
            self.stream.write("\r" + self.line(now - self.t0))
            if end:
                self.stream.write("\n")
            self.stream.flush()

    def line(self, elapsed: float) -> str:
        """The bar for ``elapsed`` seconds."""
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * round(30 * frac)
        eta = elapsed / frac - elapsed if frac > 0 else math.inf
        return (
            f"{self.label}[{bar:<30}] {self.done}/{self.total} {elapsed:5.0f} s, {eta:4.0f} s left"
        )
