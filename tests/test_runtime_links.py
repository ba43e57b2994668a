"""Tests of rulec.runtime.links: the pairs of range links against every distance at once.

Oracle: the dense (N, N) matrix of ``hypot(p_a − p_b) < range``, computed without the grid.
Positions are drawn so that many distances fall within a few ulps of the range, where the
squared-distance shortcut of :meth:`RangeLinks.pairs` must hand over to hypot.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rulec.runtime.links import RangeLinks

Float = NDArray[np.float64]


def dense_pairs(p: Float, r: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    near = d < r
    np.fill_diagonal(near, False)
    a, b = np.nonzero(near)
    return a.astype(np.int64), b.astype(np.int64)


@st.composite
def swarms(draw: st.DrawFn) -> tuple[Float, float]:
    n = draw(st.sampled_from([0, 1, 2, 7, 64, 65, 150]))
    seed = draw(st.integers(0, 2**32 - 1))
    r = draw(st.sampled_from([1e-3, 0.7, 1.0, 3.0, 1e5]))
    rng = np.random.default_rng(seed)
    p = rng.random((n, 2)) * r * draw(st.sampled_from([0.5, 4.0, 20.0]))
    if n > 1:
        # some agents at the range from another one, give or take a few ulps
        k = n // 3
        who, of = rng.integers(0, n, k), rng.integers(0, n, k)
        angle = rng.uniform(0, 2 * np.pi, k)
        at = r * (1 + rng.integers(-6, 7, k) * np.finfo(float).eps)
        p[who] = p[of] + at[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        p[rng.integers(0, n, 2)] = p[0]  # two agents where a third one is
    return p, r


@settings(deadline=None, max_examples=150)
@given(swarms())
def test_range_pairs_are_every_pair_within_range_sorted(swarm: tuple[Float, float]) -> None:
    p, r = swarm
    a, b = RangeLinks(p, r).pairs()
    want = dense_pairs(p, r)
    assert a.dtype == b.dtype == np.int64
    assert np.array_equal(a, want[0]) and np.array_equal(b, want[1])


@settings(deadline=None, max_examples=60)
@given(swarms())
def test_range_pairs_are_the_links_among_the_whole_team(swarm: tuple[Float, float]) -> None:
    p, r = swarm
    links = RangeLinks(p, r)
    a, b = links.pairs()
    n = p.shape[0]
    among = links.among(np.arange(n)[None, :])[0] if n else np.zeros((0, 0), dtype=bool)
    matrix = np.zeros((n, n), dtype=bool)
    matrix[a, b] = True
    assert np.array_equal(matrix, among)
