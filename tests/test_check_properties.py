"""Tests of rulec.checker.properties: k-induction, bounded claims, and honesty about the unprovable.

A chain of modes M0 → M1 → … → M6, one step per period while ``go`` holds, lets a violation sit at a
chosen depth: with a bounded model checking depth below it the finding must say "bounded" (an info,
never a proof by induction); with the default depths it is found, with its run.
"""

from __future__ import annotations

from typing import Any

import pytest

from rulec.checker import check_model
from rulec.checker.context import CheckOptions
from rulec.diagnostics import Diagnostic
from rulec.model import evaluate as ev
from rulec.pipeline import front_end_text

CHAIN = 7
HEADER = """ruleset chain
param r = 10
period 1.0
accuracy 1.0
state x
input u in {0, 1}
pose x, 0 heading 0
dynamics {
  der x = u
}
region near = disc(radius r)
event go = near
"""


def chain(prop: str, extra: str = "") -> str:
    modes = [f"mode M{i}{' initial' if i == 0 else ''} {{ u = 0 }}" for i in range(CHAIN)]
    rules = [f"rule M{i} -> M{i + 1} when go" for i in range(CHAIN - 1)]
    return HEADER + extra + "\n".join([*modes, *rules, f"property p: always {prop}"]) + "\n"


def verdict(text: str, options: CheckOptions | None = None) -> Diagnostic:
    model = front_end_text(text, "chain.rules").require_model()
    found = [
        d
        for d in check_model(model, options)
        if d.code.startswith(("property", "solver", "internal"))
    ]
    assert len(found) == 1, found
    return found[0]


def test_a_deep_violation_beyond_the_bound_is_only_a_bounded_claim() -> None:
    options = CheckOptions(induction_depth=2, bmc_depth=3)
    d = verdict(chain("(not in M6)"), options)
    assert (d.code, d.severity) == ("property-proved", "info")
    assert d.message == (
        "property `p` is: bounded to depth 3: no run violates it within 4 steps, but k-induction "
        "(up to k = 2) did not prove it, so this is not a proof"
    )
    assert "k-induction (k =" not in d.message


def test_the_deep_violation_is_found_with_enough_depth() -> None:
    d = verdict(chain("(not in M6)"))
    assert d.code == "property-violated"
    assert d.message == "property `p` is violated at step 5 of the run below"
    cx: dict[str, Any] = dict(d.counterexample or {})
    assert [s["mode"] for s in cx["steps"]] == [f"M{i}" for i in range(1, CHAIN)]
    assert all(s["events"]["go"] for s in cx["steps"])
    assert d.details[-1].split() == ["5", "M6", "true", "near", "<-", "violated"]


def test_a_true_property_needing_deeper_induction_is_proved_with_its_k() -> None:
    # M6 is only reached after M5: "in M6 implies not next(in M0)" holds (M6 has no rules out).
    d = verdict(chain("(in M6 implies next(in M6))"))
    assert d.code == "property-proved"
    assert d.message.startswith("property `p` holds: proved by k-induction (k = ")


@pytest.mark.parametrize(
    "event",
    [
        "sin(x) ^ 2 + cos(x) ^ 2 > 1.5",  # true of no x, but sin and cos are only bounded
        "wrap(x) > 3.14159266",  # never, as pi < 3.14159266, but Z3 bounds pi by 3.1415927
    ],
)
def test_a_property_z3_cannot_prove_is_solver_unknown_never_proved(event: str) -> None:
    d = verdict(chain("(not odd)", f"event odd = {event}\n"))
    assert d.code == "solver-unknown"
    assert d.message.startswith("Z3 could not decide whether property `p` holds at step 0")


def test_a_bound_of_an_approximated_function_is_a_real_proof() -> None:
    d = verdict(chain("(not odd)", "event odd = wrap(x) > 3.15 or sin(x) < -1\n"))
    assert d.message == "property `p` holds: proved by k-induction (k = 1)"


def test_a_bounded_or_unknown_claim_is_never_reported_as_a_proof() -> None:
    options = CheckOptions(induction_depth=1, bmc_depth=2)
    for prop in ["(not in M6)", "(not in M5)", "(in M4 implies next(in M5))"]:
        d = verdict(chain(prop), options)
        assert d.code in ("property-proved", "solver-unknown", "property-violated")
        if d.code == "property-proved":
            assert "not a proof" in d.message


def test_a_violation_found_through_an_approximation_is_confirmed_by_the_interpreter() -> None:
    text = chain("(not odd)", "event odd = sin(x) > 0.5\n")
    d = verdict(text)
    assert d.code == "property-violated"
    model = front_end_text(text, "chain.rules").require_model()
    step = (d.counterexample or {})["steps"][0]
    assert ev.events(model, step["subevents"], step["state"])["odd"]


def test_example1_no_cruise_near_is_proved_by_induction() -> None:
    from pathlib import Path

    from rulec.api import check_file

    path = Path(__file__).resolve().parent.parent / "rulesets" / "example1.rules"
    found = [d for d in check_file(path).diagnostics if d.code == "property-proved"]
    assert [d.message for d in found] == [
        "property `no_cruise_near` holds: proved by k-induction (k = 1)"
    ]


# --- staying in a mode is a step: the induction's state is the mode a step starts from ----------

BLOCKED = """ruleset false_proof
param d = 10
period 1.0
accuracy 1.0
state x
input u in {0, 1}
pose x, 0 heading 0
dynamics { der x = u }
region NEAR = disc(radius d)
region FAR = sector(range d .. 2 * d, bearing 0 .. 360)
event blocked = NEAR
mode A initial { u = 1 }
mode B { u = 1 }
mode S { u = 0 }
rule A -> S when blocked
rule A -> B when FAR and not NEAR
rule B -> A when not NEAR and not FAR
"""


