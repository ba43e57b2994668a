"""The consensus over Zenoh: keys, frames, the transport's drop rules, and a team of robots in
separate sessions agreeing as :func:`rulec.runtime.consensus.logical_consensus` says.

Real Zenoh sessions, peer mode, multicast scouting off, tcp/127.0.0.1 on free ports only; every
session is closed by a ``with`` block, and each test is bounded in sessions and seconds.
"""

from __future__ import annotations

import contextlib
import io
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

zenoh = pytest.importorskip("zenoh")

from rulec.runtime.consensus import logical_consensus  # noqa: E402
from rulec.runtime.frames import (  # noqa: E402
    FrameError,
    observations_frame,
    read_observations,
    read_verdicts,
    rows_of,
    verdicts_frame,
)
from rulec.runtime.links import MatrixLinks, pair_links  # noqa: E402
from rulec.runtime.monitor import Agent, Observations, PeriodVerdicts  # noqa: E402
from rulec.runtime.protocol import Bundle, Protocol, run_period  # noqa: E402
from rulec.runtime.zenoh_transport import (  # noqa: E402
    Endpoints,
    NetworkError,
    ZenohTransport,
    check_chunk,
    config,
    key,
    open_session,
)
from rulec.sim.networked import free_ports  # noqa: E402

TIMEOUT = 5.0  # seconds a test's round may wait; every test ends well before


@contextlib.contextmanager
def sessions(n: int) -> Iterator[list[Any]]:
    """n peers on 127.0.0.1, each connecting to the first (gossip completes the mesh)."""
    ports = free_ports(n)
    eps = [f"tcp/127.0.0.1:{p}" for p in ports]
    with contextlib.ExitStack() as stack:
        out = [
            stack.enter_context(open_session(Endpoints((eps[i],), tuple(eps[:1]) if i else ())))
            for i in range(n)
        ]
        _meshed(out)
        yield out


def _meshed(ss: list[Any], timeout: float = 10.0) -> None:
    """Until every session has a link to every other."""
    end = time.monotonic() + timeout
    while any(len(s.info.peers_zid()) < len(ss) - 1 for s in ss):
        assert time.monotonic() < end, "the sessions did not connect"
        time.sleep(0.02)


def _until_heard(sender: Any, receiver: Any, timeout: float = 10.0) -> None:
    """Until a put of ``sender`` on a probe key reaches a subscriber of ``receiver`` (then
    ``receiver``'s earlier subscriptions are known to ``sender`` too)."""
    got = threading.Event()
    sub = receiver.declare_subscriber("probe/**", lambda s: got.set())
    end = time.monotonic() + timeout
    try:
        while not got.wait(0.02):
            sender.put("probe/x", b"")
            assert time.monotonic() < end, "the probe did not arrive"
    finally:
        sub.undeclare()


# --- keys and configuration --------------------------------------------------------------------


def test_keys_have_one_chunk_per_name() -> None:
    assert key("t", "consensus", 3, "A1", "B2") == "rulec/t/consensus/3/A1/B2"
    assert key("t", "consensus", "*", "*", "B2") == "rulec/t/consensus/*/*/B2"
    assert key("team-1", "verdicts", "uav_7.b") == "rulec/team-1/verdicts/uav_7.b"
    for bad in ("a/b", "a*", "", " x", "$x", "a#b", "a?b", "a b"):
        with pytest.raises(ValueError, match="key chunk"):
            check_chunk(bad, "id")


def test_config_is_a_peer_without_multicast() -> None:
    c = config(Endpoints(("tcp/127.0.0.1:0",), ("tcp/127.0.0.1:1",)))
    assert c.get_json("mode") == '"peer"'
    assert c.get_json("scouting/multicast/enabled") == "false"
    assert c.get_json("listen/endpoints") == '["tcp/127.0.0.1:0"]'
    assert c.get_json("connect/endpoints") == '["tcp/127.0.0.1:1"]'
    with pytest.raises(NetworkError, match="locator"):
        config(Endpoints(("nonsense",)))


# --- frames ------------------------------------------------------------------------------------


