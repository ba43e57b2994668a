"""Geometry: region shapes → numeric shapes, closed-form facts, and Z3 membership constraints.

A point is (ahead, left) in the agent's body frame. Membership, as read here (LANGUAGE.md §3):

- a sector holds p when ``r0 <= |p| < r1`` and its bearing ``atan2(left, ahead)`` in degrees,
  taken in [0, 360), lies in ``[b0, b1)``; the interval runs counter-clockwise from ``b0`` and may
  wrap (``315 .. 45`` is 90 degrees wide); ``b1 - b0 >= 360`` is the full circle; ``b0 == b1`` is
  empty. The origin has bearing 0, as ``atan2(0, 0) = 0``.
- a disc is ``sector(range 0 .. R, bearing 0 .. 360)``; a box holds p when ``a0 <= ahead < a1`` and
  ``l0 <= left < l1``.

Z3 encodes a bearing bound b without trigonometry: the half-plane test of p against the unit vector
(cos b, sin b), computed numerically (exactly at multiples of 90 degrees).

A region with occupant filters is a set of 4-D points (ahead, left, course, up): ``course`` the
occupant's heading relative to the target's in degrees, in [0, 360), ``up`` its height above the
target. A filter is an interval on one of them (a course interval wraps as a bearing interval
does); a quantity a region does not filter is free. So a filtered region is a subset of its shape
(times every course and height), and every fact derived here (emptiness, containment, witness
points) is about these 4-D sets: two regions of one shape and disjoint bands are disjoint, which
gives no fact (two agents may occupy them), and neither contains the other.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import z3

from rulec.checker.encode import Encoder, Term, num
from rulec.expr import Expr
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Box, Disc, Region, Sector, Shape

Point = tuple[float, float]
Point4 = tuple[float, float, float, float]  # ahead, left, course (degrees, [0, 360)), up


@dataclass(frozen=True)
class NumSector:
    """An annular sector with known bounds: radii, start bearing in [0, 360) and width (degrees)."""

    r0: float
    r1: float
    start: float
    width: float


@dataclass(frozen=True)
class NumBox:
    a0: float
    a1: float
    l0: float
    l1: float


NumShape = NumSector | NumBox


def bearing_interval(b0: float, b1: float) -> tuple[float, float]:
    """Bearing bounds in degrees → (start in [0, 360), width in [0, 360])."""
    width = b1 - b0
    if width >= 360:
        return b0 % 360.0, 360.0
    return b0 % 360.0, (width % 360.0 if width != 0 else 0.0)


def numeric_shape(shape: Shape, values: Mapping[str, float]) -> NumShape:
    """A region shape and parameter values → its numeric shape."""

    def v(e: Expr) -> float:
        return float(evaluate(e, Env(values)))

    if isinstance(shape, Disc):
        return NumSector(0.0, v(shape.radius), 0.0, 360.0)
    if isinstance(shape, Sector):
        return NumSector(v(shape.r0), v(shape.r1), *bearing_interval(v(shape.b0), v(shape.b1)))
    return NumBox(v(shape.a0), v(shape.a1), v(shape.l0), v(shape.l1))


@dataclass(frozen=True)
class NumRegion:
    """A region with known bounds: its shape, its band [lo, hi) and its course (start, width)."""

    shape: NumShape
    band: tuple[float, float] | None = None
    course: tuple[float, float] | None = None


def numeric_region(region: Region, values: Mapping[str, float]) -> NumRegion:
    """A region and parameter values → its numeric shape and filters."""

    def v(e: Expr) -> float:
        return float(evaluate(e, Env(values)))

    band, course = region.filter("height"), region.filter("course")
    return NumRegion(
        numeric_shape(region.shape, values),
        None if band is None else (v(band.lo), v(band.hi)),
        None if course is None else bearing_interval(v(course.lo), v(course.hi)),
    )


def in_bearing(bearing: float, start: float, width: float) -> bool:
    """A bearing in degrees lies in the half-open interval [start, start + width) modulo 360."""
    return width >= 360 or (bearing - start) % 360.0 < width


def contains(s: NumShape, p: Point) -> bool:
    """Whether the point lies in the shape (floats, as a runtime would compute it)."""
    a, left = p
    if isinstance(s, NumBox):
        return s.a0 <= a < s.a1 and s.l0 <= left < s.l1
    r = math.hypot(a, left)
    return s.r0 <= r < s.r1 and in_bearing(
        math.degrees(math.atan2(left, a)) % 360.0, s.start, s.width
    )


def region_contains(r: NumRegion, p: Point4) -> bool:
    """Whether the 4-D point lies in the region: in its shape and its filters' intervals."""
    if r.band is not None and not r.band[0] <= p[3] < r.band[1]:
        return False
    if r.course is not None and not in_bearing(p[2] % 360.0, *r.course):
        return False
    return contains(r.shape, (p[0], p[1]))


