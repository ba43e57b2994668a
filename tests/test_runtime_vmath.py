"""rulec.runtime.vmath against the C library (Python's math), and compiled against itself.

On its domain each function is within 2 units in the last place of the C library's value: on
random arguments at every scale, near multiples of pi/2 (where the reduction cancels) and at the
edges of the domain; the signs of zeros are the C library's. The compiled functions (numba, what
the lanes kernel inlines) give the plain Python ones' bits. Mutants killed: the quadrant of cos
rotated, atan2's offsets of the [7/16, 11/16) interval swapped with the next, the pi/2 complement
taken where |y| < |x|, the sign of a zero lost (sin(-0), atan2(-0, 1)), the domain bound raised
past 2^19 pi/2. (The third piece of pi/2 in the reduction changes no result found here: within
the domain, two pieces already leave an error far below an ulp of the reduced argument.)
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from rulec.runtime import vmath

ULP = 2.0


def ulps(got: Any, want: Any) -> Any:
    """|got - want| in units in the last place of want (of the smallest normal near zero)."""
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    unit = np.spacing(np.maximum(np.abs(want), np.finfo(np.float64).tiny))
    return np.abs(got - want) / unit


def trig_arguments(rng: np.random.Generator) -> Any:
    """Random arguments of sin and cos at every scale up to the domain's bound, and arguments
    within a few ulp of multiples of pi/2."""
    scales = [1e-300, 1e-8, 1.0, np.pi, 10.0, 1e3, 1e5, vmath.TRIG_LIMIT]
    random = np.concatenate([rng.uniform(-s, s, 4000) for s in scales])
    k = rng.integers(-(2**19) + 1, 2**19, 4000).astype(np.float64)
    near = k * (np.pi / 2)
    near = near + np.spacing(near) * rng.integers(-4, 5, near.size)
    near = near[np.abs(near) < vmath.TRIG_LIMIT]
    return np.concatenate([random, near, [0.0, -0.0, 5e-324, -5e-324, np.pi / 4, -np.pi / 4]])


def atan2_arguments(rng: np.random.Generator) -> tuple[Any, Any]:
    """Random (y, x) with ratios from 1e-30 to 1e30, both signs, and the ratios at the edges
    of fdlibm's intervals (7/16, 11/16, 1)."""
    n = 30000
    x = rng.uniform(-1, 1, n) * 10.0 ** rng.uniform(-5, 5, n)
    y = x * rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-30, 30, n)
    edges = np.array([7 / 16, 11 / 16, 1.0, 16 / 11, 16 / 7])
    ex = rng.uniform(0.1, 10, 500)
    ey = np.outer(ex, edges).ravel() * rng.choice([-1.0, 1.0], ex.size * edges.size)
    ex = np.repeat(ex, edges.size) * rng.choice([-1.0, 1.0], ex.size * edges.size)
    return np.concatenate([y, ey]), np.concatenate([x, ex])


def test_sin_and_cos_are_within_2_ulp_of_the_c_library() -> None:
    args = trig_arguments(np.random.default_rng(1))
    assert np.all(np.abs(args) < vmath.TRIG_LIMIT)
    sin = np.array([vmath.sin(float(a)) for a in args])
    cos = np.array([vmath.cos(float(a)) for a in args])
    assert ulps(sin, [math.sin(a) for a in args]).max() <= ULP
    assert ulps(cos, [math.cos(a) for a in args]).max() <= ULP


def test_atan2_is_within_2_ulp_of_the_c_library() -> None:
    ys, xs = atan2_arguments(np.random.default_rng(2))
    got = np.array([vmath.atan2(float(y), float(x)) for y, x in zip(ys, xs, strict=True)])
    want = [math.atan2(y, x) for y, x in zip(ys, xs, strict=True)]
    assert ulps(got, want).max() <= ULP


def _bits(a: float) -> int:
    return int(np.float64(a).view(np.int64))


@pytest.mark.parametrize(
    ("fn", "args"),
    [
        ("sin", (0.0,)),
        ("sin", (-0.0,)),
        ("sin", (-5e-324,)),
        ("cos", (-0.0,)),
        ("atan2", (0.0, 1.0)),
        ("atan2", (-0.0, 1.0)),
        ("atan2", (0.0, -1.0)),
        ("atan2", (-0.0, -1.0)),
        ("atan2", (1.0, 0.0)),
        ("atan2", (-1.0, -0.0)),
        ("atan2", (1e-310, 3.0)),
        ("atan2", (-2.0, -2.0)),
        ("atan2", (3.0, -3.0)),
    ],
)
def test_zeros_and_exact_cases_are_the_c_librarys(fn: str, args: tuple[float, ...]) -> None:
    assert _bits(getattr(vmath, fn)(*args)) == _bits(getattr(math, fn)(*args))


def test_the_domains() -> None:
    inside = [0.0, -0.0, 1.0, -vmath.TRIG_LIMIT + 1.0, np.nextafter(vmath.TRIG_LIMIT, 0)]
    outside = [vmath.TRIG_LIMIT, -vmath.TRIG_LIMIT, 1e300, math.inf, -math.inf, math.nan]
    assert all(vmath.trig_ok(x) for x in inside)
    assert not any(vmath.trig_ok(x) for x in outside)
    assert 2**19 * math.pi / 2 > vmath.TRIG_LIMIT
    assert all(vmath.atan2_ok(y, x) for y, x in [(0.0, 1.0), (-1.0, 0.0), (5e-324, 0.0)])
    bad = [(0.0, 0.0), (-0.0, -0.0), (math.inf, 1.0), (1.0, -math.inf), (math.nan, 1.0)]
    assert not any(vmath.atan2_ok(y, x) for y, x in bad)


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba is not installed")
def test_the_compiled_functions_give_the_plain_ones_bits() -> None:
    import numba

    compiled = vmath.compiled()

    def loop(fn: Callable[..., float], arity: int) -> Callable[..., None]:
        if arity == 1:

            def one(a: Any, b: Any, out: Any) -> None:
                for j in range(a.size):
                    out[j] = fn(a[j])

            return numba.njit(one)  # type: ignore[no-any-return]

        def two(a: Any, b: Any, out: Any) -> None:
            for j in range(a.size):
                out[j] = fn(a[j], b[j])

        return numba.njit(two)  # type: ignore[no-any-return]

    rng = np.random.default_rng(3)
    args = trig_arguments(rng)
    ys, xs = atan2_arguments(rng)
    for name, arity, a, b in [("sin", 1, args, args), ("cos", 1, args, args), ("atan2", 2, ys, xs)]:
        out = np.empty(a.size)
        loop(getattr(compiled, name), arity)(a, b, out)
        plain = getattr(vmath, name)
        want = np.array([plain(*v) for v in (zip(a, b, strict=True) if arity == 2 else zip(a))])
        assert np.array_equal(out.view(np.int64), want.view(np.int64)), name
