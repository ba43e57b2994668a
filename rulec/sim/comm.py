"""Communication: agent positions → who talks to whom.

Links come from a range (agents closer than it communicate) or from an explicit list of pairs.
Two views of the same links:

- :func:`comm_graph` / :func:`adjacency`: the networkx graph and its dense (N, N) matrix, for
  report-sized runs;
- :class:`~rulec.runtime.links.Links` (:func:`links`): adjacency *within groups* of agents,
  (T, W) → (T, W, W), which is all the consensus needs (the observers of each target); the
  runtime's ``RangeLinks`` computes it from positions, in O(T·W²) memory, so a swarm of 10,000
  robots never builds an N×N matrix.

Both views give the same links: a range link is ``hypot(p_a − p_b) < range``.
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from rulec.runtime.links import Links, MatrixLinks, RangeLinks
from rulec.runtime.spatial import neighbour_slots

__all__ = [
    "Links",
    "MatrixLinks",
    "RangeLinks",
    "adjacency",
    "comm_graph",
    "links",
    "range_adjacency",
    "range_pairs",
]

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]
SLACK = 1e-9  # relative widening of the grid query; the exact test is applied afterwards


def links(
    names: Sequence[str],
    positions: Float,
    comm_range: float | None,
    pairs: Sequence[tuple[str, str]] | None,
) -> Links:
    """A scenario's communication (range or explicit pairs) at the given positions → Links."""
    if pairs is not None or comm_range is None:
        return MatrixLinks(adjacency(comm_graph(names, positions, comm_range, pairs), names))
    return RangeLinks(np.asarray(positions, dtype=float), float(comm_range))


def range_pairs(positions: Float, comm_range: float) -> tuple[Int, Int]:
    """(N, 2) positions → the pairs (i, j), i < j, with ``hypot(p_i − p_j) < comm_range``, in
    row-major order; found with the spatial grid (no N×N matrix unless the range is infinite)."""
    n = positions.shape[0]
    if n < 2 or not comm_range > 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    slots, mask = neighbour_slots(positions, comm_range * (1 + SLACK))
    i = np.repeat(np.arange(n), slots.shape[1])[mask.ravel()]
    j = slots.ravel()[mask.ravel()]
    d = np.hypot(positions[i, 0] - positions[j, 0], positions[i, 1] - positions[j, 1])
    keep = (i < j) & (d < comm_range)
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))
    return i[order], j[order]


def comm_graph(
    names: Sequence[str],
    positions: Float,
    comm_range: float | None,
    links: Sequence[tuple[str, str]] | None,
) -> nx.Graph:
    """Names and (N, 2) positions → the undirected communication graph over the names."""
    g = nx.Graph()
    g.add_nodes_from(names)
    if links is not None:
        g.add_edges_from((a, b) for a, b in links if a != b)
        return g
    if comm_range is None or len(names) < 2:
        return g
    i, j = range_pairs(np.asarray(positions, dtype=float), comm_range)
    g.add_edges_from((names[a], names[b]) for a, b in zip(i.tolist(), j.tolist(), strict=True))
    return g


def adjacency(g: nx.Graph, names: Sequence[str]) -> Bool:
    """The (N, N) boolean adjacency matrix of ``g`` in the order of ``names``, no self loops."""
    a: Bool = nx.to_numpy_array(g, nodelist=list(names), dtype=bool, weight=None)
    np.fill_diagonal(a, False)
    return a


def range_adjacency(positions: Float, comm_range: float) -> Bool:
    """(N, 2) positions → adjacency of agents closer than ``comm_range`` (no graph object)."""
    n = positions.shape[0]
    a: Bool = np.zeros((n, n), dtype=bool)
    i, j = range_pairs(positions, comm_range)
    a[i, j] = a[j, i] = True
    return a
