"""Decoders: mode decoders of inputs with a finite domain → ``input-domain`` findings.

The analyser already checks the constant values a decoder may take (the branches of its ``if``s).
Here Z3 asks, for every decoder with a branch that reads the state: is there a state in which the
decoder's value differs from every domain value (by more than the analyser's relative 1e-9)?
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import z3

from rulec import expr as ex
from rulec.checker import report
from rulec.checker.context import CheckContext, Goal, Situation
from rulec.checker.encode import num
from rulec.diagnostics import Diagnostic
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Input, Mode

TOLERANCE = 1e-9


def leaves(e: ex.Expr) -> Iterator[ex.Expr]:
    """The values a decoder may take: the branches of its conditionals."""
    if isinstance(e, ex.Cond):
        yield from leaves(e.then)
        yield from leaves(e.orelse)
    else:
        yield e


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
        if inp.domain is None:
            continue
        for mode in ctx.model.modes.values():
            e = mode.decoder[inp.name]
            if not all(constant(leaf) for leaf in leaves(e)):
                out += check_decoder(ctx, mode, inp, e)
    return out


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
