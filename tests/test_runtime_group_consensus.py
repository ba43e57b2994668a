"""The compiled consensus of many targets (rulec.runtime.group_consensus) against the reference,
:func:`rulec.runtime.consensus.consensus_on_links` on the same links, and the Monitor's consensus
on that path against every robot's Protocol run round by round.

Inputs: groups of 1 to 12 rows, 0 to 10 sub-events (and 64, the most a word holds), and links
drawn per ordered pair (i hears j and j hears i independently: not symmetric), so that rows hear
and are heard one way only. Mutants these tests kill (each tried by hand on the kernel): a round
computed in place (a row reads values of its own round, Gauss–Seidel: fewer rounds); the heard
bits not masked by ¬V (a seer takes its neighbours' 1s); ``hears`` and ``heard`` swapped in the
group's links; a row's rounds counted where only its coverage moved; the packing dropping the
last sub-event.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.runtime import consensus as cons
from rulec.runtime import group_consensus, jit
from tests.test_runtime_protocol import (
    test_the_monitor_over_the_in_process_transport_agrees_as_the_protocol_run_round_by_round as protocol_property,  # noqa: E501
)

HAS_NUMBA = importlib.util.find_spec("numba") is not None


@pytest.fixture(autouse=True)
def _compiled(monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """Every batch on the compiled path where numba imports (the kernels compiled), else the
    kernels as plain Python."""
    if HAS_NUMBA and jit.choice() != "numpy":
        monkeypatch.setenv("RULEC_KERNELS", "compiled")
    jit.compiled.cache_clear()
    yield importlib.reload(group_consensus)
    jit.compiled.cache_clear()


@st.composite
def groups(draw: st.DrawFn) -> tuple[Any, ...]:
    """(x0, v (R, κ), first, size (G,), hears, heard (P,))."""
    sizes = draw(st.lists(st.integers(1, 12), min_size=1, max_size=8))
    kappa = draw(st.sampled_from([0, 1, 3, 6, 10, 64]))
    seed = draw(st.integers(0, 2**32 - 1))
    p_link, p_x, p_v = (draw(st.sampled_from([0.0, 0.2, 0.6, 1.0])) for _ in range(3))
    rng = np.random.default_rng(seed)
    size = np.array(sizes, dtype=np.int64)
    first = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
    r = int(size.sum())
    x0 = rng.random((r, kappa)) < p_x
    v = rng.random((r, kappa)) < p_v
    x0 &= v | (rng.random((r, kappa)) < 0.5)  # some 1s unseen (heard from a seer, or not)
    pairs = int(np.sum(size * (size - 1) // 2))
    return x0, v, first, size, rng.random(pairs) < p_link, rng.random(pairs) < p_link


def reference(x0: Any, v: Any, first: Any, size: Any, hears: Any, heard: Any) -> Any:
    """consensus_on_links on the links the pairs say: i hears j where ``hears``, j hears i
    where ``heard``."""
    i, j = group_consensus.upper_pairs(first, size)
    receiver = np.concatenate([i[hears], j[heard]])
    sender = np.concatenate([j[hears], i[heard]])
    order = np.lexsort((sender, receiver))
    return cons.consensus_on_links(x0, v, receiver[order], sender[order])


def test_the_pairs_are_every_pair_of_a_group_once_in_order() -> None:
    first, size = np.array([0, 3, 4], np.int64), np.array([3, 1, 2], np.int64)
    i, j = group_consensus.upper_pairs(first, size)
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == [(0, 1), (0, 2), (1, 2), (4, 5)]


@settings(max_examples=200, deadline=None)
@given(groups())
def test_the_kernel_gives_the_reference_fixed_point_and_rounds(case: tuple[Any, ...]) -> None:
    compiled = HAS_NUMBA and jit.choice() != "numpy"
    assert hasattr(group_consensus._run, "py_func") == compiled  # numba's dispatcher, or Python
    got = group_consensus.consensus_in_groups(*case)
    want = reference(*case)
    for g, w in zip(got, want, strict=True):
        assert g.dtype == w.dtype and g.shape == w.shape
        assert np.array_equal(g, w)


def test_more_sub_events_than_a_word_holds_are_refused() -> None:
    x = np.zeros((2, 65), dtype=bool)
    one = np.array([0], np.int64)
    with pytest.raises(ValueError, match="65 sub-events; the compiled consensus packs at most 64"):
        group_consensus.consensus_in_groups(x, x, one, np.array([2]), np.ones(1, bool), x[0, :1])


def test_the_monitor_on_the_compiled_path_agrees_as_the_protocol() -> None:
    """The Monitor's consensus through the kernel (every batch compiled here) against every
    robot's Protocol run round by round (tests/test_runtime_protocol.py's property)."""
    protocol_property()
