"""Communication links among the observers: who can pass a consensus message to whom.

The consensus about a target runs among the observers that measure it (LANGUAGE.md §4.7), so all
it needs is the adjacency *within groups* of agents, (T, W) → (T, W, W). :class:`Links` is that
interface; :class:`MatrixLinks` reads a dense (N, N) matrix, :class:`RangeLinks` computes range
links from positions in O(T·W²) memory (a swarm of 10,000 never builds an N×N matrix), and
:func:`pair_links` builds a matrix from pairs of ids. :func:`linked` asks whether given agents
hear each other, as ``pairs`` says (directly where the links can tell, else from the pairs).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from rulec.runtime.spatial import candidate_slots

__all__ = ["CachedLinks", "Links", "MatrixLinks", "RangeLinks", "linked", "pair_links"]

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]


class Links(Protocol):
    """The communication links among groups of agents."""

    def among(self, members: Int) -> Bool:
        """Groups (T, W) of agent indices, -1 for padding → (T, W, W) adjacency within each
        group: symmetric, no self loops, False in padded rows and columns."""
        ...

    def pairs(self) -> tuple[Int, Int]:
        """Every link as two directed pairs (a, b) and (b, a) of agent indices, (L,) each,
        sorted by a, then b: who hears whom, whatever the targets."""
        ...


@dataclass(frozen=True)
class MatrixLinks:
    """Links given by a dense (N, N) symmetric adjacency matrix without self loops."""

    matrix: Bool

    def among(self, members: Int) -> Bool:
        """Groups (T, W) → (T, W, W) adjacency, read from the matrix."""
        valid = members >= 0
        safe = np.where(valid, members, 0)
        a: Bool = self.matrix[safe[:, :, None], safe[:, None, :]]
        return a & valid[:, :, None] & valid[:, None, :] & _no_loops(members.shape[1])

    def pairs(self) -> tuple[Int, Int]:
        """The matrix's links as directed pairs (a, b), sorted by a, then b."""
        m = np.asarray(self.matrix, dtype=bool).copy()
        np.fill_diagonal(m, False)
        a, b = np.nonzero(m | m.T)
        return a.astype(np.int64), b.astype(np.int64)

    def linked(self, a: Int, b: Int) -> Bool:
        """Agents a, b (L,) → whether (a, b) is one of :meth:`pairs` (L,)."""
        m = np.asarray(self.matrix, dtype=bool)
        out: Bool = (m[a, b] | m[b, a]) & (a != b)
        return out


