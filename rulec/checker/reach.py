"""Reach: the mode automaton under δ → ``unreachable-mode`` and ``chattering`` findings.

On the discrete abstraction (sub-events and own state free at every step) there is an edge m → t
when some rule out of m to t can be δ's choice: its guard holds and no earlier rule out of m is
enabled. A mode no path of such edges reaches from the initial mode is unreachable. Edges Z3 cannot
decide are kept, so "unreachable" is always a proof.

Chattering: one situation c under which δ(·, c) has a cycle m1 → m2 → … → m1 of length ≥ 2 among
the reachable modes, so the agent would switch mode every period while c lasts. It is one query,
linear in the rules: a situation and a set S of modes that δ maps into itself with no mode of S
fixed; such a set holds a cycle of length ≥ 2 (and every such cycle is one).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable

import z3

from rulec.checker import report
from rulec.checker.context import (
    CheckContext,
    Goal,
    Outcome,
    Situation,
    Status,
    claims_goal,
    delta,
    first_rule,
)
from rulec.checker.encode import Encoder, Term, regions_of
from rulec.checker.replay import Mismatch, confirm, internal_error, replayer
from rulec.diagnostics import Diagnostic, Related
from rulec.model.ir import Model, Rule

Edges = dict[str, list[tuple[Rule, Status]]]


def transitions(ctx: CheckContext) -> tuple[Edges, list[Diagnostic]]:
    """Every mode → the rules out of it with whether each can be δ's choice there."""
    edges: Edges = {}
    unknown: list[Diagnostic] = []
    undone = 0  # the queries the time limit left: each edge kept, one finding for them all
    first: tuple[Rule, str] | None = None
    for mode in ctx.model.modes:
        earlier: list[Rule] = []
        edges[mode] = []
        for rule in ctx.model.rules_from(mode):
            if undone or ctx.options.out_of_time():
                edges[mode].append((rule, "unknown"))
                first, undone = first or (rule, mode), undone + 1
                continue
            claims = [(rule.guard, True), *((r.guard, False) for r in earlier)]
            result = ctx.solve(claims_goal(ctx, claims))
            edges[mode].append((rule, result.status))
            earlier.append(rule)
            if result.status == "unknown":
                what = f"whether rule {report.rule_name(rule)} can fire in mode `{mode}`"
                unknown.append(report.unknown(rule.span, what, result.reason))
    if first is not None:
        rule, mode = first
        what = f"whether rule {report.rule_name(rule)} can fire in mode `{mode}`"
        unknown.append(report.undone(rule.span, what, undone, ctx.options.budget_reason()))
    return edges, unknown


def reachable(model: Model, edges: Edges) -> set[str]:
    """Modes reached from the initial mode along edges that are not proved impossible."""
    seen = {model.initial_mode}
    todo = deque(seen)
    while todo:
        mode = todo.popleft()
        for rule, status in edges[mode]:
            if status != "unsat" and rule.target not in seen:
                seen.add(rule.target)
                todo.append(rule.target)
    return seen


def check_reach(ctx: CheckContext) -> tuple[list[Diagnostic], set[str]]:
    """One valuation → unreachable-mode findings (and solver-unknown), and the reachable modes."""
    edges, out = transitions(ctx)
    seen = reachable(ctx.model, edges)
    out += [unreachable(ctx.model, m) for m in ctx.model.modes if m not in seen]
    return out, seen


def unreachable(model: Model, mode: str) -> Diagnostic:
    """The finding for a mode no run enters, with what to do about it."""
    into = [r for r in model.rules if r.target == mode]
    if into:
        lines = ", ".join(str(r.span.line) for r in into)
        hint = (
            f"the rules into it (line{'s' if len(into) > 1 else ''} {lines}) never fire from a "
            "reachable mode: check their guards and source modes, or delete the mode"
        )
    else:
        hint = f"no rule leads to it: add one, e.g. `rule {model.initial_mode} -> {mode} when ...`"
    return Diagnostic(
        "unreachable-mode",
        "warning",
        f"mode `{mode}` is unreachable: no run from the initial mode `{model.initial_mode}` "
        "enters it",
        model.modes[mode].span,
        hint,
    )


