"""CheckContext: one Z3 solver per valuation, the region facts, and solving a goal with refinement.

``CheckContext.solve(goal)`` → an :class:`Outcome`:

1. push, assert the goal, check (with a timeout), read the model, pop;
2. realise every step's sub-events: a witness point for each occupied region, lying in no region
   the model leaves empty (:mod:`rulec.checker.witness`). Where there is none, the empty regions
   cover the occupied one: that fact of geometry is learnt for good and the goal solved again;
3. where the goal's encoding over-approximates a function, the goal's own check re-evaluates the
   Model on the values found (the reference interpreter): if that fails, the outcome is ``unknown``.

So "sat" comes with a situation that truly realises it, "unsat" is a proof, and anything else is
``unknown`` with Z3's reason. Each query's timeout is ``CheckOptions.timeout_ms``, cut to what is
left before the check's deadline; once that has passed, every goal is ``unknown`` at once (the
reason says that the time limit ran out).
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import z3

from rulec import expr as ex
from rulec.checker import geometry as geo
from rulec.checker.encode import Encoder, Term, Valuation, num, regions_of, to_float
from rulec.checker.witness import Cover, Geometry
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Model, Rule


@dataclass(frozen=True)
class CheckOptions:
    """Limits of the Z3 checks.

    ``time_limit`` bounds the whole check of one Model: :func:`rulec.checker.check_model` sets
    ``deadline`` from it when it starts, and every query after the deadline is answered "unknown"
    (so each check left undone becomes a solver-unknown finding, never a proof)."""

    timeout_ms: int = 2000  # per query
    induction_depth: int = 12  # largest k tried by k-induction
    bmc_depth: int = 20  # bounded model checking depth when induction fails
    max_refinements: int = 200  # geometry facts learnt for one goal before giving up
    max_cycles: int = 5  # chattering cycles reported per valuation
    time_limit: float | None = 60.0  # seconds for the whole check of one Model; None: no limit
    deadline: float | None = None  # time.monotonic() when the time limit runs out

    def __post_init__(self) -> None:
        if self.time_limit is not None and not self.time_limit > 0:
            raise ValueError(f"the time limit must be positive, not {self.time_limit!r} s")

    def started(self) -> CheckOptions:
        """These options with the deadline set from now (kept if it is set already)."""
        if self.deadline is not None or self.time_limit is None:
            return self
        return replace(self, deadline=time.monotonic() + self.time_limit)

    def out_of_time(self) -> bool:
        """The deadline has passed."""
        return self.deadline is not None and time.monotonic() >= self.deadline

    def query_ms(self) -> int:
        """The timeout of the next query: ``timeout_ms``, or less if the deadline is nearer."""
        if self.deadline is None:
            return self.timeout_ms
        left = math.ceil((self.deadline - time.monotonic()) * 1000) + 1  # ends past the deadline
        return max(1, min(self.timeout_ms, left))

    def budget_reason(self) -> str:
        """Why a query was not run or not finished: the time limit ran out."""
        return f"the time limit of {self.time_limit:g} s for the whole check ran out"


@dataclass(frozen=True)
class Snapshot:
    """One step of a situation: every sub-event, the own state, and witness points."""

    subevents: Mapping[str, bool]
    state: Mapping[str, float]
    witnesses: Mapping[str, geo.Point4]  # ahead, left, course (degrees), up


@dataclass(frozen=True)
class Situation:
    """What Z3 found: parameter values, each step's snapshot, and the extra terms' values."""

    params: Mapping[str, float]
    symbolic: Mapping[str, float]
    steps: Mapping[str, Snapshot]
    values: Mapping[str, Any]  # of the goal's extra terms; stale if ``repaired``
    repaired: bool = False  # states found by search: read modes and events with the interpreter

    def env(self, model: Model, tag: str = "") -> Env:
        """The interpreter's environment for one step."""
        s = self.steps[tag]
        return Env(dict(self.params), model, state=dict(s.state), subevents=dict(s.subevents))


@dataclass(frozen=True)
class Goal:
    """A query: terms to satisfy, the regions they read, the steps (tags) they span."""

    terms: tuple[Term, ...]
    regions: frozenset[str]
    tags: tuple[str, ...] = ("",)
    approx: bool = False
    validate: Callable[[Situation], bool] | None = None
    extras: Mapping[str, Term] = field(default_factory=dict)


Status = Literal["sat", "unsat", "unknown"]
Claim = tuple[ex.Expr, bool]  # a condition and the value it must take


@dataclass(frozen=True)
class Outcome:
    status: Status
    situation: Situation | None = None
    reason: str = ""


@dataclass(frozen=True)
class _Raw:
    symbolic: dict[str, float]
    params: dict[str, float]
    assigned: dict[str, dict[str, bool]]
    states: dict[str, dict[str, float]]
    values: dict[str, Any]


