"""The findings of every valuation of the parameters → one list: one finding per check and place.

A ruleset with agent types is checked once per distinct valuation; a finding they all share must be
printed once, and one that only some share must say which.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import BASE

from rulec.checker import check_model
from rulec.checker.encode import Valuation, valuations
from rulec.checker.report import merge
from rulec.cli import main
from rulec.diagnostics import Diagnostic, Related, Span
from rulec.pipeline import front_end_text

HERE = Span("t.rules", 16, 1, 16, 10)
THERE = Span("t.rules", 17, 1, 17, 10)
TWO_TYPES = BASE + "agent Fast { r = 50 }\nvisibility { sensor range 500 }\n"


def valuation(*agents: str) -> Valuation:
    return Valuation(agents, {}, frozenset(), frozenset())


def finding(message: str, span: Span = HERE, details: tuple[str, ...] = ()) -> Diagnostic:
    related = (Related(THERE, "with this rule"),)
    return Diagnostic("conflict", "error", message, span, None, related, None, details)


def test_a_finding_of_every_valuation_is_listed_once() -> None:
    found = [
        (valuation("default", "Slow"), [finding("rules clash", details=("x = 1",))]),
        (valuation("Fast"), [finding("rules clash", details=("x = 7",))]),
    ]
    assert merge(found, ["default", "Slow", "Fast"]) == [finding("rules clash", details=("x = 1",))]


def test_a_finding_whose_numbers_differ_is_still_one_finding() -> None:
    found = [
        (valuation("default"), [finding("rules clash: at x = 1")]),
        (valuation("Fast", "Slow"), [finding("rules clash, for other values: at x = 7")]),
    ]
    (d,) = merge(found, ["default", "Fast", "Slow"])
    assert d.message == "rules clash: at x = 1"
    assert d.details == (
        "shown for `default`; agent types `Fast` and `Slow`: the same, with other values",
    )


def test_a_finding_of_some_valuations_names_their_agent_types() -> None:
    found = [
        (valuation("default"), [finding("rules clash")]),
        (valuation("Fast"), []),
        (valuation("Slow"), [finding("rules clash"), finding("other", THERE)]),
    ]
    assert [d.message for d in merge(found, ["default", "Fast", "Slow"])] == [
        "rules clash (for agent types `default` and `Slow`)",
        "other (for agent type `Slow`)",
    ]


def test_two_findings_of_one_valuation_at_one_place_stay_two() -> None:
    found = [
        (valuation("default"), [finding("first"), finding("second")]),
        (valuation("Fast"), [finding("first"), finding("second")]),
    ]
    assert [d.message for d in merge(found, ["default", "Fast"])] == ["first", "second"]


def test_a_dead_rule_of_two_agent_types_is_printed_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = TWO_TYPES + "rule Idle -> Go when close and x > 1 and x < 0\n"
    model = front_end_text(src, "t.rules").require_model()
    assert len(valuations(model)) == 2  # `r` differs: each type is checked on its own
    path = tmp_path / "t.rules"
    path.write_text(src)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.count("warning[dead-rule]") == 1
    assert "never holds\n" in out and "agent type" not in out


def test_a_dead_rule_of_one_agent_type_says_which() -> None:
    # `near` (radius r) lies inside `far` (radius 60) only for `Fast` (r = 50)
    src = TWO_TYPES + "region far = disc(radius 60)\nrule Idle -> Go when near and not far\n"
    model = front_end_text(src, "t.rules").require_model()
    dead = [d for d in check_model(model) if d.code == "dead-rule"]
    assert [d.message.rsplit(" (", 1)[-1] for d in dead] == ["for agent type `Fast`)"]
