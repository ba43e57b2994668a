"""Logical consensus on a target's sub-events (eq. 8 of the paper, LANGUAGE §4.7).

Input: per observer i and sub-event j of one target, a lower approximation ``x0[i, j]`` (never a
false 1, exact where ``v[i, j]``), the visibility ``v`` and the symmetric communication adjacency
``A`` (no self loops). Output: the agreed estimates, which of them are exact, and how many rounds
it took (:class:`ConsensusResult`).

Update of one round, for observer i and sub-event j, N_i the neighbours of i::

    x_ij⁺ = V_ij ∧ x_ij  ∨  ¬V_ij ∧ (x_ij ∨ OR_{k ∈ N_i} x_kj)
    w_ij⁺ = w_ij ∨ OR_{k ∈ N_i} w_kj,        w(0) = V

Eq. (8) uses only the neighbours' values when ``V_ij = 0``; here the own value is OR-ed in too.
That is sound: every x_kj is a lower approximation of s_j, so an OR of them is one as well (never
a false 1), and it makes the iteration monotone (X(t) ≤ X(t+1)): it never forgets a 1 it had
and reaches a fixed point within n − 1 rounds. With eq. (8) literally, an unseeing node whose
neighbours hold 0 would drop its own measured 1, and X may oscillate (two unseeing neighbours
with x0 = (1, 0) swap their values forever).

After t rounds the coverage bit w_ij = 1 iff observer i is at most t hops from an observer that
sees j; then x_ij is exact, since that observer's exact value has reached i as well. So
``known = w ∨ x``: a 1 is always exact, a 0 only where the coverage has reached.

Everything is vectorised with boolean/integer matrix products; a leading batch axis handles many
targets at once. This is the team's fixed point computed at once; what each robot sends and
decides, round by round over a transport, is :mod:`rulec.runtime.protocol`, whose result over a
reliable transport is this one exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BoolArray",
    "ConsensusResult",
    "IntArray",
    "consensus_on_links",
    "diameter",
    "group_bounds",
    "logical_consensus",
    "optimal_rounds",
]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

_Step = Callable[[BoolArray], BoolArray]


@dataclass(frozen=True, eq=False)
class ConsensusResult:
    """Outcome of logical consensus; arrays are read-only views.

    For one target: ``x`` and ``known`` are (n, κ), ``rounds`` and ``rounds_coverage`` 0-d.
    For a batch of B targets: (B, n, κ) and (B,).

    - ``x``: the final estimates X (X ≤ s: never a false 1).
    - ``known``: where ``x`` is exact, i.e. ``w ∨ x``.
    - ``rounds``: the number of rounds after which X no longer changes (0 if X(0) is a fixed
      point).
    - ``rounds_coverage``: the same for the coverage bit w.
    """

    x: BoolArray
    known: BoolArray
    rounds: IntArray
    rounds_coverage: IntArray

    def __post_init__(self) -> None:
        """Replace every array field by a read-only view of it."""
        for field in fields(self):
            view = np.asarray(getattr(self, field.name)).view()
            view.setflags(write=False)
            object.__setattr__(self, field.name, view)


# --- vectorised consensus -------------------------------------------------------------------


def logical_consensus(
    x0: ArrayLike, v: ArrayLike, adjacency: ArrayLike, *, max_rounds: int | None = None
) -> ConsensusResult:
    """Lower approximations x0, visibility v, adjacency → the consensus fixed point.

    Shapes: ``x0``, ``v`` (n, κ) with ``adjacency`` (n, n); or (B, n, κ) with ``adjacency``
    (n, n) shared by the batch or (B, n, n). Iterates until X and w are both unchanged, or for
    at most ``max_rounds`` rounds if given (then the result is the state after those rounds).
    """
    _check_max_rounds(max_rounds)
    x, vis, a, batched = _prepare(x0, v, adjacency)
    x_end, rounds = _iterate(lambda s: s | (~vis & _neighbour_or(a, s)), x, max_rounds)
    w_end, rounds_w = _iterate(lambda s: s | _neighbour_or(a, s), vis, max_rounds)
    known = w_end | x_end
    if batched:
        return ConsensusResult(x_end, known, rounds, rounds_w)
    return ConsensusResult(x_end[0], known[0], rounds[0], rounds_w[0])


def consensus_on_links(
    x0: ArrayLike, v: ArrayLike, receiver: ArrayLike, sender: ArrayLike
) -> tuple[BoolArray, BoolArray, IntArray]:
    """Rows x0, v (R, κ) — one per (observer, target) — and the links (L,) along which row
    ``receiver[l]`` hears row ``sender[l]`` (the same target, the observers linked), sorted by
    receiver → (x, known (R, κ), rounds (R,)): the fixed point of the update above and, per row,
    the last round in which its x changed (0: never).

    This is :func:`logical_consensus` with the groups and their adjacency given as a list of
    links rather than as padded (B, n, n) matrices: a round is one pass over the links, on the
    bits packed eight to a word, so its cost grows with the links, not with the groups' widths
    squared. The rounds of a target are the largest of its rows' (logical_consensus's rounds).
    """
    x_bits, v_bits = _states(x0, v, batch_ok=False)
    rcv, snd = np.asarray(receiver, dtype=np.int64), np.asarray(sender, dtype=np.int64)
    if rcv.shape != snd.shape or rcv.ndim != 1 or np.any(rcv[1:] < rcv[:-1]):
        raise ValueError("receiver and sender are two index arrays (L,), sorted by receiver")
    kappa, r = x_bits.shape[1], x_bits.shape[0]
    x, w = _packed(x_bits), _packed(v_bits)
    words = x.shape[1]
    flat = words == 1  # up to 8 sub-events: one word per row, 1-D arrays
    if flat:
        x, w = x.reshape(r), w.reshape(r)
    rounds = np.zeros(r, dtype=np.int64)
    if rcv.size:
        starts = np.flatnonzero(np.concatenate([[True], rcv[1:] != rcv[:-1]]))
        rows = rcv[starts]  # the rows that hear someone, each once
        blind = ~w[rows]  # ¬V (its padding set, where the words heard are 0)
        t = 0
        while True:
            heard_x = np.bitwise_or.reduceat(x[snd], starts, axis=0)
            heard_w = np.bitwise_or.reduceat(w[snd], starts, axis=0)
            old_x, old_w = x[rows], w[rows]
            new_x, new_w = old_x | (heard_x & blind), old_w | heard_w
            moved = new_x != old_x if flat else np.any(new_x != old_x, axis=1)
            if not moved.any() and np.array_equal(new_w, old_w):
                break
            t += 1
            rounds[rows[moved]] = t
            x[rows], w[rows] = new_x, new_w
    x_end = _unpacked(x.reshape(r, words), kappa)
    return x_end, x_end | _unpacked(w.reshape(r, words), kappa), rounds


def _packed(bits: BoolArray) -> NDArray[np.uint64]:
    """Bits (R, κ) → words (R, ⌈κ/8⌉ or 1): the bits as bytes 0 or 1, padded with zeros, eight
    to a word (``|`` and ``&`` of the words are those of the bits)."""
    out = np.zeros((bits.shape[0], 8 * max(1, -(-bits.shape[1] // 8))), dtype=np.bool_)
    out[:, : bits.shape[1]] = bits
    return out.view(np.uint64)


def _unpacked(words: NDArray[np.uint64], kappa: int) -> BoolArray:
    """Words of :func:`_packed` → the bits (R, κ); ~ of a word sets its padding, dropped here."""
    out: BoolArray = words.view(np.uint8)[:, :kappa] != 0
    return out


def _check_max_rounds(max_rounds: int | None) -> None:
    """Raise if a round limit is negative."""
    if max_rounds is not None and max_rounds < 0:
        raise ValueError(f"max_rounds is {max_rounds}; expected None (no limit) or >= 0")


def _prepare(
    x0: ArrayLike, v: ArrayLike, adjacency: ArrayLike
) -> tuple[BoolArray, BoolArray, NDArray[np.int32], bool]:
    """Raw inputs → (x (B, n, κ), v (B, n, κ), adjacency as int32, whether input was batched)."""
    x, vis = _states(x0, v, batch_ok=True)
    batched = x.ndim == 3
    if not batched:
        x, vis = x[np.newaxis], vis[np.newaxis]
    a = _adjacency(adjacency, x.shape[1], x.shape[0] if batched else None)
    return x, vis, a.astype(np.int32), batched


def _states(x0: ArrayLike, v: ArrayLike, *, batch_ok: bool) -> tuple[BoolArray, BoolArray]:
    """Raw x0 and v → bool arrays of one shape, (n, κ) or, if batch_ok, (B, n, κ)."""
    x = np.asarray(x0, dtype=np.bool_)
    vis = np.asarray(v, dtype=np.bool_)
    ranks = (2, 3) if batch_ok else (2,)
    if x.ndim not in ranks or vis.shape != x.shape:
        expected = "(n, κ) or (B, n, κ)" if batch_ok else "(n, κ)"
        raise ValueError(
            f"x0 has shape {x.shape} and v {vis.shape}; expected equal shapes {expected} — "
            "one row per observer, one column per sub-event"
        )
    return x, vis


def _iterate(step: _Step, state: BoolArray, max_rounds: int | None) -> tuple[BoolArray, IntArray]:
    """Monotone step, state (B, n, κ) → (fixed point, rounds after which each batch element
    no longer changes)."""
    rounds = np.zeros(state.shape[0], dtype=np.int64)
    t = 0
    while max_rounds is None or t < max_rounds:
        new = step(state)
        changed = np.any(new != state, axis=(1, 2))
        if not changed.any():
            break
        t += 1
        rounds[changed] = t
        state = new
    return state, rounds


def _neighbour_or(a: NDArray[np.int32], s: BoolArray) -> BoolArray:
    """Adjacency (…, n, n), bits (…, n, κ) → OR over each row's neighbours, (…, n, κ)."""
    counts: NDArray[np.int32] = np.matmul(a, s.astype(np.int32))
    return counts > 0