# --- chattering ---------------------------------------------------------------------------------


def delta_term(enc: Encoder, mode: str) -> Term:
    """z3: the index of δ(mode, c) for the situation of the encoder's step."""
    out = z3.IntVal(enc.mode_index[mode])
    for rule in reversed(enc.model.rules_from(mode)):
        out = z3.If(enc.term(rule.guard), z3.IntVal(enc.mode_index[rule.target]), out)
    return out


def _select(x: Term, values: dict[int, Term]) -> Term:
    out = x
    for index, term in values.items():
        out = z3.If(x == index, term, out)
    return out


def fire_terms(enc: Encoder, mode: str) -> dict[int, Term]:
    """z3: for each rule out of a mode, that it is δ's choice there (enabled, no earlier one is)."""
    out, none_before = {}, z3.BoolVal(True)
    for rule in enc.model.rules_from(mode):
        guard = enc.term(rule.guard)
        out[rule.index] = z3.And(none_before, guard)
        none_before = z3.And(none_before, z3.Not(guard))
    return out


def moves_to(enc: Encoder, fire: dict[str, dict[int, Term]], a: str, b: str) -> Term:
    """z3: δ(a) = b, for a ≠ b."""
    rules = enc.model.rules
    return z3.Or(*(t for i, t in fire[a].items() if rules[i].target == b))


def chatter_goal(ctx: CheckContext, modes: list[str], blocked: list[list[str]]) -> Goal:
    """A goal: one situation and a set S of ``modes`` with δ(S) ⊆ S and no mode of S fixed by δ;
    such a set holds a cycle of δ of length ≥ 2 (and a cycle is such a set)."""
    enc, rules = ctx.encoder(""), ctx.model.rules
    fire = {m: fire_terms(enc, m) for m in modes}
    on = {m: z3.Bool(f"cycle:{m}") for m in modes}
    terms = [z3.Or(*on.values())]
    for m in modes:
        leave = [(rules[i].target, t) for i, t in fire[m].items() if rules[i].target != m]
        terms.append(z3.Implies(on[m], z3.Or(*(t for _, t in leave))))
        terms += [
            z3.Implies(z3.And(on[m], t), on.get(target, z3.BoolVal(False))) for target, t in leave
        ]
    terms += [z3.Not(z3.And(*(moves_to(enc, fire, a, b) for a, b in _edges(c)))) for c in blocked]
    guards = [r.guard for m in modes for r in ctx.model.rules_from(m)]
    extras = {f"on:{m}": on[m] for m in modes}
    extras |= {f"rule:{r.index}": enc.term(r.guard) for r in rules if r.guard in guards}
    return Goal(
        tuple(terms),
        regions_of(ctx.model, guards),
        ("",),
        any(enc.approx(g) for g in guards),
        _cycle_check(ctx, modes, blocked),
        extras,
    )


def _edges(cycle: list[str]) -> list[tuple[str, str]]:
    return list(zip(cycle, cycle[1:] + cycle[:1], strict=True))


def _cycle_check(
    ctx: CheckContext, modes: list[str], blocked: list[list[str]]
) -> Callable[[Situation], bool]:
    def validate(sit: Situation) -> bool:
        cycle, env = cycle_of(ctx, sit, modes), sit.env(ctx.model)
        if len(cycle) < 2 or any(set(_edges(cycle)) == set(_edges(b)) for b in blocked):
            return False
        return all(delta(ctx.model, a, env) == b for a, b in _edges(cycle))

    return validate


def cycle_of(ctx: CheckContext, sit: Situation, modes: list[str]) -> list[str]:
    """The cycle of δ under the situation: through Z3's start mode x0 by Z3's values, or (for a
    repaired situation) any cycle of the interpreter's δ among ``modes``; [] if there is none."""
    names = list(ctx.model.modes)
    if not sit.repaired:
        step = {m: fired_target(ctx, sit, m) for m in modes if sit.values[f"on:{m}"]}
        start = next(iter(step), None)
        return _rotate(names, _walk(step, start)) if start else []
    env = sit.env(ctx.model)
    step = {m: delta(ctx.model, m, env) for m in modes}
    cycles = [_walk(step, m) for m in modes]
    return next((_rotate(names, c) for c in cycles if len(c) > 1), [])


