"""Dimensions: a resolved expression → its dimension (:data:`rulec.units.Quantity`), and a
``dimension`` diagnostic for every sum, comparison, range or call whose operands do not fit.

The rules are LANGUAGE.md §2 (*Units and dimensions*): a bare number is unitless and fits every
dimension; `+`, `-`, comparisons, `min`/`max`/`clip`/`hypot`, the two branches of `if ... else`
and the two ends of a range need operands of one dimension; `*` and `/` combine them; `sqrt`
halves them; `sin`/`cos`/`tan`/`wrap` need an angle (or a number), `atan2` gives one. Parameters,
lets and inputs have the dimension of their expression (an input: of its domain); states are
unitless.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction

from rulec import expr as ex
from rulec.diagnostics import Span
from rulec.units import ANGLE, NUMBER, UNITS, Dim, Quantity, describe, fits, join, over, times

Report = Callable[[str, Span, str | None], None]
MAX_POWER = 64  # the largest power of a quantity with a unit, written as a number


@dataclass
class Dimensions:
    """The dimensions known so far (parameters, lets, inputs), where each came from, and every
    name the ruleset declares (so that `3 deg/s`, before units `3 deg` divided by `s`, is not
    silently read otherwise where `s` is a name)."""

    report: Report
    known: dict[str, Quantity] = field(default_factory=dict)
    origin: dict[str, str] = field(default_factory=dict)  # name → "param v = 250 kt"
    declared: frozenset[str] = frozenset()

    def of(self, e: ex.Expr) -> Quantity:
        """The dimension of a resolved expression (None: unitless, or boolean), reporting every
        mismatch inside it."""
        match e:
            case ex.Num(unit=unit):
                return self.number(e, unit)
            case ex.Ref(kind=kind, name=name):
                return self.known.get(name) if kind in ("param", "let", "input") else None
            case ex.Neg(arg=x):
                return self.of(x)
            case ex.Arith(op=op, left=lhs, right=rhs):
                return self.arith(e, op, lhs, rhs)
            case ex.Compare(operands=xs):
                qs = [self.of(x) for x in xs]
                for i in range(len(xs) - 1):
                    self.same(
                        e, xs[i], qs[i], xs[i + 1], qs[i + 1], "compares", "with", "a comparison"
                    )
                return None
            case ex.Call(fn=fn, args=args):
                return self.call(e, fn, args)
            case ex.Cond(then=t, test=c, orelse=o):
                self.of(c)
                qt, qo = self.of(t), self.of(o)
                if not fits(qt, qo):
                    msg = f"the two branches of `{_text(e)}` are {describe(qt)} and {describe(qo)}"
                    self.report(msg, e.span, "both branches of `if ... else` need one dimension")
                return join(qt, qo)
            case ex.Bounded(written=w):
                for child in w.children():
                    self.of(child)
                return None
        for child in e.children():
            self.of(child)
        return None

    def number(self, e: ex.Expr, unit: str) -> Quantity:
        if not unit:
            return None
        if unit.startswith("deg/") and (name := unit.split("/")[1]) in self.declared:
            number = _text(e).split(" ")[0]
            msg = (
                f"`{_text(e)}` is read as {number} {UNITS[unit].meaning.split(',')[0]}, but the "
                f"ruleset also declares `{name}`"
            )
            hint = f"for {number} {unit.split('/')[0]} divided by `{name}` write `{number} "
            hint += f"{unit.split('/')[0]} / {name}`, with spaces; or rename `{name}`"
            self.report(msg, e.span, hint)
        return UNITS[unit].dim

    def arith(self, e: ex.Expr, op: str, lhs: ex.Expr, rhs: ex.Expr) -> Quantity:
        ql, qr = self.of(lhs), self.of(rhs)
        if op == "+":
            self.same(e, lhs, ql, rhs, qr, "adds", "to", "+")
            return join(ql, qr)
        if op == "-":
            self.same(e, rhs, qr, lhs, ql, "subtracts", "from", "-")
            return join(ql, qr)
        if op == "*":
            return times(ql, qr)
        if op == "/":
            return over(ql, qr)
        return self.power(e, lhs, ql, rhs, qr)

    def power(
        self, e: ex.Expr, base: ex.Expr, qb: Quantity, exp: ex.Expr, qe: Quantity
    ) -> Quantity:
        if not fits(qe, NUMBER):
            msg = f"the power in `{_text(e)}` is {describe(qe)}; a power is a plain number"
            self.report(msg, exp.span, None)
            return qb
        if isinstance(base, ex.Num) and base.unit and _starts_together(base.span, e.span):
            written = f"{base.text} ^ {_text(exp)}"
            msg = f"`{written}` raises the quantity `{base.text}` to a power, not its unit"
            hint = f"write `({base.text}) ^ {_text(exp)}` if that is meant; units have no powers"
            self.report(msg, e.span, hint)
        if qb is None:
            return None
        k = _written_power(exp)
        if k is not None:
            return qb**k
        if qb.length == 0 and qb.time == 0:
            return NUMBER
        msg = f"`{_text(e)}` raises {describe(qb)} to a power that is not a number written out"
        self.report(msg, e.span, f"write the power as a number, e.g. `{_text(base)} ^ 2`")
        return qb

    def call(self, e: ex.Expr, fn: str, args: tuple[ex.Expr, ...]) -> Quantity:
        qs = [self.of(x) for x in args]
        if fn in ("sin", "cos", "tan", "wrap") and len(args) == 1:
            self.angle(e, args[0], qs[0], f"`{fn}`")
            return qs[0] if fn == "wrap" or qs[0] is None else NUMBER
        if fn == "sqrt" and len(args) == 1:
            return None if qs[0] is None else qs[0] ** Fraction(1, 2)
        if fn in ("abs", "floor", "round") and len(args) == 1:
            return qs[0]
        if fn in ("min", "max", "clip", "hypot", "atan2"):
            out: Quantity = qs[0] if qs else None
            for x, q in zip(args[1:], qs[1:], strict=True):
                if not fits(out, q):
                    msg = f"the arguments of `{fn}` are {describe(out)} and {describe(q)}"
                    self.report(msg, x.span, f"the arguments of `{fn}` need one dimension")
                out = join(out, q)
            if fn == "atan2":
                return None if out is None else ANGLE
            return out
        return None

    def angle(self, e: ex.Expr, x: ex.Expr, q: Quantity, what: str) -> None:
        if not fits(q, ANGLE):
            msg = f"{what} takes an angle, but `{_text(x)}` is {describe(q)}"
            self.report(msg, x.span, self.whence(x))

    def same(
        self,
        e: ex.Expr,
        a: ex.Expr,
        qa: Quantity,
        b: ex.Expr,
        qb: Quantity,
        verb: str,
        prep: str,
        op: str,
    ) -> None:
        """`a` and `b` must fit: "`5 NM + 3 s` adds a length to a time"."""
        if fits(qa, qb):
            return
        msg = f"`{_text(e)}` {verb} {describe(qa)} {prep} {describe(qb)}"
        what = f"`{op}`" if len(op) == 1 else op
        hint = self.whence(a) or self.whence(b) or f"both sides of {what} need one dimension"
        self.report(msg, e.span, hint)

    def whence(self, x: ex.Expr) -> str | None:
        """Where the dimension of a name comes from, for a hint."""
        if isinstance(x, ex.Ref) and x.name in self.origin and self.known.get(x.name):
            return f"`{x.name}` is {describe(self.known[x.name])} (`{self.origin[x.name]}`)"
        return None

    def ends(self, lo: ex.Expr, q_lo: Quantity, hi: ex.Expr, q_hi: Quantity, what: str) -> None:
        """The two ends of a range `lo .. hi` need one dimension (in a slot of its own dimension,
        as a region's, each end's check implies it; this is for ranges of any dimension)."""
        if not fits(q_lo, q_hi):
            msg = (
                f"the {what} range `{_text(lo)} .. {_text(hi)}` runs from {describe(q_lo)} to "
                f"{describe(q_hi)}"
            )
            self.report(msg, hi.span, "both ends of a range need one dimension")

    def require(self, e: ex.Expr, want: Dim, slot: str) -> Quantity:
        """The dimension of ``e``, which must fit ``want`` (the slot's: a range is a length)."""
        q = self.of(e)
        if not fits(q, want):
            msg = f"{slot} is {describe(want)}, but `{_text(e)}` is {describe(q)}"
            self.report(msg, e.span, self.whence(e) or units_hint(want))
        return q


def units_hint(want: Dim) -> str | None:
    """ "write it in `m`, `km`, `NM` or `ft`", for a dimension the table has units of."""
    names = [u.name for u in UNITS.values() if fits(u.dim, want) and u.dim.angle == want.angle]
    if not names:
        return None
    listed = (
        ", ".join(f"`{n}`" for n in names[:-1]) + f" or `{names[-1]}`" if len(names) > 1 else ""
    )
    return f"write it in {listed or f'`{names[0]}`'}"


def _text(e: ex.Expr) -> str:
    text = ex.unparse(e)
    return text if len(text) <= 40 else text[:37] + "..."


def _starts_together(a: Span, b: Span) -> bool:
    return (a.line, a.column) == (b.line, b.column)


def _written_power(e: ex.Expr) -> Fraction | None:
    """The power of `x ^ 2`, `x ^ -1`, `x ^ 0.5` when written as a bare number, else None."""
    sign = 1
    while isinstance(e, ex.Neg):
        e, sign = e.arg, -sign
    if not isinstance(e, ex.Num) or e.unit or not math.isfinite(e.value):
        return None
    if abs(e.value) > MAX_POWER:
        return None
    return sign * Fraction(e.value).limit_denominator(1000)
