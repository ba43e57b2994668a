"""Visibility: the visibility model → ``unmonitorable`` findings (a null column of V).

A region no observer can measure wholly has a sub-event that consensus never makes exact, so
Theorem 1 does not apply to it (LANGUAGE.md §4.5):

- ``visibility table``: a region listed in no row's ``sees`` is measured by no observer;
- ``visibility { sensor range R [fov F] }``: the region, placed at the target's pose, must lie
  wholly inside the observer's footprint, the disc of radius R around it or, with ``fov``, the
  sector of that radius and opening F around a heading the observer may choose. A region is
  unmonitorable for a target type when no position (and heading) of an observer of any type fits it.

Deciding the fit takes geometry, not Z3 (:func:`sensor_fit`):

- a disc footprint fits the region exactly when the region's smallest enclosing circle has a radius
  of at most R (closed form for every shape);
- a disc of radius ρ (or a full ring of outer radius ρ) fits a sector of opening F exactly when
  ρ / sin(min(F, 180°) / 2) + ρ <= R;
- otherwise a branch and bound over the heading. For one heading and an opening of at most 180
  degrees, the apexes from which a point set lies in the wedge form a convex cone, and the least
  range needed is the least farthest-point distance over that cone: at the centre of the points'
  smallest enclosing circle if the cone holds it, else on one of the cone's two edges, a convex
  problem in one variable. A heading interval is ruled out when points of the region's closure
  (its corners, its arcs sampled every degree) fit not even the sector of opening F + w at its
  centre (w the interval's width; beyond 180 degrees, the half-plane that holds that sector
  within range R); a placement is found when a polygon containing the region (its arcs
  circumscribed) fits the sector of opening min(F, 180°) at the interval's centre.
- A field of view over 180 degrees fits a convex region (a box, a sector from range 0 at most 180
  degrees wide) only where a half-plane does, so it is decided as 180 degrees. A region that is not
  convex may also fit with the observer inside its hole or its notch; that is tried on the region's
  axis only (:func:`_on_axis`), so such a fit may be left undecided.

"fits" thus always comes with a placement that contains the whole region, and "no" is a proof from
points of the region itself. What lies between, a region that fits only just (within rounding) or a
check stopped by the time limit, is reported as solver-unknown: never as measurable.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rulec.checker import geometry as geo
from rulec.checker import report
from rulec.checker.context import CheckOptions
from rulec.diagnostics import Diagnostic
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Model, Region, SensorVisibility, TableVisibility


def check_visibility(model: Model, options: CheckOptions) -> list[Diagnostic]:
    """The Model → unmonitorable findings under its visibility model (one, without a model)."""
    if isinstance(model.visibility, TableVisibility):
        return check_table(model, model.visibility)
    if isinstance(model.visibility, SensorVisibility):
        return check_sensor(model, model.visibility, options)
    if not model.regions:
        return []
    first = next(iter(model.regions.values()))
    return [
        Diagnostic(
            "unmonitorable",
            "info",
            "the ruleset has no `visibility`, so no observer can measure any region: every "
            "sub-event stays unknown to the monitors",
            first.span,
            "add `visibility { sensor range R }` or a `visibility table { ... }`",
        )
    ]


def check_table(model: Model, table: TableVisibility) -> list[Diagnostic]:
    """A visibility table → a finding for each region no row lists."""
    seen = set().union(*table.rows.values()) if table.rows else set()
    return [
        Diagnostic(
            "unmonitorable",
            "warning",
            f"region `{r.name}` is in no `sees` list of the visibility table, so no observer can "
            "measure it and its sub-event is never known exactly",
            r.span,
            f"add `{r.name}` to the `sees` list of the rows from which it can be measured",
        )
        for r in model.regions.values()
        if r.name not in seen
    ]


# --- sensor footprints --------------------------------------------------------------------------

TOL = 1e-9  # relative slack of "fits": a region exactly as large as the footprint fits
STEP = 1.0  # degrees between the samples of an arc
COARSE = 6.0  # the same, for a first look
MIN_WIDTH = math.radians(0.01)  # narrowest heading interval before giving up
MAX_INTERVALS = 4000
Points = np.ndarray


@dataclass(frozen=True)
class Placement:
    """An observer's position (in the target's body frame) and heading (radians)."""

    apex: geo.Point
    heading: float


@dataclass(frozen=True)
class Fit:
    """Whether a region fits a footprint: "fits" (with a placement), "no", "empty" or "unknown"."""

    status: Literal["fits", "no", "empty", "unknown"]
    placement: Placement | None = None
    reason: str = ""


def enclosing_radius(points: Sequence[geo.Point]) -> float:
    """The radius of the smallest circle enclosing the points."""
    return enclosing_circle(points)[1]


def enclosing_circle(points: Sequence[geo.Point]) -> tuple[geo.Point, float]:
    """The smallest circle enclosing the points: (centre, radius), by Welzl's algorithm."""
    pts = list(points)
    random.Random(0).shuffle(pts)
    c, r = pts[0], 0.0
    for i, p in enumerate(pts):
        if math.dist(c, p) > r * (1 + 1e-12):
            c, r = p, 0.0
            for j, q in enumerate(pts[:i]):
                if math.dist(c, q) > r * (1 + 1e-12):
                    c, r = ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2), math.dist(p, q) / 2
                    for s in pts[:j]:
                        if math.dist(c, s) > r * (1 + 1e-12):
                            c, r = _circumcircle(p, q, s)
    return c, r


