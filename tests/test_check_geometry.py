"""Tests of rulec.checker.geometry, witness and visibility: shapes, membership, facts, footprints.

Oracles: a table of points on the boundaries (the half-open reading of LANGUAGE.md §3), an
independent atan2 membership, brute force for the smallest enclosing circle, and the closed form of
a disc fitting in a sensor sector.
"""

from __future__ import annotations

import itertools
import math

import pytest
import z3
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from rulec.checker import geometry as geo
from rulec.checker.context import CheckOptions
from rulec.checker.encode import Encoder, num, valuations
from rulec.checker.visibility import enclosing_radius, sensor_fit
from rulec.checker.witness import Cover, Geometry
from rulec.diagnostics import Span
from rulec.expr import Num
from rulec.model.ir import Box, Model, Region, Sector
from rulec.pipeline import front_end_text

SPAN = Span("t", 1, 1, 1, 2)
BASE = """ruleset g
param r = 10
period 1.0
accuracy 1.0
state x
input u in {0}
pose x, 0 heading 0
dynamics {
  der x = 0
}
region A = disc(radius r)
region B = disc(radius 2 * r)
region C = sector(range 0 .. 2 * r, bearing 0 .. 180)
region D = sector(range 0 .. 2 * r, bearing 180 .. 360)
mode M initial { u = 0 }
"""


@pytest.fixture(scope="module")
def model() -> Model:
    return front_end_text(BASE, "g.rules").require_model()


def sector(r0: float, r1: float, b0: float, b1: float) -> Region:
    return Region("S", 0, Sector(Num(SPAN, r0), Num(SPAN, r1), Num(SPAN, b0), Num(SPAN, b1)), SPAN)


def box(a0: float, a1: float, l0: float, l1: float) -> Region:
    return Region("X", 0, Box(Num(SPAN, a0), Num(SPAN, a1), Num(SPAN, l0), Num(SPAN, l1)), SPAN)


def z3_member(model: Model, region: Region, p: tuple[float, float], margin: float = 0.0) -> bool:
    enc = Encoder(model, valuations(model)[0])
    term = geo.member(enc, region, num(p[0]), num(p[1]), margin)
    return bool(z3.is_true(z3.simplify(term)))


@pytest.mark.parametrize(
    ("b0", "b1", "want"),
    [
        (0, 90, (0, 90)),
        (315, 45, (315, 90)),
        (270, 360, (270, 90)),
        (0, 360, (0, 360)),
        (45, 45, (45, 0)),
        (-45, 45, (315, 90)),
        (90, 720, (90, 360)),
        (350, 10, (350, 20)),
    ],
)
def test_bearing_intervals(b0: float, b1: float, want: tuple[float, float]) -> None:
    assert geo.bearing_interval(b0, b1) == want


BOUNDARY = [
    # (shape, point, inside): the half-open reading, and the origin's bearing 0
    (sector(0, 10, 0, 90), (0, 0), True),
    (sector(0, 10, 90, 180), (0, 0), False),
    (sector(0, 10, 315, 45), (0, 0), True),
    (sector(1, 10, 315, 45), (0, 0), False),
    (sector(0, 10, 0, 90), (5, 0), True),
    (sector(0, 10, 0, 90), (0, 5), False),
    (sector(0, 10, 90, 180), (0, 5), True),
    (sector(0, 10, 270, 360), (5, 0), False),
    (sector(0, 10, 315, 45), (5, 0), True),
    (sector(0, 10, 270, 90), (0, -5), True),
    (sector(0, 10, 270, 90), (0, 5), False),
    (sector(0, 10, 0, 360), (-10, 0), False),
    (sector(0, 10, 0, 360), (-9.99, 0), True),
    (sector(5, 10, 0, 360), (-5, 0), True),
    (sector(0, 10, 180, 270), (-5, 0), True),
    (sector(0, 10, 90, 270), (-3, -3), True),
    (box(0, 10, -5, 5), (0, -5), True),
    (box(0, 10, -5, 5), (10, 0), False),
    (box(0, 10, -5, 5), (5, 5), False),
]


@pytest.mark.parametrize(("region", "point", "inside"), BOUNDARY)
def test_membership_on_boundaries(
    model: Model, region: Region, point: tuple[float, float], inside: bool
) -> None:
    shape = geo.numeric_shape(region.shape, {})
    assert geo.contains(shape, point) == inside
    assert z3_member(model, region, point) == inside


def independent(r0: float, r1: float, b0: float, b1: float, p: tuple[float, float]) -> bool:
    bearing = math.degrees(math.atan2(p[1], p[0])) % 360
    width = 360 if b1 - b0 >= 360 else (b1 - b0) % 360
    return r0 <= math.hypot(*p) < r1 and (width >= 360 or (bearing - b0) % 360 < width)