def _adjacency(adjacency: ArrayLike, n: int, batch: int | None = None) -> BoolArray:
    """Raw adjacency → bool array (n, n) or (batch, n, n), checked symmetric without loops."""
    a = np.asarray(adjacency, dtype=np.bool_)
    shapes = [(n, n)] if batch is None else [(n, n), (batch, n, n)]
    if a.shape not in shapes:
        expected = " or ".join(str(s) for s in shapes)
        raise ValueError(f"adjacency has shape {a.shape}; expected {expected} for {n} observers")
    if not np.array_equal(a, np.swapaxes(a, -1, -2)):
        raise ValueError(
            "adjacency is not symmetric; communication links are undirected: use A | A.T"
        )
    if np.diagonal(a, axis1=-2, axis2=-1).any():
        raise ValueError(
            "adjacency has self loops; the update keeps each observer's own value already: "
            "clear the diagonal"
        )
    return a


# --- round counts and graph distances -------------------------------------------------------


def optimal_rounds(v: ArrayLike, adjacency: ArrayLike) -> tuple[int, IntArray]:
    """Visibility (n, κ), adjacency (n, n) → (bound, per sub-event bounds (κ,)).

    For a sub-event j whose column of v is non-null, its bound is the largest, over observers i,
    hop distance from i to the nearest observer that sees j; this is the number of rounds after
    which every observer's x_j is exact, and exactly the rounds the coverage bit needs. Null
    columns get -1 and are ignored by the overall bound (the max over j, 0 if none). On a
    disconnected graph, observers that cannot reach any seer of j are left out (they stay
    unknown for j forever).
    """
    vis = np.asarray(v, dtype=np.bool_)
    if vis.ndim != 2:
        raise ValueError(f"v has shape {vis.shape}; expected (n, κ)")
    a = _adjacency(adjacency, vis.shape[0]).astype(np.int32)
    per_subevent: IntArray = _hop_distances(a, vis).max(axis=0, initial=-1)
    return int(per_subevent.max(initial=0)), per_subevent


