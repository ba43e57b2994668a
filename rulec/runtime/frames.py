"""Frames: what a robot measures in a period and what it concludes, as bytes for a network.

A frame is a NumPy ``.npz`` archive (``numpy.savez``, read with ``allow_pickle=False``: never
pickle) of named arrays, one of them ``meta``: UTF-8 JSON (the frame's kind and format, the
period, the ids, names and small settings). Two kinds (docs/NETWORK.md):

- ``observations``: one robot's :class:`~rulec.runtime.monitor.Observations` rows of a period (the
  pairs it observes, its measurements of the agents around each target, the measured paths),
  its neighbours in the period (whom it hears), and the roster (each id's agent type,
  parameters, and the mode known before the first period);
- ``verdicts``: the :class:`~rulec.runtime.monitor.PeriodVerdicts` rows of one robot's pairs,
  with the consensus rounds per target, and its counts.

Only numpy and the standard library are used, as everywhere in :mod:`rulec.runtime`.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime.faults import Crash, FaultPlan, Partition
from rulec.runtime.monitor import Agent, Observations, PeriodVerdicts

__all__ = [
    "FORMAT",
    "FrameError",
    "ObservationsFrame",
    "VerdictsFrame",
    "observations_frame",
    "pack",
    "plan_json",
    "plan_of",
    "read_observations",
    "read_verdicts",
    "rows_of",
    "unpack",
    "verdicts_frame",
]

FORMAT = 1
"""The version of both kinds of frame; a frame of another version does not read."""
MAX_FRAME = 256 << 20  # bytes
Bool = NDArray[np.bool_]
Int = NDArray[np.int64]

_OBS = (
    "observer",
    "target",
    "pose",
    "state",
    "sigma",
    "observer_pose",
    "seen_pair",
    "seen_pose",
    "seen_sigma",
    "wholly",
    "observer_sigma",
    "seen_outside",
)
_VERDICTS = (
    "observer",
    "target",
    "verdict",
    "alone",
    "candidates",
    "distances",
    "agreed",
    "known",
    "measured",
)


class FrameError(ValueError):
    """Bytes that are not a frame of this format and kind; the message says what is wrong."""


def pack(meta: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]]) -> bytes:
    """Meta (JSON-able) and named arrays (numbers or booleans) → the bytes of a frame."""
    text = json.dumps({**meta, "format": FORMAT}, separators=(",", ":"), allow_nan=False)
    buf = io.BytesIO()
    data = {"meta": np.frombuffer(text.encode("utf-8"), dtype=np.uint8)}
    for name, a in arrays.items():
        arr = np.asarray(a)
        if arr.dtype == object:
            raise ValueError(f"frame array {name!r} holds Python objects; only numbers go")
        data[name] = arr
    np.savez(buf, **data)  # type: ignore[arg-type]
    return buf.getvalue()


def unpack(data: bytes, kind: str) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
    """The bytes of a frame of ``kind`` → (meta, arrays); FrameError for anything else."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise FrameError(f"a frame is bytes, not {type(data).__name__}")
    if len(data) > MAX_FRAME:
        raise FrameError(f"{len(data)} bytes: larger than a frame may be ({MAX_FRAME})")
    try:
        with np.load(io.BytesIO(bytes(data)), allow_pickle=False) as z:
            arrays = {name: z[name] for name in z.files}
        meta = json.loads(bytes(arrays.pop("meta")).decode("utf-8"))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as e:
        raise FrameError(f"not a rulec frame: {e}") from None
    if not isinstance(meta, dict):
        raise FrameError("the frame's meta is not a JSON object")
    if meta.get("format") != FORMAT:
        raise FrameError(f"frame format {meta.get('format')!r}; this runtime reads {FORMAT}")
    if meta.get("kind") != kind:
        raise FrameError(f"a frame of kind {meta.get('kind')!r}, not {kind!r}")
    return meta, arrays


