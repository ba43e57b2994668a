"""Decoders: mode decoders of inputs with a finite or interval domain → ``input-domain`` findings.

The analyser already checks the constant values a decoder may take (the branches of its ``if``s)
and constant bounds of set-valued laws (:mod:`rulec.model.laws`). Here Z3 asks, for every decoder
with a branch that reads the state: is there a state in which the decoder's value differs from
every domain value (by more than the analyser's relative 1e-9)? For an input with an interval
domain ``LO .. HI``: is there a state in which a fixed law's value, or a bound of a set-valued
law, lies outside it? And for a set-valued law whose bounds read the state: is there a state in
which its lower bound exceeds its upper bound (an empty set of inputs)?
"""

from __future__ import annotations

import math

import z3

from rulec import expr as ex
from rulec.checker import report
from rulec.checker.context import CheckContext, Goal, Situation
from rulec.checker.encode import num
from rulec.diagnostics import Diagnostic, Span
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Input, Mode

TOLERANCE = 1e-9


def constant(e: ex.Expr) -> bool:
    return all(r.kind in ("param", "constant") for r in ex.refs(e))


def selected(e: ex.Expr, env: Env) -> ex.Expr:
    """The branch of a decoder that is in force in a situation."""
    while isinstance(e, ex.Cond):
        e = e.then if evaluate(e.test, env) else e.orelse
    return e


def in_domain(value: float, domain: list[float]) -> bool:
    return any(math.isclose(value, d, rel_tol=TOLERANCE, abs_tol=1e-12) for d in domain)


def check_decoders(ctx: CheckContext) -> list[Diagnostic]:
    """One valuation → an input-domain finding per decoder that can leave its domain."""
    out: list[Diagnostic] = []
    for inp in ctx.model.inputs:
        for mode in ctx.model.modes.values():
            if inp.domain is not None and inp.name not in mode.bounds:
                e = mode.decoder[inp.name]
                if not all(constant(leaf) for leaf in ex.leaves(e)):
                    out += check_decoder(ctx, mode, inp, e)
            if inp.range is not None:
                for e in mode.bounds.get(inp.name, (mode.decoder[inp.name],)):
                    if not all(constant(leaf) for leaf in ex.leaves(e)):
                        out += check_range(ctx, mode, inp, e)
    for mode in ctx.model.modes.values():
        for name, (lo, hi) in mode.bounds.items():
            if not (constant(lo) and constant(hi)):
                out += check_order(ctx, mode, name, lo, hi)
    return out


def _tol(ctx: CheckContext, e: ex.Expr) -> z3.ArithRef:
    value = float(evaluate(e, Env(ctx.valuation.values))) if constant(e) else 1.0
    return num(TOLERANCE * max(1.0, abs(value)))


def check_range(ctx: CheckContext, mode: Mode, inp: Input, e: ex.Expr) -> list[Diagnostic]:
    """A law (or a bound of one) that reads the state → a finding if some state takes it out of
    the input's interval domain."""
    assert inp.range is not None
    enc, model = ctx.base, ctx.model
    lo, hi = inp.range
    value = enc.term(e)
    term = z3.Or(value < enc.term(lo) - _tol(ctx, lo), value > enc.term(hi) + _tol(ctx, hi))

    def validate(sit: Situation) -> bool:
        env = sit.env(model)
        v, a, b = (float(evaluate(x, env)) for x in (e, lo, hi))
        return (v < a or v > b) and not (math.isclose(v, a) or math.isclose(v, b))

    approx = enc.approx(e) or enc.approx(lo) or enc.approx(hi)
    result = ctx.solve(Goal((term,), frozenset(), ("",), approx, validate))
    span = mode.assign_spans.get(inp.name, e.span)
    if result.status == "unknown":
        what = f"whether mode `{mode.name}` keeps input `{inp.name}` in its domain"
        return [report.unknown(span, what, result.reason)]
    if result.status != "sat" or result.situation is None:
        return []
    sit = result.situation
    env = sit.env(model)
    leaf = selected(e, env)
    verb = "bound" if inp.name in mode.bounds else "set"
    domain = " .. ".join(report.number(float(evaluate(x, env))) for x in (lo, hi))
    return [
        _finding(
            ctx,
            mode,
            inp.name,
            sit,
            [e],
            f"mode `{mode.name}` can {verb} input `{inp.name}` {'by' if verb == 'bound' else 'to'}"
            f" `{ex.unparse(leaf)}` = {report.number(float(evaluate(e, env)))}",
            f"outside its domain {domain}",
            leaf.span,
            "keep the value in the domain (e.g. with `min`, `max` or `clip`)",
        )
    ]


