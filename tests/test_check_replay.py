"""Tests of rulec.checker.replay: every witness is replayed before it is printed.

The shipped bad rulesets' conflict, chattering and property witnesses replay through the reference
interpreter and the generated monitor; a wrong δ, a wrong encoder or a claim the interpreter does
not confirm turns the finding into ``internal-error``, and no witness is printed.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rulec.api import check_file
from rulec.checker import check_model, replay
from rulec.pipeline import front_end_text

DATA = Path(__file__).parent / "data" / "check"
WITNESSED = {
    "conflict.bad.rules": "conflict",
    "conflict-parameters.bad.rules": "conflict",  # replayed at parameter values off the defaults
    "conflict-wildcard.bad.rules": "conflict",
    "conflict-geometry.bad.rules": "conflict",
    "chattering.bad.rules": "chattering",
    "chattering-three.bad.rules": "chattering",
    "property-violated.bad.rules": "property-violated",
}


def codes(name: str) -> list[str]:
    return [d.code for d in check_file(DATA / name).diagnostics]


@pytest.mark.parametrize(("name", "code"), WITNESSED.items())
def test_every_shipped_witness_replays(name: str, code: str) -> None:
    found = codes(name)
    assert code in found and "internal-error" not in found


@pytest.mark.parametrize(("name", "code"), WITNESSED.items())
def test_a_wrong_delta_makes_every_witness_an_internal_error(
    name: str, code: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(replay, "delta", lambda model, mode, env: "nowhere")
    found = codes(name)
    assert "internal-error" in found and code not in found


@pytest.mark.parametrize("name", ["conflict.bad.rules", "chattering.bad.rules"])
def test_a_claim_the_interpreter_does_not_confirm_is_an_internal_error(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(replay, "holds", lambda e, env: False)
    d = next(d for d in check_file(DATA / name).diagnostics if d.code == "internal-error")
    assert "the interpreter does not confirm" in d.message
    assert not d.details and d.counterexample is None


def test_a_monitor_that_encodes_differently_is_an_internal_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    text = (DATA / "property-violated.bad.rules").read_text(encoding="utf-8")
    text = text.replace(
        "rule Idle -> Go when near", "event close = near\nrule Idle -> Go when close"
    )
    real = replay.events_at
    monkeypatch.setattr(
        replay, "events_at", lambda *a, **k: {n: not v for n, v in real(*a, **k).items()}
    )
    found = check_model(front_end_text(text, "p.rules").require_model())
    d = next(d for d in found if d.code == "internal-error")
    assert (
        "at step `@b0` the interpreter and the monitor differ on close = False / True" in d.message
    )


TWO_DISCS = """ruleset discs
period 1.0
accuracy 1.0
state x
input u in {0}
pose x, 0 heading 0
dynamics { der x = 0 }
region Inner = disc(radius 10)
region Outer = disc(radius 20)
mode A initial { u = 0 }
mode B { u = 0 }
rule A -> B when Outer
"""


@pytest.mark.parametrize(
    ("point", "subevents", "why"),
    [
        (
            (15.0, 0.0),
            {"Inner": True, "Outer": True},
            "the witness point of `Inner` lies outside it",
        ),
        (
            (5.0, 0.0),
            {"Inner": False, "Outer": True},
            "lies in `Inner`, which the situation leaves",
        ),
    ],
)
def test_a_witness_point_the_monitor_places_elsewhere_does_not_replay(
    point: tuple[float, float], subevents: dict[str, bool], why: str
) -> None:
    from rulec.checker.context import Situation, Snapshot

    model = front_end_text(TWO_DISCS, "d.rules").require_model()
    region = "Inner" if subevents["Inner"] else "Outer"
    sit = Situation(model.values(), {}, {"": Snapshot(subevents, {"x": 0.0}, {region: point})}, {})
    with pytest.raises(replay.Mismatch, match=why):
        replay.Replayer(model, "default").step(sit, "", "A")
    good = Situation(
        model.values(),
        {},
        {
            "": Snapshot(
                subevents, {"x": 0.0}, {region: (0.0, 0.0) if subevents["Inner"] else (15.0, 0.0)}
            )
        },
        {},
    )
    assert replay.Replayer(model, "default").step(good, "", "A").mode == "B"
