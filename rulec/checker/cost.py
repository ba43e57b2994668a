"""Cost: Model → `costly-prediction` warnings, modes whose exact prediction splits into many cases.

The exact predictor (:mod:`rulec.codegen.logic`, the generated ``predictor.py``) evaluates the rules
out of a mode by a case split over the *units* its guards read more than once: 2^k cases for k
such units, every one of them evaluated, possible or not. Each event the plan reads is computed by
its own function, which splits the same way over the units of its definition, once per call.
:func:`cases` counts exactly the assignments those case splits enumerate (the iterations of
:func:`rulec.runtime.kleene.cases`), each a pass over the whole batch of targets, in every period
where some target may be in the mode; a mode that needs more than ``LIMIT`` gets a warning naming
the split units and the guards that repeat them.
"""

from __future__ import annotations

from dataclasses import dataclass

from rulec import expr as ex
from rulec.checker.report import names, rule_name
from rulec.codegen.logic import EvRef, Logic, Plan, Unit, build_logic, units_of
from rulec.diagnostics import Diagnostic, Related
from rulec.model.ir import Model, Rule

LIMIT = 2**10


@dataclass(frozen=True)
class ModeCost:
    """The case split of one mode's prediction."""

    mode: str
    cases: int  # assignments enumerated, nested event splits included
    split: tuple[str, ...]  # the units of the mode's own plan read more than once, as written
    rules: tuple[Rule, ...]  # the rules out of the mode whose guards read them


def mode_costs(model: Model) -> list[ModeCost]:
    """Model → every mode's prediction cost, in declaration order."""
    logic = build_logic(model)
    memo: dict[str, int] = {}
    out = []
    for mode in model.modes:
        rules = model.rules_from(mode)
        plan = logic.plan([logic.guards[r.index] for r in rules])
        split = set(plan.split)
        guilty = [r for r, f in zip(rules, plan.formulas, strict=True) if split & set(units_of(f))]
        labels = tuple(_label(logic, u) for u in plan.split)
        out.append(ModeCost(mode, cases(logic, plan, memo), labels, tuple(guilty)))
    return out


def cases(logic: Logic, plan: Plan, memo: dict[str, int]) -> int:
    """The assignments one evaluation of ``plan`` enumerates: its own 2^k (none when k = 0),
    plus those of every event it reads, each computed once per evaluation."""
    own = 2 ** len(plan.split) if plan.split else 0
    return own + sum(_event(logic, u.name, memo) for u in plan.units if isinstance(u, EvRef))


def _event(logic: Logic, name: str, memo: dict[str, int]) -> int:
    if name not in memo:
        memo[name] = cases(logic, logic.event_plan(name), memo)
    return memo[name]


def _label(logic: Logic, u: Unit) -> str:
    """A unit as the ruleset writes it: an event or region name, or a condition's text."""
    if isinstance(u, EvRef):
        return u.name
    if u.kind == "s":
        return list(logic.model.regions)[u.index]
    return ex.unparse(logic.conditions[u.index])


def check_cost(model: Model) -> list[Diagnostic]:
    """Model → a ``costly-prediction`` warning for every mode whose prediction needs more than
    ``LIMIT`` cases."""
    return [costly(model, c) for c in mode_costs(model) if c.cases > LIMIT]


def costly(model: Model, cost: ModeCost) -> Diagnostic:
    """The warning for one mode: the count, the split units, the guards that read them."""
    k = len(cost.split)
    own = f"2^{k} for {names(cost.split, 8)}, each read more than once" if k else ""
    nested = "the case splits of the events it reads" if cost.cases > (2**k if k else 0) else ""
    why = " plus ".join(x for x in (own, nested) if x)
    return Diagnostic(
        "costly-prediction",
        "warning",
        f"predicting from mode `{cost.mode}` enumerates {cost.cases} cases ({why}), more than "
        f"{LIMIT}: every monitor runs them all in every period where a target may be in the mode",
        model.modes[cost.mode].span,
        "read each sub-event, condition and event in fewer of the mode's guards (a test that "
        "several guards repeat can be one event, read once, if the rules are reordered so that "
        "it is), or let events share fewer sub-events",
        tuple(Related(r.span, f"rule {rule_name(r)} reads them") for r in cost.rules),
    )
