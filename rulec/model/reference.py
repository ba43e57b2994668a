"""Reference semantics beyond :mod:`rulec.model.evaluate`, written plainly, one situation at a time.

The oracle of the code generator's tests: region membership and sub-events (LANGUAGE.md §4.1), and
the exact successor set (§4.8) by brute force over every completion of the unknowns.

Region membership compares squared distances (``r0*r0 <= a*a + l*l < r1*r1``) and bearings as
``degrees(atan2(left, ahead)) mod 360`` in ``[b0, b1)`` (wrapping; full when ``b1 - b0 >= 360``),
with numpy's ``atan2``, ``cos`` and ``sin`` as the runtime's geometry computes them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping

from rulec import expr as ex
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import DEFAULT_AGENT, Box, Disc, Model, Sector
from rulec.runtime import numeric as _num


def _mod360(x: float) -> float:
    r = x % 360.0
    return r - 360.0 if r >= 360.0 else r


def in_bearing(brg: float, b0: float, b1: float) -> bool:
    """Bearing (degrees, [0, 360)) in the half-open, possibly wrapping interval [b0, b1)."""
    if b1 - b0 >= 360.0:
        return True
    return _mod360(brg - b0 % 360.0) < (b1 - b0) % 360.0


def in_region(
    model: Model,
    region: str,
    ahead: float,
    left: float,
    agent: str = DEFAULT_AGENT,
    course: float = math.nan,
    up: float = math.nan,
) -> bool:
    """The body-frame point (ahead, left) lies in the region of an agent of type ``agent``, its
    relative course (radians) and height passing the region's filters (NaN passes none)."""
    env = Env(model.values(agent))

    def v(e: ex.Expr) -> float:
        return float(evaluate(e, env))

    for f in model.regions[region].filters:
        if f.quantity == "height" and not v(f.lo) <= up < v(f.hi):
            return False
        if f.quantity == "course" and not (
            math.isfinite(course)
            and in_bearing(_mod360(course * (180.0 / math.pi)), v(f.lo), v(f.hi))
        ):
            return False
    return _in_shape(model, region, ahead, left, v)


def _in_shape(
    model: Model, region: str, ahead: float, left: float, v: Callable[[ex.Expr], float]
) -> bool:
    shape = model.regions[region].shape
    d2 = ahead * ahead + left * left
    if isinstance(shape, Disc):
        radius = v(shape.radius)
        return radius > 0 and d2 < radius * radius
    if isinstance(shape, Box):
        return v(shape.a0) <= ahead < v(shape.a1) and v(shape.l0) <= left < v(shape.l1)
    assert isinstance(shape, Sector)
    r0, r1 = v(shape.r0), v(shape.r1)
    if not ((r0 <= 0 or d2 >= r0 * r0) and r1 > 0 and d2 < r1 * r1):
        return False
    brg = _mod360(_num.scalar(_num.atan2, left, ahead) * (180.0 / math.pi))
    return in_bearing(brg, v(shape.b0), v(shape.b1))


def body(pose: tuple[float, float, float], xy: tuple[float, float]) -> tuple[float, float]:
    """A world point in the body frame of ``pose``."""
    dx, dy = xy[0] - pose[0], xy[1] - pose[1]
    c, s = _num.scalar(_num.cos, pose[2]), _num.scalar(_num.sin, pose[2])
    return dx * c + dy * s, dy * c - dx * s


def subevents(
    model: Model,
    pose: tuple[float, ...],
    others: Iterable[tuple[float, ...]],
    agent: str = DEFAULT_AGENT,
) -> dict[str, bool]:
    """s_j = some other agent lies in region j placed at ``pose`` (x, y, heading[, altitude]);
    ``others`` are positions or poses (a heading or altitude not given is NaN)."""
    rel = []
    for p in others:
        q = (*p, math.nan, math.nan)
        own_z = pose[3] if len(pose) > 3 else math.nan
        rel.append((*body((pose[0], pose[1], pose[2]), (p[0], p[1])), q[2] - pose[2], q[3] - own_z))
    return {
        r: any(in_region(model, r, a, lf, agent, c, u) for a, lf, c, u in rel)
        for r in model.regions
    }