def _circumcircle(a: geo.Point, b: geo.Point, c: geo.Point) -> tuple[geo.Point, float]:
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if d == 0:  # collinear: the circle on the farthest pair
        p, q = max(((a, b), (a, c), (b, c)), key=lambda pq: math.dist(*pq))
        return ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2), math.dist(p, q) / 2
    sq = [x * x + y * y for x, y in (a, b, c)]
    ux = (sq[0] * (b[1] - c[1]) + sq[1] * (c[1] - a[1]) + sq[2] * (a[1] - b[1])) / d
    uy = (sq[0] * (c[0] - b[0]) + sq[1] * (a[0] - c[0]) + sq[2] * (b[0] - a[0])) / d
    return (ux, uy), math.dist((ux, uy), a)


def smallest_circle(s: geo.NumShape) -> tuple[geo.Point, float]:
    """The smallest circle enclosing a nonempty shape, in closed form (centre, radius).

    A sector at least 180 degrees wide has two opposite points on its outer arc, so its circle is
    the disc of its outer radius. A narrower one is symmetric about its middle bearing, so the
    centre lies on that axis, at distance c; the farthest point of the sector is then an end of
    the outer arc, an end of the inner arc (the origin from range 0) or, for c < 0, the middle of
    the outer arc. Every point has a bearing within 90 degrees of the axis, so c >= 0 and the
    least of that maximum is at one of the two ends' distances' minima or where they are equal."""
    if isinstance(s, geo.NumBox):
        return ((s.a0 + s.a1) / 2, (s.l0 + s.l1) / 2), math.hypot(s.a1 - s.a0, s.l1 - s.l0) / 2
    if s.width >= 180:
        return (0.0, 0.0), s.r1
    half, r1, r0 = math.radians(s.width) / 2, s.r1, max(s.r0, 0.0)
    cos_a = math.cos(half)

    def farthest(c: float) -> float:
        outer = math.sqrt(max(r1 * r1 + c * c - 2 * r1 * c * cos_a, 0.0))
        inner = math.sqrt(max(r0 * r0 + c * c - 2 * r0 * c * cos_a, 0.0))
        return max(outer, inner, r1 - c)

    c = min([r1 * cos_a, r0 * cos_a, (r1 + r0) / (2 * cos_a), 0.0], key=farthest)
    mid = geo.polar(1.0, s.start + s.width / 2)
    return (c * mid[0], c * mid[1]), farthest(c)


def _arc(r: float, start: float, width: float, n: int, offset: float = 0.0) -> Points:
    """n + 1 points at radius r, every width / n degrees from start (+ offset steps)."""
    angles = np.radians(start + width * (np.arange(n + 1) + offset) / n)
    c, s = np.cos(angles), np.sin(angles)
    c[np.abs(c) < 1e-12], s[np.abs(s) < 1e-12] = 0.0, 0.0
    return np.stack([r * c, r * s], axis=-1)


def closure_points(s: geo.NumShape, step: float = STEP) -> Points:
    """Points of the shape's closure: a box's corners; a sector's arcs every ``step`` degrees or
    less, their ends, and the origin if the range starts at 0."""
    if isinstance(s, geo.NumBox):
        return np.array([(s.a0, s.l0), (s.a1, s.l0), (s.a1, s.l1), (s.a0, s.l1)], dtype=float)
    n = max(1, math.ceil(s.width / step))
    inner = _arc(s.r0, s.start, s.width, n) if s.r0 > 0 else np.zeros((1, 2))
    return np.concatenate([_arc(s.r1, s.start, s.width, n), inner])


