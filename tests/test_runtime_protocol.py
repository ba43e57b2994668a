"""Tests of rulec.runtime.protocol: the consensus as each robot runs it.

Oracles: :func:`rulec.runtime.consensus.logical_consensus` (the fixed point by boolean matrix
products, written apart from the protocol) for what a reliable network agrees on, and the true
sub-events s of each target for what any delivery schedule may make known (never a false value).
Random teams are drawn by hypothesis: robots, targets, who measures whom, links, V and s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rulec.runtime.consensus import logical_consensus
from rulec.runtime.links import MatrixLinks
from rulec.runtime.protocol import (
    VERSION,
    Bundle,
    Delivery,
    InProcessTransport,
    MessageError,
    Messages,
    Protocol,
    Transport,
    run_period,
)

Bool = NDArray[np.bool_]
PROPERTY = settings(deadline=None, max_examples=120)


@dataclass
class Team:
    """n robots r0 … r(n-1) and targets t0 … t(m-1); ids are the robots, then the targets."""

    n: int
    m: int
    kappa: int
    adjacency: Bool  # (n, n) among the robots
    measures: Bool  # (n, m): robot i measures target j
    v: Bool  # (n, m, κ)
    s: Bool  # (m, κ) the truth
    x0: Bool  # (n, m, κ) lower approximations: s where V, below s elsewhere

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(f"r{i}" for i in range(self.n)) + tuple(f"t{j}" for j in range(self.m))

    def rows(self) -> tuple[NDArray[np.int64], NDArray[np.int64], Bool, Bool]:
        i, j = np.nonzero(self.measures)
        return i, j + self.n, self.x0[i, j], self.v[i, j]

    def links(self) -> MatrixLinks:
        size = self.n + self.m
        a = np.zeros((size, size), dtype=bool)
        a[: self.n, : self.n] = self.adjacency
        return MatrixLinks(a)

    def expected(self, j: int) -> tuple[Bool, Bool, int]:
        """The fixed point of target j's consensus among its observers: (x, known) per
        observer, in robot order, and its rounds (logical_consensus)."""
        who = np.flatnonzero(self.measures[:, j])
        a = self.adjacency[np.ix_(who, who)]
        res = logical_consensus(self.x0[who, j], self.v[who, j], a)
        return np.asarray(res.x), np.asarray(res.known), int(res.rounds)


@st.composite
def teams(draw: st.DrawFn, max_n: int = 6, max_kappa: int = 3) -> Team:
    n = draw(st.integers(1, max_n))
    m = draw(st.integers(1, 3))
    kappa = draw(st.integers(0, max_kappa))
    bits = st.lists(st.booleans(), min_size=n * n, max_size=n * n)
    a = np.array(draw(bits), dtype=bool).reshape(n, n)
    a = np.triu(a, 1)
    a = a | a.T

    def boolean(shape: tuple[int, ...], p: float = 0.5) -> Bool:
        size = int(np.prod(shape))
        values = draw(st.lists(st.floats(0, 1), min_size=size, max_size=size))
        return np.array([x < p for x in values], dtype=bool).reshape(shape)

    measures = boolean((n, m), 0.7)
    v = boolean((n, m, kappa), 0.35)
    s = boolean((m, kappa))
    keep = boolean((n, m, kappa))
    x0 = np.where(v, s[None], s[None] & keep)
    return Team(n, m, kappa, a, measures, v, s, x0)


def started(team: Team, max_rounds: int | None = None) -> Protocol:
    p = Protocol(team.kappa, max_rounds=max_rounds)
    obs, tgt, x, v = team.rows()
    p.start(0, team.ids, obs, tgt, x, v, team.ids[: team.n], team.links(), team.n)
    return p


def outcome(p: Protocol, team: Team) -> dict[tuple[int, int], tuple[list[bool], list[bool]]]:
    obs, tgt, x, known, _ = p.rows()
    return {
        (int(o), int(t) - team.n): (x[r].tolist(), known[r].tolist())
        for r, (o, t) in enumerate(zip(obs, tgt, strict=True))
    }


def assert_fixed_point(p: Protocol, team: Team) -> None:
    got = outcome(p, team)
    rounds = p.rounds()
    for j in range(team.m):
        who = np.flatnonzero(team.measures[:, j])
        if who.size == 0:
            continue
        x, known, r = team.expected(j)
        for slot, i in enumerate(who):
            assert got[(int(i), j)] == (x[slot].tolist(), known[slot].tolist()), (i, j)
        assert rounds.get(j + team.n, 0) == r


class Local(InProcessTransport):
    """The in-process transport, not claimed reliable: robots stop by their local rules only."""

    reliable = False


class Wire:
    """Every bundle encoded, decoded and delivered one by one to each neighbour: the path a
    networked transport takes."""

    reliable = False

    def __init__(self, team: Team) -> None:
        self.team = team

    def exchange(self, round: int, outgoing: Messages, protocol: Protocol) -> Delivery:
        out = Delivery()
        payloads = [b.encode() for b in outgoing.bundles()]
        for i in range(self.team.n):
            heard = [
                Bundle.decode(p)
                for p, b in zip(payloads, outgoing.bundles(), strict=True)
                if self.team.adjacency[i, self.team.ids.index(b.sender)]
            ]
            got, dropped = Messages.of(
                heard, self.team.ids, outgoing.period, self.team.kappa, f"r{i}"
            )
            assert dropped == {}
            out = out + got.delivered()
        return out


# --- a reliable network reaches the fixed point -------------------------------------------------


@PROPERTY
@given(teams())
def test_over_a_reliable_transport_the_result_is_the_fixed_point(team: Team) -> None:
    transport = InProcessTransport(team.links())
    assert isinstance(transport, Transport)
    p = run_period(started(team), transport)
    assert p.done
    assert_fixed_point(p, team)


@pytest.mark.parametrize("wire", [False, True])
def test_a_seer_keeps_its_own_value_whatever_its_neighbours_send(wire: bool) -> None:
    # As in logical_consensus: where a robot sees, its own value is final; only inputs that
    # break the lower-approximation contract (a 1 beside a seer's exact 0) can show it. The
    # seer r1 sees sub-event 0 only, so its row is not decided before it hears r0 and r2.
    a = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=bool)
    v = np.array([[[0, 1]], [[1, 0]], [[0, 1]]], dtype=bool)
    x0 = np.array([[[1, 0]], [[0, 0]], [[1, 0]]], dtype=bool)
    team = Team(3, 1, 2, a, np.ones((3, 1), dtype=bool), v, np.zeros((1, 2), dtype=bool), x0)
    transport = Wire(team) if wire else InProcessTransport(team.links())
    got = outcome(run_period(started(team), transport), team)
    x = [got[i, 0][0] for i in range(3)]
    assert x == [[True, False], [False, False], [True, False]]
    assert all(got[i, 0][1] == [True, True] for i in range(3))


@PROPERTY
@given(teams())
def test_local_termination_alone_reaches_the_fixed_point_within_the_bound(team: Team) -> None:
    p = run_period(started(team), Local(team.links()))
    assert_fixed_point(p, team)
    assert p.round <= max(team.n - 1, 0)
    assert not p.settled


@settings(deadline=None, max_examples=40)
@given(teams(max_n=4))
def test_bundles_through_the_wire_give_the_same_result(team: Team) -> None:
    p = run_period(started(team), Wire(team))
    assert_fixed_point(p, team)


class Taken(InProcessTransport):
    """The in-process copies, each part delivered as a batch of its own (:meth:`Messages.take`):
    the rows joined one by one, not through the member links of a batch the protocol sent."""

    def exchange(self, round: int, outgoing: Messages, protocol: Protocol) -> Delivery:
        parts = []
        for sent, index, receiver in super().exchange(round, outgoing, protocol).parts:
            taken = sent.take(index, receiver)
            parts.append((taken, np.arange(taken.size), taken.receiver))
        return Delivery(tuple(parts))


@settings(deadline=None, max_examples=150)
@given(teams(max_n=7, max_kappa=10), st.data())
def test_a_batch_sent_here_is_joined_as_its_copies_are_row_by_row(
    team: Team, data: st.DataObject
) -> None:
    from rulec.runtime.faults import FaultPlan, FaultyTransport

    here = [r for r in team.ids[: team.n] if data.draw(st.booleans())] or ["r0"]
    loss = data.draw(st.sampled_from([0.0, 0.3]))
    plan = FaultPlan(seed=data.draw(st.integers(0, 99)), loss=loss, delay=(0, 2))
    bound = data.draw(st.sampled_from([None, 1, 8]))
    faulty = data.draw(st.booleans()) or loss > 0
    seen = []
    for inner, table in ((InProcessTransport(team.links()), 2048),
                         (InProcessTransport(team.links()), 0),  # pairs searched
                         (Taken(team.links()), 2048)):  # fmt: skip
        transport = FaultyTransport(inner, plan) if faulty else inner
        p = Protocol(team.kappa, max_rounds=bound)
        p.TABLE = table
        obs, tgt, x, v = team.rows()
        p.start(0, team.ids, obs, tgt, x, v, here, team.links(), team.n)
        run_period(p, transport)
        rows = [a.tolist() for a in p.rows()]
        seen.append((rows, p.rounds(), p.counts, p.round, p.settled, p.waiting()))
    assert seen[0] == seen[1] == seen[2]


# --- any delivery schedule: never a false value -------------------------------------------------


class Chaos:
    """Delivers a random subset of copies, some repeated, some held for later rounds; drawn
    from hypothesis' data, so a failing schedule shrinks."""

    reliable = False

    def __init__(self, team: Team, data: st.DataObject) -> None:
        self.inner = InProcessTransport(team.links())
        self.data = data
        self.held: list[tuple[int, Delivery]] = []

    def exchange(self, round: int, outgoing: Messages, protocol: Protocol) -> Delivery:
        full = self.inner.exchange(round, outgoing, protocol)
        out = Delivery()
        for sent, index, receiver in full.parts:
            for c in range(index.size):
                fate = self.data.draw(st.sampled_from(["now", "lost", "twice", "later"]))
                one = sent.copies(index[c : c + 1], receiver[c : c + 1])
                if fate == "now":
                    out = out + one
                elif fate == "twice":
                    out = out + one + one
                elif fate == "later":
                    self.held.append((round + self.data.draw(st.integers(1, 3)), one))
        due = [d for r, d in self.held if r <= round]
        self.held = [(r, d) for r, d in self.held if r > round]
        for d in due:
            out = out + d
        return out


