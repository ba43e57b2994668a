"""Cleaning: :class:`~rulec.tracks.read.Fixes` in file order → :class:`Segments`, the fixes of the
selected vehicles sorted by vehicle and time, cut into segments at the gaps, without repeated
reports.

In order (docs/REPLAY.md, "Resampling"):

1. **selection**: the ``--ids`` and the ``--start``/``--end`` window (widened by the largest gap,
   so that the window's first and last instants can be interpolated);
2. **same time**: of two fixes of a vehicle at the same time, the first in the files is kept;
3. **stale**: a fix at the same position as the vehicle's previous fix is a repeated report (ADS-B
   repeats the last position it decoded), not a stop, and is dropped, unless it reports a speed of
   zero (a vehicle that says it stands still);
4. **gaps**: a track is cut where two fixes are more than ``max_gap`` seconds apart; nothing is
   interpolated across a cut;
5. **lone fixes**: a segment of one fix cannot be interpolated and is dropped.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rulec.tracks.read import Fixes

Bool = NDArray[np.bool_]
Int = NDArray[np.int64]


@dataclass(frozen=True)
class Segments:
    """Cleaned fixes sorted by (vehicle, t), and the segment and vehicle of each."""

    fixes: Fixes
    names: tuple[str, ...]  # the vehicles, sorted
    vehicle: Int  # (F,) index into names
    segment: Int  # (F,) segment number, non-decreasing
    dropped: Counter[str]  # reason → fixes dropped
    gaps: int  # cuts made at gaps

    @property
    def count(self) -> int:
        """Number of segments."""
        return int(self.segment[-1]) + 1 if len(self.segment) else 0


def clean(
    fixes: Fixes,
    max_gap: float,
    ids: Collection[str] | None = None,
    start: float | None = None,
    end: float | None = None,
) -> Segments:
    """Fixes → their Segments (the steps of the module's docstring, each counting what it drops)."""
    dropped: Counter[str] = Counter()
    fixes = _select(fixes, max_gap, ids, start, end, dropped)
    fixes = fixes.take(np.lexsort((fixes.t, fixes.ids)))
    fixes = _drop(fixes, _same_time(fixes), "same time as an earlier fix", dropped)
    fixes = _drop(fixes, _stale(fixes), "stale (position repeated)", dropped)
    lone = _lone(_cuts(fixes, max_gap))
    fixes = _drop(fixes, lone, "lone fix (no other within --max-gap)", dropped)
    cut = _cuts(fixes, max_gap)
    gaps = int(np.count_nonzero(cut & ~_new_vehicle(fixes)))
    names, vehicle = np.unique(fixes.ids, return_inverse=True)
    segment = np.cumsum(cut) - 1
    return Segments(
        fixes, tuple(str(n) for n in names), vehicle.astype(np.int64), segment, dropped, gaps
    )


def _select(
    fixes: Fixes,
    max_gap: float,
    ids: Collection[str] | None,
    start: float | None,
    end: float | None,
    dropped: Counter[str],
) -> Fixes:
    """The fixes of the vehicles in ``ids`` (all if None), from start - max_gap to end + max_gap."""
    keep = np.ones(len(fixes), dtype=bool)
    if ids is not None:
        keep &= np.isin(fixes.ids, np.asarray(sorted(ids), dtype=np.str_))
        dropped["not in --ids"] += int(np.count_nonzero(~keep))
    inside = np.ones(len(fixes), dtype=bool)
    if start is not None:
        inside &= fixes.t >= start - max_gap
    if end is not None:
        inside &= fixes.t <= end + max_gap
    dropped["outside --start/--end"] += int(np.count_nonzero(keep & ~inside))
    return fixes.take(keep & inside)


def _drop(fixes: Fixes, bad: Bool, reason: str, dropped: Counter[str]) -> Fixes:
    dropped[reason] += int(np.count_nonzero(bad))
    return fixes.take(~bad)


def _new_vehicle(fixes: Fixes) -> Bool:
    """(F,) True where a fix is the first of its vehicle (fixes sorted by vehicle)."""
    first = np.ones(len(fixes), dtype=bool)
    first[1:] = fixes.ids[1:] != fixes.ids[:-1]
    return first


def _same_time(fixes: Fixes) -> Bool:
    """(F,) True where a fix has the time of the vehicle's previous fix (sorted, stable)."""
    same = ~_new_vehicle(fixes)
    same[1:] &= fixes.t[1:] == fixes.t[:-1]
    return same


def _stale(fixes: Fixes) -> Bool:
    """(F,) True where a fix repeats the previous position of its vehicle without a zero speed."""
    stale = ~_new_vehicle(fixes)
    stale[1:] &= np.all(fixes.pos[1:] == fixes.pos[:-1], axis=1)
    stopped: Bool = fixes.speed == 0.0
    return stale & ~stopped


def _cuts(fixes: Fixes, max_gap: float) -> Bool:
    """(F,) True where a segment begins: a new vehicle, or more than max_gap after the last fix."""
    cut = _new_vehicle(fixes)
    cut[1:] |= np.diff(fixes.t) > max_gap
    return cut


def _lone(cut: Bool) -> Bool:
    """(F,) True where a fix is alone in its segment."""
    after = np.ones(len(cut), dtype=bool)
    after[:-1] = cut[1:]
    return cut & after
