"""A ruleset's ``test`` blocks as a suite (``rulec test``): outcomes with their times, as text, as
one JSON object per ruleset (docs/CLI.md) and as JUnit XML for CI systems.

JUnit XML: ``<testsuites>`` holding one ``<testsuite>`` per ruleset file (``name`` the ruleset,
``tests``, ``failures``, ``errors``, ``skipped``, ``time``, ``timestamp``, ``file``), one
``<testcase>`` per test block (``name``, ``classname`` = the ruleset, ``file``, ``line``,
``time``), a failed block holding ``<failure message=... type="expectation">``; a ruleset that does
not compile is one ``<testcase name="compile">`` holding ``<error>`` with its diagnostics.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from rulec.diagnostics import Diagnostic, RulecError, render_all, sort_key
from rulec.dump import printable
from rulec.testing.runner import TestOutcome, run_one


@dataclass(frozen=True)
class Suite:
    """The test blocks of one ruleset file, run; or the diagnostics that kept it from running."""

    file: str
    ruleset: str | None
    outcomes: tuple[TestOutcome, ...] = ()
    times: tuple[float, ...] = ()
    diagnostics: tuple[Diagnostic, ...] = ()
    sources: dict[str, str] = field(default_factory=dict)
    started: float = 0.0
    seconds: float = 0.0

    @property
    def compiled(self) -> bool:
        return not any(d.severity == "error" for d in self.diagnostics)

    @property
    def passed(self) -> int:
        return sum(o.passed for o in self.outcomes)

    @property
    def failed(self) -> int:
        return sum(not o.passed for o in self.outcomes)

    @property
    def ok(self) -> bool:
        return self.compiled and self.failed == 0

    def to_json(self) -> dict[str, Any]:
        """The object ``rulec test --format json`` prints for this ruleset (docs/CLI.md)."""
        return {
            "file": self.file,
            "ruleset": self.ruleset,
            "ok": self.ok,
            "passed": self.passed,
            "failed": self.failed,
            "tests": [
                {
                    "name": o.name,
                    "line": o.line,
                    "passed": o.passed,
                    "expected": o.expected,
                    "got": o.got,
                    "held": list(o.held),
                }
                for o in self.outcomes
            ],
            "findings": [d.to_json() for d in sorted(self.diagnostics, key=sort_key)],
        }


def run_suite(path: str | Path) -> Suite:
    """A ruleset file → its Suite: every test block run by the generated monitor, each timed."""
    from rulec.api import load_monitor
    from rulec.pipeline import front_end

    started, t0 = time.time(), time.perf_counter()
    fe = front_end(path)
    name = fe.tree.name.name if fe.tree is not None else None
    if not fe.ok or fe.model is None:
        return Suite(str(path), name, (), (), tuple(fe.diagnostics), dict(fe.sources), started)
    try:
        monitor = load_monitor(path)
    except RulecError as err:
        return Suite(str(path), name, (), (), tuple(err.diagnostics), dict(err.sources), started)
    outcomes, times = [], []
    for test in fe.model.tests:
        t = time.perf_counter()
        outcomes.append(run_one(monitor, fe.model, test, str(path)))
        times.append(time.perf_counter() - t)
    return Suite(
        str(path),
        name,
        tuple(outcomes),
        tuple(times),
        tuple(fe.diagnostics),
        dict(fe.sources),
        started,
        time.perf_counter() - t0,
    )


def junit_xml(suites: list[Suite]) -> str:
    """Suites → a JUnit XML document (the elements and attributes CI systems read). Control
    characters of names and messages are escaped (``\\x1b``): XML 1.0 cannot hold them."""
    root = ET.Element("testsuites", name="rulec test")
    totals = {"tests": 0, "failures": 0, "errors": 0}
    for s in suites:
        errors = 0 if s.compiled else 1
        tests = len(s.outcomes) + errors
        suite = ET.SubElement(
            root,
            "testsuite",
            name=printable(s.ruleset or Path(s.file).stem),
            tests=str(tests),
            failures=str(s.failed),
            errors=str(errors),
            skipped="0",
            time=f"{s.seconds:.6f}",
            timestamp=datetime.fromtimestamp(s.started, UTC).strftime("%Y-%m-%dT%H:%M:%S"),
            file=printable(s.file),
        )
        totals["tests"] += tests
        totals["failures"] += s.failed
        totals["errors"] += errors
        classname = printable(s.ruleset or Path(s.file).stem)
        if not s.compiled:
            case = ET.SubElement(
                suite,
                "testcase",
                name="compile",
                classname=classname,
                file=printable(s.file),
                time="0",
            )
            first = next(d for d in sorted(s.diagnostics, key=sort_key) if d.severity == "error")
            error = ET.SubElement(case, "error", message=printable(first.message), type=first.code)
            error.text = printable(render_all(s.diagnostics, s.sources))
        for o, t in zip(s.outcomes, s.times, strict=True):
            case = ET.SubElement(
                suite,
                "testcase",
                name=printable(o.name),
                classname=classname,
                file=printable(o.file),
                line=str(o.line),
                time=f"{t:.6f}",
            )
            if not o.passed:
                failure = ET.SubElement(
                    case,
                    "failure",
                    message=printable(f"expected {o.expected}, got {o.got}"),
                    type="expectation",
                )
                failure.text = o.report()  # printable already
    for key, value in totals.items():
        root.set(key, str(value))
    root.set("time", f"{sum(s.seconds for s in suites):.6f}")
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"
