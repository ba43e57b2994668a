"""Tests of ``rulec check`` on the shipped rulesets, through the API and the command line.

Every shipped ruleset must check without errors, and without warnings but the detectability
warnings it is known to have; its properties must be proved; Z3 is imported only by the checks
themselves.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rulec.api import check_file
from rulec.cli import main

ROOT = Path(__file__).resolve().parent.parent
RULESETS = sorted((ROOT / "rulesets").glob("*.rules"))


# planet.rules' header: Goal and Fast differ by 4-5.5 m within a period, under the 6 m accuracy
# (intended); Right and Fast come as close when both turn at the maximum rate and only the speed
# differs.
INDISTINGUISHABLE = {
    "example1.rules": set(),
    "planet.rules": {("Goal", "Fast"), ("Right", "Fast")},
    # nested set-valued laws (the header says why): a narrower law flown is explained by a wider
    "colregs.rules": {("Free", "KeepClear"), ("Starboard", "StandOn")},
}


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.name)
def test_a_shipped_ruleset_has_no_errors_or_unexpected_warnings(path: Path) -> None:
    report = check_file(path)
    others = [d for d in report.diagnostics if d.severity != "info"]
    pairs = {tuple(d.counterexample["modes"]) for d in others if d.code == "indistinguishable"}
    assert [d for d in others if d.code != "indistinguishable"] == [], report.to_text()
    assert pairs == INDISTINGUISHABLE.get(path.name, set()), report.to_text()


def test_check_of_every_shipped_ruleset_exits_0_with_its_warnings(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["check", *map(str, RULESETS)]) == 0
    assert "warning[indistinguishable]" in capsys.readouterr().out


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.name)
def test_the_properties_of_a_shipped_ruleset_are_proved_by_induction(path: Path) -> None:
    report = check_file(path)
    proved = [d for d in report.diagnostics if d.code == "property-proved"]
    text = path.read_text()
    assert len(proved) == text.count("\nproperty ")
    assert all("proved by k-induction" in d.message for d in proved)


def test_example1_no_cruise_near_is_proved(capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["check", str(ROOT / "rulesets" / "example1.rules"), "--format", "json"])
    payload = json.loads(capsys.readouterr().out)
    assert status == 0 and payload["ok"] is True
    assert [(f["code"], f["line"]) for f in payload["findings"]] == [("property-proved", 61)]
    assert payload["findings"][0]["message"] == (
        "property `no_cruise_near` holds: proved by k-induction (k = 1)"
    )


def test_check_exits_1_on_a_conflict(capsys: pytest.CaptureFixture[str]) -> None:
    path = ROOT / "tests" / "data" / "check" / "conflict.bad.rules"
    assert main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    assert "error[conflict]" in out and "counterexample, in mode `Idle`:" in out


def test_z3_is_imported_only_by_the_checks() -> None:
    code = (
        "import sys, rulec, rulec.api, rulec.cli, rulec.checker, rulec.automaton\n"
        "assert 'z3' not in sys.modules\n"
        "from rulec.api import check_file\n"
        f"check_file({str(ROOT / 'rulesets' / 'example1.rules')!r})\n"
        "assert 'z3' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
