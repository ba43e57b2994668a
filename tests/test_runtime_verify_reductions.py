"""rulec.runtime.verify.any_last (the reduction of the verdicts over the candidate modes, column
by column) is numpy's ``any`` over the last axis, for every shape, the empty ones included. The
oracle is ``np.any(x, axis=-1)``. Mutants killed: the last column left out
(``range(x.shape[-1] - 1)``), and the result started true (``np.ones``).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.runtime import verify as ver


@settings(max_examples=200, deadline=None)
@given(
    shape=st.lists(st.integers(0, 5), min_size=1, max_size=3),
    density=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_any_last_is_numpys_any_over_the_last_axis(
    shape: list[int], density: float, seed: int
) -> None:
    x = np.random.default_rng(seed).random(shape) < density
    got = ver.any_last(x)
    want = np.any(x, axis=-1)
    assert got.dtype == want.dtype and got.shape == want.shape
    assert np.array_equal(got, want)


def test_any_last_of_a_strided_view() -> None:
    """A column slice of a larger array (not contiguous) gives numpy's answer too."""
    x = np.random.default_rng(1).random((40, 7)) < 0.2
    view = x[::3, 1:6:2]
    assert np.array_equal(ver.any_last(view), view.any(axis=-1))