def region_robustly(r: NumRegion, p: Point4, inside: bool) -> bool:
    """The point and its close neighbours along each axis are all inside (or all outside)."""
    out = [p]
    for axis in range(4):
        d = (1e-4 if axis == 2 else 1e-6) * max(1.0, abs(p[axis]))
        for sign in (1.0, -1.0):
            q = list(p)
            q[axis] += sign * d
            out.append((q[0], q[1], q[2], q[3]))
    return all(region_contains(r, q) == inside for q in out)


def region_empty_reason(r: NumRegion) -> tuple[str, bool] | None:
    """Why a region contains no point (and whether a filter is why), or None."""
    why = empty_reason(r.shape)
    if why is not None:
        return why, False
    if r.band is not None and r.band[1] <= r.band[0]:
        return f"the height band {_g(r.band[0])} .. {_g(r.band[1])} is empty", True
    if r.course is not None and r.course[1] == 0:
        return f"the course interval starting at {_g(r.course[0])} has zero width", True
    return None


def region_contained(s: NumRegion, t: NumRegion) -> bool | None:
    """Closed form of ``s ⊆ t`` for nonempty regions; None where the shapes have none."""
    shapes = contained(s.shape, t.shape)
    if shapes is False:
        return False
    band = t.band is None or (
        s.band is not None and t.band[0] <= s.band[0] and s.band[1] <= t.band[1]
    )
    course = (
        t.course is None
        or t.course[1] >= 360
        or (
            s.course is not None
            and _interval_within(NumSector(0, 1, *s.course), NumSector(0, 1, *t.course))
        )
    )
    if not (band and course):
        return False
    return shapes


def region_samples(r: NumRegion, free: tuple[tuple[float, ...], tuple[float, ...]]) -> list[Point4]:
    """Interior points of a nonempty region; ``free``: the courses and heights to try where the
    region has no filter."""
    courses = (
        free[0]
        if r.course is None
        else tuple((r.course[0] + f * r.course[1]) % 360.0 for f in FILTER_FRACTIONS)
    )
    ups = (
        free[1]
        if r.band is None
        else tuple(r.band[0] + f * (r.band[1] - r.band[0]) for f in FILTER_FRACTIONS)
    )
    return [(a, lf, c, u) for c in courses for u in ups for a, lf in samples(r.shape)]


FILTER_FRACTIONS = (0.5, 0.1, 0.9)


def robustly(s: NumShape, p: Point, inside: bool) -> bool:
    """The point and its four close neighbours are all inside (or all outside) the shape."""
    d = 1e-6 * max(1.0, abs(p[0]), abs(p[1]))
    near = [p, (p[0] + d, p[1]), (p[0] - d, p[1]), (p[0], p[1] + d), (p[0], p[1] - d)]
    return all(contains(s, q) == inside for q in near)


def empty_reason(s: NumShape) -> str | None:
    """Why a numeric shape contains no point, or None when it contains some."""
    if isinstance(s, NumBox):
        if s.a1 <= s.a0:
            return f"`ahead {_g(s.a0)} .. {_g(s.a1)}` is empty"
        if s.l1 <= s.l0:
            return f"`left {_g(s.l0)} .. {_g(s.l1)}` is empty"
        return None
    if s.r1 <= max(s.r0, 0.0):
        return f"the range {_g(s.r0)} .. {_g(s.r1)} contains no distance"
    if s.width == 0:
        return f"the bearing interval starting at {_g(s.start)} has zero width"
    return None


def _g(x: float) -> str:
    return f"{x:g}"


def _interval_within(s: NumSector, t: NumSector) -> bool:
    if t.width >= 360:
        return True
    if s.width >= 360:
        return False
    return (s.start - t.start) % 360.0 + s.width <= t.width


def contained(s: NumShape, t: NumShape) -> bool | None:
    """Closed form of ``s ⊆ t`` for nonempty shapes of one kind; None where it has none."""
    if isinstance(s, NumBox) and isinstance(t, NumBox):
        return t.a0 <= s.a0 and s.a1 <= t.a1 and t.l0 <= s.l0 and s.l1 <= t.l1
    if not (isinstance(s, NumSector) and isinstance(t, NumSector)):
        return None
    radial = (t.r0 <= 0 if s.r0 <= 0 else t.r0 <= s.r0) and s.r1 <= t.r1
    origin = s.r0 <= 0 and in_bearing(0.0, s.start, s.width)
    origin_ok = not origin or (t.r0 <= 0 and in_bearing(0.0, t.start, t.width))
    return radial and _interval_within(s, t) and origin_ok


