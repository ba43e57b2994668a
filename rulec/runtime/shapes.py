"""The regions' geometry, compiled: measured points and the target's regions → the lower
approximation's entries (:func:`lower`), observers and targets → visibility (:func:`visible`).

The kernels of :func:`rulec.runtime.sensing.lower` and :func:`~rulec.runtime.sensing.visibility`
on the compiled path (:mod:`rulec.runtime.jit`): one loop over the entries (or pairs) and the
regions, which reads each region's shape from ``core.REGION_SHAPES`` and its bounds from
``core.region_bounds`` (the generated expressions, evaluated by numpy) — no per-region numpy
call, no temporaries. The points themselves (body-frame coordinates) are computed by numpy, as
the reference does.

The kernels compute the reference's formulas (:mod:`rulec.runtime.geometry`) with the C
library's ``atan2``, ``cos``, ``sin`` and ``hypot``, which may differ from numpy's vectorised ones
by an ulp. So every comparison a decision takes (a squared distance against a radius², a
bearing against a sector's edges, a boundary distance against the margin, a largest distance
against the sensor range) is trusted only where its two sides are more than a tolerance apart
(:data:`TOL` relative, :data:`TOL_DEG` for bearings: thousands of times the rounding error);
an entry with any comparison within it, or any non-finite number, is *undecided*, and the
caller computes it with the numpy reference. The decisions are therefore the reference's, bit
for bit (tests/test_runtime_shapes.py compares them on random swarms and random regions).

Only rulesets whose regions filter no occupants (``REL_COLUMNS == 2``) and sensors seeing all
round are decided here; the others take the reference. This module imports numba only through
:func:`rulec.runtime.jit.njit`, and is imported only on the compiled path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import jit

__all__ = [
    "TOL",
    "TOL_DEG",
    "Tables",
    "directions",
    "heading",
    "kinds",
    "lower_entries",
    "tables",
    "visible_pairs",
]

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]
SECTOR, DISC, BOX = 0, 1, 2
KINDS = {"sector": SECTOR, "disc": DISC, "box": BOX}
DEG = 180.0 / math.pi  # rulec.runtime.geometry.DEG
REL_EPS = 1e-9  # rulec.runtime.geometry.REL_EPS
TOL = 1e-10
"""Relative tolerance of a distance comparison (of the sum of the magnitudes involved)."""
TOL_DEG = 1e-9
"""Tolerance of a bearing comparison, in degrees."""


MASK_BITS = 63
"""The regions a point's masks can hold (one bit each of an int64, its sign bit unused)."""


def kinds(core: Any) -> Int | None:
    """The shape codes (NR,) of a generated core's regions, or None where this module does not
    decide them (a core without ``region_bounds``, regions that filter occupants, or more regions
    than the 63 bits of the kernels' masks of a point's regions)."""
    shapes = getattr(core, "REGION_SHAPES", None)
    if shapes is None or int(getattr(core, "REL_COLUMNS", 2)) != 2 or len(shapes) > MASK_BITS:
        return None
    return np.array([KINDS[s] for s in shapes], dtype=np.int64)


@jit.njit
def _bearing(a: float, b: float) -> float:
    """(ahead, left) → bearing in degrees, in [0, 360) (geometry.bearing)."""
    d = math.atan2(b, a) * DEG
    if d < 0.0:
        d += 360.0
    if d >= 360.0:
        d -= 360.0
    return d


@jit.njit
def _span(brg: float, b0: float, b1: float, start: float, width: float) -> tuple[bool, bool, bool]:
    """A bearing in [0, 360) and an interval [b0, b1) of degrees, ``start`` = b0 % 360 and
    ``width`` = (b1 - b0) % 360 → (in it, in its closure, undecided)."""
    if b1 - b0 >= 360.0:  # the same bounds as the reference's: an exact decision
        return True, True, False
    off = brg - start
    if off < 0.0:
        off += 360.0
    if off <= TOL_DEG or off >= 360.0 - TOL_DEG or abs(off - width) <= TOL_DEG:
        return False, False, True
    return off < width, off <= width, False


