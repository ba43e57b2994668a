"""rulec.runtime.geometry: membership, boundary distances, max distances, field-of-view sampling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.runtime import geometry as g
from rulec.runtime.numeric import wrap

SHAPES = [
    ("sector", (0.0, 300.0, 0.0, 90.0)),
    ("sector", (100.0, 300.0, 315.0, 45.0)),
    ("sector", (50.0, 200.0, 0.0, 360.0)),
    ("sector", (0.0, 150.0, 30.0, 250.0)),
    ("disc", (120.0,)),
    ("box", (-20.0, 80.0, -10.0, 40.0)),
]
coord = st.floats(-500, 500, allow_nan=False)


def fn(kind: str, family: str):  # type: ignore[no-untyped-def]
    return getattr(g, f"{kind}_{family}")


def test_bearing_intervals_are_half_open_and_wrap() -> None:
    pts = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [-1.0, 0.0], [1.0, -1.0]])
    assert g.sector_contains(pts, 0, 2, 0, 90).tolist() == [True, False, False, False, False]
    assert g.sector_contains(pts, 0, 2, 270, 360).tolist() == [False, False, True, False, True]
    assert g.sector_contains(pts, 0, 2, 315, 45).tolist() == [True, False, False, False, True]
    assert g.sector_contains(pts, 0, 2, 0, 360).all()


@pytest.mark.parametrize(("kind", "args"), SHAPES)
@settings(max_examples=200, deadline=None)
@given(a=coord, b=coord)
def test_boundary_distance_separates_inside_from_outside(kind, args, a, b) -> None:  # type: ignore[no-untyped-def]
    p = np.array([a, b])
    d = float(fn(kind, "boundary_distance")(p, *args))
    inside = bool(fn(kind, "contains")(p, *args))
    if d < 1e-9 * (1 + abs(a) + abs(b)):
        return  # on the boundary up to rounding: membership is decided by rounding
    for ang in np.linspace(0, 2 * np.pi, 16, endpoint=False):
        q = p + 0.999 * d * np.array([np.cos(ang), np.sin(ang)])
        assert bool(fn(kind, "contains")(q, *args)) == inside


@pytest.mark.parametrize(("kind", "args"), SHAPES)
@settings(max_examples=200, deadline=None)
@given(a=coord, b=coord)
def test_max_distance_bounds_every_point_and_is_tight(kind, args, a, b) -> None:  # type: ignore[no-untyped-def]
    o = np.array([a, b])
    far = float(fn(kind, "max_distance")(o, *args))
    pts, _ = fn(kind, "boundary")(*args)
    d = np.hypot(*(pts - o).T)
    assert d.max() <= far + 1e-9
    assert d.max() >= far - 2.0  # the samples come close to the farthest point


@pytest.mark.parametrize(("kind", "args"), SHAPES)
@settings(max_examples=100, deadline=None)
@given(a=coord, b=coord, heading=st.floats(-4, 4), fov=st.floats(0.1, 6.2))
def test_inside_fov_never_claims_a_point_outside(kind, args, a, b, heading, fov) -> None:  # type: ignore[no-untyped-def]
    o = np.array([a, b])
    pts, gaps = fn(kind, "boundary")(*args)
    if not g.inside_fov(pts, gaps, o, heading, 700.0, fov):
        return
    rng = np.random.default_rng(0)
    cand = rng.uniform(-400, 400, (4000, 2))
    cand = cand[fn(kind, "contains")(cand, *args)]
    v = cand - o
    off = np.abs(wrap(np.arctan2(v[:, 1], v[:, 0]) - heading))
    assert np.all(np.hypot(v[:, 0], v[:, 1]) <= 700.0) and np.all(off <= fov / 2 + 1e-12)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True) | st.floats(-720, 720), max_size=40))
def test_mod360_is_the_floored_remainder_bit_for_bit(values: list[float]) -> None:
    """The select that bearings and spans take for ``% 360.0`` gives numpy's remainder bit for
    bit, −0 to +0 and NaN included (oracle: ``d % 360.0``). Mutant killed: ``d`` for ``d + 0.0``
    (−0 kept)."""
    d = np.array([*values, 0.0, -0.0, -1e-300, 359.99999999999994, -360.0, 720.0], dtype=float)
    with np.errstate(invalid="ignore"):
        want = d % 360.0
    got = g._mod360(d)
    nan = np.isnan(want)
    assert np.array_equal(np.isnan(got), nan)
    assert np.array_equal(got[~nan].view(np.int64), want[~nan].view(np.int64))


@settings(max_examples=200, deadline=None)
@given(a=coord, b=coord, r1=st.floats(1, 600), b0=st.floats(-400, 400), sweep=st.floats(0, 400))
def test_a_sector_from_the_centre_has_the_max_distances_of_its_four_corners(
    a: float, b: float, r1: float, b0: float, sweep: float
) -> None:
    """A sector whose inner radius is the number 0 (its inner corners the centre, taken once) and
    the same sector with an inner radius array of zeros (the four corners) give the same max
    distance bit for bit."""
    o = np.array([[a, b], [-a, b], [0.0, 0.0]])
    once = g.sector_max_distance(o, 0.0, r1, b0, b0 + sweep)
    four = g.sector_max_distance(o, np.zeros(3), r1, b0, b0 + sweep)
    assert np.array_equal(once.view(np.int64), four.view(np.int64))