FRACTIONS = (0.5, 0.25, 0.75, 0.1, 0.9, 0.02, 0.98)
AROUND = (0.0, 0.25, 0.5, 0.75, 0.125, 0.375, 0.625, 0.875)  # bearings of a full circle


def samples(s: NumShape) -> list[Point]:
    """Interior points of a nonempty shape, the most central first (ahead first on a circle)."""
    if isinstance(s, NumBox):
        return [
            (s.a0 + fa * (s.a1 - s.a0), s.l0 + fl * (s.l1 - s.l0))
            for fa in FRACTIONS
            for fl in FRACTIONS
        ]
    r0 = max(s.r0, 0.0)
    out = []
    for fr in FRACTIONS:
        r = r0 + fr * (s.r1 - r0)
        for fb in AROUND if s.width >= 360 else FRACTIONS:
            out.append(polar(r, s.start + fb * s.width))
    return out


def polar(r: float, bearing: float) -> Point:
    """A distance and a bearing in degrees → (ahead, left), exact on the axes."""
    b = math.radians(bearing)
    return r * _snap(math.cos(b)), r * _snap(math.sin(b))


def _snap(x: float) -> float:
    return 0.0 if abs(x) < 1e-12 else x


def boundary(s: NumShape, step_deg: float = 5.0) -> list[Point]:
    """Points of the shape's closure whose convex hull is (nearly) the shape's: for visibility."""
    if isinstance(s, NumBox):
        return [(s.a0, s.l0), (s.a1, s.l0), (s.a1, s.l1), (s.a0, s.l1)]
    n = max(2, math.ceil(s.width / step_deg) + 1)
    angles = [s.start + s.width * i / (n - 1) for i in range(n)]
    radii = [s.r1] + ([max(s.r0, 0.0)] if s.r0 > 0 else [])
    out = [polar(r, b) for r in radii for b in angles]
    return out if s.r0 > 0 or s.width >= 360 else [*out, (0.0, 0.0)]


# --- Z3 membership ------------------------------------------------------------------------------


def unit(deg: float) -> tuple[Term, Term]:
    """The unit vector at a bearing in degrees, exact at multiples of 90, and exactly opposite
    the one at deg + 180 (so the two edges of a half-turn wedge, or a ray shared by two sectors,
    are one line: a wedge of 180 degrees is then exactly a half-plane)."""
    d = deg % 360.0
    sign = -1 if d >= 180.0 else 1
    d = d - 180.0 if d >= 180.0 else d
    if d == 0.0:
        return z3.RealVal(sign), z3.RealVal(0)
    if d == 90.0:
        return z3.RealVal(0), z3.RealVal(sign)
    return z3.simplify(sign * num(math.cos(math.radians(d)))), z3.simplify(
        sign * num(math.sin(math.radians(d)))
    )


def _cross(u: tuple[Term, Term], a: Term, left: Term) -> Term:
    return u[0] * left - u[1] * a


def _ccw(u: tuple[Term, Term], a: Term, left: Term) -> Term:
    """p lies in the half-open half-turn [u, u + 180) counter-clockwise of u (p ≠ 0)."""
    c = _cross(u, a, left)
    return z3.Or(c > 0, z3.And(c == 0, u[0] * a + u[1] * left > 0))


def bearing_member(start: float, width: float, a: Term, left: Term, margin: float) -> Term:
    """Z3: the bearing of (a, left) lies in [start, start + width); margin > 0 shrinks the wedge
    by that distance from its edges, margin < 0 grows it; margin 0 is the exact half-open test."""
    if width >= 360:
        return z3.BoolVal(True)
    if width == 0:
        return z3.BoolVal(False)
    u0, u1 = unit(start), unit(start + width)
    if margin != 0:
        m = num(margin)
        if width <= 180:
            return z3.And(_cross(u0, a, left) >= m, _cross(u1, a, left) <= -m)
        return z3.Not(z3.And(_cross(u1, a, left) >= -m, _cross(u0, a, left) <= m))
    origin = z3.And(a == 0, left == 0)
    zero_in = in_bearing(0.0, start, width)
    if width <= 180:
        wedge = z3.And(_ccw(u0, a, left), z3.Not(_ccw(u1, a, left)))
        return z3.Or(wedge, origin) if zero_in else wedge
    wedge = z3.Not(z3.And(_ccw(u1, a, left), z3.Not(_ccw(u0, a, left))))
    return wedge if zero_in else z3.And(wedge, z3.Not(origin))


