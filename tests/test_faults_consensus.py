"""The consensus protocol through :class:`LossyTransport`, on random teams, links and fault plans.

Oracles, each written apart from the protocol:

- the true sub-events s of every target: whatever is delivered, a known sub-event is s (x never
  holds a false 1, and w = 1 only where x is exact);
- :func:`rulec.runtime.consensus.logical_consensus` per target among its observers (the fixed
  point of the fault-free team by matrix products): with a plan that loses and delays nothing
  the result is equal to it; with faults a robot knows at most what it knows there;
- a replay of the transport's log: every copy sent (sender, receiver, round, fate), applied by
  the update rule at its arrival round to the receiver's rows that were not yet decided, with
  the sender's state of the round it was sent. The protocol's result must be the replay's
  (no message applied early, late, twice, without its x or its w);
- the plan's pure :meth:`FaultPlan.fate`, called per copy: the transport delivers exactly the
  fates it gives (the same bundles in the same rounds as any other transport with that plan).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rulec.runtime.consensus import logical_consensus
from rulec.runtime.faults import LOST, Crash, FaultPlan, FaultyTransport, LossyTransport, Partition
from rulec.runtime.links import MatrixLinks
from rulec.runtime.protocol import InProcessTransport, Protocol, run_period

Bool = NDArray[np.bool_]
Int = NDArray[np.int64]
PROPERTY = settings(deadline=None, max_examples=100)


@dataclass
class Team:
    """n robots R0 … R(n-1); each measures some of the others (its rows), with visibility V and
    a lower approximation x0 of the truth s (n, κ): s where V, at most s elsewhere."""

    adjacency: Bool  # (n, n)
    observer: Int  # (R,)
    target: Int  # (R,)
    v: Bool  # (R, κ)
    x0: Bool  # (R, κ)
    s: Bool  # (n, κ)

    @property
    def n(self) -> int:
        return int(self.adjacency.shape[0])

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(f"R{i}" for i in range(self.n))

    @property
    def links(self) -> MatrixLinks:
        return MatrixLinks(self.adjacency)


@st.composite
def teams(draw: st.DrawFn) -> Team:
    n = draw(st.integers(2, 7))
    kappa = draw(st.integers(1, 4))
    upper = draw(st.lists(st.booleans(), min_size=n * n, max_size=n * n))
    a = np.triu(np.array(upper, dtype=bool).reshape(n, n), 1)
    a = a | a.T
    measures = np.array(draw(st.lists(st.booleans(), min_size=n * n, max_size=n * n)))
    measures = measures.reshape(n, n) & ~np.eye(n, dtype=bool)
    obs, tgt = np.nonzero(measures)
    r = obs.size
    bits = st.lists(st.booleans(), min_size=r * kappa, max_size=r * kappa)
    v = np.array(draw(bits), dtype=bool).reshape(r, kappa)
    keep = np.array(draw(bits), dtype=bool).reshape(r, kappa)
    truth = st.lists(st.booleans(), min_size=n * kappa, max_size=n * kappa)
    s = np.array(draw(truth), dtype=bool).reshape(n, kappa)
    x0 = s[tgt] & (v | keep)
    return Team(a, obs.astype(np.int64), tgt.astype(np.int64), v, x0, s)


@st.composite
def plans(draw: st.DrawFn, n: int, period: int) -> FaultPlan:
    ids = [f"R{i}" for i in range(n)]
    window = st.tuples(st.integers(0, period + 1), st.integers(1, 3))
    parts = []
    for _ in range(draw(st.integers(0, 1))):
        order = draw(st.permutations(ids))
        cut = draw(st.integers(1, n - 1))
        start, length = draw(window)
        parts.append(
            Partition((frozenset(order[:cut]), frozenset(order[cut:])), start, start + length)
        )
    crashes = []
    for _ in range(draw(st.integers(0, 2))):
        start, length = draw(window)
        end = draw(st.sampled_from((start + length, math.inf)))
        crashes.append(Crash(draw(st.sampled_from(ids)), start, end))
    lo = draw(st.integers(0, 2))
    return FaultPlan(
        seed=draw(st.integers(0, 2**32)),
        loss=draw(st.sampled_from((0.0, 0.1, 0.3, 0.6, 1.0))),
        delay=(lo, lo + draw(st.integers(0, 2))),
        partitions=tuple(parts),
        crashes=tuple(crashes),
    )


def run(
    team: Team, plan: FaultPlan, period: int = 0, max_rounds: int | None = None
) -> tuple[Protocol, LossyTransport]:
    kappa = team.v.shape[1]
    p = Protocol(kappa, max_rounds=max_rounds)
    links = team.links
    p.start(period, team.ids, team.observer, team.target, team.x0, team.v, team.ids, links, team.n)
    transport = LossyTransport(links, plan)
    transport.log = []
    run_period(p, transport)
    transport.end_period()
    return p, transport


def reference(team: Team) -> tuple[Bool, Bool]:
    """The fault-free fixed point per row: (x, known), by logical_consensus per target among its
    observers over the links between them."""
    x = np.zeros_like(team.x0)
    known = np.zeros_like(team.x0)
    for j in np.unique(team.target):
        rows = np.flatnonzero(team.target == j)
        o = team.observer[rows]
        res = logical_consensus(team.x0[rows], team.v[rows], team.adjacency[np.ix_(o, o)])
        x[rows], known[rows] = res.x, res.known
    return x, known


def in_team_order(team: Team, p: Protocol) -> tuple[Bool, Bool, Int]:
    """The protocol's rows (x, known, decided round) in the order of the team's rows."""
    obs, tgt, x, known, decided = p.rows()
    at = {(int(o), int(t)): k for k, (o, t) in enumerate(zip(obs, tgt, strict=True))}
    order = [at[(int(o), int(t))] for o, t in zip(team.observer, team.target, strict=True)]
    return x[order], known[order], decided[order]


def replay(team: Team, transport: LossyTransport, decided: Int) -> tuple[Bool, Bool]:
    """Apply every copy of the transport's log at its arrival round, as the update rule says,
    to the receiver's rows not yet decided then, with the sender's state of its sending round."""
    assert transport.log is not None
    row = {
        (int(o), int(t)): k for k, (o, t) in enumerate(zip(team.observer, team.target, strict=True))
    }
    x, w = team.x0.copy(), team.v.copy()
    arrivals: dict[int, list[tuple[int, int, int]]] = {}
    sent_state: dict[int, tuple[Bool, Bool]] = {}
    last = max((entry[1] for entry in transport.log), default=-1)
    for _, r, snd, rcv, fate in transport.log:
        for k, i, d in zip(snd.tolist(), rcv.tolist(), fate.tolist(), strict=True):
            if d != LOST and r + d <= last:
                arrivals.setdefault(r + d, []).append((r, k, i))
    for r in range(last + 1):
        sent_state[r] = (x.copy(), w.copy())
        for r0, k, i in arrivals.get(r, []):
            sx, sw = sent_state[r0]
            for j in range(team.n):
                mine, theirs = row.get((i, j)), row.get((k, j))
                if mine is None or theirs is None:
                    continue
                if 0 <= decided[mine] <= r:
                    continue  # decided: no longer changes
                x[mine] |= ~team.v[mine] & sx[theirs]
                w[mine] |= sw[theirs]
    return x, w | x


@PROPERTY
@given(st.data())
def test_what_becomes_known_is_exact_and_at_most_the_faultless(data: st.DataObject) -> None:
    team = data.draw(teams())
    period = data.draw(st.integers(0, 4))
    plan = data.draw(plans(team.n, period))
    p, transport = run(team, plan, period)
    x, known, decided = in_team_order(team, p)
    truth = team.s[team.target]
    assert not (x & ~truth).any(), "a false 1"
    assert np.array_equal(x[known], truth[known]), "a known sub-event that is not the truth"
    ref_x, ref_known = reference(team)
    assert not (known & ~ref_known).any() and not (x & ~ref_x).any()
    # the bound on rounds: team size - 1
    assert p.round <= team.n - 1
    assert ((decided >= 0) & (decided <= team.n - 1)).all()
    assert p.counts.get("old period", 0) == p.counts.get("future period", 0) == 0
    # the replay of the log gives the same rows
    rx, rknown = replay(team, transport, decided)
    assert np.array_equal(rx, x) and np.array_equal(rknown, known)


@PROPERTY
@given(st.data())
def test_the_transport_delivers_the_fates_of_the_pure_plan(data: st.DataObject) -> None:
    team = data.draw(teams())
    period = data.draw(st.integers(0, 4))
    plan = data.draw(plans(team.n, period))
    _, transport = run(team, plan, period)
    assert transport.log is not None
    ids = team.ids
    sent = lost = delayed = late = 0
    last = max((entry[1] for entry in transport.log), default=-1)
    for k, r, snd, rcv, fate in transport.log:
        assert k == period
        for a, b, d in zip(snd.tolist(), rcv.tolist(), fate.tolist(), strict=True):
            assert team.adjacency[a, b], "a copy to one that is not a neighbour"
            want = plan.fate(period, r, ids[a], ids[b])
            assert d == (LOST if want is None else want)
            sent += 1
            lost += want is None
            delayed += want is not None and want > 0 and r + want <= last
            late += want is not None and r + want > last
    c = transport.counts
    assert (c["sent"], c["lost"], c["delayed"], c["late"]) == (sent, lost, delayed, late)
    assert c["delivered"] == sent - lost - late


@PROPERTY
@given(teams(), st.integers(0, 50), st.booleans())
def test_without_faults_the_result_is_the_fixed_point(team: Team, k: int, harmless: bool) -> None:
    """A plan that loses and delays nothing gives logical_consensus exactly; also when its
    crash and partition only name a robot of another team, which makes the transport unreliable
    (no stop at the first quiet round)."""
    plan = FaultPlan(seed=k)
    if harmless:
        plan = FaultPlan(
            seed=k,
            crashes=(Crash("elsewhere", 0.0),),
            partitions=(Partition((frozenset({"X"}), frozenset({"Y"}))),),
        )
        assert not plan.faultless
    p, transport = run(team, plan, k)
    x, known, _ = in_team_order(team, p)
    ref_x, ref_known = reference(team)
    assert np.array_equal(x, ref_x) and np.array_equal(known, ref_known)
    assert transport.counts["lost"] == transport.counts["late"] == 0


@PROPERTY
@given(st.data())
def test_faults_applied_on_arrival_over_another_transport_are_the_same(
    data: st.DataObject,
) -> None:
    """FaultyTransport over the in-process transport (the plan applied where bundles arrive, as
    over a network) gives the rows, decisions and counts of LossyTransport."""
    team = data.draw(teams())
    period = data.draw(st.integers(0, 4))
    plan = data.draw(plans(team.n, period))
    p, lossy = run(team, plan, period)
    q = Protocol(team.v.shape[1])
    q.start(period, team.ids, team.observer, team.target, team.x0, team.v, team.ids,
            team.links, team.n)  # fmt: skip
    faulty = FaultyTransport(InProcessTransport(team.links), plan)
    run_period(q, faulty)
    faulty.end_period()
    for a, b in zip(p.rows(), q.rows(), strict=True):
        assert np.array_equal(a, b)
    assert p.counts == q.counts and p.round == q.round
    assert lossy.counts == faulty.counts


@PROPERTY
@given(st.data())
def test_over_a_late_network_a_copy_arrives_at_its_fate_or_when_it_comes(
    data: st.DataObject,
) -> None:
    """FaultyTransport over a network that brings every copy one round late: a copy the plan
    delays d rounds arrives in round r + max(d, 1); the rows are the replay of that schedule."""
    team = data.draw(teams())
    plan = data.draw(plans(team.n, 0))
    network = LossyTransport(team.links, FaultPlan(delay=(1, 1)))
    network.log = []
    faulty = FaultyTransport(network, plan)
    p = Protocol(team.v.shape[1])
    p.start(0, team.ids, team.observer, team.target, team.x0, team.v, team.ids, team.links,
            team.n)  # fmt: skip
    run_period(p, faulty)
    schedule = LossyTransport(team.links, plan)
    schedule.log = []
    for k, r, snd, rcv, _ in network.log:
        fate = plan.fates(team.ids, k, r, snd, rcv)
        schedule.log.append((k, r, snd, rcv, np.where(fate == LOST, LOST, np.maximum(fate, 1))))
    x, known, decided = in_team_order(team, p)
    rx, rknown = replay(team, schedule, decided)
    assert np.array_equal(rx, x) and np.array_equal(rknown, known)


def test_a_late_copy_is_dropped_at_the_end_of_its_period_not_delivered_in_the_next() -> None:
    """Two periods over one transport: a copy held past the end of period 0 never reaches
    period 1 (the protocol would drop it as old, and count it)."""
    team = Team(
        np.array([[0, 1], [1, 0]], dtype=bool),
        np.array([0, 1]),
        np.array([1, 0]),
        np.zeros((2, 1), dtype=bool),
        np.zeros((2, 1), dtype=bool),
        np.zeros((2, 1), dtype=bool),
    )
    plan = FaultPlan(delay=(3, 3))
    transport = LossyTransport(team.links, plan)
    for period in (0, 1):
        p = Protocol(1)
        p.start(period, team.ids, team.observer, team.target, team.x0, team.v, team.ids,
                team.links, 2)  # fmt: skip
        run_period(p, transport)
        assert p.counts.get("old period", 0) == 0
        assert p.counts.get("bundles received", 0) == 0
    assert transport.counts["late"] >= 2
    assert transport.end_period() > 0


def test_a_crashed_neighbour_is_waited_for_until_the_bound() -> None:
    """A chain R0 - R1 - R2, R1 down: R0 never hears R2's exact row; its row is decided at the
    bound, unknown, and never wrong."""
    a = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=bool)
    team = Team(
        a,
        np.array([0, 2]),
        np.array([1, 1]),
        np.array([[False], [True]]),
        np.array([[False], [True]]),
        np.array([[False], [True], [False]]),
    )
    p, transport = run(team, FaultPlan(crashes=(Crash("R1", 0.0),)))
    x, known, decided = in_team_order(team, p)
    assert known.tolist() == [[False], [True]] and x.tolist() == [[False], [True]]
    assert decided.tolist() == [2, 0]
    assert transport.counts["delivered"] == 0