def _walk(step: dict[str, str], mode: str) -> list[str]:
    path: list[str] = []
    while mode not in path and mode in step:
        path.append(mode)
        mode = step[mode]
    return path[path.index(mode) :] if mode in path else []


def _rotate(names: list[str], cycle: list[str]) -> list[str]:
    """A cycle, starting at its mode declared first."""
    if not cycle:
        return cycle
    first = min(range(len(cycle)), key=lambda i: names.index(cycle[i]))
    return cycle[first:] + cycle[:first]


def check_chattering(ctx: CheckContext, modes: Iterable[str]) -> list[Diagnostic]:
    """Reachable modes → a chattering finding per cycle found (up to ``max_cycles``)."""
    order = [m for m in ctx.model.modes if m in set(modes)]
    if len(order) < 2:
        return []
    out: list[Diagnostic] = []
    blocked: list[list[str]] = []
    for _ in range(ctx.options.max_cycles):
        if ctx.options.out_of_time():  # the goal alone is linear in the rules: not built
            result = Outcome("unknown", reason=ctx.options.budget_reason())
        else:
            result = ctx.solve(chatter_goal(ctx, order, blocked))
        if result.status == "unknown":
            first = ctx.model.modes[order[0]]
            out.append(
                report.unknown(
                    first.span, "whether some situation makes the modes cycle", result.reason
                )
            )
        if result.status != "sat" or result.situation is None:
            break
        cycle = cycle_of(ctx, result.situation, order)
        blocked.append(cycle)
        out.append(chattering(ctx, cycle, result.situation))
    return out


def fired_target(ctx: CheckContext, sit: Situation, mode: str) -> str:
    """δ(mode) by the values Z3 gave the guards."""
    rule = next((r for r in ctx.model.rules_from(mode) if sit.values[f"rule:{r.index}"]), None)
    return rule.target if rule else mode


def fired(ctx: CheckContext, sit: Situation, mode: str) -> Rule:
    """The rule δ picks in a mode, by the values Z3 gave the guards (or the interpreter's)."""
    if sit.repaired:
        rule = first_rule(ctx.model, mode, sit.env(ctx.model))
        assert rule is not None
        return rule
    return next(r for r in ctx.model.rules_from(mode) if sit.values[f"rule:{r.index}"])


def chattering(ctx: CheckContext, cycle: list[str], sit: Situation) -> Diagnostic:
    """The finding for one cycle, with the situation that keeps it going."""
    model = ctx.model
    rules = [fired(ctx, sit, m) for m in cycle]
    try:
        confirm(ctx, sit, [(r.guard, True) for r in rules])
        for a, b in _edges(cycle):
            if replayer(ctx).step(sit, "", a).mode != b:
                raise Mismatch(f"δ does not take `{a}` to `{b}` in the situation")
    except Mismatch as e:
        return internal_error(rules[0].span, f"the cycle {' → '.join(cycle)}", str(e))
    states = report.refs_states(model, [r.guard for r in rules])
    path = " → ".join([*cycle, cycle[0]])
    listed = ", ".join(f"{report.rule_name(r)} (line {r.span.line})" for r in rules)
    counterexample = {"cycle": cycle, "rules": [r.span.line for r in rules]}
    counterexample |= report.situation_json(model, sit, states)
    details = ["a situation that keeps every rule of the cycle enabled:"]
    details += ["  " + line for line in report.situation_lines(model, sit, states)]
    return Diagnostic(
        "chattering",
        "warning",
        f"rules {listed} form the cycle {path}, and one situation enables all of them"
        f"{report.off_defaults(model, sit)}: while it lasts, the agent switches mode every period",
        rules[0].span,
        "make the guards of the cycle exclusive, e.g. leave a mode only on a condition that rules "
        "out the one that entered it (hysteresis, as `near` and `clear` in Example 1)",
        tuple(Related(r.span, f"next rule of the cycle, {report.rule_name(r)}") for r in rules[1:]),
        counterexample,
        tuple(details),
    )
