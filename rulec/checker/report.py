"""Report: what Z3 found → readable details (small aligned tables) and JSON counterexamples.

Also the two findings every family may produce (``solver-unknown``), and ``merge``: the findings of
every valuation → one list, a finding that holds only for some agent types saying for which.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import replace
from typing import Any

from rulec import expr as ex
from rulec.checker.context import Situation
from rulec.checker.encode import Valuation
from rulec.diagnostics import Diagnostic, Related, Span
from rulec.model.evaluate import evaluate
from rulec.model.ir import Model, Quantity, Rule


def table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """Rows of cells → lines of left-aligned columns, two spaces apart."""
    body = [list(header), *(list(r) for r in rows)]
    widths = [max(len(r[i]) for r in body if i < len(r)) for i in range(len(header))]
    return ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)).rstrip() for r in body]


def number(x: float) -> str:
    """A value as a person writes it: 150, 0.5, -3.14159, 1.5e-07."""
    if math.isfinite(x) and x == round(x) and abs(x) < 1e15:
        return str(int(x))
    return f"{x:.6g}"


def boolean(b: bool) -> str:
    return "true" if b else "false"


def rule_name(rule: Rule) -> str:
    """`A -> B` (or `* -> B`) as written."""
    source = "*" if rule.wildcard else rule.sources[0]
    return f"`{source} -> {rule.target}`"


def names(items: Iterable[str], limit: int = 6) -> str:
    """`a`, `b` and `c` (at most ``limit`` names, then "and N more")."""
    xs = [f"`{x}`" for x in items]
    if len(xs) > limit:
        xs = [*xs[:limit], f"{len(xs) - limit} more"]
    return ", ".join(xs[:-1]) + " and " + xs[-1] if len(xs) > 1 else "".join(xs)


def related(rule: Rule, label: str) -> Related:
    return Related(rule.span, label)


# --- situations ---------------------------------------------------------------------------------


def events_at(model: Model, sit: Situation, tag: str = "") -> dict[str, bool]:
    """Every event's value in one step of a situation (the reference interpreter)."""
    env = sit.env(model, tag)
    return {n: bool(evaluate(model.events[n].expr, env)) for n in model.event_order}


def situation_json(
    model: Model, sit: Situation, states: Iterable[str], tag: str = ""
) -> dict[str, Any]:
    """One step of a situation → its JSON form (sub-events, state, witness points, parameters)."""
    step = sit.steps[tag]
    out: dict[str, Any] = {
        "subevents": dict(step.subevents),
        "state": {s: step.state[s] for s in states},
        "events": events_at(model, sit, tag),
        "witnesses": {r: _point_json(model, p) for r, p in step.witnesses.items()},
    }
    if sit.symbolic:
        out["params"] = dict(sit.symbolic)
    return out


def situation_lines(
    model: Model, sit: Situation, states: Sequence[str], tag: str = ""
) -> list[str]:
    """One step of a situation → detail lines: occupied regions with witness points, state,
    events, and the parameter values Z3 chose."""
    step = sit.steps[tag]
    out = _witness_lines(model, step.subevents, step.witnesses)
    if states:
        out += table(["state", "value"], [[s, number(step.state[s])] for s in states])
    shown = [f"{n} = {boolean(v)}" for n, v in events_at(model, sit, tag).items()]
    if shown:
        out.append("events: " + ", ".join(shown))
    out += parameter_lines(model, sit)
    return out


def off_defaults(model: Model, sit: Situation) -> str:
    """A message suffix when Z3 needed parameter values other than the defaults ("" otherwise)."""
    defaults = model.values()
    if all(defaults.get(n) == v for n, v in sit.symbolic.items()):
        return ""
    return ", for parameter values the `require` constraints allow (not the defaults)"


def parameter_lines(model: Model, sit: Situation) -> list[str]:
    """The parameter values Z3 chose, when they are not the defaults."""
    defaults = model.values()
    if all(defaults.get(n) == v for n, v in sit.symbolic.items()):
        return []
    chosen = ", ".join(f"{n} = {number(v)}" for n, v in sit.symbolic.items())
    usual = ", ".join(f"{n} = {number(defaults[n])}" for n in sit.symbolic)
    return [f"with {chosen}: the `require` constraints allow these values (defaults: {usual})"]


def _filtered(model: Model) -> list[tuple[int, str]]:
    """The columns of witness points worth showing past (ahead, left): those regions filter."""
    columns: tuple[tuple[int, Quantity], ...] = ((2, "course"), (3, "height"))
    return [(j, q) for j, q in columns if model.filters(q)]


