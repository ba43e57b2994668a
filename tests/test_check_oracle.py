"""Property verdicts against an explicit-state oracle, on random small rulesets (hypothesis).

The oracle is written apart from the checker: its formulas are its own trees (printed to rules text
for the checker), its δ and its property semantics are implemented here, and region geometry is the
membership signatures of the points of an integer grid, by membership code of its own. It explores
the finite abstraction explicitly: the modes a step may start from, by breadth-first search over
every realisable assignment of the sub-events, and from each mode every sequence of d + 1 inputs
(d how far the property looks ahead through ``next``, ``within`` and ``until``, which the oracle
interprets directly, not by their expansion). The shortest violation is at the search distance of
the nearest mode from which some input sequence falsifies the property.

The checker must never say ``proved`` where the oracle finds a violation, never ``violated`` where
it finds none, find the violation at the same step, and print a run that the oracle replays: every
row's events and mode are those of the oracle's encoder and δ on the row's sub-events, and the
property fails at the marked step.
"""

from __future__ import annotations

import itertools
import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cache
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec.checker import check_model
from rulec.checker.context import Situation, Snapshot
from rulec.checker.properties import value
from rulec.diagnostics import Diagnostic
from rulec.pipeline import front_end_text

EXAMPLES = int(os.environ.get("RULEC_ORACLE_EXAMPLES", "500"))


def _bearing(a: float, left: float) -> float:
    return math.degrees(math.atan2(left, a)) % 360


Inside = Callable[[float, float], bool]
SHAPES: dict[str, tuple[str, Inside]] = {
    "Near": ("disc(radius 10)", lambda a, left: a * a + left * left < 100),
    "Wide": ("disc(radius 20)", lambda a, left: a * a + left * left < 400),
    "Ring": (
        "sector(range 10 .. 25, bearing 0 .. 360)",
        lambda a, left: 100 <= a * a + left * left < 625,
    ),
    "Front": (
        "sector(range 0 .. 30, bearing 270 .. 90)",
        lambda a, left: a * a + left * left < 900 and not 90 <= _bearing(a, left) < 270,
    ),
    "Port": (
        "box(ahead -30 .. 30, left 0 .. 30)",
        lambda a, left: -30 <= a < 30 and 0 <= left < 30,
    ),
    "Far": ("box(ahead 40 .. 50, left -5 .. 5)", lambda a, left: 40 <= a < 50 and -5 <= left < 5),
}
POINTS = [(a / 2, left / 2) for a in range(-110, 111) for left in range(-110, 111)]


@cache
def feasible(regions: tuple[str, ...]) -> tuple[Mapping[str, bool], ...]:
    """The realisable assignments of the sub-events of ``regions``: every occupied region has a
    point (a cell of the grid) lying in no empty region."""
    cells = {frozenset(n for n in regions if SHAPES[n][1](a, left)) for a, left in POINTS}
    out = []
    for bits in itertools.product((False, True), repeat=len(regions)):
        s = dict(zip(regions, bits, strict=True))
        occupied = {n for n, v in s.items() if v}
        if all(any(n in c and c <= occupied for c in cells) for n in occupied):
            out.append(s)
    return tuple(out)


# --- formulas: the oracle's own trees ------------------------------------------------------------

Formula = tuple[Any, ...]
# ("var", name) | ("in", mode) | ("not", f) | (op, f, g) | ("next", f) | ("within", n, f)
# | ("until", n, f, g)


def text(f: Formula) -> str:
    """A formula → rules text."""
    match f:
        case ("var", name) | ("in", name):
            return name if f[0] == "var" else f"in {name}"
        case ("not", a):
            return f"not ({text(a)})"
        case ("next", a):
            return f"next({text(a)})"
        case ("within", n, a):
            return f"(within {n} periods ({text(a)}))"
        case ("until", n, a, b):
            return f"(({text(a)}) until ({text(b)}) within {n} periods)"
        case ("number", a):
            return f"((1 if ({text(a)}) else 0) > 0)"
        case (op, a, b):
            return f"({text(a)}) {op} ({text(b)})"
    raise AssertionError(f)


