"""Replay: a ruleset and recorded track files → the verdicts of monitors that watched them
(:class:`ReplayResult`), through the public :class:`rulec.Monitor`.

    ruleset ──▶ Monitor (one agent per vehicle, or a station)
    tracks ─load─▶ Tracks ─resample─▶ Samples ─measurements─▶ Measurements per period ─▶ verdicts

Observers (docs/REPLAY.md, "Observers"): by default every vehicle observes the others in its own
sensor footprint, and the observers of a target reach a consensus over the links between those
closer than ``comm_range`` (default: the largest sensor reach of the ruleset's agents); with
``station``, one monitor observes every vehicle wholly. Periods are replayed in blocks of
:data:`BLOCK`, each resampled in one batch.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.progress import Progress
from rulec.runtime.verify import VERDICTS
from rulec.tracks import Grid, Loaded, grid_for, load, resample
from rulec.tracks.measure import StateMap, measurements, state_map

BLOCK = 128
"""Periods resampled at once."""
LONG = 500
"""From this many periods on, a progress bar (if asked for)."""
STATION = "station"
"""The id of the ``--station`` observer (with a suffix if a vehicle has that id)."""
NOT_MEASURED = -1
RANK = np.array([1, 0, 2], dtype=np.int8)  # cooperative, uncertain, misbehaving → strength
UNRANK = np.array([1, 0, 2], dtype=np.int8)  # strength → verdict code


class ReplayError(Exception):
    """Replay options that do not fit the ruleset or the tracks; the message says which."""


@dataclass(frozen=True)
class ReplayOptions:
    """What ``rulec replay`` is asked (see docs/REPLAY.md for each)."""

    columns: Mapping[str, str] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    max_gap: float | None = None
    ids: frozenset[str] | None = None
    start: float | None = None
    end: float | None = None
    types: Mapping[str, str] = field(default_factory=dict)  # vehicle id → agent type
    default_type: str | None = None
    states: Mapping[str, str] = field(default_factory=dict)  # state → quantity
    station: bool = False
    comm_range: float | None = None
    sigma: float = 0.0


@dataclass(frozen=True)
class Marks:
    """Vehicle-periods judged uncertain or misbehaving, and where the vehicle was at t_k."""

    vehicle: NDArray[np.int64]  # (M,) index into names
    k: NDArray[np.int64]  # (M,)
    xy: NDArray[np.float64]  # (M, 2) metres
    verdict: NDArray[np.int8]  # (M,) code of VERDICTS


@dataclass(frozen=True)
class ReplayResult:
    """Everything a replay computed, for the report."""

    ruleset: str
    name: str  # the ruleset's name
    files: tuple[str, ...]
    options: ReplayOptions
    loaded: Loaded
    grid: Grid
    states: StateMap
    types: Mapping[str, str]  # vehicle → agent type
    observers: str  # "vehicles" or the station's id
    comm_range: float | None
    names: tuple[str, ...]  # vehicles
    verdict: NDArray[np.int8]  # (N, K) per vehicle and period: code of VERDICTS, -1: not judged
    measured: NDArray[np.bool_]  # (N, K) the vehicle was measured in the period
    pairs: Mapping[tuple[str, str], tuple[int, int, int]]  # (observer, target) → counts
    skipped: Counter[str]  # (vehicle, period) entries not measured, per reason
    marks: Marks
    log: list[dict[str, Any]]

    def counts(self, vehicle: int) -> tuple[int, int, int]:
        """Periods in which the vehicle was judged cooperative, uncertain, misbehaving."""
        row = self.verdict[vehicle]
        return tuple(int(np.count_nonzero(row == c)) for c in range(3))  # type: ignore[return-value]


def replay(
    ruleset: str | Path, files: Sequence[str | Path], options: ReplayOptions, progress: bool = False
) -> ReplayResult:
    """A ruleset, track files and the options → the ReplayResult. Raises RulecError (the
    ruleset), TrackError (a file), ReplayError or StateError (options that do not fit)."""
    from rulec.api import load as load_model
    from rulec.api import load_monitor
    from rulec.monitoring import monitor_options
    from rulec.runtime.monitor import Monitor

    model = load_model(ruleset)
    smap = state_map(model, options.states)
    package = load_monitor(ruleset)
    core = package.core
    opts = options
    loaded = load(files, opts.columns, opts.units, opts.max_gap, opts.ids, opts.start, opts.end)
    names = loaded.tracks.names
    types = _types(core, names, opts.types, opts.default_type)
    period, P = _timing(core, types)
    grid = grid_for(loaded.tracks, period, int(core.SUBSTEPS), opts.start, opts.end)
    mon = Monitor(
        package, None, **monitor_options(model), keep_predictions=False, record_bounds=False
    )
    for v in names:
        mon.add(v, types[v])
    station = _station_id(names) if opts.station else None
    if station is not None:
        mon.add_station(station)
    comm = None if station else _comm_range(core, P, opts.comm_range)
    run = _Run(mon, names, station, comm)
    pose_columns = int(getattr(core, "POSE_COLUMNS", 3))
    bar = Progress(grid.count, label="replay ") if progress and grid.count >= LONG else None
    skipped: Counter[str] = Counter()
    for k0 in range(0, grid.count, BLOCK):
        k1 = min(grid.count, k0 + BLOCK)
        samples = resample(loaded.tracks, grid, k0, k1)
        block, left_out = measurements(samples, names, smap, grid, opts.sigma, pose_columns)
        skipped.update(left_out)
        for meas in block:
            run.period(meas)
        if bar is not None:
            bar.advance(k1 - k0)
    return ReplayResult(
        str(ruleset), str(model.name), tuple(str(f) for f in files), options, loaded, grid, smap,
        types, station or "vehicles", comm, names, *run.matrices(grid.count), run.pair_counts(),
        skipped, run.flagged(), run.log,
    )  # fmt: skip


def _types(
    core: Any, names: Sequence[str], given: Mapping[str, str], default: str | None
) -> dict[str, str]:
    """Each vehicle's agent type: ``given``, else ``default``, else the ruleset's only type."""
    known = tuple(core.AGENT_TYPES)
    for t in [*given.values(), *([default] if default else [])]:
        if t not in known:
            raise ReplayError(
                f"--type: the ruleset has no agent type {t!r}; its types are {', '.join(known)}"
            )
    absent = sorted(set(given) - set(names))
    if absent:
        raise ReplayError(f"--type: no vehicle {absent[0]!r} in the tracks")
    if default is None and len(known) > 1 and set(names) - set(given):
        raise ReplayError(
            f"the ruleset has several agent types ({', '.join(known)}); name the default with "
            "--type TYPE, or each vehicle's with --type ID=TYPE"
        )
    fallback = default or known[0]
    return {v: given.get(v, fallback) for v in names}


def _timing(core: Any, types: Mapping[str, str]) -> tuple[float, NDArray[np.float64]]:
    """The period shared by the agent types in use, and their parameter rows."""
    used = sorted(set(types.values())) or [str(core.AGENT_TYPES[0])]
    P = np.asarray(core.param_rows(used), dtype=np.float64)
    periods = np.asarray(core.period(P), dtype=np.float64)
    if not np.all(periods == periods[0]):
        shown = ", ".join(f"{t}: {p:g} s" for t, p in zip(used, periods, strict=True))
        raise ReplayError(
            f"the agent types in use have different periods ({shown}); replay one period"
        )
    return float(periods[0]), P


def _comm_range(core: Any, P: NDArray[np.float64], given: float | None) -> float:
    from rulec.runtime.sensing import reaches

    return given if given is not None else reaches(core, P)[0]


def _station_id(names: Sequence[str]) -> str:
    taken = set(names)
    return next(
        s
        for s in (STATION, *(f"{STATION}-{i}" for i in range(1, len(taken) + 2)))
        if s not in taken
    )


class _Run:
    """Runs the periods through the Monitor and keeps what the result needs."""

    def __init__(self, mon: Any, names: Sequence[str], station: str | None, comm: float | None):
        self.mon, self.station, self.comm = mon, station, comm
        self.index = {n: i for i, n in enumerate(names)}
        self.n = len(names)
        self.periods: list[tuple[int, NDArray[np.int64], NDArray[np.int8]]] = []
        self.marks: list[tuple[NDArray[np.int64], int, NDArray[np.float64], NDArray[np.int8]]] = []
        self.pairs: Counter[tuple[str, str, int]] = Counter()
        self.log: list[dict[str, Any]] = []

    def period(self, meas: Any) -> None:
        """One period's Measurements → the Monitor's verdicts, kept per vehicle and pair."""
        from rulec.runtime.links import RangeLinks

        xy = np.asarray(meas.path)[:, 0]
        if self.station is not None:
            v = self.mon.period(meas, None, observers=[], station=self.station)
        else:
            v = self.mon.period(meas, RangeLinks(xy, float(self.comm or 0.0)))
        local = {name: i for i, name in enumerate(meas.ids)}
        tgt = np.asarray([local[v.ids[int(t)]] for t in v.target], dtype=np.int64)
        strength = np.full(len(meas.ids), -1, dtype=np.int8)
        np.maximum.at(strength, tgt, RANK[np.asarray(v.verdict, dtype=np.int64)])
        codes = np.asarray([self.index[i] for i in meas.ids], dtype=np.int64)
        self.periods.append((int(meas.k), codes, strength))
        flagged = (strength == 0) | (strength == 2)
        if flagged.any():
            self.marks.append((codes[flagged], int(meas.k), xy[flagged], UNRANK[strength[flagged]]))
        names = np.asarray(v.ids, dtype=object)
        observer, target = names[v.observer].tolist(), names[v.target].tolist()
        verdict = [VERDICTS[c] for c in np.asarray(v.verdict).tolist()]
        alone = [VERDICTS[c] for c in np.asarray(v.alone).tolist()]
        self.pairs.update(zip(observer, target, np.asarray(v.verdict).tolist(), strict=True))
        self.log.append(
            {"k": int(meas.k), "t": float(meas.t), "measured": list(meas.ids),
             "observer": observer, "target": target, "verdict": verdict, "alone": alone}
        )  # fmt: skip

    def matrices(self, count: int) -> tuple[NDArray[np.int8], NDArray[np.bool_]]:
        """(N, K) verdict per vehicle and period (the strongest of its observers': misbehaving,
        then cooperative, then uncertain; -1 where not judged), and whether it was measured."""
        strength = np.full((self.n, count), -1, dtype=np.int8)
        measured = np.zeros((self.n, count), dtype=bool)
        for k, codes, s in self.periods:
            measured[codes, k] = True
            strength[codes, k] = s
        verdict = np.where(strength >= 0, UNRANK[np.maximum(strength, 0)], NOT_MEASURED)
        return verdict.astype(np.int8), measured

    def flagged(self) -> Marks:
        """Where vehicles were judged uncertain or misbehaving."""
        if not self.marks:
            return Marks(
                np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0, np.int8)
            )
        return Marks(
            np.concatenate([m[0] for m in self.marks]),
            np.concatenate([np.full(len(m[0]), m[1], dtype=np.int64) for m in self.marks]),
            np.concatenate([m[2] for m in self.marks]),
            np.concatenate([m[3] for m in self.marks]),
        )

    def pair_counts(self) -> dict[tuple[str, str], tuple[int, int, int]]:
        """(observer, target) → periods it judged the target cooperative, uncertain, misbehaving."""
        keys = sorted({(o, t) for o, t, _ in self.pairs})
        return {
            key: (self.pairs[(*key, 0)], self.pairs[(*key, 1)], self.pairs[(*key, 2)])
            for key in keys
        }
