"""Print Model expressions as numpy code (two-valued) for generated modules.

:func:`print_expr` turns a resolved expression into a :mod:`~rulec.codegen.layout` document whose
flat text is a Python expression over numpy arrays, with the semantics of the reference
interpreter (:mod:`rulec.model.evaluate`): IEEE arithmetic (``1/0`` is ``inf``; generated code runs
under ``np.errstate(all="ignore")``), ``^`` and ``sin cos tan atan2 hypot`` through
:mod:`rulec.runtime.numeric` (the interpreter's bits whatever the batch's layout), ``min``/``max``
with Python's tie and NaN rules, ``a if c else b`` as ``np.where``. A :class:`Scope` says how each
kind of name prints: a parameter as a column of the parameter array, a state as a column of ``Q``,
a ``let`` or an event as a local variable (computed beforehand, see :func:`needed`).
Sub-expressions made only of literals are evaluated at compile time by the reference interpreter,
and a ``let`` whose value is such a literal is a numpy float (:func:`let_doc`), so no Python scalar
arithmetic (which would raise on ``1/0`` or overflow, or give a complex number) is left in the
output.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from rulec import expr as ex
from rulec.codegen.layout import Cat, Doc, Group, flat
from rulec.codegen.names import local
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Model

# Python precedence of what we print (higher binds tighter).
ATOM, UNARY, MUL, ADD, BITAND, BITOR, CMP = 100, 80, 70, 60, 50, 40, 30
ARITH = {"+": ("+", ADD), "-": ("-", ADD), "*": ("*", MUL), "/": ("/", MUL)}
CALLS = {
    "sin": "_num.sin",
    "cos": "_num.cos",
    "tan": "_num.tan",
    "atan2": "_num.atan2",
    "sqrt": "np.sqrt",
    "abs": "np.abs",
    "hypot": "_num.hypot",
    "floor": "np.floor",
    "round": "np.round",
    "wrap": "_num.wrap",
    "min": "_num.fmin",
    "max": "_num.fmax",
}
BRANCHES = {
    "min": "_br.fmin",
    "max": "_br.fmax",
    "clip": "_br.fmin",
    "wrap": "_br.wrap",
    "abs": "_br.abs_",
    "floor": "_br.floor",
    "round": "_br.round_",
    "atan2": "_br.atan2",
    "tan": "_br.tan",
}
"""The non-smooth calls and their recording functions (rulec.runtime.branches)."""


@dataclass(frozen=True)
class Scope:
    """How names print. ``params``/``states``/``inputs``/``regions`` map a name to its column."""

    params: Mapping[str, int]
    states: Mapping[str, int] = field(default_factory=dict)
    inputs: Mapping[str, int] = field(default_factory=dict)
    regions: Mapping[str, int] = field(default_factory=dict)
    param_array: str = "P"
    state_array: str = "Q"
    input_array: str = "U"
    region_array: str = "S"
    batch: bool = True  # columns as ``A[..., j]``; else ``A[j]`` (scalar rows)
    branches: bool = False  # non-smooth operations through rulec.runtime.branches, codes to K

    def column(self, array: str, index: int) -> str:
        return f"{array}[..., {index}]" if self.batch else f"{array}[{index}]"


@dataclass(frozen=True)
class Printed:
    doc: Doc
    prec: int


def literal(value: float | bool) -> str:
    """A compile-time value as Python source."""
    if isinstance(value, bool):
        return "True" if value else "False"
    if math.isnan(value):
        return "np.nan"
    if math.isinf(value):
        return "np.inf" if value > 0 else "-np.inf"
    return repr(float(value))


def is_literal(e: ex.Expr) -> bool:
    """The expression reads nothing but numbers, booleans and built-in constants."""
    return all(not isinstance(n, ex.Ref) or n.kind == "constant" for n in e.walk()) and not any(
        isinstance(n, ex.InMode | ex.Next | ex.Name) for n in e.walk()
    )


def print_expr(e: ex.Expr, scope: Scope) -> Doc:
    """A resolved expression → a document of numpy code."""
    return _print(e, scope).doc


def _paren(p: Printed, min_prec: int) -> Doc:
    return Group("(", (p.doc,), ")", sep="", trailing=False) if p.prec < min_prec else p.doc


def _binary(left: Printed, op: str, right: Printed, prec: int) -> Printed:
    items = (_paren(left, prec), Cat(op + " ", _paren(right, prec + 1)))
    return Printed(
        Group("(", items, ")", sep=" ", flat_open="", flat_close="", trailing=False), prec
    )


def _call(fn: str, args: list[Doc]) -> Printed:
    return Printed(Group(fn + "(", tuple(args), ")"), ATOM)


def _print(e: ex.Expr, scope: Scope) -> Printed:
    if is_literal(e) and not isinstance(e, ex.Num | ex.Bool):
        value = evaluate(e, Env({}))
        text = literal(value)
        return Printed(text, UNARY if text.startswith("-") else ATOM)
    match e:
        case ex.Num(value=v):
            return Printed(literal(float(v)), ATOM)
        case ex.Bool(value=b):
            return Printed(literal(b), ATOM)
        case ex.Ref(kind=kind, name=name):
            return Printed(_ref(kind, name, scope), ATOM)
        case ex.Call(fn=fn, args=args) if scope.branches and fn in BRANCHES:
            return _branch_call(fn, [print_expr(a, scope) for a in args])
        case ex.Call(fn=fn, args=args):
            return _print_call(fn, [print_expr(a, scope) for a in args])
        case ex.Neg(arg=a):
            return Printed(Cat("-", _paren(_print(a, scope), UNARY)), UNARY)
        case ex.Arith(op="^" | "/" as op, left=lhs, right=rhs) if scope.branches and has_pole(
            op, rhs
        ):
            fn = "_br.power" if op == "^" else "_br.div"
            return _call(fn, ["K", print_expr(lhs, scope), print_expr(rhs, scope)])
        case ex.Arith(op="^", left=lhs, right=rhs):
            return _call("_num.power", [print_expr(lhs, scope), print_expr(rhs, scope)])
        case ex.Arith(op=op, left=lhs, right=rhs):
            text, prec = ARITH[op]
            return _binary(_print(lhs, scope), text, _print(rhs, scope), prec)
        case ex.Compare(ops=(op,), operands=(lhs, rhs)):
            return _binary(_print(lhs, scope), op, _print(rhs, scope), CMP)
        case ex.Not(arg=a):
            return _call("np.logical_not", [print_expr(a, scope)])
        case ex.And(left=lhs, right=rhs):
            return _binary(_print(lhs, scope), "&", _print(rhs, scope), BITAND)
        case ex.Or(left=lhs, right=rhs):
            return _binary(_print(lhs, scope), "|", _print(rhs, scope), BITOR)
        case ex.Implies(left=lhs, right=rhs):
            neg = _call("np.logical_not", [print_expr(lhs, scope)])
            return _binary(neg, "|", _print(rhs, scope), BITOR)
        case ex.Cond(then=t, test=c, orelse=o) if scope.branches:
            return _call("_br.where", ["K", *(print_expr(x, scope) for x in (c, t, o))])
        case ex.Cond(then=t, test=c, orelse=o):
            return _call("np.where", [print_expr(x, scope) for x in (c, t, o)])
    raise TypeError(f"cannot print {type(e).__name__} as code")


def _print_call(fn: str, args: list[Doc]) -> Printed:
    if fn == "clip":
        return _call("_num.fmin", [_call("_num.fmax", args[:2]).doc, args[2]])
    return _call(CALLS[fn], args)


def has_pole(op: str, rhs: ex.Expr) -> bool:
    """Whether ``lhs op rhs`` (``/`` or ``^``) has a branch to record: a division by anything but
    a literal, a power to anything but a literal integer >= 0."""
    if not is_literal(rhs):
        return True
    if op == "/":
        return False
    value = evaluate(rhs, Env({}))
    return not (isinstance(value, float | int) and value >= 0 and float(value).is_integer())


def _branch_call(fn: str, args: list[Doc]) -> Printed:
    if fn == "clip":
        return _call("_br.fmin", ["K", _call("_br.fmax", ["K", *args[:2]]).doc, args[2]])
    return _call(BRANCHES[fn], ["K", *args])


def _ref(kind: str, name: str, scope: Scope) -> str:
    if kind == "param":
        return scope.column(scope.param_array, scope.params[name])
    if kind == "state":
        return scope.column(scope.state_array, scope.states[name])
    if kind == "input":
        return scope.column(scope.input_array, scope.inputs[name])
    if kind == "region":
        return scope.column(scope.region_array, scope.regions[name])
    if kind == "constant":
        return "np.pi" if name == "pi" else literal(ex.CONSTANTS[name])
    return local(kind, name)


def let_doc(e: ex.Expr, scope: Scope) -> Doc:
    """The value of a ``let``: a literal one as ``np.float64(...)``, so that arithmetic on it in
    later expressions is numpy's (IEEE, no exception), not Python's."""
    if is_literal(e):
        value = evaluate(e, Env({}))
        if not isinstance(value, bool):
            return f"np.float64({literal(value)})"
    return print_expr(e, scope)


def needed(model: Model, exprs: list[ex.Expr]) -> tuple[list[str], list[str]]:
    """The lets and events that ``exprs`` read, transitively, each in definition order."""
    lets: set[str] = set()
    events: set[str] = set()
    todo = list(exprs)
    while todo:
        for r in ex.refs(todo.pop()):
            if r.kind == "let" and r.name not in lets:
                lets.add(r.name)
                todo.append(model.lets[r.name].expr)
            elif r.kind == "event" and r.name not in events:
                events.add(r.name)
                todo.append(model.events[r.name].expr)
    return [n for n in model.lets if n in lets], [n for n in model.events if n in events]


def prologue(
    model: Model,
    exprs: list[ex.Expr],
    scope: Scope,
    indent: str,
    event_doc: Callable[[str], Doc] | None = None,
) -> list[str]:
    """Statements that compute the lets and events ``exprs`` read, as indented lines."""
    from rulec.codegen.layout import statement

    lets, events = needed(model, exprs)
    out: list[str] = []
    for n in lets:
        out += statement(f"{local('let', n)} = ", let_doc(model.lets[n].expr, scope), indent)
    for n in events:
        doc = event_doc(n) if event_doc else print_expr(model.events[n].expr, scope)
        out += statement(f"{local('event', n)} = ", doc, indent)
    return out


__all__ = ["Printed", "Scope", "flat", "let_doc", "literal", "needed", "print_expr", "prologue"]
