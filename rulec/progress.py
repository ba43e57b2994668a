"""Progress: a one-line bar on a terminal stream for long commands (``rulec campaign``,
``rulec replay``)."""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO


class Progress:
    """A one-line progress bar on a stream: done/total, elapsed and remaining time."""

    def __init__(self, total: int, stream: TextIO | None = None, label: str = "") -> None:
        self.total, self.done, self.label = total, 0, label
        self.stream = sys.stderr if stream is None else stream
        self.t0 = self.last = time.perf_counter()

    def advance(self, k: int = 1) -> None:
        """k more done; redraw at most 10 times a second (and at the end)."""
        self.done += k
        now = time.perf_counter()
        if now - self.last >= 0.1 or self.done >= self.total:
            self.last = now
            self.stream.write("\r" + self.line(now - self.t0))
            if self.done >= self.total:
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
