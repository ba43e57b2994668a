"""Branches: the non-smooth operations of a law, with the branch each one took.

The generated numpy closed loops (``core._field_MODE(Q, P, K)``) call these in place of the
functions of :mod:`rulec.runtime.numeric`: each returns the same value (the same bits) and, when
``K`` is a list, appends the code of the branch it took (a float array, or a scalar): ``min`` /
``max`` the index of the argument kept (``clip`` is a ``max`` then a ``min``), ``wrap`` the turns
it removed, ``round((a - wrap(a)) / 2 pi)``, ``abs`` ``x < 0``, ``floor`` / ``round`` the
integer, ``a if c else b`` the truth of ``c``, ``atan2(y, x)`` ``x < 0 and y`` negative (its cut
along the negative x axis), ``tan`` the branch between its poles ``floor(x / pi + 1/2)``, a
division ``b < 0`` (its pole), ``^`` the sign of the base ``base < 0``. The compiled row kernel
(:mod:`rulec.codegen.rows`) computes the same codes. Two evaluations of a law whose codes are
equal (NaN equal to NaN) took the same branch of every non-smooth operation: the law is then one
smooth expression between them. :class:`Branches` compares the codes of every evaluation of a
row with those of its first one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rulec.runtime import numeric as _num

__all__ = [
    "Branches",
    "abs_",
    "atan2",
    "div",
    "floor",
    "fmax",
    "fmin",
    "power",
    "round_",
    "tan",
    "where",
    "wrap",
]

Codes = list[Any] | None
_TWO_PI = 2 * np.pi


def _extreme(K: Codes, values: tuple[ArrayLike, ...], smaller: bool) -> Any:
    out = np.asarray(values[0], dtype=np.float64)
    index: Any = np.float64(0.0)
    for i, x in enumerate(values[1:], start=1):
        x = np.asarray(x, dtype=np.float64)
        wins = x < out if smaller else x > out
        out = np.where(wins, x, out)
        if K is not None:
            index = np.where(wins, np.float64(i), index)
    if K is not None:
        K.append(index)
    return out


def fmin(K: Codes, first: ArrayLike, *rest: ArrayLike) -> Any:
    """numeric.fmin; code: the index of the argument kept."""
    return _extreme(K, (first, *rest), True)


def fmax(K: Codes, first: ArrayLike, *rest: ArrayLike) -> Any:
    """numeric.fmax; code: the index of the argument kept."""
    return _extreme(K, (first, *rest), False)


def wrap(K: Codes, angle: ArrayLike) -> Any:
    """numeric.wrap; code: the turns removed, round((a - wrap(a)) / 2 pi) (NaN if a is not
    finite)."""
    r = _num.wrap(angle)
    if K is not None:
        K.append(np.round((np.asarray(angle, dtype=np.float64) - r) / _TWO_PI))
    return r


def abs_(K: Codes, x: ArrayLike) -> Any:
    """np.abs; code: x < 0."""
    if K is not None:
        K.append(np.less(x, 0.0))
    return np.abs(x)


def floor(K: Codes, x: ArrayLike) -> Any:
    """np.floor; code: the value."""
    r = np.floor(x)
    if K is not None:
        K.append(r)
    return r


def round_(K: Codes, x: ArrayLike) -> Any:
    """np.round; code: the value."""
    r = np.round(np.asarray(x, dtype=np.float64))
    if K is not None:
        K.append(r)
    return r


def where(K: Codes, test: ArrayLike, then: ArrayLike, orelse: ArrayLike) -> Any:
    """np.where (``then if test else orelse``); code: the truth of the test."""
    if K is not None:
        K.append(np.asarray(test, dtype=np.bool_))
    return np.where(test, then, orelse)


def atan2(K: Codes, y: ArrayLike, x: ArrayLike) -> Any:
    """numeric.atan2; code: x < 0 and y's sign bit set (the value jumps by 2 pi across the
    negative x axis, from y = +0 to y = -0)."""
    if K is not None:
        K.append(np.less(x, 0.0) & np.signbit(y))
    return _num.atan2(y, x)


def tan(K: Codes, x: ArrayLike) -> Any:
    """numeric.tan; code: the branch floor(x / pi + 1/2) between two poles."""
    if K is not None:
        K.append(np.floor(np.asarray(x, dtype=np.float64) / np.pi + 0.5))
    return _num.tan(x)


def div(K: Codes, a: ArrayLike, b: ArrayLike) -> Any:
    """a / b; code: b < 0 (the side of the pole)."""
    if K is not None:
        K.append(np.less(b, 0.0))
    return np.divide(a, b)


def power(K: Codes, base: ArrayLike, exponent: ArrayLike) -> Any:
    """numeric.power; code: base < 0 (a pole at 0 for a negative exponent, NaN below 0 for a
    non-integer one)."""
    if K is not None:
        K.append(np.less(base, 0.0))
    return _num.power(base, exponent)


class Branches:
    """The rows (B,) of a block whose law took another branch at some evaluation than at the
    first: :meth:`note` the codes of each evaluation, in order; ``changed`` (B,) bool."""

    def __init__(self, size: int) -> None:
        self.first: list[Any] | None = None
        self.changed: NDArray[np.bool_] = np.zeros(size, dtype=np.bool_)

    def note(self, codes: list[Any]) -> None:
        """The codes of one evaluation (the same operations, in the same order, every time)."""
        if self.first is None:
            self.first = codes
            return
        for c, f in zip(codes, self.first, strict=True):
            c, f = np.asarray(c, dtype=np.float64), np.asarray(f, dtype=np.float64)
            self.changed |= (c != f) & ((c == c) | (f == f))
