"""`rulec test` and the pytest plugin: test blocks of rulesets run and report like the CLI."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rulec.cli import main

ROOT = Path(__file__).resolve().parent.parent
FAILING = (
    (ROOT / "rulesets" / "example1.rules")
    .read_text()
    .replace(
        'test "an intruder inside d1 starts the manoeuvre" { mode Cruise see S1FR expect Left }',
        'test "a wrong expectation" { mode Cruise see S1FR expect Right }',
    )
)


@pytest.fixture
def failing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("RULEC_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "rules" / "bad.rules"
    path.parent.mkdir()
    path.write_text(FAILING)
    return path


def test_cli_reports_each_test_and_exits_zero(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["test", str(ROOT / "rulesets" / "example1.rules")]) == 0
    out = capsys.readouterr().out
    assert 'example1.rules:58: test "an intruder inside d1 starts the manoeuvre": passed' in out
    assert out.endswith("2 passed, 0 failed\n")


def test_cli_reports_a_failure_with_the_events_that_held(
    failing: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["test", str(failing)]) == 1
    out = capsys.readouterr().out
    assert (
        f'{failing}:58: test "a wrong expectation": expected Right, got Left '
        "(events that held: near, on_track)"
    ) in out
    assert out.endswith("1 passed, 1 failed\n")


def _pytest(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
    )


def test_plugin_runs_rules_files_given_on_the_command_line(failing: Path) -> None:
    result = _pytest(str(failing.parent), cwd=failing.parent.parent)
    assert result.returncode == 1, result.stdout
    assert 'test "a wrong expectation": expected Right, got Left' in result.stdout
    assert "1 failed, 1 passed" in result.stdout


def test_plugin_collects_the_shipped_rulesets() -> None:
    result = _pytest("rulesets/", "--collect-only", cwd=ROOT)
    assert "example1.rules::line58: an intruder inside d1 starts the manoeuvre" in result.stdout


def test_plugin_does_not_collect_rules_outside_the_requested_paths(failing: Path) -> None:
    (failing.parent.parent / "tests").mkdir()
    (failing.parent.parent / "tests" / "test_nothing.py").write_text("def test_ok():\n    pass\n")
    result = _pytest("tests", cwd=failing.parent.parent)
    assert result.returncode == 0, result.stdout
    assert "1 passed" in result.stdout and "bad.rules" not in result.stdout
