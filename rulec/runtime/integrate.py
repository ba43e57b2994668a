"""The reference integrator: fixed-step classical Runge–Kutta (RK4), vectorised over a batch."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["rk4"]

Deriv = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def rk4(deriv: Deriv, q0: ArrayLike, h: ArrayLike, substeps: int) -> Any:
    """``q0`` (..., n) and step ``h`` (...) → samples (..., substeps + 1, n) of q̇ = deriv(q).

    ``deriv`` is evaluated at every stage (feedback laws are re-evaluated continuously). The
    operations are those of :func:`rulec.model.evaluate.simulate`, in the same order.
    """
    if substeps < 1:
        raise ValueError(f"substeps must be at least 1, not {substeps}")
    q = np.array(q0, dtype=np.float64)
    step = np.asarray(h, dtype=np.float64)[..., None]
    out = np.empty((*q.shape[:-1], substeps + 1, q.shape[-1]))
    out[..., 0, :] = q
    with np.errstate(all="ignore"):
        for k in range(substeps):
            k1 = deriv(q)
            k2 = deriv(q + step / 2 * k1)
            k3 = deriv(q + step / 2 * k2)
            k4 = deriv(q + step * k3)
            q = q + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out[..., k + 1, :] = q
    return out
