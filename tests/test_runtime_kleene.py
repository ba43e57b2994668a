"""rulec.runtime.kleene, numeric, verify and integrate: small exact checks."""

from __future__ import annotations

import itertools
import math

import numpy as np

from rulec.runtime import kleene as k
from rulec.runtime import numeric, verify
from rulec.runtime.integrate import rk4

K3S = [k.TRUE, k.FALSE, (True, True)]


def completions(x: k.K3) -> set[bool]:
    return {v for v, ok in ((True, x[0]), (False, x[1])) if ok}


def test_connectives_are_exact_on_one_occurrence_each() -> None:
    for a, b in itertools.product(K3S, repeat=2):
        for op, f in ((k.and_, lambda p, q: p and q), (k.or_, lambda p, q: p or q)):
            want = {f(p, q) for p in completions(a) for q in completions(b)}
            assert completions(op(a, b)) == want
        assert completions(k.not_(a)) == {not p for p in completions(a)}


def test_cases_enumerate_possible_assignments_only() -> None:
    unit = k.known(np.array([True, False]), np.array([True, False]))
    got = [(np.asarray(ok).tolist(), c) for ok, c in k.cases([unit])]
    assert got == [([True, True], (k.TRUE,)), ([False, True], (k.FALSE,))]


def test_min_max_wrap_follow_python() -> None:
    for a, b in [(1.0, math.nan), (math.nan, 1.0), (2.0, 2.0), (-0.0, 0.0)]:
        assert str(float(numeric.fmin(a, b))) == str(min(a, b))
        assert str(float(numeric.fmax(a, b))) == str(max(a, b))
    assert float(numeric.wrap(3 * math.pi)) == math.pi
    assert math.isnan(float(numeric.wrap(math.inf)))


def test_hausdorff_and_verdict() -> None:
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]])
    assert float(verify.hausdorff(a, b)) == 3.0
    within = np.array([[True, False], [False, True], [False, False]])
    forced = np.array([[True, False], [True, False], [False, False]])
    assert verify.verdict(within, forced).tolist() == [
        verify.COOPERATIVE,
        verify.UNCERTAIN,
        verify.MISBEHAVING,
    ]


def test_rk4_is_exact_on_a_cubic() -> None:
    out = rk4(
        lambda q: np.stack([3 * q[..., 1] ** 2, np.ones_like(q[..., 1])], -1),
        np.zeros((1, 2)),
        np.array([0.1]),
        10,
    )
    np.testing.assert_allclose(out[0, -1], [1.0, 1.0])
