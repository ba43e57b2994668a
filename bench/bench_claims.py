"""The cost of the resilient consensus: signatures, verifications, bundles and bytes per period.

    python bench/bench_claims.py [--sizes 4,16,64,256] [--periods P] [--f 1,2]

For swarms of N planet UAVs at constant density (as ``bench_protocol.py``: one per 500 m × 500 m
cell, communication range 1.5 km), the own knowledge of P periods is computed once; then each
period's consensus runs, alternately on one core, as the fixed point (``Monitor.agree`` without a
transport), the plain protocol of eq. (8) (:class:`rulec.runtime.protocol.Protocol`) and
:class:`rulec.runtime.resilient.ResilientProtocol` signed and unsigned at each f, over the
in-process transport (signed with ``resend=False``, each claim sent once, as a reliable transport
allows; ``signed f=1 resend`` re-sends the whole store each round, as over a lossy one).

Printed per variant and period: ms (and its ratio to the plain protocol: the figure to read on a
busy machine), rounds, bundles and copies delivered, bytes sent (each bundle encoded once, as a
broadcast) and delivered (one encoding per copy: Zenoh puts a bundle once per neighbour), and
the share of the fixed point's known sub-events the variant knows (with nobody lying the
resilient consensus needs f + 1 signers where eq. (8) needs one). For the signed variant, the
claims signed, then how the verifications shrink: claim copies delivered → copies reaching a
member of the claim's target (the others are ignored at once) → ``Roster.check`` calls (a copy
identical to the claim already held is not checked again) → signatures verified
(``Roster.checked``: in process one roster serves every robot and remembers each answer, so a
claim is verified once for the whole team; on board each robot verifies each claim it stores
once, the ``check`` figure). The Ed25519 cost of a signature and of a verification is measured
on this machine and the period's cryptography estimated from the counts.

The last table estimates a statement per robot and period signed once for all its targets
(not implemented): signatures = robots that measure something; verifications on board =
distinct (receiver, signer) pairs among the copies reaching a member; bytes = one statement per
distinct (sender, receiver, round, signer) copy, each as long as the signer's claims together
with one header and one signature. Nothing is asserted, except that the plain protocol equals
the fixed point.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rulec.runtime.claims import SIGNATURE, TAG, Claim, SignedClaim
from rulec.runtime.keys import Keyring, Roster, simulation_keys
from rulec.runtime.links import CachedLinks, Links, RangeLinks
from rulec.runtime.monitor import Knowledge, Monitor
from rulec.runtime.protocol import ConsensusRounds, Delivery, InProcessTransport, Messages, Protocol
from rulec.runtime.resilient import ResilientProtocol

TEAM = "rulec"
RULESET = Path(__file__).resolve().parent.parent / "rulesets" / "planet.rules"


class CountingRoster(Roster):
    """A roster that also counts the calls of :meth:`check` (answered from memory or not) and
    the seconds spent in them."""

    calls: int = 0
    seconds: float = 0.0

    def check(self, signed: SignedClaim) -> str | None:
        t0 = time.perf_counter()
        self.calls += 1
        out = super().check(signed)
        self.seconds += time.perf_counter() - t0
        return out


class CountingKeyring(Keyring):
    """A keyring that counts the claims it signs."""

    def __init__(self, ring: Keyring) -> None:
        self.inner, self.signed, self.seconds = ring, 0, 0.0

    def sign(self, claim: Claim) -> SignedClaim:
        t0 = time.perf_counter()
        self.signed += 1
        out = self.inner.sign(claim)
        self.seconds += time.perf_counter() - t0
        return out

    def roster(self, team: str) -> Roster:
        return self.inner.roster(team)


@dataclass
class Tap:
    """The in-process transport, recording what went over it: bundles, bytes, claim copies."""

    inner: InProcessTransport
    members: set[tuple[int, int]]  # (observer, target) of the period
    reliable: bool = True
    bundles: int = 0
    copies: int = 0
    bytes_sent: int = 0
    bytes_delivered: int = 0
    claim_copies: int = 0
    # (sender, receiver, round, signer, target) of every claim copy; claims' sizes by claim
    records: list[tuple[int, int, int, int, int]] = field(default_factory=list)
    claims: dict[tuple[int, int], SignedClaim] = field(default_factory=dict)

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        delivery = self.inner.exchange(round, outgoing, protocol)
        sizes = np.array([len(b.encode()) for b in outgoing.bundles()], dtype=np.int64)
        self.bundles += outgoing.size
        self.bytes_sent += int(sizes.sum())
        index = {name: i for i, name in enumerate(outgoing.ids)}
        for sent, which, receiver in delivery.parts:
            self.copies += int(which.size)
            self.bytes_delivered += int(sizes[which].sum()) if which.size else 0
            for b, q in zip(which.tolist(), receiver.tolist(), strict=True):
                claims, _ = sent.signed(b)
                k = int(sent.sender[b])
                for c in claims:
                    s, t = index[c.claim.signer], index[c.claim.target]
                    self.claim_copies += 1
                    self.records.append((k, q, round, s, t))
                    self.claims.setdefault((s, t), c)
        return delivery


def statement_bytes(claims: dict[tuple[int, int], SignedClaim], signer: int) -> int:
    """The bytes of one statement covering every claim of ``signer``: one header (tag, version,
    period, κ, team, session, signer), a count (u16), per target its name and 2κ bits, and one
    signature (with its length byte)."""
    mine = [c.claim for (s, _), c in claims.items() if s == signer]
    one = mine[0]
    head = len(TAG) + 7 + sum(1 + len(n.encode()) for n in (one.team, one.session, one.signer))
    bits = (2 * one.kappa + 7) // 8
    body = sum(1 + len(c.target.encode()) + bits for c in mine)
    return head + 2 + body + 1 + SIGNATURE


def crypto_costs(repeat: int = 300) -> tuple[float, float]:
    """(µs per Ed25519 signature, µs per verification) of claims on this machine."""
    ring, roster = simulation_keys([f"U{i}" for i in range(repeat)], seed=9)
    claims = [
        Claim(TEAM, "", 1, "U0", f"U{i}", (True, False) * 3, (True, True) * 3)
        for i in range(repeat)
    ]
    t0 = time.perf_counter()
    signed = [ring.sign(c) for c in claims]
    t1 = time.perf_counter()
    keys = roster.keys
    for s in signed:
        keys[s.claim.signer].verify(s.signature, s.claim.message())
    t2 = time.perf_counter()
    return 1e6 * (t1 - t0) / repeat, 1e6 * (t2 - t1) / repeat


def knowledge(n: int, periods: int) -> tuple[Monitor, list[tuple[Knowledge, Links]]]:
    """A swarm of n → its Monitor and the own knowledge and links of ``periods`` periods (as
    ``bench_protocol.py``)."""
    from rulec.api import load_monitor
    from rulec.pipeline import load
    from rulec.sim.campaign import swarm
    from rulec.sim.monitors import monitors_for
    from rulec.sim.world import World

    model, package = load(RULESET), load_monitor(RULESET)
    scenario = swarm(RULESET, model, n, 0)
    world = World(scenario, model, package)
    team = monitors_for(world, package, False, False)
    rng = np.random.default_rng(0)
    out: list[tuple[Knowledge, Links]] = []
    for k in range(periods):
        snap = world.step(k)
        obs, _ = team.observe(snap, snap.positions[:, 0], rng, scenario.substeps)
        links = RangeLinks(snap.pose[:, :2], float(scenario.comm_range or np.inf))
        out.append((team.monitor.sense(obs), links))
    return team.monitor, out


Maker = Callable[[int, Keyring, Roster], ConsensusRounds | None]


def variants(fs: list[int]) -> list[tuple[str, Maker]]:
    """The variants measured: name → a maker of a fresh protocol (None: the fixed point)."""
    out: list[tuple[str, Maker]] = [
        ("fixed point", lambda k, ring, roster: None),
        ("plain eq. (8)", lambda k, ring, roster: Protocol(k)),
    ]
    for f in fs:
        out.append(
            (
                f"signed f={f}",
                lambda k, ring, roster, f=f: ResilientProtocol(
                    k, f, keys=ring, roster=roster, resend=False
                ),
            )
        )
    if fs:
        f1 = fs[0]
        out.append(
            (
                f"signed f={f1} resend",
                lambda k, ring, roster: ResilientProtocol(k, f1, keys=ring, roster=roster),
            )
        )
    for f in fs:
        out.append(
            (
                f"unsigned f={f}",
                lambda k, ring, roster, f=f: ResilientProtocol(k, f, signed=False, resend=False),
            )
        )
    return out


def run(
    monitor: Monitor, kn: Knowledge, links: Links, make: Maker, ring: CountingKeyring, tap: bool
) -> tuple[float, Knowledge, ConsensusRounds | None, Tap | None, CountingRoster]:
    """One variant on one period → (seconds, agreed knowledge, protocol, tap, roster)."""
    roster = CountingRoster(TEAM, ring.roster(TEAM).keys)
    kappa = int(kn.x.shape[1])
    proto = make(kappa, ring, roster)
    ring.signed, ring.seconds = 0, 0.0
    cached = CachedLinks(links)
    t0 = time.perf_counter()
    if proto is None:
        agreed = monitor.agree(kn, links)
        return time.perf_counter() - t0, agreed, None, None, roster
    obs = kn.observations
    members = set(
        zip(np.asarray(obs.observer).tolist(), np.asarray(obs.target).tolist(), strict=True)
    )
    transport: Any = Tap(InProcessTransport(cached), members) if tap else None
    if transport is None:
        transport = InProcessTransport(cached)
    agreed = monitor.agree(kn, cached, transport=transport, protocol=proto)
    return time.perf_counter() - t0, agreed, proto, transport if tap else None, roster


def known_share(agreed: Knowledge, reference: Knowledge) -> float:
    """The share of the reference's known sub-events that ``agreed`` knows too."""
    ref = np.asarray(reference.known, dtype=bool)
    got = np.asarray(agreed.known, dtype=bool) & ref
    return float(got.sum()) / max(1, int(ref.sum()))