def check_order(
    ctx: CheckContext, mode: Mode, name: str, lo: ex.Expr, hi: ex.Expr
) -> list[Diagnostic]:
    """Bounds of a set-valued law that read the state → a finding if in some state the lower one
    exceeds the upper one."""
    enc, model = ctx.base, ctx.model
    term = enc.term(lo) - enc.term(hi) > num(TOLERANCE)

    def validate(sit: Situation) -> bool:
        env = sit.env(model)
        a, b = float(evaluate(lo, env)), float(evaluate(hi, env))
        return a > b and not math.isclose(a, b)

    approx = enc.approx(lo) or enc.approx(hi)
    result = ctx.solve(Goal((term,), frozenset(), ("",), approx, validate))
    span = mode.assign_spans.get(name, lo.span)
    if result.status == "unknown":
        what = f"whether the bounds of `{name}` in mode `{mode.name}` stay in order"
        return [report.unknown(span, what, result.reason)]
    if result.status != "sat" or result.situation is None:
        return []
    sit = result.situation
    env = sit.env(model)
    a, b = (report.number(float(evaluate(x, env))) for x in (lo, hi))
    return [
        _finding(
            ctx,
            mode,
            name,
            sit,
            [lo, hi],
            f"mode `{mode.name}` bounds input `{name}` by {a} .. {b}",
            "an empty interval: the lower bound exceeds the upper bound",
            span,
            "order the bounds for every state (e.g. with `min` and `max`)",
        )
    ]


def _finding(
    ctx: CheckContext,
    mode: Mode,
    name: str,
    sit: Situation,
    exprs: list[ex.Expr],
    what: str,
    why: str,
    span: Span,
    hint: str,
) -> Diagnostic:
    """An input-domain finding at a situation: what the law does, in which state, and why."""
    model = ctx.model
    states = report.refs_states(model, exprs)
    state = ", ".join(f"{s} = {report.number(sit.steps[''].state[s])}" for s in states)
    return Diagnostic(
        "input-domain",
        "error",
        f"{what}{f' (when {state})' if state else ''}, {why}{report.off_defaults(model, sit)}",
        span,
        hint,
        (),
        {"mode": mode.name, "input": name, "state": {s: sit.steps[""].state[s] for s in states}}
        | ({"params": dict(sit.symbolic)} if sit.symbolic else {}),
        tuple(
            report.table(
                ["state", "value"], [[s, report.number(sit.steps[""].state[s])] for s in states]
            )
            if states
            else ()
        ),
    )


def domain_goal(ctx: CheckContext, e: ex.Expr, inp: Input) -> Goal:
    """A state in which the decoder's value is none of the domain's."""
    assert inp.domain is not None
    enc, model = ctx.base, ctx.model
    value = enc.term(e)
    terms = []
    for d in inp.domain:
        tol = num(TOLERANCE * max(1.0, abs(float(evaluate(d, Env(ctx.valuation.values))))))
        terms.append(z3.Or(value - enc.term(d) > tol, enc.term(d) - value > tol))

    def validate(sit: Situation) -> bool:
        env = sit.env(model)
        domain = [float(evaluate(d, env)) for d in inp.domain or ()]
        return not in_domain(float(evaluate(e, env)), domain)

    approx = enc.approx(e) or any(enc.approx(d) for d in inp.domain)
    return Goal(tuple(terms), frozenset(), ("",), approx, validate)


def check_decoder(ctx: CheckContext, mode: Mode, inp: Input, e: ex.Expr) -> list[Diagnostic]:
    """One decoder → its input-domain finding, if some state takes it out of the domain."""
    result = ctx.solve(domain_goal(ctx, e, inp))
    span = mode.assign_spans.get(inp.name, e.span)
    if result.status == "unknown":
        what = f"whether mode `{mode.name}` keeps input `{inp.name}` in its domain"
        return [report.unknown(span, what, result.reason)]
    if result.status != "sat" or result.situation is None:
        return []
    return [outside(ctx, mode, inp, e, result.situation)]


def outside(ctx: CheckContext, mode: Mode, inp: Input, e: ex.Expr, sit: Situation) -> Diagnostic:
    """The finding: the branch, its value, the state, and the domain."""
    model = ctx.model
    env = sit.env(model)
    leaf = selected(e, env)
    value = float(evaluate(e, env))
    states = report.refs_states(model, [e])
    domain = ", ".join(report.number(float(evaluate(d, env))) for d in inp.domain or ())
    state = ", ".join(f"{s} = {report.number(sit.steps[''].state[s])}" for s in states)
    return Diagnostic(
        "input-domain",
        "error",
        f"mode `{mode.name}` can set input `{inp.name}` to `{ex.unparse(leaf)}` = "
        f"{report.number(value)}{f' (when {state})' if state else ''}, outside its domain "
        f"{{{domain}}}{report.off_defaults(model, sit)}",
        leaf.span,
        f"keep the value in the domain (e.g. with `if ... else`), or drop `in {{...}}` from "
        f"`input {inp.name}`",
        (),
        {
            "mode": mode.name,
            "input": inp.name,
            "value": value,
            "state": {s: sit.steps[""].state[s] for s in states},
        }
        | ({"params": dict(sit.symbolic)} if sit.symbolic else {}),
        tuple(
            report.table(
                ["state", "value"], [[s, report.number(sit.steps[""].state[s])] for s in states]
            )
            if states
            else ()
        ),
    )
