"""The monitors of one observer or of many: the measurements of a period → its verdicts.

:class:`Monitor` (exported as ``rulec.Monitor``) holds the monitors of a set of observers — one
robot, a whole simulated team, a ground station that measures everyone — and what they remember:
the modes each target may be in (LANGUAGE.md §4.10). A period goes through five stages, each a
method whose result is a frozen dataclass that can be inspected (docs/MONITOR.md)::

    Measurements ─observe─▶ Observations ─sense─▶ Knowledge (own) ─agree─▶ Knowledge (agreed)
        ─candidates─▶ Candidates ─predict─▶ paths ─judge─▶ PeriodVerdicts

- ``observe``: one measurement per agent, shared by all observers (a recording) → the (observer,
  target) pairs in which an observer measures a target (its sensor footprint, or a *station*
  that sees everyone wholly). A simulator whose observers each draw their own noise builds
  :class:`Observations` itself.
- ``sense``: visibility V and the observer's own lower approximation of the target's sub-events
  (§4.5–6), with the noise margin 3σ√2 of each measurement.
- ``agree``: the logical consensus per target among its observers over the links (§4.7), all
  targets in one batch: its fixed point at once (:func:`rulec.runtime.consensus.logical_consensus`),
  or round by round through a transport, every robot running the per-robot protocol
  (:mod:`rulec.runtime.protocol`): what a robot on board does, and what the simulator runs.
- ``candidates``: the exact successors (§4.8) of the modes remembered for each pair, from the
  agreed knowledge and from the observer's own alone, and the paths to predict.
- ``judge``: the predicted paths against the measured ones (§4.9, with the uncertainty box of
  :func:`rulec.runtime.verify.verify_box` where σ > 0), the verdicts (§4.10), and the memory.

``period`` does all five. Agents are named by string ids, each of an agent type of the ruleset
with optional parameter overrides (:meth:`Monitor.add`). Memory is per (observer, target) pair and
lasts while the pair is measured: a pair not measured in a period is forgotten, and measured
again it starts from every mode. In the first period judged, a target starts from the mode its
agent declares (``Agent.mode``), or from every mode (the default).

Only numpy and the runtime are imported (never the compiler or the simulator). Nothing loops over
agents or pairs in Python on the way of a period.
"""

from __future__ import annotations

import gc
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from itertools import pairwise
from time import perf_counter
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rulec.runtime import consensus as cons
from rulec.runtime import controlled as ctl
from rulec.runtime import jit, sensing
from rulec.runtime import verify as ver
from rulec.runtime import window as win
from rulec.runtime.links import CachedLinks, Links, MatrixLinks, RangeLinks, linked, pair_links
from rulec.runtime.motion import integrate_by_mode, motion_by_mode, positions_by_mode
from rulec.runtime.protocol import (
    ConsensusRounds,
    InProcessTransport,
    Protocol,
    Transport,
    run_period,
)
from rulec.runtime.spatial import neighbour_slots
from rulec.runtime.successors import Successors

__all__ = [
    "INTEGRATIONS",
    "STAGES",
    "UNDECLARED_INTEGRATION",
    "Agent",
    "Candidates",
    "Knowledge",
    "Measurements",
    "Monitor",
    "Observations",
    "PeriodVerdicts",
    "controlled_scheme",
    "integration_in",
    "stage",
]

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]
Label = Sequence[str] | Callable[[int], str] | None  # how a validation error names row i
LinksLike = Links | NDArray[np.bool_] | Iterable[tuple[str, str]] | None
STAGES = (
    "lower",
    "consensus",
    "successors",
    "prediction",
    "verification",
    "box",
    "sets",
    "window",
)
"""The stages a :class:`Monitor` times (into its ``timings``), in order."""
INTEGRATIONS = ("controlled", "reference")
"""How a monitor integrates its predictions (`integration`, LANGUAGE.md §4 item 4); a ruleset that
declares none is compiled with ``reference`` (``INTEGRATION`` of its generated core)."""
UNDECLARED_INTEGRATION = "reference"
"""The integration of a package generated before `integration` existed (its core has no
``INTEGRATION``): the reference RK4 it was compiled with, so that its verdicts stay as they were."""
KEY = 1 << 31  # memory key of a pair: target code · KEY + observer code (rows' order)
BLOCK = 4096
"""Rows of pairs per block of the consensus computed at once (its arrays stay in cache)."""


@contextmanager
def stage(timings: dict[str, float] | None, name: str) -> Iterator[None]:
    """Add the wall time of the block to ``timings[name]`` (nothing if timings is None)."""
    if timings is None:
        yield
        return
    t0 = perf_counter()
    yield
    timings[name] = timings.get(name, 0.0) + perf_counter() - t0