def test_a_mode_that_stays_while_blocked_violates_the_property_in_two_periods() -> None:
    d = verdict(BLOCKED + "property p: always (blocked implies in S)\n")
    assert (d.code, d.message) == (
        "property-violated",
        "property `p` is violated at step 1 of the run below",
    )
    steps = (d.counterexample or {})["steps"]
    assert [(s["mode"], s["events"]["blocked"]) for s in steps] == [("B", False), ("B", True)]
    assert [line.split()[:3] for line in d.details[-2:]] == [
        ["0", "B", "false"],
        ["1", "B", "true"],
    ]


@pytest.mark.parametrize(
    ("extra", "prop", "expected"),
    [
        ("", "(blocked implies (in S or in B))", "proved"),
        ("rule B -> S when blocked\n", "(blocked implies in S)", "proved"),
        ("rule * -> S when blocked\n", "(blocked implies in S)", "proved"),
        ("", "(in B implies next(in B or in A))", "proved"),
        ("", "(in B implies next(in A))", "step 0"),  # B may stay B
        ("", "(in S implies blocked)", "step 1"),  # S stays S when the sky clears
        ("", "(blocked implies next(in S))", "step 1"),  # from A it holds; in B, B stays B
    ],
)
def test_near_twins_of_the_stay(extra: str, prop: str, expected: str) -> None:
    d = verdict(BLOCKED + extra + f"property p: always {prop}\n")
    if expected == "proved":
        assert d.message.startswith("property `p` holds: proved by k-induction"), d.message
    else:
        assert d.message == f"property `p` is violated at {expected} of the run below"


def test_the_printed_events_are_those_of_the_printed_sub_events() -> None:
    # `wide` is read by neither the rules nor the property: Z3 leaves it free, the run must not.
    text = """ruleset wide
period 1.0
accuracy 1.0
state x
input u in {0}
pose x, 0 heading 0
dynamics { der x = 0 }
region FRONT = sector(range 0 .. 10, bearing 270 .. 90)
region FRONT_WIDE = sector(range 0 .. 20, bearing 270 .. 90)
event near = FRONT
event wide = FRONT_WIDE
mode A initial { u = 0 }
mode B { u = 0 }
mode S { u = 0 }
rule A -> B when near
rule B -> A when not near
property p: always (near implies in S)
"""
    d = verdict(text)
    step = (d.counterexample or {})["steps"][0]
    assert step["subevents"] == {"FRONT": True, "FRONT_WIDE": True}
    assert step["events"] == {"near": True, "wide": True}
    assert d.details[-1].split()[:4] == ["0", "B", "true", "true"]


def test_a_witness_the_monitor_does_not_replay_is_an_internal_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from rulec.checker import replay

    monkeypatch.setattr(replay, "delta", lambda model, mode, env: "A")  # a wrong δ
    d = verdict(BLOCKED + "property p: always (blocked implies in S)\n")
    assert (d.code, d.severity) == ("internal-error", "error")
    assert d.message == (
        "the checker found a run that violates property `p`, but its witness does not replay: at "
        "step `@b0` in mode `A` the interpreter goes to `A`, the monitor to `B`; no witness is "
        "printed"
    )


def test_a_run_that_does_not_violate_the_property_is_an_internal_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from rulec.checker import properties

    monkeypatch.setattr(properties, "value", lambda *args: True)  # the replay sees no violation
    d = verdict(BLOCKED + "property p: always (blocked implies in S)\n")
    assert d.code == "internal-error"
    assert "the replayed run satisfies the property at step 1" in d.message


NUMBERS = """ruleset numbers
period 1.0
accuracy 1.0
state x
input u in {0}
pose x, 0 heading 0
dynamics { der x = 0 }
region Near = disc(radius 10)
region Ring = sector(range 10 .. 20, bearing 0 .. 360)
event never = sin(x) > 0.9 and cos(x) > 0.9
mode A initial { u = 0 }
mode B { u = 0 }
"""


@pytest.mark.parametrize(
    ("rules", "prop", "expected"),
    [
        ("rule A -> B when Near\n", "(1 if in A else 0) > 0", "step 0"),
        ("rule A -> B when Near and Ring\n", "(1 if in A or Near else 0) > 0", "step 1"),
        # `next` inside a number raised a TypeError
        (
            "rule A -> B when Near\nrule B -> A when Ring\n",
            "(1 if next(Near) else 0) > 0",
            "step 0",
        ),
        ("rule A -> B when Near\n", "(2 if in B else 1) > (1 if next(in A) else 2)", "step 0"),
        ("rule A -> B when Near\n", "(1 if in A else 0) + (1 if in B else 0) == 1", "proved"),
    ],
)
def test_modes_and_next_inside_numbers(rules: str, prop: str, expected: str) -> None:
    d = verdict(NUMBERS + rules + f"property p: always {prop}\n")
    if expected == "proved":
        assert d.message.startswith("property `p` holds: proved by k-induction"), d.message
    else:
        assert d.message == f"property `p` is violated at {expected} of the run below", d.message


def test_mode_inside_a_number_on_an_unconfirmed_transition_is_never_a_violation() -> None:
    # The replay read `in A` inside a number as false, confirming a run Z3 only guessed.
    text = NUMBERS + "rule A -> B when never\nproperty p: always (1 if in A else 0) > 0\n"
    found = check_model(front_end_text(text, "n.rules").require_model())
    assert "property-violated" not in {d.code for d in found}
    assert any(d.code == "solver-unknown" and "property `p`" in d.message for d in found)
