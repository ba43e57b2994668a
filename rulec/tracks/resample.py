"""Resampling: :class:`~rulec.tracks.project.Tracks` and a ruleset's period T and substeps S →
:class:`Samples`, every vehicle's path at t_k + j·T/S (j = 0..S) for a block of periods k, and its
heading, speed and altitude at t_k.

Positions are interpolated linearly between the two fixes around each instant, never across a cut
(a gap of more than ``--max-gap``) and never beyond a track's first or last fix: a vehicle is
present in period k only if the whole of [t_k, t_{k+1}] lies within one segment. A heading is
interpolated along the shorter arc between the fixes' courses where both fixes have one, else it
is the direction of the path between them; a speed likewise (linear, else the path's length over
the time); where the vehicle did not move and no course is given, the heading is NaN.

Every instant of a block is located with one ``searchsorted`` over all vehicles: no loop over
vehicles or periods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rulec.tracks.project import Tracks, wrap

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]


@dataclass(frozen=True)
class Grid:
    """The instants of the replay: period k spans [start + k·period, start + (k+1)·period]."""

    start: float
    period: float
    substeps: int
    count: int  # periods

    def times(self, k0: int, k1: int) -> Float:
        """Periods k0..k1-1 → their instants (k1 - k0, S + 1), seconds."""
        k = np.arange(k0, k1, dtype=np.float64)[:, None]
        j = np.arange(self.substeps + 1, dtype=np.float64)[None, :]
        out = self.start + (k + j / self.substeps) * self.period
        return np.asarray(out, dtype=np.float64)


def grid_for(
    tracks: Tracks,
    period: float,
    substeps: int,
    start: float | None = None,
    end: float | None = None,
) -> Grid:
    """Tracks and the ruleset's timing → the grid of whole periods from ``start`` (default: the
    first fix) to ``end`` (default: the last fix)."""
    if not len(tracks.t):
        return Grid(start or 0.0, period, substeps, 0)
    lo = float(tracks.t.min()) if start is None else start
    hi = float(tracks.t.max()) if end is None else end
    count = max(0, math.floor((hi - lo) / period + 1e-9))
    return Grid(lo, period, substeps, count)


@dataclass(frozen=True)
class Located:
    """Where instants fall in the tracks: per (vehicle, instant) the fix before, the weight of the
    fix after, and whether the instant lies within a segment of the vehicle."""

    left: Int  # (N, M) index of the fix at or before (valid entries only)
    weight: Float  # (N, M) in [0, 1]
    valid: Bool  # (N, M)


def locate(tracks: Tracks, times: Float) -> Located:
    """Instants (M,) → their Located for every vehicle (N, M)."""
    n, f = len(tracks.names), len(tracks.t)
    if f == 0:
        shape = (n, len(times))
        return Located(np.zeros(shape, np.int64), np.zeros(shape), np.zeros(shape, bool))
    origin = float(tracks.t.min())
    width = float(tracks.t.max()) - origin + 1.0 + float(np.abs(times - origin).max(initial=0.0))
    keys = tracks.vehicle * width + (tracks.t - origin)
    query = np.arange(n)[:, None] * width + (times[None, :] - origin)
    left = np.searchsorted(keys, query, side="right") - 1
    inside = left >= 0
    left = np.clip(left, 0, f - 1)
    last = np.ones(f, dtype=bool)
    last[:-1] = tracks.segment[1:] != tracks.segment[:-1]
    at_end = last[left] & (tracks.t[left] == times[None, :])
    left = np.where(at_end & (left > 0), left - 1, left)  # the last fix: use the piece before it
    right = np.clip(left + 1, 0, f - 1)
    valid = (
        inside
        & (tracks.vehicle[left] == np.arange(n)[:, None])
        & (right == left + 1)
        & (tracks.segment[right] == tracks.segment[left])
        & (tracks.t[left] <= times[None, :])
        & (times[None, :] <= tracks.t[right])
    )
    span = tracks.t[right] - tracks.t[left]
    with np.errstate(invalid="ignore", divide="ignore"):
        weight = np.where(valid, (times[None, :] - tracks.t[left]) / span, 0.0)
    return Located(left, np.clip(weight, 0.0, 1.0), valid)


@dataclass(frozen=True)
class Samples:
    """The vehicles over periods k0 .. k0 + K - 1 (N vehicles, S substeps). Where a vehicle is not
    present in a period its entries are NaN."""

    k0: int
    present: Bool  # (N, K) the whole period within one segment
    path: Float  # (N, K, S + 1, 2) positions at t_k + j T/S
    heading: Float  # (N, K) at t_k, radians (NaN: not known)
    speed: Float  # (N, K) at t_k, m/s (NaN: not known)
    alt: Float  # (N, K) at t_k, m (NaN: not known)


def resample(tracks: Tracks, grid: Grid, k0: int, k1: int) -> Samples:
    """Tracks on the grid's periods k0..k1-1 → their Samples."""
    times = grid.times(k0, k1)  # (K, S + 1)
    n, k, s1 = len(tracks.names), k1 - k0, grid.substeps + 1
    at = locate(tracks, times.reshape(-1))
    xy = _lerp(tracks.xy, at)  # (N, K·(S+1), 2)
    seg = np.where(at.valid, tracks.segment[at.left], -1).reshape(n, k, s1)
    present = np.all(seg == seg[..., :1], axis=-1) & (seg[..., 0] >= 0)
    path = np.where(present[..., None, None], xy.reshape(n, k, s1, 2), np.nan)
    start = Located(
        at.left.reshape(n, k, s1)[..., 0],
        at.weight.reshape(n, k, s1)[..., 0],
        present,
    )
    heading, speed = _motion(tracks, start)
    alt = np.where(present, _lerp(tracks.alt[:, None], start)[..., 0], np.nan)
    return Samples(k0, present, path, heading, speed, alt)


def _lerp(values: Float, at: Located) -> Float:
    """Per-fix values (F, D) → interpolated at the located instants (..., D), NaN where invalid."""
    lo = values[at.left]
    hi = values[np.minimum(at.left + 1, len(values) - 1)]
    w = at.weight[..., None]
    out = lo + w * (hi - lo)
    return np.where(at.valid[..., None], out, np.nan)


def _motion(tracks: Tracks, at: Located) -> tuple[Float, Float]:
    """Heading and speed at the located instants: the file's, interpolated where both fixes
    around have one, else the path's between them."""
    lo, hi = at.left, np.minimum(at.left + 1, len(tracks.t) - 1)
    step = tracks.xy[hi] - tracks.xy[lo]
    dt = tracks.t[hi] - tracks.t[lo]
    length = np.hypot(step[..., 0], step[..., 1])
    moved = length > 0
    path_heading = np.where(moved, np.arctan2(step[..., 1], step[..., 0]), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        path_speed = np.where(dt > 0, length / dt, np.nan)
    h0, h1 = tracks.heading[lo], tracks.heading[hi]
    given = wrap(h0 + at.weight * wrap(h1 - h0))
    heading = np.where(np.isfinite(h0) & np.isfinite(h1), given, path_heading)
    s0, s1 = tracks.speed[lo], tracks.speed[hi]
    speed = np.where(np.isfinite(s0) & np.isfinite(s1), s0 + at.weight * (s1 - s0), path_speed)
    return np.where(at.valid, heading, np.nan), np.where(at.valid, speed, np.nan)
