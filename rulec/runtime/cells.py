"""The spatial grid's neighbour search, compiled: positions (N, 2) and a radius → for every agent,
the other agents within the radius as padded slots (N, K) and their mask.

The kernel of :func:`rulec.runtime.spatial.neighbour_slots` on the compiled path
(:mod:`rulec.runtime.jit`): one loop per agent over the 3×3 cells of the grid around it (three
spans of the agents sorted by cell: the three cells of a row of the grid have consecutive keys),
which writes the neighbours straight into their slots — no (N, 9·cell) candidate table, no
gather of candidate positions, no sort of the slots. It gives the reference's slots in the
reference's order (the nine cells in turn, each cell's agents by index) and decides a neighbour
on the same number, ``dx * dx + dy * dy <= radius²`` (numba contracts no multiply-add without
fastmath); padded slots hold 0.

This module imports numba only through :func:`rulec.runtime.jit.njit`, and is imported only when
neighbours are searched on the compiled path.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import jit

__all__ = ["neighbour_slots"]

Float = NDArray[np.float64]
Int = NDArray[np.int64]
Bool = NDArray[np.bool_]


@jit.njit
def _scan(px: Float, py: Float, spans: Int, order: Int, r2: float, slots: Int, fill: bool) -> Int:
    """Each agent's three spans of the agents sorted by cell (N, 3, 2): the cells of the rows
    cx − 1, cx, cx + 1 of the grid from cy − 1 to cy + 1 → the number of its neighbours (N,);
    with ``fill``, its neighbours written into ``slots`` (N, K)."""
    n = px.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    for i in range(n):
        c = 0
        for row in range(3):
            for at in range(spans[i, row, 0], spans[i, row, 1]):
                j = order[at]
                if j == i:
                    continue
                ex = px[j] - px[i]
                ey = py[j] - py[i]
                if ex * ex + ey * ey <= r2:
                    if fill:
                        slots[i, c] = j
                    c += 1
        counts[i] = c
    return counts


def neighbour_slots(
    positions: Float, radius: float, grid: tuple[Int, Int, Int, int]
) -> tuple[Int, Bool]:
    """Positions (N, 2), the radius and the grid of :func:`rulec.runtime.spatial.grid` (cell key
    of each agent, the agents sorted by key, their keys, the keys' row width) → (slots (N, K),
    mask (N, K)) as the reference gives them."""
    p = np.asarray(positions, dtype=np.float64)
    px, py = np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1])
    _, order, sorted_keys, width = grid
    # the cells cy − 1 … cy + 1 of a row of the grid are consecutive keys: one span each,
    # searched for the agents in the order of their keys (ascending queries: a fast search)
    rows = [sorted_keys + dx * width for dx in (-1, 0, 1)]
    spans = np.empty((p.shape[0], 3, 2), dtype=np.int64)
    spans[order] = np.stack(
        [np.stack([np.searchsorted(sorted_keys, k - 1), np.searchsorted(sorted_keys, k + 2)], 1)
         for k in rows], 1
    )  # fmt: skip
    r2 = float(radius) * float(radius)
    none = np.zeros((0, 0), dtype=np.int64)
    counts = _scan(px, py, spans, order, r2, none, False)
    k = int(counts.max(initial=0))
    slots = np.zeros((p.shape[0], k), dtype=np.int64)
    _scan(px, py, spans, order, r2, slots, True)
    mask: Bool = np.arange(k)[None, :] < counts[:, None]
    return slots, mask