@PROPERTY
@given(teams(), st.data())
def test_whatever_is_lost_late_or_repeated_no_known_value_is_false(
    team: Team, data: st.DataObject
) -> None:
    p = run_period(started(team), Chaos(team, data))
    assert p.done and p.round <= max(team.n - 1, 0)
    _, tgt, x, known, decided = p.rows()
    truth = team.s[tgt - team.n]
    assert not (x & ~truth).any(), "a false 1"
    assert np.array_equal(x[known], truth[known]), "a known value that is not true"
    assert (decided >= 0).all()


def test_when_round_zero_is_lost_nothing_looks_converged() -> None:
    # r0 sees the region, r1 does not; every bundle of round 0 is lost.
    team = Team(
        2,
        1,
        1,
        np.array([[False, True], [True, False]]),
        np.ones((2, 1), dtype=bool),
        np.array([[[True]], [[False]]]),
        np.array([[False]]),
        np.zeros((2, 1, 1), dtype=bool),
    )

    class LoseRoundZero(Local):
        def exchange(self, round: int, outgoing: Messages, protocol: Protocol) -> Delivery:
            if round == 0:
                return Delivery()
            return super().exchange(round, outgoing, protocol)

    p = started(team, max_rounds=3)  # more rounds than the team size needs: time to recover
    p.deliver(LoseRoundZero(team.links()).exchange(0, p.outgoing(), p))
    p.advance()
    _, _, _, known, decided = p.rows()
    assert known.tolist() == [[True], [False]]  # r1 does not know yet …
    assert decided.tolist() == [0, -1]  # … and has not decided: it waits for r0
    assert p.waiting() == {"r1": {"r0"}}
    run_period(p, LoseRoundZero(team.links()))
    assert outcome(p, team)[(1, 0)] == ([False], [True])  # round 1 brought the exact 0


