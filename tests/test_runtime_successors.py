"""The successors looked up by pattern (rulec.runtime.successors) against the generated predictor
called directly on the same rows (the oracle), for every shipped ruleset, through the dense table
and through the sorted list of patterns, over several batches (patterns seen before and new ones).

Mutants killed: a key that leaves out X_known (the loop of ``_keys_of`` over ``parts[:-1]``:
example1 has a condition), a sorted list not re-sorted after new patterns are added (``[order]``
dropped from the table: rows then read another pattern's answer), and patterns evaluated with
their S_val bits in place of S_known.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.runtime.successors import Successors
from tests.conftest import RULESETS

PACKAGES = {path.stem: rulec.load_monitor(path) for path in RULESETS}


def rows(package: Any, rng: np.random.Generator, b: int, p: float) -> list[np.ndarray]:
    """b random rows of (M, S_val, S_known, X_val, X_known), each bit True with probability p
    (the modes at least one True per row, as remembered modes are)."""
    core = package.core
    nm, nr, nx = len(core.MODES), len(core.REGIONS), len(core.CONDITIONS)
    M = rng.random((b, nm)) < p
    M[np.arange(b), rng.integers(0, nm, b)] = True
    return [M, *(rng.random((b, w)) < p for w in (nr, nr, nx, nx))]


@pytest.mark.parametrize("name", sorted(PACKAGES))
@pytest.mark.parametrize("dense_bits", [0, 64])
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), p=st.sampled_from([0.1, 0.5, 0.9]))
def test_lookup_is_the_predictor(name: str, dense_bits: int, seed: int, p: float) -> None:
    package = PACKAGES[name]
    core = package.core
    table = Successors(
        package.predictor, len(core.MODES), len(core.REGIONS), len(core.CONDITIONS), dense_bits
    )
    rng = np.random.default_rng(seed)
    for b in (0, 1, 50, 400):  # later batches repeat some patterns and bring new ones
        batch = rows(package, rng, b, p)
        want = package.predictor.successors(*batch)
        got = table(*batch)
        for g, w in zip(got, want, strict=True):
            assert g.dtype == np.bool_ and g.shape == (b, len(core.MODES))
            np.testing.assert_array_equal(g, np.asarray(w, dtype=bool))


def test_rows_of_another_shape_go_to_the_predictor() -> None:
    """Rows broadcast (one M for the batch) are not looked up: the predictor answers."""
    package = PACKAGES["planet"]
    core = package.core
    table = Successors(package.predictor, len(core.MODES), len(core.REGIONS), 0)
    rng = np.random.default_rng(1)
    M, sv, sk, xv, xk = rows(package, rng, 30, 0.5)
    got = table(M[:1], sv, sk, xv, xk)
    want = package.predictor.successors(M[:1], sv, sk, xv, xk)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
