"""Replay: a counterexample the checker found → the same run by the reference interpreter and by the
generated monitor, or :class:`Mismatch` saying where they part.

Every run, conflict witness and chattering situation is replayed before it is printed: the
interpreter (:mod:`rulec.model.evaluate`) gives each step's events and mode, and the monitor that
``rulec compile`` generates from the same Model (its scalar layer's ``encode`` and ``step``, at the
parameter values of the situation) must give the same. What is printed is the interpreter's run; a
situation on which the two disagree, or that does not show what the finding claims, becomes an
``internal-error`` finding instead of a wrong witness.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from rulec import expr as ex
from rulec.checker.context import CheckContext, Situation, delta, holds
from rulec.checker.report import events_at
from rulec.diagnostics import Diagnostic, Span
from rulec.model.ir import Model


class Mismatch(Exception):
    """The interpreter and the generated monitor disagree on a witness, or it shows nothing."""


@dataclass(frozen=True)
class Step:
    """One replayed step: its tag, the events c_k and the mode δ chose."""

    tag: str
    events: dict[str, bool]
    mode: str


class Replayer:
    """Replays situations of one Model; its generated monitor is compiled on first use."""

    def __init__(self, model: Model, agent: str) -> None:
        self.model, self.agent = model, agent
        self._monitor: ModuleType | None = None

    @property
    def monitor(self) -> ModuleType:
        if self._monitor is None:
            from rulec.codegen.loader import load_model_monitor

            self._monitor = load_model_monitor(self.model)
        return self._monitor

    def step(self, sit: Situation, tag: str, mode: str) -> Step:
        """δ(mode, c) and c at one step, the monitor checked against the interpreter."""
        model, core = self.model, self.monitor.core
        events = events_at(model, sit, tag)
        nxt = delta(model, mode, sit.env(model, tag))
        snap = sit.steps[tag]
        s = np.array([bool(snap.subevents.get(r, False)) for r in core.REGIONS], dtype=bool)
        q = np.array([float(snap.state.get(n, 0.0)) for n in core.STATES], dtype=float)
        p = core.param_row(self.agent, dict(sit.symbolic))
        got = {n: bool(v) for n, v in zip(core.EVENTS, core.encode(s, q, p), strict=True)}
        if got != events:
            diff = ", ".join(f"{n} = {events[n]} / {got[n]}" for n in events if got[n] != events[n])
            raise Mismatch(f"at step `{tag}` the interpreter and the monitor differ on {diff}")
        self._points(sit, tag, p)
        index = int(core.step(core.MODES.index(mode), s, q, p))
        if str(core.MODES[index]) != nxt:
            raise Mismatch(
                f"at step `{tag}` in mode `{mode}` the interpreter goes to `{nxt}`, "
                f"the monitor to `{core.MODES[index]}`"
            )
        return Step(tag, events, nxt)

    def _points(self, sit: Situation, tag: str, p: np.ndarray) -> None:
        """Each witness point lies, for the monitor, in its region and in no region left empty."""
        core, snap = self.monitor.core, sit.steps[tag]
        if not snap.witnesses:
            return
        # (ahead, left, course, up); a point of two coordinates has course and height 0
        where = np.array([(*w, 0.0, 0.0)[:4] for w in snap.witnesses.values()], dtype=float)
        where[:, 2] = np.radians(where[:, 2])  # the checker's course is in degrees
        for region, inside in zip(snap.witnesses, core.in_regions(where, p), strict=True):
            hits = {n for n, v in zip(core.REGIONS, inside, strict=True) if v}
            if region not in hits:
                raise Mismatch(f"at step `{tag}` the witness point of `{region}` lies outside it")
            empty = sorted(n for n in hits if not snap.subevents.get(n, False))
            if empty:
                raise Mismatch(
                    f"at step `{tag}` the witness point of `{region}` lies in `{empty[0]}`, "
                    "which the situation leaves empty"
                )

    def run(self, sit: Situation, tags: Sequence[str]) -> list[Step]:
        """The run from the initial mode through the steps of ``tags``."""
        mode, out = self.model.initial_mode, []
        for tag in tags:
            out.append(self.step(sit, tag, mode))
            mode = out[-1].mode
        return out


_REPLAYERS: weakref.WeakKeyDictionary[CheckContext, Replayer] = weakref.WeakKeyDictionary()


def replayer(ctx: CheckContext) -> Replayer:
    """The replayer of a check context's valuation (made once per context)."""
    if ctx not in _REPLAYERS:
        _REPLAYERS[ctx] = Replayer(ctx.model, ctx.valuation.agents[0])
    return _REPLAYERS[ctx]


def confirm(ctx: CheckContext, sit: Situation, claims: Sequence[tuple[ex.Expr, bool]]) -> None:
    """The interpreter gives each condition its claimed value in the situation (one step)."""
    env = sit.env(ctx.model)
    wrong = [ex.unparse(e) for e, want in claims if holds(e, env) != want]
    if wrong:
        raise Mismatch("the interpreter does not confirm " + ", ".join(f"`{w}`" for w in wrong))


def internal_error(span: Span | None, what: str, why: str) -> Diagnostic:
    """The finding in place of a witness that did not replay."""
    return Diagnostic(
        "internal-error",
        "error",
        f"the checker found {what}, but its witness does not replay: {why}; no witness is printed",
        span,
        "this is a bug in rulec's Z3 encoding or code generator: please report it with the ruleset",
    )
