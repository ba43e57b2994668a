"""Expression trees, shared by the AST and the Model.

The parser produces these nodes with :class:`Name` leaves; name resolution (``rulec.model``)
replaces every ``Name`` by a :class:`Ref` that says what the name denotes, and lowers comparison
chains to ``and`` of binary comparisons. All nodes are frozen and carry their source span.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal

from rulec.diagnostics import Span

RefKind = Literal["param", "state", "input", "let", "region", "event", "mode", "constant"]
FUNCTIONS: dict[str, int | tuple[int, int]] = {
    "sin": 1,
    "cos": 1,
    "tan": 1,
    "atan2": 2,
    "sqrt": 1,
    "abs": 1,
    "min": (2, 8),
    "max": (2, 8),
    "clip": 3,
    "hypot": 2,
    "floor": 1,
    "round": 1,
    "wrap": 1,
}
CONSTANTS: dict[str, float] = {"pi": 3.141592653589793}


@dataclass(frozen=True, slots=True)
class Expr:
    span: Span = field(compare=False, repr=False)
    # the structural hash, computed once: a tree is hashed as a dict key at every node it has
    _hash: int | None = field(default=None, init=False, compare=False, repr=False)

    def children(self) -> tuple[Expr, ...]:
        return ()

    def walk(self) -> Iterator[Expr]:
        """Every node of the tree, this one first."""
        yield self
        for child in self.children():
            yield from child.walk()


@dataclass(frozen=True, slots=True)
class Num(Expr):
    """A number: ``value`` in the internal units (metres, seconds, radians), ``text`` as written
    (`5 NM`), ``unit`` the name of its unit in :data:`rulec.units.UNITS`, "" for a bare number."""

    value: float
    text: str = field(default="", compare=False)
    unit: str = field(default="", compare=False)


@dataclass(frozen=True, slots=True)
class Bool(Expr):
    value: bool


@dataclass(frozen=True, slots=True)
class Name(Expr):
    """An unresolved identifier (AST only)."""

    id: str


@dataclass(frozen=True, slots=True)
class Ref(Expr):
    """A resolved identifier (Model only)."""

    kind: RefKind
    name: str


@dataclass(frozen=True, slots=True)
class Call(Expr):
    fn: str
    args: tuple[Expr, ...]

    def children(self) -> tuple[Expr, ...]:
        return self.args


@dataclass(frozen=True, slots=True)
class Neg(Expr):
    arg: Expr

    def children(self) -> tuple[Expr, ...]:
        return (self.arg,)


ArithOp = Literal["+", "-", "*", "/", "^"]
CompareOp = Literal["<", "<=", ">", ">=", "==", "!="]


@dataclass(frozen=True, slots=True)
class Arith(Expr):
    op: ArithOp
    left: Expr
    right: Expr

    def children(self) -> tuple[Expr, ...]:
        return (self.left, self.right)


@dataclass(frozen=True, slots=True)
class Compare(Expr):
    """``a < b <= c``: ``ops[i]`` sits between ``operands[i]`` and ``operands[i+1]``."""

    ops: tuple[CompareOp, ...]
    operands: tuple[Expr, ...]

    def children(self) -> tuple[Expr, ...]:
        return self.operands


@dataclass(frozen=True, slots=True)
class Not(Expr):
    arg: Expr

    def children(self) -> tuple[Expr, ...]:
        return (self.arg,)


@dataclass(frozen=True, slots=True)
class And(Expr):
    left: Expr
    right: Expr

    def children(self) -> tuple[Expr, ...]:
        return (self.left, self.right)


@dataclass(frozen=True, slots=True)
class Or(Expr):
    left: Expr
    right: Expr

    def children(self) -> tuple[Expr, ...]:
        return (self.left, self.right)


@dataclass(frozen=True, slots=True)
class Implies(Expr):
    left: Expr
    right: Expr

    def children(self) -> tuple[Expr, ...]:
        return (self.left, self.right)


@dataclass(frozen=True, slots=True)
class Cond(Expr):
    """``then if test else orelse``."""

    then: Expr
    test: Expr
    orelse: Expr

    def children(self) -> tuple[Expr, ...]:
        return (self.then, self.test, self.orelse)


@dataclass(frozen=True, slots=True)
class InMode(Expr):
    """``in MODE`` in a property: the mode chosen at this step is MODE."""

    mode: str
    mode_span: Span = field(compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Next(Expr):
    """``next(e)`` in a property: ``e`` one step later."""

    arg: Expr

    def children(self) -> tuple[Expr, ...]:
        return (self.arg,)


@dataclass(frozen=True, slots=True)
class Within(Expr):
    """``[eventually] within N periods e`` in a property (AST): ``e`` at one of steps k … k + N.

    ``bound`` is the number as written (a :class:`Num`, or a :class:`Name` that the analyser
    refuses); the analyser lowers the operator to a :class:`Bounded` expansion.
    """

    bound: Expr
    arg: Expr
    eventually: bool = False

    def children(self) -> tuple[Expr, ...]:
        return (self.arg,)


@dataclass(frozen=True, slots=True)
class Until(Expr):
    """``hold until goal within N periods`` in a property (AST): ``goal`` at some step k + j with
    j ≤ N, and ``hold`` at every step k … k + j - 1."""

    hold: Expr
    goal: Expr
    bound: Expr

    def children(self) -> tuple[Expr, ...]:
        return (self.hold, self.goal)


@dataclass(frozen=True, slots=True)
class Bounded(Or):
    """A bounded operator written out with ``or``, ``and`` and ``next`` (Model only).

    It *is* the :class:`Or` at the top of its expansion, so every stage that reads expressions sees
    only ``or``, ``and`` and ``next``; ``written`` is the :class:`Within` or :class:`Until` as the
    user wrote it (its operands resolved), which is what :func:`unparse` prints.
    """

    written: Expr = field(compare=False)


def _cache_hash(cls: type[Expr]) -> None:
    """Make the structural ``__hash__`` that dataclass wrote for ``cls`` compute once per node."""
    structural = cls.__dict__.get("__hash__")
    if structural is None:
        return

    def __hash__(self: Expr) -> int:
        if self._hash is None:
            object.__setattr__(self, "_hash", structural(self))
        return self._hash  # type: ignore[return-value]

    cls.__hash__ = __hash__  # type: ignore[method-assign,assignment]
    setstate = cls.__dict__.get("__setstate__")
    if setstate is not None:  # a node unpickled in another process hashes its strings anew

        def __setstate__(self: Expr, state: object) -> None:
            setstate(self, state)
            object.__setattr__(self, "_hash", None)

        cls.__setstate__ = __setstate__  # type: ignore[attr-defined]


def _node_classes(cls: type[Expr]) -> list[type[Expr]]:
    return [cls, *(c for sub in cls.__subclasses__() for c in _node_classes(sub))]


for _cls in _node_classes(Expr):
    _cache_hash(_cls)


def refs(expr: Expr, kind: RefKind | None = None) -> list[Ref]:
    """The references in a resolved expression, in source order, optionally of one kind."""
    return [n for n in expr.walk() if isinstance(n, Ref) and (kind is None or n.kind == kind)]


def leaves(expr: Expr) -> Iterator[Expr]:
    """The values an expression may take: the branches of its conditionals, in source order."""
    if isinstance(expr, Cond):
        yield from leaves(expr.then)
        yield from leaves(expr.orelse)
    else:
        yield expr


PRECEDENCE = {
    Cond: 1,
    Implies: 2,
    Or: 3,
    And: 4,
    Not: 5,
    Compare: 6,
    "+": 7,
    "-": 7,
    "*": 8,
    "/": 8,
    Neg: 9,
    "^": 10,
}


def _prec(e: Expr) -> int:
    if isinstance(e, Num) and e.unit:
        return 10  # `(2 m) ^ 2`: the power of a quantity, not of its unit
    if isinstance(e, Bounded):
        return _prec(e.written)
    if isinstance(e, Within | Until):
        return 2
    if isinstance(e, Arith):
        return PRECEDENCE[e.op]
    return PRECEDENCE.get(type(e), 11)


def unparse(e: Expr) -> str:
    """Source text of an expression in the rule language, parenthesised only where needed."""

    def sub(child: Expr, min_prec: int) -> str:
        text = unparse(child)
        return f"({text})" if _prec(child) < min_prec else text

    match e:
        case Num(value=v, text=t):
            return t or repr(v)
        case Bool(value=v):
            return "true" if v else "false"
        case Name(id=i) | Ref(name=i):
            return i
        case Call(fn=fn, args=args):
            return f"{fn}({', '.join(unparse(a) for a in args)})"
        case Neg(arg=a):
            return "-" + sub(a, 9)
        case Arith(op="^", left=lhs, right=rhs):
            return f"{sub(lhs, 11)} ^ {sub(rhs, 9)}"
        case Arith(op=op, left=lhs, right=rhs):
            p = PRECEDENCE[op]
            return f"{sub(lhs, p)} {op} {sub(rhs, p + 1)}"
        case Compare(ops=ops, operands=xs):
            parts = [sub(xs[0], 7)]
            for cmp, x in zip(ops, xs[1:], strict=True):
                parts += [cmp, sub(x, 7)]
            return " ".join(parts)
        case Not(arg=a):
            return "not " + sub(a, 5)
        case And(left=lhs, right=rhs):
            return f"{sub(lhs, 4)} and {sub(rhs, 5)}"
        case Bounded(written=w):
            return unparse(w)
        case Within(bound=b, arg=a, eventually=ev):
            head = "eventually within" if ev else "within"
            return f"{head} {unparse(b)} {_periods(b)} {sub(a, 2)}"
        case Until(hold=h, goal=g, bound=b):
            return f"{sub(h, 3)} until {sub(g, 3)} within {unparse(b)} {_periods(b)}"
        case Or(left=lhs, right=rhs):
            return f"{sub(lhs, 3)} or {sub(rhs, 4)}"
        case Implies(left=lhs, right=rhs):
            return f"{sub(lhs, 3)} implies {sub(rhs, 2)}"
        case Cond(then=t, test=c, orelse=o):
            return f"{sub(t, 2)} if {sub(c, 2)} else {sub(o, 1)}"
        case InMode(mode=m):
            return f"in {m}"
        case Next(arg=a):
            return f"next({unparse(a)})"
    raise TypeError(f"cannot print {type(e).__name__}")


def _periods(bound: Expr) -> str:
    return "period" if isinstance(bound, Num) and bound.value == 1 else "periods"
