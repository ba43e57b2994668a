"""Which own-state conditions an observer can decide from a noisy position, and how.

The predictor's own-state conditions (``core.CONDITIONS``, built by :func:`rulec.codegen.logic
.build_logic`) are comparisons of the target's state. Its position is measured with noise, its other
states are broadcast exactly. A condition that does not read the position is known. One that reads
it *affinely* (``(y - y0) * cos(psi0) - (x - x0) * sin(psi0) <= 0``) takes its extreme values over
the box of possible positions at the box's corners, so evaluating it at the four corners decides it
exactly. Any other condition on the position is unknown whenever there is noise: the corners
would not bound it.
"""

from __future__ import annotations

from enum import Enum

from rulec import expr as ex
from rulec.codegen.logic import build_logic
from rulec.model import Model


class Reading(Enum):
    """How a condition reads the position states."""

    NONE = "none"
    AFFINE = "affine"
    OTHER = "other"


def condition_readings(model: Model, position: tuple[str, str]) -> tuple[Reading, ...]:
    """The Model and the names of the position states → one Reading per condition, in order."""
    out = []
    for cond in build_logic(model).conditions:
        inlined = _inline(model, cond)
        if not any(r.kind == "state" and r.name in position for r in ex.refs(inlined)):
            out.append(Reading.NONE)
        elif all(_degree(side, position) <= 1 for side in inlined.children()):
            out.append(Reading.AFFINE)
        else:
            out.append(Reading.OTHER)
    return tuple(out)


def corner_decidable(model: Model) -> tuple[bool, ...] | None:
    """Per condition, whether the corner test decides it exactly (None: the pose's x and y are
    not plain states, so no condition on the position can be decided)."""
    px, py = model.pose.x, model.pose.y
    if not (isinstance(px, ex.Ref) and isinstance(py, ex.Ref) and px.kind == py.kind == "state"):
        return None
    return tuple(r is not Reading.OTHER for r in condition_readings(model, (px.name, py.name)))


def _inline(model: Model, e: ex.Expr) -> ex.Expr:
    """``e`` with every `let` written out (iteratively, lets are acyclic)."""
    while any(r.kind == "let" for r in ex.refs(e)):
        e = _substitute(model, e)
    return e


def _substitute(model: Model, e: ex.Expr) -> ex.Expr:
    if isinstance(e, ex.Ref) and e.kind == "let":
        return model.lets[e.name].expr
    match e:
        case ex.Call(fn=fn, args=args):
            return ex.Call(e.span, fn, tuple(_substitute(model, a) for a in args))
        case ex.Neg(arg=a):
            return ex.Neg(e.span, _substitute(model, a))
        case ex.Arith(op=op, left=lhs, right=rhs):
            return ex.Arith(e.span, op, _substitute(model, lhs), _substitute(model, rhs))
        case ex.Compare(ops=ops, operands=xs):
            return ex.Compare(e.span, ops, tuple(_substitute(model, x) for x in xs))
        case ex.Cond(then=t, test=c, orelse=o):
            return ex.Cond(
                e.span, _substitute(model, t), _substitute(model, c), _substitute(model, o)
            )
    return e


NONLINEAR = 2  # "degree" of anything that is not a polynomial of degree ≤ 1 in the position


def _degree(e: ex.Expr, position: tuple[str, str]) -> int:
    """0: does not read the position; 1: affine in it; 2: anything else."""
    match e:
        case ex.Ref(kind="state", name=n):
            return 1 if n in position else 0
        case ex.Num() | ex.Bool() | ex.Ref():
            return 0
        case ex.Neg(arg=a):
            return _degree(a, position)
        case ex.Arith(op="+" | "-", left=lhs, right=rhs):
            return max(_degree(lhs, position), _degree(rhs, position))
        case ex.Arith(op="*", left=lhs, right=rhs):
            return min(NONLINEAR, _degree(lhs, position) + _degree(rhs, position))
        case ex.Arith(op="/", left=lhs, right=rhs):
            return _degree(lhs, position) if _degree(rhs, position) == 0 else NONLINEAR
    reads = any(_degree(c, position) for c in e.children())
    return NONLINEAR if reads else 0