def _need(meta: Mapping[str, Any], name: str, kind: type | tuple[type, ...]) -> Any:
    value = meta.get(name)
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        raise FrameError(f"the frame's meta has no valid {name!r}")
    return value


def _ids(meta: Mapping[str, Any], name: str) -> tuple[str, ...]:
    ids = _need(meta, name, list)
    if not all(isinstance(i, str) and i for i in ids):
        raise FrameError(f"the frame's {name!r} are not all non-empty names")
    return tuple(ids)


# --- observations ------------------------------------------------------------------------------


@dataclass(frozen=True)
class ObservationsFrame:
    """One robot's period: its observations (rows whose observer is ``robot``), the robots it
    hears in the period, and the roster of the period's ids."""

    robot: str
    observations: Observations
    neighbours: tuple[str, ...]
    agents: Mapping[str, Agent] = field(default_factory=dict)
    faults: FaultPlan | None = None  # a simulator's plan of message faults, if any
    liars: Mapping[str, Any] | None = None  # a simulator's liar plan, as JSON, if any


def rows_of(obs: Observations, observer: int) -> Observations:
    """The rows of ``obs`` whose observer is index ``observer``, with their seen entries."""
    own = np.asarray(obs.observer) == observer
    rows = np.flatnonzero(own)
    renumber = np.full(own.size, -1, dtype=np.int64)
    renumber[rows] = np.arange(rows.size)
    pair = np.asarray(obs.seen_pair, dtype=np.int64)
    seen = np.flatnonzero(own[pair]) if pair.size else pair

    def pick(name: str, index: Int) -> NDArray[Any]:
        return np.asarray(getattr(obs, name))[index]

    return Observations(
        k=obs.k,
        t=obs.t,
        ids=obs.ids,
        observer=pick("observer", rows),
        target=pick("target", rows),
        pose=pick("pose", rows),
        state=pick("state", rows),
        sigma=pick("sigma", rows),
        observer_pose=pick("observer_pose", rows),
        seen_pair=renumber[pair[seen]],
        seen_pose=pick("seen_pose", seen),
        seen_sigma=pick("seen_sigma", seen),
        path=None if obs.path is None else pick("path", rows),
        wholly=pick("wholly", rows),
        substeps=obs.substeps,
        observer_sigma=pick("observer_sigma", rows),
        seen_outside=pick("seen_outside", seen),
        finite=obs.finite,
    )


def observations_frame(
    robot: str,
    obs: Observations,
    neighbours: Sequence[str],
    agents: Mapping[str, Agent] | None = None,
    faults: FaultPlan | None = None,
    liars: Mapping[str, Any] | None = None,
) -> bytes:
    """A robot's observations of a period (only its rows are kept), the ids it hears, the
    roster (id → Agent), a simulator's fault plan and its liar plan (JSON,
    ``rulec.sim.liars.plan_json``) → the bytes of an ``observations`` frame."""
    mine = rows_of(obs, obs.ids.index(robot)) if robot in obs.ids else None
    if mine is None:
        raise ValueError(f"robot {robot!r} is not among the period's ids")
    arrays = {name: np.asarray(getattr(mine, name)) for name in _OBS}
    if mine.path is not None:
        arrays["path"] = np.asarray(mine.path)
    roster = {
        name: {"type": a.type, "params": dict(a.params), "mode": a.mode}
        for name, a in (agents or {}).items()
    }
    meta = {
        "kind": "observations",
        "robot": robot,
        "k": int(mine.k),
        "t": float(mine.t),
        "ids": list(mine.ids),
        "neighbours": list(neighbours),
        "substeps": mine.substeps,
        "finite": bool(mine.finite),
        "agents": roster,
    }
    if faults is not None:
        meta["faults"] = plan_json(faults)
    if liars is not None:
        meta["liars"] = dict(liars)
    return pack(meta, arrays)


