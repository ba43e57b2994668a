"""The boolean structure of events and guards, and the exact predictor's plan for each mode.

Input: a Model. Output: a :class:`Logic` with

- ``conditions``: the own-state conditions, i.e. the distinct comparisons that events and guards
  read (after expanding events and boolean lets) which read no region. They are the "own-state
  events" of LANGUAGE.md §4.8: each is a free boolean of the predictor, unknown where it reads an
  unknown state.
- ``events`` and ``guards``: each as a :class:`Formula` over sub-events (``Lit("s", j)``),
  conditions (``Lit("c", k)``) and references to other events (``EvRef``). ``a if c else b`` of
  booleans becomes ``(c and a) or (not c and b)``; a comparison that reads a region through a
  conditional (``(1 if near else 0) > x``) is split on that conditional first.
- ``plan(formulas)``: the *units* and the *case split* that make Kleene evaluation exact.

Exactness (LANGUAGE.md §4.8). Treat every sub-event and condition as a free variable. A *unit* is
a variable or an event; its *support* is the set of variables it reads. :meth:`Logic.plan` inlines
events until the units read by the given formulas have pairwise disjoint supports, so their
values are independent: the set of jointly possible unit values is the product of each unit's
possible values. A unit that occurs more than once in the formulas is *split*: each of its two
values is tried (when possible). Within one case every remaining unit occurs once, so each formula
is read-once over independent inputs, for which Kleene's strong three-valued logic is exact (it
answers "may be true" iff some completion makes it true). The union over the possible cases is
therefore exact too. The cost for a mode is 2^k cases, k the number of split units, which is at
most the number of distinct sub-events and conditions that the mode's rules read.
"""

from __future__ import annotations

from bisect import bisect_right
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Literal

from rulec import expr as ex
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Model


@dataclass(frozen=True)
class Lit:
    """A free variable: sub-event ``s`` j or own-state condition ``c`` k."""

    kind: Literal["s", "c"]
    index: int


@dataclass(frozen=True)
class EvRef:
    name: str


@dataclass(frozen=True)
class Const:
    value: bool


@dataclass(frozen=True)
class NotF:
    arg: Formula


@dataclass(frozen=True)
class AndF:
    args: tuple[Formula, ...]


@dataclass(frozen=True)
class OrF:
    args: tuple[Formula, ...]


Formula = Lit | EvRef | Const | NotF | AndF | OrF
Unit = Lit | EvRef
TRUE, FALSE = Const(True), Const(False)


def mk_not(f: Formula) -> Formula:
    """¬f, folding constants and double negations."""
    if isinstance(f, Const):
        return Const(not f.value)
    return f.arg if isinstance(f, NotF) else NotF(f)


def mk_and(*fs: Formula) -> Formula:
    """f1 ∧ f2 ∧ ..., flattened, constants folded."""
    args: list[Formula] = []
    for f in fs:
        if f == FALSE:
            return FALSE
        if f != TRUE:
            args += f.args if isinstance(f, AndF) else [f]
    return TRUE if not args else args[0] if len(args) == 1 else AndF(tuple(args))


def mk_or(*fs: Formula) -> Formula:
    """f1 ∨ f2 ∨ ..., flattened, constants folded."""
    args: list[Formula] = []
    for f in fs:
        if f == TRUE:
            return TRUE
        if f != FALSE:
            args += f.args if isinstance(f, OrF) else [f]
    return FALSE if not args else args[0] if len(args) == 1 else OrF(tuple(args))


def units_of(f: Formula) -> list[Unit]:
    """The units of f in order of occurrence, repeated as often as they occur."""
    if isinstance(f, Lit | EvRef):
        return [f]
    if isinstance(f, NotF):
        return units_of(f.arg)
    if isinstance(f, AndF | OrF):
        return [u for a in f.args for u in units_of(a)]
    return []


@dataclass(frozen=True)
class Plan:
    """How the predictor evaluates some formulas exactly: inlined formulas, units, split units."""

    formulas: tuple[Formula, ...]
    units: tuple[Unit, ...]
    split: tuple[Unit, ...]


