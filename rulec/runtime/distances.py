"""Distances of predicted and measured paths, compiled: paths (C, S, 2) and measured paths
(B, S', 2) with the measured row of each candidate (C,) → distances (C,).

The kernels of :func:`rulec.runtime.verify.distance_of` on the compiled path
(:mod:`rulec.runtime.jit`), one loop per candidate over its samples: no (C, S, S') temporaries
and no gather of the measured paths. They give the numbers of the numpy reference
(:func:`~rulec.runtime.verify.hausdorff_paths`, :func:`~rulec.runtime.verify.aligned_paths`) bit
for bit: the squared distance of two samples is ``dx * dx + dy * dy`` in that order (numba
contracts no multiply-add without fastmath), the minima and maxima propagate NaN as numpy's do,
and the square root, monotone and correctly rounded, is taken last, as there.

This module imports numba only through :func:`rulec.runtime.jit.njit`, and is imported only
when a distance is computed on the compiled path.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import jit

__all__ = ["compiled"]

Float = NDArray[np.float64]
Int = NDArray[np.int64]
Kernel = Callable[[Float, Float, Int, Float], None]


@jit.njit
def _finite(p: Float, c: int) -> bool:
    """Whether every coordinate of path p[c] is finite."""
    for i in range(p.shape[1]):  # noqa: SIM110 (numba compiles the loop, not all() of a generator)
        if not (np.isfinite(p[c, i, 0]) and np.isfinite(p[c, i, 1])):
            return False
    return True


@jit.njit
def _directed(a: Float, c: int, b: Float, r: int) -> float:
    """Finite paths a[c] (S, 2), b[r] (S', 2) → max over a's samples of the squared distance to
    the nearest of b's. The samples of a are taken from the last, the search of each starts at
    its own time and stops as soon as a sample of b no farther than the largest so far shows it
    cannot raise it (an exact early break: the value is one of the squared distances, the one
    the full search selects; two equal paths, such as a window's padding, take one distance per
    sample)."""
    n, m = a.shape[1], b.shape[1]
    worst = 0.0
    for i in range(n - 1, -1, -1):  # the last samples first: paths part most at the end
        ax, ay = a[c, i, 0], a[c, i, 1]
        near = np.inf
        j = min(i, m - 1) - 1
        for _ in range(m):
            j = j + 1 if j + 1 < m else 0
            dx = ax - b[r, j, 0]
            dy = ay - b[r, j, 1]
            d = dx * dx + dy * dy
            if d < near:
                near = d
                if near <= worst:
                    break
        if near > worst:
            worst = near
    return worst


@jit.njit
def _hausdorff_full(a: Float, c: int, b: Float, r: int) -> float:
    """Paths a[c], b[r] → the squared Hausdorff distance by the full search, a running minimum or
    maximum taking a NaN and keeping it (numpy's)."""
    n, m = a.shape[1], b.shape[1]
    col = np.full(m, np.inf)
    worst = -np.inf
    for i in range(n):
        ax, ay = a[c, i, 0], a[c, i, 1]
        near = np.inf
        for j in range(m):
            dx = ax - b[r, j, 0]
            dy = ay - b[r, j, 1]
            d = dx * dx + dy * dy
            if d < near or d != d:
                near = d
            if d < col[j] or d != d:
                col[j] = d
        if near > worst or near != near:
            worst = near
    for j in range(m):
        if col[j] > worst or col[j] != col[j]:
            worst = col[j]
    return worst


def _hausdorff_rows(a: Float, b: Float, rows: Int, out: Float) -> None:
    """Paths a (C, S, 2), measured b (B, S', 2), rows (C,) → out (C,): the Hausdorff distance
    of a[c] and b[rows[c]]; by the early-break search where both paths are finite (no square
    distance is NaN then), else by the full one."""
    for c in range(a.shape[0]):
        r = rows[c]
        if _finite(a, c) and _finite(b, r):
            worst = max(_directed(a, c, b, r), _directed(b, r, a, c))
        else:
            worst = _hausdorff_full(a, c, b, r)
        out[c] = np.sqrt(worst)


def _aligned_rows(a: Float, b: Float, rows: Int, out: Float) -> None:
    """Paths a (C, S, 2), measured b (B, S, 2), rows (C,) → out (C,): the largest distance of
    the samples of one time of a[c] and b[rows[c]] (a NaN kept, as numpy's maximum does)."""
    for c in range(a.shape[0]):
        r = rows[c]
        worst = -np.inf
        for i in range(a.shape[1]):
            dx = a[c, i, 0] - b[r, i, 0]
            dy = a[c, i, 1] - b[r, i, 1]
            d = dx * dx + dy * dy
            if d > worst or d != d:
                worst = d
        out[c] = np.sqrt(worst)


@cache
def _kernel(name: str) -> Kernel:
    fn = {"aligned": _aligned_rows, "hausdorff": _hausdorff_rows}[name]
    kernel: Kernel = jit.njit(fn)
    return kernel


@cache
def compiled(name: str) -> Callable[..., Float]:
    """A distance's name → its compiled form: paths a (C, S, 2), measured b (C or B, S', 2)
    and optionally rows (C,) (default: row c of b for a[c]) → distances (C,). numba compiles
    the kernel at the first call (or loads it from its cache on disk)."""
    if name == "aligned":
        check: Callable[[Float, Float], None] = _same_samples
    else:
        check = _any_samples

    def distance(a: Any, b: Any, rows: Any = None) -> Float:
        pa = np.ascontiguousarray(a, dtype=np.float64)
        pb = np.ascontiguousarray(b, dtype=np.float64)
        check(pa, pb)
        at = np.arange(pa.shape[0]) if rows is None else np.asarray(rows, dtype=np.int64)
        if at.shape != pa.shape[:1] or (at.size and not 0 <= at.min() <= at.max() < pb.shape[0]):
            raise ValueError(f"distance: rows {at.shape} of {pb.shape[0]} measured paths")
        out = np.empty(pa.shape[0])
        if pa.shape[0]:
            _kernel(name)(pa, pb, at, out)
        return out

    return distance


def _any_samples(a: Float, b: Float) -> None:
    if a.ndim != 3 or b.ndim != 3 or a.shape[2] != 2 or b.shape[2] != 2:
        raise ValueError(f"distance: paths {a.shape} and {b.shape}; expected (C, S, 2) twice")
    if a.shape[1] == 0 or b.shape[1] == 0:
        raise ValueError(f"distance: paths {a.shape} and {b.shape} without samples")


def _same_samples(a: Float, b: Float) -> None:
    _any_samples(a, b)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"aligned distance: paths {a.shape} and {b.shape}; expected one S")
