"""Tests of rulec.runtime.consensus: logical consensus (eq. 8), round bounds.

Random cases are drawn by hypothesis: graphs (connected ones as a random spanning tree plus extra
edges), visibility V, the true sub-events s and lower approximations x0 (x0 = s where V = 1,
x0 ≤ s elsewhere). Oracles are independent of the module: breadth-first search in plain Python and
networkx for diameters.
"""

from __future__ import annotations

import dataclasses
import re
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.typing import NDArray

from rulec.runtime.consensus import (
    ConsensusResult,
    consensus_on_links,
    diameter,
    logical_consensus,
    optimal_rounds,
)

BoolArray = NDArray[np.bool_]

PROPERTY = settings(deadline=None, max_examples=150)
"""Settings of every property test here (numpy's first calls can be slow: no deadline)."""


# --- helpers and oracles ----------------------------------------------------------------------


def graph_from_edges(n: int, edges: list[tuple[int, int]]) -> BoolArray:
    """Number of nodes and undirected edges → symmetric bool adjacency without self loops."""
    a = np.zeros((n, n), dtype=np.bool_)
    for i, j in edges:
        a[i, j] = a[j, i] = True
    return a


def path(n: int) -> BoolArray:
    """Path graph 0 – 1 – … – n-1."""
    return graph_from_edges(n, [(i, i + 1) for i in range(n - 1)])


def star(n: int) -> BoolArray:
    """Star graph with centre 0 and leaves 1 … n-1."""
    return graph_from_edges(n, [(0, i) for i in range(1, n)])


def column(*bits: int) -> BoolArray:
    """Bits → a (len, 1) bool column: one sub-event, one row per observer."""
    return np.array(bits, dtype=np.bool_)[:, np.newaxis]


def bfs(a: BoolArray, sources: list[int]) -> list[int | None]:
    """Adjacency, source nodes → hops from each node to the nearest source (None: unreachable)."""
    dist: list[int | None] = [None] * a.shape[0]
    queue = deque(sources)
    for src in sources:
        dist[src] = 0
    while queue:
        i = queue.popleft()
        for k in np.flatnonzero(a[i]):
            if dist[k] is None:
                dist[k] = (dist[i] or 0) + 1  # dist[i] is set: i was queued
                queue.append(int(k))
    return dist


def spread_rounds(a: BoolArray, seeds: BoolArray) -> list[int]:
    """Adjacency (n, n), seeds (n, κ) → per column, the largest finite hop distance to the
    column's seeds (-1 for a column without seeds): the rounds a flood from the seeds needs."""
    out = []
    for j in range(seeds.shape[1]):
        sources = [int(i) for i in np.flatnonzero(seeds[:, j])]
        finite = [d for d in bfs(a, sources) if d is not None] if sources else []
        out.append(max(finite, default=-1))
    return out


def nx_diameter(a: BoolArray) -> int:
    """Adjacency → largest diameter over the connected components, by networkx."""
    g = nx.from_numpy_array(a.astype(int))
    return max((nx.diameter(g.subgraph(c)) for c in nx.connected_components(g)), default=0)


# --- strategies -------------------------------------------------------------------------------


@st.composite
def connected_graphs(draw: st.DrawFn, n: int | None = None) -> BoolArray:
    """A connected graph: random spanning tree on permuted labels plus random extra edges."""
    size = draw(st.integers(1, 8)) if n is None else n
    label = draw(st.permutations(range(size)))
    tree = [(label[k], label[draw(st.integers(0, k - 1))]) for k in range(1, size)]
    pairs = [(i, j) for i in range(size) for j in range(i + 1, size)]
    extra = draw(st.lists(st.sampled_from(pairs), max_size=size)) if pairs else []
    return graph_from_edges(size, tree + extra)


@st.composite
def any_graphs(draw: st.DrawFn, n: int | None = None) -> BoolArray:
    """Any graph, connected or not (isolated nodes included)."""
    size = draw(st.integers(0, 8)) if n is None else n
    pairs = [(i, j) for i in range(size) for j in range(i + 1, size)]
    return graph_from_edges(size, draw(st.lists(st.sampled_from(pairs))) if pairs else [])


