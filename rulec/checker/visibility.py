"""Visibility: the visibility model → ``unmonitorable`` findings (a null column of V).

A region no observer can measure wholly has a sub-event that consensus never makes exact, so
Theorem 1 does not apply to it (LANGUAGE.md §4.5):

- ``visibility table``: a region listed in no row's ``sees`` is measured by no observer;
- ``visibility { sensor range R [fov F] }``: the region, placed at the target's pose, must lie
  wholly inside the observer's footprint, the disc of radius R around it or, with ``fov``, the
  sector of that radius and opening F around a heading the observer may choose. A region is
  unmonitorable for a target type when no position (and heading) of an observer of any type fits it.
  Points of the region's closure (its corners and its arcs sampled every few degrees) must fit: when
  even they cannot, neither can the region, so the claim is a proof; a region that only just fits,
  between the samples, is not reported.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence

import z3

from rulec.checker import geometry as geo
from rulec.checker import report
from rulec.checker.context import CheckOptions
from rulec.checker.encode import num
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


def enclosing_radius(points: Sequence[geo.Point]) -> float:
    """The radius of the smallest circle enclosing the points (Welzl's incremental algorithm)."""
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
    return r


def _circumcircle(a: geo.Point, b: geo.Point, c: geo.Point) -> tuple[geo.Point, float]:
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if d == 0:  # collinear: the circle on the farthest pair
        p, q = max(((a, b), (a, c), (b, c)), key=lambda pq: math.dist(*pq))
        return ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2), math.dist(p, q) / 2
    sq = [x * x + y * y for x, y in (a, b, c)]
    ux = (sq[0] * (b[1] - c[1]) + sq[1] * (c[1] - a[1]) + sq[2] * (a[1] - b[1])) / d
    uy = (sq[0] * (c[0] - b[0]) + sq[1] * (a[0] - c[0]) + sq[2] * (b[0] - a[0])) / d
    return (ux, uy), math.dist((ux, uy), a)


MIN_WIDTH = math.radians(0.01)  # narrowest heading interval before giving up
MAX_QUERIES = 4000


def fits_sector(points: Sequence[geo.Point], radius: float, fov: float, timeout_ms: int) -> str:
    """Some apex and heading put every point in the sector (radius, opening ``fov`` radians):
    "sat", "unsat" or "unknown".

    Branch and bound over the heading: a heading interval of width w is ruled out when the points
    fit no sector opened by fov + w at its centre (that sector contains those of the whole
    interval); it is a fit when they fit the exact sector at its centre; else it is halved."""
    if enclosing_radius(points) > radius * (1 + 1e-9):
        return "unsat"
    solver = z3.Solver()
    solver.set("timeout", timeout_ms)
    todo = [(math.tau * (k + 0.5) / 36, math.tau / 36) for k in range(36)]
    for _ in range(MAX_QUERIES):
        if not todo:
            return "unsat"
        heading, width = todo.pop()
        widened = _fits_at(solver, points, radius, fov + width, heading)
        if widened == "unsat":
            continue
        if _fits_at(solver, points, radius, fov, heading) == "sat":
            return "sat"
        if width < MIN_WIDTH or widened == "unknown":
            return "unknown"
        todo += [(heading - width / 4, width / 2), (heading + width / 4, width / 2)]
    return "unknown"


def _fits_at(
    solver: z3.Solver, points: Sequence[geo.Point], radius: float, fov: float, heading: float
) -> str:
    """Some apex puts every point in the sector of this heading: in closed form up to 90 degrees,
    else by Z3 (linear in the apex for the wedge, convex for the range)."""
    if fov <= 0:
        return "unsat"
    if fov <= math.pi / 2:
        need = _apex_range(points, fov, heading)
        return "sat" if need <= radius * (1 + 1e-9) else "unsat"
    return _fits_z3(solver, points, radius, fov, heading)


def _apex_range(points: Sequence[geo.Point], fov: float, heading: float) -> float:
    """The range a sector of this heading and opening (≤ 90 degrees) needs to hold the points.

    The apexes from which every point lies in the wedge form a cone opening backwards from a tip
    o*; for an opening ≤ 90 degrees, moving the apex back from o* brings no point closer, so the
    range needed is the distance from o* to the farthest point."""
    c, s, t = math.cos(heading), math.sin(heading), math.tan(fov / 2)
    turned = [(x * c + y * s, -x * s + y * c) for x, y in points]
    m1 = min(t * x - y for x, y in turned)
    m2 = min(t * x + y for x, y in turned)
    tip = ((m1 + m2) / (2 * t), (m2 - m1) / 2)
    return max(math.dist(tip, p) for p in turned)