def hull_points(s: geo.NumShape, step: float = STEP) -> Points:
    """Points whose convex hull contains the shape: a box's corners; for a sector, the polygon
    circumscribing its outer arc (tangent to it every ``step`` degrees or less) and the points of
    its inner arc, or the origin."""
    if isinstance(s, geo.NumBox):
        return closure_points(s)
    n = max(2, math.ceil(s.width / step))
    corners = _arc(s.r1 / math.cos(math.radians(s.width / n) / 2), s.start, s.width, n, 0.5)[:-1]
    return np.concatenate([corners, closure_points(s, step)])


def _convex(s: geo.NumShape) -> bool:
    return isinstance(s, geo.NumBox) or (s.r0 <= 0 and s.width <= 180) or s.width >= 360


def sensor_fit(shape: geo.NumShape, radius: float, fov: float | None, options: CheckOptions) -> Fit:
    """Some position and heading of an observer with this range and field of view (radians;
    None: all round) puts the whole nonempty shape in its footprint (see the module docstring)."""
    limit = radius * (1 + TOL)
    if fov is None or fov >= math.tau:
        centre, r = smallest_circle(shape)
        return Fit("fits", Placement(centre, 0.0)) if r <= limit else Fit("no")
    if not fov > 0:  # a ray at most, and a nonempty region has an area
        return Fit("no")
    if isinstance(shape, geo.NumSector) and shape.width >= 360:
        rho, half = shape.r1, min(fov, math.pi) / 2
        back = rho / math.sin(half)
        return Fit("fits", Placement((-back, 0.0), 0.0)) if back + rho <= limit else Fit("no")
    if _convex(shape) or fov <= math.pi:
        opening = min(fov, math.pi)
        return _search(shape, radius, opening, opening, options)
    assert isinstance(shape, geo.NumSector)
    on_axis = _on_axis(shape, limit, fov)
    if on_axis is not None:
        return Fit("fits", on_axis)
    found = _search(shape, radius, math.pi, fov, options)
    if found.status == "unknown" and not report.out_of_time(found.reason):
        why = "a field of view over 180 degrees around a region that is not convex"
        return Fit("unknown", reason=why + " is decided only in part")
    return found


def _on_axis(s: geo.NumSector, limit: float, fov: float) -> Placement | None:
    """A placement of a sensor wider than 180 degrees on the sector's axis, looking along it, if
    one holds the whole sector: the observer at its centre, or moved towards the sector (into its
    hole) or away from it (into its notch).

    In the frame where the axis is the x axis, the observer at (d, 0) and the blind wedge of
    opening b = 360° - fov pointing back along it, a point (x, y) with y >= 0 is seen when
    tan(b / 2)·x + y >= tan(b / 2)·d (and symmetrically below the axis): the least of that linear
    function over the sector's upper half bounds d from above. The farthest point's distance is
    convex in d, so its least value under that bound is found by a search in one variable."""
    t = math.tan((math.tau - fov) / 2)
    upper = geo.NumSector(s.r0, s.r1, 0.0, s.width / 2)
    whole = geo.NumSector(s.r0, s.r1, (-s.width / 2) % 360.0, s.width)
    top = _extreme(upper, lambda x, y: t * x + y, min, (-t, -1.0)) / t

    def far(d: float) -> float:
        return _extreme(whole, lambda x, y: math.hypot(x - d, y), max, (-d, 0.0))

    lo, hi = -limit, min(top, limit)
    if hi < lo:
        return None
    for _ in range(200):  # ternary search of a convex function
        if hi - lo <= 1e-12 * limit:
            break
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        lo, hi = (lo, m2) if far(m1) <= far(m2) else (m1, hi)
    d = min(lo, top)
    if far(d) > limit:
        return None
    mid = s.start + s.width / 2
    u = geo.polar(1.0, mid)
    return Placement((d * u[0], d * u[1]), math.radians(mid))


Level = tuple[Points, tuple[geo.Point, float]]


def _level(points: Points) -> Level:
    """The points that matter (their convex hull's vertices) and their smallest enclosing circle."""
    hull = convex_hull(points)
    return hull, enclosing_circle(_tuples(hull))