def test_rows_decide_by_their_local_rules_on_a_path() -> None:
    # Path r0 – r1 – r2 – r3, only r0 sees the single region of t0 (a 1).
    n = 4
    a = np.zeros((n, n), dtype=bool)
    for i in range(n - 1):
        a[i, i + 1] = a[i + 1, i] = True
    v = np.zeros((n, 1, 1), dtype=bool)
    v[0] = True
    x0 = v.copy()
    team = Team(n, 1, 1, a, np.ones((n, 1), dtype=bool), v, np.ones((1, 1), dtype=bool), x0)
    p = run_period(started(team), Local(team.links()))
    *_, decided = p.rows()
    assert decided.tolist() == [0, 1, 2, 3]  # exact at once, then one hop per round
    assert p.rounds() == {n: 3}


def local_rules(
    team: Team, bound: int, reliable: bool, fate: Callable[[int, int, int], int] | None = None
) -> tuple[dict[tuple[int, int], int], int]:
    """The rounds of a period, robot by robot and row by row as docs/NETWORK.md states the
    rules, each copy delivered ``fate(round, sender, receiver)`` rounds late (-1: lost; None:
    every copy at once) → (each row's decided round, the rounds run)."""
    n = team.n
    rows = {(i, j) for i in range(n) for j in range(team.m) if team.measures[i, j]}
    x = {r: team.x0[r].copy() for r in rows}
    w = {r: team.v[r].copy() for r in rows}
    hears = {i: [k for k in range(n) if team.adjacency[i, k]] for i in range(n)}
    final = {r: bool(w[r].all()) or bound <= 0 for r in rows}
    decided = {r: 0 for r in rows if final[r]}
    done = {i: all(final[r] for r in rows if r[0] == i) for i in range(n)}
    heard: set[tuple[int, int]] = set()
    said_done: set[tuple[int, int]] = set()
    holds: set[tuple[int, int, int]] = set()  # (i, j, k): k sent j to i …
    fin: set[tuple[int, int, int]] = set()  # … as final
    due: dict[int, list[tuple[int, int, dict[int, tuple[Bool, Bool, bool]], bool]]] = {}
    t = 0
    while True:
        waits = {i: any((i, k) not in said_done for k in hears[i]) for i in range(n)}
        senders = [k for k in range(n) if not done[k] or (waits[k] and t < bound)]
        if all(done.values()) and (reliable or not senders):  # nobody serves a neighbour
            break
        for k in senders:
            box = {j: (x[k, j].copy(), w[k, j].copy(), final[k, j]) for (o, j) in rows if o == k}
            for i in hears[k]:
                late = 0 if fate is None else fate(t, k, i)
                if late >= 0:
                    due.setdefault(t + late, []).append((k, i, box, done[k] or t >= bound - 1))
        moved = False
        for k, i, box, says_done in due.pop(t, []):
            heard.add((i, k))
            if says_done:
                said_done.add((i, k))
            for j, (xk, wk, fk) in box.items():
                if (i, j) not in rows:
                    continue
                holds.add((i, j, k))
                if fk:
                    fin.add((i, j, k))
                if not final[i, j]:
                    new_x, new_w = x[i, j] | (xk & ~team.v[i, j]), w[i, j] | wk
                    moved |= bool((new_x != x[i, j]).any() or (new_w != w[i, j]).any())
                    x[i, j], w[i, j] = new_x, new_w
        t += 1
        for i, j in rows:
            settled = all((i, k) in heard for k in hears[i]) and not any(
                (i, j, k) in holds and (i, j, k) not in fin for k in hears[i]
            )
            if not final[i, j] and (
                w[i, j].all() or settled or t >= bound or (reliable and not moved)
            ):
                final[i, j], decided[i, j] = True, t
        done = {i: all(final[r] for r in rows if r[0] == i) for i in range(n)}
    return decided, t