@jit.njit
def _apart(x: float, y: float, scale: float) -> bool:
    """x and y are farther apart than the tolerance at this scale."""
    return abs(x - y) > TOL * (1.0 + scale)


@jit.njit
def _side(a: float, b: float, ux: float, uy: float, lo: float, hi: float, m: float) -> float:
    """Distance from (a, b) to the segment of direction (ux, uy) from radius lo to hi, or a
    number above m + its tolerance where the point's distance to the segment's line is."""
    cross = abs(b * ux - a * uy)
    if cross > m + 2 * TOL * (1.0 + abs(a) + abs(b) + abs(lo) + abs(hi) + m):
        return cross  # the segment is no nearer than its line
    t = min(max(a * ux + b * uy, lo), hi)
    ex, ey = a - t * ux, b - t * uy
    return math.sqrt(ex * ex + ey * ey)


@jit.njit
def _sector(
    a: float,
    b: float,
    d2: float,
    dist: float,
    brg: float,
    q: Float,
    u: Float,
    t: int,
    j: int,
    m: float,
) -> tuple[bool, bool, bool]:
    """A point and sector j of bounds row t (q[t, j]: r0, r1, b0, b1; u[t, j]: its sides'
    directions) → (in it, within m of its boundary, undecided). (Indices, not views: a view
    costs the kernel more than the geometry.)"""
    r0, r1, b0, b1 = q[t, j, 0], q[t, j, 1], q[t, j, 2], q[t, j, 3]
    lo = max(r0, 0.0)
    if lo <= r1 and m >= 0:
        gap = m + 2 * TOL * (1.0 + dist + r1 + m)
        if dist - r1 > gap or lo - dist > gap:
            # beyond the outer arc, or within the inner one, by more than m: so is every point
            # of the sector and of its boundary (both within radii lo .. r1)
            return False, False, False
    inside, on_span, unsure = _span(brg, b0, b1, u[t, j, 2, 0], u[t, j, 2, 1])
    scale = d2 + r0 * r0 + r1 * r1
    if r0 > 0 and not _apart(d2, r0 * r0, scale):
        unsure = True
    if not _apart(d2, r1 * r1, scale):
        unsure = True
    inside = inside and (r0 <= 0 or d2 >= r0 * r0) and r1 > 0 and d2 < r1 * r1
    d = abs(dist - r1) if on_span else np.inf
    if lo > 0 and on_span:
        d = min(d, abs(dist - lo))
    if not b1 - b0 >= 360.0:
        d = min(d, _side(a, b, u[t, j, 0, 0], u[t, j, 0, 1], lo, r1, m))
        d = min(d, _side(a, b, u[t, j, 1, 0], u[t, j, 1, 1], lo, r1, m))
    if not _apart(d, m, abs(a) + abs(b) + abs(r0) + abs(r1) + m):
        unsure = True
    return inside, d < m, unsure


@jit.njit
def _box(a: float, b: float, q: Float, t: int, j: int, m: float) -> tuple[bool, bool, bool]:
    """A point and box j of bounds row t (q[t, j]: a0, a1, l0, l1) → (in it, within m of its
    boundary, undecided)."""
    a0, a1, l0, l1 = q[t, j, 0], q[t, j, 1], q[t, j, 2], q[t, j, 3]
    scale = abs(a) + abs(b) + abs(a0) + abs(a1) + abs(l0) + abs(l1) + m
    unsure = not (_apart(a, a0, scale) and _apart(a, a1, scale))
    unsure = unsure or not (_apart(b, l0, scale) and _apart(b, l1, scale))
    inside = a0 <= a and a < a1 and l0 <= b and b < l1
    qa = abs(a - (a0 + a1) / 2) - (a1 - a0) / 2
    ql = abs(b - (l0 + l1) / 2) - (l1 - l0) / 2
    if qa <= 0 and ql <= 0:
        d = -max(qa, ql)
    else:
        ea, el = max(qa, 0.0), max(ql, 0.0)
        d = math.sqrt(ea * ea + el * el)
    unsure = unsure or not _apart(d, m, scale)
    return inside, d < m, unsure