def _search(
    shape: geo.NumShape, radius: float, accept: float, prune: float, options: CheckOptions
) -> Fit:
    """Branch and bound over the heading: "fits" where points whose hull holds the shape fit the
    sector of opening ``accept`` (≤ 180 degrees), "no" where points of its closure fit not even
    the sector of opening ``prune`` for any heading. Arcs are sampled coarsely first (every
    ``COARSE`` degrees), which settles most headings, then every ``STEP`` degrees."""
    limit = radius * (1 + TOL)
    inner = [_level(closure_points(shape, step)) for step in (COARSE, STEP)]
    outer = [_level(hull_points(shape, step)) for step in (COARSE, STEP)]
    if inner[-1][1][1] > limit:
        return Fit("no")

    def placed(heading: float) -> Placement | None:
        """A placement at this heading: the apex best for the closure's points if the whole shape
        fits there (checked in closed form), else the one best for the outer points."""
        need, _, apex = least_range(*inner[-1], heading, accept, limit)
        if need <= limit and holds(shape, Placement(apex, heading), limit, accept):
            return Placement(apex, heading)
        for pts in outer:
            need, _, apex = least_range(*pts, heading, accept, limit)
            if need <= limit:
                return Placement(apex, heading)
        return None

    if isinstance(shape, geo.NumSector):  # a sector's own axis first: the best of a narrow one
        found = placed(math.radians(shape.start + shape.width / 2))
        if found is not None:
            return Fit("fits", found)
    todo = [(math.tau * (k + 0.5) / 36, math.tau / 36) for k in range(36)]
    for _ in range(MAX_INTERVALS):
        if not todo:
            return Fit("no")
        if options.out_of_time():
            return Fit("unknown", reason=options.budget_reason())
        heading, width = todo.pop()
        if any(least_range(*pts, heading, prune + width, limit)[1] > limit for pts in inner):
            continue
        found = placed(heading)
        if found is not None:
            return Fit("fits", found)
        if width < MIN_WIDTH:
            break
        todo += [(heading - width / 4, width / 2), (heading + width / 4, width / 2)]
    return Fit("unknown", reason="the region fits its best placement only just, within rounding")


def holds(shape: geo.NumShape, p: Placement, radius: float, opening: float) -> bool:
    """The closed shape lies in the sector of this placement, range and opening (at most 180
    degrees), up to ``TOL`` of the range: its farthest point is within range, and its least
    extent along each inward normal of the wedge's edges is not behind the apex. Both extremes
    lie at the shape's corners or, on an arc, where the arc faces the apex or the normal."""
    ox, oy = p.apex
    slack = TOL * radius
    if _extreme(shape, lambda x, y: math.hypot(x - ox, y - oy), max, (-ox, -oy)) > radius + slack:
        return False
    half = opening / 2
    normals = [p.heading] if half >= math.pi / 2 else [p.heading - half, p.heading + half]
    turn = math.pi / 2 if half < math.pi / 2 else 0.0
    for k, angle in enumerate(normals):
        a = angle + (turn if k == 0 else -turn)
        nx, ny = math.cos(a), math.sin(a)

        def along(x: float, y: float, nx: float = nx, ny: float = ny) -> float:
            return nx * (x - ox) + ny * (y - oy)

        if _extreme(shape, along, min, (-nx, -ny)) < -slack:
            return False
    return True


def _extreme(
    shape: geo.NumShape,
    f: Callable[[float, float], float],
    pick: Callable[[Iterable[float]], float],
    facing: geo.Point,
) -> float:
    """The max (or min) of f over the closed shape, for f a distance from a point or a linear
    function: at a corner, or on the outer arc at the bearing ``facing`` (if the arc has it)."""
    if isinstance(shape, geo.NumBox):
        corners = [
            (shape.a0, shape.l0),
            (shape.a1, shape.l0),
            (shape.a1, shape.l1),
            (shape.a0, shape.l1),
        ]
        return pick(f(x, y) for x, y in corners)
    ends = [
        geo.polar(r, b)
        for r in {shape.r1, max(shape.r0, 0.0)}
        for b in (shape.start, shape.start + shape.width)
    ]
    if facing != (0.0, 0.0):
        bearing = math.degrees(math.atan2(facing[1], facing[0])) % 360.0
        if geo.in_bearing(bearing, shape.start, shape.width):
            ends.append(geo.polar(shape.r1, bearing))
    return pick(f(x, y) for x, y in ends)


