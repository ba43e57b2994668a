"""The resilient consensus as a state machine (rulec.runtime.resilient): with f = 0 it is eq. (8)
exactly, and what it refuses it counts. Its properties against an independent reference under
liars are in test_byzantine_properties.py."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.runtime.claims import Claim, SignedClaim
from rulec.runtime.keys import simulation_keys
from rulec.runtime.links import MatrixLinks
from rulec.runtime.protocol import Delivery, InProcessTransport, Messages, Protocol, run_period
from rulec.runtime.resilient import ResilientProtocol


@st.composite
def teams(draw: st.DrawFn) -> tuple[list[str], MatrixLinks, list[int], list[int], list, list]:
    n = draw(st.integers(2, 7))
    k = 3
    adj = np.array(draw(st.lists(st.booleans(), min_size=n * n, max_size=n * n))).reshape(n, n)
    adj = adj | adj.T
    np.fill_diagonal(adj, False)
    truth = np.array(draw(st.lists(st.booleans(), min_size=n * k, max_size=n * k))).reshape(n, k)
    obs, tgt, xs, vs = [], [], [], []
    for j in range(n):
        for i in range(n):
            if i != j and draw(st.booleans()):
                v = np.array(draw(st.lists(st.booleans(), min_size=k, max_size=k)))
                glimpse = np.array(draw(st.lists(st.booleans(), min_size=k, max_size=k)))
                obs.append(i)
                tgt.append(j)
                xs.append(truth[j] & (v | glimpse))
                vs.append(v)
    return [f"R{i}" for i in range(n)], MatrixLinks(adj), obs, tgt, xs, vs


def outcome(p: object) -> tuple[object, ...]:
    o, t, x, known, _ = p.rows()  # type: ignore[attr-defined]
    return o.tolist(), t.tolist(), x.tolist(), known.tolist(), p.rounds()  # type: ignore[attr-defined]


@settings(max_examples=60, deadline=None)
@given(teams(), st.booleans())
def test_with_f_zero_both_variants_are_eq_8(team: tuple, resend: bool) -> None:
    ids, links, obs, tgt, xs, vs = team
    x = np.array(xs, dtype=bool).reshape(-1, 3)
    v = np.array(vs, dtype=bool).reshape(-1, 3)
    ring, roster = simulation_keys(ids, seed=3)
    plain = Protocol(3)
    signed = ResilientProtocol(3, 0, keys=ring, roster=roster, resend=resend)
    unsigned = ResilientProtocol(3, 0, signed=False, resend=resend)
    for p in (plain, signed, unsigned):
        p.start(5, ids, obs, tgt, x, v, ids, links, len(ids))
        run_period(p, InProcessTransport(links))
    assert outcome(signed) == outcome(plain)
    assert outcome(unsigned) == outcome(plain)
    assert not signed.alarms and not unsigned.alarms


def test_refused_claims_are_counted_by_reason() -> None:
    ids = ["A", "B", "T"]
    ring, roster = simulation_keys(ids, seed=1)
    links = MatrixLinks(np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], dtype=bool))
    p = ResilientProtocol(2, 1, keys=ring, roster=roster)
    x = np.zeros((2, 2), dtype=bool)
    p.start(7, ids, [0, 1], [2, 2], x, x, ["B"], links, 3)

    def about_t(**kw: object) -> Claim:
        fields: dict[str, object] = {"team": "rulec", "session": "", "period": 7}
        fields.update(target="T", signer="A", x=(True, False), known=(True, True))
        fields.update(kw)
        return Claim(**fields)  # type: ignore[arg-type]

    other, _ = simulation_keys(["A", "Z"], seed=2)
    claims = (
        SignedClaim(about_t()),  # unsigned
        other.sign(about_t()),  # A's name, another key: forged
        other.sign(about_t(signer="Z")),  # not in the roster
        ring.sign(about_t(period=6)),  # an old period: replayed
        ring.sign(about_t(session="other run")),  # another run: replayed
        ring.sign(about_t()),  # valid
    )
    sent = Messages.empty(ids, 7, 2)
    sent = Messages(ids, 7, np.array([0]), np.array([0]), np.array([False]), np.array([-1]),
                    sent.bundle, sent.target, sent.x, sent.w, sent.final, "rulec",
                    (claims,), ((),))  # fmt: skip
    p.deliver(Delivery(((sent, np.array([0]), np.array([1])),)))
    assert p.counts == {"unsigned": 1, "forged": 1, "unknown signer": 1, "replayed": 2}
    # one valid signer is not enough with f = 1: T's sub-events stay unknown for B
    kn_x, kn = p.rows()[2], p.rows()[3]
    assert not kn.any() and not kn_x.any()


def _one_link() -> tuple[list[str], object, object, MatrixLinks]:
    ids = ["A", "B", "T"]
    ring, roster = simulation_keys(ids, seed=1)
    links = MatrixLinks(np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], dtype=bool))
    return ids, ring, roster, links


def _bundle(ids: list[str], period: int, claims: tuple, proofs: tuple = ()) -> Delivery:
    e = Messages.empty(ids, period, 2)
    sent = Messages(ids, period, np.array([0]), np.array([0]), np.array([False]),
                    np.array([-1]), e.bundle, e.target, e.x, e.w, e.final, "rulec",
                    (claims,), (proofs,))  # fmt: skip
    return Delivery(((sent, np.array([0]), np.array([1])),))


def _claim_of(signer: str, x: tuple[bool, ...], period: int = 7, session: str = "") -> Claim:
    return Claim("rulec", session, period, "T", signer, x, (True, True))


def test_a_robot_never_signs_a_period_twice() -> None:
    ids, ring, roster, links = _one_link()
    p = ResilientProtocol(2, 1, keys=ring, roster=roster)  # type: ignore[arg-type]
    x = np.zeros((2, 2), dtype=bool)
    p.start(7, ids, [0, 1], [2, 2], x, x, ids, links, 3)
    for again in (7, 6):
        try:
            p.start(again, ids, [0, 1], [2, 2], ~x, x, ids, links, 3)
        except ValueError as e:
            assert "never starts a period again" in str(e)
        else:
            raise AssertionError(f"period {again} started again")


def test_a_proof_of_another_run_excludes_nobody() -> None:
    from rulec.runtime.claims import Evidence

    ids, ring, roster, links = _one_link()
    p = ResilientProtocol(2, 1, keys=ring, roster=roster, session="run 2")  # type: ignore[arg-type]
    x = np.zeros((2, 2), dtype=bool)
    p.start(7, ids, [0, 1], [2, 2], x, x, ["B"], links, 3)
    old = Evidence(ring.sign(_claim_of("A", (True, False), session="run 1")),  # type: ignore[attr-defined]
                   ring.sign(_claim_of("A", (False, False), session="run 1")))  # type: ignore[attr-defined]  # fmt: skip
    p.deliver(_bundle(ids, 7, (), (old,)))
    assert not p.excluded["B"] and p.counts == {"false proof": 1}


def test_a_copy_in_another_robots_name_does_not_keep_the_genuine_one_out() -> None:
    ids, ring, roster, links = _one_link()
    p = ResilientProtocol(2, 0, keys=ring, roster=roster)  # type: ignore[arg-type]
    x = np.zeros((2, 2), dtype=bool)
    p.start(7, ids, [0, 1], [2, 2], x, x, ["B"], links, 3)
    p.deliver(_bundle(ids, 7, ()))  # first: an empty bundle in A's name, round 0
    p.deliver(_bundle(ids, 7, (ring.sign(_claim_of("A", (True, False))),)))  # type: ignore[attr-defined]
    assert p.rows()[3].all() and p.rows()[2][0].tolist() == [True, False]
    assert p.counts == {"repeat": 1}


def test_a_flood_of_claims_costs_a_bounded_number_of_checks() -> None:
    ids, ring, roster, links = _one_link()
    p = ResilientProtocol(2, 1, keys=ring, roster=roster)  # type: ignore[arg-type]
    x = np.zeros((2, 2), dtype=bool)
    p.start(7, ids, [0, 1], [2, 2], x, x, ["B"], links, 3)
    before = roster.checked  # type: ignore[attr-defined]
    forged = tuple(SignedClaim(_claim_of("A", (True, False)), bytes([i % 256]) * 64)
                   for i in range(500))  # fmt: skip
    p.deliver(_bundle(ids, 7, forged))
    assert roster.checked - before <= 4 * 3  # type: ignore[attr-defined]
    assert p.counts["too many claims"] == 500 - 12 and p.counts["forged"] == 12