@jit.njit
def _point(
    a: float, b: float, kinds: Int, q: Float, u: Float, t: int, m: float
) -> tuple[int, int, bool]:
    """A point (a, b) in the target's frame, the regions' shapes (NR,), bounds q and sides'
    directions u of row t, its margin → (the regions it is inside and not within m of the
    boundary, those it is within m of, as bits; whether it is undecided)."""
    d2 = a * a + b * b
    if not (math.isfinite(d2) and math.isfinite(m)):
        return 0, 0, True
    dist = math.sqrt(d2)
    brg = _bearing(a, b)
    ins = nea = 0  # bit j: region j
    for j in range(kinds.shape[0]):
        k = kinds[j]
        if k == SECTOR:
            i, n, unsure = _sector(a, b, d2, dist, brg, q, u, t, j, m)
        elif k == DISC:
            r = q[t, j, 0]
            i = r > 0 and d2 < r * r
            d = abs(dist - r)
            n = d < m
            unsure = not (_apart(d2, r * r, d2 + r * r) and _apart(d, m, dist + abs(r) + m))
        else:
            i, n, unsure = _box(a, b, q, t, j, m)
        if unsure:
            return 0, 0, True
        if i and not n:
            ins |= 1 << j
        if n:
            nea |= 1 << j
    return ins, nea, False


def _lower(
    tpose: Float,
    cs: Float,
    xy: Float,
    row: Int,
    who: Int,
    kinds: Int,
    bounds: Float,
    units: Float,
    finite: Bool,
    m: Float,
    x: Bool,
    near: Bool,
) -> Bool:
    """Entries: measured positions xy (E, ≥2), pairs row (E,), margins m (E,); each pair's target
    pose (B, ≥2) and the cosine and sine of its heading cs (B, 2), its bounds' row who (B,);
    the shapes (NR,), bounds (M, NR, 4), sides' directions (M, NR, 3, 2) and which rows are
    finite (M,) → x, near (B, NR) OR-ed over the decided entries; undecided (E,)."""
    undecided = np.zeros(xy.shape[0], dtype=np.bool_)
    for e in range(xy.shape[0]):
        r = row[e]
        t = who[r]
        if not finite[t]:
            undecided[e] = True
            continue
        dx, dy = xy[e, 0] - tpose[r, 0], xy[e, 1] - tpose[r, 1]
        c, sn = cs[r, 0], cs[r, 1]
        a, b = dx * c + dy * sn, dy * c - dx * sn  # geometry.to_body
        ins, nea, unsure = _point(a, b, kinds, bounds, units, t, m[e])
        if unsure:
            undecided[e] = True
            continue
        for j in range(kinds.shape[0]):
            if (ins >> j) & 1:
                x[r, j] = True
            if (nea >> j) & 1:
                near[r, j] = True
    return undecided


