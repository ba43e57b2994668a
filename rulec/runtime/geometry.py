"""Region geometry in an agent's body frame, vectorised over any leading batch shape.

Body frame: ``ahead`` along the heading, ``left`` 90 degrees counter-clockwise from it. A point
``rel`` is an array (..., 2) of (ahead, left). Bearings are in degrees, counter-clockwise from the
heading, and a bearing interval ``[b0, b1)`` is half-open and may wrap (``315 .. 45``); it is the
full circle when ``b1 - b0 >= 360``. Membership uses squared distances (``r0 <= |p| < r1`` as
``r0**2 <= a*a + l*l < r1**2``), so it is exact in floating point for the reference as well
(:mod:`rulec.model.reference` uses the same formulas).

Three families per shape (``sector``, ``disc``, ``box``):

- ``*_contains(rel, ...)`` → bool (...): the point is in the region.
- ``*_boundary_distance(rel, ...)`` → (...): the Euclidean distance to the region's boundary, for
  the noise margin of the lower approximation.
- ``*_max_distance(o, ...)`` → (...): the largest distance from the point ``o`` to the region's
  closure, in closed form (for visibility with an all-round sensor).
- ``*_boundary(...)`` → (samples (..., N, 2), spacing (...)): dense samples of the boundary and
  the largest gap between neighbours (for visibility with a field of view; see :func:`inside_fov`).

The first three also come as ``*_polar``, taking the point's :func:`squared_norm`, :func:`norm`
and :func:`bearing` (and a sector's :func:`ray_distance` to its sides, :func:`corner_distance` to
its corners) computed once for all the regions that read them: the same operations on the same
values, so the same results as the functions of ``rel`` (which call them).

Occupant filters read two more columns of a relative point (:func:`relative`): ``rel`` (..., 4)
is (ahead, left, course, up), ``course`` the occupant's heading minus the target's (radians, any
real: :func:`course_degrees` takes it modulo 360 degrees) and ``up`` its altitude minus the
target's. ``course_contains`` and ``height_contains`` test them (NaN: in no interval);
:func:`filter_column` gives a column or NaN where ``rel`` does not have it (not measured).
"""

from __future__ import annotations

from typing import Any

import numpy as np

ArrayLike = Any  # numbers or arrays: this module converts with _f

__all__ = [
    "ARC_SAMPLES",
    "SEGMENT_SAMPLES",
    "bearing",
    "box_boundary",
    "box_boundary_distance",
    "box_contains",
    "box_max_distance",
    "corner_distance",
    "course_contains",
    "course_degrees",
    "disc_boundary",
    "disc_boundary_distance",
    "disc_boundary_distance_polar",
    "disc_contains",
    "disc_contains_polar",
    "disc_max_distance",
    "disc_max_distance_polar",
    "filter_column",
    "height_contains",
    "in_band",
    "in_span",
    "inside_fov",
    "norm",
    "ray_distance",
    "relative",
    "require_columns",
    "safe_max_distance",
    "sector_boundary",
    "sector_boundary_distance",
    "sector_boundary_distance_polar",
    "sector_contains",
    "sector_contains_polar",
    "sector_max_distance",
    "sector_max_distance_polar",
    "squared_norm",
    "to_body",
]

DEG = 180.0 / np.pi
ARC_SAMPLES = 181
SEGMENT_SAMPLES = 33
REL_EPS = 1e-9
"""Relative safety margin of visibility tests against floating-point rounding."""


def _f(x: ArrayLike) -> Any:
    return np.asarray(x, dtype=np.float64)


def to_body(pose: ArrayLike, xy: ArrayLike) -> Any:
    """World points xy (..., 2) → (ahead, left) (..., 2) in the frame of pose (..., 3).

    IEEE arithmetic, silently: a non-finite heading or position gives NaN or infinite coordinates.
    """
    p, q = _f(pose), _f(xy)
    with np.errstate(all="ignore"):
        dx, dy = q[..., 0] - p[..., 0], q[..., 1] - p[..., 1]
        c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
        return np.stack([dx * c + dy * s, dy * c - dx * s], axis=-1)


