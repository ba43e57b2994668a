"""Three-valued knowledge as pairs of boolean arrays, and the case split of the exact predictor.

A three-valued value is a pair ``(T, F)``: ``T`` where the value *may be* true, ``F`` where it *may
be* false. Known true is ``(1, 0)``, known false ``(0, 1)``, unknown ``(1, 1)``. The connectives
below are Kleene's strong logic in this encoding::

    not (T, F)          = (F, T)
    (T1, F1) and (T2, F2) = (T1 & T2, F1 | F2)
    (T1, F1) or  (T2, F2) = (T1 | T2, F1 & F2)

For a *read-once* formula (each unknown variable occurs once) over independent inputs, ``T`` and
``F`` are exact: ``T`` holds iff some completion of the unknowns makes the formula true. Formulas
that read a unit more than once are made read-once by :func:`cases`, a case split over those units
(Shannon expansion), which the generated predictor runs for each mode that needs it.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["FALSE", "K3", "TRUE", "Knowledge", "and_", "cases", "const", "known", "not_", "or_"]

K3 = tuple[Any, Any]
"""(may be true, may be false): boolean arrays or Python bools."""

TRUE: K3 = (True, False)
FALSE: K3 = (False, True)


def known(value: ArrayLike, is_known: ArrayLike) -> K3:
    """A two-valued value and where it is known → its three-valued knowledge."""
    v = np.asarray(value, dtype=bool)
    unknown = ~np.asarray(is_known, dtype=bool)
    return v | unknown, ~v | unknown


def const(value: bool) -> K3:
    """A constant as three-valued knowledge."""
    return TRUE if value else FALSE


def not_(x: K3) -> K3:
    """Kleene negation."""
    return x[1], x[0]


def and_(*xs: K3) -> K3:
    """Kleene conjunction of any number of operands (true for none)."""
    t: Any = True
    f: Any = False
    for xt, xf in xs:
        t = t & xt
        f = f | xf
    return t, f


def or_(*xs: K3) -> K3:
    """Kleene disjunction of any number of operands (false for none)."""
    t: Any = False
    f: Any = True
    for xt, xf in xs:
        t = t | xt
        f = f & xf
    return t, f


def cases(units: Sequence[K3]) -> Iterator[tuple[Any, tuple[K3, ...]]]:
    """Every assignment of ``units`` (2**k of them) as ``(consistent, constants)``.

    ``consistent`` is where the assignment is possible given each unit's knowledge (a unit may
    take the value True where its ``T`` holds); ``constants`` are the assigned values as
    three-valued constants, to substitute for the units. The units must be independent (read
    disjoint sets of variables) for the conjunction of their consistencies to be exact.
    """
    for assignment in itertools.product((True, False), repeat=len(units)):
        ok: Any = True
        for (t, f), v in zip(units, assignment, strict=True):
            ok = ok & (t if v else f)
        yield ok, tuple(const(v) for v in assignment)


class Knowledge:
    """What an observer knows of a batch of targets: sub-events and own-state conditions.

    ``s_value``, ``s_known`` (..., n_regions) and ``c_value``, ``c_known`` (..., n_conditions)
    are boolean arrays (broadcast together); a value counts only where it is known.
    """

    def __init__(
        self, s_value: ArrayLike, s_known: ArrayLike, c_value: ArrayLike, c_known: ArrayLike
    ) -> None:
        sv, sk = (np.asarray(a, dtype=bool) for a in (s_value, s_known))
        cv, ck = (np.asarray(a, dtype=bool) for a in (c_value, c_known))
        self.shape: tuple[int, ...] = tuple(
            np.broadcast_shapes(sv.shape[:-1], sk.shape[:-1], cv.shape[:-1], ck.shape[:-1])
        )
        self._s = known(sv, sk)
        self._c = known(cv, ck)

    def s(self, j: int) -> K3:
        """Knowledge of sub-event j."""
        return self._s[0][..., j], self._s[1][..., j]

    def c(self, k: int) -> K3:
        """Knowledge of own-state condition k."""
        return self._c[0][..., k], self._c[1][..., k]

    def empty(self, n: int) -> NDArray[np.bool_]:
        """An all-False (..., n) bool array of the batch shape."""
        return np.zeros((*self.shape, n), dtype=bool)
