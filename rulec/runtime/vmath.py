"""Vector math: ``sin``, ``cos`` and ``atan2`` as straight-line arithmetic, for compiled kernels.

A loop that calls the C library's ``sin`` cannot be vectorised: each call is a function call, one
row at a time. These functions have no call and no branch (every choice is a select), so once
numba has inlined them into a loop over rows, LLVM runs the loop on several rows per instruction
(the lanes kernel of a generated monitor, ``_lanes``). They are the algorithms of fdlibm (FreeBSD's
``k_sin.c``, ``k_cos.c``, ``e_rem_pio2.c``, ``s_atan.c`` and ``e_atan2.c``), with every branch that
picks a reduction interval turned into a select:

- ``sin`` and ``cos``: the argument is reduced by the nearest multiple of pi/2 against pi/2 to
  151 bits (fdlibm's three 33-bit pieces, every iteration taken), then fdlibm's kernels on the
  reduced argument as a double-double;
- ``atan2``: fdlibm's ``atan`` of min(|x|, |y|) / max(|x|, |y|) (in [0, 1]), then pi/2 minus it
  where |y| > |x|, pi minus that where x < 0, and the sign of y.

Each is within 2 units in the last place of the C library's value (tests/test_runtime_vmath.py) on
its *domain*, which the ``*_ok`` functions test: for ``sin`` and
``cos`` a finite argument of magnitude below :data:`TRIG_LIMIT`, for ``atan2`` finite arguments
not both zero. Outside it the value is unspecified: a kernel that calls these functions marks the
row, and the row is computed again by the scalar kernel (which calls the C library's functions).

The functions run as plain Python too (on floats); :func:`compiled` gives them compiled by numba,
for a kernel to inline.
"""

from __future__ import annotations

import hashlib
import math
from functools import cache
from pathlib import Path
from types import FunctionType, ModuleType

import numpy as np

__all__ = ["TRIG_LIMIT", "atan2", "atan2_ok", "compiled", "cos", "key", "sin", "trig_ok"]

TRIG_LIMIT = 823549.0
"""Just below 2^19 pi/2: the multiple n of pi/2 nearest the argument is at most 2^19, so n times
each 33-bit piece of pi/2 is exact (fdlibm's medium case goes to 2^20 pi/2)."""

_INVPIO2 = 6.36619772367581382433e-01  # 2 / pi
_PIO2_1 = 1.57079632673412561417e00  # the first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # the next 33 bits
_PIO2_2T = 2.02226624879595063154e-21  # pi/2 - (_PIO2_1 + _PIO2_2)
_PIO2_3 = 2.02226624871116645580e-21  # the third 33 bits
_PIO2_3T = 8.47842766036889956997e-32  # pi/2 - (_PIO2_1 + _PIO2_2 + _PIO2_3)

_S1 = -1.66666666666666324348e-01  # fdlibm k_sin.c
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02  # fdlibm k_cos.c
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11

_ATANHI_0 = 4.63647609000806093515e-01  # atan(0.5), fdlibm s_atan.c
_ATANLO_0 = 2.26987774529616870924e-17
_ATANHI_1 = 7.85398163397448278999e-01  # atan(1)
_ATANLO_1 = 3.06161699786838301793e-17
_AT0 = 3.33333333333329318027e-01
_AT1 = -1.99999999998764832476e-01
_AT2 = 1.42857142725034663711e-01
_AT3 = -1.11111104054623557880e-01
_AT4 = 9.09088713343650656196e-02
_AT5 = -7.69187620504482999495e-02
_AT6 = 6.66107313738753120669e-02
_AT7 = -5.83357013379057348645e-02
_AT8 = 4.97687799461593236017e-02
_AT9 = -3.65315727442169155270e-02
_AT10 = 1.62858201153657823623e-02
_PIO2_HI = 1.57079632679489655800e00  # pi/2, fdlibm e_atan2.c
_PIO2_LO = 6.12323399573676603587e-17
_PI_HI = 3.14159265358979311600e00  # pi
_PI_LO = 1.2246467991473531772e-16


def trig_ok(x: float) -> bool:
    """Whether ``sin(x)`` and ``cos(x)`` are within their bound: |x| < TRIG_LIMIT (not NaN)."""
    return abs(x) < TRIG_LIMIT