def _fits_z3(
    solver: z3.Solver, points: Sequence[geo.Point], radius: float, fov: float, heading: float
) -> str:
    ox, oy = z3.Reals("o:x o:y")
    lo, hi = _direction(heading - fov / 2), _direction(heading + fov / 2)
    solver.push()
    try:
        for px, py in points:
            wx, wy = num(px) - ox, num(py) - oy
            solver.add(wx * wx + wy * wy <= num(radius) ** 2)
            if fov >= math.tau:
                continue
            cross_lo, cross_hi = lo[0] * wy - lo[1] * wx, hi[0] * wy - hi[1] * wx
            if fov <= math.pi:
                solver.add(cross_lo >= 0, cross_hi <= 0)
            else:
                solver.add(z3.Not(z3.And(cross_hi > 0, cross_lo < 0)))
        return str(solver.check())
    finally:
        solver.pop()


def _direction(angle: float) -> tuple[z3.ArithRef, z3.ArithRef]:
    return num(math.cos(angle)), num(math.sin(angle))


def sensors(model: Model, vis: SensorVisibility) -> list[tuple[float, float | None]]:
    """(range, field of view) of every observer type, without repeats."""
    out = []
    for agent in model.agents.values():
        env = Env(agent.values)
        fov = float(evaluate(vis.fov, env)) if vis.fov is not None else None
        out.append((float(evaluate(vis.range, env)), fov))
    return sorted(set(out), key=lambda x: (-x[0], x[1] or 0.0))


def check_sensor(model: Model, vis: SensorVisibility, options: CheckOptions) -> list[Diagnostic]:
    """A sensor visibility → a finding for each region some target type cannot have measured."""
    out = []
    for region in model.regions.values():
        verdicts = {
            a.name: fit(region, a.values, sensors(model, vis), options)
            for a in model.agents.values()
        }
        bad = [a for a, v in verdicts.items() if v not in ("fits", "empty")]
        if bad:
            out.append(unmonitorable(model, region, vis, bad, verdicts[bad[0]]))
    return out


def fit(
    region: Region,
    values: dict[str, float] | object,
    observers: list[tuple[float, float | None]],
    options: CheckOptions,
) -> str:
    """A region of a target type → "fits", "empty", "unknown" or the width it needs."""
    shape = geo.numeric_shape(region.shape, values)  # type: ignore[arg-type]
    if geo.empty_reason(shape) is not None:
        return "empty"
    answers = [_fits(shape, r, f, options) for r, f in observers]
    if "fits" in answers:
        return "fits"
    return "unknown" if "unknown" in answers else "no"


def _fits(shape: geo.NumShape, radius: float, fov: float | None, options: CheckOptions) -> str:
    if fov is None or fov >= 2 * math.pi:
        return "fits" if enclosing_radius(geo.boundary(shape)) <= radius * (1 + 1e-9) else "no"
    answer = fits_sector(geo.boundary(shape, 10.0), radius, fov, options.timeout_ms)
    return {"sat": "fits", "unsat": "no"}.get(answer, "unknown")


def unmonitorable(
    model: Model, region: Region, vis: SensorVisibility, bad: list[str], verdict: str
) -> Diagnostic:
    """The finding for one region: the footprint it needs, and the best one there is."""
    suffix = (
        ""
        if len(bad) == len(model.agents)
        else f" (for agent type{'s' * (len(bad) > 1)} {report.names(bad)})"
    )
    shape = geo.numeric_shape(region.shape, model.agents[bad[0]].values)
    need = enclosing_radius(geo.boundary(shape))
    best = max(r for r, _ in sensors(model, vis))
    if verdict == "unknown":
        what = f"whether some observer can measure region `{region.name}` wholly"
        return report.unknown(region.span, what + suffix, "timeout or nonlinear arithmetic")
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
        f"region `{region.name}` cannot be measured wholly by any observer: {found}{suffix}",
        region.span,
        "raise the sensor range (or field of view), or split the region into smaller ones: "
        "otherwise its sub-event is never known exactly and Theorem 1 does not apply",
    )
