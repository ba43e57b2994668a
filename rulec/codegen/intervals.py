"""Print Model expressions as interval code for generated modules (set-valued laws).

:func:`print_interval` turns a resolved expression into a document whose flat text is a call tree
of :mod:`rulec.runtime.interval` (imported as ``_iv``): every real sub-expression is an interval
``(lo, hi)`` holding its value at every point of the boxes it reads, every boolean one a pair
(can be true, can be false). A state is a column of the box ``(Xlo, Xhi)``, an input one of
``(Ulo, Uhi)``, a parameter a point; a ``let`` is a local interval computed beforehand
(computed first in each block). Sub-expressions of literals are evaluated at compile time by the
reference interpreter, as in :mod:`rulec.codegen.printer`.
"""

from __future__ import annotations

from collections.abc import Callable

from rulec import expr as ex
from rulec.codegen.layout import Doc, Group, statement
from rulec.codegen.names import local
from rulec.codegen.printer import Scope, is_literal, literal, needed
from rulec.diagnostics import Span
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Model

Marker = Callable[[Span | None], str]  # a span → ``path:line`` for comments

FUNCTIONS = {
    "sin": "_iv.sin",
    "cos": "_iv.cos",
    "tan": "_iv.tan",
    "atan2": "_iv.atan2",
    "sqrt": "_iv.sqrt",
    "abs": "_iv.abs_",
    "hypot": "_iv.hypot",
    "floor": "_iv.floor",
    "round": "_iv.round_",
    "wrap": "_iv.wrap",
    "min": "_iv.min_",
    "max": "_iv.max_",
    "clip": "_iv.clip",
}
ARITH = {"+": "_iv.add", "-": "_iv.sub", "*": "_iv.mul", "/": "_iv.div", "^": "_iv.power"}
STATE_BOX, INPUT_BOX = ("Xlo", "Xhi"), ("Ulo", "Uhi")


def _call(fn: str, args: list[Doc]) -> Doc:
    return Group(fn + "(", tuple(args), ")")


def print_interval(e: ex.Expr, scope: Scope) -> Doc:
    """A resolved expression → a document of interval code."""
    if is_literal(e):
        value = evaluate(e, Env({}))
        if isinstance(value, bool):
            return f"_iv.truth({literal(value)})"
        return f"_iv.const({literal(float(value))})"
    p = print_interval
    match e:
        case ex.Ref(kind="param", name=name):
            return f"_iv.point({scope.column(scope.param_array, scope.params[name])})"
        case ex.Ref(kind="state", name=name):
            return f"_iv.column({', '.join(STATE_BOX)}, {scope.states[name]})"
        case ex.Ref(kind="input", name=name):
            return f"_iv.column({', '.join(INPUT_BOX)}, {scope.inputs[name]})"
        case ex.Ref(kind=kind, name=name):
            return local(kind, name)
        case ex.Call(fn=fn, args=args):
            return _call(FUNCTIONS[fn], [p(a, scope) for a in args])
        case ex.Neg(arg=a):
            return _call("_iv.neg", [p(a, scope)])
        case ex.Arith(op=op, left=lhs, right=rhs):
            return _call(ARITH[op], [p(lhs, scope), p(rhs, scope)])
        case ex.Compare(ops=(op,), operands=(lhs, rhs)):
            return _call("_iv.compare", [repr(op), p(lhs, scope), p(rhs, scope)])
        case ex.Not(arg=a):
            return _call("_iv.not_", [p(a, scope)])
        case ex.And(left=lhs, right=rhs):
            return _call("_iv.and_", [p(lhs, scope), p(rhs, scope)])
        case ex.Or(left=lhs, right=rhs):
            return _call("_iv.or_", [p(lhs, scope), p(rhs, scope)])
        case ex.Implies(left=lhs, right=rhs):
            return _call("_iv.implies", [p(lhs, scope), p(rhs, scope)])
        case ex.Cond(then=t, test=c, orelse=o):
            return _call("_iv.cond", [p(c, scope), p(t, scope), p(o, scope)])
    raise TypeError(f"cannot print {type(e).__name__} as interval code")


# --- the blocks of the generated core (templates/core.py.j2, "set-valued laws") -----------------

I1, I2 = "    ", "        "


