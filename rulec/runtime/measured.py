"""Who measures whom, compiled: positions, the neighbour slots of the spatial grid and the
observers' sensor ranges → the (observer, target) pairs (:func:`pairs`) and the agents each
pair's observer measures around its target (:func:`around`), and their measured poses
(:func:`positions`).

The kernels of :func:`rulec.runtime.sensing.pairs` and :func:`~rulec.runtime.sensing.around` on
the compiled path (:mod:`rulec.runtime.jit`), for sensors that see all round: one loop over the
targets (or pairs) and their neighbour slots, which writes the pairs in their final order (by
target, then observer) and the measured agents in the reference's (by pair, then slot) — no
gathers of poses and parameter rows per candidate, no sort. An agent measures a point within
its range R: the kernel takes ``hypot(dx, dy) <= R`` with the C library's ``hypot``, and trusts
it only where the two sides are more than :data:`rulec.runtime.shapes.TOL` of their size apart;
the other candidates (and any number not finite) are *undecided*, and the caller decides them by
the generated ``core.measurable``. The pairs and the measured agents are therefore the
reference's (tests/test_runtime_measured.py).

This module imports numba only through :func:`rulec.runtime.jit.njit`, and is imported only on
the compiled path.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import jit
from rulec.runtime.shapes import TOL

__all__ = ["around", "pairs", "positions"]

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]
IN, OUT, UNDECIDED = 1, 0, 2


@jit.njit
def _sees(xo: float, yo: float, x: float, y: float, r: float) -> int:
    """An observer at (xo, yo) with range r and a point (x, y) → IN, OUT or UNDECIDED."""
    d = math.hypot(x - xo, y - yo)
    if not (math.isfinite(d) and math.isfinite(r)):
        return UNDECIDED
    if abs(d - r) <= TOL * (1.0 + d + abs(r)):
        return UNDECIDED
    return IN if d <= r else OUT


def _pairs(
    px: Float, py: Float, slots: Int, counts: Int, R: Float, observers: Bool
) -> tuple[Int, Int, Int, Int, Int]:
    """For every target t (by index), its neighbours o (slots[t, :counts[t]]) that observe and
    whose range holds it → (observer, target) by target then observer, and the undecided
    candidates (observer, target); the numbers of each in the first two counts."""
    total = 0
    for t in range(px.shape[0]):
        total += counts[t]
    obs = np.empty(total, dtype=np.int64)
    tgt = np.empty(total, dtype=np.int64)
    u_obs = np.empty(total, dtype=np.int64)
    u_tgt = np.empty(total, dtype=np.int64)
    n = nu = 0
    for t in range(px.shape[0]):
        start = n
        for s in range(counts[t]):
            o = slots[t, s]
            if not observers[o]:
                continue
            seen = _sees(px[o], py[o], px[t], py[t], R[o])
            if seen == UNDECIDED:
                u_obs[nu], u_tgt[nu] = o, t
                nu += 1
            elif seen == IN:
                k = n  # insertion by observer index: the target's few observers in order
                while k > start and obs[k - 1] > o:
                    obs[k] = obs[k - 1]
                    k -= 1
                obs[k], tgt[n] = o, t
                n += 1
    sizes = np.array([n, nu], dtype=np.int64)
    return obs, tgt, u_obs, u_tgt, sizes


def _around(
    px: Float, py: Float, slots: Int, counts: Int, R: Float, obs: Int, tgt: Int
) -> tuple[Int, Int, Int, NDArray[np.int8]]:
    """For every pair b, the slots s of its target's neighbours → (pair, slot, agent, IN / OUT /
    UNDECIDED whether the pair's observer measures it) (E,) by pair then slot; the observer
    itself IN."""
    total = 0
    for b in range(obs.shape[0]):
        total += counts[tgt[b]]
    row = np.empty(total, dtype=np.int64)
    slot = np.empty(total, dtype=np.int64)
    other = np.empty(total, dtype=np.int64)
    seen = np.empty(total, dtype=np.int8)
    e = 0
    for b in range(obs.shape[0]):
        o, h = obs[b], tgt[b]
        for s in range(counts[h]):
            j = slots[h, s]
            row[e], slot[e], other[e] = b, s, j
            seen[e] = IN if j == o else _sees(px[o], py[o], px[j], py[j], R[o])
            e += 1
    return row, slot, other, seen


def _positions(
    pose: Float, other: Int, row: Int, slot: Int, obs: Int, noise: Float, out: Float
) -> None:
    """out (E, D) = the poses of the agents ``other`` (E,), their x and y plus the error
    noise[row, slot] (B, W, 2), 0 for the pair's observer itself (obs[row])."""
    for e in range(other.shape[0]):
        j, r = other[e], row[e]
        for c in range(pose.shape[1]):
            out[e, c] = pose[j, c]
        if j == obs[r]:
            out[e, 0] += 0.0  # as the reference adds its zero error: −0 becomes +0
            out[e, 1] += 0.0
        else:
            out[e, 0] += noise[r, slot[e], 0]
            out[e, 1] += noise[r, slot[e], 1]