@dataclass(frozen=True)
class Case:
    """One consensus problem: adjacency, visibility, true sub-events, lower approximations."""

    a: BoolArray
    v: BoolArray
    s: BoolArray
    x0: BoolArray


@st.composite
def cases(
    draw: st.DrawFn, graphs: st.SearchStrategy[BoolArray], *, non_null: bool, k: int | None = None
) -> Case:
    """A Case on a drawn graph; non_null forces every column of V to have a seer."""
    a = draw(graphs)
    n = a.shape[0]
    kappa = draw(st.integers(0, 4)) if k is None else k
    v = draw(arrays(np.bool_, (n, kappa)))
    if non_null and n > 0:
        for j in range(kappa):
            v[draw(st.integers(0, n - 1)), j] = True
    s = draw(arrays(np.bool_, (kappa,)))
    below = draw(arrays(np.bool_, (n, kappa)))
    return Case(a, v, s, np.where(v, s, s & below))


def consensus(case: Case, max_rounds: int | None = None) -> ConsensusResult:
    """Vectorised consensus of a Case."""
    return logical_consensus(case.x0, case.v, case.a, max_rounds=max_rounds)


def assert_same(got: ConsensusResult, want: ConsensusResult) -> None:
    """Two results have equal fields (shapes, values)."""
    for field in ("x", "known", "rounds", "rounds_coverage"):
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)
        assert getattr(got, field).shape == getattr(want, field).shape, field


# --- hand-written cases -----------------------------------------------------------------------


def test_path_of_four_with_the_only_seer_at_one_end_takes_three_rounds() -> None:
    a, v = path(4), column(1, 0, 0, 0)
    result = logical_consensus(v, v, a)
    assert result.x.tolist() == [[True]] * 4
    assert result.known.tolist() == [[True]] * 4
    assert (int(result.rounds), int(result.rounds_coverage)) == (3, 3)
    bound, per_subevent = optimal_rounds(v, a)
    assert (bound, per_subevent.tolist(), diameter(a)) == (3, [3], 3)


@pytest.mark.parametrize(
    ("t", "x"), [(0, [1, 0, 0, 0]), (1, [1, 1, 0, 0]), (2, [1, 1, 1, 0]), (3, [1, 1, 1, 1])]
)
def test_path_of_four_round_by_round(t: int, x: list[int]) -> None:
    v = column(1, 0, 0, 0)
    result = logical_consensus(v, v, path(4), max_rounds=t)
    assert result.x[:, 0].astype(int).tolist() == x
    assert result.known[:, 0].astype(int).tolist() == x


def test_true_zero_changes_nothing_but_the_coverage_still_takes_three_rounds() -> None:
    v = column(1, 0, 0, 0)
    result = logical_consensus(np.zeros_like(v), v, path(4))
    assert not result.x.any()
    assert result.known.all()
    assert (int(result.rounds), int(result.rounds_coverage)) == (0, 3)
    halfway = logical_consensus(np.zeros_like(v), v, path(4), max_rounds=1)
    assert halfway.known[:, 0].tolist() == [True, True, False, False]


@pytest.mark.parametrize(
    ("a", "v", "rounds"),
    [
        (path(4), column(0, 1, 0, 0), 2),
        (star(5), column(1, 0, 0, 0, 0), 1),
        (star(5), column(0, 0, 0, 1, 0), 2),
        (path(1), column(1), 0),
        (path(3), column(1, 1, 1), 0),
        (graph_from_edges(6, [(i, (i + 1) % 6) for i in range(6)]), column(1, 0, 0, 0, 0, 0), 3),
    ],
    ids=["path-middle", "star-centre", "star-leaf", "alone", "all-see", "cycle-6"],
)
def test_rounds_of_small_graphs(a: BoolArray, v: BoolArray, rounds: int) -> None:
    result = logical_consensus(v, v, a)
    assert result.x.all()
    assert (int(result.rounds), int(result.rounds_coverage)) == (rounds, rounds)
    assert optimal_rounds(v, a)[0] == rounds


