"""Interval arithmetic over batches: the enclosures of the rule language's expressions.

An interval is a pair ``(lo, hi)`` of float arrays of one shape; a three-valued boolean is a pair
``(can_be_true, can_be_false)`` of bool arrays. Every function returns an interval that holds the
real value of the operation at every point of its argument intervals (the real numbers, not the
floats: bounds are rounded outward). Rounding: ``+ - * /`` and ``sqrt`` are correctly rounded
(error at most half an ulp), so their bounds are moved one ulp outward (``np.nextafter``); numpy's
``sin cos tan atan2 hypot`` and ``^`` may err by a few ulps, so theirs are moved ``LIBM_ULPS`` ulps
outward. Where a bound is NaN (``inf - inf``, ``0 * inf``, a divisor interval holding 0, ``tan``
across a pole) the result is the whole line ``(-inf, inf)``: never narrower than the truth.
``sqrt`` and ``^`` are taken over the part of their argument where they are real. Generated code
(``core.ilaw``, ``core.idynamics``) calls these functions on the expression trees of the
ruleset's laws, dynamics and pose.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Bool3",
    "Iv",
    "abs_",
    "add",
    "and_",
    "atan2",
    "clip",
    "column",
    "compare",
    "cond",
    "const",
    "cos",
    "div",
    "floor",
    "hull",
    "hypot",
    "implies",
    "max_",
    "min_",
    "mul",
    "neg",
    "not_",
    "or_",
    "point",
    "power",
    "round_",
    "sin",
    "sqrt",
    "sub",
    "tan",
    "truth",
    "whole",
    "wrap",
]

Float = NDArray[np.float64]
Iv = tuple[Any, Any]  # (lo, hi), float arrays of one shape
Bool3 = tuple[Any, Any]  # (can be true, can be false)
LIBM_ULPS = 4  # the outward rounding of numpy's transcendental functions, in ulps
PI_LO, PI_HI = np.nextafter(np.pi, 0.0), np.nextafter(np.pi, 4.0)  # pi lies between them
TWO_PI = 2 * np.pi


def _f(x: ArrayLike) -> Float:
    return np.asarray(x, dtype=np.float64)


def _down(x: Float, ulps: int = 1) -> Float:
    """x moved ``ulps`` ulps toward -inf (-inf and NaN stay)."""
    out = x
    for _ in range(ulps):
        out = np.nextafter(out, -np.inf)
    return out


def _up(x: Float, ulps: int = 1) -> Float:
    out = x
    for _ in range(ulps):
        out = np.nextafter(out, np.inf)
    return out


@np.errstate(all="ignore")
def _out(lo: ArrayLike, hi: ArrayLike, ulps: int = 1) -> Iv:
    """Bounds rounded outward by ``ulps``; where either is NaN, the whole line."""
    lo, hi = _f(lo), _f(hi)
    bad = np.isnan(lo) | np.isnan(hi)
    return (
        np.where(bad, -np.inf, _down(lo, ulps) if ulps else lo),
        np.where(bad, np.inf, _up(hi, ulps) if ulps else hi),
    )


def point(x: ArrayLike) -> Iv:
    """A value known exactly (a parameter, a literal): the degenerate interval."""
    v = _f(x)
    return v, v


def const(x: float) -> Iv:
    """A compile-time value."""
    return point(np.float64(x))


def whole(shape: tuple[int, ...] = ()) -> Iv:
    """The whole line."""
    return np.full(shape, -np.inf), np.full(shape, np.inf)


def column(lo: Float, hi: Float, j: int) -> Iv:
    """Column j of a box ``(lo, hi)`` (..., n)."""
    return lo[..., j], hi[..., j]


def hull(a: Iv, b: Iv) -> Iv:
    """The smallest interval holding both (NaN bounds: the whole line)."""
    return _out(np.minimum(a[0], b[0]), np.maximum(a[1], b[1]), 0)


@np.errstate(all="ignore")
def add(a: Iv, b: Iv) -> Iv:
    return _out(a[0] + b[0], a[1] + b[1])


@np.errstate(all="ignore")
def sub(a: Iv, b: Iv) -> Iv:
    return _out(a[0] - b[1], a[1] - b[0])


def neg(a: Iv) -> Iv:
    return -_f(a[1]), -_f(a[0])


@np.errstate(all="ignore")
def _corners(op: Any, a: Iv, b: Iv, ulps: int) -> Iv:
    """The least and greatest of op over the four corners; any NaN corner: the whole line."""
    c = [op(x, y) for x in (a[0], a[1]) for y in (b[0], b[1])]
    bad = np.logical_or.reduce([np.isnan(v) for v in c])
    lo, hi = np.minimum.reduce(c), np.maximum.reduce(c)
    out = _out(lo, hi, ulps)
    return np.where(bad, -np.inf, out[0]), np.where(bad, np.inf, out[1])


def mul(a: Iv, b: Iv) -> Iv:
    """Products; a degenerate 0 times anything finite is 0, ``0 * inf`` the whole line."""
    return _corners(np.multiply, a, b, 1)


def div(a: Iv, b: Iv) -> Iv:
    """Quotients; a divisor interval that holds 0 gives the whole line."""
    lo, hi = _corners(np.divide, a, b, 1)
    zero = (_f(b[0]) <= 0) & (_f(b[1]) >= 0)
    return np.where(zero, -np.inf, lo), np.where(zero, np.inf, hi)


@np.errstate(all="ignore")
def sqrt(a: Iv) -> Iv:
    """sqrt over the part of the interval at or above 0 (its real domain); below 0 only: NaN."""
    lo, hi = _f(a[0]), _f(a[1])
    out = _out(np.sqrt(np.maximum(lo, 0.0)), np.sqrt(hi))
    return np.maximum(out[0], 0.0), out[1]


@np.errstate(all="ignore")
def abs_(a: Iv) -> Iv:
    lo, hi = _f(a[0]), _f(a[1])
    m = np.maximum(np.abs(lo), np.abs(hi))
    low = np.where(lo >= 0, lo, np.where(hi <= 0, -hi, 0.0))
    return _out(low, m, 0)


def min_(*args: Iv) -> Iv:
    lo, hi = _f(args[0][0]), _f(args[0][1])
    for x in args[1:]:
        lo, hi = np.minimum(lo, x[0]), np.minimum(hi, x[1])
    return _out(lo, hi, 0)


def max_(*args: Iv) -> Iv:
    lo, hi = _f(args[0][0]), _f(args[0][1])
    for x in args[1:]:
        lo, hi = np.maximum(lo, x[0]), np.maximum(hi, x[1])
    return _out(lo, hi, 0)


def clip(x: Iv, lo: Iv, hi: Iv) -> Iv:
    """``clip(x, lo, hi)`` = ``min(max(x, lo), hi)``, as the language has it."""
    return min_(max_(x, lo), hi)


@np.errstate(all="ignore")
def floor(a: Iv) -> Iv:
    return _out(np.floor(a[0]), np.floor(a[1]), 0)


@np.errstate(all="ignore")
def round_(a: Iv) -> Iv:
    return _out(np.round(a[0]), np.round(a[1]), 0)


@np.errstate(all="ignore")
def _peaks(lo: Float, hi: Float, at: float) -> Any:
    """Whether [lo, hi] holds a point ``at + 2 k pi`` for an integer k (rounding: widened)."""
    pad = 4e-16 * (np.abs(lo) + np.abs(hi)) + 1e-300
    k = np.ceil((lo - pad - at) / TWO_PI)
    return (k * TWO_PI + at <= hi + pad) | ~np.isfinite(lo) | ~np.isfinite(hi)


@np.errstate(all="ignore")
def _periodic(fn: Any, a: Iv, top: float, bottom: float) -> Iv:
    """sin or cos over an interval: the end values, and ±1 where a peak lies inside."""
    lo, hi = _f(a[0]), _f(a[1])
    e0, e1 = fn(lo), fn(hi)
    out_lo, out_hi = _out(np.minimum(e0, e1), np.maximum(e0, e1), LIBM_ULPS)
    out_hi = np.where(_peaks(lo, hi, top), 1.0, np.minimum(out_hi, 1.0))
    out_lo = np.where(_peaks(lo, hi, bottom), -1.0, np.maximum(out_lo, -1.0))
    wide = ~(hi - lo < TWO_PI)
    return np.where(wide, -1.0, out_lo), np.where(wide, 1.0, out_hi)


def sin(a: Iv) -> Iv:
    return _periodic(np.sin, a, np.pi / 2, -np.pi / 2)


def cos(a: Iv) -> Iv:
    return _periodic(np.cos, a, 0.0, np.pi)


@np.errstate(all="ignore")
def tan(a: Iv) -> Iv:
    """tan, monotone between its poles; an interval holding a pole gives the whole line."""
    lo, hi = _f(a[0]), _f(a[1])
    pad = 4e-16 * (np.abs(lo) + np.abs(hi)) + 1e-300
    k = np.ceil((lo - pad - np.pi / 2) / np.pi)
    pole = (k * np.pi + np.pi / 2 <= hi + pad) | ~np.isfinite(lo) | ~np.isfinite(hi)
    out = _out(np.tan(lo), np.tan(hi), LIBM_ULPS)
    return np.where(pole, -np.inf, out[0]), np.where(pole, np.inf, out[1])


@np.errstate(all="ignore")
def atan2(y: Iv, x: Iv) -> Iv:
    """atan2 over a box: its corners where the box misses the origin and the cut along the
    negative x axis (the angles of a box away from the origin are extreme at corners); otherwise
    the whole range [-pi, pi]."""
    lo, hi = _corners(lambda a, b: np.arctan2(a, b), y, x, LIBM_ULPS)
    cut = (_f(x[0]) <= 0) & (_f(y[0]) <= 0) & (_f(y[1]) >= 0)
    return np.where(cut, -PI_HI, np.maximum(lo, -PI_HI)), np.where(
        cut, PI_HI, np.minimum(hi, PI_HI)
    )


@np.errstate(all="ignore")
def hypot(x: Iv, y: Iv) -> Iv:
    """hypot, increasing in |x| and |y|."""
    ax, ay = abs_(x), abs_(y)
    out = _out(np.hypot(ax[0], ay[0]), np.hypot(ax[1], ay[1]), LIBM_ULPS)
    return np.maximum(out[0], 0.0), out[1]


@np.errstate(all="ignore")
def wrap(a: Iv) -> Iv:
    """An angle to (-pi, pi]: shifted by the whole turns of its lower end where the interval
    stays on one branch, else [-pi, pi]."""
    lo, hi = _f(a[0]), _f(a[1])
    turns = np.round(lo / TWO_PI)
    shift = turns * TWO_PI
    pad = 8e-16 * (np.abs(lo) + np.abs(hi) + 4.0)
    s_lo, s_hi = lo - shift - pad, hi - shift + pad
    ok = (s_lo > -PI_LO) & (s_hi <= PI_LO) & np.isfinite(lo) & np.isfinite(hi)
    return np.where(ok, s_lo, -PI_HI), np.where(ok, s_hi, PI_HI)


@np.errstate(all="ignore")
def power(a: Iv, b: Iv) -> Iv:
    """``a ^ b``. A degenerate integer exponent n: monotone pieces of x^n (an even n is least at
    the point of the base nearest 0, a negative n over a base holding 0 is the whole line); a
    positive base: ``a ^ b`` is monotone in each argument, so its corners bound it; otherwise the
    whole line (a negative base to a real power is NaN)."""
    lo, hi = _f(a[0]), _f(a[1])
    e_lo, e_hi = _f(b[0]), _f(b[1])
    n = e_lo
    integer = (e_lo == e_hi) & (np.floor(n) == n) & np.isfinite(n)
    even = integer & (np.fmod(n, 2.0) == 0)
    p_lo, p_hi = np.power(lo, n), np.power(hi, n)
    # integer exponent: end values, and 0 for an even power over a base holding 0
    i_lo, i_hi = np.minimum(p_lo, p_hi), np.maximum(p_lo, p_hi)
    holds0 = (lo <= 0) & (hi >= 0)
    i_lo = np.where(even & holds0 & (n > 0), 0.0, i_lo)
    i_hi = np.where(even & holds0 & (n > 0), np.maximum(p_lo, p_hi), i_hi)
    i_bad = (n < 0) & holds0
    i_lo = np.where(n == 0, 1.0, i_lo)
    i_hi = np.where(n == 0, 1.0, i_hi)
    c_lo, c_hi = _corners(np.power, (lo, hi), (e_lo, e_hi), LIBM_ULPS)
    w_lo, w_hi = _out(i_lo, i_hi, LIBM_ULPS)
    r_lo, r_hi = sqrt(a)
    use_int = integer & ~i_bad
    positive = (lo > 0) | ((lo >= 0) & (e_lo > 0))  # x ^ b > 0 is continuous from x = 0 up
    root = (e_lo == 0.5) & (e_hi == 0.5)  # x ^ 0.5 is sqrt(x) (LANGUAGE.md §9)
    out_lo = np.where(use_int, w_lo, np.where(root, r_lo, np.where(positive, c_lo, -np.inf)))
    out_hi = np.where(use_int, w_hi, np.where(root, r_hi, np.where(positive, c_hi, np.inf)))
    return out_lo, out_hi


# --- three-valued booleans (conditions inside laws and dynamics) --------------------------------


def truth(v: bool) -> Bool3:
    return np.bool_(v), np.bool_(not v)


def compare(op: str, a: Iv, b: Iv) -> Bool3:
    """Whether ``a op b`` can be true, and whether it can be false, over the intervals."""
    a0, a1, b0, b1 = _f(a[0]), _f(a[1]), _f(b[0]), _f(b[1])
    point_eq = (a0 == a1) & (b0 == b1) & (a0 == b0)
    overlap = (a0 <= b1) & (b0 <= a1)
    table = {
        "<": (a0 < b1, ~(a1 < b0)),
        "<=": (a0 <= b1, ~(a1 <= b0)),
        ">": (a1 > b0, ~(a0 > b1)),
        ">=": (a1 >= b0, ~(a0 >= b1)),
        "==": (overlap, ~point_eq),
        "!=": (~point_eq, overlap),
    }
    return table[op]


def not_(a: Bool3) -> Bool3:
    return a[1], a[0]


def and_(a: Bool3, b: Bool3) -> Bool3:
    return a[0] & b[0], a[1] | b[1]


def or_(a: Bool3, b: Bool3) -> Bool3:
    return a[0] | b[0], a[1] & b[1]


def implies(a: Bool3, b: Bool3) -> Bool3:
    return or_(not_(a), b)


def cond(test: Bool3, then: Iv, orelse: Iv) -> Iv:
    """``then if test else orelse``: either branch where the test is undecided."""
    t, f = np.asarray(test[0], dtype=bool), np.asarray(test[1], dtype=bool)
    both = hull(then, orelse)
    lo = np.where(t & f, both[0], np.where(t, then[0], orelse[0]))
    hi = np.where(t & f, both[1], np.where(t, then[1], orelse[1]))
    return lo, hi
