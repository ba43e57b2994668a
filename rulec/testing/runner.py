"""Run a ruleset's ``test`` blocks against its generated monitor (``rulec test``, the plugin).

Input: a ruleset file. Output: one :class:`TestOutcome` per ``test`` block, in source order, each
with a one-line report ``FILE:LINE: test "name": passed`` or ``... expected Left, got Cruise
(events that held: near)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rulec.dump import printable
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Model, Test
from rulec.pipeline import load


@dataclass(frozen=True)
class TestOutcome:
    """The result of one ``test`` block."""

    file: str
    line: int
    name: str
    expected: str
    got: str
    held: tuple[str, ...]

    __test__ = False  # not a pytest test class

    @property
    def passed(self) -> bool:
        return self.expected == self.got

    def report(self) -> str:
        """``FILE:LINE: test "name": passed`` or the failure with the events that held."""
        where = printable(f'{self.file}:{self.line}: test "{self.name}"')
        if self.passed:
            return f"{where}: passed"
        held = ", ".join(self.held) or "none"
        return f"{where}: expected {self.expected}, got {self.got} (events that held: {held})"


def _situation(model: Model, test: Test) -> tuple[dict[str, bool], dict[str, float]]:
    subevents = {r: r in test.see for r in model.regions}
    env = Env(model.values(test.agent))
    state = {s: float(evaluate(e, env)) for s, e in test.state.items()}
    return subevents, state


def run_one(monitor: Any, model: Model, test: Test, file: str) -> TestOutcome:
    """One test block → its outcome, computed by the generated monitor."""
    subevents, state = _situation(model, test)
    got = monitor.step(test.mode, subevents, state, test.agent)
    events = monitor.events(subevents, state, test.agent)
    held = tuple(n for n, v in events.items() if v)
    return TestOutcome(file, test.span.line, test.description, test.expect, got, held)


def run_tests(path: str | Path) -> list[TestOutcome]:
    """A ruleset file → the outcome of each of its tests (RulecError if it does not compile)."""
    from rulec.api import load_monitor

    model = load(path)
    monitor = load_monitor(path)
    return [run_one(monitor, model, t, str(path)) for t in model.tests]