@contextmanager
def _collector_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector while many small tuples are made that form no
    cycle (a target's rounds): their allocations would trigger collections that traverse the
    whole heap (40 of the 45 ms of the consensus's rounds at N = 10,000)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


# --- inputs ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Agent:
    """What a monitor knows of an agent before measuring it: its agent type of the ruleset,
    parameter overrides (as in a scenario's ``params``), and the mode observers know it is in
    before the first period (None: any mode)."""

    type: str = "default"
    params: Mapping[str, float] = field(default_factory=dict)
    mode: str | None = None


@dataclass(frozen=True)
class Measurements:
    """One measurement per agent in period k, shared by every observer (a recording).

    ``ids`` (N,) the agents measured; ``pose`` (N, POSE_COLUMNS) each one's x, y, heading
    (radians, the heading of the ruleset's `pose`) and, if the pose has one, altitude at t_k;
    ``state`` (N, NS) its state at t_k in the ruleset's ``STATES`` order, or a mapping state
    name → (N,) values (every state must be given; the position states are the measured
    position); ``path`` (N, S + 1, 2) its measured positions at
    the S + 1 samples t_k + iT/S of the period, i = 0 … S (``path[:, 0]`` is normally
    ``pose[:, :2]``); ``sigma`` (N,) or one number: the standard deviation of each measured
    position on each axis (0: exact). Everything must be finite.
    """

    k: int
    t: float
    ids: Sequence[str]
    pose: ArrayLike
    state: ArrayLike | Mapping[str, ArrayLike]
    path: ArrayLike
    sigma: ArrayLike = 0.0

    def __post_init__(self) -> None:
        ids = _ids(self.ids, "Measurements.ids")
        n = len(ids)
        _set(self, "ids", ids)
        _set(self, "k", _period(self.k))
        _set(self, "t", _finite_number(self.t, "Measurements.t"))
        width = _pose_width(self.pose, n, "Measurements.pose")
        _set(self, "pose", _array(self.pose, (n, width), "Measurements.pose", ids))
        path = np.asarray(self.path, dtype=float)
        if path.ndim != 3 or path.shape[0] != n or path.shape[1] < 2 or path.shape[2] != 2:
            raise ValueError(
                f"Measurements.path has shape {path.shape}; expected ({n}, S + 1, 2) with S ≥ 1"
            )
        _set(self, "path", _array(path, path.shape, "Measurements.path", ids))
        _set(self, "sigma", _sigma(self.sigma, n, "Measurements.sigma", ids))
        if not isinstance(self.state, Mapping):
            state = np.asarray(self.state, dtype=float)
            if state.ndim != 2 or state.shape[0] != n:
                raise ValueError(f"Measurements.state has shape {state.shape}; expected ({n}, NS)")
            _set(self, "state", _array(state, state.shape, "Measurements.state", ids))


@dataclass(frozen=True)
class Observations:
    """What every observer measured of every target it measures in period k, one row per
    (observer, target) pair — the general form of a period's input, in which each observer may
    have its own measurement of each agent (a simulator draws its own noise for each).

    ``ids`` (N,) name the agents and observers of the period; ``observer``, ``target`` (B,) index
    them. Per pair, the target as the observer measured it: ``pose`` (B, D) (D = POSE_COLUMNS:
    x, y, heading[, altitude]), ``state`` (B, NS),
    ``sigma`` (B,) and, once known, ``path`` (B, S + 1, 2) (it may be given to ``judge`` instead);
    ``observer_pose`` (B, D): where the observer is, and ``observer_sigma`` (B,) the σ of that
    position (default 0: it knows itself exactly; its footprint's placement error is then added
    to the margin of V); ``wholly`` (B,): pairs whose observer sees all of the target's regions (a
    station; default none). ``seen_pair``, ``seen_pose``, ``seen_sigma`` (E,): the agents other
    than the target that the pair's observer measured around it, the observer itself included —
    their pair, measured position (E, 2) or pose (E, 3 or 4: what region filters read; NaN: not
    measured) at t_k, and σ of the position; the lower approximation is made of them.
    ``seen_outside`` (E,) (default none): entries *not* measured by the observer, which may
    nevertheless be where it sees wholly (an agent measured just outside a footprint whose true
    position is inside it): a region such an entry may be in is not exact. ``finite`` (default
    True): refuse values that are not finite; a simulator whose arithmetic may overflow (IEEE: a
    law past the float range gives inf or NaN) passes False, and such values are then judged as
    the arithmetic says. ``substeps``: S
    (default: from ``path``, else the ruleset's ``SUBSTEPS``).

    Rows are sorted by target, then observer (the constructor sorts them); a pair appears once,
    and an observer never judges itself.
    """

    k: int
    t: float
    ids: Sequence[str]
    observer: ArrayLike
    target: ArrayLike
    pose: ArrayLike
    state: ArrayLike
    sigma: ArrayLike
    observer_pose: ArrayLike
    seen_pair: ArrayLike
    seen_pose: ArrayLike
    seen_sigma: ArrayLike
    path: ArrayLike | None = None
    wholly: ArrayLike | None = None
    substeps: int | None = None
    observer_sigma: ArrayLike | None = None
    seen_outside: ArrayLike | None = None
    finite: bool = True

    def __post_init__(self) -> None:
        ids = _ids(self.ids, "Observations.ids")
        _set(self, "ids", ids)
        _set(self, "k", _period(self.k))
        _set(self, "t", _finite_number(self.t, "Observations.t"))
        obs = _indices(self.observer, len(ids), "Observations.observer")
        tgt = _indices(self.target, len(ids), "Observations.target")
        b = obs.size
        if tgt.size != b:
            raise ValueError(f"Observations.target has {tgt.size} rows, observer {b}")
        wholly = np.zeros(b, dtype=bool) if self.wholly is None else np.asarray(self.wholly)
        if wholly.shape != (b,) or wholly.dtype != bool:
            raise ValueError(f"Observations.wholly must be {b} booleans, one per pair")

        def names(i: int) -> str:
            return f"the pair {ids[obs[i]]!r} → {ids[tgt[i]]!r}"

        own = np.asarray(self.observer_pose, dtype=float)
        d = _pose_width(self.pose, b, "Observations.pose")
        if own.shape != (b, d):
            raise ValueError(
                f"Observations.observer_pose has shape {own.shape}; expected ({b}, {d})"
            )
        some = np.flatnonzero(~wholly)
        if self.finite:
            _finite(own[some], "Observations.observer_pose", lambda i: names(int(some[i])))
        state = np.asarray(self.state, dtype=float)
        if state.ndim != 2 or state.shape[0] != b:
            raise ValueError(f"Observations.state has shape {state.shape}; expected ({b}, NS)")
        pair = _indices(self.seen_pair, b, "Observations.seen_pair")
        e = pair.size
        columns: dict[str, Any] = {
            "observer": obs,
            "target": tgt,
            "pose": _array(self.pose, (b, d), "Observations.pose", names, self.finite),
            "state": _array(state, state.shape, "Observations.state", names, self.finite),
            "sigma": _sigma(self.sigma, b, "Observations.sigma", names),
            "observer_pose": own,
            "wholly": wholly,
            "observer_sigma": _sigma(
                0.0 if self.observer_sigma is None else self.observer_sigma,
                b,
                "Observations.observer_sigma",
                names,
            ),
        }
        if self.path is not None:
            path = np.asarray(self.path, dtype=float)
            if path.ndim != 3 or path.shape[0] != b or path.shape[1] < 2 or path.shape[2] != 2:
                raise ValueError(
                    f"Observations.path has shape {path.shape}; expected ({b}, S + 1, 2), S ≥ 1"
                )
            columns["path"] = _array(path, path.shape, "Observations.path", names, self.finite)
        seen = {
            "seen_pair": pair,
            "seen_pose": _seen_poses(self.seen_pose, e, self.finite),
            "seen_sigma": _sigma(self.seen_sigma, e, "Observations.seen_sigma", None),
            "seen_outside": _flags(self.seen_outside, e, "Observations.seen_outside"),
        }
        if np.any(obs == tgt):
            i = int(np.flatnonzero(obs == tgt)[0])
            raise ValueError(
                f"Observations: {ids[obs[i]]!r} observes itself; it never judges itself"
            )
        for key, value in _sort_pairs(obs, tgt, ids, columns, seen).items():
            _set(self, key, value)
        steps = self.substeps
        if self.path is not None:
            s = int(np.asarray(self.path).shape[1]) - 1
            if steps is not None and steps != s:
                raise ValueError(
                    f"Observations.substeps is {steps} but the path has {s + 1} samples"
                )
            steps = s
        if steps is not None and (not isinstance(steps, int) or steps < 1):
            raise ValueError(f"Observations.substeps must be a whole number ≥ 1, not {steps!r}")
        _set(self, "substeps", steps)


# --- intermediate results ----------------------------------------------------------------------


@dataclass(frozen=True)
class Knowledge:
    """What each pair's observer knows of its target's sub-events (B, NR): ``x`` and ``exact``,
    its own lower approximation and where it is exact (§4.6), ``visible`` its V (§4.5), and after
    ``agree`` the consensus result ``agreed`` and ``known`` (before it, the own ones) and
    ``rounds``: target index → (rounds, diameter, optimal rounds) (-1 where not recorded)."""

    observations: Observations
    codes: Int  # (N,) the ids' registry codes
    P: Float  # (N, NP) the ids' parameter rows
    x: Bool
    exact: Bool
    visible: Bool
    agreed: Bool
    known: Bool
    rounds: dict[int, tuple[int, int, int]] = field(default_factory=dict)


@dataclass(frozen=True)
class Candidates:
    """The modes each pair's target may be in, before verification: ``previous`` (B, NM), the
    modes remembered; ``team`` and ``alone``, (possible, forced) (B, NM) from the agreed and from
    the own knowledge (§4.8); ``rows``, ``modes`` (C,): the candidate paths to predict (the modes
    possible alone and after consensus, or only after consensus if predictions are not kept)."""

    knowledge: Knowledge
    previous: Bool
    alone: tuple[Bool, Bool]
    team: tuple[Bool, Bool]
    rows: Int
    modes: Int
    keys: Int  # (B,) memory keys of the pairs
    # (B, NX) the own-state conditions at the measured states and where they are known
    conditions: tuple[Bool, Bool] | None = None

    @property
    def observations(self) -> Observations:
        return self.knowledge.observations

    @property
    def target_params(self) -> Float:
        """(B, NP) the parameter rows of the pairs' targets."""
        kn = self.knowledge
        out: Float = kn.P[kn.observations.target]  # type: ignore[index]
        return out

    def params_of(self, rows: Int) -> Float:
        """(R, NP) the parameter rows of the targets of the pairs ``rows`` (R,): target_params[rows]
        in one gather."""
        kn = self.knowledge
        out: Float = kn.P[_int(kn.observations.target)[rows]]
        return out


@dataclass(frozen=True)
class PeriodVerdicts:
    """The monitors' conclusions of one period, one row per measured pair (sorted by target,
    then observer); ``observer`` and ``target`` index ``ids``."""

    observer: Int  # (B,)
    target: Int  # (B,)
    verdict: Int  # (B,) codes of rulec.runtime.verify (VERDICTS names them)
    alone: Int  # (B,) the verdict from the observer's own knowledge
    candidates: Bool  # (B, NM) possible after consensus
    distances: Float  # (B, NM), inf where not a candidate
    agreed: Bool  # (B, NR) sub-events after consensus
    known: Bool  # (B, NR)
    predicted: Float | None  # (B, NM, S + 1, 2), NaN where not predicted
    measured: Float  # (B, S + 1, 2)
    rounds: dict[int, tuple[int, int, int]]  # target → (rounds, diameter, optimal)
    # (B, NM): False where a candidate is within accuracy only because the prediction from the
    # measurement's uncertainty box could not be resolved (rulec.runtime.verify.verify_box)
    resolved: Bool | None = None
    ids: tuple[str, ...] = ()
    k: int = 0
    # (B, NR): each pair's own lower approximation and where it is exact, before consensus
    own: Bool | None = None
    own_exact: Bool | None = None
    forced: Bool | None = None  # (B, NM) modes forced after consensus (§4.8)
    # Verification over a window (rulec.runtime.window), where the window covers 2 periods or
    # more: (B,) no sequence of modes the rules allow explains one of the windows ending in
    # period k; the verdict of period k verified alone (window 1); the largest over the pair's
    # anchors of the distance of their best hypothesis; the hypotheses kept.
    window: Bool | None = None
    single: Int | None = None
    window_distance: Float | None = None
    hypotheses: Int | None = None

    def row(self, observer: str, target: str) -> int | None:
        """The row of the pair (observer, target), None if the observer did not measure it."""
        try:
            o, t = self.ids.index(observer), self.ids.index(target)
        except ValueError:
            return None
        hit = np.flatnonzero((self.observer == o) & (self.target == t))
        return int(hit[0]) if hit.size else None

    def verdict_of(self, observer: str, target: str) -> str:
        """`cooperative`, `uncertain` or `misbehaving`; `unobserved` if not measured."""
        r = self.row(observer, target)
        return "unobserved" if r is None else ver.VERDICTS[int(self.verdict[r])]


# --- the monitor -------------------------------------------------------------------------------


class Monitor:
    """The monitors of a set of observers over a generated monitor package (``rulec.load_monitor``).

    ``agents``: id → :class:`Agent` (or an agent type name); more with :meth:`add` and
    :meth:`add_station`. ``position_states``: the indices of the states that are the pose's x and
    y, if they are (then σ > 0 is verified from the uncertainty box and own-state conditions on
    the position are decided at its corners); ``decidable``: per own-state condition
    (``core.CONDITIONS``), whether the corner test decides it (an affine reading of the
    position); ``rulec.monitor`` computes both from the ruleset. ``window``: the periods verified
    together (LANGUAGE.md §4.9; default the ruleset's ``window``, 1 for a package without one);
    ``distance``: ``"aligned"`` or ``"hausdorff"`` (default the ruleset's ``distance``, itself
    ``"aligned"`` unless declared; ``"hausdorff"`` for a package generated before the setting
    existed, :data:`~rulec.runtime.verify.UNDECLARED`); ``integration``: ``"controlled"`` or
    ``"reference"`` (default the ruleset's ``integration``, itself ``"reference"`` unless
    declared; ``"reference"`` for a package generated before the setting existed,
    :data:`UNDECLARED_INTEGRATION`); the controlled scheme applies where the pose's x and y are
    states (``position_states``) and the window is 1, the reference RK4 elsewhere.
    ``keep_predictions``: predict every mode possible alone and keep the paths in the verdicts;
    ``record_bounds``: compute each consensus's diameter and optimal rounds; ``timings``: a dict
    that accumulates the seconds of each of :data:`STAGES`.
    """

    def __init__(
        self,
        package: Any,
        agents: Mapping[str, Agent | str] | None = None,
        *,
        position_states: tuple[int, int] | None = None,
        decidable: Sequence[bool] | None = None,
        window: int | None = None,
        distance: str | None = None,
        integration: str | None = None,
        keep_predictions: bool = True,
        record_bounds: bool = True,
        timings: dict[str, float] | None = None,
    ) -> None:
        self.core, self.predictor = package.core, package.predictor
        ns, nx = len(self.core.STATES), len(self.core.CONDITIONS)
        if position_states is not None and not (
            len(position_states) == 2 and all(0 <= int(i) < ns for i in position_states)
        ):
            raise ValueError(f"position_states must be two state indices < {ns}")
        if decidable is not None and len(decidable) != nx:
            raise ValueError(
                f"decidable needs one entry per condition ({nx}), not {len(decidable)}"
            )
        self.position_states = position_states
        size = int(getattr(self.core, "WINDOW", 1)) if window is None else window
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise ValueError(f"window must be a whole number ≥ 1, not {window!r}")
        self.distance = ver.distance_in(self.core) if distance is None else distance
        self._compare = ver.distance_of(self.distance)
        self.integration = integration_in(self.core) if integration is None else integration
        if self.integration not in INTEGRATIONS:
            raise ValueError(
                f"unknown integration {self.integration!r}; expected one of {INTEGRATIONS}"
            )
        self.window = (
            None if size == 1 else win.Window(self.core, size, self._compare, position_states)
        )
        self.decidable = None if decidable is None else tuple(bool(d) for d in decidable)
        self.keep_predictions = keep_predictions
        self.record_bounds = record_bounds
        self.timings = timings
        self._index: dict[str, int] = {}
        self._rows: list[Float] = []
        self._starts: list[Bool] = []
        self._stations: list[bool] = []
        self._tables: tuple[Float, Bool, Bool] | None = None
        self._reaches: tuple[float, float] | None = None
        self._last: tuple[tuple[str, ...], Int] | None = None
        self.keys: Int = np.zeros(0, dtype=np.int64)
        self.memory: Bool = np.zeros((0, len(self.core.MODES)), dtype=bool)
        self.judged = 0  # periods judged so far
        self._successors = Successors(
            self.predictor, len(self.core.MODES), len(self.core.REGIONS), nx
        )
        for name, agent in (agents or {}).items():
            a = Agent(agent) if isinstance(agent, str) else agent
            self.add(name, a.type, a.params, a.mode)

    # --- agents --------------------------------------------------------------------------------

    def add(
        self,
        id: str,
        type: str = "default",
        params: Mapping[str, float] | None = None,
        mode: str | None = None,
    ) -> None:
        """Register an agent: its agent type, parameter overrides (``core.param_row``; their
        ``require``s are the caller's to check) and the mode known before the first period
        (None: any mode). ValueError for an id already there, an unknown type, parameter or mode."""
        self._new_id(id)
        core = self.core
        row = np.asarray(core.param_row(type, dict(params or {})), dtype=float)
        start = np.ones(len(core.MODES), dtype=bool)
        if mode is not None:
            start[:] = False
            start[self._mode_index(mode)] = True
        for what, values in (
            ("period", core.period(row[None])),
            ("accuracy", core.accuracy(row[None])),
        ):
            v = float(np.asarray(values)[0])
            if not (np.isfinite(v) and v > 0):
                raise ValueError(
                    f"agent {id!r}: its {what} is {v:g}; it must be positive and finite"
                )
        self._register(id, row, start, False)

    def add_station(self, id: str) -> None:
        """Register a station: an observer that sees every target wholly (all regions visible)
        and never takes part in a consensus. It is not a target and has no agent type."""
        self._new_id(id)
        nan = np.full(len(self.core.PARAM_NAMES), np.nan)
        self._register(id, nan, np.ones(len(self.core.MODES), dtype=bool), True)

    @property
    def ids(self) -> tuple[str, ...]:
        """The registered ids, in order of registration."""
        return tuple(self._index)

    def remembered(self, observer: str, target: str) -> frozenset[str] | None:
        """The modes the observer remembers the target may be in after the last period judged
        (None: the pair was not measured in it)."""
        if observer not in self._index or target not in self._index:
            return None
        key = self._index[target] * KEY + self._index[observer]
        at = int(np.searchsorted(self.keys, key))
        if at >= self.keys.size or self.keys[at] != key:
            return None
        return frozenset(str(self.core.MODES[m]) for m in np.flatnonzero(self.memory[at]))

    # --- the stages ----------------------------------------------------------------------------

    def period(
        self,
        data: Measurements | Observations,
        links: LinksLike = None,
        *,
        observers: Sequence[str] | None = None,
        station: str | None = None,
    ) -> PeriodVerdicts:
        """One period, every stage: measurements (with :meth:`observe`'s ``observers`` and
        ``station``) or observations, and the links among the observers (see :meth:`agree`) →
        the verdicts of every measured pair."""
        obs = data if isinstance(data, Observations) else self.observe(data, observers, station)
        if obs.path is None:
            raise ValueError("Observations.path is needed to judge the period")
        return self.judge(self.candidates(self.agree(self.sense(obs), links)))

    def observe(
        self,
        meas: Measurements,
        observers: Sequence[str] | None = None,
        station: str | None = None,
    ) -> Observations:
        """Shared measurements → the pairs of the period. Every agent in ``observers`` (None: every
        agent measured) observes the targets in its sensor footprint (with a `table`, those in
        one of whose regions it is) as placed at the measured poses; a ``station`` (registered
        with :meth:`add_station`) observes every agent wholly."""
        codes = self._codes(meas.ids)
        P, _, is_station = self._arrays()
        if np.any(is_station[codes]):
            name = meas.ids[int(np.flatnonzero(is_station[codes])[0])]
            raise ValueError(f"Measurements: {name!r} is a station, not an agent to measure")
        state = self._state_matrix(meas)
        P = P[codes]
        pose = np.asarray(meas.pose, dtype=float)
        self._check_pose(pose, "Measurements.pose")
        sigma = np.asarray(meas.sigma, dtype=float)
        n = len(meas.ids)
        radius = self._reach()[1] + 2 * float(np.max(sensing.margin(sigma), initial=0.0))
        parts = []
        if observers is None or len(observers):
            mask = None if observers is None else self._members(meas.ids, observers)
            obs, tgt = sensing.pairs(self.core, pose, P, self._reach()[0], mask)
            row, _, other, _, seen = sensing.around(
                self.core, pose, P, obs, tgt, radius, unseen=True
            )
            parts.append((obs, tgt, pose[obs], row, other, False, ~seen, sigma[obs]))
        ids = meas.ids
        if station is not None:
            if station not in self._index or not is_station[self._index[station]]:
                raise ValueError(f"unknown station {station!r}; register it with add_station")
            slots, near = neighbour_slots(pose[:, :2], radius)
            row, slot = np.nonzero(near)
            tgt = np.arange(n)
            nan = np.full((n, pose.shape[1]), np.nan)
            outside = np.zeros(row.size, dtype=bool)
            parts.append((np.full(n, n), tgt, nan, row, slots[row, slot], True, outside, sigma))
            ids = (*ids, station)
        offsets = np.cumsum([0] + [p[0].size for p in parts])
        obs, tgt, own = (np.concatenate([p[i] for p in parts]) for i in range(3))
        row = np.concatenate([p[3] + off for p, off in zip(parts, offsets, strict=False)])
        other = np.concatenate([p[4] for p in parts])
        wholly = np.concatenate([np.full(p[0].size, p[5]) for p in parts])
        outside = np.concatenate([p[6] for p in parts])
        own_sigma = np.concatenate([p[7] for p in parts])
        return Observations(
            k=meas.k,
            t=meas.t,
            ids=ids,
            observer=obs,
            target=tgt,
            pose=pose[tgt],
            state=state[tgt],
            sigma=sigma[tgt],
            observer_pose=own,
            seen_pair=row,
            seen_pose=pose[other],
            seen_sigma=sigma[other],
            path=np.asarray(meas.path, dtype=float)[tgt],
            wholly=wholly,
            observer_sigma=own_sigma,
            seen_outside=outside,
        )

    def sense(self, obs: Observations) -> Knowledge:
        """Observations → each pair's visibility and own lower approximation (§4.5–6), exact
        where V holds and no measured agent is within its margin plus the target's of a region's
        boundary."""
        with stage(self.timings, "lower"):
            codes = self._codes(obs.ids)
            P_all, _, is_station = self._arrays()
            P = P_all[codes]
            tgt, own = _int(obs.target), _int(obs.observer)
            if np.any(is_station[codes[tgt]]):
                raise ValueError("Observations: a station is never a target")
            ns = len(self.core.STATES)
            if _float(obs.state).shape[1] != ns:
                raise ValueError(
                    f"Observations.state has {_float(obs.state).shape[1]} columns; the ruleset "
                    f"has {ns} states {tuple(self.core.STATES)}"
                )
            pose, Pt, m = _float(obs.pose), P[tgt], sensing.margin(_float(obs.sigma))
            self._check_pose(pose, "Observations.pose")
            V = self._visibility(obs, P, is_station[codes[own]], m)
            pair, xy = _int(obs.seen_pair), _float(obs.seen_pose)
            seen_m = m[pair] + sensing.margin(_float(obs.seen_sigma))
            outside = np.asarray(obs.seen_outside, dtype=bool)
            if np.any(outside):
                inside = ~outside
                x, exact = sensing.lower(
                    self.core, pose, Pt, V, pair[inside], xy[inside], seen_m[inside], (P, tgt)
                )
                exact &= ~sensing.possibly_in(
                    self.core, pose, Pt, V.shape, pair[outside], xy[outside], seen_m[outside]
                )
            else:
                x, exact = sensing.lower(self.core, pose, Pt, V, pair, xy, seen_m, (P, tgt))
        return Knowledge(obs, codes, P, x, exact, V, x, exact)

    def _check_pose(self, pose: Float, what: str) -> None:
        width = int(getattr(self.core, "POSE_COLUMNS", 3))
        if pose.shape[1] != width:
            names = "x, y, heading" + (", altitude" if width == 4 else "")
            raise ValueError(
                f"{what} has {pose.shape[1]} columns; the ruleset's pose has {width} ({names})"
            )

    def _visibility(self, obs: Observations, P: Float, station: Bool, m: Float) -> Bool:
        """V (B, NR): with the margin of the target's and the observer's position errors; all
        regions for a pair seen wholly."""
        tgt, own, pose = _int(obs.target), _int(obs.observer), _float(obs.pose)
        own_pose = _float(obs.observer_pose)
        own_sigma = np.asarray(obs.observer_sigma, dtype=float)
        if np.any(own_sigma > 0):
            m = m + sensing.margin(own_sigma)
        wholly = np.asarray(obs.wholly, dtype=bool) | station
        V = np.ones((tgt.size, len(self.core.REGIONS)), dtype=bool)
        some = np.flatnonzero(~wholly)
        V[some] = sensing.visibility(self.core, pose, own_pose, P, tgt, own, m, some)
        return V

    def agree(
        self,
        kn: Knowledge,
        links: LinksLike = None,
        *,
        transport: Transport | None = None,
        protocol: ConsensusRounds | None = None,
        robots: Sequence[str] | None = None,
        team_size: int | None = None,
    ) -> Knowledge:
        """Own knowledge → agreed knowledge: per target, the logical consensus among the
        observers that measure it (§4.7), all targets in one batch.

        ``links`` among the period's ids: a :class:`~rulec.runtime.links.Links`, a dense (N, N)
        boolean adjacency, pairs of ids, or None (no links: each observer keeps its own
        knowledge). Stations take part in no consensus.

        Without a ``transport`` the fixed point is computed at once
        (:func:`rulec.runtime.consensus.logical_consensus`). With one, every robot runs the
        per-robot protocol (:class:`rulec.runtime.protocol.Protocol`, or the one given, whose
        ``counts`` then tell what was dropped) over it: ``robots``, the ids run in this process
        (default: every registered agent of the period), ``team_size`` bounds the rounds
        (default: the number of registered agents). Over the in-process transport (every bundle
        delivered in the round it is sent) on the same links, with the defaults, the protocol's
        outcome is computed directly, as the fixed point it reaches
        (:func:`rulec.runtime.consensus.consensus_on_links`): the same knowledge and rounds
        (tests/test_runtime_protocol.py); give ``protocol=Protocol(κ)`` to run it round by
        round."""
        with stage(self.timings, "consensus"):
            resolved = self._links(kn.observations.ids, links)
            if transport is None:
                return self._agree(kn, resolved)
            plain = protocol is None and robots is None and team_size is None
            if plain and type(transport) is InProcessTransport and transport.links is resolved:
                return self._agree_in_process(kn, resolved)
            return self._agree_by(kn, resolved, transport, protocol, robots, team_size)

    def candidates(self, kn: Knowledge) -> Candidates:
        """Knowledge → the successors (§4.8) of the modes remembered for each pair, from the
        agreed knowledge and from the own one alone, at the target's measured state (an
        own-state condition the noise can flip is unknown), and the paths to predict."""
        with stage(self.timings, "successors"):
            obs = kn.observations
            tgt, own = _int(obs.target), _int(obs.observer)
            x_val, x_known = self._conditions(_float(obs.state), kn.P, tgt, _float(obs.sigma))
            prev, keys = self._remember(kn.codes[own], kn.codes[tgt])
            # A measured 1 is exact too (a lower approximation is never a false 1).
            alone = self._successors(prev, kn.x, kn.exact | kn.x, x_val, x_known)
            team = self._successors(prev, kn.agreed, kn.known, x_val, x_known)
            chosen = alone[0] if self.keep_predictions else alone[0] & team[0]
            rows, modes = np.nonzero(chosen)
        return Candidates(kn, prev, alone, team, rows, modes, keys, (x_val, x_known))

    def predict(self, cand: Candidates, rows: Int | None = None, modes: Int | None = None) -> Float:
        """Candidates (rows, modes) (C,) (default: ``cand.rows``, ``cand.modes``) → their
        predicted paths (C, S + 1, 2) from the targets' measured states, as the monitor judges
        them (:meth:`predict_with_errors` gives their errors too)."""
        return self.predict_with_errors(cand, rows, modes)[0]

    def predict_with_errors(
        self, cand: Candidates, rows: Int | None = None, modes: Int | None = None
    ) -> tuple[Float, Float]:
        """:meth:`predict` → the paths (C, S + 1, 2) and their errors ε (C,): each path is within
        ε of the reference RK4's (sample by sample; LANGUAGE.md §4 item 4), 0 where the
        reference scheme integrated it. ``judge(cand, paths, errors=errors)`` judges them so."""
        rows = cand.rows if rows is None else rows
        modes = cand.modes if modes is None else modes
        paths, _, errors = self._predict(cand, rows, modes)
        return paths, errors

    def _predict(self, cand: Candidates, rows: Int, modes: Int) -> tuple[Float, Float, Float]:
        """Candidates (rows, modes) (C,) → their predicted paths (C, S + 1, 2), the states at
        the period's end (C, NS) and the paths' errors (C,)."""
        obs = cand.observations
        Pc = cand.params_of(rows)
        return self._motion(modes, _float(obs.state)[rows], Pc, self._steps(obs))

    def controlled(self, steps: int) -> bool:
        """Whether predictions over ``steps`` substeps take the controlled scheme
        (:func:`controlled_scheme`)."""
        size = 1 if self.window is None else self.window.size
        return controlled_scheme(self.integration, size, self.position_states, steps)

    def _motion(self, modes: Int, Q: Float, P: Float, steps: int) -> tuple[Float, Float, Float]:
        """Modes (C,), states (C, NS), params (C, NP) → the paths (C, S + 1, 2), the states at
        the period's end (C, NS) and the paths' errors (C,) (zeros under the reference)."""
        if self.controlled(steps) and modes.size:
            assert self.position_states is not None
            paths, errors, ends = ctl.controlled_by_mode(
                self.core, modes, Q, P, steps, self.position_states
            )
            return _float(paths), _float(ends), _float(errors)
        samples = integrate_by_mode(self.core, modes, Q, P, steps)
        paths = positions_by_mode(self.core, modes, samples, P, self.position_states)
        return paths, samples[:, -1], np.zeros(modes.size)

    def judge(
        self,
        cand: Candidates,
        paths: Float | None = None,
        measured: ArrayLike | None = None,
        ends: ArrayLike | None = None,
        errors: ArrayLike | None = None,
    ) -> PeriodVerdicts:
        """Candidates, the paths (C, S + 1, 2) of ``cand.rows``/``cand.modes`` (default: predicted
        here) and the measured paths (B, S + 1, 2) (default: the observations') → the verdicts
        (§4.9–10); the candidates within accuracy are remembered for the next period. ``ends``
        (C, NS): the states at the period's end of the predictions ``paths``, if known (with
        ``paths`` None, predicted here); a window reuses them rather than integrating again.
        ``errors`` (C,): the errors ε of the given ``paths`` (:meth:`predict_with_errors`;
        default 0): a path's judged distance is max(d − ε, 0), a lower bound of the distance of
        the reference path (LANGUAGE.md §9, *The judged distance of a controlled prediction*).
        A monitor of the controlled scheme given paths needs their errors (ValueError): its own
        predictions judged as if exact could be judged farther than their reference paths.

        The verdict alone needs the paths of the modes possible alone but not after consensus
        only where they can change it (:meth:`_needed`); those are predicted here."""
        obs = cand.observations
        meas = self._measured(obs, measured)
        if paths is None:
            with stage(self.timings, "prediction"):
                paths, ends, errors = self._predict(cand, cand.rows, cand.modes)
        elif errors is None and self.controlled(self._steps(obs)):
            raise ValueError(
                "judge: this monitor predicts by the controlled integration; give the errors of "
                "the paths (predict_with_errors), or zeros for paths of the reference RK4"
            )
        if paths.shape != (cand.rows.size, *meas.shape[1:]):
            raise ValueError(
                f"judge: paths have shape {paths.shape}; "
                f"expected {(cand.rows.size, *meas.shape[1:])}"
            )
        err = None if errors is None else _errors(errors, cand.rows.size)
        rows, modes = cand.rows, cand.modes
        with stage(self.timings, "verification"):
            distances = np.full(cand.alone[0].shape, np.inf)
            resolved = np.ones(distances.shape, dtype=bool)
            distances[rows, modes] = _judged(self._compare(paths, meas, rows), err)
            centre = distances.copy()
        self._sets(cand, rows, modes, meas, distances, resolved)
        self._box(cand, rows, modes, paths, err, meas, distances, resolved)
        with stage(self.timings, "verification"):
            more_rows, more_modes = np.nonzero(self._needed(cand, distances, resolved))
        if more_rows.size:
            with stage(self.timings, "prediction"):
                more, _, more_err = self._predict(cand, more_rows, more_modes)
            with stage(self.timings, "verification"):
                more_d = _judged(self._compare(more, meas, more_rows), more_err)
                distances[more_rows, more_modes] = more_d
                centre[more_rows, more_modes] = more_d
            self._sets(cand, more_rows, more_modes, meas, distances, resolved)
            self._box(cand, more_rows, more_modes, more, more_err, meas, distances, resolved)
        found = None
        if self.window is not None:
            with stage(self.timings, "window"):
                found = self._window(cand, distances, centre, resolved, meas, paths, ends)
        with stage(self.timings, "verification"):
            return self._verdicts(cand, distances, resolved, meas, paths, found)

    def records(self, v: PeriodVerdicts) -> list[dict[str, Any]]:
        """The verdicts of a period by name, one dict per pair: observer, target, verdict,
        verdict_alone, candidates, distances {mode: m}, agreed {region: bool or None}."""
        core = self.core
        out = []
        for r in range(v.observer.size):
            cand = np.flatnonzero(v.candidates[r])
            out.append(
                {
                    "observer": v.ids[int(v.observer[r])],
                    "target": v.ids[int(v.target[r])],
                    "verdict": ver.VERDICTS[int(v.verdict[r])],
                    "verdict_alone": ver.VERDICTS[int(v.alone[r])],
                    "candidates": [str(core.MODES[m]) for m in cand],
                    "distances": {str(core.MODES[m]): float(v.distances[r, m]) for m in cand},
                    "agreed": {
                        str(name): (bool(v.agreed[r, j]) if v.known[r, j] else None)
                        for j, name in enumerate(core.REGIONS)
                    },
                }
            )
        return out

    # --- consensus -----------------------------------------------------------------------------

    def _links(self, ids: Sequence[str], links: LinksLike) -> Links | None:
        if links is None:
            return None
        if isinstance(links, np.ndarray):
            n = len(ids)
            if links.shape != (n, n):
                raise ValueError(
                    f"links: the adjacency has shape {links.shape}; expected ({n}, {n})"
                )
            return MatrixLinks(np.asarray(links, dtype=bool))
        if hasattr(links, "among"):
            return cast(Links, links)
        return pair_links(ids, cast(Iterable[tuple[str, str]], links))

    def _groups(
        self, kn: Knowledge, links: Links | None
    ) -> tuple[Int, Int, Int, Int, Bool, Bool, Bool]:
        """The pairs grouped by target: (targets (T,), count (T,), row, slot (B,), X, V
        (T, W, NR), adjacency among each group's observers (T, W, W); stations in none)."""
        obs = kn.observations
        own, tgt = _int(obs.observer), _int(obs.target)
        targets, start, count = np.unique(tgt, return_index=True, return_counts=True)
        width = int(count.max())
        slot = np.arange(own.size) - np.repeat(start, count)
        row = np.repeat(np.arange(targets.size), count)
        nr = kn.x.shape[1]
        X = np.zeros((targets.size, width, nr), dtype=bool)
        V = np.zeros_like(X)
        X[row, slot], V[row, slot] = kn.x, kn.exact
        members = np.full((targets.size, width), -1, dtype=np.int64)
        is_station = self._arrays()[2][kn.codes]
        members[row, slot] = np.where(is_station[own], -1, own)
        if links is None:
            A = np.zeros((targets.size, width, width), dtype=bool)
        else:
            A = np.asarray(links.among(members), dtype=bool)
        return targets, count, row, slot, X, V, A

    def _agree(self, kn: Knowledge, links: Links | None) -> Knowledge:
        if _int(kn.observations.observer).size == 0:
            return kn
        targets, count, row, slot, X, V, A = self._groups(kn, links)
        res = cons.logical_consensus(X, V, A)
        rounds = self._rounds(targets, count, res.rounds, V, A)
        agreed, known = np.asarray(res.x)[row, slot], np.asarray(res.known)[row, slot]
        return replace(kn, agreed=agreed, known=known, rounds=rounds)

    def _agree_by(
        self,
        kn: Knowledge,
        links: Links | None,
        transport: Transport,
        protocol: ConsensusRounds | None,
        robots: Sequence[str] | None,
        team_size: int | None,
    ) -> Knowledge:
        obs = kn.observations
        _, _, is_station = self._arrays()
        agents = [i for i in obs.ids if i in self._index and not is_station[self._index[i]]]
        if team_size is None:
            team_size = max(1, int(np.count_nonzero(~is_station)))
        p = protocol if protocol is not None else Protocol(int(kn.x.shape[1]))
        p.start(
            obs.k,
            obs.ids,
            obs.observer,
            obs.target,
            kn.x,
            kn.exact,
            agents if robots is None else robots,
            links,
            team_size,
        )
        run_period(p, transport)
        out = p.knowledge(kn)
        if _int(obs.observer).size == 0:
            return out
        got = p.rounds()
        counted = np.fromiter(got, np.int64, len(got)), np.fromiter(got.values(), np.int64)
        return self._with_rounds(out, counted, links)

    def _agree_in_process(self, kn: Knowledge, links: Links | None) -> Knowledge:
        """What every registered agent's :class:`~rulec.runtime.protocol.Protocol` agrees on over
        the in-process transport, computed as its fixed point: the rows of the agents (a station
        takes part in none and keeps its own knowledge), each hearing the rows of its target
        whose observers it hears, agreed as :func:`rulec.runtime.consensus.consensus_on_links`
        says; a target's rounds are the last in which one of its rows changed."""
        obs = kn.observations
        own, tgt = _int(obs.observer), _int(obs.target)
        agreed, known = kn.agreed.copy(), kn.known.copy()
        if own.size == 0:
            return replace(kn, agreed=agreed, known=known, rounds={})
        run = np.flatnonzero(~self._arrays()[2][kn.codes[own]])
        changed = np.zeros(run.size, dtype=np.int64)
        for lo, hi in _blocks(tgt[run], BLOCK):  # whole targets: their consensus is their own
            rows: Int | slice = run[lo:hi] if run.size < own.size else slice(lo, hi)
            x, sure, changed[lo:hi] = _agree_rows(
                own[rows], tgt[rows], kn.x[rows], kn.exact[rows], links
            )
            agreed[rows], known[rows] = x, sure
        got = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        if run.size:  # rows sorted by target: the largest of each run of a target's rows
            t = tgt[run]
            first = np.flatnonzero(np.concatenate([[True], t[1:] != t[:-1]]))
            got = (t[first], np.maximum.reduceat(changed, first))
        return self._with_rounds(replace(kn, agreed=agreed, known=known), got, links)

    def _with_rounds(self, out: Knowledge, got: tuple[Int, Int], links: Links | None) -> Knowledge:
        """The agreed knowledge and the rounds (targets, rounds) of each target whose rows were
        run (others: 0) → with ``rounds`` (and the bounds if ``record_bounds``)."""
        tgt = _int(out.observations.target)  # sorted (Observations sort their rows)
        if not self.record_bounds:  # only the targets are needed, not their groups' links
            targets = tgt[np.flatnonzero(np.concatenate([[True], tgt[1:] != tgt[:-1]]))]
            rounds = _rounds_of(targets, got).tolist()
            shared = {r: (r, -1, -1) for r in set(rounds)}  # a tuple per count, not per target
            with _collector_paused():
                each = dict(zip(targets.tolist(), map(shared.__getitem__, rounds), strict=True))
            return replace(out, rounds=each)
        targets, count, _, _, _, V, A = self._groups(out, links)
        return replace(out, rounds=self._rounds(targets, count, _rounds_of(targets, got), V, A))

    def _rounds(
        self, targets: Int, count: Int, rounds: Int, V: Bool, A: Bool
    ) -> dict[int, tuple[int, int, int]]:
        """Target → (rounds, diameter, optimal rounds); the bounds only if ``record_bounds``
        (else -1)."""
        if not self.record_bounds:
            return {h: (r, -1, -1) for h, r in zip(targets.tolist(), rounds.tolist(), strict=True)}
        diameters, optimal = cons.group_bounds(V, A, count)
        got = zip(
            targets.tolist(), rounds.tolist(), diameters.tolist(), optimal.tolist(), strict=True
        )
        once: dict[tuple[int, int, int], tuple[int, int, int]] = {}  # one tuple per value
        return {h: once.setdefault((r, d, o), (r, d, o)) for h, r, d, o in got}

    # --- own-state conditions ------------------------------------------------------------------

    def _conditions(self, q0: Float, P: Float, tgt: Int, sigma: Float) -> tuple[Bool, Bool]:
        """Own-state conditions at the measured states (B, NS) of the targets ``tgt`` (B,)
        (their parameter rows ``P[tgt]``), unknown where the noise can flip them: decided at the
        corners of the uncertainty box where the reading is affine."""
        if not self.core.CONDITIONS:  # none to decide (nor parameter rows to gather)
            none = np.zeros((q0.shape[0], 0), dtype=bool)
            return none, none
        Pt = P[tgt]
        x_val = np.asarray(self.core.conditions(q0, Pt), dtype=bool)
        noisy = sigma > 0
        if self.position_states is None or not np.any(noisy) or x_val.shape[-1] == 0:
            return x_val, np.ones_like(x_val)
        ix, iy = self.position_states
        m = sensing.margin(sigma)
        decidable = self.decidable or (False,) * x_val.shape[-1]
        known = np.broadcast_to(np.array(decidable, dtype=bool), x_val.shape).copy()
        for dx in (-1.0, 1.0):
            for dy in (-1.0, 1.0):
                q = q0.copy()
                q[:, ix] += dx * m
                q[:, iy] += dy * m
                known &= np.asarray(self.core.conditions(q, Pt), dtype=bool) == x_val
        known[~noisy] = True
        return x_val, known

    # --- verification --------------------------------------------------------------------------

    def _measured(self, obs: Observations, measured: ArrayLike | None) -> Float:
        b = _int(obs.target).size
        if measured is None:
            if obs.path is None:
                raise ValueError("judge: no measured paths (give them, or Observations.path)")
            return _float(obs.path)
        meas = np.asarray(measured, dtype=float)
        steps = self._steps(obs)
        if meas.shape != (b, steps + 1, 2):
            raise ValueError(
                f"judge: measured paths have shape {meas.shape}; expected {(b, steps + 1, 2)}"
            )
        if obs.finite and not np.all(np.isfinite(meas)):
            raise ValueError("judge: a measured path is not finite")
        return meas

    def _steps(self, obs: Observations) -> int:
        return int(self.core.SUBSTEPS) if obs.substeps is None else int(obs.substeps)

    def _box(
        self,
        cand: Candidates,
        rows: Int,
        modes: Int,
        paths: Float,
        errors: Float | None,
        measured: Float,
        distances: Float,
        resolved: Bool,
    ) -> None:
        """Candidates (rows, modes) (C,) whose path from the measured state (with its error, None:
        0) is not within accuracy, of a target measured with σ > 0: verify them again from the
        measurement's uncertainty box (:func:`rulec.runtime.verify.verify_box`: the target's
        position within 3σ per coordinate; its grid points integrated as the predictions are,
        with their errors), updating ``distances`` and ``resolved`` (B, NM) in place. Nothing to
        do where the pose's x and y are not states."""
        if self.position_states is None or rows.size == 0:
            return
        with stage(self.timings, "box"):
            obs = cand.observations
            sigma, acc = _float(obs.sigma), self._accuracy(cand)
            sets = self._set_valued()[modes]  # verified by _sets
            far = np.flatnonzero((distances[rows, modes] > acc[rows]) & (sigma[rows] > 0) & ~sets)
            if far.size == 0:
                return
            r, m = rows[far], modes[far]
            Pc = cand.knowledge.P[_int(obs.target)[r]]  # the targets' rows, not every pair's
            steps, xy = self._steps(obs), self.position_states
            controlled = self.controlled(steps)

            def from_states(idx: Int, Q: Float) -> Float | tuple[Float, Float]:
                if controlled:
                    paths, _, err = self._motion(m[idx], Q, Pc[idx], steps)
                    return paths, err
                if hasattr(self.core, "simulate_xy"):  # the positions alone, not every state
                    return motion_by_mode(self.core, m[idx], Q, Pc[idx], steps, xy, 0)[1]
                samples = integrate_by_mode(self.core, m[idx], Q, Pc[idx], steps)
                return positions_by_mode(self.core, m[idx], samples, Pc[idx], xy)

            box = ver.verify_box(
                from_states,
                _float(obs.state)[r],
                xy,
                3.0 * sigma[r],
                paths[far],
                measured[r],
                acc[r],
                sensing.margin(sigma[r]),
                distance=self._compare,
                errors=None if errors is None or not controlled else errors[far],
            )
            distances[r, m] = box.distance
            resolved[r, m] = box.resolved

    def _set_valued(self) -> Bool:
        """(NM,) the modes whose law is set-valued (LANGUAGE.md §9)."""
        nm = len(self.core.MODES)
        return np.asarray(getattr(self.core, "SET_VALUED", (False,) * nm), dtype=bool)

    def _sets(
        self,
        cand: Candidates,
        rows: Int,
        modes: Int,
        measured: Float,
        distances: Float,
        resolved: Bool,
    ) -> None:
        """Candidates (rows, modes) (C,) whose mode has a set-valued law: verify them against
        its reachable set (:func:`rulec.runtime.verify.verify_sets`) from the measurement's
        uncertainty box (the position within 3σ per coordinate, where the pose's x and y are
        states), updating ``distances`` and ``resolved`` (B, NM) in place."""
        pick = np.flatnonzero(self._set_valued()[modes])
        if pick.size == 0:
            return
        with stage(self.timings, "sets"):
            obs = cand.observations
            r, m = rows[pick], modes[pick]
            q0 = _float(obs.state)[r]
            lo, hi = q0.copy(), q0.copy()
            if self.position_states is not None:
                axes = list(self.position_states)
                half = 3.0 * _float(obs.sigma)[r]
                lo[:, axes] -= half[:, None]
                hi[:, axes] += half[:, None]
            found = self.core.verify_sets(m, lo, hi, cand.params_of(r), measured[r])
            distances[r, m] = found.distance
            resolved[r, m] = found.resolved

    def _close(self, cand: Candidates, distances: Float) -> Bool:
        """Distances (B, NM) → within the accuracy of the target."""
        close: Bool = distances <= self._accuracy(cand)[:, None]
        return close

    def _accuracy(self, cand: Candidates) -> Float:
        """(B,) the accuracy of each pair's target: the generated ``accuracy`` of the agents'
        parameter rows (N, NP), taken at the targets. A function of a row's parameters, so the
        numbers of the pairs' rows, without gathering a parameter row per pair (B, NP)."""
        kn = cand.knowledge
        acc: Float = np.asarray(self.core.accuracy(kn.P), dtype=float)[_int(kn.observations.target)]
        return acc

    def _needed(self, cand: Candidates, distances: Float, resolved: Bool) -> Bool:
        """(B, NM): the modes possible alone, not yet predicted, whose distance can change the
        verdict alone (LANGUAGE.md §4.10, :func:`rulec.runtime.verify.verdict`): it is
        `cooperative` if a close and resolved candidate is forced, else `uncertain` if one is
        close, else `misbehaving`. Skipping a mode is therefore exact where a predicted close
        resolved candidate is forced, or where one is close and no unpredicted mode is forced."""
        (possible, forced), team = cand.alone, cand.team[0]
        rest = possible & ~team if not self.keep_predictions else np.zeros_like(possible)
        close = self._close(cand, distances) & possible
        cooperative = ver.any_last(close & forced & resolved)[:, None]
        uncertain = (ver.any_last(close) & ~ver.any_last(rest & forced))[:, None]
        needed: Bool = rest & ~(cooperative | uncertain)
        return needed

    def _window(
        self,
        cand: Candidates,
        distances: Float,
        centre: Float,
        resolved: Bool,
        measured: Float,
        paths: Float,
        ends: ArrayLike | None,
    ) -> win.WindowVerdict:
        """The period's verification (distances (B, NM), those of the paths from the measured
        states, and where they were resolved; the candidates' paths and, if known, their states
        at the period's end) → the window's conclusions (:class:`rulec.runtime.window.Window`)."""
        assert self.window is not None
        obs = cand.observations
        poss, alone_p = cand.team[0], cand.alone[0]
        index = None
        if ends is not None:
            index = np.full(poss.shape, -1, dtype=np.int64)
            index[cand.rows, cand.modes] = np.arange(cand.rows.size)
        start = win.Start(
            self._close(cand, distances) & poss,
            centre,
            resolved,
            np.any(alone_p != poss, axis=1),
            index,
            paths,
            None if ends is None else _float(ends),
        )
        Pt = cand.target_params
        acc = np.asarray(self.core.accuracy(Pt), dtype=float)
        return self.window.step(
            cand.keys,
            Pt,
            acc,
            _float(obs.state),
            _float(obs.sigma),
            measured,
            start,
            lambda rows: self._moves(cand, rows),
        )

    def _moves(self, cand: Candidates, rows: Int) -> tuple[Bool, Bool]:
        """Rows (R,) of the period's pairs → δ's possible successors (R, NM, NM) of each mode
        (one source mode at a time) from the agreed knowledge and from the own one."""
        kn, nm = cand.knowledge, len(self.core.MODES)
        if cand.conditions is None:
            obs = cand.observations
            x_val, x_known = self._conditions(
                _float(obs.state), kn.P, _int(obs.target), _float(obs.sigma)
            )
        else:
            x_val, x_known = cand.conditions
        one = np.tile(np.eye(nm, dtype=bool), (rows.size, 1))
        at = np.repeat(rows, nm)
        team = self.predictor.successors(one, kn.agreed[at], kn.known[at], x_val[at], x_known[at])
        own = self.predictor.successors(
            one, kn.x[at], (kn.exact | kn.x)[at], x_val[at], x_known[at]
        )
        shape = (rows.size, nm, nm)
        return (
            np.asarray(team[0], dtype=bool).reshape(shape),
            np.asarray(own[0], dtype=bool).reshape(shape),
        )

    def _verdicts(
        self,
        cand: Candidates,
        distances: Float,
        resolved: Bool,
        measured: Float,
        paths: Float,
        found: win.WindowVerdict | None = None,
    ) -> PeriodVerdicts:
        """Distances (B, NM) of the candidates and the window's conclusions (if the window
        covers 2 periods or more) → the verdicts of the period; remember the candidates within
        accuracy (all modes where none is)."""
        obs, kn = cand.observations, cand.knowledge
        (alone_p, alone_f), (poss, forced) = cand.alone, cand.team
        close = self._close(cand, distances)
        within: Bool = close & poss
        some = ver.any_last(within)[:, None]
        self._store(cand.keys, np.where(some, within, True))
        predicted = None
        if self.keep_predictions:
            predicted = np.full((*alone_p.shape, *paths.shape[1:]), np.nan)
            predicted[cand.rows, cand.modes] = paths
        verdict = ver.verdict(within, forced, resolved)
        alone = ver.verdict(close & alone_p, alone_f, resolved)
        single = verdict
        if found is not None:
            verdict = _with_window(verdict, found.unexplained, found.unsure)
            alone = _with_window(alone, found.alone, found.unsure)
        return PeriodVerdicts(
            _int(obs.observer),
            _int(obs.target),
            verdict,
            alone,
            poss,
            np.where(poss, distances, np.inf),
            kn.agreed,
            kn.known,
            predicted,
            measured,
            kn.rounds,
            resolved | ~poss,
            tuple(obs.ids),
            int(obs.k),
            kn.x,
            kn.exact,
            forced,
            None if found is None else found.unexplained,
            None if found is None else single,
            None if found is None else found.distance,
            None if found is None else found.hypotheses,
        )

    # --- memory: the modes each target may be in ----------------------------------------------

    def _remember(self, own: Int, tgt: Int) -> tuple[Bool, Int]:
        """Registry codes of the pairs' observers and targets (B,) → the modes each target may
        be in before t_k (B, NM) and the pairs' keys: remembered, or the agent's start in the
        first period, or every mode."""
        keys = tgt * KEY + own  # ascending where the codes are in the ids' order
        prev: Bool | bool = self._arrays()[1][tgt] if self.judged == 0 else True
        if self.keys.size:
            at = np.minimum(np.searchsorted(self.keys, keys), self.keys.size - 1)
            hit = self.keys[at] == keys
            return np.where(hit[:, None], self.memory[at], prev), keys
        shape = (keys.size, len(self.core.MODES))
        return np.array(np.broadcast_to(prev, shape), dtype=bool), keys

    def _store(self, keys: Int, modes: Bool) -> None:
        if np.all(keys[1:] > keys[:-1]):  # the rows' order already (pairs sorted by target)
            self.keys, self.memory = keys, modes
        else:
            order = np.argsort(keys)
            self.keys, self.memory = keys[order], modes[order]
        self.judged += 1

    # --- the registry --------------------------------------------------------------------------

    def _new_id(self, id: str) -> None:
        if not isinstance(id, str) or not id:
            raise ValueError(f"an id is a non-empty string, not {id!r}")
        if id in self._index:
            raise ValueError(f"id {id!r} is already registered")

    def _register(self, id: str, row: Float, start: Bool, station: bool) -> None:
        self._index[id] = len(self._rows)
        self._rows.append(row)
        self._starts.append(start)
        self._stations.append(station)
        self._tables = self._reaches = None

    def _mode_index(self, mode: str) -> int:
        modes = tuple(self.core.MODES)
        if mode not in modes:
            raise ValueError(
                f"unknown mode {mode!r}; expected one of {', '.join(map(repr, modes))}"
            )
        return modes.index(mode)

    def _arrays(self) -> tuple[Float, Bool, Bool]:
        """(parameter rows (R, NP), start knowledge (R, NM), is a station (R,)) of the registry."""
        if self._tables is None:
            np_, nm = len(self.core.PARAM_NAMES), len(self.core.MODES)
            self._tables = (
                np.array(self._rows, dtype=float).reshape(len(self._rows), np_),
                np.array(self._starts, dtype=bool).reshape(len(self._starts), nm),
                np.array(self._stations, dtype=bool),
            )
        return self._tables

    def _reach(self) -> tuple[float, float]:
        """(sensor reach, region reach) over the registered agents."""
        if self._reaches is None:
            P, _, is_station = self._arrays()
            self._reaches = sensing.reaches(self.core, P[~is_station])
        return self._reaches

    def _codes(self, ids: Sequence[str]) -> Int:
        """Ids (N,) → their registry codes; ValueError naming the ids not registered."""
        if self._last is not None and (self._last[0] is ids or self._last[0] == ids):
            return self._last[1]
        index = self._index
        missing = [i for i in ids if i not in index]
        if missing:
            shown = ", ".join(repr(m) for m in missing[:5]) + (" …" if len(missing) > 5 else "")
            raise ValueError(
                f"unknown id{'s' if len(missing) > 1 else ''} {shown}: register each agent with "
                "Monitor.add(id, type, params) (or a station with add_station) before measuring it"
            )
        codes = np.fromiter((index[i] for i in ids), dtype=np.int64, count=len(ids))
        self._last = (tuple(ids), codes)
        return codes

    def _members(self, ids: Sequence[str], observers: Sequence[str]) -> Bool:
        """Observer ids → a mask (N,) over ``ids``; ValueError for an observer not measured."""
        where = {name: i for i, name in enumerate(ids)}
        mask = np.zeros(len(ids), dtype=bool)
        for o in observers:
            if o not in where:
                raise ValueError(
                    f"observer {o!r} is not among the measured ids; an observer's own "
                    "measurement places its sensor"
                )
            mask[where[o]] = True
        return mask

    def _state_matrix(self, meas: Measurements) -> Float:
        """The measured states (N, NS), from a matrix or by state name."""
        names, n = tuple(self.core.STATES), len(meas.ids)
        if not isinstance(meas.state, Mapping):
            state = _float(meas.state)
            if state.shape[1] != len(names):
                raise ValueError(
                    f"Measurements.state has {state.shape[1]} columns; the ruleset has "
                    f"{len(names)} states {names}"
                )
            return state
        unknown = [s for s in meas.state if s not in names]
        missing = [s for s in names if s not in meas.state]
        if unknown or missing:
            raise ValueError(
                "Measurements.state: "
                + (f"unknown state {unknown[0]!r}; " if unknown else "")
                + (f"missing {', '.join(map(repr, missing))}; " if missing else "")
                + f"the ruleset's states are {names}"
            )
        cols = [np.asarray(meas.state[s], dtype=float) for s in names]
        for s, c in zip(names, cols, strict=True):
            if c.shape != (n,):
                raise ValueError(f"Measurements.state[{s!r}] has shape {c.shape}; expected ({n},)")
        state = np.stack(cols, axis=1).reshape(n, len(names))
        return _array(state, state.shape, "Measurements.state", meas.ids)


def _rounds_of(targets: Int, got: tuple[Int, Int]) -> Int:
    """Targets (T,) sorted, and (targets, rounds) (G,) of those whose rows were run → the rounds
    of each of ``targets`` (T,), 0 where not given."""
    out = np.zeros(targets.size, dtype=np.int64)
    if targets.size:
        at = np.minimum(np.searchsorted(targets, got[0]), targets.size - 1)
        hit = targets[at] == got[0]
        out[at[hit]] = got[1][hit]
    return out


def _blocks(tgt: Int, size: int) -> list[tuple[int, int]]:
    """Rows sorted by target (R,) → spans [lo, hi) of about ``size`` rows (at least one target
    each) that split no target's rows."""
    if tgt.size == 0:
        return []
    first = np.flatnonzero(np.concatenate([[True], tgt[1:] != tgt[:-1]]))
    at = np.searchsorted(first, np.arange(size, tgt.size, size))  # the next target's start
    cuts = np.unique(first[at[at < first.size]])
    edges = [0, *(int(c) for c in cuts if c > 0), int(tgt.size)]
    return list(pairwise(edges))


def _agree_rows(
    own: Int, tgt: Int, x0: Bool, v: Bool, links: Links | None
) -> tuple[Bool, Bool, Int]:
    """Rows (R,) (observer, target) sorted by target, their own knowledge x0, v (R, κ) and the
    links → (x, known (R, κ), rounds (R,)) of :func:`rulec.runtime.consensus.consensus_on_links`
    on the rows' links (:func:`_row_links`); on the compiled path, by the kernel of
    :mod:`rulec.runtime.group_consensus`, which asks the links once per pair of rows where they
    are symmetric."""
    if links is None or x0.shape[1] > 64 or own.size == 0 or not jit.use(own.size):
        receiver, sender = _row_links(own, tgt, links)
        return cons.consensus_on_links(x0, v, receiver, sender)
    from rulec.runtime import group_consensus as grouped

    first = np.flatnonzero(np.concatenate([[True], tgt[1:] != tgt[:-1]]))
    size = np.diff(np.append(first, tgt.size))
    i, j = grouped.upper_pairs(first, size)
    a, b = own[i], own[j]
    hears = linked(links, a, b)
    heard = hears if _symmetric(links) else linked(links, b, a)
    return grouped.consensus_in_groups(x0, v, first, size, hears, heard)


def _symmetric(links: Links) -> bool:
    """Whether a hears b exactly where b hears a, whatever a and b (the same arithmetic either
    way: RangeLinks' differences change sign only, MatrixLinks reads both entries)."""
    inner = links.links if isinstance(links, CachedLinks) else links
    return isinstance(inner, RangeLinks | MatrixLinks)


def _row_links(own: Int, tgt: Int, links: Links | None) -> tuple[Int, Int]:
    """Rows (R,) (observer, target), sorted by target → the links (L,) (receiver, sender) of the
    consensus, sorted by receiver: the ordered pairs of rows of one target whose observers are
    linked (row r hears row s)."""
    z = np.zeros(0, dtype=np.int64)
    if links is None or own.size == 0:
        return z, z
    first = np.flatnonzero(np.concatenate([[True], tgt[1:] != tgt[:-1]]))
    size = np.diff(np.append(first, tgt.size))
    group = np.repeat(np.arange(first.size), size)
    count = size[group]  # each row is paired with every row of its target
    r = np.repeat(np.arange(own.size), count)
    offset = np.arange(r.size) - np.repeat(np.cumsum(count) - count, count)
    s = np.repeat(first[group], count) + offset
    keep = np.flatnonzero(r != s)
    r, s = r[keep], s[keep]
    hear = linked(links, own[r], own[s])
    return r[hear], s[hear]


def _with_window(verdict: Int, unexplained: Bool, unsure: Bool) -> Int:
    """A period's verdicts (B,) → `misbehaving` where the window is unexplained, and at most
    `uncertain` where it is explained only by unresolved box searches."""
    out = np.where(unsure & (verdict == ver.COOPERATIVE), ver.UNCERTAIN, verdict)
    return np.where(unexplained, ver.MISBEHAVING, out).astype(np.int64)


# --- validation helpers --------------------------------------------------------------------------


def controlled_scheme(
    integration: str, window: int, position_states: tuple[int, int] | None, steps: int
) -> bool:
    """Whether monitors of that integration and window, over a pose whose x and y are the states
    ``position_states`` (None: they are not states), integrate predictions of ``steps``
    substeps by the controlled scheme: chosen, the window 1 (a window chains the predicted end
    states: the reference scheme), x and y states, and fewer steps than the reference's."""
    chosen = integration == "controlled" and window == 1 and position_states is not None
    return chosen and ctl.steps(steps) is not None


def integration_in(core: Any) -> str:
    """A generated core → the name of its integration (:data:`INTEGRATIONS`)."""
    return str(getattr(core, "INTEGRATION", UNDECLARED_INTEGRATION))


def _errors(errors: ArrayLike, n: int) -> Float:
    """The errors of n given paths → (n,) floats, checked: finite and ≥ 0."""
    out = np.asarray(errors, dtype=float)
    if out.shape != (n,):
        raise ValueError(f"judge: errors have shape {out.shape}; expected {(n,)}")
    if not np.all(np.isfinite(out) & (out >= 0)):
        raise ValueError("judge: an error of a path is negative or not finite")
    return out


def _judged(distance: Float, errors: Float | None) -> Float:
    """Distances (C,) of paths and their errors (C,) (None: 0) → the judged distances
    max(d − ε, 0), lower bounds of the distances of the reference paths (the triangle
    inequality); the distances themselves where there are no errors."""
    if errors is None or not errors.any():
        return distance
    out: Float = np.maximum(distance - errors, 0.0)
    return out


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


def _int(a: ArrayLike) -> Int:
    out: Int = np.asarray(a, dtype=np.int64)
    return out


def _float(a: ArrayLike) -> Float:
    out: Float = np.asarray(a, dtype=np.float64)
    return out


_checked_ids: tuple[str, ...] | None = None


def _ids(ids: Sequence[str], what: str) -> tuple[str, ...]:
    """Ids → a tuple of them, each a non-empty string, none twice; ValueError otherwise. The
    tuple checked last is remembered: a run gives every period the same tuple of ids."""
    global _checked_ids
    out = tuple(ids)
    if out is _checked_ids:
        return out
    bad = [i for i in out if not isinstance(i, str) or not i]
    if bad:
        raise ValueError(f"{what}: an id is a non-empty string, not {bad[0]!r}")
    if len(set(out)) != len(out):
        seen: set[str] = set()
        dup = next(i for i in out if i in seen or seen.add(i))  # type: ignore[func-returns-value]
        raise ValueError(f"{what}: id {dup!r} appears twice")
    _checked_ids = out
    return out


def _period(k: object) -> int:
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or int(k) < 0:
        raise ValueError(f"the period number k is a whole number ≥ 0, not {k!r}")
    return int(k)


def _finite_number(t: object, what: str) -> float:
    try:
        v = float(t)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, not {t!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"{what} is {v}; it must be finite")
    return v


def _array(
    a: ArrayLike, shape: tuple[int, ...], what: str, names: Label, finite: bool = True
) -> Float:
    """``a`` as a float array of ``shape``, all finite (if ``finite``); ValueError naming the row
    otherwise."""
    try:
        out = np.array(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be an array of numbers of shape {shape}") from None
    if out.shape != tuple(shape):
        raise ValueError(f"{what} has shape {out.shape}; expected {tuple(shape)}")
    if finite:
        _finite(out, what, names)
    out.setflags(write=False)
    return out


def _finite(a: Float, what: str, names: Label) -> None:
    """ValueError naming the first row of ``a`` that is not all finite."""
    if a.size == 0 or np.all(np.isfinite(a)):
        return
    i = int(np.flatnonzero(~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1))[0])
    raise ValueError(f"{what}: the values of {_who(names, i)} are not all finite (NaN or infinite)")


def _who(names: Label, i: int) -> str:
    """The name of row i: ``names(i)``, or the i-th id, or "row i"."""
    if names is None:
        return f"row {i}"
    if callable(names):
        return names(i)
    return repr(names[i])


def _sigma(s: ArrayLike, n: int, what: str, names: Label) -> Float:
    a = np.asarray(s, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    out = _array(a, (n,), what, names)
    if np.any(out < 0):
        i = int(np.flatnonzero(out < 0)[0])
        raise ValueError(f"{what} of {_who(names, i)} is {out[i]:g}; a standard deviation is ≥ 0")
    return out


def _pose_width(pose: ArrayLike, n: int, what: str) -> int:
    """The columns of poses (n, 3 or 4); ValueError for another shape."""
    shape = np.shape(pose)
    if len(shape) != 2 or shape[0] != n or shape[1] not in (3, 4):
        raise ValueError(
            f"{what} has shape {shape}; expected ({n}, 3) or ({n}, 4): x, y, heading[, altitude]"
        )
    return int(shape[1])


def _seen_poses(a: ArrayLike, e: int, finite: bool) -> Float:
    """Measured positions or poses (E, 2 to 4); their x and y finite (if ``finite``)."""
    out = np.array(a, dtype=float).reshape(-1, *np.shape(a)[1:]) if e else np.zeros((0, 2))
    if out.ndim != 2 or out.shape[0] != e or not 2 <= out.shape[1] <= 4:
        raise ValueError(f"Observations.seen_pose has shape {out.shape}; expected ({e}, 2 to 4)")
    if finite:
        _finite(out[:, :2], "Observations.seen_pose", None)
    out.setflags(write=False)
    return out


def _flags(a: ArrayLike | None, n: int, what: str) -> Bool:
    if a is None:
        return np.zeros(n, dtype=bool)
    out = np.asarray(a)
    if out.shape != (n,) or out.dtype != bool:
        raise ValueError(f"{what} must be {n} booleans, one per entry")
    return out


def _indices(a: ArrayLike, n: int, what: str) -> Int:
    arr = np.asarray(a)
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{what} must be a 1-D array of whole numbers (indices)")
    out = arr.astype(np.int64)
    if np.any((out < 0) | (out >= n)):
        raise ValueError(f"{what}: an index is outside 0 … {n - 1}")
    return out


_OWNED = frozenset(
    {"observer", "target", "pose", "state", "sigma", "observer_sigma", "path", "seen_pair"}
    | {"seen_pose", "seen_sigma"}
)
"""The columns of Observations that its checks return as new arrays (no caller holds them)."""


def _sort_pairs(
    obs: Int, tgt: Int, ids: tuple[str, ...], columns: dict[str, Any], seen: dict[str, Any]
) -> dict[str, Any]:
    """Pair columns (B, …) and the seen entries (E, …) → sorted by target then observer (pairs)
    and by pair (entries, stably); ValueError for a pair given twice. Columns given in that
    order already (as the simulator gives them) are kept if made here (:data:`_OWNED`), else
    copied, rather than gathered."""
    key = tgt * max(len(ids), 1) + obs
    if np.all(key[1:] > key[:-1]) and np.all(seen["seen_pair"][1:] >= seen["seen_pair"][:-1]):
        out = {
            k: (v if v is None or k in _OWNED else np.array(v)) for k, v in (columns | seen).items()
        }
        for v in out.values():
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
        return out
    order = np.lexsort((obs, tgt))
    o, t = obs[order], tgt[order]
    same = (o[1:] == o[:-1]) & (t[1:] == t[:-1])
    if np.any(same):
        i = int(np.flatnonzero(same)[0])
        raise ValueError(f"Observations: the pair {ids[o[i]]!r} → {ids[t[i]]!r} appears twice")
    out = {k: (v if v is None else v[order]) for k, v in columns.items()}
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    pair = rank[seen["seen_pair"]] if order.size else seen["seen_pair"]
    by = np.argsort(pair, kind="stable")
    out["seen_pair"] = pair[by]
    out["seen_pose"] = seen["seen_pose"][by]
    out["seen_sigma"] = seen["seen_sigma"][by]
    out["seen_outside"] = seen["seen_outside"][by]
    for v in out.values():
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    return out