def depth(f: Formula) -> int:
    """How many steps past the current one a formula reads."""
    match f:
        case ("next", a):
            return 1 + depth(a)
        case ("within", n, a):
            return n + depth(a)
        case ("until", n, a, b):
            return depth(b) if n == 0 else max(n - 1 + depth(a), n + depth(b))
        case ("not", a) | ("number", a):
            return depth(a)
        case (op, a, b) if op in ("and", "or", "implies"):
            return max(depth(a), depth(b))
    return 0


Row = tuple[str, Mapping[str, bool]]  # the mode σ_k and the sub-events of step k


@dataclass(frozen=True)
class Rules:
    """A random ruleset in the oracle's terms, and its text."""

    regions: tuple[str, ...]
    events: dict[str, Formula]  # over regions and earlier events
    modes: tuple[str, ...]
    rules: tuple[tuple[str, str, Formula], ...]  # (source or "*", target, guard)
    prop: Formula

    def truth(self, f: Formula, s: Mapping[str, bool]) -> bool:
        """A formula without ``in``/``next`` on one step's sub-events."""
        match f:
            case ("var", name):
                return self.truth(self.events[name], s) if name in self.events else s[name]
            case ("not", a):
                return not self.truth(a, s)
            case ("and", a, b):
                return self.truth(a, s) and self.truth(b, s)
            case ("or", a, b):
                return self.truth(a, s) or self.truth(b, s)
        raise AssertionError(f)

    def delta(self, mode: str, s: Mapping[str, bool]) -> str:
        """The first rule out of ``mode`` whose guard holds; `*` leaves all modes but its target."""
        for source, target, guard in self.rules:
            leaves = source == mode or (source == "*" and mode != target)
            if leaves and self.truth(guard, s):
                return target
        return mode

    def value(self, f: Formula, run: Sequence[Row], k: int) -> bool:
        """A property formula at step k of a run."""
        match f:
            case ("in", m):
                return run[k][0] == m
            case ("next", a):
                return self.value(a, run, k + 1)
            case ("within", n, a):
                return any(self.value(a, run, k + j) for j in range(n + 1))
            case ("until", n, a, b):
                for j in range(n + 1):
                    if self.value(b, run, k + j):
                        return True
                    if j == n or not self.value(a, run, k + j):  # P is not read at step k + n
                        return False
                return False
            case ("number", a):
                return self.value(a, run, k)
            case ("not", a):
                return not self.value(a, run, k)
            case ("and", a, b):
                return self.value(a, run, k) and self.value(b, run, k)
            case ("or", a, b):
                return self.value(a, run, k) or self.value(b, run, k)
            case ("implies", a, b):
                return not self.value(a, run, k) or self.value(b, run, k)
        return self.truth(f, run[k][1])

    def source(self) -> str:
        lines = [
            "ruleset oracle",
            "period 1.0",
            "accuracy 1.0",
            "state x",
            "input u in {0}",
            "pose x, 0 heading 0",
            "dynamics { der x = 0 }",
        ]
        lines += [f"region {n} = {SHAPES[n][0]}" for n in self.regions]
        lines += [f"event {n} = {text(f)}" for n, f in self.events.items()]
        lines += [
            f"mode {m}{' initial' if i == 0 else ''} {{ u = 0 }}" for i, m in enumerate(self.modes)
        ]
        lines += [f"rule {a} -> {b} when {text(g)}" for a, b, g in self.rules]
        lines.append(f"property p: always {text(self.prop)}")
        return "\n".join(lines) + "\n"


# --- the oracle ----------------------------------------------------------------------------------


def shortest_violation(r: Rules) -> int | None:
    """The step of the earliest violation over all runs, or None when the property holds."""
    inputs = feasible(r.regions)
    d = depth(r.prop)
    dist, frontier = {r.modes[0]: 0}, [r.modes[0]]
    while frontier:  # σ_{-1} = the initial mode; dist(m) = the first step that may start in m
        nxt = []
        for m in frontier:
            for s in inputs:
                t = r.delta(m, s)
                if t not in dist:
                    dist[t] = dist[m] + 1
                    nxt.append(t)
        frontier = nxt
    for m in sorted(dist, key=dist.__getitem__):
        for seq in itertools.product(inputs, repeat=d + 1):
            run, mode = [], m
            for s in seq:
                mode = r.delta(mode, s)
                run.append((mode, s))
            if not r.value(r.prop, run, 0):
                return dist[m]
    return None


# --- random rulesets -----------------------------------------------------------------------------