def read_observations(data: bytes) -> ObservationsFrame:
    """The bytes of an ``observations`` frame → its contents; FrameError if they are not one or
    do not make valid Observations."""
    meta, arrays = unpack(data, "observations")
    ids = _ids(meta, "ids")
    robot = _need(meta, "robot", str)
    neighbours = _ids(meta, "neighbours")
    missing = [n for n in (robot, *neighbours) if n not in ids]
    if missing:
        raise FrameError(f"the frame names {missing[0]!r}, which is not among its ids")
    absent = [name for name in _OBS if name not in arrays]
    if absent:
        raise FrameError(f"the frame has no array {absent[0]!r}")
    substeps = meta.get("substeps")
    if substeps is not None and not isinstance(substeps, int):
        raise FrameError("the frame's substeps is not a whole number")
    agents = {}
    for name, a in _need(meta, "agents", dict).items():
        try:
            agents[name] = Agent(str(a["type"]), dict(a["params"]), a["mode"])
        except (KeyError, TypeError, ValueError):
            raise FrameError(f"the frame's roster entry of {name!r} is not valid") from None
    try:
        obs = Observations(
            k=_need(meta, "k", int),
            t=float(_need(meta, "t", (int, float))),
            ids=ids,
            path=arrays.get("path"),
            substeps=substeps,
            finite=bool(meta.get("finite", True)),
            **{name: arrays[name] for name in _OBS},
        )
    except (ValueError, TypeError) as e:
        raise FrameError(f"the frame's observations are not valid: {e}") from None
    if np.any(np.asarray(obs.observer) != ids.index(robot)):
        raise FrameError(f"the frame has rows of observers other than {robot!r}")
    plan = None if meta.get("faults") is None else plan_of(meta["faults"])
    liars = meta.get("liars")
    if liars is not None and not isinstance(liars, dict):
        raise FrameError("the frame's liar plan is not a JSON object")
    return ObservationsFrame(robot, obs, neighbours, agents, plan, liars)


def _end(t: float) -> float | None:
    return None if math.isinf(t) else float(t)


def plan_json(plan: FaultPlan) -> dict[str, Any]:
    """A fault plan as JSON (an end at infinity as null)."""
    return {
        "seed": plan.seed,
        "loss": plan.loss,
        "delay": list(plan.delay),
        "period": plan.period,
        "partitions": [
            {"groups": [sorted(g) for g in p.groups], "start": p.start, "end": _end(p.end)}
            for p in plan.partitions
        ],
        "crashes": [{"robot": c.robot, "start": c.start, "end": _end(c.end)} for c in plan.crashes],
    }


def plan_of(data: Any) -> FaultPlan:
    """JSON of :func:`plan_json` → the plan; FrameError if it is not one."""

    def end(v: Any) -> float:
        return math.inf if v is None else float(v)

    try:
        return FaultPlan(
            seed=int(data["seed"]),
            loss=float(data["loss"]),
            delay=(int(data["delay"][0]), int(data["delay"][1])),
            partitions=tuple(
                Partition(
                    tuple(frozenset(str(r) for r in g) for g in p["groups"]),
                    float(p["start"]),
                    end(p["end"]),
                )
                for p in data["partitions"]
            ),
            crashes=tuple(
                Crash(str(c["robot"]), float(c["start"]), end(c["end"])) for c in data["crashes"]
            ),
            period=float(data["period"]),
        )
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise FrameError(f"the frame's fault plan is not valid: {e}") from None


# --- verdicts ----------------------------------------------------------------------------------


_OPTIONAL = ("predicted", "resolved", "own", "own_exact", "forced")


@dataclass(frozen=True)
class VerdictsFrame:
    """One robot's verdicts of a period, with what a collector needs to assemble a team's:
    the consensus rounds {target index: rounds} of its rows (the verdicts' ``own_exact`` is
    each row's visibility in the consensus), and counts (bundles sent and dropped, by reason)."""

    robot: str
    verdicts: PeriodVerdicts
    rounds: Mapping[int, int]
    counts: Mapping[str, int] = field(default_factory=dict)
    seconds: float = 0.0  # the wall time of the period at the robot
    decided: NDArray[np.int64] | None = None  # (B,) the round each row was decided in
    fates: NDArray[np.int64] | None = None  # (C, 2) (due round, delay) of the copies sent
    exchanges: int = 0  # the rounds the robot ran


