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
from rulec.runtime import jit
from rulec.runtime.spatial import neighbour_slots

__all__ = [
    "around",
    "lower",
    "lower_reference",
    "margin",
    "pairs",
    "possibly_in",
    "reaches",
    "visibility",
    "visibility_reference",
]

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
    R = _all_round(core, P)
    if R is not None:
        from rulec.runtime import measured

        obs, tgt, u_obs, u_tgt = measured.pairs(pose, slots, mask, R, observers)
        if u_obs.size:  # decided by the reference, then in order again
            ok = _measurable(core, pose, P, u_obs, u_tgt, u_tgt)
            obs, tgt = np.concatenate([obs, u_obs[ok]]), np.concatenate([tgt, u_tgt[ok]])
            order = np.lexsort((obs, tgt))
            obs, tgt = obs[order], tgt[order]
        return obs, tgt
    obs = np.repeat(np.arange(pose.shape[0]), slots.shape[1])[mask.ravel()]
    tgt = slots.ravel()[mask.ravel()]
    if observers is not None:
        keep = observers[obs]
        obs, tgt = obs[keep], tgt[keep]
    if core.VISIBILITY == "table":
        ok = core.in_regions(_geo.relative(pose[tgt], pose[obs]), P[tgt]).any(axis=-1)
    else:
        ok = _measurable(core, pose, P, obs, tgt, tgt)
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
    R = _all_round(core, P)
    if R is not None:
        from rulec.runtime import measured

        row, slot, other, sees = measured.around(pose, slots, mask, R, obs, tgt)
        seen = sees == measured.IN
        u = np.flatnonzero(sees == measured.UNDECIDED)
        if u.size:
            seen[u] = _measurable(core, pose, P, obs[row[u]], tgt[row[u]], other[u])
    else:
        row, slot = np.nonzero(mask[tgt])
        o = obs[row]
        other = slots[tgt[row], slot]  # = slots[tgt][row, slot], without the (B, K) copy
        seen = _measurable(core, pose, P, o, tgt[row], other)
        seen = np.asarray(seen | (other == o), dtype=bool)
    if unseen:
        return row, slot, other, int(slots.shape[1]), seen
    return row[seen], slot[seen], other[seen], int(slots.shape[1]), seen[seen]


def _measurable(core: Any, pose: Float, P: Float, o: Int, h: Int, other: Int) -> Bool:
    """``core.measurable``: whether observers o measure the agents ``other`` (targets h) (E,)."""
    out: Bool = core.measurable(pose[o], P[o], pose[h], P[h], pose[other, None, :2])[:, 0]
    return out


def _all_round(core: Any, P: Float) -> Float | None:
    """The sensor ranges R (N,) where the agents' sensors see all round and the batch takes the
    compiled path (:func:`rulec.runtime.jit.use`), else None."""
    if core.VISIBILITY != "sensor" or not jit.use(P.shape[0]):
        return None
    R, fov = (
        np.broadcast_to(np.asarray(a, dtype=np.float64), P.shape[:1]) for a in core.footprint(P)
    )
    if np.any(fov < 2 * np.pi):
        return None
    return R


def lower(
    core: Any,
    tpose: Float,
    Pt: Float,
    V: Bool,
    row: Int,
    xy: Float,
    m: Float,
    rows: tuple[Float, Int] | None = None,
) -> tuple[Bool, Bool]:
    """``core.lower`` with one measured agent per entry → (x, exact) (B, NR).

    Target poses (B, D) and rows (B, NP) as measured, visibility V (B, NR); the measured agents'
    pairs ``row`` (E,) sorted, positions or poses ``xy`` (E, c) (what region filters read) and
    margins ``m`` (E,) of the positions (their error plus the target's). x is OR-ed per pair;
    a region is exact where V holds and no measured agent straddles its boundary. On the compiled
    path the kernel of :mod:`rulec.runtime.shapes` decides the entries it can, this code the
    others: the same (x, exact). ``rows``: (P (N, NP), tgt (B,)) where Pt = P[tgt], so that
    the regions' bounds are evaluated once per agent."""
    done = _lower_compiled(core, tpose, Pt, V, row, xy, m, rows)
    return lower_reference(core, tpose, Pt, V, row, xy, m) if done is None else done