def formulas(atoms: Sequence[str]) -> st.SearchStrategy[Formula]:
    return st.recursive(
        st.sampled_from([("var", a) for a in atoms]),
        lambda sub: st.one_of(
            st.tuples(st.just("not"), sub),
            st.tuples(st.sampled_from(["and", "or"]), sub, sub),
        ),
        max_leaves=3,
    )


def properties(atoms: Sequence[str], modes: Sequence[str]) -> st.SearchStrategy[Formula]:
    """Random formulas, and the shapes people write: `f implies in M`, `in M implies g`, …"""
    f, mode = formulas(atoms), st.sampled_from([("in", m) for m in modes])
    leaf = st.one_of(f, mode)
    free = st.recursive(
        leaf,
        lambda sub: st.one_of(
            st.tuples(st.just("not"), sub),
            st.tuples(st.just("next"), sub),
            st.tuples(st.just("within"), st.integers(0, 1), sub),
            st.tuples(st.sampled_from(["and", "or", "implies"]), sub, sub),
        ),
        max_leaves=4,
    )
    bound = st.integers(0, 2)
    later = st.one_of(
        leaf,
        st.tuples(st.just("next"), leaf),
        st.tuples(st.just("within"), bound, leaf),
        st.tuples(st.just("until"), bound, leaf, leaf),
        st.tuples(
            st.just("number"), st.tuples(st.just("or"), mode, st.tuples(st.just("next"), leaf))
        ),
    )
    shaped = st.one_of(
        st.tuples(st.just("implies"), f, mode),
        st.tuples(st.just("implies"), mode, later),
        st.tuples(st.just("implies"), st.tuples(st.just("and"), mode, f), later),
        st.tuples(st.just("not"), st.tuples(st.just("and"), mode, later)),
        st.tuples(st.just("or"), st.tuples(st.just("not"), mode), st.tuples(st.just("not"), mode)),
        st.tuples(st.just("implies"), leaf, st.tuples(st.just("within"), bound, leaf)),
        st.tuples(st.just("until"), bound, leaf, leaf),
    )
    return st.one_of(free, shaped).filter(lambda p: depth(p) <= 2)


@st.composite
def rulesets(draw: st.DrawFn) -> Rules:
    """1–4 regions, 0–2 events, 2–5 modes, 1–7 rules (self-loops and `*` among them)."""
    regions = tuple(
        draw(st.lists(st.sampled_from(list(SHAPES)), min_size=1, max_size=4, unique=True))
    )
    events: dict[str, Formula] = {}
    for i in range(draw(st.integers(0, 2))):
        events[f"e{i}"] = draw(formulas([*regions, *events]))
    atoms = [*regions, *events]
    modes = tuple(f"M{i}" for i in range(draw(st.integers(2, 5))))
    rules = []
    if draw(st.booleans()):  # a chain M0 -> M1 -> …, so that modes lie at several depths
        rules += [(a, b, draw(formulas(atoms))) for a, b in itertools.pairwise(modes)]
    for _ in range(draw(st.integers(1 - bool(rules), 7 - len(rules)))):
        target = draw(st.sampled_from(modes))
        source = draw(st.sampled_from([*modes, "*"]))
        rules.append((source, target, draw(formulas(atoms))))
    rules = draw(st.permutations(rules))
    return Rules(regions, events, modes, tuple(rules), draw(properties(atoms, modes)))


# --- the checker's verdict -----------------------------------------------------------------------


def verdict(r: Rules) -> Diagnostic:
    fe = front_end_text(r.source(), "oracle.rules")
    assert fe.ok, (r.source(), [d.message for d in fe.diagnostics])
    codes = ("property", "solver", "internal")
    found = [d for d in check_model(fe.require_model()) if d.code.startswith(codes)]
    assert len(found) == 1, (r.source(), found)
    return found[0]


def replays(r: Rules, cx: Mapping[str, Any]) -> None:
    """The printed run is a run of the abstraction that violates the property where it says."""
    mode, run = r.modes[0], []
    for step in cx["steps"]:
        s = {n: bool(step["subevents"][n]) for n in r.regions}
        assert set(step["subevents"]) == set(r.regions)
        assert feasible(r.regions).count(s) == 1, f"unrealisable sub-events {s}"
        mode = r.delta(mode, s)
        assert step["mode"] == mode
        assert step["events"] == {e: r.truth(("var", e), s) for e in r.events}
        run.append((mode, s))
    assert len(run) == cx["violated_at"] + depth(r.prop) + 1
    assert not r.value(r.prop, run, cx["violated_at"])


