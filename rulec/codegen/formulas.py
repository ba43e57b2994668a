"""Print :mod:`~rulec.codegen.logic` formulas: two-valued (numpy bools) or three-valued (Kleene)."""

from __future__ import annotations

from collections.abc import Callable

from rulec.codegen.layout import Doc, Group
from rulec.codegen.logic import AndF, Const, EvRef, Formula, Lit, NotF, OrF
from rulec.codegen.names import local

LitPrinter = Callable[[Lit], str]


def _join(op: str, docs: list[Doc]) -> Doc:
    items = tuple(Group("(", (d,), ")", sep="", trailing=False) if _is_join(d) else d for d in docs)
    return Group("(", items, ")", sep=f" {op} ", flat_open="", flat_close="", trailing=False)


def _is_join(d: Doc) -> bool:
    return isinstance(d, Group) and d.sep in (" & ", " | ")


def two_valued(f: Formula, lit: LitPrinter) -> Doc:
    """A formula → numpy boolean code; events print as their ``ev_`` local variables."""
    if isinstance(f, Lit):
        return lit(f)
    if isinstance(f, EvRef):
        return local("event", f.name)
    if isinstance(f, Const):
        return "True" if f.value else "False"
    if isinstance(f, NotF):
        return Group("np.logical_not(", (two_valued(f.arg, lit),), ")", trailing=False)
    op = "&" if isinstance(f, AndF) else "|"
    return _join(op, [two_valued(a, lit) for a in f.args])


def three_valued(f: Formula, lit: LitPrinter) -> Doc:
    """A formula → Kleene code over (may-be-true, may-be-false) pairs; events as ``e_`` locals."""
    if isinstance(f, Lit):
        return lit(f)
    if isinstance(f, EvRef):
        return local("unit", f.name)
    if isinstance(f, Const):
        return "_k.TRUE" if f.value else "_k.FALSE"
    if isinstance(f, NotF):
        return Group("_k.not_(", (three_valued(f.arg, lit),), ")", trailing=False)
    fn = "_k.and_(" if isinstance(f, AndF) else "_k.or_("
    assert isinstance(f, AndF | OrF)
    return Group(fn, tuple(three_valued(a, lit) for a in f.args), ")")