def lower_reference(
    core: Any, tpose: Float, Pt: Float, V: Bool, row: Int, xy: Float, m: Float
) -> tuple[Bool, Bool]:
    """:func:`lower` in numpy, by ``core.lower`` in blocks."""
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


def _tables(core: Any, P: Float, rows: int) -> Any:
    """The regions' tables (:class:`rulec.runtime.shapes.Tables`) for the agents' rows P where a
    batch of ``rows`` takes the compiled kernels of :mod:`rulec.runtime.shapes`, else None."""
    if rows == 0 or not len(core.REGIONS) or not jit.use(rows):
        return None
    from rulec.runtime import shapes

    return shapes.tables(core, P)


def _lower_compiled(
    core: Any,
    tpose: Float,
    Pt: Float,
    V: Bool,
    row: Int,
    xy: Float,
    m: Float,
    rows: tuple[Float, Int] | None,
) -> tuple[Bool, Bool] | None:
    """:func:`lower` by the kernel, the undecided entries by ``core.lower``; None where the
    kernel does not run."""
    P, who = rows if rows is not None else (Pt, np.arange(Pt.shape[0]))
    regions = _tables(core, P, row.size)
    if regions is None:
        return None
    from rulec.runtime import shapes

    x, near = np.zeros(V.shape, dtype=bool), np.zeros(V.shape, dtype=bool)
    u = np.flatnonzero(shapes.lower_entries(tpose, xy, row, who, regions, m, x, near))
    if u.size:
        ones = np.ones((u.size, V.shape[1]), dtype=bool)
        x_u, exact_u = core.lower(tpose[row[u]], Pt[row[u]], ones, xy[u, None, :],
                                  ones[:, :1], m[u, None])  # fmt: skip
        np.logical_or.at(x, row[u], x_u)
        np.logical_or.at(near, row[u], ~exact_u)
    return x, V & ~near


def visibility(
    core: Any,
    tpose: Float,
    opose: Float,
    P: Float,
    tgt: Int,
    own: Int,
    m: Float,
    which: Int,
) -> Bool:
    """V (K, NR) of the pairs ``which`` (K,) of: target poses (B, D) as measured, observer poses
    (B, D), the agents' rows P (N, NP), each pair's target and observer (B,), the margins (B,):
    ``core.visibility`` in blocks that stay in cache. On the compiled path, for all-round
    sensors, the kernel of :mod:`rulec.runtime.shapes` decides the pairs it can,
    ``core.visibility`` the others: the same V."""
    regions = _tables(core, P, which.size) if core.VISIBILITY == "sensor" else None
    if regions is not None:
        from rulec.runtime import shapes

        R, fov = (np.broadcast_to(a, P.shape[:1]) for a in core.footprint(P))
        if not np.any(fov[own[which]] < 2 * np.pi):
            V, undecided = shapes.visible_pairs(tpose, opose, which, tgt, regions, R[own], m)
            u = np.flatnonzero(undecided)
            if u.size:
                V[u] = visibility_reference(core, tpose, opose, P, tgt, own, m, which[u])
            return V
    return visibility_reference(core, tpose, opose, P, tgt, own, m, which)


def visibility_reference(
    core: Any, tpose: Float, opose: Float, P: Float, tgt: Int, own: Int, m: Float, which: Int
) -> Bool:
    """:func:`visibility` in numpy, by ``core.visibility`` in blocks."""
    V = np.empty((which.size, len(core.REGIONS)), dtype=bool)
    for lo in range(0, which.size, BLOCK):  # in blocks that stay in cache
        s = which[lo : lo + BLOCK]
        V[lo : lo + s.size] = core.visibility(tpose[s], P[tgt[s]], opose[s], P[own[s]], m[s])
    return V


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
