"""The public entry points, each one stage or a short list of stages of :mod:`rulec.pipeline`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rulec.diagnostics import SEVERITY_ORDER, Diagnostic, render, sort_key
from rulec.model import Model
from rulec.pipeline import FrontEnd, front_end

if TYPE_CHECKING:
    from rulec.checker.context import CheckOptions


@dataclass(frozen=True)
class CheckReport:
    """The findings of ``rulec check`` on one file (LANGUAGE.md §7)."""

    file: str
    ruleset: str | None
    diagnostics: tuple[Diagnostic, ...]
    sources: dict[str, str]
    z3: str = "done"
    """Whether the Z3 checks ran: "done", "skipped" (static checks only, on request) or
    "not-run" (the static checks found errors, which come first)."""

    @property
    def ok(self) -> bool:
        return not any(d.severity == "error" for d in self.diagnostics)

    def count(self, severity: str) -> int:
        return sum(1 for d in self.diagnostics if d.severity == severity)

    def to_json(self) -> dict[str, Any]:
        ordered = sorted(self.diagnostics, key=sort_key)
        return {
            "file": self.file,
            "ruleset": self.ruleset,
            "ok": self.ok,
            "z3": self.z3,
            "findings": [d.to_json() for d in ordered],
        }

    def to_text(self) -> str:
        """Findings grouped by severity, errors first, then a summary line."""
        out: list[str] = []
        for severity in sorted(SEVERITY_ORDER, key=SEVERITY_ORDER.__getitem__):
            group = sorted((d for d in self.diagnostics if d.severity == severity), key=sort_key)
            out += [render(d, self.sources) + "\n" for d in group]
        e, w, i = self.count("error"), self.count("warning"), self.count("info")
        verdict = "ok" if self.ok else "FAILED"
        name = f" ({self.ruleset})" if self.ruleset else ""
        out.append(
            f"{self.file}{name}: {verdict}: {_n(e, 'error')}, {_n(w, 'warning')}, {_n(i, 'note')}"
            + Z3_NOTES.get(self.z3, "")
        )
        return "\n".join(out)


Z3_NOTES = {
    "skipped": " (static checks only: the Z3 checks were skipped)",
    "not-run": " (the Z3 checks did not run: fix the errors first)",
}


def _n(k: int, word: str) -> str:
    return f"{k} {word}{'' if k == 1 else 's'}"


def load(path: str | Path) -> Model:
    """A ruleset file → its Model. Raises :class:`rulec.diagnostics.RulecError` on errors."""
    return front_end(path).require_model()


def check_front_end(
    fe: FrontEnd, static_only: bool = False, options: CheckOptions | None = None
) -> CheckReport:
    """FrontEnd → CheckReport: the static diagnostics, then (if there are none) the Z3 checks,
    within the limits of ``options`` (by default 2 s per query and 60 s in all)."""
    diagnostics = list(fe.diagnostics)
    z3 = "skipped" if static_only else "not-run"
    if fe.ok and fe.model is not None and not static_only:
        from rulec.checker import check_model

        diagnostics += check_model(fe.model, options)
        z3 = "done"
    name = fe.tree.name.name if fe.tree is not None else None
    return CheckReport(fe.file, name, tuple(diagnostics), fe.sources, z3)


def check_file(
    path: str | Path, static_only: bool = False, options: CheckOptions | None = None
) -> CheckReport:
    """A ruleset file → CheckReport (``options``: e.g. ``CheckOptions(time_limit=10)``)."""
    return check_front_end(front_end(path), static_only, options)


check = check_file


def compile_file(
    path: str | Path, out_dir: str | Path, source_path: str | None = None
) -> list[Path]:
    """A ruleset file → its monitor package written to ``out_dir``; the files written.

    Generated code names its source ``source_path``, by default the path relative to the working
    directory (or the bare file name): never an absolute path. Raises RulecError on errors.
    """
    from rulec.codegen import display_path, generate, write

    model = front_end(path).require_model()
    return write(generate(model, source_path or display_path(path)), out_dir)


def load_monitor(path: str | Path) -> Any:
    """A ruleset file → its generated monitor package, compiled on demand (cached)."""
    from rulec.codegen.loader import load_monitor as _load_monitor

    return _load_monitor(path)
