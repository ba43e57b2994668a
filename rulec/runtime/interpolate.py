"""Interpolation and error estimate of controlled solutions, compiled: step points, slopes, steps
and Hermite weights of solutions A and B → A's positions (B, S + 1, 2) and ε (B,).

The kernel of :mod:`rulec.runtime.controlled` on the compiled path (:mod:`rulec.runtime.jit`),
one loop per row over its samples. It gives the numbers of the numpy reference
(:func:`~rulec.runtime.controlled.hermite`, :func:`~rulec.runtime.controlled.estimate`) bit for
bit: the same weights, the same products and sums in the same order (numba contracts no
multiply-add without fastmath), maxima that keep a NaN as numpy's do, and the square root,
correctly rounded, of ``dx * dx + dy * dy``.

This module imports numba only through :func:`rulec.runtime.jit.njit`, and is imported only
when a batch takes the compiled path.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import jit
from rulec.runtime.controlled import ROUNDING, SAFETY

__all__ = ["interpolate_and_estimate"]

Float = NDArray[np.float64]
Int = NDArray[np.int64]


@jit.njit
def interpolate_and_estimate(
    ya: Float,
    fa: Float,
    ha: Float,
    ka: Int,
    ea: NDArray[np.bool_],
    wa: Float,
    yb: Float,
    fb: Float,
    hb: Float,
    kb: Int,
    eb: NDArray[np.bool_],
    wb: Float,
    positions: Float,
    errors: Float,
) -> None:
    """Step points (B, m + 1, 2), slopes (B, m + 1, 2), steps (B,) and weights (the fields of
    :class:`~rulec.runtime.controlled.Weights`) of A and of B → A's positions (B, S + 1, 2) and
    ε (B,) into ``positions`` and ``errors``: ``hermite`` and ``estimate`` row by row."""
    for r in range(positions.shape[0]):
        d, scale = -np.inf, -np.inf
        for i in range(positions.shape[1]):
            ax, ay = _at(ya, fa, ha[r], ka[i], ea[i], wa, r, i)
            bx, by = _at(yb, fb, hb[r], kb[i], eb[i], wb, r, i)
            positions[r, i, 0] = ax
            positions[r, i, 1] = ay
            dx = ax - bx
            dy = ay - by
            e = np.sqrt(dx * dx + dy * dy)
            if e > d or e != e:
                d = e
            for v in (abs(ax), abs(ay)):
                if v > scale or v != v:
                    scale = v
        errors[r] = SAFETY * d + ROUNDING * scale


@jit.njit
def _at(
    y: Float, f: Float, h: float, k: int, exact: bool, w: Float, r: int, i: int
) -> tuple[float, float]:
    """Row r's interpolant (x, y) at sample i, by the operations of ``hermite``."""
    if exact:
        return y[r, k, 0], y[r, k, 1]
    w0, w1, w2, w3 = w[i, 0], w[i, 1], w[i, 2], w[i, 3]
    x = w0 * y[r, k, 0] + w1 * (h * f[r, k, 0])
    x = x + w2 * y[r, k + 1, 0]
    x = x + w3 * (h * f[r, k + 1, 0])
    z = w0 * y[r, k, 1] + w1 * (h * f[r, k, 1])
    z = z + w2 * y[r, k + 1, 1]
    z = z + w3 * (h * f[r, k + 1, 1])
    return x, z
