"""Check: Model → findings proved with Z3 (consistency, dead rules, reachability, properties).

The stages, each a module named for the findings it produces:

    regions     empty-region                   closed form, at every agent type's values
    visibility  unmonitorable                  visibility table or sensor footprints
    rules       dead-rule, conflict, redundant one Z3 ctx per valuation of the parameters
    decoders    input-domain
    reach       unreachable-mode, chattering
    properties  property-proved, property-violated
    detect      indistinguishable              the generated monitor's paths from sampled states
    cost        costly-prediction              the exact predictor's case split, counted
    (all)       solver-unknown                 whenever Z3 cannot decide: nothing is claimed

:mod:`~rulec.checker.encode` turns Model expressions into Z3 terms, :mod:`~rulec.checker.geometry`
and :mod:`~rulec.checker.witness` the regions, and :mod:`~rulec.checker.context` solves goals,
realising every "sat" with witness points and confirming over-approximated ones with the reference
interpreter.
Z3 is imported only when ``check_model`` runs.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from rulec.diagnostics import Diagnostic, sort_key
from rulec.model import Model

if TYPE_CHECKING:
    from rulec.checker.context import CheckOptions


STAGES = (
    "context", "cost", "decoders", "detect", "encode", "properties", "reach", "regions", "report",
    "rules", "visibility",
)  # fmt: skip


def load_stages() -> None:
    """Import the modules of the stages (Z3 among them) ahead of :func:`check_model`."""
    for name in STAGES:
        importlib.import_module(f"rulec.checker.{name}")


def check_model(model: Model, options: CheckOptions | None = None) -> list[Diagnostic]:
    """Model → the findings of every Z3 check, in source order."""
    from rulec.checker import decoders, properties, reach, regions, report, rules, visibility
    from rulec.checker.context import CheckContext, CheckOptions
    from rulec.checker.cost import check_cost
    from rulec.checker.detect import check_detectability, not_searched
    from rulec.checker.encode import regions_of, valuations

    opts = (options or CheckOptions()).started()
    out = regions.check_empty_regions(model)
    if out:  # an empty region would only make the other checks noisy
        return sorted(out, key=sort_key)
    out += visibility.check_visibility(model, opts)
    relevant = regions_of(
        model, [r.guard for r in model.rules] + [p.expr for p in model.properties]
    )
    found, contexts = [], []
    for valuation in valuations(model):
        ctx = CheckContext(model, valuation, opts)
        if not opts.out_of_time():  # the facts only sharpen queries that could still run
            for fact in ctx.geometry.initial_facts(relevant):
                ctx.learn(fact)
        diagnostics = rules.check_rules(ctx) + decoders.check_decoders(ctx)
        more, reachable = reach.check_reach(ctx)
        diagnostics += more + reach.check_chattering(ctx, reachable)
        found.append((valuation, diagnostics))
        contexts.append((valuation, ctx, reachable))
    out += _unique(report.merge(found, list(model.agents)))
    out += properties.check_properties(contexts)
    reachable_by_agent = {a: seen for v, _, seen in contexts for a in v.agents}
    if opts.out_of_time():  # the search is no Z3 query: it would run past the limit
        out.append(not_searched(opts.budget_reason()))
    else:
        out += check_detectability(model, reachable_by_agent, opts)
    out += check_cost(model)
    return sorted(out, key=sort_key)


def _unique(diagnostics: list[Diagnostic]) -> list[Diagnostic]:
    """One solver-unknown finding per place: several queries about one rule say one thing."""
    seen: set[object] = set()
    out = []
    for d in diagnostics:
        key = (d.code, d.span) if d.code == "solver-unknown" else id(d)
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out
