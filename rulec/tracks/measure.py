"""Measurements: :class:`~rulec.tracks.resample.Samples` and a ruleset's states → one
:class:`rulec.Measurements` per period, what ``rulec.Monitor`` reads.

Each state of the ruleset is filled from one measured quantity (:data:`QUANTITIES`), by
:func:`state_map`: the pose's x and y states from the projected position, the pose's heading and
altitude states (if they are plain states) from the heading and the altitude, a state named as
in :data:`BY_NAME` from that quantity, and any state from what ``--state NAME=QUANTITY`` says. A
state that none of these fill is an error that names it. In a period, a vehicle is measured if it
is present (:mod:`~rulec.tracks.resample`) and every quantity its states need is known at t_k;
the others are counted per reason, never guessed.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rulec import expr as ex
from rulec.model import Model
from rulec.runtime.monitor import Measurements
from rulec.tracks.resample import Grid, Samples

QUANTITIES = ("x", "y", "heading", "speed", "alt")
BY_NAME = {
    "v": "speed",
    "speed": "speed",
    "vel": "speed",
    "z": "alt",
    "h": "alt",
    "alt": "alt",
    "altitude": "alt",
}
"""Default quantity of a state by its name (other than the pose's x, y and heading states)."""


class StateError(Exception):
    """Ruleset states that the tracks cannot fill; the message names them and the fix."""


@dataclass(frozen=True)
class StateMap:
    """The ruleset's states (in ``core.STATES`` order) and the quantity that fills each."""

    states: tuple[str, ...]
    quantities: tuple[str, ...]

    def describe(self) -> str:
        return ", ".join(f"{s}={q}" for s, q in zip(self.states, self.quantities, strict=True))


def parse_states(text: str) -> dict[str, str]:
    """``"psi=heading,v=speed"`` → {"psi": "heading", "v": "speed"}, quantities checked."""
    out: dict[str, str] = {}
    for item in filter(None, (p.strip() for p in text.split(","))):
        name, eq, q = (s.strip() for s in item.partition("="))
        if not eq or not name:
            raise StateError(f"--state: expected STATE=QUANTITY, got {item!r}")
        if q not in QUANTITIES:
            raise StateError(
                f"--state: unknown quantity {q!r} for {name}; use one of {', '.join(QUANTITIES)}"
            )
        out[name] = q
    return out


def state_map(model: Model, overrides: Mapping[str, str] | None = None) -> StateMap:
    """The Model and the ``--state`` pairs → the StateMap; StateError for a state named that the
    ruleset does not have, or states that nothing fills."""
    names = tuple(model.state_names)
    overrides = dict(overrides or {})
    unknown = [s for s in overrides if s not in names]
    if unknown:
        raise StateError(
            f"--state: the ruleset has no state {unknown[0]!r}; its states are {', '.join(names)}"
        )
    pose = {"x": model.pose.x, "y": model.pose.y, "heading": model.pose.heading,
            "alt": getattr(model.pose, "altitude", None)}  # fmt: skip
    chosen: dict[str, str] = {}
    for q, e in pose.items():
        if isinstance(e, ex.Ref) and e.kind == "state":
            chosen[e.name] = q
    for s in names:
        if s not in chosen and s in BY_NAME:
            chosen[s] = BY_NAME[s]
    chosen.update(overrides)
    missing = [s for s in names if s not in chosen]
    if missing:
        listed = ("states " if len(missing) > 1 else "state ") + ", ".join(missing)
        raise StateError(
            f"the tracks cannot fill the ruleset's {listed}: "
            f"a track gives {', '.join(QUANTITIES)}; map each with --state {missing[0]}=QUANTITY"
        )
    return StateMap(names, tuple(chosen[s] for s in names))


def measurements(
    samples: Samples,
    names: Sequence[str],
    smap: StateMap,
    grid: Grid,
    sigma: float,
    pose_columns: int = 3,
) -> tuple[list[Measurements], Counter[str]]:
    """Samples of a block of periods → one Measurements per period with a vehicle measured in
    it, and the (vehicle, period) entries left out, per reason. ``pose_columns``: 3 (x, y,
    heading) or 4 (and altitude, ``core.POSE_COLUMNS`` of a pose with an altitude)."""
    needed = set(smap.quantities) | {"heading"} | ({"alt"} if pose_columns == 4 else set())
    values = {"heading": samples.heading, "speed": samples.speed, "alt": samples.alt}
    known = samples.present.copy()
    skipped: Counter[str] = Counter()
    for q in ("heading", "speed", "alt"):
        if q in needed:
            gone = known & ~np.isfinite(values[q])
            skipped[f"no {q} known"] += int(np.count_nonzero(gone))
            known &= ~gone
    out = []
    ids = np.asarray(names, dtype=object)
    for j in np.flatnonzero(known.any(axis=0)).tolist():
        out.append(_period(samples, ids, known[:, j], j, smap, grid, sigma, values, pose_columns))
    return out, skipped


def _period(
    samples: Samples,
    ids: NDArray[np.object_],
    who: NDArray[np.bool_],
    j: int,
    smap: StateMap,
    grid: Grid,
    sigma: float,
    values: Mapping[str, NDArray[np.float64]],
    pose_columns: int,
) -> Measurements:
    """Column j of a block → the Measurements of the vehicles ``who`` (N,)."""
    path = samples.path[who, j]  # (n, S + 1, 2)
    got = {"x": path[:, 0, 0], "y": path[:, 0, 1], **{q: v[who, j] for q, v in values.items()}}
    columns = ["x", "y", "heading", "alt"][:pose_columns]
    pose = np.stack([got[c] for c in columns], axis=1)
    state = np.stack([got[q] for q in smap.quantities], axis=1).reshape(len(path), -1)
    k = samples.k0 + j
    return Measurements(
        k=k,
        t=grid.start + k * grid.period,
        ids=[str(i) for i in ids[who]],
        pose=pose,
        state=state,
        path=path,
        sigma=sigma,
    )