def test_own_value_is_kept_where_the_paper_update_would_oscillate() -> None:
    # Eq. (8) literally: two unseeing neighbours with x0 = (1, 0) swap their values forever.
    result = logical_consensus(column(1, 0), column(0, 0), path(2))
    assert result.x[:, 0].tolist() == [True, True]
    assert result.known[:, 0].tolist() == [True, True]
    assert (int(result.rounds), int(result.rounds_coverage)) == (1, 0)


def test_a_seer_keeps_its_own_value_whatever_its_neighbours_send() -> None:
    # The V·x term of eq. (8): where an observer sees, its own value is final. With lower
    # approximations as inputs no neighbour ever holds a 1 that a seer lacks, so only inputs
    # that break that contract (a 1 beside a seer's exact 0) can show the gate is there.
    result = logical_consensus(column(1, 0, 1), column(0, 1, 0), path(3))
    assert result.x[:, 0].tolist() == [True, False, True]
    assert result.known[:, 0].tolist() == [True, True, True]


def test_null_column_without_a_one_stays_unknown() -> None:
    v = np.array([[1, 0], [0, 0], [0, 0]], dtype=np.bool_)
    x0 = np.array([[1, 0], [0, 0], [0, 0]], dtype=np.bool_)
    result = logical_consensus(x0, v, path(3))
    assert result.x.tolist() == [[True, False]] * 3
    assert result.known.tolist() == [[True, False]] * 3
    bound, per_subevent = optimal_rounds(v, path(3))
    assert (bound, per_subevent.tolist()) == (2, [2, -1])


def test_no_non_null_column_gives_bound_zero() -> None:
    bound, per_subevent = optimal_rounds(np.zeros((3, 2), dtype=np.bool_), path(3))
    assert (bound, per_subevent.tolist()) == (0, [-1, -1])


@pytest.mark.parametrize(
    ("a", "expected"),
    [
        (path(4), 3),
        (star(6), 2),
        (graph_from_edges(6, [(i, (i + 1) % 6) for i in range(6)]), 3),
        (np.ones((5, 5), dtype=np.bool_) & ~np.eye(5, dtype=np.bool_), 1),
        (np.zeros((3, 3), dtype=np.bool_), 0),
        (np.zeros((0, 0), dtype=np.bool_), 0),
        (graph_from_edges(8, [(0, 1), (1, 2), (3, 4), (4, 5), (5, 6), (6, 7)]), 4),
    ],
    ids=["path-4", "star-6", "cycle-6", "complete-5", "no-edges", "empty", "two-components"],
)
def test_diameter_of_small_graphs(a: BoolArray, expected: int) -> None:
    assert diameter(a) == expected


def test_result_is_frozen_and_read_only_without_touching_the_inputs() -> None:
    v = column(1, 0, 0, 0)
    result = logical_consensus(v, v, path(4))
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.x = v  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        result.x[0, 0] = False
    own = np.zeros((1, 1), dtype=np.bool_)
    ConsensusResult(own, own, np.zeros((), np.int64), np.zeros((), np.int64))
    own[0, 0] = True  # the caller's array stays writeable


# --- errors -----------------------------------------------------------------------------------


ONE = column(1, 0, 0)
ERRORS: list[tuple[str, Callable[[], Any], str]] = [
    (
        "not-symmetric",
        lambda: logical_consensus(ONE, ONE, np.triu(path(3))),
        "adjacency is not symmetric; communication links are undirected: use A | A.T",
    ),
    (
        "self-loops",
        lambda: logical_consensus(ONE, ONE, path(3) | np.eye(3, dtype=np.bool_)),
        "adjacency has self loops; the update keeps each observer's own value already: "
        "clear the diagonal",
    ),
    (
        "adjacency-size",
        lambda: logical_consensus(ONE, ONE, path(4)),
        "adjacency has shape (4, 4); expected (3, 3) for 3 observers",
    ),
    (
        "batch-adjacency-size",
        lambda: logical_consensus(ONE[np.newaxis], ONE[np.newaxis], np.stack([path(3)] * 2)),
        "adjacency has shape (2, 3, 3); expected (3, 3) or (1, 3, 3) for 3 observers",
    ),
    (
        "state-shapes",
        lambda: logical_consensus(ONE, column(1, 0), path(3)),
        "x0 has shape (3, 1) and v (2, 1); expected equal shapes (n, κ) or (B, n, κ) — "
        "one row per observer, one column per sub-event",
    ),
    (
        "negative-max-rounds",
        lambda: logical_consensus(ONE, ONE, path(3), max_rounds=-1),
        "max_rounds is -1; expected None (no limit) or >= 0",
    ),
    (
        "diameter-not-square",
        lambda: diameter(np.zeros((2, 3), dtype=np.bool_)),
        "adjacency has shape (2, 3); expected a square matrix (n, n)",
    ),
    (
        "optimal-rounds-batch",
        lambda: optimal_rounds(ONE[np.newaxis], path(3)),
        "v has shape (1, 3, 1); expected (n, κ)",
    ),
]