@jit.njit
def _farthest(
    o0: float, o1: float, h2: float, away: float, kind: int, q: Float, u: Float, t: int, j: int
) -> tuple[float, bool]:
    """The square of the largest distance from o to region j of bounds row t
    (geometry.*_max_distance), h2 the square of |o|, and whether it is undecided (the far side
    of a sector's arc at one of its edges); a disc's and a sector's far side as (|o| + r)²."""
    if kind == DISC:
        h = math.sqrt(h2) + q[t, j, 0]
        return h * h, h < 0.0  # an empty disc (a negative radius): the reference decides
    if kind == BOX:
        far = -np.inf
        for a in (q[t, j, 0], q[t, j, 1]):
            for b in (q[t, j, 2], q[t, j, 3]):
                ea, eb = a - o0, b - o1
                far = max(far, ea * ea + eb * eb)
        return far, False
    r0, r1, b0, b1 = q[t, j, 0], q[t, j, 1], q[t, j, 2], q[t, j, 3]
    far = -np.inf
    for rad in (max(r0, 0.0), r1):
        for k in range(2):
            if rad == 0:
                far = max(far, h2)
            else:
                ea, eb = rad * u[t, j, k, 0] - o0, rad * u[t, j, k, 1] - o1
                far = max(far, ea * ea + eb * eb)
    _, behind, unsure = _span(away, b0, b1, u[t, j, 2, 0], u[t, j, 2, 1])
    if behind:
        h = math.sqrt(h2) + r1
        far = max(far, h * h)
        unsure |= h < 0.0  # a negative outer radius: the reference decides
    return far, unsure


def _visible(
    tpose: Float,
    cs: Float,
    opose: Float,
    which: Int,
    who: Int,
    kinds: Int,
    bounds: Float,
    units: Float,
    finite: Bool,
    R: Float,
    m: Float,
    V: Bool,
) -> Bool:
    """Pairs ``which`` (K,) of: target poses (B, ≥2), the cosine and sine of their headings
    cs (B, 2), observer poses (B, ≥2), the targets' bounds' rows who (B,), sensor ranges R (B,)
    and margins m (B,); the shapes (NR,), bounds (M, NR, 4), sides' directions (M, NR, 3, 2)
    and which rows are finite (M,) → V (K, NR) written where decided; undecided (K,)."""
    undecided = np.zeros(which.shape[0], dtype=np.bool_)
    for k in range(which.shape[0]):
        i = which[k]
        dx, dy = opose[i, 0] - tpose[i, 0], opose[i, 1] - tpose[i, 1]
        c, sn = cs[i, 0], cs[i, 1]
        o0, o1 = dx * c + dy * sn, dy * c - dx * sn  # geometry.to_body
        r, mi = R[i], m[i]
        h2 = o0 * o0 + o1 * o1
        t = who[i]
        if not (finite[t] and math.isfinite(h2) and math.isfinite(r) and math.isfinite(mi)):
            undecided[k] = True
            continue
        away = _bearing(-o0, -o1)
        h = math.sqrt(h2)
        for j in range(kinds.shape[0]):
            if kinds[j] == SECTOR and 0.0 <= max(bounds[t, j, 0], 0.0) <= bounds[t, j, 1]:
                # every point of the sector is within r1 of the target: far <= |o| + r1
                top = (h + bounds[t, j, 1] + REL_EPS * (abs(r) + 1.0)) + mi
                if top < r - 2 * TOL * (1.0 + abs(r) + abs(top)):
                    V[k, j] = True
                    continue
            far2, unsure = _farthest(o0, o1, h2, away, kinds[j], bounds, units, t, j)
            far = math.sqrt(far2)
            lhs = (far + REL_EPS * (abs(r) + 1.0)) + mi
            if unsure or not math.isfinite(far) or not _apart(lhs, r, abs(r) + abs(lhs)):
                undecided[k] = True
                break
            V[k, j] = lhs <= r
    return undecided


_lower_kernel = jit.njit(_lower)
_visible_kernel = jit.njit(_visible)


def directions(bounds: Float) -> Float:
    """Region bounds (..., NR, 4) → what the kernels read of the bearings b0, b1 in columns 2
    and 3 (a sector's edges; unused for other shapes) (..., NR, 3, 2): the unit vectors
    (cos, sin) of b0 and of b1, then (b0 % 360, (b1 − b0) % 360) as the reference computes
    them (geometry.in_span)."""
    q = np.asarray(bounds, dtype=np.float64)
    b0, b1 = q[..., 2], q[..., 3]
    with np.errstate(all="ignore"):
        rad = q[..., 2:4] / DEG
        span = np.stack([b0 % 360.0, (b1 - b0) % 360.0], axis=-1)
        units = np.stack([np.cos(rad), np.sin(rad)], axis=-1)
    return np.ascontiguousarray(np.concatenate([units, span[..., None, :]], axis=-2))


