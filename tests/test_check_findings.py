"""Tests of rulec.checker: the table of bad rulesets and their good twins in tests/data/check.

Each ``NAME.bad.rules`` marks the findings it must produce with ``# expect: CODE[, CODE]`` on their
line: the checker must report exactly those errors and warnings. Each ``NAME.good.rules``, a near
twin, must report no error and no warning. Then the whole messages of some findings, and their
counterexamples checked against an independent reading of the geometry and the interpreter.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import pytest

from rulec.api import CheckReport, check_file
from rulec.diagnostics import Diagnostic
from rulec.model import evaluate as ev
from rulec.pipeline import front_end

DATA = Path(__file__).parent / "data" / "check"
BAD = sorted(DATA.glob("*.bad.rules"))
GOOD = sorted(DATA.glob("*.good.rules"))
CODES = {
    "conflict",
    "redundant",
    "dead-rule",
    "empty-region",
    "input-domain",
    "unreachable-mode",
    "chattering",
    "unmonitorable",
    "property-violated",
    "solver-unknown",
    "indistinguishable",
    "costly-prediction",
}
EXPECT = re.compile(r"#\s*expect:\s*([a-z, -]+)$")


def expected(path: Path) -> set[tuple[str, int]]:
    """The (code, line) pairs a bad ruleset marks."""
    out = set()
    for n, line in enumerate(path.read_text().splitlines(), 1):
        m = EXPECT.search(line)
        if m:
            out |= {(code.strip(), n) for code in m.group(1).split(",")}
    return out


def findings(report: CheckReport) -> set[tuple[str, int]]:
    """The (code, line) pairs of a report's errors and warnings."""
    return {
        (d.code, d.span.line if d.span else 0)
        for d in report.diagnostics
        if d.severity in ("error", "warning")
    }


def one(path: Path, code: str) -> Diagnostic:
    """The first finding of a code in a ruleset of the table (by line), the only one but for
    unreachable-mode."""
    found = sorted(
        (d for d in check_file(path).diagnostics if d.code == code),
        key=lambda d: d.span.line if d.span else 0,
    )
    found = found[:1] if code == "unreachable-mode" else found
    assert len(found) == 1, found
    return found[0]


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.name)
def test_bad_ruleset_reports_exactly_what_it_marks(path: Path) -> None:
    report = check_file(path)
    assert findings(report) == expected(path), report.to_text()


@pytest.mark.parametrize("path", GOOD, ids=lambda p: p.name)
def test_good_twin_reports_no_error_or_warning(path: Path) -> None:
    report = check_file(path)
    assert findings(report) == set(), report.to_text()


def test_every_finding_code_has_a_bad_ruleset_and_a_good_twin() -> None:
    marked = {code for path in BAD for code, _ in expected(path)}
    assert marked >= CODES
    twins = {p.name.replace(".bad.", ".good.") for p in BAD}
    assert twins == {p.name for p in GOOD}


def test_the_table_rulesets_pass_the_static_checks() -> None:
    for path in [*BAD, *GOOD]:
        fe = front_end(path)
        assert fe.ok, [d.message for d in fe.diagnostics]


# --- whole messages -----------------------------------------------------------------------------

MESSAGES = [
    (
        "conflict.bad.rules",
        "conflict",
        "rules `Idle -> Go` (line 17) and `Idle -> Stop` (line 18) can be enabled together in mode "
        "`Idle`, but lead to different modes; at most one rule out of a mode may be enabled",
    ),
    (
        "conflict-wildcard.bad.rules",
        "conflict",
        "rules `Idle -> Go` (line 16) and `* -> Stop` (line 17) can be enabled together in mode "
        "`Idle`, but lead to different modes; at most one rule out of a mode may be enabled",
    ),
    (
        "conflict-parameters.bad.rules",
        "conflict",
        "rules `M -> N` (line 17) and `M -> P` (line 18) can be enabled together in mode `M`, but "
        "lead to different modes, for parameter values the `require` constraints allow (not the "
        "defaults); at most one rule out of a mode may be enabled",
    ),
    (
        "redundant.bad.rules",
        "redundant",
        "rules `Idle -> Go` (line 15) and `Idle -> Go` (line 16) both lead to `Go` in mode "
        "`Idle` and can be enabled together: their guards overlap",
    ),
    (
        "dead-rule.bad.rules",
        "dead-rule",
        "rule `Idle -> Go` can never fire: its guard `inner and not outer` never holds, given the "
        "region geometry: `inner` lies inside `outer`",
    ),
    (
        "dead-rule-state.bad.rules",
        "dead-rule",
        "rule `Go -> Stop` can never fire: its guard `near and speed > 10 and x < 4` never holds",
    ),
    (
        "unreachable-mode.bad.rules",
        "unreachable-mode",
        "mode `Lost` is unreachable: no run from the initial mode `Idle` enters it",
    ),
    (
        "chattering.bad.rules",
        "chattering",
        "rules `Idle -> Go` (line 15), `Go -> Idle` (line 16) form the cycle Idle → Go → Idle, and "
        "one situation enables all of them: while it lasts, the agent switches mode every period",
    ),
    (
        "empty-region.bad.rules",
        "empty-region",
        "region `ring` contains no point: the range 200 .. 100 contains no distance",
    ),
    (
        "empty-region-agent.bad.rules",
        "empty-region",
        "region `front` contains no point for agent type `Small`: `ahead 150 .. 100` is empty",
    ),
    (
        "input-domain.bad.rules",
        "input-domain",
        "mode `Go` can set input `u` to `clip(x, 0, 1)` = 0.5 (when x = 0.5), outside its domain "
        "{0, 1}",
    ),
    (
        "unmonitorable.bad.rules",
        "unmonitorable",
        "region `back` is in no `sees` list of the visibility table, so no observer can measure it "
        "and its sub-event is never known exactly",
    ),
    (
        "unmonitorable-sensor.bad.rules",
        "unmonitorable",
        "region `quarter` cannot be measured wholly by any observer: it needs a sensor range of at "
        "least 141.421 (the radius of its smallest enclosing circle), and the largest is 120",
    ),
    (
        "property-violated.bad.rules",
        "property-violated",
        "property `never_go` is violated at step 0 of the run below",
    ),
    (
        "property-violated.good.rules",
        "property-proved",
        "property `go_when_near` holds: proved by k-induction (k = 1)",
    ),
]


