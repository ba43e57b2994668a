"""pytest plugin (entry point ``rulec``): a ``*.rules`` file is a module of its ``test`` blocks.

``pytest rulesets/`` runs every ``test`` block of every ruleset there as a pytest item, reported
like ``rulec test``. A ``.rules`` file is collected only if it lies under a path given on the
command line (or under ``testpaths`` when none is given), never elsewhere.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from rulec.testing.runner import TestOutcome


def _requested(config: pytest.Config, path: Path) -> bool:
    """The file lies under one of the paths pytest was asked to collect."""
    target = path.resolve()
    for arg in config.args:
        base = Path(str(arg).split("::")[0])
        base = (base if base.is_absolute() else Path(config.invocation_params.dir) / base).resolve()
        if target == base or base in target.parents:
            return True
    return False


def pytest_collect_file(parent: pytest.Collector, file_path: Path) -> pytest.Collector | None:
    """Collect ``*.rules`` files that the user asked for."""
    if file_path.suffix == ".rules" and _requested(parent.config, file_path):
        return RulesFile.from_parent(parent, path=file_path)
    return None


class RulesFile(pytest.File):
    """One ruleset: its test blocks are the items."""

    def collect(self) -> Iterator[pytest.Item]:
        from rulec.pipeline import load

        model = load(self.path)
        for index, test in enumerate(model.tests):
            yield RulesTest.from_parent(
                self, name=f"line{test.span.line}: {test.description}", index=index
            )


class RulesTestFailure(Exception):
    """A test block whose expected mode differs from the monitor's."""


class RulesTest(pytest.Item):
    """One ``test`` block of a ruleset."""

    def __init__(self, *, index: int, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.index = index
        self.outcome: TestOutcome | None = None

    def runtest(self) -> None:
        from rulec.api import load_monitor
        from rulec.pipeline import load
        from rulec.testing.runner import run_one

        model = load(self.path)
        test = model.tests[self.index]
        self.outcome = run_one(load_monitor(self.path), model, test, _shown(self.path))
        if not self.outcome.passed:
            raise RulesTestFailure(self.outcome.report())

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> Any:
        if isinstance(excinfo.value, RulesTestFailure):
            return str(excinfo.value)
        return super().repr_failure(excinfo)

    def reportinfo(self) -> tuple[Path, int, str]:
        test_line = self.name.split(":")[0].removeprefix("line")
        return self.path, int(test_line) - 1, f"test {self.name}"


def _shown(path: Path) -> str:
    try:
        return path.resolve().relative_to(Path.cwd()).as_posix()
    except ValueError:
        return str(path)