class CheckContext:
    """The solver of one valuation: encoders per step, facts, and ``solve``."""

    def __init__(self, model: Model, valuation: Valuation, options: CheckOptions) -> None:
        self.model, self.valuation, self.options = model, valuation, options
        self.solver = z3.Solver()
        self.solver.set("timeout", options.timeout_ms)
        self.geometry = Geometry(model, valuation, options.query_ms())
        self.encoders: dict[str, Encoder] = {}
        self.facts: list[Cover] = []
        self.base = self.encoder("")
        self.solver.add(*(self.base.term(r.expr) for r in model.requires))

    def encoder(
        self, tag: str, mode: Term | None = None, next_step: Callable[[], Encoder] | None = None
    ) -> Encoder:
        """The encoder of one step, made on first use with every fact instantiated for it."""
        if tag not in self.encoders:
            enc = Encoder(self.model, self.valuation, tag, mode, next_step)
            self.encoders[tag] = enc
            for fact in self.facts:
                self.solver.add(self._instance(fact, enc))
        return self.encoders[tag]

    def learn(self, fact: Cover) -> None:
        """Add a fact of geometry to every step, now and later."""
        self.facts.append(fact)
        for enc in self.encoders.values():
            self.solver.add(self._instance(fact, enc))

    def _instance(self, fact: Cover, enc: Encoder) -> Term:
        occupied, covered = enc.subevent(fact.region), [enc.subevent(b) for b in fact.by]
        if fact.always:
            return z3.Implies(occupied, z3.Or(*covered))
        n = self.facts.index(fact)
        point = tuple(z3.Real(f"w:{n}:{c}{enc.tag}") for c in "alcu")
        assert len(point) == 4
        inside = [geo.domain(point), self.geometry.member(fact.region, point)]
        inside += [z3.Not(self.geometry.member(b, point)) for b in fact.by]
        self.solver.add(*self.geometry.enc.side)  # fresh values in region bounds, if any
        return z3.Implies(z3.And(occupied, *(z3.Not(c) for c in covered)), z3.And(*inside))

    def flush(self) -> None:
        """Assert the pending constraints of fresh function values, at the base level."""
        for enc in self.encoders.values():
            if enc.side:
                self.solver.add(*enc.side)
                enc.side.clear()

    # --- solving ---

    def solve(self, goal: Goal) -> Outcome:
        """A goal → sat with a realised situation, unsat, or unknown (see the module docstring)."""
        self.flush()
        for _ in range(self.options.max_refinements):
            if self.options.out_of_time():
                return Outcome("unknown", reason=self.options.budget_reason())
            status, raw = self._check(goal)
            if raw is None:
                return Outcome(status, reason=self._reason(status))
            steps = self._realise(goal, raw)
            if steps is None:
                if self.options.out_of_time():
                    return Outcome("unknown", reason=self.options.budget_reason())
                return Outcome("unknown", reason="Z3 could not place witness points")
            if isinstance(steps, Cover):
                self.learn(self._generalise(steps))
                continue
            situation = Situation(raw.params, raw.symbolic, steps, raw.values)
            if goal.approx and goal.validate is not None and not goal.validate(situation):
                repaired = repair(situation, goal.validate)
                if repaired is None:
                    return Outcome(
                        "unknown",
                        situation,
                        "Z3 over-approximates a function here, "
                        "and no state found confirms its answer",
                    )
                situation = repaired
            return Outcome("sat", situation)
        return Outcome("unknown", reason="too many geometry refinements")

    def _reason(self, status: Status) -> str:
        if status != "unknown":
            return ""
        if self.options.out_of_time():
            return self.options.budget_reason()
        reason = str(self.solver.reason_unknown())
        if reason in ("timeout", "canceled"):
            return f"timeout after {self.options.timeout_ms / 1000:g} s"
        return reason

    def _check(self, goal: Goal) -> tuple[Status, _Raw | None]:
        """Assert the goal in a scope; on sat, prefer a model at the valuation's own values."""
        self.solver.push()
        try:
            self.solver.add(*goal.terms)
            self.solver.set("timeout", self.options.query_ms())
            result = self.solver.check()
            if result != z3.sat:
                return ("unsat" if result == z3.unsat else "unknown"), None
            return "sat", self._read(self._nicest_model(), goal)
        finally:
            self.solver.pop()

    def _nicest_model(self) -> Any:
        """The current model, or one with the symbolic parameters at their values if there is."""
        model = self.solver.model()
        if not self.valuation.symbolic:
            return model
        self.solver.push()
        try:
            values = self.valuation.values
            self.solver.add(*(z3.Real(f"p:{n}") == num(values[n]) for n in self.valuation.symbolic))
            return self.solver.model() if self.solver.check() == z3.sat else model
        finally:
            self.solver.pop()

    def _read(self, m: Any, goal: Goal) -> _Raw:
        symbolic = {n: _real(m, z3.Real(f"p:{n}")) for n in sorted(self.valuation.symbolic)}
        assigned, states = {}, {}
        for tag in goal.tags:
            enc = self.encoder(tag)
            values = {r: m.eval(enc.subevent(r)) for r in sorted(goal.regions)}
            assigned[tag] = {
                r: z3.is_true(v)
                for r, v in values.items()
                if z3.is_bool(v) and (z3.is_true(v) or z3.is_false(v))
            }
            states[tag] = {s: _real(m, enc.state(s)) for s in self.model.state_names}
        extras = {k: _value(m.eval(t, model_completion=True)) for k, t in goal.extras.items()}
        return _Raw(symbolic, self.params_with(symbolic), assigned, states, extras)

    def params_with(self, symbolic: Mapping[str, float]) -> dict[str, float]:
        """Values of the symbolic parameters → every parameter's value."""
        values = dict(self.valuation.values) | dict(symbolic)
        for name, p in self.model.params.items():
            if name in self.valuation.derived:
                values[name] = float(evaluate(p.expr, Env(values)))
        return values

    def _realise(self, goal: Goal, raw: _Raw) -> dict[str, Snapshot] | Cover | None:
        """Witness points for every step, or a cover fact to learn, or None (Z3 gave up)."""
        shapes = self.geometry.shapes_at(raw.params)
        steps: dict[str, Snapshot] = {}
        for tag in goal.tags:
            assigned = raw.assigned[tag]
            empty = [r for r, v in assigned.items() if not v]
            witnesses: dict[str, geo.Point4] = {}
            for region in (r for r, v in assigned.items() if v):
                found = self.geometry.witness(region, empty, raw.params)
                if found is None or isinstance(found, Cover):
                    return found
                witnesses[region] = found
            subevents = {
                r: assigned.get(r, any(geo.region_contains(s, w) for w in witnesses.values()))
                for r, s in shapes.items()
            }
            steps[tag] = Snapshot(subevents, raw.states[tag], witnesses)
        return steps

    def _generalise(self, cover: Cover) -> Cover:
        """A cover found at some parameter values → the fact to learn (for all values if it can)."""
        regions = (cover.region, *cover.by)
        if not any(self.geometry.symbolic(r) for r in regions):
            return Cover(cover.region, cover.by, True)
        return Cover(cover.region, cover.by, self.geometry.covers_always(cover.region, cover.by))


