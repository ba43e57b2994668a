"""Encode: Model expressions → Z3 terms, for one valuation of the parameters and one step.

Sub-events are z3 Bools (one per region), states are z3 Reals, lets and events are inlined.
Parameters mentioned by a ``require`` are free Reals constrained by the requires (unless a region's
bearing needs them: bearings are encoded with numeric cosines, so they stay at their values); a
parameter defined by an expression over those is that expression; every other parameter is its value
for the agent types of the valuation. Subexpressions over known values are folded with the
reference interpreter, so ``cos(psi0)`` with ``psi0 = 0`` is exactly 1.

Functions are encoded exactly where Z3 can (``abs min max clip floor round hypot``, integer powers)
and otherwise as fresh reals with sound bounds (``sin cos ∈ [-1, 1]``, ``sqrt ≥ 0`` and its square
where defined, ``atan2 wrap ∈ (-pi, pi]``, ``tan`` free), as is a division by a non-constant. Such a
term is *approximate*: "unsat" over it is still a proof, but a "sat" must be confirmed by evaluating
the Model on Z3's values (:mod:`rulec.checker.context` does). A comparison is approximate too where
an operand may be NaN or infinite in IEEE arithmetic (a zero divisor, ``sqrt`` of a negative, a
power of a base ≤ 0): there it is a fresh boolean (:meth:`Encoder.undefined`), since over the reals
``sqrt(x) >= 0`` always holds but ``sqrt(-1) >= 0`` is false.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import z3

from rulec import expr as ex
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Box, Disc, Model, Region, Sector

Term = Any  # a z3 expression (z3 ships no type stubs)
Encoded = tuple[Term, bool]  # the term, and whether it over-approximates the expression

PI_OUTER = Fraction(31415927, 10**7)  # > pi: bounds of atan2 and wrap
PI_INNER = Fraction(31415926, 10**7)  # < pi: where wrap(x) = x for sure
MAX_POWER = 16


def num(value: float | Fraction) -> Term:
    """A finite float (its exact binary value) or a fraction → a z3 rational.

    Infinities and NaN are no reals: the analyser refuses constants that evaluate to them, and
    the encoder never folds to them (:meth:`Encoder._fold`), so here they are a ``ValueError``.
    """
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{value} is not a real number and has no Z3 value")
    f = Fraction(value)
    return (
        z3.RealVal(f"{f.numerator}/{f.denominator}")
        if f.denominator != 1
        else z3.RealVal(f.numerator)
    )


FLOAT_MAX = Fraction(sys.float_info.max)
# Reals from here on round to infinity (IEEE 754 round-to-nearest: half an ulp past the largest
# finite float, 2^1024 - 2^970).
FLOAT_OVERFLOW = FLOAT_MAX + Fraction(2) ** (sys.float_info.max_exp - sys.float_info.mant_dig - 1)


def fraction_to_float(f: Fraction) -> float:
    """A rational → the nearest float, as IEEE 754 rounds it: ``±inf`` past the float range
    (where ``float(Fraction)`` raises ``OverflowError``)."""
    if abs(f) >= FLOAT_OVERFLOW:
        return math.inf if f > 0 else -math.inf
    if abs(f) > FLOAT_MAX:
        return sys.float_info.max if f > 0 else -sys.float_info.max
    return float(f)


def to_float(value: Term) -> float:
    """A z3 numeral (rational or algebraic) → the nearest float, ``±inf`` past the float range.

    A value that large is not a state the monitors can be in; it is shown as ``inf`` in a
    counterexample, and where the goal's check re-evaluates the Model on it (approximate
    encodings, :mod:`rulec.checker.context`) the interpreter's IEEE arithmetic judges it.
    """
    if z3.is_algebraic_value(value):
        value = value.approx(20)
    if z3.is_rational_value(value):
        return fraction_to_float(value.as_fraction())
    if z3.is_int_value(value):
        return fraction_to_float(Fraction(value.as_long()))
    raise TypeError(f"not a numeral: {value}")


# --- valuations ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Valuation:
    """Parameter values shared by some agent types, and which parameters stay symbolic."""

    agents: tuple[str, ...]
    values: Mapping[str, float]
    symbolic: frozenset[str]  # free reals under the requires
    derived: frozenset[str]  # their expression over symbolic parameters

    def is_known(self, name: str) -> bool:
        """True when the parameter is its value, not a Z3 unknown."""
        return name not in self.symbolic and name not in self.derived


def valuations(model: Model) -> list[Valuation]:
    """Model → the distinct valuations the checks run under, each with its agent types."""
    mentioned = {r.name for req in model.requires for r in ex.refs(req.expr, "param")}
    free = mentioned - _bearing_params(model)
    used = _used_params(model)
    groups: dict[tuple[Any, ...], list[str]] = {}
    splits: dict[tuple[Any, ...], tuple[frozenset[str], frozenset[str]]] = {}
    for agent in model.agents.values():
        symbolic, derived = _split(model, agent.overrides, free)
        known = tuple((n, agent.values[n]) for n in sorted(used - symbolic - derived))
        key = (symbolic, derived, known)
        groups.setdefault(key, []).append(agent.name)
        splits[key] = (symbolic, derived)
    return [
        Valuation(tuple(names), model.agents[names[0]].values, *splits[key])
        for key, names in groups.items()
    ]


def _split(
    model: Model, overrides: Mapping[str, float], free: set[str]
) -> tuple[frozenset[str], frozenset[str]]:
    """Parameters in dependency order → (symbolic, derived) for one agent type."""
    symbolic: set[str] = set()
    derived: set[str] = set()
    for name, p in model.params.items():
        deps = set() if name in overrides else {r.name for r in ex.refs(p.expr, "param")}
        if deps & (symbolic | derived):
            derived.add(name)
        elif not deps and name in free:
            symbolic.add(name)
    return frozenset(symbolic), frozenset(derived)


def _param_closure(model: Model, names: Iterable[str]) -> set[str]:
    """Parameters and every parameter their expressions read, transitively."""
    out: set[str] = set()
    todo = list(names)
    while todo:
        n = todo.pop()
        if n in out or n not in model.params:
            continue
        out.add(n)
        todo += [r.name for r in ex.refs(model.params[n].expr, "param")]
    return out


def shape_exprs(shape: Sector | Disc | Box) -> tuple[ex.Expr, ...]:
    """The bound expressions of a region shape."""
    if isinstance(shape, Sector):
        return (shape.r0, shape.r1, shape.b0, shape.b1)
    if isinstance(shape, Disc):
        return (shape.radius,)
    return (shape.a0, shape.a1, shape.l0, shape.l1)


def region_exprs(region: Region) -> tuple[ex.Expr, ...]:
    """The bound expressions of a region: its shape's and its filters'."""
    return shape_exprs(region.shape) + tuple(e for f in region.filters for e in (f.lo, f.hi))


def _bearing_params(model: Model) -> set[str]:
    """Parameters of bearings and course intervals: angles, taken at their values."""
    bearings = [
        e
        for r in model.regions.values()
        if isinstance(r.shape, Sector)
        for e in (r.shape.b0, r.shape.b1)
    ]
    bearings += [
        e
        for r in model.regions.values()
        for f in r.filters
        if f.quantity == "course"
        for e in (f.lo, f.hi)
    ]
    return _param_closure(model, (ref.name for e in bearings for ref in ex.refs(e, "param")))


def _used_params(model: Model) -> set[str]:
    """Parameters the checks read: guards, events, lets, regions, decoders, input domains."""
    exprs: list[ex.Expr] = [r.guard for r in model.rules]
    exprs += [e.expr for e in model.events.values()] + [v.expr for v in model.lets.values()]
    exprs += [e for r in model.regions.values() for e in region_exprs(r)]
    exprs += [e for m in model.modes.values() for e in m.decoder.values()]
    exprs += [d for i in model.inputs for d in (i.domain or ())]
    return _param_closure(model, (r.name for e in exprs for r in ex.refs(e, "param")))


# --- what an expression reads -------------------------------------------------------------------


def regions_of(model: Model, exprs: Iterable[ex.Expr]) -> frozenset[str]:
    """The regions that expressions read, through events."""
    out: set[str] = set()
    seen: set[str] = set()
    todo = list(exprs)
    while todo:
        for ref in ex.refs(todo.pop()):
            if ref.kind == "region":
                out.add(ref.name)
            elif ref.kind == "event" and ref.name not in seen:
                seen.add(ref.name)
                todo.append(model.events[ref.name].expr)
    return frozenset(out)


def next_depth(e: ex.Expr) -> int:
    """How many steps ahead a property looks: the nesting depth of ``next``."""
    below = max((next_depth(c) for c in e.children()), default=0)
    return below + 1 if isinstance(e, ex.Next) else below


# --- the encoder --------------------------------------------------------------------------------


class Encoder:
    """Model expressions → z3 terms for one step (``tag``) under one valuation.

    ``side`` collects the constraints of fresh function values; the ctx adds them at its base
    level. ``mode`` (a z3 Int: the index of σ_k) and ``next_step`` serve ``in MODE`` and ``next``.
    """

    def __init__(
        self,
        model: Model,
        valuation: Valuation,
        tag: str = "",
        mode: Term | None = None,
        next_step: Callable[[], Encoder] | None = None,
    ) -> None:
        self.model, self.valuation, self.tag = model, valuation, tag
        self.mode, self.next_step = mode, next_step
        self.mode_index = {m: i for i, m in enumerate(model.modes)}
        self.side: list[Term] = []
        self._memo: dict[ex.Expr, Encoded] = {}
        self._closed_memo: dict[ex.Expr, bool] = {}
        self._undef: dict[ex.Expr, Term | None] = {}
        self._vars: dict[str, Term] = {}
        self._fresh = 0

    def term(self, e: ex.Expr) -> Term:
        """Expression → its z3 term."""
        return self.encode(e)[0]

    def approx(self, e: ex.Expr) -> bool:
        """Expression → whether its term over-approximates it."""
        return self.encode(e)[1]

    def encode(self, e: ex.Expr) -> Encoded:
        """Expression → (term, approximate), memoised: equal subexpressions share fresh values."""
        if e not in self._memo:
            self._memo[e] = self._fold(e) or self._build(e)
        return self._memo[e]

    def subevent(self, region: str) -> Term:
        """The sub-event of a region at this step."""
        key = f"s:{region}{self.tag}"
        if key not in self._vars:
            self._vars[key] = z3.Bool(key)
        return self._vars[key]

    def state(self, name: str) -> Term:
        """A state at this step."""
        key = f"q:{name}{self.tag}"
        if key not in self._vars:
            self._vars[key] = z3.Real(key)
        return self._vars[key]

    def param(self, name: str) -> Encoded:
        """A parameter → its value, its free real, or its expression over free reals."""
        if name in self.valuation.symbolic:
            return z3.Real(f"p:{name}"), False
        if name in self.valuation.derived:
            return self.encode(self.model.params[name].expr)
        return num(self.valuation.values[name]), False

    def fresh(self, what: str) -> Term:
        """A new real for a function value."""
        self._fresh += 1
        return z3.Real(f"f:{what}{self._fresh}{self.tag}")

    # --- nodes ---

    def _fold(self, e: ex.Expr) -> Encoded | None:
        """A subexpression over known values → its value, computed by the interpreter."""
        if isinstance(e, ex.Num | ex.Bool | ex.InMode | ex.Next) or not self._closed(e):
            return None
        try:
            v = evaluate(e, Env(self.valuation.values))
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            return None
        if isinstance(v, bool):
            return z3.BoolVal(v), False
        return (num(v), False) if math.isfinite(v) else None

    def _closed(self, e: ex.Expr) -> bool:
        """Whether an expression reads only numbers, constants and known parameters (memoised
        per node, so that a deep expression is walked once, not once per node)."""
        if e not in self._closed_memo:
            match e:
                case ex.InMode() | ex.Next():
                    closed = False
                case ex.Ref(kind=kind, name=name):
                    closed = kind == "constant" or (
                        kind == "param" and self.valuation.is_known(name)
                    )
                case _:
                    closed = all(self._closed(c) for c in e.children())
            self._closed_memo[e] = closed
        return self._closed_memo[e]

    def _build(self, e: ex.Expr) -> Encoded:
        match e:
            case ex.Num(value=v):
                return num(v), False
            case ex.Bool(value=b):
                return z3.BoolVal(b), False
            case ex.Ref(kind=kind, name=name):
                return self._ref(kind, name)
            case ex.Call(fn=fn, args=args):
                return self._call(fn, [self.encode(a) for a in args])
            case ex.Neg(arg=a):
                t, approx = self.encode(a)
                return -t, approx
            case ex.Arith(op=op, left=lhs, right=rhs):
                return self._arith(op, lhs, rhs)
            case ex.Compare(ops=ops, operands=xs):
                return self._undefined_compare(e, self._compare(ops, [self.encode(x) for x in xs]))
            case ex.InMode(mode=m):
                return self._in_mode(m)
            case ex.Next(arg=a):
                if self.next_step is None:
                    raise TypeError("`next` outside a property")
                return self.next_step().encode(a)
        return self._logic(e)

    def _logic(self, e: ex.Expr) -> Encoded:
        parts = [self.encode(c) for c in e.children()]
        terms = [t for t, _ in parts]
        approx = any(a for _, a in parts)
        match e:
            case ex.Not():
                return z3.Not(terms[0]), approx
            case ex.And():
                return z3.And(*terms), approx
            case ex.Or():
                return z3.Or(*terms), approx
            case ex.Implies():
                return z3.Implies(*terms), approx
            case ex.Cond():
                return z3.If(terms[1], terms[0], terms[2]), approx
        raise TypeError(f"cannot encode {type(e).__name__}")

    def _ref(self, kind: str, name: str) -> Encoded:
        if kind == "param":
            return self.param(name)
        if kind == "constant":
            return num(ex.CONSTANTS[name]), False
        if kind == "state":
            return self.state(name), False
        if kind == "region":
            return self.subevent(name), False
        if kind == "let":
            return self.encode(self.model.lets[name].expr)
        if kind == "event":
            return self.encode(self.model.events[name].expr)
        raise TypeError(f"cannot encode {kind} `{name}`")

    def _in_mode(self, mode: str) -> Encoded:
        if self.mode is None:
            raise TypeError("`in MODE` outside a property")
        return self.mode == self.mode_index[mode], False

    def _undefined_compare(self, e: ex.Compare, exact: Encoded) -> Encoded:
        """Where an operand may not be a real (NaN, or an infinity: ``0/0``, ``sqrt(-1)``,
        ``(-8)^(1/3)``), the comparison is a fresh boolean there, confirmed by the interpreter."""
        undefined = [u for u in (self.undefined(x) for x in e.operands) if u is not None]
        if not undefined:
            return exact
        self._fresh += 1
        free = z3.Bool(f"f:compare{self._fresh}{self.tag}")
        return z3.If(z3.Or(*undefined), free, exact[0]), True

    def undefined(self, e: ex.Expr) -> Term | None:
        """Where a numeric expression is NaN or infinite in IEEE arithmetic (a z3 condition, over
        the reals its term is encoded with), or None where it never is. Overflow of finite values
        is not counted: the checker reasons over the reals."""
        if e not in self._undef:
            self._undef[e] = None if self._fold(e) is not None else self._undefined(e)
        return self._undef[e]

    def _undefined(self, e: ex.Expr) -> Term | None:
        match e:
            case ex.Ref(kind="let", name=name):
                return self.undefined(self.model.lets[name].expr)
            case ex.Ref(kind="param", name=name) if name in self.valuation.derived:
                return self.undefined(self.model.params[name].expr)
            case ex.Neg(arg=a):
                return self.undefined(a)
            case ex.Cond(then=t, test=c, orelse=o):
                ut, uo = self.undefined(t), self.undefined(o)
                if ut is None and uo is None:
                    return None
                false = z3.BoolVal(False)
                return z3.If(self.term(c), false if ut is None else ut, false if uo is None else uo)
            case ex.Arith(op=op, left=lhs, right=rhs):
                return _any(self.undefined(lhs), self.undefined(rhs), self._domain(op, lhs, rhs))
            case ex.Call(fn=fn, args=args):
                edge = self.term(args[0]) < 0 if fn == "sqrt" else None
                return _any(*(self.undefined(a) for a in args), edge)
        return None

    def _domain(self, op: str, lhs: ex.Expr, rhs: ex.Expr) -> Term | None:
        """Where ``lhs op rhs`` of real operands is not a real: a zero divisor, a base ≤ 0."""
        value = _numeral(self.term(rhs))
        if op == "/":
            return None if value is not None and value != 0 else self.term(rhs) == 0
        if op == "^" and not (value is not None and value.denominator == 1 and value >= 0):
            return self.term(lhs) <= 0
        return None

    def _compare(self, ops: tuple[ex.CompareOp, ...], xs: list[Encoded]) -> Encoded:
        terms = [_COMPARE[op](a[0], b[0]) for op, a, b in zip(ops, xs, xs[1:], strict=False)]
        return z3.And(*terms) if len(terms) > 1 else terms[0], any(a for _, a in xs)

    def _arith(self, op: str, lhs: ex.Expr, rhs: ex.Expr) -> Encoded:
        (a, pa), (b, pb) = self.encode(lhs), self.encode(rhs)
        if op in "+-*":
            return {"+": a + b, "-": a - b, "*": a * b}[op], pa or pb
        value = _numeral(b)
        if op == "/":
            exact = value is not None and value != 0
            return a / b, pa or pb or not exact
        if value is not None and value.denominator == 1 and 0 <= value <= MAX_POWER:
            out = z3.RealVal(1)
            for _ in range(int(value)):
                out = out * a
            return out, pa
        return self.fresh("pow"), True

    def _call(self, fn: str, args: list[Encoded]) -> Encoded:
        terms = [t for t, _ in args]
        approx = any(a for _, a in args)
        exact = _EXACT.get(fn)
        if exact is not None:
            return exact(terms), approx
        define, over = _FRESH[fn]
        value = self.fresh(fn)
        self.side += define(value, terms)
        return value, approx or over


_COMPARE: dict[str, Callable[[Term, Term], Term]] = {
    "<": lambda a, b: a < b,
    "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b,
    "==": lambda a, b: a == b,
    "!=": lambda a, b: a != b,
}


def _any(*conditions: Term | None) -> Term | None:
    """The disjunction of the conditions that are not None, or None."""
    present = [c for c in conditions if c is not None]
    return None if not present else present[0] if len(present) == 1 else z3.Or(*present)


def _numeral(t: Term) -> Fraction | None:
    return t.as_fraction() if z3.is_rational_value(t) else None


def _min(xs: list[Term]) -> Term:
    out = xs[0]
    for x in xs[1:]:
        out = z3.If(x < out, x, out)  # a later value wins only if strictly smaller
    return out


def _max(xs: list[Term]) -> Term:
    out = xs[0]
    for x in xs[1:]:
        out = z3.If(x > out, x, out)
    return out


def _floor(x: Term) -> Term:
    return z3.ToReal(z3.ToInt(x))


def _round(x: Term) -> Term:
    """Round half to even, exactly."""
    f = _floor(x)
    even = z3.ToInt(f) % 2 == 0
    half = z3.RealVal("1/2")
    return z3.If(x - f < half, f, z3.If(x - f > half, f + 1, z3.If(even, f, f + 1)))


_EXACT: dict[str, Callable[[list[Term]], Term]] = {
    "abs": lambda t: z3.If(t[0] >= 0, t[0], -t[0]),
    "min": _min,
    "max": _max,
    "clip": lambda t: _min([_max([t[0], t[1]]), t[2]]),
    "floor": lambda t: _floor(t[0]),
    "round": lambda t: _round(t[0]),
}


def _hypot(v: Term, t: list[Term]) -> list[Term]:
    return [v >= 0, v * v == t[0] * t[0] + t[1] * t[1]]


def _sqrt(v: Term, t: list[Term]) -> list[Term]:
    return [v >= 0, z3.Implies(t[0] >= 0, v * v == t[0])]


def _angle(v: Term, t: list[Term]) -> list[Term]:
    return [v > -num(PI_OUTER), v <= num(PI_OUTER)]


def _wrap(v: Term, t: list[Term]) -> list[Term]:
    inside = z3.And(t[0] > -num(PI_INNER), t[0] <= num(PI_INNER))
    return [*_angle(v, t), z3.Implies(inside, v == t[0])]


def _unit(v: Term, t: list[Term]) -> list[Term]:
    return [v >= -1, v <= 1]


# A fresh real for the value, its defining constraints, and whether they only bound it.
_FRESH: dict[str, tuple[Callable[[Term, list[Term]], list[Term]], bool]] = {
    "sin": (_unit, True),
    "cos": (_unit, True),
    "tan": (lambda v, t: [], True),
    "atan2": (_angle, True),
    "sqrt": (_sqrt, True),  # exact where the argument is ≥ 0; NaN below
    "hypot": (_hypot, False),
    "wrap": (_wrap, True),
}