def _radial(r0: Term, r1: Term, sq: Term, margin: float) -> Term:
    """Z3: r0 <= |p| < r1 (margin > 0: at least that far inside; < 0: that far outside)."""
    if margin == 0:
        return z3.And(z3.Or(r0 <= 0, r0 * r0 <= sq), r1 > 0, sq < r1 * r1)
    lo, hi = r0 + num(margin), r1 - num(margin)
    return z3.And(z3.Or(lo <= 0, lo * lo <= sq), hi >= 0, sq <= hi * hi)


Point4Terms = tuple[Term, Term, Term, Term]


def domain(point: Point4Terms) -> Term:
    """Z3: the point's course is a degree in [0, 360)."""
    return z3.And(point[2] >= 0, point[2] < 360)


def member(
    enc: Encoder,
    region: Region,
    a: Term,
    left: Term,
    margin: float = 0.0,
    course: Term | None = None,
    up: Term | None = None,
) -> Term:
    """Z3: the point (a, left, course, up) lies in the region, in its shape and its filters'
    intervals (the margin, as in :func:`bearing_member`, also applies to the height; a course takes
    10⁻⁴ degrees). A region with filters needs the course and the height."""
    terms = [shape_member(enc, region, a, left, margin)]
    if region.filters and (course is None or up is None):
        raise ValueError(
            f"region `{region.name}` has filters: its points need a course and a height"
        )
    point = (a, left, course, up)
    values = enc.valuation.values
    for f in region.filters:
        if f.quantity == "height":
            lo, hi = enc.term(f.lo), enc.term(f.hi)
            if margin == 0:
                terms.append(z3.And(lo <= point[3], point[3] < hi))
            else:
                terms.append(z3.And(lo + num(margin) <= point[3], point[3] <= hi - num(margin)))
        else:
            start, width = bearing_interval(
                float(evaluate(f.lo, Env(values))), float(evaluate(f.hi, Env(values)))
            )
            terms.append(
                course_member(
                    start, width, point[2], math.copysign(1e-4, margin) if margin else 0.0
                )
            )
    return z3.And(*terms)


def course_member(start: float, width: float, c: Term, margin: float) -> Term:
    """Z3: a course c in [0, 360) lies in [start, start + width) modulo 360 (margin > 0 shrinks the
    interval by that many degrees at both ends, margin < 0 grows it)."""
    if width >= 360:
        return z3.BoolVal(True)
    if width == 0:
        return z3.BoolVal(False)
    lo, hi = num(start + margin), num(start + width - margin)
    shifted = [c + k for k in (-360, 0, 360)]
    if margin == 0:
        return z3.Or(*(z3.And(lo <= x, x < hi) for x in shifted))
    return z3.Or(*(z3.And(lo <= x, x <= hi) for x in shifted))


def shape_member(enc: Encoder, region: Region, a: Term, left: Term, margin: float = 0.0) -> Term:
    """Z3: the point (a, left) lies in the region's shape (see :func:`bearing_member`)."""
    shape, sq = region.shape, a * a + left * left
    if isinstance(shape, Box):
        a0, a1, l0, l1 = (enc.term(e) for e in (shape.a0, shape.a1, shape.l0, shape.l1))
        if margin == 0:
            return z3.And(a0 <= a, a < a1, l0 <= left, left < l1)
        m = num(margin)
        return z3.And(a0 + m <= a, a <= a1 - m, l0 + m <= left, left <= l1 - m)
    if isinstance(shape, Disc):
        return _radial(z3.RealVal(0), enc.term(shape.radius), sq, margin)
    values = enc.valuation.values
    start, width = bearing_interval(
        float(evaluate(shape.b0, Env(values))), float(evaluate(shape.b1, Env(values)))
    )
    radial = _radial(enc.term(shape.r0), enc.term(shape.r1), sq, margin)
    return z3.And(radial, bearing_member(start, width, a, left, margin))


def scale(shapes: list[NumShape]) -> float:
    """A length typical of the shapes, for margins."""
    sizes = [abs(x) for s in shapes for x in _bounds(s) if math.isfinite(x)]
    return max([1.0, *sizes])


def _bounds(s: NumShape) -> tuple[float, ...]:
    return (s.r0, s.r1) if isinstance(s, NumSector) else (s.a0, s.a1, s.l0, s.l1)
