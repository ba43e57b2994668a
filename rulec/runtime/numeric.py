"""The arithmetic of the rule language (LANGUAGE.md §9, "Arithmetic"), elementwise over arrays.

Generated monitors compute with these functions on batches and the reference interpreter
(:mod:`rulec.model.evaluate`) with :func:`scalar` on one value at a time, so both give the same
bits: IEEE 754 binary64, numpy's float64 functions, no exception ever (``1/0`` is ``inf``,
``sqrt(-1)`` is NaN). The functions that numpy may round differently by memory layout
(``sin cos tan atan2 hypot`` and ``^``) read their arguments as contiguous arrays.
``min``/``max`` keep the first argument unless a later one is strictly smaller/greater (so NaN
handling equals Python's ``min``/``max``); ``wrap`` maps an angle to (-pi, pi]; :func:`power` is
``^``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "atan2",
    "batch_shape",
    "column",
    "cos",
    "fmax",
    "fmin",
    "hypot",
    "power",
    "scalar",
    "sin",
    "stack",
    "tan",
    "wrap",
]

FloatArray = NDArray[np.float64]
_TWO_PI = 2 * np.pi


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
    """Angle (radians) → (-pi, pi]; NaN for a non-finite angle.

    The value is ``r = pi - fmod(pi - a, 2 pi)``, then ``r - 2 pi`` where ``r > pi``. When every
    ``pi - a`` lies in (-2 pi, 4 pi) (angles within two turns, the common case), the ``fmod`` is
    replaced by one exact subtraction of 2 pi (Sterbenz: ``z - 2 pi`` is exact for ``z`` in
    [2 pi, 4 pi)), so the bits are those of ``fmod``; and ``r`` is never at or below -pi (``pi - z``
    is exact for ``z`` in [pi/2, 2 pi)), so no test for it is needed.
    """
    a = np.asarray(angle, dtype=np.float64)
    z = np.pi - a
    if z.min(initial=0.0) > -_TWO_PI and z.max(initial=0.0) < 2 * _TWO_PI:
        z = z - _TWO_PI * (z >= _TWO_PI)
    else:  # an angle beyond two turns, infinite or NaN
        with np.errstate(invalid="ignore"):
            z = np.where(np.isfinite(a), np.fmod(z, _TWO_PI), np.nan)
    r = np.pi - z
    return r - _TWO_PI * (r > np.pi)


def power(base: ArrayLike, exponent: ArrayLike) -> Any:
    """``base ^ exponent``: IEEE 754 ``pow`` (C99 Annex F), elementwise, whatever the shapes.

    ``0 ^ -1`` is ``inf`` (``-inf`` for ``-0``), a negative base to a non-integer power is NaN,
    ``(-2) ^ 3`` is -8, an overflow is ``inf`` with the sign of the exact result, ``x ^ 0`` and
    ``1 ^ y`` are 1. ``x ^ 2`` is ``x * x``, ``x ^ -1`` is ``1 / x`` and ``x ^ 0.5`` is ``sqrt(x)``
    (``+0`` for ``-0``, ``inf`` for ``-inf``), each correctly rounded; other powers are numpy's
    ``np.power`` on contiguous arrays. (Numpy alone takes a faster, differently rounded path when
    the exponent is a scalar 2, 0.5 or -1; here every shape gives the same bits.)
    """
    a, b = np.broadcast_arrays(np.asarray(base, np.float64), np.asarray(exponent, np.float64))
    shape = a.shape
    a, b = _forward(a).reshape(-1), _forward(b).reshape(-1)
    with np.errstate(all="ignore"):
        out = np.power(a, b)
        out = np.where(b == 2.0, a * a, out)
        out = np.where(b == -1.0, 1.0 / a, out)
        root = np.where(a == -np.inf, np.inf, np.sqrt(a) + 0.0)  # + 0.0: -0 -> +0
        out = np.where(b == 0.5, root, out)
    return out.reshape(shape)


def _forward(x: ArrayLike) -> Any:
    """A float array of the same shape that numpy's vector loops read (for a view with negative
    strides, numpy takes a scalar loop that can differ in the last bit)."""
    a = np.asarray(x, dtype=np.float64)
    return a if a.flags.c_contiguous else np.ascontiguousarray(a)


def sin(x: ArrayLike) -> Any:
    """sin, the same bits for any layout of ``x``."""
    return np.sin(_forward(x))


def cos(x: ArrayLike) -> Any:
    """cos, the same bits for any layout of ``x``."""
    return np.cos(_forward(x))


def tan(x: ArrayLike) -> Any:
    """tan, the same bits for any layout of ``x``."""
    return np.tan(_forward(x))


def atan2(y: ArrayLike, x: ArrayLike) -> Any:
    """atan2(y, x) in (-pi, pi], the same bits for any layout."""
    return np.arctan2(_forward(y), _forward(x))


def hypot(x: ArrayLike, y: ArrayLike) -> Any:
    """sqrt(x^2 + y^2) without overflow, the same bits for any layout."""
    return np.hypot(_forward(x), _forward(y))


def scalar(fn: Callable[..., Any], *args: float) -> float:
    """One value of an elementwise function, computed by the same numpy loop as for a batch."""
    with np.errstate(all="ignore"):
        return float(fn(*(np.full(1, x, dtype=np.float64) for x in args))[0])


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