@st.composite
def observations(draw: Any) -> Observations:
    n = draw(st.integers(2, 4))
    ids = tuple(f"r{i}" for i in range(n))
    pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
    chosen = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=6))
    b = len(chosen)
    obs = np.array([p[0] for p in chosen], dtype=np.int64)
    tgt = np.array([p[1] for p in chosen], dtype=np.int64)
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    e = int(rng.integers(0, 2 * b + 1)) if b else 0
    return Observations(
        k=draw(st.integers(0, 1000)),
        t=float(draw(st.integers(0, 1000))),
        ids=ids,
        observer=obs,
        target=tgt,
        pose=rng.normal(size=(b, 3)),
        state=rng.normal(size=(b, 2)),
        sigma=rng.random(b),
        observer_pose=rng.normal(size=(b, 3)),
        seen_pair=rng.integers(0, max(b, 1), e) if b else np.zeros(0, dtype=np.int64),
        seen_pose=rng.normal(size=(e, 3)),
        seen_sigma=rng.random(e),
        path=rng.normal(size=(b, 5, 2)),
        wholly=rng.random(b) < 0.3,
        observer_sigma=rng.random(b),
        seen_outside=rng.random(e) < 0.3,
    )


def _same_rows(a: Observations, b: Observations) -> None:
    for name in (
        "observer", "target", "pose", "state", "sigma", "observer_pose", "seen_pair",
        "seen_pose", "seen_sigma", "path", "wholly", "observer_sigma", "seen_outside",
    ):  # fmt: skip
        np.testing.assert_array_equal(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)))
    assert (a.k, a.t, tuple(a.ids), a.substeps, a.finite) == (
        b.k,
        b.t,
        tuple(b.ids),
        b.substeps,
        b.finite,
    )


@settings(max_examples=40, deadline=None)
@given(observations(), st.integers(0, 3))
def test_an_observations_frame_carries_one_robots_rows(obs: Observations, who: int) -> None:
    robot = obs.ids[who % len(obs.ids)]
    agents = {i: Agent("default", {"v": 1.5}, None if i == robot else "Cruise") for i in obs.ids}
    heard = [i for i in obs.ids if i != robot][:2]
    frame = read_observations(observations_frame(robot, obs, heard, agents))
    assert frame.robot == robot and frame.neighbours == tuple(heard)
    assert dict(frame.agents) == agents
    # the oracle: the rows whose observer is the robot, picked one by one
    me = obs.ids.index(robot)
    rows = [r for r in range(len(obs.observer)) if obs.observer[r] == me]
    got = frame.observations
    assert list(got.target) == [obs.target[r] for r in rows]
    for i, r in enumerate(rows):
        seen = [e for e in range(len(obs.seen_pair)) if obs.seen_pair[e] == r]
        mine = [e for e in range(len(got.seen_pair)) if got.seen_pair[e] == i]
        assert len(mine) == len(seen)
        if seen:  # (an empty seen_pose has no columns to keep)
            np.testing.assert_array_equal(got.seen_pose[mine], obs.seen_pose[seen])
        np.testing.assert_array_equal(got.seen_outside[mine], obs.seen_outside[seen])
        np.testing.assert_array_equal(got.path[i], obs.path[r])
    _same_rows(got, rows_of(obs, me))


def _verdicts(b: int, rng: np.random.Generator) -> PeriodVerdicts:
    nm, nr = 3, 4
    return PeriodVerdicts(
        observer=np.zeros(b, dtype=np.int64),
        target=np.arange(1, b + 1, dtype=np.int64),
        verdict=rng.integers(0, 3, b),
        alone=rng.integers(0, 3, b),
        candidates=rng.random((b, nm)) < 0.5,
        distances=np.where(rng.random((b, nm)) < 0.5, rng.random((b, nm)), np.inf),
        agreed=rng.random((b, nr)) < 0.5,
        known=rng.random((b, nr)) < 0.5,
        predicted=rng.normal(size=(b, nm, 5, 2)),
        measured=rng.normal(size=(b, 5, 2)),
        rounds={},
        resolved=rng.random((b, nm)) < 0.5,
        ids=tuple(f"r{i}" for i in range(b + 1)),
        k=7,
        own=rng.random((b, nr)) < 0.5,
        own_exact=rng.random((b, nr)) < 0.5,
        forced=rng.random((b, nm)) < 0.5,
    )


