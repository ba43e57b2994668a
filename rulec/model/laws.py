"""Set-valued control laws: the static checks of inputs with an interval domain and of mode laws
that bound an input instead of fixing it (LANGUAGE.md §3, ``input NAME in LO .. HI`` and
``mode M { NAME in LO .. HI }``).

The analyser builds the Model; here its input domains and mode laws are checked: a bound on an
input with a finite domain, a pose that reads a bounded input, bounds out of order, and values
outside an interval domain, each where it can be evaluated (bounds that read the state are
checked by Z3 in :mod:`rulec.checker.decoders`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from rulec import expr as ex
from rulec.diagnostics import Span
from rulec.model import ir
from rulec.model.evaluate import Env, evaluate

if TYPE_CHECKING:
    from rulec.model.analyse import Analysis

REL, ABS = 1e-9, 1e-12  # the tolerance of a value on a bound, as for finite domains


def midpoint(lo: ex.Expr, hi: ex.Expr, span: Span) -> ex.Expr:
    """``(lo + hi) / 2``: the nominal law of a bounded input (what ``simulate`` flies)."""
    return ex.Arith(span, "/", ex.Arith(span, "+", lo, hi), ex.Num(span, 2.0, "2"))


def bounded_inputs(model: ir.Model) -> dict[str, str]:
    """Inputs that some mode bounds by an interval → the first such mode."""
    out: dict[str, str] = {}
    for mode in model.modes.values():
        for name in mode.bounds:
            out.setdefault(name, mode.name)
    return out


def check_structure(a: Analysis, model: ir.Model) -> None:
    """Checks that need no parameter values: intervals on finite domains, and the pose."""
    for mode in model.modes.values():
        for name, (lo, _) in mode.bounds.items():
            inp = next(i for i in model.inputs if i.name == name)
            if inp.domain is not None:
                a.error(
                    "input-domain",
                    f"mode `{mode.name}` bounds `{name}` by an interval, but `{name}` has the "
                    f"finite domain {{{', '.join(ex.unparse(d) for d in inp.domain)}}}",
                    mode.assign_spans.get(name, lo.span),
                    f"declare `input {name} in LO .. HI`, or give `{name}` one value here",
                )
    bounded = bounded_inputs(model)
    pose = model.pose
    parts = [("x", pose.x), ("y", pose.y), ("heading", pose.heading)]
    parts += [("altitude", pose.altitude)] if pose.altitude is not None else []
    for what, e in parts:
        for r in ex.refs(e, "input"):
            if r.name in bounded:
                a.error(
                    "type",
                    f"the pose's {what} reads input `{r.name}`, which mode `{bounded[r.name]}` "
                    "bounds by an interval: the pose must be known from the state",
                    r.span,
                    f"make the pose read a state that `{r.name}` drives instead "
                    f"(`der STATE = ... {r.name} ...`)",
                )


def _constant(e: ex.Expr) -> bool:
    return all(r.kind in ("param", "constant") for r in ex.refs(e))


def _value(e: ex.Expr, agent: ir.AgentType) -> float:
    return float(evaluate(e, Env(agent.values)))


def _below(v: float, w: float) -> bool:
    """v < w by more than the tolerance (NaN compares as not below)."""
    return v < w and not math.isclose(v, w, rel_tol=REL, abs_tol=ABS)


def check_laws(a: Analysis, model: ir.Model, agent: ir.AgentType) -> None:
    """One agent type's values → the interval domains and the bounds of mode laws, checked."""
    from rulec.model.analyse import AGENT

    ranges: dict[str, tuple[float, float]] = {}
    for inp in model.inputs:
        if inp.range is None:
            continue
        lo, hi = (_value(e, agent) for e in inp.range)
        ranges[inp.name] = (lo, hi)
        if _below(hi, lo):
            a.agent_error(
                agent.name,
                "input-domain",
                f"input `{inp.name}` has the domain {lo:g} .. {hi:g}{AGENT}: its lower bound "
                "exceeds its upper bound",
                inp.range[0].span,
                "write the smaller bound first",
            )
            del ranges[inp.name]  # values are not checked against a reversed domain
    for mode in model.modes.values():
        for name, (lo_e, hi_e) in mode.bounds.items():
            if _constant(lo_e) and _constant(hi_e):
                lo, hi = _value(lo_e, agent), _value(hi_e, agent)
                if _below(hi, lo):
                    a.agent_error(
                        agent.name,
                        "input-domain",
                        f"mode `{mode.name}` bounds `{name}` by {lo:g} .. {hi:g}{AGENT}: the "
                        "lower bound exceeds the upper bound",
                        lo_e.span,
                        "write the smaller bound first",
                    )
        for name, (dlo, dhi) in ranges.items():
            exprs = mode.bounds.get(name, (mode.decoder[name],))
            for e in (leaf for x in exprs for leaf in ex.leaves(x)):
                if not _constant(e):
                    continue
                v = _value(e, agent)
                if _below(v, dlo) or _below(dhi, v):
                    text = ex.unparse(e)
                    shown = "" if text == f"{v:g}" else f" = {v:g}"
                    verb = "bounds" if name in mode.bounds else "sets"
                    a.agent_error(
                        agent.name,
                        "input-domain",
                        f"mode `{mode.name}` {verb} `{name}` {'by' if verb == 'bounds' else 'to'}"
                        f" `{text}`{shown}, outside its domain {dlo:g} .. {dhi:g}{AGENT}",
                        e.span,
                    )