@PROPERTY
@given(teams(), st.sampled_from([None, 1, 2]), st.integers(0, 99))
def test_rows_decide_in_the_rounds_the_local_rules_say(
    team: Team, bound: int | None, seed: int
) -> None:
    from rulec.runtime.faults import FaultPlan, FaultyTransport

    plan = FaultPlan(seed=seed, loss=0.3, delay=(0, 2))

    def fate(t: int, k: int, i: int) -> int:
        ids = list(team.ids)
        return int(plan.fates(ids, 0, t, np.array([k]), np.array([i]))[0])

    limit = team.n - 1 if bound is None else bound
    for transport in (
        InProcessTransport(team.links()),
        Local(team.links()),
        FaultyTransport(InProcessTransport(team.links()), plan),
    ):
        p = run_period(started(team, max_rounds=bound), transport)
        faulty = isinstance(transport, FaultyTransport)
        want, rounds = local_rules(team, limit, transport.reliable, fate if faulty else None)
        obs, tgt, *_, decided = p.rows()
        got = {(int(i), int(j) - team.n): int(d) for i, j, d in zip(obs, tgt, decided, strict=True)}
        assert got == want
        assert p.round == rounds


# --- drops are counted -------------------------------------------------------------------------


def test_other_periods_duplicates_strangers_and_own_bundles_are_dropped_and_counted() -> None:
    team = Team(
        3,
        1,
        1,
        np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], dtype=bool),
        np.ones((3, 1), dtype=bool),
        np.zeros((3, 1, 1), dtype=bool),
        np.ones((1, 1), dtype=bool),
        np.zeros((3, 1, 1), dtype=bool),
    )
    p = started(team)
    out = p.outgoing()
    senders = out.sender.tolist()
    r0, r1, r2 = (senders.index(i) for i in range(3))
    p.deliver(out.copies([r1, r1, r0, r2], [0, 0, 0, 0]))  # r1 twice, r0 itself, r2 a stranger
    assert p.counts["duplicate"] == 1
    assert p.counts["own"] == 1
    assert p.counts["not a neighbour"] == 1
    assert p.counts["bundles received"] == 1
    old = Messages.empty(team.ids, -1 + 0, team.kappa)
    p.deliver(old.copies([], []))  # nothing delivered, nothing counted
    bundles = out.bundles()
    late = [Bundle("rulec", b.sender, 7, 0, b.targets, b.x, b.w, b.final, b.done) for b in bundles]
    _, dropped = Messages.of(late, team.ids, 0, team.kappa, "r0")
    assert dropped == {"future period": 3}
    other = [Bundle("other", "r1", 0, 0, (), np.zeros((0, 1), bool), np.zeros((0, 1), bool),
                    np.zeros(0, bool))]  # fmt: skip
    _, dropped = Messages.of(other, team.ids, 0, team.kappa, "r0")
    assert dropped == {"other team": 1}