def sin(x: float) -> float:
    """sin(x) for |x| < TRIG_LIMIT (see the module)."""
    n, y0, y1 = _reduce(x)
    s, c = _ksin(y0, y1), _kcos(y0, y1)
    q = n - 4.0 * np.floor(n * 0.25)  # n mod 4, exactly
    v = c if q == 1.0 or q == 3.0 else s
    return -v if q >= 2.0 else v


def cos(x: float) -> float:
    """cos(x) for |x| < TRIG_LIMIT (see the module)."""
    n, y0, y1 = _reduce(x)
    s, c = _ksin(y0, y1), _kcos(y0, y1)
    q = n - 4.0 * np.floor(n * 0.25)
    v = s if q == 1.0 or q == 3.0 else c
    return -v if q == 1.0 or q == 2.0 else v


def _reduce(x: float) -> tuple[float, float, float]:
    """x → n, y0, y1: x = n pi/2 + y0 + y1 with |y0 + y1| <= pi/4 (fdlibm's medium case of
    ``__ieee754_rem_pio2`` with all three iterations; x, 0 where n is 0)."""
    n = np.rint(x * _INVPIO2)
    r = x - n * _PIO2_1  # exact: n < 2^19 and _PIO2_1 has 33 bits
    t = r
    w = n * _PIO2_2
    r = t - w
    w = n * _PIO2_2T - ((t - r) - w)
    t = r
    w = n * _PIO2_3
    r = t - w
    w = n * _PIO2_3T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    small = n == 0.0  # |x| <= pi/4: x itself (whose sign a zero keeps: -0 - -0 is +0)
    return n, x if small else y0, 0.0 if small else y1


def _ksin(x: float, y: float) -> float:
    """fdlibm's ``__kernel_sin(x, y, 1)``: sin(x + y) for |x + y| <= pi/4."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


def _kcos(x: float, y: float) -> float:
    """fdlibm's ``__kernel_cos(x, y)``: cos(x + y) for |x + y| <= pi/4."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


def atan2_ok(y: float, x: float) -> bool:
    """Whether ``atan2(y, x)`` is within its bound: both finite, not both zero (False for NaN)."""
    ax, ay = abs(x), abs(y)
    return (ax < math.inf) & (ay < math.inf) & ((ax > 0.0) | (ay > 0.0))


def atan2(y: float, x: float) -> float:
    """atan2(y, x) for finite y and x, not both zero (see the module)."""
    ax, ay = abs(x), abs(y)
    swap = ay > ax
    a = (ax if swap else ay) / (ay if swap else ax)  # in [0, 1]
    # fdlibm's atan on [0, 1]: three intervals, each a reduced argument and an offset
    big, mid = a >= 0.6875, a >= 0.4375
    u = (a - 1.0) / (a + 1.0) if big else ((2.0 * a - 1.0) / (2.0 + a) if mid else a)
    hi = _ATANHI_1 if big else (_ATANHI_0 if mid else 0.0)
    lo = _ATANLO_1 if big else (_ATANLO_0 if mid else 0.0)
    z = u * u
    w = z * z
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    t = hi - ((u * (s1 + s2) - lo) - u)
    t = _PIO2_HI - (t - _PIO2_LO) if swap else t
    t = _PI_HI - (t - _PI_LO) if x < 0 else t
    return math.copysign(t, y)


_FUNCTIONS = ("sin", "cos", "atan2", "trig_ok", "atan2_ok", "_reduce", "_ksin", "_kcos")


@cache
def compiled() -> ModuleType:
    """A module of these functions compiled by numba, each inlined where it is called (numba's
    ``inline="always"``) and calling the others' compiled versions; IEEE division."""
    from rulec.runtime import jit

    module = ModuleType(f"{__name__}.compiled")
    names = module.__dict__
    names.update({k: v for k, v in globals().items() if k not in _FUNCTIONS})
    for name in _FUNCTIONS:
        fn = globals()[name]
        copy = FunctionType(fn.__code__, names, name, fn.__defaults__, fn.__closure__)
        names[name] = jit.inlined(copy)
    return module


@cache
def key() -> str:
    """A hash of this module's source: generated monitors carry it (``core._VMATH``), and a
    kernel compiled against another vmath is not taken from numba's cache
    (:func:`rulec.runtime.integrate.lanes`)."""
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]
