"""Why a verdict: a run → for every period in which a target was flagged or left uncertain, what
its observers knew, what the consensus agreed and who supplied it, which modes were candidates,
and how far each was from the measured path against the accuracy.

Everything is read from what the run recorded (:class:`~rulec.sim.result.MonitorTrace`), nothing
is recomputed. The verdict of a pair in a period (LANGUAGE.md §4.10) is ``misbehaving`` when no
candidate is within accuracy, ``cooperative`` when a candidate within accuracy is forced (and
resolved), else ``uncertain``; :func:`reason` says which case held, in words.

A sub-event agreed by the consensus was *supplied by* the observers of the target whose own
knowledge had it: its own lower approximation was 1 (an agreed 1), or it was exactly 0 (an agreed
0). Observers whose own knowledge lacked it received it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rulec.sim.result import MonitorTrace, RunResult

FLAGGED = "misbehaving"
UNCERTAIN = "uncertain"


def when(k: int, period: float) -> str:
    """Period index, period length → 'period k (t s)'."""
    return f"period {k} ({k * period:g} s)"


def span(periods: Sequence[int], period: float) -> str:
    """Consecutive periods → 'period k (t s)' or 'periods k–l (t–u s)'."""
    first, last = periods[0], periods[-1]
    if first == last:
        return when(first, period)
    return f"periods {first}–{last} ({first * period:g}–{last * period:g} s)"


@dataclass(frozen=True)
class View:
    """What one observer concluded of the target in one period.

    ``own`` and ``agreed`` per sub-event: True, False, or None (unknown); ``distances`` per
    candidate mode, in the ruleset's order."""

    observer: str
    verdict: str
    alone: str
    candidates: tuple[str, ...]
    distances: tuple[float, ...]
    forced: tuple[str, ...]
    unresolved: tuple[str, ...]
    own: tuple[bool | None, ...]
    agreed: tuple[bool | None, ...]

    def within(self, accuracy: float) -> tuple[str, ...]:
        """The candidates within accuracy."""
        return tuple(
            m for m, d in zip(self.candidates, self.distances, strict=True) if d <= accuracy
        )


@dataclass(frozen=True)
class Explanation:
    """One target in one or more consecutive periods with the same knowledge and candidates."""

    target: str
    periods: tuple[int, ...]
    flew: tuple[str, ...]  # per period, the mode the target flew
    rules_chose: tuple[str, ...]  # per period, the mode the rules chose for it
    truth: tuple[tuple[bool, ...], ...]  # per period, the true sub-events at t_k
    accuracy: float
    views: tuple[tuple[View, ...], ...]  # per period, per observer (scenario order)

    @property
    def flagged_by(self) -> tuple[str, ...]:
        """The observers that found the target misbehaving in a period of the explanation."""
        return self._with(FLAGGED)

    @property
    def uncertain_to(self) -> tuple[str, ...]:
        """The observers that found the target uncertain in a period of the explanation."""
        return self._with(UNCERTAIN)

    @property
    def flagged(self) -> bool:
        return bool(self.flagged_by)

    @property
    def observers(self) -> tuple[str, ...]:
        """Every observer that measured the target in a period of the explanation."""
        return self._with(None)

    def _with(self, verdict: str | None) -> tuple[str, ...]:
        found: list[str] = []
        for views in self.views:
            for v in views:
                if (verdict is None or v.verdict == verdict) and v.observer not in found:
                    found.append(v.observer)
        return tuple(found)


def suppliers(views: Sequence[View], region: int) -> tuple[str, ...]:
    """Views of one target in one period, a sub-event → the observers whose own knowledge had
    the agreed value (its own 1 for an agreed 1, its exact 0 for an agreed 0); none if unknown."""
    agreed = {v.agreed[region] for v in views} - {None}
    return tuple(v.observer for v in views if v.own[region] is not None and v.own[region] in agreed)


def reason(view: View, accuracy: float, regions: Sequence[str]) -> str:
    """A view → why its verdict, in one sentence."""
    shown = ", ".join(
        f"{m} {d:.2f} m" for m, d in zip(view.candidates, view.distances, strict=True)
    )
    if not view.candidates:
        return "no mode was possible: every path is misbehaving"
    within = view.within(accuracy)
    if view.verdict == FLAGGED:
        return f"no candidate within the accuracy {accuracy:g} m ({shown})"
    sure = [m for m in within if m in view.forced and m not in view.unresolved]
    if view.verdict == "cooperative":
        if not sure:  # what was forced is not recorded
            return f"a candidate within accuracy is forced ({shown})"
        return f"{sure[0]} is forced and within {accuracy:g} m ({shown})"
    if not within:
        return f"a candidate is within accuracy, none is forced ({shown})"
    unknown = [r for r, a in zip(regions, view.agreed, strict=True) if a is None]
    close = " and ".join(within)
    if any(m in view.forced for m in within):
        return (
            f"{close} within {accuracy:g} m only through the unresolved uncertainty box ({shown})"
        )
    open_ = f": {', '.join(unknown)} unknown" if unknown else ""
    return f"{close} within {accuracy:g} m ({shown}), but none is forced{open_}"