def test_a_robot_at_its_bound_says_it_sends_no_more() -> None:
    # A robot whose bound is reached flags its last bundle done, so that a neighbour with a
    # larger bound (another roster size, another --max-rounds) does not wait for it.
    team = Team(
        2,
        1,
        1,
        np.array([[False, True], [True, False]]),
        np.ones((2, 1), dtype=bool),
        np.zeros((2, 1, 1), dtype=bool),
        np.zeros((1, 1), dtype=bool),
        np.zeros((2, 1, 1), dtype=bool),
    )
    p = started(team, max_rounds=3)
    flags = []
    while not p.done:
        out = p.outgoing()
        flags.append(out.done.tolist())
        p.deliver(Local(team.links()).exchange(p.round, out, p))
        p.advance()
    assert flags == [[False, False], [False, False], [True, True]]


def test_wrong_sizes_and_indices_are_refused_or_dropped() -> None:
    zeros = np.zeros((2, 1, 2), bool)
    team = Team(2, 1, 2, np.array([[False, True], [True, False]]), np.ones((2, 1), bool),
                zeros, np.zeros((1, 2), bool), zeros)  # fmt: skip
    p = Protocol(2)
    with pytest.raises(ValueError, match="indices of the 3 ids"):
        p.start(0, team.ids, [0], [7], np.zeros((1, 2), bool), np.zeros((1, 2), bool),
                team.ids[:2], team.links(), 2)  # fmt: skip
    empty_other_kappa = Bundle("rulec", "r1", 0, 0, (), np.zeros((0, 5), bool),
                               np.zeros((0, 5), bool), np.zeros(0, bool))  # fmt: skip
    good = Bundle("rulec", "r1", 0, 0, ("t0",), np.zeros((1, 2), bool), np.zeros((1, 2), bool),
                  np.zeros(1, bool))  # fmt: skip
    got, dropped = Messages.of([empty_other_kappa, good], team.ids, 0, 2, "r0")
    assert dropped == {"malformed": 1} and got.size == 1
    p = started(team)
    out = p.outgoing()
    r1 = out.sender.tolist().index(1)
    p.deliver(out.copies([r1, r1], [0, 0]))  # the same bundle twice in one delivery
    assert p.counts["duplicate"] == 1


