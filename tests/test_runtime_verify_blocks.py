"""verify_box over blocks of candidates (rulec.runtime.verify.BOX_BLOCK) concludes for each
candidate what it concludes for that candidate alone: every field of the BoxVerdict, bit for bit,
and the number of paths integrated. The oracle is the search of one candidate at a time.

The law is far more sensitive to the position than any shipped one, and each candidate has its
own sensitivity (its row chooses it), so that the pieces of the candidates' quadtrees multiply
differently and a block that hands the law another candidate's rows gives other paths. Mutants
killed: the rows of a block passed to ``paths`` without its offset (``_offset`` returning
``paths`` itself), and the measured paths of the first block given to every block.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.runtime import verify as ver

T = np.linspace(0.0, 2.0, 21)
FIELDS = ("within", "distance", "resolved")


def law(k: Any, bend: Any) -> Any:
    """Candidates' sensitivities k, bend (C,) → ``paths(rows, Q)`` of verify_box: the heading
    turns by k radians per metre of x and bend per square metre of y."""

    def paths(rows: Any, Q: Any) -> Any:
        heading = k[rows] * Q[:, 0] + bend[rows] * Q[:, 1] ** 2
        step = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
        return Q[:, None, :2] + 18.0 * T[None, :, None] * step[:, None, :]

    return paths


def batch(seed: int, C: int) -> tuple[Any, tuple[Any, ...]]:
    """A random batch of C candidates → its law and the other arguments of verify_box: true
    states near the measured ones, some candidates' measured paths from another heading."""
    rng = np.random.default_rng(seed)
    k, bend = rng.uniform(0.0, 1.5, C), rng.uniform(0.0, 0.1, C)
    paths = law(k, bend)
    rows = np.arange(C)
    q = rng.uniform(-20, 20, (C, 2))
    half = rng.uniform(0.2, 2.0, C)
    measured = paths(rows, q) + rng.normal(0, 0.3, (C, 21, 2))
    turned = rng.random(C) < 0.4
    measured[turned, :, 1] = 2 * measured[turned, :1, 1] - measured[turned, :, 1]
    q0 = q + rng.uniform(-1, 1, (C, 2)) * half[:, None]
    acc = rng.uniform(1.0, 6.0, C)
    margin = rng.uniform(0.0, 0.5, C) * acc
    return paths, (q0, (0, 1), half, paths(rows, q0), measured, acc, margin)


def alone(paths: Any, args: tuple[Any, ...], i: int, depth: int) -> ver.BoxVerdict:
    """Candidate i of the batch searched by itself."""
    q0, axes, half, centre, measured, acc, margin = args

    def one(rows: Any, Q: Any) -> Any:
        return paths(rows + i, Q)

    s = slice(i, i + 1)
    return ver.verify_box(
        one, q0[s], axes, half[s], centre[s], measured[s], acc[s], margin[s], depth=depth
    )


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), C=st.integers(1, 12), block=st.integers(1, 5),
       depth=st.integers(0, 4))  # fmt: skip
def test_each_candidate_of_a_block_is_verified_as_if_alone(
    seed: int, C: int, block: int, depth: int
) -> None:
    paths, args = batch(seed, C)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ver, "BOX_BLOCK", block)
        got = ver.verify_box(paths, *args, depth=depth)
    each = [alone(paths, args, i, depth) for i in range(C)]
    for name in FIELDS:
        want = np.concatenate([getattr(v, name) for v in each])
        assert getattr(got, name).dtype == want.dtype
        assert getattr(got, name).tobytes() == want.tobytes(), name
    assert got.paths == sum(v.paths for v in each)


def test_the_batches_cover_all_outcomes() -> None:
    """The random batches are not all alike: candidates accepted, rejected and left unresolved,
    and quadtrees of several depths (so that the test above compares searches that differ)."""
    paths, args = batch(3, 200)
    v = ver.verify_box(paths, *args)
    assert v.within.any() and (~v.within).any() and (~v.resolved).any()
    sizes = {alone(paths, args, i, ver.DEPTH).paths for i in range(40)}
    assert len(sizes) > 3