@pytest.mark.parametrize("b", [0, 1, 3])
def test_a_verdicts_frame_round_trip(b: int) -> None:
    v = _verdicts(b, np.random.default_rng(b))
    f = read_verdicts(verdicts_frame("r0", v, {1: 2}, {"own": 3}, 0.25))
    assert (f.robot, dict(f.rounds), dict(f.counts), f.seconds) == ("r0", {1: 2}, {"own": 3}, 0.25)
    for name in (
        "observer", "target", "verdict", "alone", "candidates", "distances", "agreed", "known",
        "predicted", "measured", "resolved", "own", "own_exact", "forced",
    ):  # fmt: skip
        np.testing.assert_array_equal(getattr(f.verdicts, name), getattr(v, name))
    assert (f.verdicts.ids, f.verdicts.k) == (v.ids, v.k)


def test_frames_that_are_not_frames_are_refused() -> None:
    good = verdicts_frame("r0", _verdicts(2, np.random.default_rng(0)), {}, {})
    buf = io.BytesIO()
    np.savez(buf, meta=np.frombuffer(b'{"kind":"verdicts","format":1}', np.uint8),
             observer=np.array([object()], dtype=object))  # fmt: skip
    for bad in (b"", b"garbage", good[: len(good) // 2], buf.getvalue()):
        with pytest.raises(FrameError):
            read_verdicts(bad)
    with pytest.raises(FrameError, match="kind"):
        read_observations(good)


# --- the transport -----------------------------------------------------------------------------


def _bundle(sender: str, period: int, rnd: int, x: list[bool], done: bool = False) -> Bundle:
    row = np.array([x], dtype=bool)
    return Bundle("t", sender, period, rnd, ("c",), row, row, np.array([done]), done)


def _protocol(period: int, ids: tuple[str, ...], robot: str) -> Protocol:
    """Robots a and b, both observing c, linked; this process runs ``robot``."""
    p = Protocol(3, team="t")
    index = {n: i for i, n in enumerate(ids)}
    obs = np.array([index["a"], index["b"]])
    tgt = np.array([index["c"], index["c"]])
    x = np.array([[True, False, False], [False, True, False]])
    p.start(period, ids, obs, tgt, x, np.zeros_like(x), [robot],
            pair_links(ids, [("a", "b")]), team_size=3)  # fmt: skip
    return p


def test_the_transport_drops_own_old_and_malformed_and_holds_the_future() -> None:
    ids = ("a", "b", "c")
    with (
        sessions(2) as (sa, sb),
        ZenohTransport(sa, "t", ["a"], round_timeout=TIMEOUT) as ta,
    ):
        _until_heard(sb, sa)
        p = _protocol(5, ids, "a")

        def put(period: int, sender: str, payload: bytes, receiver: str = "a") -> None:
            sb.put(key("t", "consensus", period, sender, receiver), payload)

        put(4, "b", _bundle("b", 4, 0, [1, 0, 0]).encode())  # old
        put(5, "b", b"\x00not a bundle")  # malformed
        put(5, "b", _bundle("c", 5, 0, [1, 1, 1]).encode())  # the key lies
        put(5, "c", _bundle("c", 5, 0, [1, 1, 1]).encode())  # a does not hear c
        put(5, "b", _bundle("b", 5, 0, [1, 1, 1]).encode(), "c")  # for c, not heard here
        put(5, "a", _bundle("a", 5, 0, [1, 1, 1]).encode())  # names a as its sender
        put(6, "b", _bundle("b", 6, 0, [0, 0, 1]).encode())  # future
        put(5, "b", _bundle("b", 5, 0, [0, 1, 0]).encode())  # now
        t0 = time.monotonic()
        got = ta.exchange(0, p.outgoing(), p).messages()
        assert time.monotonic() - t0 < TIMEOUT  # ended when b was heard, not at the deadline
        assert [(m.ids[int(s)], int(m.period)) for m in got for s in m.sender] == [("b", 5)]
        c = ta.counts
        assert (c["old period"], c["malformed"], c["held"], c["not a neighbour"]) == (1, 2, 1, 1)
        assert c["own"] == 1 and c["bundles put"] == 1  # one put: to b, a's only neighbour
        # the next period: the held bundle is delivered without waiting for anything new
        p6 = _protocol(6, ids, "a")
        t0 = time.monotonic()
        got6 = ta.exchange(0, p6.outgoing(), p6).messages()
        assert time.monotonic() - t0 < 1.0
        assert [int(m.period) for m in got6 for _ in m.sender] == [6]
        np.testing.assert_array_equal(got6[0].x, [[False, False, True]])


def test_late_bundles_are_delivered_and_silence_ends_at_the_deadline() -> None:
    ids = ("a", "b", "c")
    with (
        sessions(2) as (sa, sb),
        ZenohTransport(sa, "t", ["a"], round_timeout=0.3) as ta,
    ):
        _until_heard(sb, sa)
        p = _protocol(0, ids, "a")
        t0 = time.monotonic()
        assert ta.exchange(0, p.outgoing(), p).size == 0  # b says nothing: the deadline
        assert 0.3 <= time.monotonic() - t0 < 3.0
        assert ta.counts["rounds ended at the deadline"] == 1
        p.advance()
        # b's bundle of round 0, late, says it is done: delivered, and it ends the wait for b
        sb.put(key("t", "consensus", 0, "b", "a"), _bundle("b", 0, 0, [0, 1, 0], True).encode())
        got = ta.exchange(1, p.outgoing(), p)
        assert got.size == 1 and ta.counts["late"] == 1
        assert ta.counts["rounds ended at the deadline"] == 1
        p.deliver(got)
        assert p.waiting() == {}


# --- a team agreeing ---------------------------------------------------------------------------


def _team_case(seed: int) -> tuple[tuple[str, ...], Any, Any, Any, Any, Any]:
    rng = np.random.default_rng(seed)
    n, kappa = 6, 5
    ids = tuple(f"r{i}" for i in range(n))
    pairs = [(i, j) for j in range(n) for i in range(n) if i != j and rng.random() < 0.7]
    obs = np.array([p[0] for p in pairs], dtype=np.int64)
    tgt = np.array([p[1] for p in pairs], dtype=np.int64)
    truth = rng.random((n, kappa)) < 0.5
    V = rng.random((obs.size, kappa)) < 0.3
    x = truth[tgt] & (V | (rng.random((obs.size, kappa)) < 0.2))
    A = np.triu(rng.random((n, n)) < 0.45, 1)
    return ids, obs, tgt, x, V, A | A.T


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_team_over_zenoh_agrees_as_logical_consensus(seed: int) -> None:
    ids, obs, tgt, x, V, A = _team_case(seed)
    kappa, n = x.shape[1], len(ids)
    # five processes' worth of sessions; the last runs two robots (one transport, one batch)
    groups = [[ids[0]], [ids[1]], [ids[2]], [ids[3]], [ids[4], ids[5]]]
    results: dict[str, tuple[Any, ...]] = {}
    deadlines: dict[str, int] = {}
    errors: list[BaseException] = []
    with sessions(len(groups)) as ss:
        for s in ss[1:]:
            _until_heard(s, ss[0])
            _until_heard(ss[0], s)

        def run(s: Any, robots: list[str]) -> None:
            try:
                with ZenohTransport(s, "t", robots, round_timeout=TIMEOUT) as tr:
                    time.sleep(0.2)  # every transport's subscriber is declared by then
                    p = Protocol(kappa, team="t")
                    p.start(3, ids, obs, tgt, x, V, robots, MatrixLinks(A), team_size=n)
                    run_period(p, tr)
                    for r in robots:
                        results[r] = p.rows()
                    deadlines[robots[0]] = tr.counts.get("rounds ended at the deadline", 0)
                    time.sleep(0.3)  # the last done bundles leave before the subscriber goes
            except BaseException as e:
                errors.append(e)

        threads = [
            threading.Thread(target=run, args=(s, g)) for s, g in zip(ss, groups, strict=True)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
    assert not errors, errors
    assert set(deadlines.values()) == {0}  # nobody waited in vain on a network without loss
    for j in range(n):
        rows = np.flatnonzero(tgt == j)
        members = obs[rows]
        want = logical_consensus(x[rows], V[rows], A[np.ix_(members, members)])
        for slot, i in enumerate(members):
            o, t, xs, known, _ = results[ids[i]]
            r = int(np.flatnonzero((o == i) & (t == j))[0])
            np.testing.assert_array_equal(xs[r], want.x[slot])
            np.testing.assert_array_equal(known[r], want.known[slot])


def test_a_robot_without_neighbours_drops_what_it_overhears() -> None:
    """Over Zenoh a robot hears every robot of its team; without a link in the period, each
    bundle is `not a neighbour` (and nothing else happens)."""
    ids = ("a", "b", "c")
    alone = Protocol(3, team="t")
    x = np.array([[True, False, False]])
    alone.start(0, ids, np.array([0]), np.array([2]), x, np.zeros_like(x), ["a"], None, 3)
    other = _protocol(0, ids, "b")
    sent = other.outgoing()
    alone.deliver(sent.copies(np.arange(sent.size), np.zeros(sent.size, dtype=np.int64)))
    assert alone.counts["not a neighbour"] == sent.size == 1
    np.testing.assert_array_equal(alone.rows()[2], x)


def test_the_protocol_names_each_robots_neighbours() -> None:
    ids = ("a", "b", "c", "d")
    p = Protocol(1, team="t")
    x = np.zeros((2, 1), dtype=bool)
    links = pair_links(ids, [("a", "b"), ("b", "c"), ("c", "d")])
    p.start(0, ids, np.array([1, 2]), np.array([0, 3]), x, x, ["b", "c"], links, 4)
    assert p.neighbours() == {"b": frozenset("ac"), "c": frozenset("bd")}


def test_with_a_fault_plan_a_robot_waits_for_each_copy_whatever_its_fate() -> None:
    """Every copy lost by the plan: the robot still waits for b's copy of each round (b sends
    while a has not decided), even after a lost copy in which b said it was done."""
    from rulec.runtime.faults import FaultPlan

    ids = ("a", "b", "c")
    with (
        sessions(2) as (sa, sb),
        ZenohTransport(sa, "t", ["a"], round_timeout=TIMEOUT, plan=FaultPlan(loss=1.0)) as ta,
    ):
        _until_heard(sb, sa)
        p = _protocol(0, ids, "a")
        done0 = _bundle("b", 0, 0, [0, 1, 0], True).encode()
        sb.put(key("t", "consensus", 0, "b", "a"), done0)
        assert ta.exchange(0, p.outgoing(), p).size == 0  # lost
        p.advance()
        later = threading.Timer(
            0.3,
            lambda: sb.put(
                key("t", "consensus", 0, "b", "a"), _bundle("b", 0, 1, [0, 1, 0], True).encode()
            ),
        )
        later.start()
        t0 = time.monotonic()
        try:
            assert ta.exchange(1, p.outgoing(), p).size == 0
        finally:
            later.join()
        assert time.monotonic() - t0 >= 0.25  # it waited for b's copy of round 1
        assert ta.counts["lost by the plan"] == 2
        assert "rounds ended at the deadline" not in ta.counts


def test_hostile_keys_and_floods_neither_crash_nor_outlast_the_deadline() -> None:
    ids = ("a", "b", "c")
    ticks = [0.0]

    def clock() -> float:  # every look at the clock costs a tenth of a second
        ticks[0] += 0.1
        return ticks[0]

    with (
        sessions(2) as (sa, sb),
        ZenohTransport(sa, "t", ["a"], round_timeout=1.0, clock=clock) as ta,
    ):
        _until_heard(sb, sa)
        p = _protocol(5, ids, "a")
        junk = _bundle("b", 5, 0, [1, 0, 0]).encode()
        sb.put("rulec/t/consensus/\u00b2/b/a", junk)  # a digit that int() refuses
        sb.put("rulec/t/consensus/" + "9" * 5000 + "/b/a", junk)  # past int()'s digit limit
        sb.put(key("t", "consensus", 9, "b", "a"), junk)  # far in the future: not held
        for _ in range(300):
            sb.put(key("t", "consensus", 4, "b", "a"), junk)  # a flood of an old period
        time.sleep(0.5)  # let the samples arrive before the round begins
        ta.exchange(0, p.outgoing(), p)
        c = ta.counts
        assert c["malformed"] == 2 and c["future period"] == 1
        assert ticks[0] <= 1.0 + 0.1 * 4  # the round ended at its deadline despite the flood
        assert c["rounds ended at the deadline"] == 1
