"""The scalar layer of every generated monitor (LANGUAGE.md §8): one question at a time.

A generated package binds :class:`ScalarLayer` to its own ``core`` and ``predictor`` modules and
exports the bound methods as ``events``, ``step``, ``successors`` and ``simulate``. Names are the
ruleset's, as strings. Sub-events not given are False (an empty region); states not given are 0.
In ``successors`` a sub-event may be None (unknown), and a state None (unknown), or ``state=None``
for all states unknown: the own-state conditions reading them are then unknown.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import names as _names

__all__ = ["ScalarLayer", "State", "Subevents"]

Subevents = Mapping[str, "bool | None"]
State = Mapping[str, "float | None"]


class ScalarLayer:
    """Scalar questions answered through a generated monitor's vectorised ``core``."""

    def __init__(self, core: Any, predictor: Any) -> None:
        self.core = core
        self.predictor = predictor

    def _row(self, subevents: Subevents | None) -> NDArray[np.bool_]:
        values = _names.row(subevents, self.core.REGIONS, "region", False)
        return np.array([bool(v) for v in values], dtype=bool)

    def _state(self, state: State | None) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        n = self.core.N_STATES
        if state is None:
            return np.zeros(n), np.zeros(n, dtype=bool)
        values = _names.row(state, self.core.STATES, "state", 0.0)
        known = np.array([v is not None for v in values], dtype=bool)
        return np.array([0.0 if v is None else float(v) for v in values]), known  # type: ignore[arg-type]

    def _mode(self, mode: str) -> int:
        return _names.index_of(mode, self.core.MODES, "mode")

    def events(self, subevents: Subevents, state: State, agent: str = "default") -> dict[str, bool]:
        """The events c = phi(s, q): {event: bool}."""
        core = self.core
        c = core.encode(self._row(subevents), self._state(state)[0], core.param_row(agent))
        return {name: bool(v) for name, v in zip(core.EVENTS, c, strict=True)}

    def step(self, mode: str, subevents: Subevents, state: State, agent: str = "default") -> str:
        """The next mode, delta(mode, phi(s, q))."""
        core = self.core
        q = self._state(state)[0]
        nxt = core.step(self._mode(mode), self._row(subevents), q, core.param_row(agent))
        return str(core.MODES[int(nxt)])

    def successors(
        self,
        modes: str | Iterable[str],
        subevents: Subevents,
        state: State | None,
        agent: str = "default",
    ) -> frozenset[str]:
        """The exact set of modes a target in one of ``modes`` may enter (None = unknown)."""
        core = self.core
        chosen = [modes] if isinstance(modes, str) else list(modes)
        M = np.zeros(core.N_MODES, dtype=bool)
        M[[self._mode(m) for m in chosen]] = True
        values = _names.row(subevents, core.REGIONS, "region", False)
        s_val = np.array([bool(v) for v in values], dtype=bool)
        s_known = np.array([v is not None for v in values], dtype=bool)
        q, q_known = self._state(state)
        P = core.param_row(agent)
        possible, _ = self.predictor.successors_q(M, s_val, s_known, q, q_known, P)
        return frozenset(str(core.MODES[k]) for k in np.flatnonzero(possible))

    def simulate(
        self, mode: str, state: State, agent: str = "default", substeps: int | None = None
    ) -> Any:
        """Samples of one period under ``mode``: array (substeps + 1, N_STATES)."""
        core = self.core
        steps = core.SUBSTEPS if substeps is None else substeps
        q = self._state(state)[0]
        return core.simulate(self._mode(mode), q, core.param_row(agent), steps)