def _finite(bounds: Float) -> Bool:
    """Region bounds (M, NR, 4) → which rows (M,) are finite throughout."""
    out: Bool = np.all(np.isfinite(bounds).reshape(bounds.shape[0], -1), axis=1)
    return out


def _f64(a: Any) -> Float:
    out: Float = np.ascontiguousarray(a, dtype=np.float64)
    return out


def _i64(a: Any) -> Int:
    out: Int = np.ascontiguousarray(a, dtype=np.int64)
    return out


def heading(pose: Float) -> Float:
    """Poses (B, ≥3) → the cosine and sine of their headings (B, 2)."""
    with np.errstate(all="ignore"):
        return _f64(np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=-1))


@dataclass(frozen=True)
class Tables:
    """What the kernels read of a core's regions for the agents' rows P (M, NP): the shape codes
    (NR,), the bounds (M, NR, 4), their :func:`directions` (M, NR, 3, 2) and which rows are
    finite (M,)."""

    kinds: Int
    bounds: Float
    units: Float
    finite: Bool


_TABLES: dict[int, tuple[Any, Float, Tables]] = {}  # id(core) → (core, P, its tables)


def tables(core: Any, P: Float) -> Tables | None:
    """The :class:`Tables` of a core's regions for parameter rows P (M, NP), or None where this
    module does not decide them (:func:`kinds`). The last ones of each core are kept, and given
    again for rows of the same bits (a team's rows change little from one period to the next)."""
    codes = kinds(core)
    if codes is None:
        return None
    p = _f64(P)
    hit = _TABLES.get(id(core))
    same = hit is not None and hit[0] is core and hit[1].shape == p.shape
    if hit is not None and same and np.array_equal(hit[1].view(np.int64), p.view(np.int64)):
        return hit[2]
    bounds = _f64(core.region_bounds(p))
    out = Tables(codes, bounds, directions(bounds), _finite(bounds))
    _TABLES[id(core)] = (core, p.copy(), out)
    return out


def lower_entries(
    tpose: Float,
    xy: Float,
    row: Int,
    who: Int,
    regions: Tables,
    m: Float,
    x: Bool,
    near: Bool,
) -> Bool:
    """Measured positions xy (E, ≥2), their pairs row (E,), margins m (E,); each pair's target
    pose (B, ≥3) as measured and its row who (B,) of the regions' :class:`Tables` → x and near
    (B, NR) OR-ed in place over the decided entries (x: inside a region and not within m of its
    boundary; near: within m of it); returns which entries are undecided (E,), for the
    reference."""
    t = regions
    return _lower_kernel(
        _f64(tpose), heading(tpose), _f64(xy), _i64(row), _i64(who), t.kinds, t.bounds, t.units,
        t.finite, _f64(m), x, near,
    )  # fmt: skip


def visible_pairs(
    tpose: Float,
    opose: Float,
    which: Int,
    who: Int,
    regions: Tables,
    R: Float,
    m: Float,
) -> tuple[Bool, Bool]:
    """Pairs ``which`` (K,) of: target poses (B, ≥3) as measured, observer poses (B, ≥2), the
    targets' rows who (B,) of the regions' :class:`Tables`, the observers' all-round sensor
    ranges R (B,) and the margins m (B,) → (V (K, NR), where decided: each region's farthest
    point plus the margin within R, as the reference's safe test; which pairs are undecided
    (K,), for the reference)."""
    t = regions
    V = np.zeros((which.size, t.kinds.size), dtype=bool)
    undecided = _visible_kernel(
        _f64(tpose), heading(tpose), _f64(opose), _i64(which), _i64(who), t.kinds, t.bounds,
        t.units, t.finite, _f64(R), _f64(m), V,
    )  # fmt: skip
    return V, undecided
