"""Verification (eq. 9) and the verdict of one period (LANGUAGE.md §4.9–10), vectorised."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rulec.runtime import jit

__all__ = [
    "COOPERATIVE",
    "DISTANCES",
    "MISBEHAVING",
    "UNCERTAIN",
    "UNDECLARED",
    "VERDICTS",
    "BoxVerdict",
    "SetVerdict",
    "aligned",
    "aligned_paths",
    "any_last",
    "box_distance",
    "distance_in",
    "distance_of",
    "hausdorff",
    "hausdorff_paths",
    "predict",
    "verdict",
    "verify",
    "verify_box",
    "verify_sets",
]

COOPERATIVE, UNCERTAIN, MISBEHAVING = 0, 1, 2
VERDICTS = ("cooperative", "uncertain", "misbehaving")


def hausdorff(a: ArrayLike, b: ArrayLike) -> Any:
    """Point samples a (..., N, d) and b (..., M, d) → their Hausdorff distance (...).

    max(max over a of the distance to the nearest b, max over b of the distance to the nearest a).
    """
    pa = np.asarray(a, dtype=np.float64)
    pb = np.asarray(b, dtype=np.float64)
    diff = pa[..., :, None, :] - pb[..., None, :, :]
    d = np.sqrt(np.sum(diff * diff, axis=-1))
    return np.maximum(d.min(axis=-1).max(axis=-1), d.min(axis=-2).max(axis=-1))


def aligned(a: ArrayLike, b: ArrayLike) -> Any:
    """Point samples a, b (..., N, d) taken at the same times → their time-aligned distance
    (...): the largest distance between the samples of one time, max_i |a_i − b_i|."""
    diff = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    return np.sqrt(np.sum(diff * diff, axis=-1)).max(axis=-1)


@np.errstate(all="ignore")  # IEEE arithmetic: a path past the float range gives inf, silently
def aligned_paths(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Paths a, b (C, S, 2) → their time-aligned distances (C,) (:func:`aligned`); NaN where a
    sample is NaN."""
    dx = a[..., 0] - b[..., 0]
    dy = a[..., 1] - b[..., 1]
    out: NDArray[np.float64] = np.sqrt((dx * dx + dy * dy).max(axis=-1))
    return out


DISTANCES = ("aligned", "hausdorff")
"""The distances of predicted and measured paths a ruleset may choose (`distance`, §4.9); a
ruleset that declares none is compiled with ``aligned`` (``DISTANCE`` of its generated core)."""
UNDECLARED = "hausdorff"
"""The distance of a package generated before `distance` existed (its core has no ``DISTANCE``):
the Hausdorff distance it was compiled with, so that its verdicts stay those it gave."""


def distance_in(core: Any) -> str:
    """A generated core → the name of its distance (:data:`DISTANCES`)."""
    return str(getattr(core, "DISTANCE", UNDECLARED))


def distance_of(name: str) -> Callable[..., NDArray[np.float64]]:
    """A distance's name (:data:`DISTANCES`) → paths a (C, S, 2), measured paths b, and
    optionally ``rows`` (C,), the row of b of each path (default: b is (C, S, 2) too) →
    distances (C,).

    Where a call's paths take the compiled path (:func:`rulec.runtime.jit.use`) the kernels of
    :mod:`rulec.runtime.distances`, which give the numbers of :func:`aligned_paths` and
    :func:`hausdorff_paths` (the reference) bit for bit without gathering b."""
    if name not in DISTANCES:
        raise ValueError(f"unknown distance {name!r}; expected one of {DISTANCES}")
    reference = aligned_paths if name == "aligned" else hausdorff_paths

    def distance(a: Any, b: Any, rows: Any = None) -> NDArray[np.float64]:
        if jit.use(len(a)):
            from rulec.runtime.distances import compiled

            return compiled(name)(a, b, rows)
        pb = np.asarray(b, dtype=np.float64)
        return reference(np.asarray(a, dtype=np.float64), pb if rows is None else pb[rows])

    return distance


CHUNK = 64  # candidate paths per block of hausdorff_paths (its buffers stay in cache)


