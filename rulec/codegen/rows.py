"""Rows: Model expressions → scalar statements for the compiled row kernel (numba, nopython).

The generated ``_rows`` kernel of a monitor integrates blocks of rows, a stage of one row at a
time; its laws are printed here as statements over floats and bools: a parameter is ``p[j]`` (the
row's), a state ``a_j``, an input ``u_j`` (local scalars). The semantics are those of
:mod:`rulec.runtime.numeric`, written out:
``min``/``max`` keep the first argument unless a later one is strictly smaller/greater, ``wrap``
is ``pi - fmod(pi - x, 2 pi)`` folded into (-pi, pi] (NaN for a non-finite angle), ``^`` has the
special exponents 2, -1 and 0.5 of :func:`rulec.runtime.numeric.power`. Functions are those of
``math`` (numba compiles them to the C library's, faster there than numpy's scalar ones), so
``sin cos tan atan2 hypot`` and ``^`` may differ from numpy's vector loops in the last bits
(LANGUAGE.md, "Integration"). The kernel is
compiled with IEEE division (``1/0`` is ``inf``) and is not meant to run as plain Python.

A call written out as statements (``min max clip wrap ^``) gets its arguments in temporaries
``t_N``; a long expression is cut into temporaries so that every line fits.

Every non-smooth operation (``min max clip wrap abs floor round atan2 tan``, ``if``, a division
by a non-literal, ``^`` to anything but a literal integer >= 0) also notes the code of the branch
it took (those of :mod:`rulec.runtime.branches`) in a slot of its own (:meth:`Emitter.note`):
where the kernel is given ``kinks``, a row whose code at some evaluation differs from its first
evaluation's is marked there; otherwise the notes are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rulec import expr as ex
from rulec.codegen.names import local
from rulec.codegen.printer import Scope, has_pole, is_literal, literal
from rulec.model.evaluate import Env, evaluate

CALLS = {
    "sin": "math.sin",
    "cos": "math.cos",
    "tan": "math.tan",
    "atan2": "math.atan2",
    "sqrt": "math.sqrt",
    "abs": "abs",
    "hypot": "math.hypot",
    "floor": "np.floor",
    "round": "np.round",
}
NOTES = {
    "abs": "1.0 if {0} < 0 else 0.0",
    "floor": "{r}",
    "round": "{r}",
    "atan2": "1.0 if {1} < 0 and math.copysign(1.0, {0}) < 0 else 0.0",
    "tan": "np.floor({0} / np.pi + 0.5)",
}
"""The branch codes of the other non-smooth calls (rulec.runtime.branches), of the arguments
{0}, {1} and the value {r}."""
LONG = 56  # an expression longer than this goes to a temporary
ARITH = ("+", "-", "*", "/")


@dataclass
class Emitter:
    """Statements at ``indent`` computing expressions of ``scope`` (a scalar scope)."""

    scope: Scope
    indent: str
    lines: list[str] = field(default_factory=list)
    counter: list[int] = field(default_factory=lambda: [0])  # shared by the emitters of a kernel
    slots: list[int] = field(default_factory=lambda: [0])  # branch codes, shared likewise

    def note(self, code: str) -> None:
        """The branch code ``code`` (a float) of a non-smooth operation, in the next slot: with
        ``kinks_on``, kept in ``first`` at the row's first evaluation, else compared with it (NaN
        equal to NaN), ``kinks[b + j]`` set where it differs (rulec.runtime.branches)."""
        i, s = self.indent, self.slots[0]
        self.slots[0] += 1
        self.lines += [
            f"{i}if kinks_on:",
            f"{i}    c_ = {_bare(code)}",
            f"{i}    f_ = first[{s}, j]",
            f"{i}    if first_eval:",
            f"{i}        first[{s}, j] = c_",
            f"{i}    elif c_ != f_ and (c_ == c_ or f_ == f_):",
            f"{i}        kinks[b + j] = True",
        ]

    def assign(self, target: str, e: ex.Expr) -> None:
        """``target = e`` as statements."""
        self.lines.append(f"{self.indent}{target} = {_bare(self.expr(e))}")

    def temp(self, text: str) -> str:
        """A new temporary holding ``text``."""
        self.counter[0] += 1
        name = f"t_{self.counter[0]}"
        self.lines.append(f"{self.indent}{name} = {_bare(text)}")
        return name

    def expr(self, e: ex.Expr) -> str:
        """An expression whose value is ``e``'s (statements for its parts emitted first)."""
        text = self._expr(e)
        return self.temp(text) if len(text) > LONG else text

    def _expr(self, e: ex.Expr) -> str:
        if is_literal(e) and not isinstance(e, ex.Bool):
            return _literal(evaluate(e, Env({})))
        match e:
            case ex.Bool(value=b):
                return "True" if b else "False"
            case ex.Ref(kind=kind, name=name):
                return self._ref(kind, name)
            case ex.Call(fn=fn, args=args):
                return self._call(fn, args)
            case ex.Neg(arg=a):
                return f"(-{self.expr(a)})"
            case ex.Arith(op="^", left=lhs, right=rhs):
                base, exponent = self.atom(lhs), self.atom(rhs)
                if has_pole("^", rhs):
                    self.note(f"1.0 if {base} < 0 else 0.0")
                return self._power(base, exponent)
            case ex.Arith(op="/", left=lhs, right=rhs) if has_pole("/", rhs):
                num, den = self.expr(lhs), self.atom(rhs)
                self.note(f"1.0 if {den} < 0 else 0.0")
                return f"({num} / {den})"
            case ex.Arith(op=op, left=lhs, right=rhs) if op in ARITH:
                return f"({self.expr(lhs)} {op} {self.expr(rhs)})"
            case ex.Compare(ops=(op,), operands=(lhs, rhs)):
                return f"({self.expr(lhs)} {op} {self.expr(rhs)})"
            case ex.Not(arg=a):
                return f"(not {self.expr(a)})"
            case ex.And(left=lhs, right=rhs):
                return f"({self.expr(lhs)} and {self.expr(rhs)})"
            case ex.Or(left=lhs, right=rhs):
                return f"({self.expr(lhs)} or {self.expr(rhs)})"
            case ex.Implies(left=lhs, right=rhs):
                return f"((not {self.expr(lhs)}) or {self.expr(rhs)})"
            case ex.Cond(then=t, test=c, orelse=o):
                test, then, orelse = self.atom(c), self.atom(t), self.atom(o)
                self.note(f"1.0 if {test} else 0.0")
                return f"({then} if {test} else {orelse})"
        raise TypeError(f"cannot print {type(e).__name__} as scalar code")

    def atom(self, e: ex.Expr) -> str:
        """``e`` in a name or a literal (evaluated once, read many times)."""
        text = self._expr(e)
        return text if text.isidentifier() or _is_number(text) else self.temp(text)

    def _ref(self, kind: str, name: str) -> str:
        s = self.scope
        if kind == "param":
            return f"{s.param_array}[{s.params[name]}]"
        if kind == "state":
            return f"{s.state_array}_{s.states[name]}"
        if kind == "input":
            return f"{s.input_array}_{s.inputs[name]}"
        if kind == "constant":
            return "np.pi" if name == "pi" else _literal(ex.CONSTANTS[name])
        return local(kind, name)

    def _call(self, fn: str, args: tuple[ex.Expr, ...]) -> str:
        if fn in ("min", "max"):
            return self._extreme("<" if fn == "min" else ">", [self.atom(a) for a in args])
        if fn == "clip":
            low = self._extreme(">", [self.atom(args[0]), self.atom(args[1])])
            return self._extreme("<", [low, self.atom(args[2])])
        if fn == "wrap":
            angle = self.atom(args[0])
            r = self._wrap(angle)
            self.note(f"np.round(({angle} - {r}) / (2 * np.pi))")
            return r
        if fn in NOTES:
            atoms = [self.atom(a) for a in args]
            r = self.temp(f"{CALLS[fn]}({', '.join(atoms)})")
            self.note(NOTES[fn].format(*atoms, r=r))
            return r
        return f"{CALLS[fn]}({', '.join(_bare(self.expr(a)) for a in args)})"

    def _extreme(self, op: str, values: list[str]) -> str:
        """min (op ``<``) or max (``>``): a later value wins only if strictly smaller/greater."""
        best, index = self.temp(values[0]), self.temp("0.0")
        for k, v in enumerate(values[1:], start=1):
            self.lines.append(f"{self.indent}if {v} {op} {best}:")
            self.lines.append(f"{self.indent}    {best} = {v}")
            self.lines.append(f"{self.indent}    {index} = {float(k)!r}")
        self.note(index)
        return best

    def _wrap(self, angle: str) -> str:
        """numeric.wrap: pi - fmod(pi - a, 2 pi), then -2 pi above pi; NaN if a is not finite.
        The fmod of z in (-2 pi, 4 pi) is z or z - 2 pi, exactly (as in numeric.wrap)."""
        i = self.indent
        z = self.temp(f"np.pi - {angle}")
        self.lines += [f"{i}if -2 * np.pi < {z} < 2 * np.pi:", f"{i}    pass"]
        self.lines += [f"{i}elif 2 * np.pi <= {z} < 4 * np.pi:", f"{i}    {z} = {z} - 2 * np.pi"]
        self.lines += [f"{i}elif math.isfinite({angle}):", f"{i}    {z} = np.fmod({z}, 2 * np.pi)"]
        self.lines += [f"{i}else:", f"{i}    {z} = np.nan"]
        r = self.temp(f"np.pi - {z}")
        self.lines += [f"{i}if {r} > np.pi:", f"{i}    {r} = {r} - 2 * np.pi"]
        return r

    def _power(self, base: str, exponent: str) -> str:
        """numeric.power: x * x, 1 / x and sqrt (+0 for -0, inf for -inf) for 2, -1, 0.5."""
        r, i = self.temp(f"np.power({base}, {exponent})"), self.indent
        self.lines += [f"{i}if {exponent} == 2.0:", f"{i}    {r} = {base} * {base}"]
        self.lines += [f"{i}elif {exponent} == -1.0:", f"{i}    {r} = 1.0 / {base}"]
        self.lines += [f"{i}elif {exponent} == 0.5:"]
        self.lines += [f"{i}    {r} = np.inf if {base} == -np.inf else np.sqrt({base}) + 0.0"]
        return r


def _literal(value: float | bool) -> str:
    """A compile-time value: a float, never a Python int (numba types both the same way)."""
    if isinstance(value, bool):
        return "True" if value else "False"
    return literal(float(value))


def _bare(text: str) -> str:
    """``text`` without the parentheses around the whole of it, if it has them."""
    if not text.startswith("("):
        return text
    depth = 0
    for k, c in enumerate(text):
        depth += {"(": 1, ")": -1}.get(c, 0)
        if depth == 0:
            return text[1:-1] if k == len(text) - 1 else text
    return text


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return text in ("np.pi", "np.inf", "-np.inf", "np.nan")
    return True
