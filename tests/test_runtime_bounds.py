"""Consensus bounds of many groups at once (rulec.runtime.consensus.group_bounds).

The oracle is networkx's breadth-first shortest paths on each group alone: the diameter is the
longest shortest path between two observers of one component; a sub-event's bound is the
longest, over observers that can reach one of its seers, distance to the nearest seer; the
group's bound the largest over its seen sub-events (0 if none). Groups are random, of random sizes
padded to one width with random junk beyond their members (which must be ignored). Mutants
killed: the padding not masked (junk links count), a bucket narrower than its groups (``1 << b``
→ ``1 << b - 1``: members cut off), the eye of the diameter search left out (sources = seers).
The monitor's recorded bounds are compared with the per-group functions in
``test_the_monitors_record_the_bounds_of_each_group``.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.runtime import consensus as cons


def _oracle(v: np.ndarray, a: np.ndarray) -> tuple[int, int]:
    """One group's visibility (k, κ) and adjacency (k, k) → (diameter, optimal rounds)."""
    g = nx.Graph()
    g.add_nodes_from(range(len(a)))
    g.add_edges_from(zip(*np.nonzero(np.triu(a)), strict=True))
    lengths = dict(nx.all_pairs_shortest_path_length(g))
    diameter = max((d for row in lengths.values() for d in row.values()), default=0)
    bound = 0
    for j in range(v.shape[1]):
        seers = set(np.flatnonzero(v[:, j]).tolist())
        if seers:
            near = [min(lengths[i][s] for s in seers if s in lengths[i]) for i in range(len(a))
                    if any(s in lengths[i] for s in seers)]  # fmt: skip
            bound = max(bound, max(near))
    return diameter, bound


@st.composite
def groups(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(V (T, W, κ), A (T, W, W), count (T,)): random groups, junk beyond each one's members."""
    t = draw(st.integers(1, 12))
    kappa = draw(st.integers(1, 3))
    count = np.array(draw(st.lists(st.integers(0, 19), min_size=t, max_size=t)))
    w = max(1, int(count.max()))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    density = draw(st.sampled_from([0.05, 0.15, 0.4, 0.9]))
    upper = np.triu(rng.random((t, w, w)) < density, 1)
    a = upper | np.swapaxes(upper, 1, 2)
    v = rng.random((t, w, kappa)) < draw(st.sampled_from([0.0, 0.1, 0.5]))
    return v, a, count


@settings(max_examples=200, deadline=None)
@given(groups())
def test_the_bounds_of_each_group_are_those_of_its_own_graph(
    case: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    v, a, count = case
    diameters, optimal = cons.group_bounds(v, a, count)
    for t, k in enumerate(count.tolist()):
        expected = _oracle(v[t, :k], a[t, :k, :k])
        assert (int(diameters[t]), int(optimal[t])) == expected, (t, k)
        assert expected == (
            cons.diameter(a[t, :k, :k]),
            cons.optimal_rounds(v[t, :k], a[t, :k, :k])[0],
        )


def test_a_chain_group_beside_small_ones() -> None:
    """A path of 9 observers seen from one end (diameter 8, bound 8), then a pair and a lone
    observer, padded with links among the padding."""
    w = 9
    a = np.zeros((3, w, w), dtype=bool)
    for i in range(8):
        a[0, i, i + 1] = a[0, i + 1, i] = True
    a[1, 0, 1] = a[1, 1, 0] = True
    a[1, 4, 5] = a[1, 5, 4] = True  # padding: ignored
    v = np.zeros((3, w, 1), dtype=bool)
    v[0, 0, 0] = v[1, 1, 0] = v[2, 0, 0] = True
    v[1, 7, 0] = True  # padding: ignored
    diameters, optimal = cons.group_bounds(v, a, np.array([9, 2, 1]))
    assert diameters.tolist() == [8, 1, 0] and optimal.tolist() == [8, 1, 0]


def test_the_monitors_record_the_bounds_of_each_group() -> None:
    """A swarm of 60 planet UAVs for 3 periods: each target's recorded (diameter, optimal rounds)
    are the oracle's on the graph of its observers (closer than the communication range at the
    start of the period) and their own exact sub-events."""
    from conftest import ROOT

    from rulec.api import load_monitor
    from rulec.pipeline import load
    from rulec.sim.campaign import swarm
    from rulec.sim.comm import RangeLinks
    from rulec.sim.monitors import monitors_for
    from rulec.sim.world import World

    ruleset = ROOT / "rulesets" / "planet.rules"
    model, package = load(ruleset), load_monitor(ruleset)
    scenario = swarm(ruleset, model, 60, seed=3, cell=300.0)
    world = World(scenario, model, package)
    monitors = monitors_for(world, package, False, True)
    rng = np.random.default_rng(0)
    reach = float(scenario.comm_range or np.inf)
    checked = 0
    for k in range(3):
        snap = world.step(k)
        xy = snap.pose[:, :2]
        got = monitors.step(snap, RangeLinks(xy, reach), rng)
        assert got.own_exact is not None
        for h, (_, diameter, optimal) in got.rounds.items():
            rows = np.flatnonzero(got.target == h)
            who = got.observer[rows]
            gap = xy[who, None, :] - xy[None, who, :]
            a = (np.hypot(gap[..., 0], gap[..., 1]) < reach) & ~np.eye(who.size, dtype=bool)
            assert (diameter, optimal) == _oracle(got.own_exact[rows], a), (k, h)
            checked += diameter > 1
    assert checked > 10  # groups with paths of several hops were among them