SEARCH = 400  # states tried by ``repair``
SCALES = (0.01, 0.1, 1.0, 10.0, 100.0, 1000.0)


def repair(sit: Situation, validate: Callable[[Situation], bool]) -> Situation | None:
    """A situation whose states do not confirm the goal → one with states, near Z3's or spread over
    several scales, that do (the sub-events kept); None if the search finds none."""
    rng = random.Random(0)
    for n in range(SEARCH):
        spread = SCALES[n % len(SCALES)]
        steps = {
            tag: replace(
                snap,
                state={
                    s: (v if n % 2 else 0.0) + rng.gauss(0.0, spread) for s, v in snap.state.items()
                },
            )
            for tag, snap in sit.steps.items()
        }
        candidate = replace(sit, steps=steps, repaired=True)
        if validate(candidate):
            return candidate
    return None


def _real(m: Any, v: Term) -> float:
    return to_float(m.eval(v, model_completion=True))


def _value(v: Term) -> Any:
    if z3.is_true(v) or z3.is_false(v):
        return z3.is_true(v)
    if z3.is_int_value(v):
        return v.as_long()
    return to_float(v)


# --- the semantics, for checking what Z3 found --------------------------------------------------


def holds(e: ex.Expr, env: Env) -> bool:
    """Whether a condition holds in the interpreter's environment (a fresh cache each time)."""
    return bool(evaluate(e, Env(env.params, env.model, env.state, env.inputs, env.subevents)))


def first_rule(model: Model, mode: str, env: Env) -> Rule | None:
    """δ's choice in a mode: the first rule out of it whose guard holds."""
    return next((r for r in model.rules_from(mode) if holds(r.guard, env)), None)


def delta(model: Model, mode: str, env: Env) -> str:
    """δ(σ, c): the next mode."""
    rule = first_rule(model, mode, env)
    return rule.target if rule else mode


def claims_goal(ctx: CheckContext, claims: Sequence[Claim], tag: str = "") -> Goal:
    """Conditions that must hold (or fail) together → a goal checked by the interpreter."""
    enc = ctx.encoder(tag)
    terms = tuple(enc.term(e) if want else z3.Not(enc.term(e)) for e, want in claims)
    model = ctx.model

    def validate(sit: Situation) -> bool:
        env = sit.env(model, tag)
        return all(holds(e, env) == want for e, want in claims)

    return Goal(
        terms,
        regions_of(model, [e for e, _ in claims]),
        (tag,),
        any(enc.approx(e) for e, _ in claims),
        validate,
    )
