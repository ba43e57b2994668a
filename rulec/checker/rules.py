"""Rules: guards of one valuation → ``dead-rule``, ``conflict`` and ``redundant`` findings.

Every rule is checked once, every pair of rules that leave a common mode once (a ``*`` rule leaves
every mode but its target, so its pairs are checked once for all those modes):

- ``dead-rule`` (warning): the guard can never hold, region geometry included;
- ``conflict`` (error): two rules to different modes can be enabled together (LANGUAGE.md §4.3);
- ``redundant`` (warning): two rules to the same mode overlap; the message says whether one is
  subsumed by the other (then it can be deleted) or they only overlap (then they can be merged).
"""

from __future__ import annotations

from collections.abc import Iterator

import z3

from rulec import expr as ex
from rulec.checker import report
from rulec.checker.context import CheckContext, Outcome, claims_goal
from rulec.checker.encode import regions_of
from rulec.checker.replay import Mismatch, confirm, internal_error, replayer
from rulec.checker.witness import Cover
from rulec.diagnostics import Diagnostic, Related
from rulec.model.ir import Model, Rule


def rule_pairs(model: Model) -> Iterator[tuple[Rule, Rule, list[str]]]:
    """Pairs of rules that leave a common mode, with the modes both leave, one at a time (there
    may be millions): by the first mode they share, then in source order."""
    sources = [set(r.sources) for r in model.rules]
    for mode in model.modes:
        out = model.rules_from(mode)
        for k, first in enumerate(out):
            for second in out[k + 1 :]:
                if len(first.sources) == 1 or len(second.sources) == 1:
                    yield first, second, [mode]
                    continue
                both = sources[first.index] & sources[second.index]
                shared = [m for m in model.modes if m in both]
                if shared[0] == mode:  # the pair's first common mode: checked here, once
                    yield first, second, shared


def check_rules(ctx: CheckContext) -> list[Diagnostic]:
    """One valuation → dead-rule, conflict, redundant and solver-unknown findings."""
    out, dead = check_dead(ctx)
    for first, second, modes in rule_pairs(ctx.model):
        if ctx.options.out_of_time():  # one finding for every pair left, not one each
            out.append(report.undone(second.span, pair_question(first, second), None, budget(ctx)))
            break
        if first.index in dead or second.index in dead:
            continue
        out += check_pair(ctx, first, second, modes)
    return out


def budget(ctx: CheckContext) -> str:
    return ctx.options.budget_reason()


# --- dead rules ---------------------------------------------------------------------------------


def check_dead(ctx: CheckContext) -> tuple[list[Diagnostic], set[int]]:
    """Every rule whose guard can never hold → dead-rule findings, and their indices."""
    out: list[Diagnostic] = []
    dead: set[int] = set()
    rules = ctx.model.rules
    for rule in rules:
        if ctx.options.out_of_time():  # one finding for every rule left, not one each
            what = guard_question(rule)
            out.append(report.undone(rule.span, what, len(rules) - rule.index, budget(ctx)))
            break
        result = ctx.solve(claims_goal(ctx, [(rule.guard, True)]))
        if result.status == "unsat":
            dead.add(rule.index)
            out.append(dead_rule(ctx, rule))
        elif result.status == "unknown":
            out.append(report.unknown(rule.span, guard_question(rule), result.reason))
    return out, dead


def guard_question(rule: Rule) -> str:
    return f"whether the guard of rule {report.rule_name(rule)} can hold"


def pair_question(first: Rule, second: Rule) -> str:
    return (
        f"whether rules {report.rule_name(first)} (line {first.span.line}) and "
        f"{report.rule_name(second)} can be enabled together"
    )


def dead_rule(ctx: CheckContext, rule: Rule) -> Diagnostic:
    """The finding for a rule whose guard is unsatisfiable, naming the geometry it needed."""
    used = geometry_needed(ctx, rule.guard)
    why = f", given the region geometry: {'; '.join(used)}" if used else ""
    return Diagnostic(
        "dead-rule",
        "warning",
        f"rule {report.rule_name(rule)} can never fire: its guard `{ex.unparse(rule.guard)}` "
        f"never holds{why}",
        rule.guard_span,
        "a guard should hold in some situation; fix the guard, or delete the rule",
    )


