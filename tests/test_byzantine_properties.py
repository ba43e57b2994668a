"""Properties of the resilient consensus on random cases, against the reference in
tests/byzantine_oracle.py (written from the specification, not from rulec.runtime.resilient).

Random cases: a few robots, one target, its members linked by a random spanning tree plus extra
links (some through non-members and the target), κ sub-events with a random truth s, each
member's view of each sub-event whole, partial (measuring some of the 1s) or none; up to f liars
among the members (1 to f + 2 where the implementation is compared with the reference), each
with a strategy; a random set of lost copies. The implementation runs the correct robots only:
its transport (:class:`CaseTransport`) plays the liars as the reference does.

Mutants of rulec/runtime/resilient.py (each a one-line edit, reverted) and the tests that kill
them: certificates of f signers instead of f + 1 — every_accepted_bit, resolves_by_its_bound,
f0 eq8, equals_the_reference, both verdict tests; the target counted as a signer —
every_accepted_bit, equals_the_reference; the target counted as a reporter (unsigned) —
equals_the_reference; signatures not checked, a replayed period accepted, proofs not checked —
only_equivocating_liars_are_excluded, equals_the_reference; a second, different claim of a
signer ignored (no exclusion) — equals_the_reference, proof_is_forwarded, proven_later; an
excluded signer still counted — equals_the_reference, proven_later; a certificate overriding
the own value — equals_the_reference; a neighbour that contradicts itself still counted
(unsigned) — equals_the_reference; a conflict accepted as 0 — equals_the_reference; claims
never resent — resending_recovers_a_lost_claim.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from byzantine_oracle import (
    PERIOD,
    SESSION,
    STRATEGIES,
    TEAM,
    UNSIGNED_STRATEGIES,
    Case,
    Outcome,
    Value,
    diameter_among,
    knowledge,
    run_signed,
    run_unsigned,
    signed_bound,
    signed_lie,
    symmetric,
    unsigned_bound,
    unsigned_lie,
)
from byzantine_oracle import Claim as OracleClaim
from byzantine_oracle import Evidence as OracleEvidence
from byzantine_oracle import Row as OracleRow
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec.api import load_monitor
from rulec.runtime.claims import Claim, Evidence, SignedClaim
from rulec.runtime.consensus import BoolArray, logical_consensus
from rulec.runtime.faults import FaultPlan, LossyTransport
from rulec.runtime.keys import Keyring, Roster, simulation_keys
from rulec.runtime.links import CachedLinks, MatrixLinks
from rulec.runtime.monitor import Knowledge, Monitor, PeriodVerdicts
from rulec.runtime.protocol import (
    ConsensusRounds,
    Delivery,
    InProcessTransport,
    Int,
    Messages,
    Transport,
    run_period,
)
from rulec.runtime.resilient import ResilientProtocol
from rulec.runtime.verify import UNCERTAIN
from rulec.sim.comm import adjacency, comm_graph
from rulec.sim.monitors import monitors_for
from rulec.sim.scenario import Scenario, load_scenario
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
ORACLE = settings(
    deadline=None, max_examples=50, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)

Run = Callable[[Case], Outcome]


# --- random cases -------------------------------------------------------------------------------


@st.composite
def cases(
    draw: st.DrawFn,
    *,
    signed: bool = True,
    liars: bool = True,
    loss: bool = True,
    f: int | None = None,
    beyond: bool = False,
    least: int = 0,
) -> Case:
    """A random case (see the module's docstring); ``beyond``: up to f + 2 liars (outside the
    guarantee), else up to f; ``least``: at least that many liars where there can be."""
    n = draw(st.integers(3, 8))
    target = draw(st.integers(0, n - 1))
    others = [r for r in range(n) if r != target]
    members = draw(st.lists(st.sampled_from(others), min_size=2, unique=True))
    edges = []
    order = draw(st.permutations(members))
    for i in range(1, len(order)):  # a spanning tree of the members
        edges.append((order[i], order[draw(st.integers(0, i - 1))]))
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    edges += draw(st.lists(st.sampled_from(pairs), max_size=n))
    kappa = draw(st.integers(1, 3))
    truth = tuple(draw(st.lists(st.booleans(), min_size=kappa, max_size=kappa)))
    x0, exact = {}, {}
    for m in members:
        views = draw(st.lists(st.sampled_from(("whole", "partial", "none")), min_size=kappa,
                              max_size=kappa))  # fmt: skip
        ones = draw(st.lists(st.booleans(), min_size=kappa, max_size=kappa))
        x0[m], exact[m] = knowledge(truth, views, ones)
    f = draw(st.integers(0, 2)) if f is None else f
    most = f + 2 if beyond else f
    fewest = min(least, most, len(members))
    liar_set = (
        draw(st.lists(st.sampled_from(members), min_size=fewest, max_size=most, unique=True))
        if liars
        else []
    )
    kinds = STRATEGIES if signed else UNSIGNED_STRATEGIES
    lying = {m: draw(st.sampled_from(kinds)) for m in liar_set}
    rounds = n
    lost: frozenset[tuple[int, int, int]] = frozenset()
    resend = False
    if loss and draw(st.booleans()):
        copies = [(t, a, b) for t in range(rounds) for a, b in pairs + [(b, a) for a, b in pairs]]
        lost = frozenset(draw(st.lists(st.sampled_from(copies), max_size=3 * n)))
        resend = draw(st.booleans())
    return Case(n, target, frozenset(members), symmetric(n, edges), x0, exact, truth, f,
                lying, lost, rounds, resend, draw(st.booleans()), beyond)  # fmt: skip


def _sound(case: Case, out: Outcome) -> None:
    """Every value any correct member accepted, after any round, is the truth."""
    for t, accepted in enumerate(out.history):
        for r, row in accepted.items():
            for sub, v in enumerate(row):
                assert v is None or v == case.truth[sub], (t, r, sub)


def _live(case: Case, out: Outcome, bound: Callable[[Case, int, int], float]) -> None:
    """Every correct member resolves every sub-event by its bound t*(r, l)."""
    for r in case.correct:
        for sub in range(case.kappa):
            t_star = bound(case, r, sub)
            if t_star != float("inf"):
                got = out.resolved_at(r, sub)
                assert got is not None and got <= t_star, (r, sub, got, t_star)


# --- the reference on its own -------------------------------------------------------------------


@ORACLE
@given(cases(signed=True))
def test_reference_signed_never_accepts_a_false_bit(case: Case) -> None:
    out = run_signed(case)
    _sound(case, out)
    equivocators = {m for m, s in case.liars.items() if s == "equivocate"}
    assert all(ex <= equivocators for ex in out.excluded.values())


@ORACLE
@given(cases(signed=False))
def test_reference_unsigned_never_accepts_a_false_bit(case: Case) -> None:
    out = run_unsigned(case)
    _sound(case, out)
    equivocators = {m for m, s in case.liars.items() if s == "equivocate"}
    assert all(ex <= equivocators for ex in out.excluded.values())


@ORACLE
@given(st.data())
def test_reference_meets_its_liveness_bounds_over_a_reliable_network(data: st.DataObject) -> None:
    for run, bound, signed in ((run_signed, signed_bound, True),
                               (run_unsigned, unsigned_bound, False)):  # fmt: skip
        case = data.draw(cases(signed=signed, loss=False))
        _live(case, run(case), bound)


@ORACLE
@given(cases(signed=True, loss=False))
def test_reference_is_exact_within_the_diameter_of_the_correct_members(case: Case) -> None:
    """If the correct members are connected and each sub-event is known by f+1 of them, every
    correct member is exact within diam(G_C) rounds (signed)."""
    diam = diameter_among(case.adjacency, case.correct)
    enough = all(
        sum(case.known(c)[sub] for c in case.correct) >= case.f + 1 for sub in range(case.kappa)
    )
    out = run_signed(case)
    if diam != float("inf") and enough:
        assert int(diam) < len(out.history)
        assert all(None not in row for row in out.history[int(diam)].values())


@ORACLE
@given(cases(liars=False, loss=False, f=0))
def test_reference_at_f0_is_eq8(case: Case) -> None:
    members = sorted(case.members)
    a = np.array([[b in case.adjacency[m] for b in members] for m in members], dtype=bool)
    ref = logical_consensus([case.x0[m] for m in members], [case.exact[m] for m in members], a)
    for run in (run_signed, run_unsigned):
        out = run(case)
        for i, m in enumerate(members):
            assert tuple(v == 1 for v in out.accepted[m]) == tuple(ref.x[i])
            assert tuple(v is not None for v in out.accepted[m]) == tuple(ref.known[i])
        assert out.rounds() == int(ref.rounds)


# --- the implementation driven on a case --------------------------------------------------------


def _name(i: int) -> str:
    return f"R{i}"


class CaseTransport:
    """In process over the case's links, with its losses, its liars' bundles replaced by what
    their strategy sends (the reference's: tests/byzantine_oracle.py) and the target lying if
    it does. A liar's relays are those of the reference: every distinct valid claim of another
    signer delivered to it, once in the next round (every round with ``resend``)."""

    def __init__(self, case: Case, links: MatrixLinks, ring: Keyring, roster: Roster,
                 signed: bool) -> None:  # fmt: skip
        self.case, self.ring, self.roster, self.signed = case, ring, roster, signed
        self.inner = InProcessTransport(links)
        self.reliable = not case.lost
        self.ids = tuple(_name(i) for i in range(case.n))
        self.heard: dict[int, list[SignedClaim]] = {u: [] for u in case.liars}
        self.fresh: dict[int, list[SignedClaim]] = {u: [] for u in case.liars}

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        case = self.case
        liars = set(case.liars) | ({case.target} if case.target_lies else set())
        copies: list[tuple[int, int, Messages, int]] = []  # (sender, receiver, batch, bundle)
        for sent, index, receiver in self.inner.exchange(round, outgoing, protocol).parts:
            for b, q in zip(index.tolist(), receiver.tolist(), strict=True):
                u = int(sent.sender[b])
                if u not in liars and (round, u, q) not in case.lost:
                    copies.append((u, q, sent, b))
        for u in sorted(liars):
            held = self.heard.get(u, []) if case.resend else self.fresh.get(u, [])
            for q in sorted(case.adjacency[u]):
                if (round, u, q) not in case.lost:
                    lie = self._lie(u, q, round, tuple(held))
                    if lie is not None:
                        copies.append((u, q, lie, 0))
        copies.sort(key=lambda c: (c[0], c[1]))  # in sender order, as the reference
        parts = [(sent, np.array([b]), np.array([q])) for _, q, sent, b in copies]
        self._hear(parts)  # the liars hear what reaches them; the protocol does not run them
        return Delivery(tuple(p for p in parts if int(p[2][0]) not in liars))

    def _hear(self, parts: list[tuple[Messages, Int, Int]]) -> None:
        """What the liars heard this round: the valid claims of others, each once."""
        fresh: dict[int, list[SignedClaim]] = {u: [] for u in self.case.liars}
        for sent, index, receiver in parts:
            for b, q in zip(index.tolist(), receiver.tolist(), strict=True):
                if q not in fresh:
                    continue
                for c in sent.signed(b)[0]:
                    slot = (c.claim.team, c.claim.session, c.claim.period, c.claim.target)
                    valid = self.roster.check(c) is None and c.claim.signer != _name(q)
                    ours = slot == (TEAM, SESSION, PERIOD, _name(self.case.target))
                    if valid and ours and c not in self.heard[q]:
                        self.heard[q].append(c)
                        fresh[q].append(c)
        self.fresh = fresh

    def _lie(self, u: int, q: int, t: int, relays: tuple[SignedClaim, ...]) -> Messages | None:
        case = self.case
        if u != case.target and case.liars[u] == "drop":
            return None
        if self.signed:
            items = signed_lie(case, u, q, t) if u != case.target else [
                OracleClaim(TEAM, SESSION, PERIOD, u, u, (True,) * case.kappa,
                            (True,) * case.kappa)]  # fmt: skip
            claims = tuple(self._sign(c) for c in items if isinstance(c, OracleClaim))
            proofs = tuple(
                Evidence(self._sign(e.first), self._sign(e.second))
                for e in items
                if isinstance(e, OracleEvidence)
            )
            return self._bundle(u, t, PERIOD, claims + relays, None, proofs)
        row = unsigned_lie(case, u, q, t) if u != case.target else OracleRow(
            (True,) * case.kappa, (True,) * case.kappa)  # fmt: skip
        assert row is not None
        return self._bundle(u, t, row.period, (), row)

    def _sign(self, c: OracleClaim) -> SignedClaim:
        """A reference claim → a real one: signed by its signer's key if valid, with a wrong
        signature if forged, unsigned, or by an unknown signer's own key."""
        names = self.ids
        signer = names[c.signer] if c.signer < self.case.n else "stranger"
        claim = Claim(c.team, c.session, c.period, names[c.target], signer, c.x, c.known)
        if c.sig == "none":
            return SignedClaim(claim)
        if c.sig == "forged":
            return SignedClaim(claim, bytes(64))
        if signer == "stranger":
            return STRANGER.sign(claim)
        return self.ring.sign(claim)

    def _bundle(
        self,
        u: int,
        t: int,
        period: int,
        claims: tuple[SignedClaim, ...],
        row: OracleRow | None,
        proofs: tuple[Evidence, ...] = (),
    ) -> Messages:
        kappa = self.case.kappa
        rows = 0 if row is None else 1
        x = np.array([row.x] if row else np.zeros((0, kappa)), dtype=bool).reshape(rows, kappa)
        w = np.array([row.w] if row else np.zeros((0, kappa)), dtype=bool).reshape(rows, kappa)
        return Messages(self.ids, period, np.array([u]), np.array([t]), np.array([False]),
                        np.array([-1]), np.zeros(rows, dtype=np.int64),
                        np.full(rows, self.case.target, dtype=np.int64), x, w,
                        np.zeros(rows, dtype=bool), TEAM, (claims,), (proofs,))  # fmt: skip


STRANGER = simulation_keys(["stranger"], seed=99)[0]


Key = tuple[str, int | None, frozenset[int]]


@dataclass
class Implemented:
    """What the implementation decided for the correct members of a case: ``accepted`` at the
    end and ``history`` (round count → accepted, read through ``rows()`` before each exchange),
    ``alarms`` as (kind, subevent or None, signers), ``excluded``, and the protocol itself."""

    accepted: dict[int, tuple[Value, ...]]
    history: list[dict[int, tuple[Value, ...]]]
    alarms: dict[int, set[Key]]
    excluded: dict[int, frozenset[int]]
    protocol: ResilientProtocol

    def resolved_at(self, r: int, sub: int) -> int | None:
        """As Outcome.resolved_at: the round count from which r knows ``sub`` to the end."""
        if self.accepted[r][sub] is None:
            return None
        t = len(self.history) - 1
        while t > 0 and self.history[t - 1][r][sub] is not None:
            t -= 1
        return t


class Recording(CaseTransport):
    """A CaseTransport that reads the correct members' rows before every exchange."""

    def __init__(self, *args: object) -> None:
        super().__init__(*args)  # type: ignore[arg-type]
        self.history: list[dict[int, tuple[Value, ...]]] = []

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        assert round == len(self.history)
        self.history.append(_accepted(self.case, protocol))
        return super().exchange(round, outgoing, protocol)


def _accepted(case: Case, protocol: ConsensusRounds) -> dict[int, tuple[Value, ...]]:
    obs, _, xs, known, _ = protocol.rows()
    return {
        int(o): tuple(int(b) if k else None for b, k in zip(xr, kr, strict=True))
        for o, xr, kr in zip(obs.tolist(), xs, known, strict=True)
        if int(o) in case.correct
    }


def run_implementation(case: Case, *, signed: bool) -> Implemented:
    """The case through ResilientProtocol (every robot in this process), for at most
    ``case.run_rounds`` rounds."""
    ids = [_name(i) for i in range(case.n)]
    a = np.array([[b in case.adjacency[r] for b in range(case.n)] for r in range(case.n)])
    links = MatrixLinks(a)
    ring, roster = simulation_keys(ids, seed=11, team=TEAM)
    members = sorted(case.members)
    p = ResilientProtocol(case.kappa, case.f, signed=signed, keys=ring, roster=roster, team=TEAM,
                          session=SESSION, max_rounds=case.run_rounds,
                          resend=case.resend)  # fmt: skip
    x = np.array([case.x0[m] for m in members], dtype=bool).reshape(len(members), case.kappa)
    v = np.array([case.exact[m] for m in members], dtype=bool).reshape(len(members), case.kappa)
    lying = set(case.liars) | ({case.target} if case.target_lies else set())
    here = [name for i, name in enumerate(ids) if i not in lying]  # the transport plays liars
    p.start(PERIOD, ids, members, [case.target] * len(members), x, v, here, links, case.n)
    transport = Recording(case, links, ring, roster, signed)
    run_period(p, transport)
    accepted = _accepted(case, p)
    index = {name: i for i, name in enumerate(ids)}
    alarms: dict[int, set[Key]] = {r: set() for r in case.correct}
    for al in p.alarms:
        r = index[al.robot]
        if r in case.correct:
            sub = None if al.kind == "equivocation" else al.subevent
            alarms[r].add((al.kind, sub, frozenset(index[s] for s in al.signers)))
    excluded = {
        r: frozenset(index[s] for s in p.excluded.get(_name(r), frozenset())) for r in case.correct
    }
    return Implemented(accepted, [*transport.history, accepted], alarms, excluded, p)


KINDS = {"equivocation": "equivocation", "conflict": "conflict", "contradiction": "contradicts own"}
REFUSALS = ("unsigned", "unknown signer", "forged", "replayed", "false proof", "old period",
            "contradicting reports")  # fmt: skip
"""The counts the specification names (the reference counts these only)."""


def _alarms(alarms: dict[int, set[Key]]) -> dict[int, set[Key]]:
    """Alarms as compared: the signers of an equivocation; of the others, kind and sub-event
    (the implementation names no signers there)."""
    return {
        r: {(k, sub, who if k == "equivocation" else frozenset()) for k, sub, who in al}
        for r, al in alarms.items()
    }


def _oracle_alarms(out: Outcome) -> dict[int, set[Key]]:
    return _alarms({r: {(KINDS[a.kind], a.subevent, a.signers) for a in al}
                    for r, al in out.alarms.items()})  # fmt: skip


def _both(case: Case, signed: bool) -> tuple[Implemented, Outcome]:
    """The implementation, then the reference for as many rounds as the implementation ran
    (over a reliable transport it stops at the first round that changes nothing)."""
    imp = run_implementation(case, signed=signed)
    assert imp.protocol.round <= case.run_rounds
    run = run_signed if signed else run_unsigned
    return imp, run(replace(case, rounds=imp.protocol.round))


def _equivocators(case: Case) -> set[int]:
    return {m for m, s in case.liars.items() if s == "equivocate"}


# --- the implementation's properties ------------------------------------------------------------

IMPLEMENTATION = settings(
    deadline=None, max_examples=100, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


@pytest.mark.parametrize("signed", [True, False])
@IMPLEMENTATION
@given(data=st.data())
def test_every_accepted_bit_is_true_under_at_most_f_liars_and_any_loss(
    signed: bool, data: st.DataObject
) -> None:
    case = data.draw(cases(signed=signed, least=1))
    imp = run_implementation(case, signed=signed)
    for t, accepted in enumerate(imp.history):
        for r, row in accepted.items():
            for sub, v in enumerate(row):
                assert v is None or v == case.truth[sub], (t, r, sub)
    # the own knowledge is never overridden
    for r, row in imp.accepted.items():
        assert all(row[sub] == own for sub, own in enumerate(case.own(r)) if own is not None)


@IMPLEMENTATION
@given(st.booleans(), st.data())
def test_every_sub_event_resolves_by_its_bound_over_a_reliable_transport(
    signed: bool, data: st.DataObject
) -> None:
    case = data.draw(cases(signed=signed, loss=False))
    imp = run_implementation(case, signed=signed)
    bound = signed_bound if signed else unsigned_bound
    for r in case.correct:
        for sub in range(case.kappa):
            t_star = bound(case, r, sub)
            if t_star != float("inf"):
                got = imp.resolved_at(r, sub)
                assert got is not None and got <= t_star, (r, sub, got, t_star)
    diam = diameter_among(case.adjacency, case.correct)
    enough = all(
        sum(case.known(c)[sub] for c in case.correct) >= case.f + 1 for sub in range(case.kappa)
    )
    if signed and enough and diam != float("inf"):
        assert int(diam) < len(imp.history)
        assert all(None not in row for row in imp.history[int(diam)].values())


@IMPLEMENTATION
@given(cases(signed=True, beyond=True, least=1))
def test_only_equivocating_liars_are_excluded_and_by_a_proof(case: Case) -> None:
    """Even with more than f liars: a correct robot excludes only signers that signed two
    claims, and raises an equivocation alarm naming exactly them."""
    imp = run_implementation(case, signed=True)
    for r in case.correct:
        assert imp.excluded[r] <= _equivocators(case)
        named = {who for k, _, who in imp.alarms[r] if k == "equivocation"}
        assert named == {frozenset({s}) for s in imp.excluded[r]}


@IMPLEMENTATION
@given(st.booleans(), st.booleans(), cases(liars=False, loss=False, f=0))
def test_with_f0_and_no_liars_it_is_eq8_with_coverage(
    signed: bool, resend: bool, case: Case
) -> None:
    case = replace(case, resend=resend, target_lies=False)
    members = sorted(case.members)
    a = np.array([[b in case.adjacency[m] for b in members] for m in members], dtype=bool)
    ref = logical_consensus([case.x0[m] for m in members], [case.exact[m] for m in members], a)
    imp = run_implementation(case, signed=signed)
    for i, m in enumerate(members):
        assert tuple(v == 1 for v in imp.accepted[m]) == tuple(ref.x[i])
        assert tuple(v is not None for v in imp.accepted[m]) == tuple(ref.known[i])
    assert imp.protocol.rounds() == {case.target: int(ref.rounds)}
    assert not imp.protocol.alarms


@pytest.mark.parametrize("signed", [True, False])
@settings(deadline=None, max_examples=200, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
@given(data=st.data())
def test_the_implementation_equals_the_reference(signed: bool, data: st.DataObject) -> None:
    """Accepted vectors after every round, alarms, exclusions and refusals by reason, on random
    cases with 1 to f + 2 liars (beyond the guarantee too: conflicts, contradictions)."""
    case = data.draw(cases(signed=signed, beyond=True, least=1))
    imp, out = _both(case, signed)
    assert imp.history == out.history
    assert _alarms(imp.alarms) == _oracle_alarms(out)
    if signed:
        assert imp.excluded == out.excluded
    counts = {k: v for k, v in imp.protocol.counts.items() if k in REFUSALS}
    assert counts == out.counts


def test_a_proof_is_forwarded_in_a_round_in_which_no_claim_is_sent() -> None:
    """Liar 3 equivocates to 4 and 5; 0 finds the proof in round 2 and sends it to 4 in round
    3, and 4 forwards it to 7 in round 4, a round in which nobody has a claim left to send.
    (A bundle with proofs but no claims was once sent bare: 7 never excluded 3.)"""
    adjacency = symmetric(8, [(0, 1), (0, 4), (1, 5), (3, 4), (3, 5), (3, 6), (4, 7)])
    members = (0, 1, 3, 4, 5, 6, 7)
    zero, one = (False,) * 3, (True,) * 3
    case = Case(8, 2, frozenset(members), adjacency, dict.fromkeys(members, zero),
                dict.fromkeys(members, one), zero, 1, {3: "equivocate"})  # fmt: skip
    imp, out = _both(case, True)
    assert out.excluded[7] == imp.excluded[7] == frozenset({3})
    assert imp.excluded == out.excluded


# --- verdicts through rulec.Monitor ---------------------------------------------------------------


class TeamLiars:
    """In process over a team's links, the liars' bundles replaced: their own claims (signed)
    or rows (unsigned) about every target by the lies of their strategy about the target's true
    sub-events ``truth`` (N, κ); what a liar relays of others' claims is left as it is. Over
    ``inner`` (default: every copy delivered), which may lose copies."""

    def __init__(self, links: CachedLinks, liars: dict[str, str], truth: BoolArray,
                 ring: Keyring, signed: bool, inner: Transport | None = None) -> None:  # fmt: skip
        self.inner = InProcessTransport(links) if inner is None else inner
        self.reliable = self.inner.reliable
        self.liars, self.truth, self.ring, self.signed = liars, truth, ring, signed

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        parts = []
        for sent, index, receiver in self.inner.exchange(round, outgoing, protocol).parts:
            names = [sent.ids[int(sent.sender[b])] for b in index.tolist()]
            honest = [c for c, u in enumerate(names) if u not in self.liars]
            parts.append((sent, index[honest], receiver[honest]))
            for c, u in enumerate(names):
                if u in self.liars and self.liars[u] != "drop":
                    b, q = int(index[c]), int(receiver[c])
                    parts.append((self._lie(sent, b, q, round), np.array([0]), np.array([q])))
        return Delivery(tuple(parts))

    def _lie(self, sent: Messages, b: int, q: int, t: int) -> Messages:
        one = sent.take(np.array([b]), np.array([-1]))
        u, how = sent.ids[int(sent.sender[b])], self.liars[sent.ids[int(sent.sender[b])]]
        flip = (q + t) % 2 == 0 if how == "equivocate" else True
        if not self.signed:
            s = self.truth[one.target]
            x = {"always-1": np.ones_like(s), "always-0": np.zeros_like(s),
                 "false-coverage": one.x}.get(how, ~s if flip else s)  # fmt: skip
            period = _other(one.period) if how == "replay" else one.period
            return replace(one, x=x, w=np.ones_like(one.w), period=period)
        claims, _ = one.signed(0)
        lies: list[SignedClaim] = []
        for c in claims:
            if c.claim.signer != u:
                lies.append(c)  # a relay
                continue
            lies += self._claims(c.claim, sent.ids, how, flip)
        return replace(one, claims=(tuple(lies),), evidence=((),))

    def _claims(self, c: Claim, ids: tuple[str, ...], how: str, flip: bool) -> list[SignedClaim]:
        s = tuple(bool(b) for b in self.truth[ids.index(c.target)])
        every = (True,) * len(s)
        wrong = tuple(not b for b in s)
        told = {"always-1": every, "always-0": (False,) * len(s), "false-coverage": c.x}
        lie = replace(c, x=told.get(how, wrong if flip else s), known=every)
        if how == "replay":
            return [self.ring.sign(c), self.ring.sign(replace(lie, period=_other(c.period)))]
        if how == "forge":
            others = [replace(lie, signer=o) for o in ids if o not in (c.signer, c.target)]
            return [self.ring.sign(c), *(SignedClaim(o, bytes(64)) for o in others)]
        return [self.ring.sign(lie)]


def _other(period: int) -> int:
    """A period to replay from: the one before, or in period 0 the one after."""
    return period - 1 if period else period + 1


NAMES = ("example1_consensus", "example1_relay", "example1_hidden_cause", "example1_stuck")
_LOADED: dict[str, tuple[Scenario, Any]] = {}


def _load(name: str) -> tuple[Scenario, Any]:
    if name not in _LOADED:
        _LOADED[name] = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    return _LOADED[name]


def _judge(m: Monitor, kn: Knowledge, measured: Any) -> PeriodVerdicts:
    cand = m.candidates(kn)
    return m.judge(cand, m.predict(cand), measured)


def _periods(name: str, periods: int) -> Iterator[tuple[Monitor, Knowledge, CachedLinks, Any, Any]]:
    """The periods of a scenario (noise 0): the monitor, its own knowledge, the links, the
    targets' true sub-events per row and their measured paths."""
    base, model = _load(name)
    scenario = replace(base, noise=0.0)
    pkg = load_monitor(scenario.ruleset)
    world = World(scenario, model, pkg)
    mons = monitors_for(world, pkg)
    rng = np.random.default_rng(scenario.seed)
    for k in range(periods):
        snap = world.step(k)
        g = comm_graph(scenario.names, snap.pose[:, :2], scenario.comm_range, scenario.links)
        links = CachedLinks(MatrixLinks(adjacency(g, scenario.names)))
        obs, noise = mons.observe(snap, snap.positions[:, 0], rng, scenario.substeps)
        tgt = np.asarray(obs.target)
        yield (mons.monitor, mons.monitor.sense(obs), links,
               np.asarray(snap.subevents, dtype=bool), snap.positions[tgt] + noise)  # fmt: skip


def _resilient(
    kn: Knowledge, f: int, signed: bool, ring: Keyring, roster: Roster, resend: bool = False
) -> Any:
    return ResilientProtocol(int(kn.x.shape[1]), f, signed=signed, keys=ring, roster=roster,
                             resend=resend)  # fmt: skip


@settings(deadline=None, max_examples=15, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
@given(st.data())
def test_liars_only_ever_turn_a_verdict_into_uncertain(data: st.DataObject) -> None:
    """Per period, the verdict of each correct observer after the resilient consensus under up
    to f liars, over a transport that loses none, 30 % or 60 % of the copies, is the verdict
    from the true sub-events, or `uncertain`; every sub-event it knows is true."""
    name = data.draw(st.sampled_from(NAMES))
    scenario, _ = _load(name)
    signed = data.draw(st.booleans())
    f = data.draw(st.integers(1, 2))
    who = data.draw(st.lists(st.sampled_from(scenario.names), min_size=1, max_size=f, unique=True))
    kinds = STRATEGIES if signed else UNSIGNED_STRATEGIES
    liars = {u: data.draw(st.sampled_from(kinds)) for u in who}
    ring, roster = simulation_keys(scenario.names, seed=5)
    loss = data.draw(st.sampled_from((0.0, 0.3, 0.6)))
    for m, kn, links, truth_all, measured in _periods(name, data.draw(st.integers(2, 6))):
        plan = FaultPlan(seed=kn.observations.k, loss=loss)
        inner = LossyTransport(links, plan) if loss else None
        obs = kn.observations
        tgt, own = np.asarray(obs.target), np.asarray(obs.observer)
        correct = np.array([obs.ids[i] not in liars for i in own.tolist()], dtype=bool)
        truth = truth_all[tgt]
        transport = TeamLiars(links, liars, truth_all, ring, signed, inner)
        protocol = _resilient(kn, f, signed, ring, roster, resend=bool(loss))
        got = m.agree(kn, links, transport=transport, protocol=protocol)
        known = got.known & correct[:, None]
        assert np.array_equal(got.agreed[known], truth[known]), "a known sub-event is false"
        exact = replace(kn, agreed=truth, known=np.ones_like(truth))
        v_truth = _judge(copy.copy(m), exact, measured).verdict
        v = _judge(m, got, measured).verdict
        assert np.all((v == v_truth) | (v == UNCERTAIN) | ~correct), (v, v_truth)


def test_one_liar_fools_eq8_into_a_wrong_verdict_and_not_the_resilient_consensus() -> None:
    """A recorded case: example1_relay, period 0 (noise 0). H is stuck in Cruise while K flies
    in its sector S1FL: H misbehaves. Of H's observers, K (inside S1FL: a measured 1) and O1 see
    S1FL occupied; O2 and O3 cannot; the links are a chain K - O1 - O2 - O3. O2 lies with false
    coverage: its rows say every sub-event is exact, so its 0 for S1FL looks exact. Plain
    eq. (8) takes it: O3 believes S1FL empty and judges H `cooperative`. The resilient consensus
    with f = 1 needs two signers (two neighbours) for S1FL: signed, O3 holds K's and O1's
    claims, which O2 relays (it lies in its own claims only), and judges H `misbehaving`;
    unsigned, O3's one neighbour is O2: S1FL stays unknown, H is `uncertain` to it. Never
    `cooperative`; and if O2 drops everything, `uncertain` in both."""
    scenario, _ = _load("example1_relay")
    ring, roster = simulation_keys(scenario.names, seed=5)
    liars = {"O2": "false-coverage"}
    m, kn, links, truth_all, measured = next(_periods("example1_relay", 1))
    exact = replace(kn, agreed=truth_all[np.asarray(kn.observations.target)],
                    known=np.ones_like(kn.known))  # fmt: skip

    def o3_on_h(agreed: Knowledge) -> tuple[str, bool | None]:
        v = _judge(copy.copy(m), agreed, measured)
        (rec,) = [r for r in m.records(v) if (r["observer"], r["target"]) == ("O3", "H")]
        return rec["verdict"], rec["agreed"]["S1FL"]

    assert o3_on_h(exact) == ("misbehaving", True)
    plain = m.agree(kn, links, transport=TeamLiars(links, liars, truth_all, ring, False))
    assert o3_on_h(plain) == ("cooperative", False)  # fooled
    for signed in (True, False):
        resilient = m.agree(kn, links, transport=TeamLiars(links, liars, truth_all, ring, signed),
                            protocol=_resilient(kn, 1, signed, ring, roster))  # fmt: skip
        expected = ("misbehaving", True) if signed else ("uncertain", None)
        assert o3_on_h(resilient) == expected
        quiet = TeamLiars(links, {"O2": "drop"}, truth_all, ring, signed)
        dropped = m.agree(kn, links, transport=quiet,
                          protocol=_resilient(kn, 1, signed, ring, roster))  # fmt: skip
        assert o3_on_h(dropped) == ("uncertain", None)


def test_an_equivocator_proven_later_no_longer_counts() -> None:
    """r = 0 has one correct signer of s = 1 (c = 1) and f = 1. Liar 5 sends 0 to 2 and 1 to
    3: the 1 reaches r through 3 after two rounds (two signers: accepted), the 0 through 2 and 4
    after three, and r, holding both, excludes 5: the sub-event is unknown again."""
    adjacency = symmetric(7, [(0, 1), (0, 3), (3, 5), (5, 2), (2, 4), (4, 0)])
    none, whole = ("none",), ("whole",)
    views = {0: none, 1: whole, 2: none, 3: none, 4: none, 5: none}
    x0, exact = {}, {}
    for m, view in views.items():
        x0[m], exact[m] = knowledge((True,), view, (False,))
    case = Case(7, 6, frozenset(views), adjacency, x0, exact, (True,), 1, {5: "equivocate"})
    imp, out = _both(case, True)
    assert [h[0] for h in out.history[:4]] == [(None,), (None,), (1,), (None,)]
    assert imp.history == out.history
    assert imp.excluded[0] == frozenset({5})


@pytest.mark.parametrize("resend", [True, False])
def test_resending_recovers_a_lost_claim(resend: bool) -> None:
    """A line 0 - 1 - 2 - 3, only 0 sees (f = 0), the copy 0 → 1 of round 0 lost: resending
    every claim every round delays everything one round; sending each claim once loses it."""
    views = {0: ("whole",), 1: ("none",), 2: ("none",), 3: ("none",)}
    x0, exact = {}, {}
    for m, view in views.items():
        x0[m], exact[m] = knowledge((True,), view, (False,))
    case = Case(5, 4, frozenset(views), symmetric(5, [(0, 1), (1, 2), (2, 3)]), x0, exact,
                (True,), 0, lost=frozenset({(0, 0, 1)}), resend=resend)  # fmt: skip
    imp, out = _both(case, True)
    assert imp.history == out.history
    if resend:
        assert [imp.resolved_at(r, 0) for r in range(4)] == [0, 2, 3, 4]
    else:
        assert imp.accepted[3] == (None,)