bearings = st.integers(-24, 48).map(lambda k: 15.0 * k)
coords = st.integers(-30, 30).map(float)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 10), st.integers(1, 25), bearings, bearings, coords, coords)
def test_z3_and_numeric_membership_agree_with_atan2(
    model: Model, r0: int, r1: int, b0: float, b1: float, a: float, left: float
) -> None:
    assume(b0 != b1)
    region = sector(r0, r1, b0, b1)
    shape = geo.numeric_shape(region.shape, {})
    p = (a, left)
    assume(geo.robustly(shape, p, True) or geo.robustly(shape, p, False))
    want = independent(r0, r1, b0, b1, p)
    assert geo.contains(shape, p) == want
    assert z3_member(model, region, p) == want


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10), st.integers(1, 25), bearings, bearings)
def test_margins_shrink_and_grow_the_shape(
    model: Model, r0: int, r1: int, b0: float, b1: float
) -> None:
    enc = Encoder(model, valuations(model)[0])
    region = sector(r0, r1, b0, b1)
    a, left = z3.Reals("a l")
    solver = z3.Solver()
    shrunk, exact, grown = (geo.member(enc, region, a, left, m) for m in (0.5, 0.0, -0.5))
    assert solver.check(z3.And(shrunk, z3.Not(exact))) == z3.unsat
    assert solver.check(z3.And(exact, z3.Not(grown))) == z3.unsat


bounds = st.tuples(st.integers(0, 10), st.integers(1, 25), bearings, bearings)


@settings(max_examples=80, deadline=None)
@given(bounds, bounds)
@example((0, 1, 285.0, 300.0), (0, 1, 120.0, 300.0))  # a shared edge: one ray, one line
def test_closed_form_containment_agrees_with_z3(
    model: Model, first: tuple[int, int, float, float], second: tuple[int, int, float, float]
) -> None:
    s, t = sector(*first), sector(*second)
    ns, nt = geo.numeric_shape(s.shape, {}), geo.numeric_shape(t.shape, {})
    assume(geo.empty_reason(ns) is None and geo.empty_reason(nt) is None)
    enc = Encoder(model, valuations(model)[0])
    a, left = z3.Reals("a l")
    outside = z3.And(geo.member(enc, s, a, left), z3.Not(geo.member(enc, t, a, left)))
    assert geo.contained(ns, nt) == (z3.Solver().check(outside) == z3.unsat)


def test_samples_lie_robustly_inside() -> None:
    for shape in [
        geo.NumSector(0, 10, 0, 360),
        geo.NumSector(5, 6, 350, 20),
        geo.NumBox(0, 1, -1, 0),
    ]:
        assert all(geo.robustly(shape, p, True) for p in geo.samples(shape))


def test_region_facts_of_nested_discs_and_half_discs(model: Model) -> None:
    g = Geometry(model, valuations(model)[0], 2000)
    facts = g.initial_facts(["A", "B", "C", "D"])
    assert {(f.region, f.by) for f in facts} == {("A", ("B",)), ("C", ("B",)), ("D", ("B",))}


def test_a_witness_avoids_the_empty_regions_or_names_what_covers_it(model: Model) -> None:
    g = Geometry(model, valuations(model)[0], 2000)
    values = model.values()
    point = g.witness("B", ["A", "C"], values)
    assert isinstance(point, tuple)
    shapes = g.shapes_at(values)
    assert geo.region_contains(shapes["B"], point)
    assert not geo.region_contains(shapes["A"], point)
    assert not geo.region_contains(shapes["C"], point)
    cover = g.witness("B", ["A", "C", "D"], values)
    assert isinstance(cover, Cover) and set(cover.by) == {"C", "D"}


# --- footprints ---------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(coords, coords), min_size=1, max_size=9))
def test_enclosing_radius_is_the_smallest_circle(points: list[tuple[float, float]]) -> None:
    def covers(c: tuple[float, float], r: float) -> bool:
        return all(math.dist(c, p) <= r * (1 + 1e-9) + 1e-9 for p in points)

    candidates = [(p, 0.0) for p in points]
    for p, q in itertools.combinations(points, 2):
        candidates.append((((p[0] + q[0]) / 2, (p[1] + q[1]) / 2), math.dist(p, q) / 2))
    for p, q, s in itertools.combinations(points, 3):
        d = 2 * (p[0] * (q[1] - s[1]) + q[0] * (s[1] - p[1]) + s[0] * (p[1] - q[1]))
        if d:
            sq = [x * x + y * y for x, y in (p, q, s)]
            ux = (sq[0] * (q[1] - s[1]) + sq[1] * (s[1] - p[1]) + sq[2] * (p[1] - q[1])) / d
            uy = (sq[0] * (s[0] - q[0]) + sq[1] * (p[0] - s[0]) + sq[2] * (q[0] - p[0])) / d
            candidates.append(((ux, uy), math.dist((ux, uy), p)))
    best = min(r for c, r in candidates if covers(c, r))
    assert enclosing_radius(points) == pytest.approx(best, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("fov", [8.0, 12.0, 14.0, 30.0, 100.0, 200.0])
def test_a_disc_fits_a_sensor_sector_exactly_when_the_closed_form_says(fov: float) -> None:
    rho, reach = 100.0, 1000.0
    fits = rho / math.sin(math.radians(fov) / 2) + rho <= reach or fov >= 180
    disc = geo.NumSector(0, rho, 0, 360)
    found = sensor_fit(disc, reach, math.radians(fov), CheckOptions())
    assert found.status == ("fits" if fits else "no")