# --- the wire format ---------------------------------------------------------------------------

names = st.text(st.characters(codec="utf-8"), min_size=1, max_size=8)


@st.composite
def bundles(draw: st.DrawFn) -> Bundle:
    t = draw(st.integers(0, 4))
    kappa = draw(st.integers(0, 9))
    cells = st.lists(st.booleans(), min_size=t * kappa, max_size=t * kappa)
    return Bundle(
        draw(names),
        draw(names),
        draw(st.integers(0, 2**32 - 1)),
        draw(st.integers(0, 2**16 - 1)),
        tuple(draw(st.lists(names, min_size=t, max_size=t))),
        np.array(draw(cells), dtype=bool).reshape(t, kappa),
        np.array(draw(cells), dtype=bool).reshape(t, kappa),
        np.array(draw(st.lists(st.booleans(), min_size=t, max_size=t)), dtype=bool),
        draw(st.booleans()),
    )


def same(a: Bundle, b: Bundle) -> bool:
    return (
        (a.team, a.sender, a.period, a.round, a.targets, a.done)
        == (b.team, b.sender, b.period, b.round, b.targets, b.done)
        and a.x.shape == b.x.shape
        and np.array_equal(a.x, b.x)
        and np.array_equal(a.w, b.w)
        and np.array_equal(a.final, b.final)
    )


@settings(deadline=None, max_examples=200)
@given(bundles())
def test_a_bundle_decodes_to_itself(b: Bundle) -> None:
    data = b.encode()
    assert data[:2] == b"rc" and data[2] == VERSION
    assert same(Bundle.decode(data), b)


@settings(deadline=None, max_examples=300)
@given(bundles(), st.data())
def test_a_damaged_bundle_is_refused_or_decodes_to_a_valid_one(
    b: Bundle, data: st.DataObject
) -> None:
    raw = bytearray(b.encode())
    how = data.draw(st.sampled_from(["cut", "flip", "grow"]))
    if how == "cut":
        raw = raw[: data.draw(st.integers(0, len(raw) - 1))]
    elif how == "flip":
        at = data.draw(st.integers(0, len(raw) - 1))
        raw[at] ^= 1 << data.draw(st.integers(0, 7))
    else:
        raw += bytes([data.draw(st.integers(0, 255))])
    try:
        got = Bundle.decode(bytes(raw))
    except MessageError:
        return
    assert got.encode() == bytes(raw)  # what decodes is a bundle that encodes to the same bytes


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        (b"", "shorter than the 14-byte header"),
        (b"xx" + bytes(12), "not a rulec bundle"),
        (b"rc\x03" + bytes(11), "bundle version 3; this runtime reads version 2"),
        (b"rc\x02\x04" + bytes(10), "unknown flags 0x04"),
    ],
)
def test_malformed_bundles_say_why(raw: bytes, message: str) -> None:
    with pytest.raises(MessageError, match=message):
        Bundle.decode(raw)


