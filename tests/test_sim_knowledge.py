"""Own-state conditions under a noisy position: which are decided exactly at the box's corners."""

from __future__ import annotations

from conftest import BASE

from rulec.pipeline import front_end_text
from rulec.sim.knowledge import Reading, condition_readings


def test_conditions_are_classified_by_how_they_read_the_position() -> None:
    src = BASE.replace(
        "event close = near",
        "let d = abs(x - 5)\nlet lateral = (y - 1) * 0.5 - 2 * x\n"
        "event close = near or d > 0.1 or lateral <= 0 or v > 3 or v * x < 2 or x * x > 1",
    )
    model = front_end_text(src, "t.rules").model
    assert model is not None
    assert condition_readings(model, ("x", "y")) == (
        Reading.OTHER,  # abs(x - 5) > 0.1: not decided by the corners
        Reading.AFFINE,  # (y - 1) * 0.5 - 2 * x <= 0
        Reading.NONE,  # v > 3 reads a parameter only
        Reading.AFFINE,  # v * x < 2: v is a parameter, so affine in x
        Reading.OTHER,  # x * x > 1
    )


def test_lets_are_read_through_every_operator_and_each_once() -> None:
    # A let inside the test of a conditional that is an `and` was never written out (a hang), and a
    # chain of lets each read twice would be exponential if written out.
    chain = "\n".join(f"let l{i} = l{i - 1} + l{i - 1}" for i in range(1, 60))
    src = BASE.replace(
        "event close = near",
        f"let l0 = x\n{chain}\nlet k = 3 * y\n"
        "event close = near or (1 if (v > 0 and l0 > 0) else 0) > 0 or l59 <= 1 or k > v",
    )
    model = front_end_text(src, "t.rules").model
    assert model is not None
    assert condition_readings(model, ("x", "y")) == (
        Reading.OTHER,  # a conditional whose test reads x through l0
        Reading.AFFINE,  # l59 = 2^59 x
        Reading.AFFINE,  # 3 * y > v
    )