def diameter(adjacency: ArrayLike) -> int:
    """Adjacency (n, n) → the largest hop distance between two connected observers.

    If the graph is disconnected, this is the largest diameter over its components (pairs in
    different components are ignored); 0 for a graph without edges.
    """
    a = _square_adjacency(adjacency)
    sources = np.eye(a.shape[0], dtype=np.bool_)
    return int(_hop_distances(a.astype(np.int32), sources).max(initial=0))


def group_bounds(v: ArrayLike, adjacency: ArrayLike, count: ArrayLike) -> tuple[IntArray, IntArray]:
    """Groups of observers padded to one width W: visibility (T, W, κ), adjacency (T, W, W),
    members per group (T,) → (diameters (T,), optimal round bounds (T,)), for each group t those
    of :func:`diameter` and :func:`optimal_rounds` on its first ``count[t]`` observers (the
    padding is ignored). The groups are taken in buckets of similar size (widths up to a power of
    two), so that a few large groups do not make every group as costly."""
    vis = np.asarray(v, dtype=np.bool_)
    if vis.ndim != 3:
        raise ValueError(f"v has shape {vis.shape}; expected (T, W, κ)")
    t, w = vis.shape[:2]
    a = _adjacency(adjacency, w, t)
    if a.shape != (t, w, w):
        raise ValueError(f"adjacency has shape {a.shape}; expected {(t, w, w)}")
    k = np.asarray(count, dtype=np.int64)
    diameters, optimal = np.zeros(t, dtype=np.int64), np.zeros(t, dtype=np.int64)
    bucket = np.ceil(np.log2(np.maximum(k, 1))).astype(np.int64)
    for b in np.unique(bucket).tolist():
        rows = np.flatnonzero(bucket == b)
        width = min(w, 1 << b)
        inside = np.arange(width) < k[rows, None]  # (R, width): the group's own observers
        sub = a[rows, :width, :width] & inside[:, :, None] & inside[:, None, :]
        sub_v = vis[rows, :width] & inside[:, :, None]
        eye = np.broadcast_to(np.eye(width, dtype=np.bool_), sub.shape)
        diameters[rows] = _hop_distances(sub.astype(np.int32), eye).max(axis=(1, 2), initial=0)
        per_subevent = _hop_distances(sub.astype(np.int32), sub_v).max(axis=1, initial=-1)
        optimal[rows] = per_subevent.max(axis=1, initial=0)
    return diameters, optimal


def _square_adjacency(adjacency: ArrayLike) -> BoolArray:
    """Raw adjacency → bool array (n, n), n taken from its shape, checked as in _adjacency."""
    a = np.asarray(adjacency, dtype=np.bool_)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"adjacency has shape {a.shape}; expected a square matrix (n, n)")
    return _adjacency(a, a.shape[0])


def _hop_distances(a: NDArray[np.int32], sources: BoolArray) -> IntArray:
    """Adjacency (n, n), sources (n, k) → per node and column, hops to the nearest source
    (-1 where none is reachable); breadth-first, one boolean matrix product per hop."""
    dist = np.where(sources, 0, -1).astype(np.int64)
    reached = sources
    hops = 0
    while True:
        hops += 1
        grown = reached | _neighbour_or(a, reached)
        fresh = grown & ~reached
        if not fresh.any():
            return dist
        dist[fresh] = hops
        reached = grown