def test_a_bundle_is_small() -> None:
    b = Bundle("rulec", "A1", 33, 2, ("A2",), np.ones((1, 3), bool), np.ones((1, 3), bool),
               np.ones(1, bool))  # fmt: skip
    assert len(b.encode()) == 14 + 6 + 3 + 3 + 1


# --- in the Monitor, on a simulated swarm -------------------------------------------------------


def test_monitor_agrees_the_same_with_the_protocol_as_at_once_on_a_swarm() -> None:

    from rulec.api import load_monitor
    from rulec.pipeline import load
    from rulec.runtime.links import CachedLinks, RangeLinks
    from rulec.sim.campaign import swarm
    from rulec.sim.monitors import monitors_for
    from rulec.sim.world import World

    ruleset = Path(__file__).resolve().parent.parent / "rulesets" / "planet.rules"
    model, package = load(ruleset), load_monitor(ruleset)
    scenario = swarm(ruleset, model, 60, 3)
    world = World(scenario, model, package)
    team = monitors_for(world, package)
    rng = np.random.default_rng(3)
    compared = 0
    for k in range(3):
        snap = world.step(k)
        obs, _ = team.observe(snap, snap.positions[:, 0], rng, scenario.substeps)
        kn = team.monitor.sense(obs)
        links = CachedLinks(RangeLinks(snap.pose[:, :2], float(scenario.comm_range or np.inf)))
        at_once = team.monitor.agree(kn, links)
        for transport in (InProcessTransport(links), Local(links)):
            by_rounds = team.monitor.agree(kn, links, transport=transport)
            assert np.array_equal(at_once.agreed, by_rounds.agreed)
            assert np.array_equal(at_once.known, by_rounds.known)
            if transport.reliable:
                assert at_once.rounds == by_rounds.rounds
        compared += kn.x.shape[0]
    assert compared > 100  # pairs judged: the swarm is dense enough to mean something


@PROPERTY
@given(teams(), st.data(), st.booleans())
def test_the_monitor_over_the_in_process_transport_agrees_as_the_protocol_run_round_by_round(
    team: Team, data: st.DataObject, bounds: bool
) -> None:
    """Monitor.agree over an InProcessTransport on its links, with the defaults, computes the
    protocol's fixed point at once (no protocol is started): the same agreed and known knowledge
    and rounds as every robot's Protocol run round by round over that transport — some robots
    stations (in no consensus, their own knowledge kept), the rounds' bounds recorded or not.
    Mutants killed: station rows run, a row hearing rows of another target or of observers not
    linked (the link test dropped), the rounds of a target taken from its first row only."""
    from rulec.api import load_monitor
    from rulec.runtime.monitor import Knowledge, Monitor, Observations

    package = load_monitor(Path(__file__).resolve().parent.parent / "rulesets" / "planet.rules")
    stations = data.draw(st.lists(st.booleans(), min_size=team.n, max_size=team.n))
    mon = Monitor(package, record_bounds=bounds)
    for i, name in enumerate(team.ids):
        if i < team.n and stations[i]:
            mon.add_station(name)
        else:
            mon.add(name)
    obs, tgt, x, v = team.rows()
    order = np.lexsort((obs, tgt))
    obs, tgt, x, v = obs[order], tgt[order], x[order], v[order]
    b = obs.size
    observations = Observations(
        0, 0.0, team.ids, obs, tgt, np.zeros((b, 3)), np.zeros((b, 4)), np.zeros(b),
        np.zeros((b, 3)), np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0),
    )  # fmt: skip
    codes = mon._codes(team.ids)
    kn = Knowledge(observations, codes, mon._arrays()[0][codes], x, v, v, x, v)
    links = team.links()
    started = Protocol._starts
    fast = mon.agree(kn, links, transport=InProcessTransport(links))
    assert Protocol._starts == started  # computed at once
    slow = mon.agree(kn, links, transport=InProcessTransport(links), protocol=Protocol(team.kappa))
    assert np.array_equal(fast.agreed, slow.agreed)
    assert np.array_equal(fast.known, slow.known)
    assert fast.rounds == slow.rounds