def geometry_needed(ctx: CheckContext, guard: ex.Expr) -> list[str]:
    """The region facts that make a guard unsatisfiable (none if it is so without them)."""
    enc, regions = ctx.encoder(""), regions_of(ctx.model, [guard])
    solver = z3.Solver()
    solver.set("timeout", ctx.options.timeout_ms)
    solver.add(enc.term(guard), *(ctx.base.term(r.expr) for r in ctx.model.requires))
    solver.add(*(c for e in ctx.encoders.values() for c in e.side))
    if solver.check() != z3.sat:
        return []
    facts = [f for f in ctx.facts if f.always and {f.region, *f.by} <= regions]
    marks = [z3.Bool(f"fact:{k}") for k in range(len(facts))]
    for mark, fact in zip(marks, facts, strict=True):
        covered = z3.Or(*(enc.subevent(b) for b in fact.by))
        solver.add(z3.Implies(mark, z3.Implies(enc.subevent(fact.region), covered)))
    if solver.check(*marks) != z3.unsat:
        return ["(facts learnt about several regions at once)"]
    core = {m.get_id() for m in solver.unsat_core()}
    return [describe(f) for m, f in zip(marks, facts, strict=True) if m.get_id() in core]


def describe(fact: Cover) -> str:
    """A cover fact → words."""
    if not fact.by:
        return f"`{fact.region}` is empty"
    return f"`{fact.region}` lies inside " + " ∪ ".join(f"`{b}`" for b in fact.by)


# --- pairs --------------------------------------------------------------------------------------


def check_pair(ctx: CheckContext, first: Rule, second: Rule, modes: list[str]) -> list[Diagnostic]:
    """Two rules leaving common modes → a conflict or redundant finding, if they overlap."""
    result = ctx.solve(claims_goal(ctx, [(first.guard, True), (second.guard, True)]))
    if result.status == "unknown":
        return [report.unknown(second.span, pair_question(first, second), result.reason)]
    if result.status == "unsat" or result.situation is None:
        return []
    if first.target != second.target:
        return [conflict(ctx, first, second, modes, result)]
    return [redundant(ctx, first, second, modes)]


def conflict(
    ctx: CheckContext, first: Rule, second: Rule, modes: list[str], result: Outcome
) -> Diagnostic:
    """The conflict finding, with its counterexample (replayed) in JSON and as a table."""
    assert result.situation is not None
    model, sit = ctx.model, result.situation
    try:
        confirm(ctx, sit, [(first.guard, True), (second.guard, True)])
        for mode in modes:
            replayer(ctx).step(sit, "", mode)
    except Mismatch as e:
        what = f"rules {report.rule_name(first)} and {report.rule_name(second)} in conflict"
        return internal_error(second.span, what, str(e))
    states = report.refs_states(model, [first.guard, second.guard])
    where = f"mode `{modes[0]}`" if len(modes) == 1 else f"modes {report.names(modes)}"
    counterexample = {
        "mode": modes[0],
        "modes": modes,
        "rules": [first.span.line, second.span.line],
    } | report.situation_json(model, sit, states)
    details = [f"counterexample, in {where}:"]
    details += ["  " + line for line in report.situation_lines(model, sit, states)]
    return Diagnostic(
        "conflict",
        "error",
        f"rules {report.rule_name(first)} (line {first.span.line}) and "
        f"{report.rule_name(second)} (line {second.span.line}) can be enabled together in {where}, "
        f"but lead to different modes{report.off_defaults(model, sit)}; at most one rule out of a "
        "mode may be enabled",
        second.span,
        f"make the guards exclusive, e.g. add `and not ({ex.unparse(first.guard)})` to this rule "
        f"if the rule of line {first.span.line} should win (it is the one that fires now)",
        (Related(first.span, "enabled together with this rule"),),
        counterexample,
        tuple(details),
    )


def redundant(ctx: CheckContext, first: Rule, second: Rule, modes: list[str]) -> Diagnostic:
    """The redundant finding: subsumption where one guard implies the other, else overlap."""
    where = f"mode `{modes[0]}`" if len(modes) == 1 else f"modes {report.names(modes)}"
    g1, g2 = ex.unparse(first.guard), ex.unparse(second.guard)
    if implies(ctx, second.guard, first.guard):
        how = f"the rule of line {second.span.line} is subsumed: whenever its guard holds, so does "
        how += f"the guard of line {first.span.line}"
        hint = f"delete the rule of line {second.span.line}"
    elif implies(ctx, first.guard, second.guard):
        how = f"the rule of line {first.span.line} is subsumed: whenever its guard holds, so does "
        how += f"the guard of line {second.span.line}"
        hint = f"delete the rule of line {first.span.line}"
    else:
        how = "their guards overlap"
        hint = f"merge them into one rule with the guard `({g1}) or ({g2})`"
    return Diagnostic(
        "redundant",
        "warning",
        f"rules {report.rule_name(first)} (line {first.span.line}) and "
        f"{report.rule_name(second)} (line {second.span.line}) both lead to `{first.target}` in "
        f"{where} and can be enabled together: {how}",
        second.span,
        hint,
        (Related(first.span, "overlaps with this rule"),),
    )


def implies(ctx: CheckContext, a: ex.Expr, b: ex.Expr) -> bool:
    """Proved: whenever ``a`` holds, ``b`` holds."""
    return ctx.solve(claims_goal(ctx, [(a, True), (b, False)])).status == "unsat"