def test_the_oracle_sees_the_geometry() -> None:
    both = feasible(("Near", "Wide"))
    assert {"Near": True, "Wide": False} not in both  # Near ⊆ Wide
    assert {"Near": True, "Wide": True} in both and {"Near": False, "Wide": True} in both
    assert len(feasible(("Near", "Far"))) == 4  # disjoint regions: two agents, any assignment


def test_the_oracle_finds_the_stay_that_a_distinct_mode_induction_missed() -> None:
    # B stays B while blocked: the violation needs σ_0 = σ_1 (see test_check_properties).
    blocked = ("var", "Near")
    r = Rules(
        ("Near", "Ring"),
        {},
        ("A", "B", "S"),
        (
            ("A", "S", blocked),
            ("A", "B", ("and", ("var", "Ring"), ("not", blocked))),
            ("B", "A", ("and", ("not", blocked), ("not", ("var", "Ring")))),
        ),
        ("implies", blocked, ("in", "S")),
    )
    assert shortest_violation(r) == 1
    d = verdict(r)
    assert (d.code, d.message) == (
        "property-violated",
        "property `p` is violated at step 1 of the run below",
    )
    replays(r, d.counterexample or {})


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(rulesets())
def test_every_property_verdict_agrees_with_explicit_state_exploration(r: Rules) -> None:
    expected = shortest_violation(r)
    d = verdict(r)
    if expected is None:
        assert d.code == "property-proved", (r.source(), d.message)
        assert d.message.startswith("property `p` holds: proved by k-induction"), d.message
        return
    assert d.code == "property-violated", (r.source(), expected, d.message)
    step = int(re.search(r"at step (\d+)", d.message).group(1))  # type: ignore[union-attr]
    assert step == expected, (r.source(), d.message)
    replays(r, d.counterexample or {})


def temporal(atoms: Sequence[str], modes: Sequence[str]) -> st.SearchStrategy[Formula]:
    """Formulas of every operator, bounds 0 to 3, over atoms and `in MODE`, some inside numbers."""
    leaf = st.sampled_from([*(("var", a) for a in atoms), *(("in", m) for m in modes)])
    bound = st.integers(0, 3)
    return st.recursive(
        leaf,
        lambda sub: st.one_of(
            st.tuples(st.sampled_from(["not", "next"]), sub),
            st.tuples(st.just("within"), bound, sub),
            st.tuples(st.just("until"), bound, sub, sub),
            st.tuples(st.just("number"), sub),
            st.tuples(st.sampled_from(["and", "or", "implies"]), sub, sub),
        ),
        max_leaves=4,
    ).filter(lambda f: depth(f) <= 6)


SKELETON = Rules(
    ("Near", "Ring"), {}, ("M0", "M1", "M2"), (("M0", "M1", ("var", "Near")),), ("var", "Near")
)


@st.composite
def runs(draw: st.DrawFn) -> tuple[Rules, list[Row]]:
    prop = draw(temporal(SKELETON.regions, SKELETON.modes))
    r = replace(SKELETON, prop=prop)
    n = depth(prop) + 1
    rows = draw(
        st.lists(
            st.tuples(st.sampled_from(r.modes), st.sampled_from(feasible(r.regions))),
            min_size=n,
            max_size=n,
        )
    )
    return r, rows


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True)
@given(runs())
def test_the_checker_reads_a_property_on_a_run_as_the_oracle_does(
    case: tuple[Rules, list[Row]],
) -> None:
    # The checker's reading of a property on a run (the one it replays witnesses with), on runs
    # that need not be runs of the rules: every operator against the oracle's direct semantics.
    r, rows = case
    fe = front_end_text(r.source(), "oracle.rules")
    assert fe.ok, (r.source(), [d.message for d in fe.diagnostics])
    model = fe.require_model()
    tags = [f"@{j}" for j in range(len(rows))]
    steps = {t: Snapshot(s, {"x": 0.0}, {}) for t, (_, s) in zip(tags, rows, strict=True)}
    sit = Situation(model.values(), {}, steps, {})
    modes = [m for m, _ in rows]
    assert value(model, model.properties[0].expr, sit, tags, modes, 0) == r.value(r.prop, rows, 0)
