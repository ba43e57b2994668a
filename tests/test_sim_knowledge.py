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
