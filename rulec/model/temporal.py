"""Bounded temporal operators of properties, written out with ``or``, ``and`` and ``next``.

``within N periods Q`` is ``Q or next(Q or next(… Q))`` with N ``next``; ``P until Q within N
periods`` is ``Q or (P and next(Q or (P and next(… Q))))``. The expansion is a
:class:`~rulec.expr.Bounded` node, so the checker reads plain ``or``/``and``/``next`` while printing
gives back what was written. Bounds, the look-ahead of a whole property and the size of its
expansion are capped, so that a property cannot make the checker unroll without end.
"""

from __future__ import annotations

from rulec import expr as ex
from rulec.diagnostics import Span

MAX_BOUND = 50  # periods one operator may look ahead
MAX_LOOKAHEAD = 50  # periods a whole property may look ahead (bounds and `next` added up)
MAX_EXPANDED = 20_000  # nodes of a property with its operators written out


def bound_problem(bound: ex.Expr, word: str, param: bool) -> tuple[str, str | None] | None:
    """Why ``bound`` cannot be the bound of ``word`` (message, hint), or None if it can."""
    text = ex.unparse(bound)
    if isinstance(bound, ex.Name):
        hint = (
            "agent types may give a parameter different values, but a property has one bound"
            if param
            else None
        )
        what = "the parameter" if param else "the name"
        return (
            f"the bound of `{word}` must be a whole number such as `3`, not {what} `{text}`",
            hint,
        )
    assert isinstance(bound, ex.Num)
    if not bound.value.is_integer():
        return f"the bound of `{word}` must be a whole number of periods, not `{text}`", None
    if bound.value > MAX_BOUND:
        return (
            f"`within {text} periods` looks {text} periods ahead; at most {MAX_BOUND} are allowed",
            "the checker unrolls the automaton that many periods at every step",
        )
    return None


def within(span: Span, n: int, q: ex.Expr, written: ex.Expr) -> ex.Bounded:
    """``within n periods q`` written out: q at one of the steps k … k + n."""
    e = q
    for _ in range(n - 1):
        e = ex.Or(span, q, ex.Next(span, e))
    rest: ex.Expr = ex.Next(span, e) if n > 0 else ex.Bool(span, False)
    return ex.Bounded(span, q, rest, written)


def until(span: Span, n: int, p: ex.Expr, q: ex.Expr, written: ex.Expr) -> ex.Bounded:
    """``p until q within n periods`` written out: q at some step k + j, j ≤ n, p before it."""
    e = q
    for _ in range(n - 1):
        e = ex.Or(span, q, ex.And(span, p, ex.Next(span, e)))
    rest: ex.Expr = ex.And(span, p, ex.Next(span, e)) if n > 0 else ex.Bool(span, False)
    return ex.Bounded(span, q, rest, written)


def lookahead(e: ex.Expr) -> int:
    """How many periods past step k an expression reads: the nesting depth of ``next``."""
    memo: dict[int, int] = {}

    def go(x: ex.Expr) -> int:
        if id(x) not in memo:
            below = max((go(c) for c in x.children()), default=0)
            memo[id(x)] = below + 1 if isinstance(x, ex.Next) else below
        return memo[id(x)]

    return go(e)


def expanded_size(e: ex.Expr) -> int:
    """The number of nodes of an expression as a tree (shared operands counted each time)."""
    memo: dict[int, int] = {}

    def go(x: ex.Expr) -> int:
        if id(x) not in memo:
            memo[id(x)] = 1 + sum(go(c) for c in x.children())
        return memo[id(x)]

    return go(e)