@pytest.mark.parametrize(("call", "message"), [e[1:] for e in ERRORS], ids=[e[0] for e in ERRORS])
def test_bad_input_is_refused_with_a_message(call: Callable[[], Any], message: str) -> None:
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        call()


# --- properties -------------------------------------------------------------------------------


@PROPERTY
@given(cases(connected_graphs(), non_null=True))
def test_theorem_1_consensus_on_the_true_sub_events_within_optimal_rounds(case: Case) -> None:
    n = case.a.shape[0]
    result = consensus(case)
    truth = np.broadcast_to(case.s, (n, case.s.size))
    np.testing.assert_array_equal(result.x, truth)
    assert result.known.all()
    bound, per_subevent = optimal_rounds(case.v, case.a)
    assert per_subevent.tolist() == spread_rounds(case.a, case.v)
    assert int(result.rounds_coverage) == bound  # the coverage needs exactly the bound
    assert int(result.rounds) <= bound <= diameter(case.a) == nx_diameter(case.a)
    np.testing.assert_array_equal(consensus(case, max_rounds=bound).x, truth)
    # With all-zero estimates, known is the coverage bit alone: complete after bound rounds only.
    zeros = np.zeros_like(case.x0)
    assert logical_consensus(zeros, case.v, case.a, max_rounds=bound).known.all()
    if bound > 0:
        assert not logical_consensus(zeros, case.v, case.a, max_rounds=bound - 1).known.all()


@PROPERTY
@given(cases(any_graphs(), non_null=False))
def test_rounds_are_the_spread_of_the_initial_ones(case: Case) -> None:
    # Column j's ones spread one hop per round from the observers whose x0 holds one, whatever
    # V is (V = 1 and s_j = 1 imply x0 = 1); a column of zeros never changes.
    result = consensus(case)
    assert int(result.rounds) == max([0, *spread_rounds(case.a, case.x0)])
    assert int(result.rounds_coverage) == optimal_rounds(case.v, case.a)[0]


@PROPERTY
@given(cases(any_graphs(), non_null=False))
def test_never_a_false_one_monotone_and_known_is_exact_at_every_round(case: Case) -> None:
    truth = np.broadcast_to(case.s, case.x0.shape)
    previous = case.x0
    for t in range(case.a.shape[0] + 1):
        result = consensus(case, max_rounds=t)
        assert not (result.x & ~truth).any(), "a false 1"
        assert not (previous & ~result.x).any(), "a 1 was forgotten"
        np.testing.assert_array_equal(result.x[result.known], truth[result.known])
        previous = result.x
    assert_same(consensus(case, max_rounds=case.a.shape[0]), consensus(case))


@PROPERTY
@given(cases(connected_graphs(), non_null=False))
def test_null_columns_are_one_only_from_an_initial_one_and_else_unknown(case: Case) -> None:
    result = consensus(case)
    null = ~case.v.any(axis=0)
    for j in np.flatnonzero(null):
        assert result.x[:, j].tolist() == [bool(case.x0[:, j].any())] * case.a.shape[0]
        np.testing.assert_array_equal(result.known[:, j], result.x[:, j])
    for j in np.flatnonzero(~null):
        assert result.x[:, j].tolist() == [bool(case.s[j])] * case.a.shape[0]
        assert result.known[:, j].all()
    assert optimal_rounds(case.v, case.a)[1][null].tolist() == [-1] * int(null.sum())


