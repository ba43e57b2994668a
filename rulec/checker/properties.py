"""Properties: ``property NAME: always P`` → ``property-proved`` (info) or ``property-violated``.

They are checked on the discrete abstraction (LANGUAGE.md §3): at every step k the sub-events and
own state are free inputs (constrained only by region geometry), σ_{-1} is the initial mode and
σ_k = δ(σ_{k-1}, c_k), δ taking the first enabled rule in source order. P at step k reads c_k, σ_k
(``in MODE``) and, through ``next``, the steps after k.

For k = 0, 1, …: the base case asks for a run from the initial mode that violates P at step k
(found: violated, with the run); the induction step asks for a path from a reachable mode along
which P holds at steps 0 … k-1 and fails at k, with pairwise distinct *states* (none: P holds on
every run, proved by k-induction with k + 1 transitions).

The induction's state is the mode a step starts from, s_j = σ_{j-1}: everything else a step reads
(sub-events, own state) is a free input of that step, and parameters are the same at every step.
P at step j is a function of s_j and the inputs of steps j … j + d (d the ``next`` depth), so the
step case constrains s_0 … s_k = σ_{-1} … σ_{k-1} to be distinct, never σ_k: a step may stay in
its mode. Sound: take a run whose first violation, at step n, is earliest over all runs. If
n < k the base case has found it. Otherwise s_{n-k} … s_n are distinct — were s_a = s_b (a < b),
dropping steps a … b-1 would give a run (inputs are free, so the cut path is a run) whose steps
from b on, and so the violation, come b - a steps earlier — and P holds at steps n-k … n-1, so
the step case is satisfiable. Complete up to the depth: with R reachable modes a path of k + 1 > R
distinct states does not exist, so every property that holds is proved at some k ≤ R, and every
violation is found at its shortest depth (the base cases run in order of k). Beyond
``induction_depth`` bounded model checking goes on to ``bmc_depth`` and "no violation" is reported
as bounded, which is not a proof.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace

import z3

from rulec import expr as ex
from rulec.checker import report
from rulec.checker.context import CheckContext, Goal, Outcome, Situation, delta, holds
from rulec.checker.encode import Encoder, Term, Valuation, next_depth, regions_of
from rulec.checker.reach import _select, delta_term
from rulec.checker.replay import Mismatch, internal_error, replayer
from rulec.diagnostics import Diagnostic
from rulec.model.ir import Model, Property


class Unrolling:
    """One path of the automaton: an encoder and a mode variable σ_k per step."""

    def __init__(self, ctx: CheckContext, name: str, start: Term) -> None:
        self.ctx, self.name = ctx, name
        self.sigmas: list[Term] = [start]  # σ_{-1}, σ_0, …

    def tag(self, k: int) -> str:
        return f"@{self.name}{k}"

    def sigma(self, k: int) -> Term:
        """σ_k (k ≥ -1), made with its transition on first use."""
        while len(self.sigmas) <= k + 1:
            self.enc(len(self.sigmas) - 1)
        return self.sigmas[k + 1]

    def enc(self, k: int) -> Encoder:
        """The encoder of step k, whose ``in MODE`` reads σ_k and ``next`` step k + 1."""
        if self.tag(k) in self.ctx.encoders:
            return self.ctx.encoders[self.tag(k)]
        previous = self.sigma(k - 1)
        mode = z3.Int(f"σ:{self.name}{k}")
        enc = self.ctx.encoder(self.tag(k), mode, lambda: self.enc(k + 1))
        step = {enc.mode_index[m]: delta_term(enc, m) for m in self.ctx.model.modes}
        self.ctx.solver.add(mode == _select(previous, step))
        self.sigmas.append(mode)
        return enc

    def holds(self, prop: Property, k: int) -> Term:
        return self.enc(k).term(prop.expr)

    def tags(self, upto: int) -> tuple[str, ...]:
        return tuple(self.tag(k) for k in range(upto + 1))


@dataclass(frozen=True)
class Verdict:
    """The result for one property under one valuation: proved, bounded, violated, unknown, or
    internal (a violation whose run did not replay)."""

    kind: str
    diagnostic: Diagnostic


class Prover:
    """Proves or refutes the properties of one ctx, sharing its two unrollings."""

    def __init__(self, ctx: CheckContext, reachable: set[str]) -> None:
        self.ctx = ctx
        model = ctx.model
        idx = {m: i for i, m in enumerate(model.modes)}
        self.base = Unrolling(ctx, "b", z3.IntVal(idx[model.initial_mode]))
        start = z3.Int("σ:i-1")
        ctx.solver.add(z3.Or(*(start == idx[m] for m in model.modes if m in reachable)))
        self.step = Unrolling(ctx, "i", start)
        self.regions = regions_of(model, [r.guard for r in model.rules])
        self.replayer = replayer(ctx)

    def prove(self, prop: Property) -> Verdict:
        """A property → its verdict (see the module docstring)."""
        opts = self.ctx.options
        d, k = next_depth(prop.expr), -1
        for k in range(opts.induction_depth):
            if opts.out_of_time():  # a goal unrolls δ over every rule: not built
                return self.refuted(prop, k, d, self.spent())
            base = self.ctx.solve(self.base_goal(prop, k, d))
            if base.status != "unsat":
                return self.refuted(prop, k, d, base)
            step = self.ctx.solve(self.step_goal(prop, k, d))
            if step.status == "unsat":
                return Verdict("proved", proved(prop, f"proved by k-induction (k = {k + 1})"))
            if step.status == "unknown":
                return self.bounded(prop, k + 1, d, f"Z3 could not decide its step at k = {k + 1}")
        tried = f"up to k = {opts.induction_depth}"
        return self.bounded(prop, k + 1, d, f"k-induction ({tried}) did not prove it")

    def bounded(self, prop: Property, start: int, d: int, why: str) -> Verdict:
        """Bounded model checking from step ``start`` to ``bmc_depth``."""
        depth = max(self.ctx.options.bmc_depth, start - 1)
        for k in range(start, depth + 1):
            if self.ctx.options.out_of_time():
                return self.refuted(prop, k, d, self.spent())
            base = self.ctx.solve(self.base_goal(prop, k, d))
            if base.status != "unsat":
                return self.refuted(prop, k, d, base)
        method = (
            f"bounded to depth {depth}: no run violates it within {depth + 1} steps, but "
            f"{why}, so this is not a proof"
        )
        return Verdict("bounded", proved(prop, method, bounded=True))

    def spent(self) -> Outcome:
        return Outcome("unknown", reason=self.ctx.options.budget_reason())

    def refuted(self, prop: Property, k: int, d: int, outcome: Outcome) -> Verdict:
        if outcome.status == "unknown" or outcome.situation is None:
            what = f"whether property `{prop.name}` holds at step {k}"
            return Verdict("unknown", report.unknown(prop.span, what, outcome.reason))
        return violated(self, prop, k, d, outcome.situation)

    def base_goal(self, prop: Property, k: int, d: int) -> Goal:
        """A run from the initial mode violating P at step k."""
        return self._goal(self.base, [z3.Not(self.base.holds(prop, k))], prop, k + d, k)

    def step_goal(self, prop: Property, k: int, d: int) -> Goal:
        """A simple path from a reachable mode with P at steps 0 … k-1 and not at k."""
        u = self.step
        terms = [u.holds(prop, j) for j in range(k)] + [z3.Not(u.holds(prop, k))]
        if k > 0:  # the induction's states are σ_{-1} … σ_{k-1}: the modes the steps start from
            terms.append(z3.Distinct(*(u.sigma(j) for j in range(-1, k))))
        return self._goal(u, terms, prop, k + d, None)

    def _goal(
        self, u: Unrolling, terms: list[Term], prop: Property, last: int, at: int | None
    ) -> Goal:
        encs = [u.enc(j) for j in range(last + 1)]
        approx = any(
            e.approx(prop.expr) or any(e.approx(r.guard) for r in self.ctx.model.rules)
            for e in encs
        )
        extras = {f"σ{j}": u.sigma(j) for j in range(last + 1)}
        extras |= {
            f"{j}:{n}": encs[j].term(ev.expr)
            for j in range(last + 1)
            for n, ev in self.ctx.model.events.items()
        }
        regions = self.regions | regions_of(self.ctx.model, [prop.expr])
        return Goal(
            tuple(terms), regions, u.tags(last), approx, self._replay(prop, u, last, at), extras
        )

    def _replay(
        self, prop: Property, u: Unrolling, last: int, at: int | None
    ) -> Callable[[Situation], bool] | None:
        if at is None:
            return None
        model, tags = self.ctx.model, u.tags(last)
        return lambda sit: replay(model, prop, sit, tags, at)


# --- checking a run with the interpreter --------------------------------------------------------


def replay(model: Model, prop: Property, sit: Situation, tags: Sequence[str], at: int) -> bool:
    """Whether the run of the situation, replayed by the interpreter, violates P at step ``at``."""
    mode, modes = model.initial_mode, []
    for tag in tags:
        mode = delta(model, mode, sit.env(model, tag))
        modes.append(mode)
    return not value(model, prop.expr, sit, tags, modes, at)


def value(
    model: Model, e: ex.Expr, sit: Situation, tags: Sequence[str], modes: list[str], k: int
) -> bool:
    """A property expression at step k of a replayed run: `in MODE` and `next(...)` are read off
    the run wherever they stand (inside a number too), the rest by the interpreter."""
    return holds(_at_step(model, e, sit, tags, modes, k), sit.env(model, tags[k]))


def _at_step(
    model: Model, e: ex.Expr, sit: Situation, tags: Sequence[str], modes: list[str], k: int
) -> ex.Expr:
    """``e`` with every `in MODE` and `next(...)` replaced by its truth at step k of the run."""
    match e:
        case ex.InMode(mode=m):
            return ex.Bool(e.span, modes[k] == m)
        case ex.Next(arg=a):
            return ex.Bool(e.span, value(model, a, sit, tags, modes, k + 1))
    changes: dict[str, object] = {}
    for f in fields(e):
        v = getattr(e, f.name)
        if not f.init or not f.compare:  # the span, a cached hash, what a bounded one wrote
            continue
        if isinstance(v, ex.Expr):
            changes[f.name] = _at_step(model, v, sit, tags, modes, k)
        elif isinstance(v, tuple) and v and all(isinstance(x, ex.Expr) for x in v):
            changes[f.name] = tuple(_at_step(model, x, sit, tags, modes, k) for x in v)
    return replace(e, **changes) if changes else e  # type: ignore[arg-type]


# --- findings -----------------------------------------------------------------------------------


def proved(prop: Property, method: str, bounded: bool = False) -> Diagnostic:
    what = f"property `{prop.name}` holds" if not bounded else f"property `{prop.name}` is"
    return Diagnostic("property-proved", "info", f"{what}: {method}", prop.span)


def violated(p: Prover, prop: Property, k: int, d: int, sit: Situation) -> Verdict:
    """The finding for a violated property, with the run (replayed) as a table and as JSON."""
    model = p.ctx.model
    tags = p.base.tags(k + d)
    try:
        run = p.replayer.run(sit, tags)
        if value(model, prop.expr, sit, tags, [s.mode for s in run], k):
            raise Mismatch(f"the replayed run satisfies the property at step {k}")
    except Mismatch as e:
        what = f"a run that violates property `{prop.name}`"
        return Verdict("internal", internal_error(prop.span, what, str(e)))
    states = report.refs_states(model, [prop.expr, *(r.guard for r in model.rules)])
    steps = [
        {
            "step": j,
            "mode": s.mode,
            "events": s.events,
            "subevents": dict(sit.steps[s.tag].subevents),
            "state": {n: sit.steps[s.tag].state[n] for n in states},
        }
        for j, s in enumerate(run)
    ]
    counterexample = {
        "property": prop.name,
        "violated_at": k,
        "initial": model.initial_mode,
        "steps": steps,
    } | ({"params": dict(sit.symbolic)} if sit.symbolic else {})
    return Verdict(
        "violated",
        Diagnostic(
            "property-violated",
            "error",
            f"property `{prop.name}` is violated at step {k} of the run below"
            f"{report.off_defaults(model, sit)}",
            prop.span,
            "each row is one period: the events c(t_k) and the mode δ chose; fix the rules or the "
            "property",
            (),
            counterexample,
            (*run_table(model, steps, k), *report.parameter_lines(model, sit)),
        ),
    )


def run_table(model: Model, steps: list[dict[str, object]], k: int) -> list[str]:
    """The run of a counterexample → an aligned table, one row per step."""
    events = list(model.event_order)
    header = ["step", "mode", *events, "occupied"]
    rows = [["-1", model.initial_mode, *([""] * len(events)), ""]]
    for s in steps:
        ev, sub = s["events"], s["subevents"]
        assert isinstance(ev, dict) and isinstance(sub, dict)
        mark = " <- violated" if s["step"] == k else ""
        occupied = ", ".join(r for r, v in sub.items() if v) or "-"
        rows.append(
            [
                str(s["step"]),
                str(s["mode"]),
                *(report.boolean(ev[e]) for e in events),
                occupied + mark,
            ]
        )
    return ["run from the initial mode:", *("  " + line for line in report.table(header, rows))]


def check_properties(found: Sequence[tuple[Valuation, CheckContext, set[str]]]) -> list[Diagnostic]:
    """Contexts of every valuation with their reachable modes → one finding per property."""
    if not found:
        return []
    model = found[0][1].model
    provers = [(v, Prover(s, reach)) for v, s, reach in found]
    out: list[Diagnostic] = []
    options = found[0][1].options
    for n, prop in enumerate(model.properties):
        if options.out_of_time():  # one finding for every property left, not one each
            what = f"whether property `{prop.name}` holds"
            left = len(model.properties) - n
            return [*out, report.undone(prop.span, what, left, options.budget_reason())]
        verdicts = [(v, p.prove(prop)) for v, p in provers]
        out += combine(verdicts, len(model.agents))
    return out


RANK = {"violated": 0, "unknown": 1, "bounded": 2, "proved": 3}


def combine(verdicts: list[tuple[Valuation, Verdict]], agents: int) -> list[Diagnostic]:
    """Verdicts of every valuation → the weakest one, saying for which agent types it holds, and
    the first internal error if a witness did not replay (it hides no other verdict)."""
    internal = [x.diagnostic for _, x in verdicts if x.kind == "internal"][:1]
    judged = [(v, x) for v, x in verdicts if x.kind != "internal"]
    if not judged:
        return internal
    worst = min(judged, key=lambda x: RANK[x[1].kind])[1]
    who = [a for v, x in judged if x.kind == worst.kind for a in v.agents]
    d = worst.diagnostic
    if len(who) < agents and (worst.kind in ("violated", "unknown") or internal):
        word = "agent type" if len(who) == 1 else "agent types"
        d = replace(d, message=f"{d.message} (for {word} {report.names(who)})")
    return [*internal, d]
