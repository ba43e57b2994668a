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
    degree = Degree(model, position)
    out = []
    for cond in build_logic(model).conditions:
        if degree(cond) == 0:
            out.append(Reading.NONE)
        elif all(degree(side) <= 1 for side in cond.children()):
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


NONLINEAR = 2  # "degree" of anything that is not a polynomial of degree ≤ 1 in the position


class Degree:
    """How an expression reads the position: 0, not at all; 1, affinely; 2, any other way. A `let`
    is read through its definition, each let once (lets are acyclic)."""

    def __init__(self, model: Model, position: tuple[str, str]) -> None:
        self.model, self.position = model, position
        self._lets: dict[str, int] = {}

    def __call__(self, e: ex.Expr) -> int:
        match e:
            case ex.Ref(kind="state", name=n):
                return 1 if n in self.position else 0
            case ex.Ref(kind="let", name=n):
                if n not in self._lets:
                    self._lets[n] = self(self.model.lets[n].expr)
                return self._lets[n]
            case ex.Num() | ex.Bool() | ex.Ref():
                return 0
            case ex.Neg(arg=a):
                return self(a)
            case ex.Arith(op="+" | "-", left=lhs, right=rhs):
                return max(self(lhs), self(rhs))
            case ex.Arith(op="*", left=lhs, right=rhs):
                return min(NONLINEAR, self(lhs) + self(rhs))
            case ex.Arith(op="/", left=lhs, right=rhs):
                return self(lhs) if self(rhs) == 0 else NONLINEAR
        return NONLINEAR if any(self(c) for c in e.children()) else 0