@np.errstate(all="ignore")  # IEEE arithmetic: a path past the float range gives inf, silently
def hausdorff_paths(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Paths a, b (C, S, 2) → their Hausdorff distances (C,), in blocks of CHUNK rows.

    The same numbers as :func:`hausdorff` (squared distances summed in the same order; the square
    root, being monotone, is taken after the min and max), on contiguous coordinates and reused
    buffers that stay in cache.
    """
    ax, ay, bx, by = (np.ascontiguousarray(p[..., i]) for p in (a, b) for i in (0, 1))
    out = np.empty(a.shape[0])
    block = (min(CHUNK, a.shape[0]), a.shape[1], b.shape[1])
    dx, dy = np.empty(block), np.empty(block)
    for lo in range(0, a.shape[0], CHUNK):
        rows = slice(lo, lo + CHUNK)
        x, y = dx[: out[rows].size], dy[: out[rows].size]
        np.subtract(ax[rows, :, None], bx[rows, None, :], out=x)
        np.subtract(ay[rows, :, None], by[rows, None, :], out=y)
        np.multiply(x, x, out=x)
        np.multiply(y, y, out=y)
        np.add(x, y, out=x)
        out[rows] = np.maximum(x.min(axis=2).max(axis=1), x.min(axis=1).max(axis=1))
    result: NDArray[np.float64] = np.sqrt(out)
    return result


def any_last(x: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Booleans (..., K) → whether any is true along the last axis (...): ``x.any(axis=-1)``,
    one column at a time (numpy reduces a short last axis row by row: 5 ms for (90000, 3) where
    the columns take 0.3 ms)."""
    out = np.zeros(x.shape[:-1], dtype=bool)
    for j in range(x.shape[-1]):
        out |= x[..., j]
    return out


def verdict(
    within: ArrayLike, forced: ArrayLike, resolved: ArrayLike | None = None
) -> NDArray[np.int64]:
    """Candidates within accuracy (B, n_modes) and δ's robust choices (B, n_modes) → (B,) codes.

    ``MISBEHAVING`` if no candidate is within accuracy; ``COOPERATIVE`` if one within accuracy is
    δ's choice under every completion of the unknowns; else ``UNCERTAIN``. ``resolved`` (B,
    n_modes), if given, says which candidates' distances were decided (:func:`verify_box`): one
    within accuracy only because its prediction could not be resolved never makes the period
    ``COOPERATIVE``.
    """
    w = np.asarray(within, dtype=bool)
    f = np.asarray(forced, dtype=bool)
    sure = w & f if resolved is None else w & f & np.asarray(resolved, dtype=bool)
    out = np.full(w.shape[:-1], UNCERTAIN, dtype=np.int64)
    out[any_last(sure)] = COOPERATIVE
    out[~any_last(w)] = MISBEHAVING
    return out


def predict(
    simulate: Callable[..., Any],
    positions: Callable[..., Any],
    M: ArrayLike,
    Q0: ArrayLike,
    P: ArrayLike,
    substeps: int,
) -> NDArray[np.float64]:
    """A monitor's ``simulate`` and ``positions``, candidate modes M (B, NM) from Q0 (B, NS) →
    positions (B, NM, substeps + 1, 2). Only the candidates are integrated, in one batch of all
    candidate pairs; the others are NaN."""
    cand = np.asarray(M, dtype=bool)
    b, k = np.nonzero(cand)
    params = np.asarray(P, dtype=float)
    traj = simulate(k, np.asarray(Q0, dtype=float)[b], params[b], substeps)
    out = np.full((*cand.shape, substeps + 1, 2), np.nan)
    out[b, k] = positions(k[:, None], traj, params[b][:, None, :])
    return out


def verify(
    predict: Callable[..., Any],
    accuracy: Callable[..., Any],
    M: ArrayLike,
    Q0: ArrayLike,
    P: ArrayLike,
    measured_xy: ArrayLike,
    substeps: int | None = None,
    distance: str = UNDECLARED,
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """A monitor's ``predict`` and ``accuracy``, candidates M (B, NM), measured positions
    (B, S + 1, 2) → (within, distance) (B, NM): the ``distance`` (:data:`DISTANCES`; generated
    cores pass their ``DISTANCE``, older ones none) between predicted and measured samples over
    the period (inf for non-candidates), within = distance ≤ accuracy."""
    measured = np.asarray(measured_xy, dtype=float)
    steps = measured.shape[-2] - 1 if substeps is None else substeps
    cand = np.asarray(M, dtype=bool)
    b, k = np.nonzero(cand)
    predicted = predict(cand, Q0, P, steps)[b, k]
    found = np.full(cand.shape, np.inf)
    compare = hausdorff if distance == "hausdorff" else distance_of(distance)
    found[b, k] = compare(np.asarray(predicted, dtype=float), measured[b])
    within: NDArray[np.bool_] = found <= accuracy(np.asarray(P, dtype=float))[..., None]
    return within, found


@np.errstate(all="ignore")  # IEEE arithmetic: a box past the float range is inf, silently
def box_distance(lo: ArrayLike, hi: ArrayLike, measured: ArrayLike) -> Any:
    """Boxes [lo, hi] (..., S + 1, 2) of the positions at each sample and measured positions
    (..., S + 1, 2) → the largest distance from a measured sample to its own time's box (...),
    0 where every sample lies inside (NaN where a measured sample is NaN)."""
    m = np.asarray(measured, dtype=np.float64)
    gap = np.maximum(np.maximum(np.asarray(lo) - m, m - np.asarray(hi)), 0.0)
    gap = np.where(np.isnan(m), np.nan, gap)
    return np.sqrt(np.sum(gap * gap, axis=-1)).max(axis=-1)


@dataclass(frozen=True)
class SetVerdict:
    """What :func:`verify_sets` concludes per candidate (C,)."""

    within: NDArray[np.bool_]  # every measured sample within accuracy of its time's box
    distance: NDArray[np.float64]  # the largest distance from a measured sample to its box
    resolved: NDArray[np.bool_]  # False: a box is unbounded (the enclosure could not be closed)


def verify_sets(
    boxes: Callable[[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]], Any],
    modes: ArrayLike,
    Q_lo: ArrayLike,
    Q_hi: ArrayLike,
    measured: ArrayLike,
    accuracy: ArrayLike,
) -> SetVerdict:
    """Verification against a set-valued law (LANGUAGE.md §4.9, *Set-valued laws*): candidates
    ``modes`` (C,) from the boxes of states [Q_lo, Q_hi] (C, NS) and measured positions
    (C, S + 1, 2) → a :class:`SetVerdict`.

    ``boxes(modes, Q_lo, Q_hi)``: the generated ``position_boxes`` (lo, hi) (C, S + 1, 2), which
    hold every path the law allows from every state of the box. A candidate is within accuracy
    when every measured sample lies within ``accuracy`` (C,) of its own time's box; its distance is
    the largest distance of a sample from its box (0 inside). A candidate whose boxes are not all
    bounded is within accuracy but not resolved: it never makes a period ``cooperative``."""
    m = np.asarray(modes, dtype=np.int64)
    meas = np.asarray(measured, dtype=np.float64)
    if m.size == 0:
        empty = np.zeros(0, dtype=bool)
        return SetVerdict(empty, np.zeros(0), empty)
    lo, hi = (np.asarray(b, dtype=np.float64) for b in boxes(m, np.asarray(Q_lo), np.asarray(Q_hi)))
    distance = np.asarray(box_distance(lo, hi, meas), dtype=np.float64)
    bounded = np.all(np.isfinite(lo) & np.isfinite(hi), axis=(-2, -1))
    within = distance <= np.asarray(accuracy, dtype=np.float64)
    return SetVerdict(within, distance, bounded)


DEPTH = 6  # halvings of the uncertainty box at most (1.5 m → 2.3 cm for σ = 0.5)
SAFETY = 1.25  # the estimated spread of a sub-box is widened by this factor
FLOOR = 8  # the tolerance of verify_box is at least accuracy / FLOOR
CORNERS = ((0, 0), (2, 0), (0, 2), (2, 2))  # grid points of a sub-box: (i, j) at c + (i-1, j-1) r
EDGE = (2, 1)  # with the centre and the corners, enough for the quadratic model of _spread
SIDES = ((0, 1), (1, 0), (1, 2))  # the other grid points, corners of the quarters


@dataclass(frozen=True)
class BoxVerdict:
    """What :func:`verify_box` concludes per candidate (C,)."""

    within: NDArray[np.bool_]  # some state of the box explains the measured path
    distance: NDArray[np.float64]  # the least distance found; a lower bound where unresolved
    resolved: NDArray[np.bool_]  # False: within only because the box could not be resolved
    paths: int  # how many paths were integrated


BOX_BLOCK = 1024
"""Candidates per block of :func:`verify_box`: each candidate's search is its own, and a block's
arrays (its grids of paths 3 MB, its batches of paths a few more) are reused by the next block
instead of taking fresh memory (256 candidates a block cost 8 % more in blocks' overheads)."""


def verify_box(
    paths: Callable[[NDArray[np.int64], NDArray[np.float64]], Any],
    Q0: ArrayLike,
    axes: tuple[int, int],
    half: ArrayLike,
    centre: ArrayLike,
    measured: ArrayLike,
    accuracy: ArrayLike,
    margin: ArrayLike,
    depth: int = DEPTH,
    distance: Callable[..., Any] | None = None,
    errors: ArrayLike | None = None,
) -> BoxVerdict:
    """Verification from the measurement's uncertainty box (LANGUAGE.md §9, *Verification under
    noise*): does some initial state in the box explain the measured path? The search of
    :func:`_verify_block` (which says how), over blocks of :data:`BOX_BLOCK` candidates: no
    candidate's search reads another's, so the verdicts are those of one batch of them all.

    ``paths(rows, Q)``: candidate rows (A,) from states Q (A, NS) → positions (A, S + 1, 2), or
    (positions, errors (A,)) for paths of the controlled integration (LANGUAGE.md §9), each
    within its error of the reference path from its state; ``errors`` (C,): those of ``centre``
    (default 0). A grid point's distance is then max(d − ε, 0), a lower bound of its reference
    path's, and a piece's spread is widened by twice the largest ε of its grid points: the
    reference paths of two of its states are at most the controlled spread and both errors apart.
    Q0 (C, NS): the measured states; the states ``axes`` (the position) are known to within
    ``half`` (C,) per coordinate, the others exactly. ``centre`` (C, S + 1, 2): the paths from Q0;
    ``measured`` (C, S + 1, 2); ``accuracy`` (C,); ``margin`` (C,): m, the bound of the error of
    each measured position (its norm). ``distance``: paths (A, S + 1, 2), the measured paths
    (C, S + 1, 2) and the candidate of each path (A,) → their distances (A,) (default: the
    Hausdorff distance of :func:`distance_of`).
    """
    hd = distance_of("hausdorff") if distance is None else distance
    Q = np.asarray(Q0, dtype=np.float64)
    C = Q.shape[0]
    e = None if errors is None else np.broadcast_to(np.asarray(errors, np.float64), (C,))
    if C <= BOX_BLOCK:
        return _verify_block(paths, Q, axes, half, centre, measured, accuracy, margin, depth, hd, e)
    meas, cen = np.asarray(measured, dtype=np.float64), np.asarray(centre, dtype=np.float64)
    r, acc, m = (np.broadcast_to(np.asarray(a, np.float64), (C,)) for a in (half, accuracy, margin))
    parts = [
        _verify_block(
            _offset(paths, lo),
            Q[b],
            axes,
            r[b],
            cen[b],
            meas[b],
            acc[b],
            m[b],
            depth,
            hd,
            None if e is None else e[b],
        )
        for lo in range(0, C, BOX_BLOCK)
        for b in [slice(lo, lo + BOX_BLOCK)]
    ]
    return BoxVerdict(
        np.concatenate([v.within for v in parts]),
        np.concatenate([v.distance for v in parts]),
        np.concatenate([v.resolved for v in parts]),
        sum(v.paths for v in parts),
    )


def _offset(
    paths: Callable[[NDArray[np.int64], NDArray[np.float64]], Any], lo: int
) -> Callable[[NDArray[np.int64], NDArray[np.float64]], Any]:
    """``paths`` of :func:`verify_box` for the block of candidates from ``lo`` on: the block's
    rows are the candidates' rows less ``lo``."""
    return lambda rows, Q: paths(rows + lo, Q)


@np.errstate(all="ignore")  # IEEE arithmetic: an overflowing law gives inf or NaN, silently
def _verify_block(
    paths: Callable[[NDArray[np.int64], NDArray[np.float64]], Any],
    Q0: ArrayLike,
    axes: tuple[int, int],
    half: ArrayLike,
    centre: ArrayLike,
    measured: ArrayLike,
    accuracy: ArrayLike,
    margin: ArrayLike,
    depth: int = DEPTH,
    distance: Callable[..., Any] | None = None,
    errors: NDArray[np.float64] | None = None,
) -> BoxVerdict:
    """One block of candidates of :func:`verify_box` (its arguments, C candidates) → their
    :class:`BoxVerdict`.

    The start error is the box's to cover, so a state of the box explains the path when its path is
    within θ = accuracy − m of the measured samples (for a law that only translates with its start,
    as wide as the test of §4.9 from the measured state), but θ is at least m + accuracy / FLOOR and
    at most the accuracy. The centre's path within accuracy accepts the candidate as in §4.9.

    The box is halved recursively (a quadtree); every piece is evaluated at its centre, its corners
    (shared with its parent) and the middle of one edge. A state whose path is within θ accepts
    the candidate. A piece's *spread* (how far the paths from its states can be from its centre's,
    sample by sample) is estimated by :func:`_spread` (exact for a law that is quadratic in the
    position over the piece), widened by ``SAFETY``, and never below half its parent's, as for a
    law that is linear at the parent's scale: a quarter that happens to look flat is not trusted
    before its parent's spread has halved down to it. A piece is dropped when even its spread cannot
    bring its centre's path within θ, or when its spread is at most the tolerance θ − m (at least
    accuracy / FLOOR): then it cannot hold the true state of a cooperative target, whose path is
    within m of the measured one, since its centre's path would be within θ. What is left after
    ``depth`` halvings is *unresolved*: the candidate counts as within accuracy, with ``resolved``
    False, and its distance is a lower bound. A rejected candidate keeps its centre's distance.
    """
    hd = distance_of("hausdorff") if distance is None else distance
    Q = np.array(Q0, dtype=np.float64)
    C = Q.shape[0]
    meas = np.asarray(measured, dtype=np.float64)
    acc = np.broadcast_to(np.asarray(accuracy, dtype=np.float64), (C,))
    m = np.broadcast_to(np.asarray(margin, dtype=np.float64), (C,))
    # A state of the box explains the path within theta; a piece spreading at most tol is settled.
    theta = np.minimum(acc, np.maximum(acc - m, m + acc / FLOOR))
    tol = np.maximum(theta - m, acc / FLOOR)
    r = np.array(np.broadcast_to(np.asarray(half, dtype=np.float64), (C,)))
    own = np.arange(C)
    shape = meas.shape[1:]
    G = np.empty((C, 3, 3, *shape))  # a grid point is read only once filled
    H = np.full((C, 3, 3), np.inf)
    E = np.zeros((C, 3, 3))  # the errors of the grid points' paths
    G[:, 1, 1] = np.asarray(centre, dtype=np.float64)
    H[:, 1, 1] = hd(G[:, 1, 1], meas, own)
    if errors is not None:
        E[:, 1, 1] = errors
        H[:, 1, 1] = np.maximum(H[:, 1, 1] - E[:, 1, 1], 0.0)
    centre_distance = H[:, 1, 1].copy()
    best = centre_distance.copy()
    accepted = best <= acc
    unresolved = np.zeros(C, dtype=bool)
    lower = np.full(C, np.inf)
    if C == 0:
        return BoxVerdict(accepted, best, ~unresolved, 0)
    count = 5 * C
    _fill(paths, hd, axes, meas, [(G, H, E, own, Q, r, (*CORNERS, EDGE))])
    inherited = np.zeros(C)  # half the parent's spread: a quarter box spreads at least that much
    for level in range(depth + 1):
        if own.size == 0:
            break
        np.minimum.at(best, own, H.reshape(own.size, 9).min(axis=1))
        accepted[own[(theta[own][:, None, None] >= H).any(axis=(1, 2))]] = True
        estimate = np.maximum(SAFETY * _spread_of(G), inherited)
        spread = estimate + 2.0 * E.max(axis=(1, 2))
        hc = H[:, 1, 1]
        # NaN (a law undefined somewhere in the sub-box) keeps a sub-box alive
        alive = ~accepted[own] & ~(hc - spread > theta[own]) & ~(spread <= tol[own])
        if level == depth:
            unresolved[own[alive]] = True
            np.minimum.at(lower, own[alive], np.maximum(hc - spread, 0.0)[alive])
            break
        keep = np.flatnonzero(alive)
        if keep.size == 0:
            break
        inherited = np.repeat(estimate[keep] / 2, 4)
        G, H, E, own, Q, r = G[keep], H[keep], E[keep], own[keep], Q[keep], r[keep]
        own4, Q4, r4 = _quarters(own, Q, axes, r)
        G4 = np.empty((4 * keep.size, *G.shape[1:]))
        H4 = np.full((4 * keep.size, 3, 3), np.inf)
        E4 = np.zeros((4 * keep.size, 3, 3))
        # One batch: the pieces' other grid points (corners of their quarters), and the quarters'
        # centres and edges.
        count += 11 * keep.size
        _fill(
            paths,
            hd,
            axes,
            meas,
            [(G, H, E, own, Q, r, SIDES), (G4, H4, E4, own4, Q4, r4, ((1, 1), EDGE))],
        )
        _corners(G, H, G4, H4)
        _corners(E, E, E4, E4)  # and the errors of those corners
        own, Q, r, G, H, E = own4, Q4, r4, G4, H4, E4
    unresolved &= ~accepted
    found = np.where(accepted, best, np.where(unresolved, lower, centre_distance))
    return BoxVerdict(accepted | unresolved, found, ~unresolved, count)


Job = tuple[
    NDArray[np.float64],  # G (A, 3, 3, S + 1, 2)
    NDArray[np.float64],  # H (A, 3, 3)
    NDArray[np.float64],  # E (A, 3, 3): the errors of the paths of G
    NDArray[np.int64],  # the candidate of each piece (A,)
    NDArray[np.float64],  # centres (A, NS)
    NDArray[np.float64],  # half-widths (A,)
    tuple[tuple[int, int], ...],  # the grid points to fill
]


def _fill(
    paths: Callable[..., Any],
    hd: Callable[..., Any],
    axes: tuple[int, int],
    meas: NDArray[np.float64],
    jobs: list[Job],
) -> None:
    """Integrate, in one batch, the grid points of the pieces of every job, and put their paths,
    distances (less their errors, if ``paths`` gives errors) and errors into the jobs' G, H, E."""
    states, rows, sizes = [], [], []
    for _, _, _, own, Q, r, points in jobs:
        k = len(points)
        step = np.array([(i - 1, j - 1) for i, j in points], dtype=np.float64)  # (k, 2)
        Qn = np.repeat(Q, k, axis=0)
        rk = np.repeat(r, k)
        Qn[:, axes[0]] += np.tile(step[:, 0], own.size) * rk
        Qn[:, axes[1]] += np.tile(step[:, 1], own.size) * rk
        states.append(Qn)
        rows.append(np.repeat(own, k))
        sizes.append(Qn.shape[0])
    at = np.concatenate(rows)
    got = paths(at, np.concatenate(states))
    p = np.asarray(got[0] if isinstance(got, tuple) else got, dtype=np.float64)
    h = np.asarray(hd(p, meas, at), dtype=np.float64)
    e = None
    if isinstance(got, tuple):
        e = np.asarray(got[1], dtype=np.float64)
        h = np.maximum(h - e, 0.0)
    lo = 0
    for (G, H, E, own, _, _, points), n in zip(jobs, sizes, strict=True):
        ii = np.array([i for i, _ in points])
        jj = np.array([j for _, j in points])
        G[:, ii, jj] = p[lo : lo + n].reshape(own.size, len(points), *p.shape[1:])
        H[:, ii, jj] = h[lo : lo + n].reshape(own.size, len(points))
        if e is not None:
            E[:, ii, jj] = e[lo : lo + n].reshape(own.size, len(points))
        lo += n


QUARTERS = ((0, 0), (1, 0), (0, 1), (1, 1))


def _quarters(
    own: NDArray[np.int64], Q: NDArray[np.float64], axes: tuple[int, int], r: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """The four quarters of pieces (A,): their candidates, centres and half-widths (4A,)."""
    n = own.size
    r4 = np.repeat(r / 2, 4)
    Q4 = np.repeat(Q, 4, axis=0)
    Q4[:, axes[0]] += np.tile(np.array([2.0 * a - 1 for a, _ in QUARTERS]), n) * r4
    Q4[:, axes[1]] += np.tile(np.array([2.0 * b - 1 for _, b in QUARTERS]), n) * r4
    return np.repeat(own, 4), Q4, r4


def _corners(
    G: NDArray[np.float64], H: NDArray[np.float64], G4: NDArray[np.float64], H4: NDArray[np.float64]
) -> None:
    """The complete grids of pieces (A,) → the corners of their quarters' grids (4A,)."""
    for q, (a, b) in enumerate(QUARTERS):
        for i, j in CORNERS:
            G4[q::4, i, j] = G[:, a + i // 2, b + j // 2]
            H4[q::4, i, j] = H[:, a + i // 2, b + j // 2]


def _spread_of(G: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`_spread`, by the kernel of :mod:`rulec.runtime.spread` where the batch, the six
    paths of each piece that it reads, takes the compiled path (:func:`rulec.runtime.jit.use`)."""
    if jit.use(6 * G.shape[0]):
        from rulec.runtime.spread import spread

        return spread(G)
    return _spread(G)


@np.errstate(all="ignore")  # IEEE arithmetic: an overflowing law gives inf or NaN, silently
def _spread(G: NDArray[np.float64]) -> NDArray[np.float64]:
    """Grids of paths (A, 3, 3, S + 1, 2) of sub-boxes (centre, corners and EDGE filled in) → an
    estimate (A,) of the largest distance, sample by sample, between the path of any state of the
    sub-box and its centre's.

    The paths are fitted by p(c + x) = p(c) + J x + Q(x), Q(x) = a x₁² + 2b x₁x₂ + c x₂², exactly
    through the six states (|x_i| ≤ r): J (r, r) and J (r, -r) are half the differences of
    opposite corners, Q(r, ±r) half their second differences, a r² the rest at EDGE. Over the
    sub-box |J x| is largest at a corner and |Q(x)| ≤ (|a| + |c| + 2|b|) r². The estimate is the
    larger of that bound and the deviations seen.
    """
    c = G[:, 1, 1]

    def norm(v: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = np.sqrt(np.sum(v * v, axis=-1))
        return out

    odd1, odd2 = (G[:, 2, 2] - G[:, 0, 0]) / 2, (G[:, 2, 0] - G[:, 0, 2]) / 2
    q1, q2 = (G[:, 2, 2] + G[:, 0, 0]) / 2 - c, (G[:, 2, 0] + G[:, 0, 2]) / 2 - c
    a = G[:, 2, 1] - c - (odd1 + odd2) / 2
    quad = norm(a) + norm((q1 + q2) / 2 - a) + norm(q1 - q2) / 2
    seen = np.max([norm(G[:, i, j] - c) for i, j in (*CORNERS, EDGE)], axis=0)
    bound = np.maximum(np.maximum(norm(odd1), norm(odd2)) + quad, seen)
    out: NDArray[np.float64] = bound.max(axis=-1)
    return out
