"""Communication: agent positions → the communication graph (networkx) and its adjacency matrix.

Links come from a range (agents closer than it communicate) or from an explicit list of pairs. The
graph is rebuilt every period from the true positions; the consensus reads its adjacency matrix.
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx
import numpy as np
from numpy.typing import NDArray


def comm_graph(
    names: Sequence[str],
    positions: NDArray[np.float64],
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
    d = np.hypot(*(positions[:, None, :] - positions[None, :, :]).transpose(2, 0, 1))
    i, j = np.nonzero(np.triu(d < comm_range, k=1))
    g.add_edges_from((names[a], names[b]) for a, b in zip(i.tolist(), j.tolist(), strict=True))
    return g


def adjacency(g: nx.Graph, names: Sequence[str]) -> NDArray[np.bool_]:
    """The (N, N) boolean adjacency matrix of ``g`` in the order of ``names``, no self loops."""
    a: NDArray[np.bool_] = nx.to_numpy_array(g, nodelist=list(names), dtype=bool, weight=None)
    np.fill_diagonal(a, False)
    return a


def range_adjacency(positions: NDArray[np.float64], comm_range: float) -> NDArray[np.bool_]:
    """(N, 2) positions → adjacency of agents closer than ``comm_range`` (no graph object)."""
    diff = positions[:, None, :] - positions[None, :, :]
    a: NDArray[np.bool_] = np.einsum("ijk,ijk->ij", diff, diff) < comm_range * comm_range
    np.fill_diagonal(a, False)
    return a
