"""The spread of the uncertainty box's pieces, compiled: grids of paths (A, 3, 3, S, 2) → the
estimate (A,) of :func:`rulec.runtime.verify._spread` (the reference), in one pass per piece.

The same operations in the same order as the numpy reference, sample by sample and coordinate
by coordinate (numba contracts no multiply-add without fastmath), the norms ``sqrt(x * x + y * y)``
as numpy's sum over two coordinates, and every maximum taking a NaN and keeping it as numpy's
do: the same numbers bit for bit. Imported only on the compiled path (:mod:`rulec.runtime.jit`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import jit

__all__ = ["spread"]

Float = NDArray[np.float64]


@jit.njit
def _norm(x: float, y: float) -> float:
    return float(np.sqrt(x * x + y * y))


@jit.njit
def _top(v: float, m: float) -> float:
    """max(m, v) as numpy's maximum: NaN if either is."""
    if v != v or m != m:
        return np.nan
    return v if v > m else m


@jit.njit
def _spread_rows(G: Float, out: Float) -> None:
    """Grids G (A, 3, 3, S, 2) → out (A,), the reference's formulas at each sample."""
    for p in range(G.shape[0]):
        worst = -np.inf
        for s in range(G.shape[3]):
            cx, cy = G[p, 1, 1, s, 0], G[p, 1, 1, s, 1]
            v22x, v22y = G[p, 2, 2, s, 0], G[p, 2, 2, s, 1]
            v00x, v00y = G[p, 0, 0, s, 0], G[p, 0, 0, s, 1]
            v20x, v20y = G[p, 2, 0, s, 0], G[p, 2, 0, s, 1]
            v02x, v02y = G[p, 0, 2, s, 0], G[p, 0, 2, s, 1]
            v21x, v21y = G[p, 2, 1, s, 0], G[p, 2, 1, s, 1]
            o1x, o1y = (v22x - v00x) / 2, (v22y - v00y) / 2
            o2x, o2y = (v20x - v02x) / 2, (v20y - v02y) / 2
            q1x, q1y = (v22x + v00x) / 2 - cx, (v22y + v00y) / 2 - cy
            q2x, q2y = (v20x + v02x) / 2 - cx, (v20y + v02y) / 2 - cy
            ax = v21x - cx - (o1x + o2x) / 2
            ay = v21y - cy - (o1y + o2y) / 2
            quad = (
                _norm(ax, ay)
                + _norm((q1x + q2x) / 2 - ax, (q1y + q2y) / 2 - ay)
                + _norm(q1x - q2x, q1y - q2y) / 2
            )
            # seen: the corners (0, 0), (2, 0), (0, 2), (2, 2), then EDGE (2, 1)
            seen = _norm(v00x - cx, v00y - cy)
            seen = _top(_norm(v20x - cx, v20y - cy), seen)
            seen = _top(_norm(v02x - cx, v02y - cy), seen)
            seen = _top(_norm(v22x - cx, v22y - cy), seen)
            seen = _top(_norm(v21x - cx, v21y - cy), seen)
            bound = _top(seen, _top(_norm(o2x, o2y), _norm(o1x, o1y)) + quad)
            worst = bound if s == 0 else _top(bound, worst)
        out[p] = worst


def spread(G: Float) -> Float:
    """Grids of paths (A, 3, 3, S, 2) of the box's pieces → the estimate (A,) of
    :func:`rulec.runtime.verify._spread`."""
    g = np.ascontiguousarray(G, dtype=np.float64)
    if g.ndim != 5 or g.shape[1:3] != (3, 3) or g.shape[4] != 2 or g.shape[3] == 0:
        raise ValueError(f"spread: grids of shape {g.shape}; expected (A, 3, 3, S, 2)")
    out = np.empty(g.shape[0])
    if g.shape[0]:
        _spread_rows(g, out)
    return out