@dataclass
class Logic:
    """Boolean normal forms of a Model's events and guards (see the module docstring)."""

    model: Model
    conditions: list[ex.Expr] = field(default_factory=list)
    events: dict[str, Formula] = field(default_factory=dict)
    guards: list[Formula] = field(default_factory=list)
    _support: dict[str, frozenset[Lit]] = field(default_factory=dict)
    _condition_index: dict[ex.Expr, int] = field(default_factory=dict)
    _region_events: dict[str, bool] = field(default_factory=dict)

    # --- building -------------------------------------------------------------------------------

    def build(self) -> Logic:
        """Fill ``events`` (declaration order), ``guards`` (rule order) and ``conditions``."""
        for name in self.model.event_order:
            self.events[name] = self.formula(self.model.events[name].expr)
        self.guards = [self.formula(r.guard) for r in self.model.rules]
        return self

    def condition(self, e: ex.Expr) -> Formula:
        """A region-free comparison → its condition literal (constant if it reads only literals)."""
        if all(not isinstance(n, ex.Ref) or n.kind == "constant" for n in e.walk()):
            return Const(bool(evaluate(e, Env({}))))
        if e not in self._condition_index:
            self._condition_index[e] = len(self.conditions)
            self.conditions.append(e)
        return Lit("c", self._condition_index[e])

    def formula(self, e: ex.Expr) -> Formula:
        """A boolean expression → its Formula."""
        match e:
            case ex.Bool(value=b):
                return Const(b)
            case ex.Ref(kind="region", name=n):
                return Lit("s", self.model.regions[n].index)
            case ex.Ref(kind="event", name=n):
                return EvRef(n)
            case ex.Ref(kind="let", name=n):
                return self.formula(self.model.lets[n].expr)
            case ex.Not(arg=a):
                return mk_not(self.formula(a))
            case ex.And(left=lhs, right=rhs):
                return mk_and(self.formula(lhs), self.formula(rhs))
            case ex.Or(left=lhs, right=rhs):
                return mk_or(self.formula(lhs), self.formula(rhs))
            case ex.Implies(left=lhs, right=rhs):
                return mk_or(mk_not(self.formula(lhs)), self.formula(rhs))
            case ex.Cond(then=t, test=c, orelse=o):
                test = self.formula(c)
                return mk_or(mk_and(test, self.formula(t)), mk_and(mk_not(test), self.formula(o)))
            case ex.Compare():
                split = self._region_cond(e)
                if split is None:
                    return self.condition(e)
                return self.formula(split)
        raise TypeError(f"not a condition: {type(e).__name__}")

    def reads_region(self, e: ex.Expr) -> bool:
        """The expression reads a sub-event, directly or through events."""
        for r in ex.refs(e):
            if r.kind == "region":
                return True
            if r.kind == "event":
                if r.name not in self._region_events:
                    self._region_events[r.name] = False  # guards against cycles (none exist)
                    self._region_events[r.name] = self.reads_region(self.model.events[r.name].expr)
                if self._region_events[r.name]:
                    return True
        return False

    def _region_cond(self, cmp: ex.Expr) -> ex.Expr | None:
        """``f(a if c else b) < x`` with c reading a region → ``f(a) < x if c else f(b) < x``."""
        for node in cmp.walk():
            if isinstance(node, ex.Cond) and self.reads_region(node.test):
                then = _replace(cmp, node, node.then)
                orelse = _replace(cmp, node, node.orelse)
                return ex.Cond(cmp.span, then, node.test, orelse)
        return None

    # --- supports and plans ---------------------------------------------------------------------

    def support(self, u: Unit) -> frozenset[Lit]:
        """The variables a unit reads (an event's through its definition)."""
        if isinstance(u, Lit):
            return frozenset({u})
        if u.name not in self._support:
            self._support[u.name] = frozenset(
                v for w in units_of(self.events[u.name]) for v in self.support(w)
            )
        return self._support[u.name]

    def inline(self, f: Formula, name: str) -> Formula:
        """f with every reference to event ``name`` replaced by its definition."""
        if isinstance(f, EvRef):
            return self.events[name] if f.name == name else f
        if isinstance(f, NotF):
            return mk_not(self.inline(f.arg, name))
        if isinstance(f, AndF):
            return mk_and(*(self.inline(a, name) for a in f.args))
        if isinstance(f, OrF):
            return mk_or(*(self.inline(a, name) for a in f.args))
        return f

    def _to_inline(self, units: list[Unit]) -> str | None:
        """An event to inline so that the remaining units' supports become disjoint, if any."""
        for u in units:
            if isinstance(u, EvRef) and not self.support(u):
                return u.name  # a constant event: fold it away
        # the first unit sharing a variable with a later one, and the first such later one: found
        # through each variable's units, not by trying every pair (thousands of guards)
        where: dict[Lit, list[int]] = {}
        for k, u in enumerate(units):
            for v in self.support(u):
                where.setdefault(v, []).append(k)
        for i, u in enumerate(units):
            later = [ks[bisect_right(ks, i)] for v in self.support(u) if (ks := where[v])[-1] > i]
            if later:
                cands = [x for x in (u, units[min(later)]) if isinstance(x, EvRef)]
                return max(cands, key=lambda x: len(self.support(x))).name
        return None

    def plan(self, formulas: Iterable[Formula]) -> Plan:
        """Inline events until units are independent; split the units read more than once."""
        fs = list(formulas)
        while True:
            occurring = [u for f in fs for u in units_of(f)]
            distinct = list(dict.fromkeys(occurring))
            name = self._to_inline(distinct)
            if name is None:
                break
            fs = [self.inline(f, name) for f in fs]
        times = Counter(occurring)
        split = tuple(u for u in distinct if times[u] > 1)
        return Plan(tuple(fs), tuple(distinct), split)

    def event_units(self, plans: Iterable[Plan]) -> list[str]:
        """Every event whose knowledge some plan needs, dependencies first (definition order)."""
        todo = [u.name for p in plans for u in p.units if isinstance(u, EvRef)]
        seen: set[str] = set()
        while todo:
            name = todo.pop()
            if name not in seen:
                seen.add(name)
                todo += [u.name for u in self.event_plan(name).units if isinstance(u, EvRef)]
        return [n for n in self.model.events if n in seen]

    def event_plan(self, name: str) -> Plan:
        """The plan that computes an event's exact knowledge."""
        return self.plan([self.events[name]])


def _replace(e: ex.Expr, target: ex.Expr, new: ex.Expr) -> ex.Expr:
    """``e`` with the node ``target`` (by identity) replaced by ``new``."""
    if e is target:
        return new
    kids = e.children()
    if not kids:
        return e
    changed: dict[str, Any] = {}
    for name in type(e).__dataclass_fields__:
        value = getattr(e, name)
        if isinstance(value, ex.Expr):
            changed[name] = _replace(value, target, new)
        elif isinstance(value, tuple) and value and isinstance(value[0], ex.Expr):
            changed[name] = tuple(_replace(v, target, new) for v in value)
    import dataclasses

    return dataclasses.replace(e, **changed)


def build_logic(model: Model) -> Logic:
    """Model → its Logic (normal forms of events and guards, own-state conditions)."""
    return Logic(model).build()
