"""Cross-check of rulec.checker against brute force, on random small rulesets (hypothesis).

The rulesets' guards and properties read sub-events only, over five regions whose arrangement is
known independently: nested discs, an annulus, a half-plane sector and a box. The cells of the
arrangement are the membership signatures of the points of an integer grid (independent membership
code below). An assignment of the sub-events is realisable when every occupied region has a cell
in it that lies in no empty region. Brute force enumerates the realisable assignments and evaluates
guards and properties with the reference interpreter; the checker must find exactly the same
conflicts, redundancies, dead rules, unreachable modes, chattering, and property verdicts.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec import expr as ex
from rulec.checker import check_model
from rulec.model import evaluate as ev
from rulec.model.ir import Model
from rulec.pipeline import front_end_text


def _bearing(a: float, left: float) -> float:
    return math.degrees(math.atan2(left, a)) % 360


SHAPES: dict[str, tuple[str, Callable[[float, float], bool]]] = {
    "D1": ("disc(radius 10)", lambda a, left: math.hypot(a, left) < 10),
    "D2": ("disc(radius 20)", lambda a, left: math.hypot(a, left) < 20),
    "Ring": (
        "sector(range 5 .. 25, bearing 0 .. 360)",
        lambda a, left: 5 <= math.hypot(a, left) < 25,
    ),
    "Front": (
        "sector(range 0 .. 30, bearing 270 .. 90)",
        lambda a, left: math.hypot(a, left) < 30 and not 90 <= _bearing(a, left) < 270,
    ),
    "Left": (
        "box(ahead -30 .. 30, left 0 .. 30)",
        lambda a, left: -30 <= a < 30 and 0 <= left < 30,
    ),
}
NAMES = list(SHAPES)
CELLS = {
    frozenset(n for n, (_, inside) in SHAPES.items() if inside(a, left))
    for a in range(-36, 37)
    for left in range(-36, 37)
}
ASSIGNMENTS = [
    dict(zip(NAMES, bits, strict=True)) for bits in itertools.product((False, True), repeat=5)
]


def realisable(s: dict[str, bool]) -> bool:
    occupied = {n for n, v in s.items() if v}
    return all(any(n in cell and cell <= occupied for cell in CELLS) for n in occupied)


FEASIBLE = [s for s in ASSIGNMENTS if realisable(s)]


# --- random rulesets ----------------------------------------------------------------------------

ATOMS = [*NAMES, "e0"]
formulas = st.recursive(
    st.sampled_from(ATOMS),
    lambda sub: st.one_of(
        st.builds(lambda a: f"not ({a})", sub),
        st.builds(lambda a, b: f"({a}) and ({b})", sub, sub),
        st.builds(lambda a, b: f"({a}) or ({b})", sub, sub),
    ),
    max_leaves=4,
)


@dataclass(frozen=True)
class Ruleset:
    text: str
    modes: int


@st.composite
def rulesets(draw: st.DrawFn) -> Ruleset:
    """A random ruleset: 2 to 4 modes, up to 6 rules (some `*`), one event, one property."""
    n = draw(st.integers(2, 4))
    modes = [f"M{i}" for i in range(n)]
    lines = [
        "ruleset random",
        "period 1.0",
        "accuracy 1.0",
        "state x",
        "input u in {0}",
        "pose x, 0 heading 0",
        "dynamics {",
        "  der x = 0",
        "}",
    ]
    lines += [f"region {name} = {shape}" for name, (shape, _) in SHAPES.items()]
    lines.append(f"event e0 = {draw(formulas).replace('e0', 'D1')}")
    lines += [f"mode {m}{' initial' if i == 0 else ''} {{ u = 0 }}" for i, m in enumerate(modes)]
    for _ in range(draw(st.integers(1, 6))):
        target = draw(st.sampled_from(modes))
        source = draw(st.sampled_from([*modes, "*"]))
        if source == target:
            source = "*"
        lines.append(f"rule {source} -> {target} when {draw(formulas)}")
    lines.append(f"property p: always {draw(properties(modes))}")
    return Ruleset("\n".join(lines) + "\n", n)


def properties(modes: list[str]) -> st.SearchStrategy[str]:
    mode = st.sampled_from(modes)
    return st.one_of(
        st.builds(lambda f, m: f"(({f}) implies in {m})", formulas, mode),
        st.builds(lambda a, b: f"(in {a} implies next(not in {b}))", mode, mode),
        st.builds(lambda f, m: f"(next({f}) implies not in {m})", formulas, mode),
    )


# --- brute force --------------------------------------------------------------------------------


def holds(model: Model, e: ex.Expr, s: dict[str, bool]) -> bool:
    return bool(ev.evaluate(e, ev.Env(model.values(), model, subevents=s)))


def pairs(model: Model) -> set[tuple[int, int, bool]]:
    """(earlier rule, later rule, same target) for rules that leave a common mode."""
    out = set()
    for mode in model.modes:
        rs = model.rules_from(mode)
        for i, r in enumerate(rs):
            out |= {(r.index, q.index, r.target == q.target) for q in rs[i + 1 :]}
    return out


def reachable(model: Model) -> set[str]:
    seen, todo = {model.initial_mode}, [model.initial_mode]
    while todo:
        mode = todo.pop()
        for s in FEASIBLE:
            nxt = ev.step(model, mode, s, {})
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def chatters(model: Model, reach: set[str]) -> bool:
    for s in FEASIBLE:
        step = {m: ev.step(model, m, s, {}) for m in reach}
        for start in reach:
            path, m = [], start
            while m not in path:
                path.append(m)
                m = step[m]
            if len(path) - path.index(m) > 1:
                return True
    return False


def value(model: Model, e: ex.Expr, run: list[tuple[str, dict[str, bool]]], k: int) -> bool:
    """A property at step k of a run of (mode, sub-events) pairs."""
    match e:
        case ex.InMode(mode=m):
            return run[k][0] == m
        case ex.Next(arg=a):
            return value(model, a, run, k + 1)
        case ex.Not(arg=a):
            return not value(model, a, run, k)
        case ex.And(left=a, right=b):
            return value(model, a, run, k) and value(model, b, run, k)
        case ex.Or(left=a, right=b):
            return value(model, a, run, k) or value(model, b, run, k)
        case ex.Implies(left=a, right=b):
            return not value(model, a, run, k) or value(model, b, run, k)
    return holds(model, e, run[k][1])


def violated(model: Model, reach: set[str]) -> bool:
    """Some reachable mode and two steps of inputs make the property false (it looks ≤ 1 ahead)."""
    prop = model.properties[0].expr
    for prev, s1, s2 in itertools.product(reach, FEASIBLE, FEASIBLE):
        m1 = ev.step(model, prev, s1, {})
        run = [(m1, s1), (ev.step(model, m1, s2, {}), s2)]
        if not value(model, prop, run, 0):
            return True
    return False


def brute(model: Model) -> dict[str, object]:
    lines = {r.index: r.span.line for r in model.rules}
    can = {r.index: any(holds(model, r.guard, s) for s in FEASIBLE) for r in model.rules}
    both = {
        (i, j, same)
        for i, j, same in pairs(model)
        if any(
            holds(model, model.rules[i].guard, s) and holds(model, model.rules[j].guard, s)
            for s in FEASIBLE
        )
    }
    reach = reachable(model)
    return {
        "conflict": {(lines[j], lines[i]) for i, j, same in both if not same},
        "redundant": {(lines[j], lines[i]) for i, j, same in both if same},
        "dead-rule": {lines[i] for i, ok in can.items() if not ok},
        "unreachable-mode": {model.modes[m].span.line for m in model.modes if m not in reach},
        "chattering": chatters(model, reach),
        "property-violated": violated(model, reach),
    }


def checked(model: Model) -> dict[str, object]:
    found = check_model(model)
    assert not [d for d in found if d.code == "solver-unknown"], found

    def of(code: str) -> list:  # type: ignore[type-arg]
        return [d for d in found if d.code == code]

    return {
        "conflict": {(d.span.line, d.related[0].span.line) for d in of("conflict") if d.span},
        "redundant": {(d.span.line, d.related[0].span.line) for d in of("redundant") if d.span},
        "dead-rule": {d.span.line for d in of("dead-rule") if d.span},
        "unreachable-mode": {d.span.line for d in of("unreachable-mode") if d.span},
        "chattering": bool(of("chattering")),
        "property-violated": bool(of("property-violated")),
    }


def test_the_arrangement_has_the_cells_it_should() -> None:
    assert frozenset({"D1", "D2", "Front", "Left"}) in CELLS  # the origin and its neighbours
    assert not any("D1" in c and "D2" not in c for c in CELLS)  # D1 ⊆ D2
    assert len(FEASIBLE) < len(ASSIGNMENTS)


@settings(
    max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(rulesets())
def test_the_checker_agrees_with_brute_force(r: Ruleset) -> None:
    fe = front_end_text(r.text, "random.rules")
    assert fe.ok, (r.text, [d.message for d in fe.diagnostics])
    model = fe.require_model()
    assert checked(model) == brute(model), r.text
