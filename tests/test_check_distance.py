"""The detectability search's distance of paths (rulec.checker.detect._distance) against the
definitions, rulec.runtime.verify.aligned and hausdorff: bit for bit on random paths of every shape
the search gives, with NaN, infinite and huge coordinates (an overflowed path), for a core of each
distance (its ``DISTANCE``, the one constant of a generated core that it reads). Mutants killed:
the other distance in the place of the core's, the squared distance returned."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.checker.detect import _distance
from rulec.runtime.verify import aligned, hausdorff

SPECIAL = [np.nan, np.inf, -np.inf, 1e200, -1e200, 0.0]
DEFINITIONS = {"aligned": aligned, "hausdorff": hausdorff}


@settings(max_examples=150, deadline=None)
@given(
    k=st.integers(0, 70),
    s=st.integers(1, 25),
    seed=st.integers(0, 2**32 - 1),
    special=st.floats(0, 0.2),
    scale=st.sampled_from([1e-3, 1.0, 1e3, 1e150]),
    name=st.sampled_from(sorted(DEFINITIONS)),
)
def test_the_search_distance_is_the_cores_distance(
    k: int, s: int, seed: int, special: float, scale: float, name: str
) -> None:
    rng = np.random.default_rng(seed)
    a, b = (rng.normal(size=(k, s, 2)) * scale for _ in range(2))
    for p in (a, b):
        odd = rng.random(p.shape) < special
        p[odd] = rng.choice(SPECIAL, size=int(odd.sum()))
    with np.errstate(all="ignore"):
        expected = np.asarray(DEFINITIONS[name](a, b), dtype=float)
    got = _distance(SimpleNamespace(DISTANCE=name), a, b)
    assert got.shape == expected.shape == (k,)
    assert np.array_equal(got, expected, equal_nan=True)