def bench_size(n: int, periods: int, fs: list[int], sign_us: float, verify_us: float) -> None:
    """Every variant on the periods of a swarm of n; prints three tables."""
    monitor, data = knowledge(n, periods + 1)
    data = data[1:]  # the first period has no remembered modes yet: fewer rows
    ids = data[0][0].observations.ids
    ring = CountingKeyring(simulation_keys(ids, seed=0)[0])
    vs = variants(fs)
    ms = {name: 0.0 for name, _ in vs}
    crypto = {name: 0.0 for name, _ in vs}  # ms in Keyring.sign and Roster.check
    for _, make in vs:  # warm-up
        run(monitor, *data[0], make, ring, tap=False)
    for kn, links in data:  # timed, alternately, no tap
        for name, make in vs:
            dt, _, _, _, roster = run(monitor, kn, links, make, ring, tap=False)
            ms[name] += 1e3 * dt
            crypto[name] += 1e3 * (ring.seconds + roster.seconds)
    stats: dict[str, dict[str, float]] = {name: {} for name, _ in vs}

    def add(name: str, key: str, value: float) -> None:
        stats[name][key] = stats[name].get(key, 0.0) + value / len(data)

    for kn, links in data:
        reference = monitor.agree(kn, links)
        for name, make in vs:
            _, agreed, proto, tap, roster = run(monitor, kn, links, make, ring, tap=True)
            add(name, "known", known_share(agreed, reference))
            if proto is None or tap is None:
                continue
            if name.startswith("plain") and not (
                np.array_equal(agreed.agreed, reference.agreed)
                and np.array_equal(agreed.known, reference.known)
            ):
                raise SystemExit(f"N = {n}: the plain protocol and the fixed point disagree")
            add(name, "rounds", float(getattr(proto, "round", 0)))
            add(name, "bundles", tap.bundles)
            add(name, "copies", tap.copies)
            add(name, "bytes sent", tap.bytes_sent)
            add(name, "bytes delivered", tap.bytes_delivered)
            if not isinstance(proto, ResilientProtocol) or not proto.signed:
                continue
            signed = ring.signed
            to_members = [r for r in tap.records if (r[1], r[4]) in tap.members and r[1] != r[3]]
            add(name, "signed", signed)
            add(name, "claim copies", tap.claim_copies)
            add(name, "to members", len(to_members))
            add(name, "checks", roster.calls)
            add(name, "verified", roster.checked)
            add(name, "on board", len({(q, s, t) for _, q, _, s, t in to_members}))
            size = {key: len(c.encode()) for key, c in tap.claims.items()}
            add(name, "claim bytes", sum(size[(s, t)] for _, _, _, s, t in tap.records))
            add(name, "st signed", len({s for s, _ in tap.claims}))
            add(name, "st on board", len({(q, s) for _, q, _, s, _ in to_members}))
            copies = {(k, q, rnd, s) for k, q, rnd, s, _ in tap.records}
            by_signer = {s: statement_bytes(tap.claims, s) for s, _ in tap.claims}
            add(name, "st bytes", sum(by_signer[s] for _, _, _, s in copies))
            add(name, "st copies", len(copies))
    k = len(data)
    plain = ms["plain eq. (8)"] / k
    rows = data[0][0].x.shape[0]
    print(f"\nN = {n} ({rows} observed pairs, {k} periods; per period)")
    head = (
        f"  {'variant':<20} {'ms':>9} {'÷ plain':>8} {'rounds':>6} {'bundles':>8} {'copies':>8} "
        f"{'kB sent':>8} {'kB deliv.':>9} {'known':>6}"
    )
    print(head)
    for name, _ in vs:
        s = stats[name]
        t = ms[name] / k
        if name == "fixed point":
            print(f"  {name:<20} {t:>9.1f} {t / plain:>8.2f} {'':>6} {'':>8} {'':>8} "
                  f"{'':>8} {'':>9} {100 * s['known']:>5.1f}%")  # fmt: skip
            continue
        print(
            f"  {name:<20} {t:>9.1f} {t / plain:>8.2f} {s['rounds']:>6.1f} {s['bundles']:>8.0f} "
            f"{s['copies']:>8.0f} {s['bytes sent'] / 1e3:>8.1f} "
            f"{s['bytes delivered'] / 1e3:>9.1f} {100 * s['known']:>5.1f}%"
        )
    print(
        f"  {'signed':<20} {'claims':>7} {'copies':>8} {'to member':>9} {'checks':>7} "
        f"{'verified':>8} {'on board':>8} {'crypto ms':>9} {'of period':>9} {'on board ms':>11}"
    )
    for name, _ in vs:
        s = stats[name]
        if "signed" not in s:
            continue
        spent = crypto[name] / k
        board = (s["signed"] * sign_us + s["on board"] * verify_us) / 1e3 / n
        print(
            f"  {name:<20} {s['signed']:>7.0f} {s['claim copies']:>8.0f} {s['to members']:>9.0f} "
            f"{s['checks']:>7.0f} {s['verified']:>8.0f} {s['on board']:>8.0f} {spent:>9.1f} "
            f"{100 * spent / (ms[name] / k):>8.1f}% {board:>11.2f}"
        )
    print(
        f"  {'one statement/robot':<20} {'signed':>7} {'÷ claims':>8} {'on board':>9} "
        f"{'÷ claims':>8} {'kB':>8} {'÷ claims':>8}"
    )
    for name, _ in vs:
        s = stats[name]
        if "signed" not in s:
            continue
        print(
            f"  {name:<20} {s['st signed']:>7.0f} {s['st signed'] / s['signed']:>8.2f} "
            f"{s['st on board']:>9.0f} {s['st on board'] / max(1, s['on board']):>8.2f} "
            f"{s['st bytes'] / 1e3:>8.1f} {s['st bytes'] / max(1, s['claim bytes']):>8.2f}"
        )


def main(argv: list[str] | None = None) -> None:
    """Parse the options, measure Ed25519, run every size, print the figures."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="4,16,64,256", help="swarm sizes, comma-separated")
    p.add_argument("--periods", type=int, default=0, help="timed periods (default by size)")
    p.add_argument("--f", default="1,2", help="liars tolerated, comma-separated (1,2)")
    args = p.parse_args(argv)
    fs = [int(x) for x in args.f.split(",") if x]
    sign_us, verify_us = crypto_costs()
    print(f"Ed25519 here: {sign_us:.0f} µs to sign a claim, {verify_us:.0f} µs to verify one")
    for n in (int(s) for s in args.sizes.split(",")):
        periods = args.periods or (8 if n <= 16 else 4 if n <= 64 else 2)
        bench_size(n, periods, fs, sign_us, verify_us)


if __name__ == "__main__":
    main()
