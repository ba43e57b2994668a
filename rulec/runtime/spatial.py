"""Spatial queries: positions → for every agent, the other agents within a radius, as padded slots.

A uniform grid of cell size ``radius`` finds the candidates in the 3×3 cells around each agent, so
the cost grows with N·(neighbours), not N². The result is a pair (slots (N, K) int, mask (N, K)
bool): row i lists the agents j ≠ i with |p_j − p_i| ≤ radius, padded to the largest count K.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import jit

SMALL = 64
Grid = tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], int]


def neighbour_slots(
    positions: NDArray[np.float64], radius: float
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """(N, 2) positions and a radius → (slots (N, K), mask (N, K)), self excluded: row i's
    neighbours in the grid's order (the 3×3 cells around it in turn, each cell's agents by
    index; every agent by index in a small team). Where the batch takes the compiled path
    (:func:`rulec.runtime.jit.use`) the kernel of :mod:`rulec.runtime.cells` gives the same
    slots and mask (padding aside)."""
    n = positions.shape[0]
    if n > SMALL and np.isfinite(radius) and jit.use(n):
        from rulec.runtime import cells

        return cells.neighbour_slots(positions, radius, grid(positions, max(radius, 1e-9)))
    return reference_slots(positions, radius)


def reference_slots(
    positions: NDArray[np.float64], radius: float
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """:func:`neighbour_slots` in numpy: the candidates of the grid, their squared distances
    ``dx * dx + dy * dy`` against radius², compacted."""
    n = positions.shape[0]
    cand = candidate_slots(positions, radius)
    valid = cand >= 0
    safe = np.where(valid, cand, 0)
    d = positions[safe] - positions[:, None, :]
    near = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] <= radius * radius
    valid &= (safe != np.arange(n)[:, None]) & near
    return _compact(safe, valid)


def candidate_slots(positions: NDArray[np.float64], radius: float) -> NDArray[np.int64]:
    """(N, 2) positions and a radius → (N, K) candidates, -1 for padding: row i holds every
    agent within ``radius`` of agent i, and others (those of the 3×3 grid cells around it, or
    every agent of a small team), agent i itself included."""
    n = positions.shape[0]
    if n <= SMALL or not np.isfinite(radius):
        return np.asarray(np.broadcast_to(np.arange(n), (n, n)), dtype=np.int64)
    return _grid_candidates(positions, max(radius, 1e-9))


def grid(p: NDArray[np.float64], r: float) -> Grid:
    """Positions (N, 2) and the cell size → (each agent's cell key (N,), the agents sorted by key
    (stably: by index within a cell), their keys, the width of a row of cells): cell (cx, cy)
    has key (cx + 1)·width + cy + 1, so that the 3×3 cells around it are the keys ± width, ± 1."""
    cells = np.floor(p / r).astype(np.int64)
    cells -= cells.min(axis=0)
    width = int(cells[:, 1].max()) + 3
    key = (cells[:, 0] + 1) * width + (cells[:, 1] + 1)
    order = np.argsort(key, kind="stable").astype(np.int64)
    return key, order, key[order], width


def _grid_candidates(p: NDArray[np.float64], r: float) -> NDArray[np.int64]:
    key, order, sorted_keys, width = grid(p, r)
    blocks = []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            k = key + dx * width + dy
            lo = np.searchsorted(sorted_keys, k, "left")
            hi = np.searchsorted(sorted_keys, k, "right")
            span = int((hi - lo).max(initial=0))
            if span == 0:
                continue
            idx = lo[:, None] + np.arange(span)[None, :]
            ok = idx < hi[:, None]
            blocks.append(np.where(ok, order[np.minimum(idx, len(order) - 1)], -1))
    return np.concatenate(blocks, axis=1) if blocks else np.full((len(p), 0), -1, np.int64)


def _compact(
    cand: NDArray[np.int64], valid: NDArray[np.bool_]
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Move the valid slots of every row to the front and cut to the longest row."""
    k = int(valid.sum(axis=1).max(initial=0))
    order = np.argsort(~valid, axis=1, kind="stable")[:, :k]
    return np.take_along_axis(cand, order, 1), np.take_along_axis(valid, order, 1)