def _point_json(model: Model, p: Any) -> dict[str, float]:
    return {"ahead": p[0], "left": p[1]} | {q: p[j] for j, q in _filtered(model)}


def _witness_lines(model: Model, subevents: dict[str, bool] | Any, witnesses: Any) -> list[str]:
    if not witnesses:
        return ["every region is empty"]
    extra = _filtered(model)
    rows = [
        [r, number(p[0]), number(p[1]), *(number(p[j]) for j, _ in extra)]
        for r, p in witnesses.items()
    ]
    out = table(["occupied", "ahead", "left", *(q for _, q in extra)], rows)
    more = [r for r, v in subevents.items() if v and r not in witnesses]
    if more:
        out.append("the points above also lie in " + names(more, 8))
    out.append("every other region is empty")
    return out


# --- findings -----------------------------------------------------------------------------------


BUDGET_HINT = "raise the time limit (`rulec check --timeout SECONDS`)"


def out_of_time(reason: str) -> bool:
    """The reason is that the check's time limit ran out (``CheckOptions.budget_reason``)."""
    return reason.startswith("the time limit of ")


def unknown(span: Span | None, what: str, reason: str) -> Diagnostic:
    """A solver-unknown finding: what could not be decided, and why."""
    return Diagnostic(
        "solver-unknown",
        "warning",
        f"Z3 could not decide {what} ({reason}); nothing is claimed about it",
        span,
        BUDGET_HINT
        if out_of_time(reason)
        else "simplify the expressions involved (sin, cos, tan, atan2, wrap, sqrt and division by "
        "a variable are over-approximated), or check the claim by a `test`",
    )


def undone(span: Span | None, what: str, left: int | None, reason: str) -> Diagnostic:
    """One solver-unknown finding for the checks of one kind the time limit left undone: ``what``
    is the first of them, ``left`` how many there are (None: counting them would cost as much)."""
    if left is None:
        what += " and the checks of its kind after it"
    elif left > 1:
        what += f" and {left - 1} more checks of its kind"
    return unknown(span, what, reason)


def merge(
    found: Sequence[tuple[Valuation, Sequence[Diagnostic]]], agents: Sequence[str]
) -> list[Diagnostic]:
    """Findings of every valuation → one list, one finding per check and place.

    A finding is the same across valuations when its code, span and related spans are (the n-th such
    of each valuation, if one valuation has several): its counterexample and the numbers in its text
    may differ. It is printed once, with the first valuation's details, naming the agent types it
    holds for unless it holds for all, and the types whose details differ.
    """
    groups: dict[tuple[Any, ...], list[tuple[Diagnostic, list[str]]]] = {}
    for valuation, diagnostics in found:
        count: dict[tuple[Any, ...], int] = {}
        for d in diagnostics:
            place = (d.code, d.span, tuple(r.span for r in d.related))
            count[place] = count.get(place, -1) + 1
            variants = groups.setdefault((*place, count[place]), [])
            same = next((who for kept, who in variants if kept.message == d.message), None)
            if same is None:
                variants.append((d, list(valuation.agents)))
            else:
                same += [a for a in valuation.agents if a not in same]
    out = []
    for variants in groups.values():
        d = variants[0][0]
        who = [a for _, names_ in variants for a in names_]
        if len(who) < len(agents):
            word = "agent type" if len(who) == 1 else "agent types"
            d = replace(d, message=f"{d.message} (for {word} {names(who)})")
        others = [a for _, names_ in variants[1:] for a in names_]
        if others:
            word = "agent type" if len(others) == 1 else "agent types"
            line = f"shown for {names(variants[0][1])}; {word} {names(others)}: the same, with"
            d = replace(d, details=(*d.details, f"{line} other values"))
        out.append(d)
    return out


def refs_states(model: Model, exprs: Iterable[ex.Expr]) -> list[str]:
    """The states that expressions read, through lets and events, in declaration order."""
    seen: set[tuple[str, str]] = set()
    found: set[str] = set()
    todo = list(exprs)
    while todo:
        for r in ex.refs(todo.pop()):
            if r.kind == "state":
                found.add(r.name)
            elif r.kind in ("let", "event") and (r.kind, r.name) not in seen:
                seen.add((r.kind, r.name))
                todo.append(
                    model.lets[r.name].expr if r.kind == "let" else model.events[r.name].expr
                )
    return [s for s in model.state_names if s in found]
