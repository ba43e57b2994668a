"""Sensing geometry of the monitors: who measures whom, and the lower approximation (§4.5–6).

Input: a generated ``core`` and where everyone is (poses (N, POSE_COLUMNS): x, y, heading[,
altitude]; parameter rows (N, NP)). Output:
the (observer, target) pairs in which the observer measures the target, the agents each observer
measures around each target, and from their measured positions the lower approximation of the
target's sub-events and where it is exact. Nothing loops over agents: pairs come from the spatial
grid (:mod:`rulec.runtime.spatial`), and the lower approximation is evaluated on the (pair,
measured agent) entries in use only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rulec.runtime import geometry as _geo
from rulec.runtime.spatial import neighbour_slots

__all__ = ["around", "lower", "margin", "pairs", "possibly_in", "reaches"]

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]
SQRT2 = float(np.sqrt(2.0))
BLOCK = 8192
"""Entries (or pairs) evaluated together: the generated geometry's temporaries of a block stay
in cache, so that the cost grows with the entries and not faster."""


def margin(sigma: ArrayLike) -> Float:
    """σ (...) of a measured position (each axis) → the noise margin 3σ√2 (...) of §4.6."""
    out: Float = 3.0 * np.asarray(sigma, dtype=float) * SQRT2
    return out


def reaches(core: Any, P: Float) -> tuple[float, float]:
    """Parameter rows (N, NP) → (sensor reach, region reach): how far from an observer it can
    measure anything, and how far from an agent its regions extend (0 without regions)."""
    region = float(np.max(core.region_max_distances(np.zeros((P.shape[0], 2)), P), initial=0.0))
    if core.VISIBILITY == "table":
        return region, region
    R, _ = core.footprint(P)
    return float(np.max(R, initial=0.0)), region


def pairs(
    core: Any, pose: Float, P: Float, reach: float, observers: Bool | None = None
) -> tuple[Int, Int]:
    """Poses (N, D), rows (N, NP), the sensor reach and which agents observe (N,) (None: all) →
    every (observer, target) pair (B,) in which the observer measures the target: the target in
    its footprint, or, with a `table`, the observer inside one of the target's regions. Sorted by
    target, then observer."""
    slots, mask = neighbour_slots(pose[:, :2], reach)
    obs = np.repeat(np.arange(pose.shape[0]), slots.shape[1])[mask.ravel()]
    tgt = slots.ravel()[mask.ravel()]
    if observers is not None:
        keep = observers[obs]
        obs, tgt = obs[keep], tgt[keep]
    if core.VISIBILITY == "table":
        ok = core.in_regions(_geo.relative(pose[tgt], pose[obs]), P[tgt]).any(axis=-1)
    else:
        ok = core.measurable(pose[obs], P[obs], pose[tgt], P[tgt], pose[tgt, None, :2])[:, 0]
    order = np.lexsort((obs[ok], tgt[ok]))
    return obs[ok][order], tgt[ok][order]


def around(
    core: Any, pose: Float, P: Float, obs: Int, tgt: Int, radius: float, unseen: bool = False
) -> tuple[Int, Int, Int, int, Bool]:
    """The agents each pair's observer measures within ``radius`` of its target, the observer
    itself included: (pair, slot, agent, measured) (E,) sorted by pair, and the number of slots
    W. With ``unseen`` the agents around the target that the observer does not measure are
    listed too, with ``measured`` False (otherwise it is True throughout).

    Slot s of pair b is the s-th agent within ``radius`` of the target (the spatial grid's
    order), so that a source of noise can draw one sample per (pair, slot). What the observer's
    sensors pick up depends on where things are in ``pose`` (for a `table`, the target's pose
    places its regions)."""
    slots, mask = neighbour_slots(pose[:, :2], radius)
    row, slot = np.nonzero(mask[tgt])
    o, h = obs[row], tgt[row]
    other = slots[h, slot]  # = slots[tgt][row, slot], without the (B, K) copy
    seen = core.measurable(pose[o], P[o], pose[h], P[h], pose[other, None, :2])[:, 0]
    seen = np.asarray(seen | (other == o), dtype=bool)
    if unseen:
        return row, slot, other, int(slots.shape[1]), seen
    return row[seen], slot[seen], other[seen], int(slots.shape[1]), seen[seen]


def lower(
    core: Any, tpose: Float, Pt: Float, V: Bool, row: Int, xy: Float, m: Float
) -> tuple[Bool, Bool]:
    """``core.lower`` with one measured agent per entry → (x, exact) (B, NR).

    Target poses (B, D) and rows (B, NP) as measured, visibility V (B, NR); the measured agents'
    pairs ``row`` (E,) sorted, positions or poses ``xy`` (E, c) (what region filters read) and
    margins ``m`` (E,) of the positions (their error plus the target's). x is OR-ed per pair;
    a region is exact where V holds and no measured agent straddles its boundary."""
    n = row.size
    x_e, exact_e = np.empty((n, V.shape[1]), dtype=bool), np.empty((n, V.shape[1]), dtype=bool)
    for lo in range(0, n, BLOCK):  # blocks whose temporaries stay in cache
        at = slice(lo, min(lo + BLOCK, n))
        r, k = row[at], min(BLOCK, n - lo)
        x_e[at], exact_e[at] = core.lower(tpose[r], Pt[r], np.ones((k, V.shape[1]), dtype=bool),
                                          xy[at, None, :], np.ones((k, 1), dtype=bool),
                                          m[at, None])  # fmt: skip
    x, near = np.zeros_like(V), np.zeros_like(V)
    if n:
        first = np.flatnonzero(np.r_[True, row[1:] != row[:-1]])
        x[row[first]] = np.logical_or.reduceat(x_e, first, axis=0)
        near[row[first]] = np.logical_or.reduceat(~exact_e, first, axis=0)
    return x, V & ~near


def possibly_in(
    core: Any, tpose: Float, Pt: Float, shape: tuple[int, int], row: Int, xy: Float, m: Float
) -> Bool:
    """The regions (B, NR) = ``shape`` that some entry may be in, given its error: inside, or
    within its margin ``m`` (E,) of the boundary (entries as in :func:`lower`)."""
    out: Bool = np.zeros(shape, dtype=bool)
    if row.size == 0:
        return out
    ones = np.ones((row.size, 1), dtype=bool)
    everywhere = np.ones((row.size, shape[1]), dtype=bool)
    x_e, exact_e = core.lower(tpose[row], Pt[row], everywhere, xy[:, None, :], ones, m[:, None])
    np.logical_or.at(out, row, np.asarray(x_e, dtype=bool) | ~np.asarray(exact_e, dtype=bool))
    return out