@PROPERTY
@given(st.data(), st.integers(1, 6), st.integers(0, 3), st.integers(1, 4), st.booleans())
def test_batch_equals_one_target_at_a_time(
    data: st.DataObject, n: int, k: int, batch: int, shared: bool
) -> None:
    a = data.draw(any_graphs(n))
    graphs = st.just(a) if shared else any_graphs(n)
    drawn = [data.draw(cases(graphs, non_null=False, k=k)) for _ in range(batch)]
    adjacency = a if shared else np.stack([c.a for c in drawn])
    result = logical_consensus(
        np.stack([c.x0 for c in drawn]), np.stack([c.v for c in drawn]), adjacency
    )
    assert result.x.shape == (batch, n, k) and result.rounds.shape == (batch,)
    for b, case in enumerate(drawn):
        single = consensus(case)
        one = ConsensusResult(
            result.x[b], result.known[b], result.rounds[b], result.rounds_coverage[b]
        )
        assert_same(one, single)


@PROPERTY
@given(any_graphs())
def test_diameter_agrees_with_networkx(a: BoolArray) -> None:
    assert diameter(a) == nx_diameter(a)


@PROPERTY
@given(cases(any_graphs(), non_null=False))
def test_optimal_rounds_agrees_with_breadth_first_search(case: Case) -> None:
    bound, per_subevent = optimal_rounds(case.v, case.a)
    want = spread_rounds(case.a, case.v)
    assert per_subevent.tolist() == want
    assert bound == max([0, *want])


# --- the consensus on a list of links ------------------------------------------------------------


@PROPERTY
@given(st.data(), st.integers(0, 12), st.integers(0, 5), st.booleans())
def test_consensus_on_links_equals_logical_consensus_group_by_group(
    data: st.DataObject, kappa: int, groups: int, sound: bool
) -> None:
    """Groups of rows, each with its own graph and κ up to 12 (two words of bits): the links
    among each group's rows (both directions of every edge) give logical_consensus's x, known and,
    per group, its rounds as the largest of its rows'; with sound inputs or any bits (where a
    seer may hold a 0 that a neighbour holds as 1). Mutants killed: the ¬V gate dropped (a seer
    overwritten), the coverage w not spread, every row's rounds set in each round."""
    drawn = [data.draw(cases(any_graphs(), non_null=False, k=kappa)) for _ in range(groups)]
    if not sound:
        drawn = [dataclasses.replace(c, x0=data.draw(arrays(np.bool_, c.x0.shape))) for c in drawn]
    offsets = np.cumsum([0] + [c.a.shape[0] for c in drawn])
    receiver, sender = [], []
    for c, off in zip(drawn, offsets, strict=False):
        i, j = np.nonzero(c.a)
        receiver.append(i + off)
        sender.append(j + off)
    rcv = np.concatenate([np.zeros(0, np.int64), *receiver]).astype(np.int64)
    snd = np.concatenate([np.zeros(0, np.int64), *sender]).astype(np.int64)
    order = np.argsort(rcv, kind="stable")
    x0 = np.concatenate([np.zeros((0, kappa), bool), *(c.x0 for c in drawn)])
    v = np.concatenate([np.zeros((0, kappa), bool), *(c.v for c in drawn)])
    x, known, rounds = consensus_on_links(x0, v, rcv[order], snd[order])
    assert x.shape == known.shape == (int(offsets[-1]), kappa)
    for c, lo, hi in zip(drawn, offsets[:-1], offsets[1:], strict=True):
        want = consensus(c)
        np.testing.assert_array_equal(x[lo:hi], want.x)
        np.testing.assert_array_equal(known[lo:hi], want.known)
        assert int(rounds[lo:hi].max(initial=0)) == int(want.rounds)


def test_consensus_on_links_refuses_unsorted_links() -> None:
    x = np.zeros((3, 2), dtype=bool)
    with pytest.raises(ValueError, match="sorted by receiver"):
        consensus_on_links(x, x, np.array([1, 0]), np.array([0, 1]))