def _free_evaluate(e: ex.Expr, env: Env, free: Mapping[ex.Expr, bool]) -> bool:
    """A condition where the comparisons in ``free`` take their assigned values."""
    if isinstance(e, ex.Compare) and e in free:
        return free[e]
    match e:
        case ex.Not(arg=a):
            return not _free_evaluate(a, env, free)
        case ex.And(left=lhs, right=rhs):
            return _free_evaluate(lhs, env, free) and _free_evaluate(rhs, env, free)
        case ex.Or(left=lhs, right=rhs):
            return _free_evaluate(lhs, env, free) or _free_evaluate(rhs, env, free)
        case ex.Implies(left=lhs, right=rhs):
            return (not _free_evaluate(lhs, env, free)) or _free_evaluate(rhs, env, free)
        case ex.Cond(then=t, test=c, orelse=o):
            return _free_evaluate(t if _free_evaluate(c, env, free) else o, env, free)
        case ex.Ref(kind="event", name=n) if env.model is not None:
            return _free_evaluate(env.model.events[n].expr, env, free)
        case ex.Ref(kind="let", name=n) if env.model is not None:
            return _free_evaluate(env.model.lets[n].expr, env, free)
    return bool(evaluate(e, env))


def _comparisons(model: Model, exprs: Iterable[ex.Expr], unknown: set[str]) -> list[ex.Expr]:
    """Comparisons in the conditions (through events and lets) that read an unknown state."""
    found: list[ex.Expr] = []
    seen: set[tuple[str, str]] = set()
    memo: dict[tuple[str, str], bool] = {}
    todo = list(exprs)
    while todo:
        for node in todo.pop().walk():
            if isinstance(node, ex.Ref) and node.kind in ("event", "let"):
                if (node.kind, node.name) not in seen:
                    seen.add((node.kind, node.name))
                    todo.append(_definition(model, node.kind, node.name))
            elif (
                isinstance(node, ex.Compare)
                and node not in found
                and _reads(model, node, unknown, memo)
            ):
                found.append(node)
    return found


def _definition(model: Model, kind: str, name: str) -> ex.Expr:
    return model.events[name].expr if kind == "event" else model.lets[name].expr


def _reads(model: Model, e: ex.Expr, states: set[str], memo: dict[tuple[str, str], bool]) -> bool:
    """Whether ``e`` reads one of ``states``, through lets and events (each looked at once)."""
    for r in ex.refs(e):
        if r.kind == "state" and r.name in states:
            return True
        if r.kind in ("let", "event"):
            key = (r.kind, r.name)
            if key not in memo:
                memo[key] = False
                memo[key] = _reads(model, _definition(model, r.kind, r.name), states, memo)
            if memo[key]:
                return True
    return False


def successors(
    model: Model,
    modes: Iterable[str],
    subevents: Mapping[str, bool | None],
    state: Mapping[str, float | None],
    agent: str = DEFAULT_AGENT,
) -> set[str]:
    """Every δ(m, completion) for m in ``modes``, by brute force over all completions.

    Unknown sub-events are None (missing ones are False); a state given as None is unknown, and
    every comparison reading an unknown state is a free boolean.
    """
    unknown_s = [r for r in model.regions if r in subevents and subevents[r] is None]
    unknown_q = {s for s, v in state.items() if v is None}
    q = {s: float(v) for s, v in state.items() if v is not None}
    out: set[str] = set()
    for mode in modes:
        rules = model.rules_from(mode)
        free = _comparisons(model, [r.guard for r in rules], unknown_q)
        for s_vals in itertools.product((False, True), repeat=len(unknown_s)):
            s = {r: bool(subevents.get(r)) for r in model.regions} | dict(
                zip(unknown_s, s_vals, strict=True)
            )
            for c_vals in itertools.product((False, True), repeat=len(free)):
                env = Env(model.values(agent), model, state=q, subevents=s)
                assignment = dict(zip(free, c_vals, strict=True))
                fired = [r for r in rules if _free_evaluate(r.guard, env, assignment)]
                out.add(fired[0].target if fired else mode)
    return out


__all__ = ["body", "in_bearing", "in_region", "subevents", "successors"]