def convex_hull(points: Points) -> Points:
    """The vertices of the points' convex hull (Andrew's monotone chain; collinear ones dropped)."""
    pts = sorted(set(_tuples(points)))
    if len(pts) <= 2:
        return np.array(pts, dtype=float)

    def chain(seq: list[geo.Point]) -> list[geo.Point]:
        out: list[geo.Point] = []
        for p in seq:
            while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(chain(pts) + chain(pts[::-1]), dtype=float)


def _turn(o: geo.Point, a: geo.Point, b: geo.Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _tuples(points: Points) -> list[geo.Point]:
    return [(float(x), float(y)) for x, y in points]


def least_range(
    points: Points,
    circle: tuple[geo.Point, float],
    heading: float,
    opening: float,
    radius: float,
) -> tuple[float, float, geo.Point]:
    """The least range of a sector of this heading and opening that holds the points, over every
    apex: (an upper bound reached at ``apex``, a lower bound, apex). ``circle`` is the points'
    smallest enclosing circle. An opening over 180 degrees is relaxed to the half-plane that holds
    every point of such a sector within ``radius`` of its apex, so the bounds are then only a
    lower bound of that sector's (the apex is not a placement in it)."""
    c, s = math.cos(heading), math.sin(heading)
    turned = points @ np.array([[c, -s], [s, c]])  # (ahead, left) in the heading's frame
    (cx, cy), _ = circle
    centre = np.array([cx * c + cy * s, -cx * s + cy * c])
    if opening < math.pi:
        t = math.tan(opening / 2)
        m1, m2 = (
            float(np.min(t * turned[:, 0] - turned[:, 1])),
            float(np.min(t * turned[:, 0] + turned[:, 1])),
        )
        if t * centre[0] - centre[1] <= m1 and t * centre[0] + centre[1] <= m2:
            found = _farthest(turned, centre[None, :])[0]
            return found, found * (1 - 1e-12), _unturn(centre, c, s)
        with np.errstate(all="ignore"):
            tip = np.array([(m1 + m2) / (2 * t), (m2 - m1) / 2])
            far = float(np.max(np.hypot(*(turned - tip).T)))
        if not math.isfinite(far):  # an opening too narrow for floats: no finite range holds it
            return math.inf, math.inf, _unturn(centre, c, s)
        half = opening / 2
        rays = [
            np.array([-math.cos(half), -math.sin(half)]),
            np.array([-math.cos(half), math.sin(half)]),
        ]
        ends = [_minimise(turned, tip, d, 0.0, 2 * far) for d in rays]
        value, _, at = min(ends, key=lambda e: e[0])
        return value, min(e[1] for e in ends), _unturn(at, c, s)
    # a point of such a sector is at most min(opening / 2, 180°) off the heading, and within radius
    shift = -radius * math.cos(min(opening / 2, math.pi)) if opening > math.pi else 0.0
    x = float(np.min(turned[:, 0])) + max(shift, 0.0)
    if centre[0] <= x:
        found = _farthest(turned, centre[None, :])[0]
        return found, found * (1 - 1e-12), _unturn(centre, c, s)
    lo, hi = float(np.min(turned[:, 1])), float(np.max(turned[:, 1]))
    value, lower, at = _minimise(turned, np.array([x, 0.0]), np.array([0.0, 1.0]), lo, hi)
    return value, lower, _unturn(at, c, s)


def _farthest(points: Points, apexes: Points) -> Points:
    """The distance from each apex (k, 2) to the farthest of the points (n, 2) → (k,)."""
    d = points[None, :, :] - apexes[:, None, :]
    result: Points = np.sqrt(np.max(np.sum(d * d, axis=-1), axis=1))
    return result


def _minimise(
    points: Points, origin: Points, direction: Points, lo: float, hi: float
) -> tuple[float, float, Points]:
    """The least farthest-point distance from origin + u·direction (a unit vector), u in
    [lo, hi]: (value reached, lower bound, where). The distance is convex and 1-Lipschitz in u, so
    a grid's best point brackets the minimum between its neighbours, and the bracket's width
    bounds how far below the best value the minimum can be."""
    scale = max(abs(lo), abs(hi), 1e-300)
    for _ in range(100):
        u = np.linspace(lo, hi, 33)
        values = _farthest(points, origin[None, :] + u[:, None] * direction[None, :])
        j = int(np.argmin(values))
        lo, hi = float(u[max(j - 1, 0)]), float(u[min(j + 1, 32)])
        if hi - lo <= 1e-11 * scale or hi <= lo:
            break
    return float(values[j]), float(values[j]) - (hi - lo), origin + u[j] * direction


def _unturn(p: Points, c: float, s: float) -> geo.Point:
    return float(p[0] * c - p[1] * s), float(p[0] * s + p[1] * c)


def sensors(model: Model, vis: SensorVisibility) -> list[tuple[float, float | None]]:
    """(range, field of view) of every observer type, without repeats."""
    out = []
    for agent in model.agents.values():
        env = Env(agent.values)
        fov = float(evaluate(vis.fov, env)) if vis.fov is not None else None
        out.append((float(evaluate(vis.range, env)), fov))
    return sorted(set(out), key=lambda x: (-x[0], x[1] or 0.0))


Cache = dict[tuple[geo.NumShape, float, float | None], Fit]


def check_sensor(model: Model, vis: SensorVisibility, options: CheckOptions) -> list[Diagnostic]:
    """A sensor visibility → a finding for each region some target type cannot have measured
    (solver-unknown where that is not decided)."""
    observers, cache, out = sensors(model, vis), Cache(), []
    for region in model.regions.values():
        verdicts = {
            a.name: fit(region, a.values, observers, options, cache) for a in model.agents.values()
        }
        bad = [a for a, v in verdicts.items() if v.status == "no"]
        undecided = [a for a, v in verdicts.items() if v.status == "unknown"]
        if bad:
            out.append(unmonitorable(model, region, vis, bad))
        if undecided:
            out.append(undecided_fit(model, region, undecided, verdicts[undecided[0]].reason))
    return out


def fit(
    region: Region,
    values: dict[str, float] | object,
    observers: list[tuple[float, float | None]],
    options: CheckOptions,
    cache: Cache | None = None,
) -> Fit:
    """A region of a target type → whether an observer of some type fits it ("empty" if it has
    no point). Shapes with equal values share their answers through ``cache``."""
    shape = geo.numeric_shape(region.shape, values)  # type: ignore[arg-type]
    if geo.empty_reason(shape) is not None:
        return Fit("empty")
    cache = {} if cache is None else cache
    answers = []
    for radius, fov in observers:
        key = (shape, radius, fov)
        if key not in cache:
            cache[key] = sensor_fit(shape, radius, fov, options)
        if cache[key].status == "fits":
            return cache[key]
        answers.append(cache[key])
    return next((a for a in answers if a.status == "unknown"), Fit("no"))


def _for(model: Model, agents: list[str]) -> str:
    if len(agents) == len(model.agents):
        return ""
    return f" (for agent type{'s' * (len(agents) > 1)} {report.names(agents)})"


def undecided_fit(model: Model, region: Region, agents: list[str], reason: str) -> Diagnostic:
    """The solver-unknown finding of a region whose fit is not decided."""
    if report.out_of_time(reason):
        hint = report.BUDGET_HINT
    elif reason.startswith("a field of view"):
        hint = "split the region into sectors from range 0 at most 180 degrees wide, which are "
        hint += "decided exactly, or give the sensor more range"
    else:
        hint = "give the sensor a little more range, or the region a little less, to decide it"
    return Diagnostic(
        "solver-unknown",
        "warning",
        f"could not decide whether some observer can measure region `{region.name}` wholly"
        f"{_for(model, agents)} ({reason}); nothing is claimed about it",
        region.span,
        hint,
    )


def unmonitorable(
    model: Model, region: Region, vis: SensorVisibility, bad: list[str]
) -> Diagnostic:
    """The finding for one region: the footprint it needs, and the best one there is."""
    shape = geo.numeric_shape(region.shape, model.agents[bad[0]].values)
    need = smallest_circle(shape)[1]
    best = max(r for r, _ in sensors(model, vis))
    if vis.fov is None:
        found = (
            f"it needs a sensor range of at least {report.number(need)} (the radius of its "
            f"smallest enclosing circle), and the largest is {report.number(best)}"
        )
    else:
        found = (
            "it fits in no sensing sector of the observers, at any position and heading "
            f"(range {report.number(best)} at most)"
        )
    return Diagnostic(
        "unmonitorable",
        "warning",
        f"region `{region.name}` cannot be measured wholly by any observer: {found}"
        f"{_for(model, bad)}",
        region.span,
        "raise the sensor range (or field of view), or split the region into smaller ones: "
        "otherwise its sub-event is never known exactly and Theorem 1 does not apply",
    )
