"""Numeric helpers of generated code: the rule language's functions with the reference semantics.

Every function is elementwise over numpy arrays (or scalars) and follows
:mod:`rulec.model.evaluate` exactly: ``min``/``max`` keep the first argument unless a later one
is strictly smaller/greater (so NaN handling equals Python's ``min``/``max``), ``wrap`` maps an
angle to (-pi, pi] with the same floating-point operations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["batch_shape", "column", "fmax", "fmin", "stack", "wrap"]

FloatArray = NDArray[np.float64]


def fmin(first: ArrayLike, *rest: ArrayLike) -> Any:
    """min(a, b, ...) with Python's semantics: a later value wins only if strictly smaller."""
    out = np.asarray(first, dtype=np.float64)
    for x in rest:
        x = np.asarray(x, dtype=np.float64)
        out = np.where(x < out, x, out)
    return out


def fmax(first: ArrayLike, *rest: ArrayLike) -> Any:
    """max(a, b, ...) with Python's semantics: a later value wins only if strictly greater."""
    out = np.asarray(first, dtype=np.float64)
    for x in rest:
        x = np.asarray(x, dtype=np.float64)
        out = np.where(x > out, x, out)
    return out


def wrap(angle: ArrayLike) -> Any:
    """Angle (radians) → (-pi, pi]; NaN for a non-finite angle."""
    a = np.asarray(angle, dtype=np.float64)
    two_pi = 2 * np.pi
    with np.errstate(invalid="ignore"):
        r = np.pi - np.fmod(np.pi - a, two_pi)
    r = np.where(r <= -np.pi, r + two_pi, np.where(r > np.pi, r - two_pi, r))
    return np.where(np.isfinite(a), r, np.nan)


def batch_shape(*arrays: NDArray[Any]) -> tuple[int, ...]:
    """The broadcast of the leading (batch) shapes of arrays whose last axis is a feature axis."""
    return tuple(np.broadcast_shapes(*(a.shape[:-1] for a in arrays)))


def stack(shape: tuple[int, ...], columns: list[ArrayLike], dtype: type = np.float64) -> Any:
    """Columns (each broadcastable to ``shape``) → an array of shape ``(*shape, len(columns))``."""
    out: Any = np.empty((*shape, len(columns)), dtype=dtype)
    for j, col in enumerate(columns):
        out[..., j] = col
    return out


def column(value: ArrayLike, shape: tuple[int, ...]) -> Any:
    """A value (scalar or array) broadcast to ``shape`` as a new float array."""
    return np.array(np.broadcast_to(np.asarray(value, dtype=np.float64), shape))
