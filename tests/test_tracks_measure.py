"""Measurements from resampled tracks: which quantity fills each state, and who is measured."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rulec.api import load
from rulec.tracks.measure import StateError, StateMap, measurements, parse_states, state_map
from rulec.tracks.resample import Grid, Samples

ROOT = Path(__file__).resolve().parent.parent


def test_the_shipped_rulesets_are_filled_by_default() -> None:
    planet = state_map(load(ROOT / "rulesets" / "planet.rules"))
    assert planet == StateMap(("x", "y", "psi", "v"), ("x", "y", "heading", "speed"))
    example1 = state_map(load(ROOT / "rulesets" / "example1.rules"))
    assert example1 == StateMap(("x", "y"), ("x", "y"))


def test_a_state_named_on_the_command_line(tmp_path: Path, base_source: str) -> None:
    f = tmp_path / "w.rules"
    f.write_text(base_source.replace("state x, y", "state x, y, w").replace(
        "der y = 0", "der y = 0\n  der w = 0"), encoding="utf-8")  # fmt: skip
    model = load(f)
    with pytest.raises(StateError) as err:
        state_map(model)
    assert str(err.value) == (
        "the tracks cannot fill the ruleset's state w: a track gives x, y, heading, speed, alt; "
        "map each with --state w=QUANTITY"
    )
    assert state_map(model, parse_states("w=alt")).quantities == ("x", "y", "alt")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("w", "--state: expected STATE=QUANTITY, got 'w'"),
        (
            "w=depth",
            "--state: unknown quantity 'depth' for w; use one of x, y, heading, speed, alt",
        ),
    ],
)
def test_bad_state_options(text: str, message: str) -> None:
    with pytest.raises(StateError) as err:
        parse_states(text)
    assert str(err.value) == message


def test_who_is_measured_in_each_period() -> None:
    nan = math.nan
    n, k, s = 3, 2, 2
    path = np.arange(n * k * (s + 1) * 2, dtype=float).reshape(n, k, s + 1, 2)
    present = np.array([[True, True], [True, False], [True, True]])
    path[~present] = nan
    samples = Samples(
        k0=4,
        present=present,
        path=path,
        heading=np.array([[0.5, 0.6], [0.7, nan], [nan, 0.9]]),
        speed=np.array([[1.0, 2.0], [3.0, nan], [5.0, nan]]),
        alt=np.full((n, k), nan),
    )
    smap = StateMap(("x", "y", "psi", "v"), ("x", "y", "heading", "speed"))
    grid = Grid(100.0, 10.0, s, 8)
    out, skipped = measurements(samples, ["a", "b", "c"], smap, grid, 2.0)
    assert [m.k for m in out] == [4, 5] and [m.t for m in out] == [140.0, 150.0]
    assert [list(m.ids) for m in out] == [["a", "b"], ["a"]]
    assert skipped == {"no heading known": 1, "no speed known": 1}
    first = out[0]
    assert np.array_equal(first.path, path[:2, 0])
    assert np.array_equal(first.pose, [[*path[0, 0, 0], 0.5], [*path[1, 0, 0], 0.7]])
    assert np.array_equal(first.state, [[*path[0, 0, 0], 0.5, 1.0], [*path[1, 0, 0], 0.7, 3.0]])
    assert np.array_equal(first.sigma, [2.0, 2.0])
