"""Reader: the text of a TOML file → positions of its keys and the diagnostics found in it.

tomllib gives no positions; :meth:`Reader.where` finds a key in the text (best effort), so that
every problem of a scenario names its file, line and column.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rulec.diagnostics import Diagnostic, Span


@dataclass
class Reader:
    file: str
    text: str
    problems: list[Diagnostic] = field(default_factory=list)

    def where(self, *keys: str) -> Span:
        """The position of the last of ``keys`` found in order in the text (best effort)."""
        pos, line, col = 0, 1, 1
        for key in keys:
            key, _, nth = key.partition("#")  # "agent#2": the third `[[agent]]`
            m = re.compile(rf"(?m)(^|[\s{{,\[])({re.escape(key)})\s*=").search(self.text, pos)
            if m is None:
                header = re.compile(rf"(?m)^\s*\[+\s*{re.escape(key)}\s*\]+")
                found = list(itertools.islice(header.finditer(self.text, pos), int(nth or 0) + 1))
                m2 = found[-1] if found else None
                if m2 is None:
                    continue
                start = m2.start() + len(m2.group()) - len(m2.group().lstrip())
                pos = m2.end()
            else:
                start, pos = m.start(2), m.end(2)
            line = self.text.count("\n", 0, start) + 1
            col = start - (self.text.rfind("\n", 0, start) + 1) + 1
        return Span(self.file, line, col, line, col + 1)

    def error(self, message: str, *keys: str, hint: str | None = None) -> None:
        self.problems.append(Diagnostic("scenario", "error", message, self.where(*keys), hint))

    def number(
        self, table: Mapping[str, Any], key: str, default: float | None, *path: str
    ) -> float:
        value = table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            if key in table or default is None:
                self.error(f"`{key}` must be a number, not {show(value)}", *path, key)
            return float(default or 0.0)
        if not finite(value):
            why = f"must be finite, not {value}" if isinstance(value, float) else "is too large"
            self.error(f"`{key}` {why}", *path, key)
            return float(default or 0.0)
        return float(value)


def finite(value: float) -> bool:
    """Whether a number is a finite float (TOML integers may be too large for one)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def show(value: Any) -> str:
    if value is None:
        return "missing"
    return f"{type(value).__name__} {value!r}"[:60]