_pairs_kernel = jit.njit(_pairs)
_around_kernel = jit.njit(_around)
_positions_kernel = jit.njit(_positions)


def _columns(pose: Float) -> tuple[Float, Float]:
    x: Float = np.ascontiguousarray(pose[:, 0], dtype=np.float64)
    y: Float = np.ascontiguousarray(pose[:, 1], dtype=np.float64)
    return x, y


def pairs(
    pose: Float, slots: Int, mask: Bool, R: Float, observers: Bool | None
) -> tuple[Int, Int, Int, Int]:
    """Poses (N, ≥2), the neighbour slots (N, K) and mask of the spatial grid (the sensor reach
    as radius), the sensor ranges R (N,) and which agents observe (N,) (None: all) → the pairs
    (observer, target) in which the observer measures the target, by target then observer, and
    the undecided candidates (observer, target), for the reference."""
    px, py = _columns(pose)
    counts = np.asarray(mask.sum(axis=1), dtype=np.int64)
    who = np.ones(px.size, dtype=bool) if observers is None else np.asarray(observers, dtype=bool)
    obs, tgt, u_obs, u_tgt, sizes = _pairs_kernel(
        px, py, np.ascontiguousarray(slots, dtype=np.int64), counts,
        np.ascontiguousarray(R, dtype=np.float64), who,
    )  # fmt: skip
    n, nu = int(sizes[0]), int(sizes[1])
    return obs[:n], tgt[:n], u_obs[:nu], u_tgt[:nu]


def around(
    pose: Float, slots: Int, mask: Bool, R: Float, obs: Int, tgt: Int
) -> tuple[Int, Int, Int, NDArray[np.int8]]:
    """Poses (N, ≥2), the neighbour slots (N, K) and mask of the spatial grid (the radius around
    the targets), the sensor ranges R (N,) and the pairs (observer, target) (B,) → every (pair,
    slot, agent) (E,) of the agents around each pair's target, by pair then slot, and whether
    the observer measures the agent (IN, OUT, or UNDECIDED: for the reference)."""
    px, py = _columns(pose)
    counts = np.asarray(mask.sum(axis=1), dtype=np.int64)
    return _around_kernel(
        px, py, np.ascontiguousarray(slots, dtype=np.int64), counts,
        np.ascontiguousarray(R, dtype=np.float64), np.ascontiguousarray(obs, dtype=np.int64),
        np.ascontiguousarray(tgt, dtype=np.int64),
    )  # fmt: skip


def positions(pose: Float, other: Int, row: Int, slot: Int, obs: Int, noise: Float) -> Float:
    """The measured poses (E, D) of the agents around the pairs' targets (:func:`around`'s
    (pair, slot, agent)): their poses (N, D), x and y with the error noise[row, slot] (B, W, 2)
    added, none for each pair's observer (obs (B,)) itself; the numbers of the numpy
    ``pose[other]`` plus ``noise[row, slot]`` (0 for the observer), addition for addition."""
    out = np.empty((other.size, pose.shape[1]))
    _positions_kernel(
        np.ascontiguousarray(pose, dtype=np.float64), np.ascontiguousarray(other, dtype=np.int64),
        np.ascontiguousarray(row, dtype=np.int64), np.ascontiguousarray(slot, dtype=np.int64),
        np.ascontiguousarray(obs, dtype=np.int64), np.ascontiguousarray(noise, dtype=np.float64),
        out,
    )  # fmt: skip
    return out
