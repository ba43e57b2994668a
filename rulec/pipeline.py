"""The driver: one function per stage, and ``front_end`` that runs them in order.

    read → parse → analyse → (check, build_automaton, generate, simulate: later stages)

Every intermediate result is kept in :class:`FrontEnd`, so tests and ``rulec dump`` can look at any.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from rulec.diagnostics import Diagnostic, RulecError, Span
from rulec.model import Model, analyse
from rulec.syntax import ast
from rulec.syntax.parser import decode, parse


@dataclass(frozen=True)
class FrontEnd:
    """What the front end made of one file."""

    file: str
    source: str | None
    tree: ast.Ruleset | None
    model: Model | None
    diagnostics: tuple[Diagnostic, ...] = field(default=())

    @property
    def ok(self) -> bool:
        return self.model is not None and not any(d.severity == "error" for d in self.diagnostics)

    @property
    def sources(self) -> dict[str, str]:
        return {self.file: self.source} if self.source is not None else {}

    def require_model(self) -> Model:
        """The Model, or RulecError with every diagnostic."""
        if self.model is None or not self.ok:
            raise RulecError(self.diagnostics, self.sources)
        return self.model


def read(path: str | Path) -> tuple[str | None, Diagnostic | None]:
    """A file → its text, or a diagnostic if it cannot be read as UTF-8 text."""
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        reason = err.strerror or str(err)
        return None, Diagnostic(
            "io", "error", f"cannot read {name}: {reason}", Span(name, 1, 1, 1, 2)
        )
    return decode(data, name)


def front_end_text(text: str, file: str = "<string>") -> FrontEnd:
    """Rules text → FrontEnd (parse, then analyse if the parse found a header)."""
    tree, diagnostics = parse(text, file)
    if tree is None:
        return FrontEnd(file, text, None, None, tuple(diagnostics))
    model, more = analyse(tree, text)
    if diagnostics:  # a partial tree: its analysis may only add noise about what failed to parse
        more = [
            d
            for d in more
            if d.code
            not in (
                "undefined-name",
                "missing-declaration",
                "missing-dynamics",
                "unassigned-input",
                "initial-mode",
            )
        ]
        model = None
    return FrontEnd(file, text, tree, model, tuple(diagnostics) + tuple(more))


def front_end(path: str | Path) -> FrontEnd:
    """A ruleset file → FrontEnd."""
    text, problem = read(path)
    if text is None:
        return FrontEnd(str(path), None, None, None, (problem,) if problem else ())
    return front_end_text(text, str(path))


def load(path: str | Path) -> Model:
    """A ruleset file → its Model; raises RulecError with every diagnostic if it has errors."""
    return front_end(path).require_model()