def explain(
    result: RunResult, accuracy: float | None = None, include_uncertain: bool = True
) -> list[Explanation]:
    """Run, the accuracy where the run did not record one per agent → the explanations of its
    flagged (and, if asked, uncertain) periods, by target in scenario order, then by period. A
    flagged period is explained on its own; consecutive uncertain periods with the same
    knowledge, candidates and verdicts are one explanation."""
    out: list[Explanation] = []
    for target in result.names:
        traces = [
            result.monitors[(o, target)] for o in result.names if (o, target) in result.monitors
        ]
        if not traces:
            continue
        run: list[tuple[int, tuple[View, ...]]] = []
        for k in range(result.periods):
            verdicts = {t.verdicts[k] for t in traces}
            flagged = FLAGGED in verdicts
            keep = flagged or (include_uncertain and UNCERTAIN in verdicts)
            views = (
                tuple(_view(result, t, k) for t in traces if t.verdicts[k] != "unobserved")
                if keep
                else ()
            )
            if run and (not keep or flagged or not _same(run[-1], (k, views))):
                out.append(_explanation(result, target, run, accuracy))
                run = []
            if flagged:
                out.append(_explanation(result, target, [(k, views)], accuracy))
            elif keep:
                run.append((k, views))
        if run:
            out.append(_explanation(result, target, run, accuracy))
    return out


def _same(a: tuple[int, tuple[View, ...]], b: tuple[int, tuple[View, ...]]) -> bool:
    """Consecutive periods whose views differ only in their distances."""
    if b[0] != a[0] + 1 or len(a[1]) != len(b[1]):
        return False
    return all(_key(v) == _key(w) for v, w in zip(a[1], b[1], strict=True))


def _key(v: View) -> tuple[object, ...]:
    return (v.observer, v.verdict, v.alone, v.candidates, v.forced, v.unresolved, v.own, v.agreed)


def _explanation(
    result: RunResult,
    target: str,
    run: list[tuple[int, tuple[View, ...]]],
    accuracy: float | None,
) -> Explanation:
    i = result.names.index(target)
    periods = tuple(k for k, _ in run)
    modes = result.mode_names
    rules = result.rules_modes if result.rules_modes is not None else result.modes
    nr = len(result.region_names)
    truth = (
        tuple(tuple(bool(b) for b in result.subevents[k, i]) for k in periods)
        if result.subevents is not None
        else tuple(() for _ in periods)
    )
    return Explanation(
        target=target,
        periods=periods,
        flew=tuple(modes[int(result.modes[k, i])] for k in periods),
        rules_chose=tuple(modes[int(rules[k, i])] for k in periods),
        truth=truth if nr else tuple(() for _ in periods),
        accuracy=result.accuracy[i]
        if result.accuracy
        else (float("nan") if accuracy is None else accuracy),
        views=tuple(views for _, views in run),
    )


def _view(result: RunResult, trace: MonitorTrace, k: int) -> View:
    modes = result.mode_names
    cand = np.flatnonzero(trace.candidates[k])
    nr = len(result.region_names)
    return View(
        observer=trace.observer,
        verdict=trace.verdicts[k],
        alone=trace.alone[k] if trace.alone else trace.verdicts[k],
        candidates=tuple(modes[m] for m in cand),
        distances=tuple(float(trace.distances[k, m]) for m in cand),
        forced=_modes(trace.forced, k, modes),
        unresolved=tuple(
            modes[m] for m in cand if trace.resolved is not None and not trace.resolved[k, m]
        ),
        own=_knowledge(trace.own, trace.own_exact, k, nr, exact_ones=True),
        agreed=_knowledge(trace.agreed, trace.known, k, nr, exact_ones=False),
    )


def _modes(flags: np.ndarray | None, k: int, modes: Sequence[str]) -> tuple[str, ...]:
    if flags is None:
        return ()
    return tuple(modes[int(m)] for m in np.flatnonzero(flags[k]))


def _knowledge(
    x: np.ndarray | None, exact: np.ndarray | None, k: int, nr: int, exact_ones: bool
) -> tuple[bool | None, ...]:
    """Bits and where they are known → True, False or None per sub-event. A lower
    approximation's 1 is always exact (it is never a false 1)."""
    if x is None or exact is None:
        return (None,) * nr
    known = exact[k] | x[k] if exact_ones else exact[k]
    return tuple(bool(b) if kn else None for b, kn in zip(x[k], known, strict=True))