@dataclass(frozen=True)
class RangeLinks:
    """Links between agents closer than ``comm_range``, from their (N, 2) positions."""

    positions: Float
    comm_range: float

    def among(self, members: Int) -> Bool:
        """Groups (T, W) → (T, W, W): ``hypot(p_a − p_b) < comm_range`` within each group."""
        valid = members >= 0
        p = self.positions[np.where(valid, members, 0)]
        d = np.hypot(p[:, :, None, 0] - p[:, None, :, 0], p[:, :, None, 1] - p[:, None, :, 1])
        near: Bool = d < self.comm_range
        return near & valid[:, :, None] & valid[:, None, :] & _no_loops(members.shape[1])

    def pairs(self) -> tuple[Int, Int]:
        """Directed pairs (a, b) with ``hypot(p_a − p_b) < comm_range``, sorted by a, then b;
        found on the spatial grid (no N×N matrix)."""
        p = np.asarray(self.positions, dtype=float)
        n = p.shape[0]
        if n < 2 or not self.comm_range > 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        slots = candidate_slots(p[:, :2], self.comm_range * (1 + 1e-9))
        a, at = np.nonzero((slots >= 0) & (slots != np.arange(n)[:, None]))
        b = slots[a, at]
        px, py = p[:, 0].copy(), p[:, 1].copy()
        near = _closer(px[a] - px[b], py[a] - py[b], self.comm_range)
        key = np.sort(a[near] * n + b[near])  # each pair is a candidate once
        return (key // n).astype(np.int64), (key % n).astype(np.int64)

    def linked(self, a: Int, b: Int) -> Bool:
        """Agents a, b (L,) → whether (a, b) is one of :meth:`pairs` (L,): the same test on the
        same differences, without the grid (every pair within range is a grid candidate)."""
        p = np.asarray(self.positions, dtype=float)
        if p.shape[0] < 2 or not self.comm_range > 0:
            return np.zeros(np.shape(a), dtype=bool)
        px, py = p[:, 0].copy(), p[:, 1].copy()
        out: Bool = _closer(px[a] - px[b], py[a] - py[b], self.comm_range) & (a != b)
        return out


class CachedLinks:
    """Links whose pairs are computed once (a period's links asked by several stages)."""

    def __init__(self, links: Links) -> None:
        self.links = links
        self._pairs: tuple[Int, Int] | None = None

    def among(self, members: Int) -> Bool:
        """As the wrapped links."""
        return self.links.among(members)

    def pairs(self) -> tuple[Int, Int]:
        """As the wrapped links, computed on the first call."""
        if self._pairs is None:
            self._pairs = self.links.pairs()
        return self._pairs

    def linked(self, a: Int, b: Int) -> Bool:
        """As :func:`linked` of the wrapped links (from the cached pairs if it cannot tell)."""
        if hasattr(self.links, "linked"):
            return linked(self.links, a, b)
        return _in_pairs(self.pairs(), a, b)


def linked(links: Links, a: Int, b: Int) -> Bool:
    """Agents a, b (L,) → whether a hears b (L,), i.e. (a, b) is one of ``links.pairs()``: asked
    of the links if they have a ``linked`` method, else looked up among their pairs."""
    direct = getattr(links, "linked", None)
    if direct is not None:
        out: Bool = np.asarray(direct(a, b), dtype=bool)
        return out
    return _in_pairs(links.pairs(), a, b)


def _in_pairs(pairs: tuple[Int, Int], a: Int, b: Int) -> Bool:
    """Directed pairs (P,) sorted by a then b, queries a, b (L,) → each query among them (L,)."""
    pa, pb = (np.asarray(x, dtype=np.int64) for x in pairs)
    qa, qb = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    if pa.size == 0 or qa.size == 0:
        return np.zeros(qa.shape, dtype=bool)
    n = int(max(pa.max(), pb.max(), qa.max(), qb.max())) + 1
    keys, want = np.sort(pa * n + pb), qa * n + qb
    at = np.minimum(np.searchsorted(keys, want), keys.size - 1)
    out: Bool = keys[at] == want
    return out


def pair_links(ids: Sequence[str], pairs: Iterable[tuple[str, str]]) -> MatrixLinks:
    """Ids (N,) and undirected pairs of ids → their links; a pair naming an id that is not in
    ``ids`` links nothing (the agent is absent), a pair of one id twice is no link."""
    index = {name: i for i, name in enumerate(ids)}
    a = np.zeros((len(ids), len(ids)), dtype=bool)
    for p, q in pairs:
        i, j = index.get(p), index.get(q)
        if i is not None and j is not None and i != j:
            a[i, j] = a[j, i] = True
    return MatrixLinks(a)


def _closer(dx: Float, dy: Float, r: float) -> Bool:
    """``hypot(dx, dy) < r`` elementwise, decided on dx² + dy² where that is more than 10⁻¹²
    (relative) from r²: the squares' rounding (a few 10⁻¹⁶) cannot change the comparison there;
    hypot decides the others, and every r outside 10⁻¹⁵⁰ … 10¹⁵⁰ (no square overflows)."""
    if not 1e-150 < r < 1e150:
        closer: Bool = np.hypot(dx, dy) < r
        return closer
    q = dx * dx + dy * dy
    inside = q < r * r * (1 - 1e-12)
    band = ~inside & ~(q > r * r * (1 + 1e-12))  # NaN included
    inside[band] = np.hypot(dx[band], dy[band]) < r
    return inside


def _no_loops(width: int) -> Bool:
    """(W, W) True off the diagonal."""
    return ~np.eye(width, dtype=bool)
