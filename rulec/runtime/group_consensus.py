"""The consensus of many targets at once, compiled: rows grouped by target and the links within
each group → the fixed point of :func:`rulec.runtime.consensus.consensus_on_links`.

The kernel of ``Monitor.agree`` over the in-process transport on the compiled path
(:mod:`rulec.runtime.jit`). Rows (R,) are sorted by target; a group is a target's rows, ``first``
and ``size`` (G,) say where each starts and how many it has. :func:`upper_pairs` lists each
group's pairs of rows (i, j), i < j, in the order ``for i: for j > i``; the caller asks the links
whether i hears j and whether j hears i (one array twice where the links are symmetric), and
:func:`consensus_in_groups` runs the update of :mod:`rulec.runtime.consensus` group by group, on
the κ ≤ 64 bits of a row packed into one word, each round computed from the previous one
(Jacobi, as the reference). Its x, known and rounds are those of ``consensus_on_links`` on the
links (r hears s) that the pairs say, which is what the tests check; a group's rounds do not
depend on the other groups, so running the groups one after the other changes none.

This module imports numba only through :func:`rulec.runtime.jit.njit`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import jit

__all__ = ["MAX_KAPPA", "consensus_in_groups", "upper_pairs"]

Bool = NDArray[np.bool_]
Int = NDArray[np.int64]
Word = NDArray[np.uint64]
MAX_KAPPA = 64
"""The most sub-events a row may have here (its bits in one word)."""


def upper_pairs(first: Int, size: Int) -> tuple[Int, Int]:
    """Groups (G,) → their pairs of rows (P,) (i, j), i < j, group by group, i then j ascending."""
    total = int(np.sum(size * (size - 1) // 2))
    i, j = np.empty(total, dtype=np.int64), np.empty(total, dtype=np.int64)
    _fill_pairs(first, size, i, j)
    return i, j


def consensus_in_groups(
    x0: Bool, v: Bool, first: Int, size: Int, hears: Bool, heard: Bool
) -> tuple[Bool, Bool, Int]:
    """Rows x0, v (R, κ ≤ 64) sorted by group, groups (G,), and per pair of :func:`upper_pairs`
    (P,) whether its i hears its j (``hears``) and whether j hears i (``heard``) → (x, known
    (R, κ), rounds (R,)), as :func:`rulec.runtime.consensus.consensus_on_links` gives them."""
    r, kappa = x0.shape
    if kappa > MAX_KAPPA:
        raise ValueError(f"{kappa} sub-events; the compiled consensus packs at most {MAX_KAPPA}")
    x, w = np.zeros(r, dtype=np.uint64), np.zeros(r, dtype=np.uint64)
    _pack(x0, x)
    _pack(v, w)
    rounds = np.zeros(r, dtype=np.int64)
    width = int(size.max(initial=0))
    _run(x, w, first, size, hears, heard, rounds, np.zeros((width, width), dtype=np.bool_))
    x_end, known = np.empty_like(x0), np.empty_like(x0)
    _unpack(x, w, x_end, known)
    return x_end, known, rounds


@jit.njit
def _pack(bits: Bool, words: Word) -> None:
    """Bits (R, κ) → one word per row (R,), bit c of the word column c."""
    for i in range(bits.shape[0]):
        word = np.uint64(0)
        for c in range(bits.shape[1]):
            if bits[i, c]:
                word |= np.uint64(1) << np.uint64(c)
        words[i] = word


@jit.njit
def _unpack(x: Word, w: Word, x_end: Bool, known: Bool) -> None:
    """Words x, w (R,) → the bits of x and of x | w (R, κ)."""
    for i in range(x_end.shape[0]):
        for c in range(x_end.shape[1]):
            bit = np.uint64(1) << np.uint64(c)
            x_end[i, c] = (x[i] & bit) != 0
            known[i, c] = ((x[i] | w[i]) & bit) != 0


@jit.njit
def _fill_pairs(first: Int, size: Int, i: Int, j: Int) -> None:
    """Writes every group's pairs (i < j) into ``i`` and ``j``."""
    k = 0
    for g in range(first.shape[0]):
        f, n = first[g], size[g]
        for a in range(n):
            for b in range(a + 1, n):
                i[k] = f + a
                j[k] = f + b
                k += 1


@jit.njit
def _run(
    x: Word, w: Word, first: Int, size: Int, hears: Bool, heard: Bool, rounds: Int, adj: Bool
) -> None:
    """The update of each group to its fixed point, in place: x, w (R,) words, rounds (R,) the
    last round each row's x changed; ``adj`` (W, W) scratch for a group's links."""
    new_x = np.empty(adj.shape[0], dtype=np.uint64)
    new_w = np.empty(adj.shape[0], dtype=np.uint64)
    blind = np.empty(adj.shape[0], dtype=np.uint64)
    p = 0
    for g in range(first.shape[0]):
        f, n = first[g], size[g]
        for a in range(n):
            adj[a, a] = False
            blind[a] = ~w[f + a]  # ¬V: the rounds never change it
            for b in range(a + 1, n):
                adj[a, b] = hears[p]
                adj[b, a] = heard[p]
                p += 1
        t = 0
        while True:
            moved_w = False
            moved_x = False
            for a in range(n):
                hx = np.uint64(0)
                hw = np.uint64(0)
                for b in range(n):
                    if adj[a, b]:
                        hx |= x[f + b]
                        hw |= w[f + b]
                new_x[a] = x[f + a] | (hx & blind[a])
                new_w[a] = w[f + a] | hw
                moved_x |= new_x[a] != x[f + a]
                moved_w |= new_w[a] != w[f + a]
            if not moved_x and not moved_w:
                break
            t += 1
            for a in range(n):
                if new_x[a] != x[f + a]:
                    rounds[f + a] = t
                x[f + a] = new_x[a]
                w[f + a] = new_w[a]