@pytest.mark.parametrize(("name", "code", "message"), MESSAGES, ids=lambda x: str(x)[:24])
def test_message(name: str, code: str, message: str) -> None:
    assert one(DATA / name, code).message == message


def test_a_conflict_points_at_both_rules_and_says_how_to_fix_it() -> None:
    d = one(DATA / "conflict.bad.rules", "conflict")
    assert d.span is not None and d.span.line == 18
    assert [r.span.line for r in d.related] == [17]
    assert d.hint == (
        "make the guards exclusive, e.g. add `and not (near)` to this rule if the rule of line 17 "
        "should win (it is the one that fires now)"
    )


def test_a_conflict_at_other_parameter_values_says_which() -> None:
    d = one(DATA / "conflict-parameters.bad.rules", "conflict")
    assert d.counterexample is not None and d.counterexample["params"]["a"] > 10
    assert d.details[-1].startswith("  with a = ")
    assert d.details[-1].endswith("the `require` constraints allow these values (defaults: a = 5)")


def test_a_subsumed_rule_is_named_for_deletion(tmp_path: Path) -> None:
    text = (DATA / "redundant.bad.rules").read_text().replace("x > 3", "near and x > 3")
    path = tmp_path / "subsumed.rules"
    path.write_text(text)
    d = one(path, "redundant")
    assert d.message.endswith(
        "the rule of line 16 is subsumed: whenever its guard holds, so does the guard of line 15"
    )
    assert d.hint == "delete the rule of line 16"


# --- counterexamples ----------------------------------------------------------------------------


def inside(shape: dict[str, float], p: tuple[float, float]) -> bool:
    """An independent reading of sector membership: radius, then bearing by atan2 in degrees."""
    r = math.hypot(*p)
    bearing = math.degrees(math.atan2(p[1], p[0])) % 360
    width = (shape["b1"] - shape["b0"]) % 360 or 360
    return shape["r0"] <= r < shape["r1"] and (bearing - shape["b0"]) % 360 < width


def test_a_conflict_counterexample_is_real() -> None:
    d = one(DATA / "conflict.bad.rules", "conflict")
    cx: dict[str, Any] = json.loads(json.dumps(d.counterexample))
    shapes = {
        "near": {"r0": 0, "r1": 100, "b0": 0, "b1": 360},
        "front": {"r0": 0, "r1": 200, "b0": 315, "b1": 45},
    }
    points = [(w["ahead"], w["left"]) for w in cx["witnesses"].values()]
    assert cx["mode"] == "Idle" and cx["rules"] == [17, 18]
    for region, shape in shapes.items():
        assert cx["subevents"][region] == any(inside(shape, p) for p in points)
    model = front_end(DATA / "conflict.bad.rules").require_model()
    assert ev.enabled_rules(model, "Idle", cx["subevents"], cx["state"]) == [0, 1]


def test_a_conflict_prints_its_counterexample_as_a_table() -> None:
    d = one(DATA / "conflict.bad.rules", "conflict")
    assert d.details == (
        "counterexample, in mode `Idle`:",
        "  occupied  ahead  left",
        "  front     100    0",
        "  near      50     0",
        "  every other region is empty",
    )


def test_a_violated_property_comes_with_the_run_that_violates_it() -> None:
    d = one(DATA / "property-violated.bad.rules", "property-violated")
    cx: dict[str, Any] = json.loads(json.dumps(d.counterexample))
    model = front_end(DATA / "property-violated.bad.rules").require_model()
    mode = model.initial_mode
    for step in cx["steps"]:
        mode = ev.step(model, mode, step["subevents"], step["state"])
        assert step["mode"] == mode
    assert cx["steps"][cx["violated_at"]]["mode"] == "Go"
    assert d.details == (
        "run from the initial mode:",
        "  step  mode  occupied",
        "  -1    Idle",
        "  0     Go    near <- violated",
    )


def test_a_chattering_situation_keeps_the_cycle_going() -> None:
    d = one(DATA / "chattering-three.bad.rules", "chattering")
    cx: dict[str, Any] = json.loads(json.dumps(d.counterexample))
    model = front_end(DATA / "chattering-three.bad.rules").require_model()
    cycle = cx["cycle"]
    assert cycle == ["Idle", "Go", "Stop"]
    for a, b in zip(cycle, cycle[1:] + cycle[:1], strict=True):
        assert ev.step(model, a, cx["subevents"], cx["state"]) == b


def test_an_input_domain_counterexample_leaves_the_domain() -> None:
    d = one(DATA / "input-domain.bad.rules", "input-domain")
    model = front_end(DATA / "input-domain.bad.rules").require_model()
    assert d.counterexample is not None
    value = ev.decode(model, "Go", d.counterexample["state"])["u"]
    assert value not in (0.0, 1.0) and value == d.counterexample["value"]


def test_findings_are_json_as_the_contract_says() -> None:
    for path in BAD:
        payload = json.loads(json.dumps(check_file(path).to_json()))
        for f in payload["findings"]:
            assert {"code", "severity", "message", "file", "line", "column"} <= f.keys()
