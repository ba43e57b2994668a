"""The detectability search's distance of paths (rulec.checker.detect._distance) against
rulec.runtime.verify.hausdorff, the definition: bit for bit on random paths of every shape the
search gives, with NaN, infinite and huge coordinates (an overflowed path). Mutants killed: the
aligned distance in its place (``aligned_paths``), the squared distance returned."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.checker.detect import _distance
from rulec.runtime.verify import hausdorff

SPECIAL = [np.nan, np.inf, -np.inf, 1e200, -1e200, 0.0]


@settings(max_examples=150, deadline=None)
@given(
    k=st.integers(0, 70),
    s=st.integers(1, 25),
    seed=st.integers(0, 2**32 - 1),
    special=st.floats(0, 0.2),
    scale=st.sampled_from([1e-3, 1.0, 1e3, 1e150]),
)
def test_the_search_distance_is_the_hausdorff_distance(
    k: int, s: int, seed: int, special: float, scale: float
) -> None:
    rng = np.random.default_rng(seed)
    a, b = (rng.normal(size=(k, s, 2)) * scale for _ in range(2))
    for p in (a, b):
        odd = rng.random(p.shape) < special
        p[odd] = rng.choice(SPECIAL, size=int(odd.sum()))
    with np.errstate(all="ignore"):
        expected = np.asarray(hausdorff(a, b), dtype=float)
    got = _distance(a, b)
    assert got.shape == expected.shape == (k,)
    assert np.array_equal(got, expected, equal_nan=True)