def relative(pose: ArrayLike, others: ArrayLike) -> Any:
    """Others' poses (..., C) seen from poses (..., D) → (ahead, left[, course[, up]]) (..., n).

    Poses are (x, y[, heading[, altitude]]); ``pose`` has its heading (D >= 3). The result has
    the columns both sides give: n = 2 for positions alone, 3 with the others' headings, 4 with
    both altitudes. ``course`` = other heading − own heading (radians, not wrapped); ``up`` =
    other altitude − own altitude. IEEE arithmetic, silently (NaN stays NaN: not measured).
    """
    p, q = _f(pose), _f(others)
    n = 2 + (q.shape[-1] >= 3) + (q.shape[-1] >= 4 and p.shape[-1] >= 4)
    cols = [to_body(p, q[..., :2])]
    with np.errstate(all="ignore"):
        if n >= 3:
            cols.append((q[..., 2] - p[..., 2])[..., None])
        if n >= 4:
            cols.append((q[..., 3] - p[..., 3])[..., None])
    if n == 2:
        return cols[0]
    shape = np.broadcast_shapes(*(c.shape[:-1] for c in cols))
    return np.concatenate([np.broadcast_to(c, (*shape, c.shape[-1])) for c in cols], axis=-1)


REL_NAMES = {2: "ahead, left", 3: "ahead, left, course", 4: "ahead, left, course, up"}


def require_columns(rel: ArrayLike, n: int) -> None:
    """Relative points (..., c) have the n columns the regions' filters read, else ValueError."""
    c = np.shape(rel)[-1] if np.ndim(rel) else 0
    if c < n:
        raise ValueError(
            f"relative points have {c} columns ({REL_NAMES.get(c, '?')}), but the regions filter "
            f"their occupants and need {n} ({REL_NAMES[n]}): give the other agents' poses "
            "(x, y, heading" + (", altitude" if n == 4 else "") + "), not their positions alone"
        )


def filter_column(rel: ArrayLike, j: int) -> Any:
    """Column j (2: course, 3: up) of relative points (..., n) → (...); NaN where n <= j."""
    r = _f(rel)
    if r.shape[-1] > j:
        return r[..., j]
    return np.full(r.shape[:-1], np.nan)


def course_degrees(course: ArrayLike) -> Any:
    """A relative course in radians (...) → degrees in [0, 360) (NaN stays NaN)."""
    with np.errstate(invalid="ignore"):
        c = _f(course) * DEG % 360.0
        return np.where(c >= 360.0, c - 360.0, c)


def course_contains(rel: ArrayLike, c0: ArrayLike, c1: ArrayLike) -> Any:
    """The relative course of points (..., n) lies in ``[c0, c1)`` degrees, wrapping → (...)."""
    c = course_degrees(filter_column(rel, 2))
    with np.errstate(invalid="ignore"):
        return np.isfinite(c) & in_span(np.where(np.isfinite(c), c, 0.0), c0, c1)


