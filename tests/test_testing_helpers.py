"""rulec.testing.Situation: monitor tests written from a situation (examples for users)."""

from __future__ import annotations

from pathlib import Path

import pytest

import rulec
from rulec.testing import Situation

ROOT = Path(__file__).resolve().parent.parent
M = rulec.load_monitor(ROOT / "rulesets" / "example1.rules")


def situation(**kw: object) -> Situation:
    base: dict[str, object] = {"target_state": {"x": 0.0, "y": 0.0}, "modes": ("Cruise",)}
    return Situation(M, **(base | kw))  # type: ignore[arg-type]


def test_an_intruder_ahead_right_is_seen_by_an_observer_behind_right() -> None:
    sit = situation(neighbours=[(100.0, -50.0)], observer=(-400.0, -200.0, 0.0))
    sit.assert_subevents(S1FR=True, S1FL=False, S2FR=False)
    sit.assert_visible(S1FR=True, S2FR=True, S1FL=False, S2FL=False)
    sit.assert_successors({"Left"}, forced={"Left"})
    sit.assert_verdict("cooperative")
    sit.assert_verdict("misbehaving", actual="Cruise")


def test_a_hidden_quadrant_makes_the_verdict_uncertain() -> None:
    # Observer behind right cannot see the front-left quadrant: an intruder might be there.
    sit = situation(neighbours=[], observer=(-400.0, -200.0, 0.0))
    sit.assert_visible(S1FL=False, S1BR=True)
    sit.assert_successors({"Cruise", "Left"}, forced=set())
    sit.assert_verdict("uncertain")  # it stays in Cruise: fine only if S1FL is empty
    sit.assert_verdict("uncertain", actual="Left")  # it turns: fine only if S1FL is occupied


def test_with_full_visibility_a_missed_manoeuvre_is_misbehaviour() -> None:
    sit = situation(neighbours=[(50.0, 60.0)])
    sit.assert_successors({"Left"}, forced={"Left"})
    sit.assert_verdict("misbehaving", actual="Cruise")


def test_assertions_say_what_differs() -> None:
    sit = situation(neighbours=[(100.0, -50.0)])
    with pytest.raises(AssertionError, match=r"sub-events: expected \{'S1FL': True\}"):
        sit.assert_subevents(S1FL=True)
    with pytest.raises(AssertionError, match="verdict: expected cooperative, got misbehaving"):
        sit.assert_verdict("cooperative", actual="Right")