def verdicts_frame(
    robot: str,
    v: PeriodVerdicts,
    rounds: Mapping[int, int],
    counts: Mapping[str, int] | None = None,
    seconds: float = 0.0,
    decided: NDArray[np.int64] | None = None,
    fates: NDArray[np.int64] | None = None,
    exchanges: int = 0,
) -> bytes:
    """A robot's verdicts of a period (and the round each row was decided in) → the bytes of a
    ``verdicts`` frame."""
    arrays: dict[str, NDArray[Any]] = {name: np.asarray(getattr(v, name)) for name in _VERDICTS}
    for name in _OPTIONAL:
        value = getattr(v, name)
        if value is not None:
            arrays[name] = np.asarray(value)
    if decided is not None:
        arrays["decided"] = np.asarray(decided, dtype=np.int64)
    if fates is not None:
        arrays["fates"] = np.asarray(fates, dtype=np.int64).reshape(-1, 2)
    meta = {
        "kind": "verdicts",
        "robot": robot,
        "k": int(v.k),
        "ids": list(v.ids),
        "rounds": {str(t): int(r) for t, r in rounds.items()},
        "counts": {str(c): int(n) for c, n in (counts or {}).items()},
        "seconds": float(seconds),
        "exchanges": int(exchanges),
    }
    return pack(meta, arrays)


def read_verdicts(data: bytes) -> VerdictsFrame:
    """The bytes of a ``verdicts`` frame → its contents; FrameError if they are not one."""
    meta, arrays = unpack(data, "verdicts")
    absent = [name for name in _VERDICTS if name not in arrays]
    if absent:
        raise FrameError(f"the frame has no array {absent[0]!r}")
    try:
        rounds = {int(t): int(r) for t, r in _need(meta, "rounds", dict).items()}
        counts = {str(c): int(n) for c, n in _need(meta, "counts", dict).items()}
    except (TypeError, ValueError):
        raise FrameError("the frame's rounds or counts are not whole numbers") from None
    b = arrays["observer"].shape[0] if arrays["observer"].ndim == 1 else -1
    present = [n for n in (*_VERDICTS, *_OPTIONAL, "decided") if n in arrays]
    if b < 0 or any(arrays[name].shape[:1] != (b,) for name in present):
        raise FrameError("the frame's arrays do not have one row per pair")

    def opt(name: str, dtype: Any) -> Any:
        return arrays[name].astype(dtype) if name in arrays else None

    v = PeriodVerdicts(
        observer=arrays["observer"].astype(np.int64),
        target=arrays["target"].astype(np.int64),
        verdict=arrays["verdict"].astype(np.int64),
        alone=arrays["alone"].astype(np.int64),
        candidates=arrays["candidates"].astype(bool),
        distances=arrays["distances"].astype(np.float64),
        agreed=arrays["agreed"].astype(bool),
        known=arrays["known"].astype(bool),
        predicted=opt("predicted", np.float64),
        measured=arrays["measured"].astype(np.float64),
        rounds={},
        resolved=opt("resolved", bool),
        ids=_ids(meta, "ids"),
        k=_need(meta, "k", int),
        own=opt("own", bool),
        own_exact=opt("own_exact", bool),
        forced=opt("forced", bool),
    )
    seconds = meta.get("seconds", 0.0)
    return VerdictsFrame(
        _need(meta, "robot", str),
        v,
        rounds,
        counts,
        float(seconds) if isinstance(seconds, int | float) else 0.0,
        opt("decided", np.int64),
        opt("fates", np.int64),
        int(meta.get("exchanges", 0)) if isinstance(meta.get("exchanges", 0), int) else 0,
    )
