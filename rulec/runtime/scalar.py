"""The scalar layer of every generated monitor (LANGUAGE.md §8): one question at a time.

A generated package binds :class:`ScalarLayer` to its own ``core`` and ``predictor`` modules and
exports the bound methods as ``events``, ``step``, ``successors``, ``simulate``, ``verify`` and
``verdict``. Names are the
ruleset's, as strings. Sub-events not given are False (an empty region); states not given are 0.
In ``successors`` a sub-event may be None (unknown), and a state None (unknown), or ``state=None``
for all states unknown: the own-state conditions reading them are then unknown. Every question
takes the agent type ``agent`` and parameter overrides ``params`` (as a scenario's).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import names as _names
from rulec.runtime import verify as _ver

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

    def _params(self, agent: str, params: Mapping[str, float] | None) -> NDArray[np.float64]:
        row: NDArray[np.float64] = self.core.param_row(agent, dict(params or {}))
        return row

    def _mode(self, mode: str) -> int:
        return _names.index_of(mode, self.core.MODES, "mode")

    def events(
        self,
        subevents: Subevents,
        state: State,
        agent: str = "default",
        params: Mapping[str, float] | None = None,
    ) -> dict[str, bool]:
        """The events c = phi(s, q): {event: bool}."""
        core = self.core
        c = core.encode(self._row(subevents), self._state(state)[0], self._params(agent, params))
        return {name: bool(v) for name, v in zip(core.EVENTS, c, strict=True)}

    def step(
        self,
        mode: str,
        subevents: Subevents,
        state: State,
        agent: str = "default",
        params: Mapping[str, float] | None = None,
    ) -> str:
        """The next mode, delta(mode, phi(s, q))."""
        core = self.core
        q = self._state(state)[0]
        nxt = core.step(self._mode(mode), self._row(subevents), q, self._params(agent, params))
        return str(core.MODES[int(nxt)])

    def successors(
        self,
        modes: str | Iterable[str],
        subevents: Subevents,
        state: State | None,
        agent: str = "default",
        params: Mapping[str, float] | None = None,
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
        P = self._params(agent, params)
        possible, _ = self.predictor.successors_q(M, s_val, s_known, q, q_known, P)
        return frozenset(str(core.MODES[k]) for k in np.flatnonzero(possible))

    def simulate(
        self,
        mode: str,
        state: State,
        agent: str = "default",
        substeps: int | None = None,
        params: Mapping[str, float] | None = None,
    ) -> Any:
        """Samples of one period under ``mode``: array (substeps + 1, N_STATES)."""
        core = self.core
        steps = core.SUBSTEPS if substeps is None else substeps
        q = self._state(state)[0]
        return core.simulate(self._mode(mode), q, self._params(agent, params), steps)

    def verify(
        self,
        modes: str | Iterable[str],
        state: State,
        measured_path: Any,
        agent: str = "default",
        params: Mapping[str, float] | None = None,
    ) -> dict[str, float]:
        """The distance (§4.9: the ruleset's `distance`, time-aligned or Hausdorff) of each
        mode's path over one period from ``state`` (every state given) to the measured positions
        (S + 1, 2) at the period's S + 1 samples: {mode: distance}. The path is integrated with S
        substeps."""
        chosen = self._modes(modes)
        idx = np.array([self._mode(m) for m in chosen], dtype=np.int64)
        q, P = self._full_state(state), self._params(agent, params)
        d, _ = self._distances(idx, q, P, self._path(measured_path))
        return {m: float(v) for m, v in zip(chosen, d, strict=True)}

    def verdict(
        self,
        modes: str | Iterable[str],
        subevents: Subevents,
        state: State,
        measured_path: Any,
        agent: str = "default",
        params: Mapping[str, float] | None = None,
    ) -> str:
        """The verdict of one period (§4.10) on a target that may be in ``modes`` before t_k,
        whose sub-events at t_k are ``subevents`` (None = unknown, not given = False), measured
        in ``state`` (every state given, exactly) and along ``measured_path`` (S + 1, 2):
        `misbehaving` if no successor's path is within accuracy, `cooperative` if one within
        accuracy is chosen under every completion of the unknowns, else `uncertain`. Without
        noise, as the vectorised monitors decide it for σ = 0."""
        core = self.core
        M = np.zeros(core.N_MODES, dtype=bool)
        M[[self._mode(m) for m in self._modes(modes)]] = True
        values = _names.row(subevents, core.REGIONS, "region", False)
        s_val = np.array([bool(v) for v in values], dtype=bool)
        s_known = np.array([v is not None for v in values], dtype=bool)
        q, P = self._full_state(state), self._params(agent, params)
        measured = self._path(measured_path)
        known = np.ones(q.size, dtype=bool)
        possible, forced = self.predictor.successors_q(M, s_val, s_known, q, known, P)
        idx = np.flatnonzero(possible).astype(np.int64)
        acc = np.asarray(core.accuracy(P[None]), dtype=float)[0]
        within = np.zeros(core.N_MODES, dtype=bool)
        resolved = np.ones(core.N_MODES, dtype=bool)
        distance, resolved[idx] = self._distances(idx, q, P, measured)
        within[idx] = distance <= acc
        f = np.asarray(forced, dtype=bool)[None]
        code = int(_ver.verdict(within[None], f, resolved[None])[0])
        return _ver.VERDICTS[code]

    def _distances(
        self, idx: NDArray[np.int64], q: NDArray[np.float64], P: Any, measured: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Modes (C,) from state q (NS,) → the distances (C,) of their paths to ``measured``,
        and whether each was decided (C,). A mode with a set-valued law is verified against its
        reachable set (``core.verify_sets``), as the vectorised monitors do."""
        if idx.size == 0:
            return np.zeros(0), np.ones(0, dtype=bool)
        core = self.core
        Q = np.broadcast_to(q, (idx.size, q.size))
        Pn = np.broadcast_to(P, (idx.size, np.size(P)))
        samples = core.simulate(idx, Q, Pn, measured.shape[0] - 1)
        paths = np.asarray(core.positions(idx[:, None], samples, Pn[:, None, :]), dtype=float)
        compare = _ver.distance_of(_ver.distance_in(core))
        d = compare(paths, np.ascontiguousarray(np.broadcast_to(measured, paths.shape)))
        resolved = np.ones(idx.size, dtype=bool)
        sets = np.asarray(getattr(core, "SET_VALUED", np.zeros(core.N_MODES, bool)), bool)[idx]
        if np.any(sets):
            meas = np.broadcast_to(measured, (int(sets.sum()), *measured.shape))
            found = core.verify_sets(idx[sets], Q[sets], None, Pn[sets], meas)
            d[sets] = np.asarray(found.distance, dtype=float)
            resolved[sets] = np.asarray(found.resolved, dtype=bool)
        return d, resolved

    def _modes(self, modes: str | Iterable[str]) -> list[str]:
        chosen = [modes] if isinstance(modes, str) else list(modes)
        for m in chosen:
            self._mode(m)
        return chosen

    def _full_state(self, state: State) -> NDArray[np.float64]:
        """Every state, given and finite → (NS,); ValueError naming one missing."""
        values = _names.row(state, self.core.STATES, "state", None)
        out = np.full(len(values), np.nan)
        for i, (name, v) in enumerate(zip(self.core.STATES, values, strict=True)):
            if v is not None:
                out[i] = float(v)  # type: ignore[arg-type]
            if not np.isfinite(out[i]):
                raise ValueError(f"state {name!r} is {v}; verification needs every state, finite")
        return out

    def _path(self, measured_path: Any) -> NDArray[np.float64]:
        p = np.asarray(measured_path, dtype=float)
        if p.ndim != 2 or p.shape[0] < 2 or p.shape[1] != 2:
            raise ValueError(f"the measured path has shape {p.shape}; expected (S + 1, 2), S ≥ 1")
        if not np.all(np.isfinite(p)):
            raise ValueError("the measured path is not finite (NaN or infinite)")
        return p
