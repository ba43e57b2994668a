"""Diagnostics: one finding type for every stage, and its rendering.

Every message rulec prints about a ruleset is a :class:`Diagnostic`: a stable code (LANGUAGE.md §7),
a severity, a message, the source span it is about, optionally related spans (both rules of a
conflict), a hint and a counterexample. ``render`` prints it as ``FILE:LINE:COL: error[CODE]:
message`` followed by the source line and a caret under the offending text.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

Severity = Literal["error", "warning", "info"]
SEVERITY_ORDER: dict[str, int] = {"error": 0, "warning": 1, "info": 2}


@dataclass(frozen=True, slots=True)
class Span:
    """A region of one source file: 1-based line and column of its start and end (end exclusive)."""

    file: str
    line: int
    column: int
    end_line: int
    end_column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@dataclass(frozen=True, slots=True)
class Related:
    """A second place a diagnostic points at, with a short label."""

    span: Span
    label: str


@dataclass(frozen=True)
class Diagnostic:
    code: str
    severity: Severity
    message: str
    span: Span | None
    hint: str | None = None
    related: tuple[Related, ...] = ()
    counterexample: Mapping[str, Any] | None = None
    details: tuple[str, ...] = field(default=())

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "code": self.code,
            "severity": self.severity,
            "message": self.message,
            "file": self.span.file if self.span else None,
            "line": self.span.line if self.span else None,
            "column": self.span.column if self.span else None,
        }
        if self.hint:
            out["hint"] = self.hint
        if self.related:
            out["related"] = [
                {
                    "file": r.span.file,
                    "line": r.span.line,
                    "column": r.span.column,
                    "label": r.label,
                }
                for r in self.related
            ]
        if self.counterexample is not None:
            out["counterexample"] = _strict_json(dict(self.counterexample))
        return out


def _strict_json(value: Any) -> Any:
    """A counterexample → strict JSON: a non-finite number becomes "inf", "-inf" or "nan"."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, Mapping):
        return {k: _strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict_json(v) for v in value]
    return value


class RulecError(Exception):
    """Raised by API entry points when a ruleset has errors; carries every diagnostic found."""

    def __init__(self, diagnostics: Sequence[Diagnostic], sources: Mapping[str, str] | None = None):
        self.diagnostics = tuple(diagnostics)
        self.sources = dict(sources or {})
        super().__init__(render_all(self.diagnostics, self.sources))


class Sink:
    """Collects diagnostics of one run, so a stage reports every problem, not only the first."""

    def __init__(self) -> None:
        self.items: list[Diagnostic] = []

    def error(self, code: str, message: str, span: Span | None, hint: str | None = None) -> None:
        self.items.append(Diagnostic(code, "error", message, span, hint))

    def add(self, diagnostic: Diagnostic) -> None:
        self.items.append(diagnostic)

    @property
    def has_errors(self) -> bool:
        return any(d.severity == "error" for d in self.items)


def did_you_mean(name: str, candidates: Iterable[str]) -> str | None:
    """A hint naming the closest candidate, or None when nothing is close."""
    import difflib  # here: only a misspelt name needs it (~1.5 ms of start-up)

    close = difflib.get_close_matches(name, sorted(set(candidates)), n=1, cutoff=0.6)
    return f"did you mean `{close[0]}`?" if close else None


def excerpt(span: Span, source: str) -> list[str]:
    """The source line of a span and a caret line under it (tabs kept so the caret lines up)."""
    lines = source.splitlines()
    if not 1 <= span.line <= len(lines):
        return []
    text = lines[span.line - 1]
    if len(text) > 200:
        start = max(0, span.column - 80)
        text = text[start : start + 160]
        col = span.column - start
    else:
        col = span.column
    width = span.end_column - span.column if span.end_line == span.line else len(text) - col + 1
    width = max(1, min(width, len(text) - col + 1))
    gutter = f"{span.line:>4} | "
    prefix = "".join(ch if ch == "\t" else " " for ch in text[: col - 1])
    printable = "".join(ch if ch.isprintable() or ch == "\t" else "?" for ch in text)
    return [gutter + printable, " " * len(gutter) + prefix + "^" * width]


def render(diagnostic: Diagnostic, sources: Mapping[str, str]) -> str:
    """The text form: header line, excerpt with caret, related places, hint."""
    d = diagnostic
    where = f"{d.span}: " if d.span else ""
    out = [f"{where}{d.severity}[{d.code}]: {d.message}"]
    if d.span and d.span.file in sources:
        out += excerpt(d.span, sources[d.span.file])
    for rel in d.related:
        out.append(f"  {rel.label} at {rel.span}")
        if rel.span.file in sources:
            out += ["  " + line for line in excerpt(rel.span, sources[rel.span.file])]
    out += [f"  {line}" for line in d.details]
    if d.hint:
        out.append(f"  hint: {d.hint}")
    return "\n".join(out)


def sort_key(d: Diagnostic) -> tuple[str, int, int, int, str]:
    if d.span is None:
        return ("", 0, 0, SEVERITY_ORDER[d.severity], d.code)
    return (d.span.file, d.span.line, d.span.column, SEVERITY_ORDER[d.severity], d.code)


def render_all(diagnostics: Iterable[Diagnostic], sources: Mapping[str, str]) -> str:
    return "\n\n".join(render(d, sources) for d in sorted(diagnostics, key=sort_key))
