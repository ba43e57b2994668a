"""Helpers for writing pytest tests against a generated monitor, from a situation.

A :class:`Situation` is one period seen by one observer: the target (its state, the modes it may
be in, its agent type), the neighbours' positions, and the observer's pose. It answers, through
the monitor's vectorised API only, the questions of a monitor test::

    m = rulec.load_monitor("rulesets/example1.rules")
    sit = Situation(m, target_state={"x": 0, "y": 0}, modes=("Cruise",),
                    neighbours=[(100.0, -50.0)], observer=(-200.0, -100.0, 0.0))
    sit.assert_subevents(S1FR=True, S1FL=False)
    sit.assert_visible(S1FR=True, S1FL=False)
    sit.assert_successors({"Left"}, forced={"Left"})
    sit.assert_verdict("cooperative")               # the target follows the rules
    sit.assert_verdict("misbehaving", actual="Cruise")  # ... or stays in Cruise

Without an observer pose, the observer sees every region of the target (V = 1). A neighbour is
(x, y), or (x, y, heading) or (x, y, heading, altitude) where regions filter occupants by course
or height (LANGUAGE.md §3); a quantity not given is NaN: in no filter's interval, and unknown to
the observer. The target's own altitude is its pose's.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rulec.runtime.verify import VERDICTS, verdict
from rulec.testing.runner import TestOutcome, run_one, run_tests

__all__ = ["Situation", "TestOutcome", "run_one", "run_tests"]


@dataclass(frozen=True)
class Situation:
    """One observer, one target, one period (see the module docstring)."""

    monitor: Any
    target_state: Mapping[str, float]
    modes: Sequence[str] | None = None  # the modes the target may be in; default: initial
    neighbours: Sequence[tuple[float, ...]] = ()
    observer: tuple[float, ...] | None = None
    target_agent: str = "default"
    observer_agent: str = "default"
    margin: float = 0.0

    @property
    def core(self) -> Any:
        return self.monitor.core

    def _modes(self) -> list[int]:
        names = self.modes or (self.core.MODES[self.core.INITIAL_MODE],)
        return [self.core.MODES.index(m) for m in names]

    def _q(self) -> Any:
        return np.array([float(self.target_state.get(s, 0.0)) for s in self.core.STATES])

    def _p(self, agent: str) -> Any:
        return self.core.param_row(agent)

    def target_pose(self) -> Any:
        """The target's pose (3,), with the inputs of the first of its modes."""
        return self.core.pose_in_mode(self._modes()[0], self._q(), self._p(self.target_agent))

    def _named(self, row: Any) -> dict[str, bool]:
        return {r: bool(v) for r, v in zip(self.core.REGIONS, row, strict=True)}

    def _poses(self, points: Sequence[tuple[float, ...]]) -> Any:
        """Points of 2 to 4 numbers → poses (n, 4), NaN where not given."""
        out = np.full((len(points), 4), np.nan)
        for k, p in enumerate(points):
            if not 2 <= len(p) <= 4:
                raise ValueError(f"a point is (x, y[, heading[, altitude]]), not {p!r}")
            out[k, : len(p)] = p
        return out

    def _s(self) -> Any:
        xy = self._poses(self.neighbours)[None]
        mask = np.ones(xy.shape[:-1], dtype=bool)
        return self.core.subevents(
            self.target_pose()[None], xy, mask, self._p(self.target_agent)[None]
        )[0]

    def subevents(self) -> dict[str, bool]:
        """The target's true sub-events."""
        return self._named(self._s())

    def _v(self) -> Any:
        if self.observer is None:
            return np.ones(len(self.core.REGIONS), dtype=bool)
        return self.core.visibility(
            self.target_pose(),
            self._p(self.target_agent),
            self._poses([self.observer])[0],
            self._p(self.observer_agent),
            self.margin,
        )

    def visibility(self) -> dict[str, bool]:
        """V: the regions of the target the observer measures wholly."""
        return self._named(self._v())

    def knowledge(self) -> tuple[Any, Any]:
        """The observer's (value, known) of each sub-event: its lower approximation."""
        if self.observer is None:
            s = self._s()
            return s, np.ones_like(s)
        xy = self._poses([self.observer, *self.neighbours])
        seen = self.core.measurable(
            xy[0],
            self._p(self.observer_agent),
            self.target_pose(),
            self._p(self.target_agent),
            xy[None, :, :2],
        )[0]
        seen[0] = True  # the observer knows where it is
        x, exact = self.core.lower(
            self.target_pose()[None],
            self._p(self.target_agent)[None],
            self._v()[None],
            xy[None],
            seen[None],
            self.margin,
        )
        return x[0], exact[0] | x[0]

    def _successors(self) -> Any:
        m = np.zeros(len(self.core.MODES), dtype=bool)
        m[self._modes()] = True
        s_val, s_known = self.knowledge()
        q = self._q()
        return self.monitor.predictor.successors_q(
            m[None],
            s_val[None],
            s_known[None],
            q[None],
            np.ones((1, q.size), dtype=bool),
            self._p(self.target_agent)[None],
        )

    def successors(self) -> tuple[set[str], set[str]]:
        """(possible, forced) successor modes, from what the observer knows."""
        possible, forced = self._successors()
        names = self.core.MODES
        return (
            {names[k] for k in np.flatnonzero(possible[0])},
            {names[k] for k in np.flatnonzero(forced[0])},
        )

    def true_next(self) -> str:
        """δ's choice from the first of the target's modes with its true sub-events."""
        nxt = self.core.step(self._modes()[0], self._s(), self._q(), self._p(self.target_agent))
        return str(self.core.MODES[int(nxt)])

    def verdict(self, actual: str | None = None) -> str:
        """The verdict of the period if the target enters ``actual`` (default: δ's choice)."""
        mode = self.core.MODES.index(actual or self.true_next())
        p = self._p(self.target_agent)
        traj = self.core.simulate(mode, self._q(), p)
        measured = self.core.positions(mode, traj, p)
        possible, forced = self._successors()
        within, _ = self.core.verify(possible, self._q()[None], p[None], measured[None])
        return VERDICTS[int(verdict(within, forced)[0])]

    # --- assertions -----------------------------------------------------------------------------

    def _check(self, what: str, got: Mapping[str, bool], expected: Mapping[str, bool]) -> None:
        wrong = {k: got[k] for k, v in expected.items() if got[k] != v}
        assert not wrong, f"{what}: expected {dict(expected)}, got {wrong} in {self}"

    def assert_subevents(self, **expected: bool) -> None:
        """Each named region's true sub-event has the given value."""
        self._check("sub-events", self.subevents(), expected)

    def assert_visible(self, **expected: bool) -> None:
        """Each named region's visibility has the given value."""
        self._check("visibility", self.visibility(), expected)

    def assert_successors(
        self, possible: Iterable[str], forced: Iterable[str] | None = None
    ) -> None:
        """The possible (and optionally the forced) successors are exactly these."""
        got_p, got_f = self.successors()
        assert got_p == set(possible), f"successors: expected {set(possible)}, got {got_p}"
        if forced is not None:
            assert got_f == set(forced), f"forced successors: expected {set(forced)}, got {got_f}"

    def assert_verdict(self, expected: str, actual: str | None = None) -> None:
        """The period's verdict if the target enters ``actual`` (default: δ's choice)."""
        got = self.verdict(actual)
        assert got == expected, f"verdict: expected {expected}, got {got} (target enters {actual})"