def _guarded(lines: list[str], result: str) -> str:
    return "\n".join([f'{I1}with np.errstate(all="ignore"):', *lines, f"{I1}return {result}"])


def _prologue(model: Model, exprs: list[ex.Expr], scope: Scope, marker: Marker) -> list[str]:
    lets, _ = needed(model, exprs)
    out: list[str] = []
    for n in lets:
        out.append(f"{I2}# let {n} {marker(model.lets[n].span)}")
        out += statement(f"{local('let', n)} = ", print_interval(model.lets[n].expr, scope), I2)
    return out


def _box(n: int) -> list[str]:
    return [f"{I2}lo = np.empty((*shape, {n}))", f"{I2}hi = np.empty((*shape, {n}))"]


def _items(items: list[tuple[str, Doc, Doc | None]]) -> list[str]:
    """``lo[..., j], hi[..., j]`` from one interval (hi None) or from two (the lower of the first,
    the upper of the second), each after a comment."""
    out: list[str] = []
    for j, (note, a, b) in enumerate(items):
        out.append(f"{I2}# {note}")
        if b is None:
            out += statement(f"lo[..., {j}], hi[..., {j}] = ", a, I2)
        else:
            out += statement(f"lo[..., {j}] = ", a, I2, "[0]")
            out += statement(f"hi[..., {j}] = ", b, I2, "[1]")
    return out


def interval_laws(model: Model, scope: Scope, marker: Marker) -> list[dict[str, str]]:
    """Per mode, the body of ``_ilaw_MODE(Xlo, Xhi, P)``: its inputs as intervals over a box."""
    out = []
    for mode in model.modes.values():
        items: list[tuple[str, Doc, Doc | None]] = []
        exprs: list[ex.Expr] = []
        for n, e in mode.decoder.items():
            note = f"{n} {marker(mode.assign_spans.get(n, mode.span))}"
            if n in mode.bounds:
                lo, hi = mode.bounds[n]
                exprs += [lo, hi]
                items.append((note, print_interval(lo, scope), print_interval(hi, scope)))
            else:
                exprs.append(e)
                items.append((note, print_interval(e, scope), None))
        lines = _prologue(model, exprs, scope, marker) + _box(len(items)) + _items(items)
        out.append(
            {
                "name": f"_ilaw_{mode.name}",
                "mode": mode.name,
                "marker": marker(mode.span),
                "body": _guarded(lines, "lo, hi"),
            }
        )
    return out


def interval_dynamics(model: Model, scope: Scope, marker: Marker) -> str:
    """The body of ``idynamics(Xlo, Xhi, Ulo, Uhi, P)``."""
    exprs = list(model.dynamics.values())
    items: list[tuple[str, Doc, Doc | None]] = [
        (f"der {s} {marker(e.span)}", print_interval(e, scope), None)
        for s, e in model.dynamics.items()
    ]
    lines = _prologue(model, exprs, scope, marker) + _box(len(items)) + _items(items)
    return _guarded(lines, "lo, hi")


def interval_positions(model: Model, scope: Scope, marker: Marker) -> str:
    """The body of ``ipositions_of(Xlo, Xhi, Ulo, Uhi, P)``: the pose's x and y."""
    p = model.pose
    items: list[tuple[str, Doc, Doc | None]] = [
        (f"{w} {marker(p.span)}", print_interval(e, scope), None)
        for w, e in (("x", p.x), ("y", p.y))
    ]
    lines = _prologue(model, [p.x, p.y], scope, marker) + _box(2) + _items(items)
    return _guarded(lines, "lo, hi")


def set_valued(model: Model) -> str:
    """``BOUNDED`` (N_MODES, N_INPUTS): which inputs each mode's law bounds by an interval, and
    ``SET_VALUED`` (N_MODES,): whether it bounds some."""
    rows = [
        "[" + ", ".join("True" if i in m.bounds else "False" for i in model.input_names) + "]"
        for m in model.modes.values()
    ]
    lines = statement("BOUNDED = np.array(", Group("[", tuple(rows), "]"), "", ", dtype=bool)")
    lines.append(f"BOUNDED = BOUNDED.reshape({len(model.modes)}, {len(model.inputs)})")
    lines += [
        "BOUNDED.flags.writeable = False",
        "SET_VALUED = BOUNDED.any(axis=1)",
        "SET_VALUED.flags.writeable = False",
    ]
    return "\n".join(lines)