def in_band(up: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> Any:
    """Heights (...) in ``[lo, hi)`` (NaN: in none)."""
    u = _f(up)
    with np.errstate(invalid="ignore"):
        return (_f(lo) <= u) & (u < _f(hi))


def height_contains(rel: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> Any:
    """The height ``up`` of points (..., n) above the target lies in ``[lo, hi)`` → (...)."""
    up = filter_column(rel, 3)
    with np.errstate(invalid="ignore"):
        return (_f(lo) <= up) & (up < _f(hi))


def _mod360(d: Any) -> Any:
    """``d % 360.0`` (numpy's floored remainder, −0 giving +0), for arrays d mostly within
    (−360, 360), where it is d or d + 360 exactly: one select instead of a floored division (a
    quarter of its cost); the others (and NaN) by the remainder itself."""
    with np.errstate(invalid="ignore"):
        out = np.where(d < 0, d + 360.0, d + 0.0)  # + 0.0: −0 → +0, as the remainder gives
        if not np.max(np.abs(d), initial=0.0) < 360.0:  # some |d| >= 360, or NaN
            out = np.where(~(np.abs(d) < 360.0), d % 360.0, out)
    return out


def bearing(rel: ArrayLike) -> Any:
    """(ahead, left) (..., 2) → bearing in degrees, in [0, 360)."""
    r = _f(rel)
    b = _mod360(np.arctan2(r[..., 1], r[..., 0]) * DEG)
    return np.where(b >= 360.0, b - 360.0, b)


def in_span(brg: ArrayLike, b0: ArrayLike, b1: ArrayLike, closed: bool = False) -> Any:
    """Bearing (degrees, [0, 360)) in ``[b0, b1)`` (``[b0, b1]`` if closed), wrapping."""
    b0, b1 = _f(b0), _f(b1)
    full = (b1 - b0) >= 360.0
    if full.ndim == 0 and full:  # one full circle for all points: every bearing (NaN too)
        return np.ones(_f(brg).shape, dtype=bool)
    width = (b1 - b0) % 360.0
    off = _mod360(_f(brg) - b0 % 360.0)
    off = np.where(off >= 360.0, off - 360.0, off)
    inside = (off <= width) if closed else (off < width)
    return inside if full.ndim == 0 else full | inside


def squared_norm(rel: ArrayLike) -> Any:
    """(ahead, left) (..., 2) → ``a*a + l*l`` (...), what membership in a range compares."""
    r = _f(rel)
    return r[..., 0] * r[..., 0] + r[..., 1] * r[..., 1]


def norm(rel: ArrayLike) -> Any:
    """(ahead, left) (..., 2) → the distance ``hypot(a, l)`` (...) from the origin."""
    r = _f(rel)
    return np.hypot(r[..., 0], r[..., 1])


def sector_contains(
    rel: ArrayLike, r0: ArrayLike, r1: ArrayLike, b0: ArrayLike, b1: ArrayLike
) -> Any:
    """Point in the annular sector ``r0 <= |p| < r1``, bearing in ``[b0, b1)``."""
    r = _f(rel)
    return sector_contains_polar(squared_norm(r), bearing(r), r0, r1, b0, b1)


def sector_contains_polar(
    d2: ArrayLike, brg: ArrayLike, r0: ArrayLike, r1: ArrayLike, b0: ArrayLike, b1: ArrayLike
) -> Any:
    """:func:`sector_contains` of points given by :func:`squared_norm` and :func:`bearing`."""
    d2, r0, r1 = _f(d2), _f(r0), _f(r1)
    in_range = ((r0 <= 0) | (d2 >= r0 * r0)) & (r1 > 0) & (d2 < r1 * r1)
    return in_range & in_span(brg, b0, b1)


def disc_contains(rel: ArrayLike, radius: ArrayLike) -> Any:
    """Point in the disc ``|p| < radius``."""
    return disc_contains_polar(squared_norm(rel), radius)


def disc_contains_polar(d2: ArrayLike, radius: ArrayLike) -> Any:
    """:func:`disc_contains` of points given by :func:`squared_norm`."""
    rad = _f(radius)
    return (rad > 0) & (_f(d2) < rad * rad)


def box_contains(rel: ArrayLike, a0: ArrayLike, a1: ArrayLike, l0: ArrayLike, l1: ArrayLike) -> Any:
    """Point in the box ``a0 <= ahead < a1``, ``l0 <= left < l1``."""
    r = _f(rel)
    a, lf = r[..., 0], r[..., 1]
    return (_f(a0) <= a) & (a < _f(a1)) & (_f(l0) <= lf) & (lf < _f(l1))


def _unit(deg: Any) -> tuple[Any, Any]:
    rad = deg / DEG
    return np.cos(rad), np.sin(rad)


def _segment_distance(rel: Any, angle: Any, lo: Any, hi: Any) -> Any:
    ux, uy = _unit(angle)
    t = np.clip(rel[..., 0] * ux + rel[..., 1] * uy, lo, hi)
    return np.hypot(rel[..., 0] - t * ux, rel[..., 1] - t * uy)


def ray_distance(rel: ArrayLike, angle: ArrayLike, r0: ArrayLike, r1: ArrayLike) -> Any:
    """Distance from the point to the segment of bearing ``angle`` between the radii
    ``max(r0, 0)`` and ``r1``: a straight side of a sector (which a neighbour may share)."""
    return _segment_distance(_f(rel), _f(angle), np.maximum(_f(r0), 0.0), _f(r1))


def sector_boundary_distance(
    rel: ArrayLike, r0: ArrayLike, r1: ArrayLike, b0: ArrayLike, b1: ArrayLike
) -> Any:
    """Distance from the point to the boundary of the annular sector (inside or outside)."""
    r = _f(rel)
    sides = (ray_distance(r, b0, r0, r1), ray_distance(r, b1, r0, r1))
    return sector_boundary_distance_polar(norm(r), bearing(r), r0, r1, b0, b1, *sides)


def sector_boundary_distance_polar(
    dist: ArrayLike,
    brg: ArrayLike,
    r0: ArrayLike,
    r1: ArrayLike,
    b0: ArrayLike,
    b1: ArrayLike,
    side0: ArrayLike,
    side1: ArrayLike,
) -> Any:
    """:func:`sector_boundary_distance` of points given by :func:`norm`, :func:`bearing` and
    their :func:`ray_distance` to the sides at ``b0`` and ``b1``."""
    dist, b0, b1 = _f(dist), _f(b0), _f(b1)
    lo, hi = np.maximum(_f(r0), 0.0), _f(r1)
    on_span = in_span(brg, b0, b1, closed=True)
    full = (b1 - b0) >= 360.0
    arcs = np.where(on_span, np.abs(dist - hi), np.inf)  # the outer arc
    if lo.ndim or lo > 0:  # the inner arc (none for a sector from the centre: min(x, inf) = x)
        arcs = np.minimum(arcs, np.where(on_span & (lo > 0), np.abs(dist - lo), np.inf))
    radial = np.minimum(side0, side1)
    if full.ndim == 0:  # the sides bound no full circle: min(x, inf) = x
        return arcs if full else np.minimum(arcs, radial)
    return np.minimum(arcs, np.where(full, np.inf, radial))


def disc_boundary_distance(rel: ArrayLike, radius: ArrayLike) -> Any:
    """Distance from the point to the circle of the disc."""
    return disc_boundary_distance_polar(norm(rel), radius)


def disc_boundary_distance_polar(dist: ArrayLike, radius: ArrayLike) -> Any:
    """:func:`disc_boundary_distance` of points given by :func:`norm`."""
    return np.abs(_f(dist) - _f(radius))


def box_boundary_distance(
    rel: ArrayLike, a0: ArrayLike, a1: ArrayLike, l0: ArrayLike, l1: ArrayLike
) -> Any:
    """Distance from the point to the boundary of the box (inside or outside)."""
    r, a0, a1, l0, l1 = _f(rel), _f(a0), _f(a1), _f(l0), _f(l1)
    qa = np.abs(r[..., 0] - (a0 + a1) / 2) - (a1 - a0) / 2
    ql = np.abs(r[..., 1] - (l0 + l1) / 2) - (l1 - l0) / 2
    outside = np.hypot(np.maximum(qa, 0.0), np.maximum(ql, 0.0))
    return np.where((qa <= 0) & (ql <= 0), -np.maximum(qa, ql), outside)


def _distance(o: Any, x: Any, y: Any) -> Any:
    return np.hypot(x - o[..., 0], y - o[..., 1])


def sector_max_distance(
    o: ArrayLike, r0: ArrayLike, r1: ArrayLike, b0: ArrayLike, b1: ArrayLike
) -> Any:
    """Largest distance from o (..., 2) to the closed annular sector, in closed form.

    The distance is convex, so its maximum over the region is reached at an extreme point of the
    region's convex hull: on the outer arc (at the point opposite to o, if the arc covers it) or
    at one of the four corners.
    """
    p = _f(o)
    h = norm(p)
    sides = ((r0, True), (r1, False))
    corners = [corner_distance(p, h, r, b, inner) for r, inner in sides for b in (b0, b1)]
    return sector_max_distance_polar(h, bearing(-p), r1, b0, b1, *corners)


def corner_distance(
    o: ArrayLike, h: ArrayLike, radius: ArrayLike, angle: ArrayLike, inner: bool = False
) -> Any:
    """Distance from o (..., 2) to the point at ``radius`` (``max(radius, 0)`` if ``inner``)
    and bearing ``angle``: a corner of a sector (which a neighbour may share). ``h`` is
    :func:`norm` of o, the distance to a corner at the centre (|0 − o| = |o|)."""
    rad = np.maximum(_f(radius), 0.0) if inner else _f(radius)
    if rad.ndim == 0 and rad == 0:
        return _f(h)
    c, s = _unit(_f(angle))
    return _distance(_f(o), rad * c, rad * s)


def sector_max_distance_polar(
    h: ArrayLike, away: ArrayLike, r1: ArrayLike, b0: ArrayLike, b1: ArrayLike, *corners: Any
) -> Any:
    """:func:`sector_max_distance` from points o given by :func:`norm`, the :func:`bearing` of
    −o and their :func:`corner_distance` to the sector's four corners."""
    h, b0, b1 = _f(h), _f(b0), _f(b1)
    behind = in_span(away, b0, b1, closed=True) | ((b1 - b0) >= 360.0)
    far = np.where(behind, h + _f(r1), -np.inf)
    return np.maximum(np.maximum.reduce(np.broadcast_arrays(*corners)), far)


def disc_max_distance(o: ArrayLike, radius: ArrayLike) -> Any:
    """Largest distance from o (..., 2) to the closed disc."""
    return disc_max_distance_polar(norm(o), radius)


def disc_max_distance_polar(h: ArrayLike, radius: ArrayLike) -> Any:
    """:func:`disc_max_distance` from points given by :func:`norm`."""
    return _f(h) + _f(radius)


def box_max_distance(
    o: ArrayLike, a0: ArrayLike, a1: ArrayLike, l0: ArrayLike, l1: ArrayLike
) -> Any:
    """Largest distance from o (..., 2) to the closed box: at one of its corners."""
    p = _f(o)
    corners = [_distance(p, _f(a), _f(b)) for a in (a0, a1) for b in (l0, l1)]
    return np.maximum.reduce(np.broadcast_arrays(*corners))


def safe_max_distance(max_distance: ArrayLike, scale: ArrayLike) -> Any:
    """A max distance inflated by a relative margin, so that rounding never claims V = 1."""
    return _f(max_distance) + REL_EPS * (np.abs(_f(scale)) + 1.0)


def _arc(radius: Any, start: Any, sweep: Any, n: int) -> tuple[Any, Any]:
    t = np.linspace(0.0, 1.0, n)
    ang = (start[..., None] + sweep[..., None] * t) / DEG
    pts = np.stack([radius[..., None] * np.cos(ang), radius[..., None] * np.sin(ang)], axis=-1)
    gap = np.abs(radius * sweep / DEG) / (n - 1)
    return pts, np.broadcast_to(gap[..., None], pts.shape[:-1])


def _segment(p: Any, q: Any, n: int) -> tuple[Any, Any]:
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = p[..., None, :] + (q - p)[..., None, :] * t
    gap = np.hypot(*np.moveaxis(q - p, -1, 0)) / (n - 1)
    return pts, np.broadcast_to(gap[..., None], pts.shape[:-1])


def _join(parts: list[tuple[Any, Any]]) -> tuple[Any, Any]:
    shape = np.broadcast_shapes(*(p.shape[:-2] for p, _ in parts))
    pts = [np.broadcast_to(p, (*shape, *p.shape[-2:])) for p, _ in parts]
    gaps = [np.broadcast_to(g, (*shape, g.shape[-1])) for _, g in parts]
    return np.concatenate(pts, axis=-2), np.concatenate(gaps, axis=-1)


def sector_boundary(r0: ArrayLike, r1: ArrayLike, b0: ArrayLike, b1: ArrayLike) -> Any:
    """Boundary samples (..., N, 2) of the annular sector and the gap at each sample (..., N)."""
    lo, hi, b0, b1 = np.maximum(_f(r0), 0.0), _f(r1), _f(b0), _f(b1)
    full = (b1 - b0) >= 360.0
    sweep = np.where(full, 360.0, (b1 - b0) % 360.0)
    parts = [_arc(hi, b0, sweep, ARC_SAMPLES), _arc(lo, b0, sweep, ARC_SAMPLES)]
    for ang in (b0, b1):
        c, s = _unit(ang)
        inner = np.stack([lo * c, lo * s], axis=-1)
        outer = np.stack([hi * c, hi * s], axis=-1)
        parts.append(_segment(inner, outer, SEGMENT_SAMPLES))
    return _join(parts)


def disc_boundary(radius: ArrayLike) -> Any:
    """Boundary samples (..., N, 2) of the disc and the gap at each sample (..., N)."""
    rad = _f(radius)
    zero = np.zeros_like(rad)
    return _arc(rad, zero, zero + 360.0, ARC_SAMPLES)


def box_boundary(a0: ArrayLike, a1: ArrayLike, l0: ArrayLike, l1: ArrayLike) -> Any:
    """Boundary samples (..., N, 2) of the box and the gap at each sample (..., N)."""
    a0, a1, l0, l1 = np.broadcast_arrays(_f(a0), _f(a1), _f(l0), _f(l1))
    c = [np.stack(xy, axis=-1) for xy in ((a0, l0), (a1, l0), (a1, l1), (a0, l1))]
    return _join([_segment(c[k], c[(k + 1) % 4], SEGMENT_SAMPLES) for k in range(4)])


def inside_fov(
    samples: ArrayLike,
    gaps: ArrayLike,
    o: ArrayLike,
    heading: ArrayLike,
    radius: ArrayLike,
    fov: ArrayLike,
) -> Any:
    """Boundary samples (..., N, 2) of a region lie, with margin, in a sector footprint → (...).

    The footprint: distance from o (..., 2) at most ``radius``, bearing from ``heading``
    (radians, same frame as the samples) within ``fov / 2`` either side (``fov`` in radians, the
    full opening angle). Every sample must be at least half its gap (plus a relative rounding
    margin) away from the footprint's complement; then every boundary point is inside, and, the
    footprint being simply connected, so is the whole region. Conservative: never a false True.
    """
    s, p = _f(samples), _f(o)[..., None, :]
    d = np.hypot(s[..., 0] - p[..., 0], s[..., 1] - p[..., 1])
    theta = np.arctan2(s[..., 1] - p[..., 1], s[..., 0] - p[..., 0]) - _f(heading)[..., None]
    theta = theta % (2 * np.pi)
    slack_angle = _f(fov)[..., None] / 2 - np.minimum(theta, 2 * np.pi - theta)
    angular = np.where(slack_angle >= np.pi / 2, d, d * np.sin(np.minimum(slack_angle, np.pi / 2)))
    angular = np.where(_f(fov)[..., None] >= 2 * np.pi, np.inf, angular)
    margin = _f(gaps) / 2 + REL_EPS * (d + np.abs(_f(radius))[..., None] + 1.0)
    slack = np.minimum(_f(radius)[..., None] - d, np.where(slack_angle < 0, -np.inf, angular))
    return np.all(slack >= margin, axis=-1)
