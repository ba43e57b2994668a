"""The consensus when some robots lie: certified propagation of signed claims, or of reports that
f + 1 neighbours agree on (LANGUAGE.md §4.7, docs/NETWORK.md).

The logical consensus of eq. (8) (:mod:`rulec.runtime.consensus`, :mod:`rulec.runtime.protocol`)
ORs what neighbours say: one robot that lies — a false 1, or a false coverage bit that makes
unseen zeros look exact — reaches everyone, and a cooperative robot can be judged `misbehaving`.
:class:`ResilientProtocol` runs in its place, with the same interface and over the same transports,
and tolerates up to ``f`` liars besides the target (which is never believed about itself).

**Signed** (the default; Dolev–Strong 1983, Koo 2004). Each observer i of target j signs one
claim per period: its own knowledge of j's sub-events (:class:`rulec.runtime.claims.Claim`:
``x``, and ``known`` = where x is exact). Claims are flooded among j's observers, each robot
forwarding every valid claim once (or in every round, ``resend``, where copies may be lost).
A receiver refuses and counts a claim that is ``unsigned``, of an ``unknown signer``, ``forged``
(its signature does not verify against the team's :class:`~rulec.runtime.keys.Roster`), or
``replayed`` (another period or run). Two different valid claims of one signer for one target
and period are proof of equivocation (:class:`~rulec.runtime.claims.Evidence`): the signer is
excluded by whoever holds the proof, for the rest of the run, and the proof is forwarded.
Robot r then **accepts** sub-event l of target j:

- from its own knowledge, where that knows l;
- else as v when at least f + 1 distinct signers other than j and r, none excluded, claim l = v;
- if both values have f + 1 such signers, l stays unknown and an alarm is raised (more than f
  liars); an f + 1 certificate against r's own value raises an alarm too (r keeps its own).

**Unsigned** (``signed=False``, where there are no keys; Koo's certified propagation). Each round
every observer sends its accepted row (``x`` and, as ``w``, where it is exact) as in eq. (8); r
accepts l = v when at least f + 1 neighbours other than j reported l = v in the period (and fewer
than f + 1 reported ¬v). A neighbour that reports both values of one sub-event is no longer
counted by r.

**Guarantee.** With at most f liars besides the target, on any graph and under any loss, delay or
crash, no accepted value is false: f + 1 distinct signers (reporters) include a correct one, who
only signs (reports) the truth. So a cooperative robot is never judged `misbehaving`, nor a
misbehaving one `cooperative`; liars can only leave sub-events unknown (`uncertain`).
**Liveness** (signed, reliable transport): a correct observer r that does not know l itself
accepts it within t*(r, l) rounds, the (f + 1)-th smallest hop distance, among the correct
observers of j, from r to a correct observer that knows l; if they are connected and every
sub-event is known by f + 1 of them, every correct observer is exact within the diameter of
their graph (Theorem 2 again). Unsigned: within t rounds where A_t, grown from the correct
observers that know l by adding each correct observer with f + 1 neighbours in it, contains r.
With f = 0 and nobody lying both variants give eq. (8) with coverage exactly.

A period lasts at most ``bound`` rounds (team size − 1 by default); over a reliable transport it
ends at the first round that changes nothing (a fixed point).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from numbers import Integral
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rulec.runtime.claims import Claim, Evidence, SignedClaim
from rulec.runtime.protocol import Delivery, Messages, _check_name

if TYPE_CHECKING:
    from rulec.runtime.keys import Keyring, Roster
    from rulec.runtime.links import Links
    from rulec.runtime.monitor import Knowledge

__all__ = ["Alarm", "ResilientProtocol"]

Bool = NDArray[np.bool_]
Int = NDArray[np.int64]


@dataclass(frozen=True)
class Alarm:
    """Something a robot saw that correct robots never cause: ``kind`` is ``equivocation``
    (``signers`` = the signer proven to have signed two claims), ``own key misused`` (a valid
    claim in the robot's own name that it did not sign: its key signs for someone else too),
    ``conflict`` (f + 1 signers for each value of ``subevent``: more than f liars) or
    ``contradicts own`` (f + 1 signers against the robot's own value)."""

    kind: str
    robot: str
    target: str
    subevent: int
    signers: tuple[str, ...]


class ResilientProtocol:
    """The consensus rounds of the robots one process runs when up to ``f`` of the team may lie.

    ``kappa``: sub-events per target; ``f``: liars tolerated besides the target; ``signed``:
    certified propagation of signed claims (needs ``keys``, the private keys of the robots run
    here, and ``roster``, the team's public keys) or, if False, of f + 1 agreeing neighbours;
    ``team``, ``session``: the run the claims belong to (a claim of another session is a
    replay); ``max_rounds``: the bound on rounds (None: team size − 1); ``resend``: send every
    claim held in every round (for transports that lose copies) rather than each once.

    The interface is :class:`rulec.runtime.protocol.Protocol`'s: :meth:`start`, then
    :meth:`outgoing` → a transport → :meth:`deliver` → :meth:`advance` until :attr:`done`
    (:func:`rulec.runtime.protocol.run_period`), then :meth:`knowledge`. ``alarms`` are the
    period's; ``excluded`` (robot → signers it excludes) lasts for the run; ``counts`` are the
    period's refusals and drops by reason.
    """

    _starts = 0

    def __init__(
        self,
        kappa: int,
        f: int,
        *,
        signed: bool = True,
        keys: Keyring | None = None,
        roster: Roster | None = None,
        team: str = "rulec",
        session: str = "",
        max_rounds: int | None = None,
        resend: bool = True,
    ) -> None:
        if not isinstance(kappa, Integral) or kappa < 0:
            raise ValueError(f"kappa is a number of sub-events >= 0, not {kappa!r}")
        if not isinstance(f, Integral) or f < 0:
            raise ValueError(f"f is a number of liars >= 0, not {f!r}")
        if max_rounds is not None and (not isinstance(max_rounds, int) or max_rounds < 0):
            raise ValueError(f"max_rounds is None (no limit) or >= 0, not {max_rounds!r}")
        if signed and (keys is None or roster is None):
            raise ValueError("signed claims need the keys of the robots here and the roster")
        _check_name(team, "team")
        self.kappa: int = int(kappa)
        self.f: int = int(f)
        self.signed: bool = bool(signed)
        self.keys: Keyring | None = keys
        self.roster: Roster | None = roster
        self.team: str = team
        self.session: str = session
        self.max_rounds: int | None = max_rounds
        self.resend: bool = bool(resend)
        self.excluded: dict[str, set[str]] = {}
        self._misused: set[str] = set()  # robots here that saw another claim in their name
        self.alarms: list[Alarm] = []
        self.counts: dict[str, int] = {}
        self.period: int = -1
        self.round: int = 0
        self.bound: int = 0
        self.started: int = 0
        self.settled: bool = False
        self.ids: tuple[str, ...] = ()
        z, zb = np.zeros(0, dtype=np.int64), np.zeros((0, self.kappa), dtype=bool)
        self._index: dict[str, int] = {}
        self._here: list[int] = []
        self._is_here: Bool = np.zeros(0, dtype=bool)
        self._obs: Int = z
        self._tgt: Int = z
        self._own_x: Bool = zb
        self._own_known: Bool = zb
        self._x: Bool = zb
        self._known: Bool = zb
        self._changed: Int = z
        self._version: int = 0  # bumped whenever a robot here learns something

    # --- a period ------------------------------------------------------------------------------

    def start(
        self,
        period: int,
        ids: Sequence[str],
        observer: ArrayLike,
        target: ArrayLike,
        x: ArrayLike,
        exact: ArrayLike,
        robots: Sequence[str],
        links: Links | None,
        team_size: int,
    ) -> None:
        """Begin period ``period``, as :meth:`rulec.runtime.protocol.Protocol.start`: the rows
        (observer, target) (R,) of indices into ``ids``, the observers' own lower approximations
        ``x`` and where they are exact (R, κ); those of the ``robots`` are run here."""
        if not isinstance(team_size, Integral) or team_size < 1:
            raise ValueError(f"team_size is a number of robots >= 1, not {team_size!r}")
        if self.signed and self.period >= 0 and int(period) <= self.period:
            # a second claim of a robot for one target and period is a proof that it equivocated
            raise ValueError(
                f"period {period} comes after period {self.period}: a robot signs one claim per "
                "target and period, and never starts a period again"
            )
        self.ids = tuple(ids)
        n = len(self.ids)
        self._index = {name: i for i, name in enumerate(self.ids)}
        missing = [r for r in robots if r not in self._index]
        if missing:
            raise ValueError(f"robot {missing[0]!r} is not among the period's ids")
        self.period, self.round, self.settled = int(period), 0, False
        self._version += 1
        ResilientProtocol._starts += 1
        self.started = ResilientProtocol._starts
        self.bound = int(team_size) - 1 if self.max_rounds is None else self.max_rounds
        self.counts, self.alarms, self._misused = {}, [], set()
        here = sorted({self._index[r] for r in robots})
        self._here = here
        self._is_here = np.zeros(n, dtype=bool)
        self._is_here[here] = True
        obs, tgt = np.asarray(observer, dtype=np.int64), np.asarray(target, dtype=np.int64)
        xs, vs = np.asarray(x, dtype=bool), np.asarray(exact, dtype=bool)
        if xs.shape != (obs.size, self.kappa) or vs.shape != xs.shape or tgt.shape != obs.shape:
            raise ValueError(
                f"rows: observer {obs.shape}, target {tgt.shape}, x {xs.shape}, exact "
                f"{vs.shape}; expected (R,), (R,), (R, {self.kappa}), (R, {self.kappa})"
            )
        if np.any((obs < 0) | (obs >= n) | (tgt < 0) | (tgt >= n)):
            raise ValueError(f"rows: observer and target are indices of the {n} ids")
        mine = self._is_here[obs] & (obs != tgt)
        order = np.lexsort((tgt[mine], obs[mine]))
        self._obs, self._tgt = obs[mine][order], tgt[mine][order]
        self._own_x = xs[mine][order]
        self._own_known = self._own_x | vs[mine][order]
        self._row: dict[tuple[int, int], int] = {
            (int(a), int(b)): r for r, (a, b) in enumerate(zip(self._obs, self._tgt, strict=True))
        }
        if len(self._row) != self._obs.size:
            raise ValueError("a row (observer, target) appears twice")
        self._rows_of: dict[int, list[int]] = {r: [] for r in here}
        for r, a in enumerate(self._obs.tolist()):
            self._rows_of[a].append(r)
        self._nbrs: dict[int, set[int]] = {r: set() for r in here}
        if links is not None:
            pa, pb = links.pairs()
            for a, b in zip(np.asarray(pa).tolist(), np.asarray(pb).tolist(), strict=True):
                if a in self._nbrs and a != b:
                    self._nbrs[a].add(b)
        rows = self._obs.size
        self._x = self._own_x.copy()
        self._known = self._own_known.copy()
        self._changed = np.zeros(rows, dtype=np.int64)
        self._seen: set[tuple[int, int, int]] = set()  # (receiver, sender, round) delivered
        self._last: dict[tuple[int, int], int] = {}  # (receiver, sender) → last round heard
        self._said_done: set[tuple[int, int]] = set()
        self._dirty: set[int] = set()
        # signed: per row, the first valid claim of each signer; what each robot sends next
        self._store: list[dict[str, SignedClaim]] = [{} for _ in range(rows)]
        self._outbox: dict[int, list[SignedClaim]] = {r: [] for r in here}
        self._proofs: dict[int, list[Evidence]] = {r: [] for r in here}
        self._own_claims: dict[int, SignedClaim] = {}
        # unsigned: per row and reporter, the first value reported of each sub-event
        self._reported: list[dict[int, tuple[Bool, Bool]]] = [{} for _ in range(rows)]
        self._faulty: list[set[int]] = [set() for _ in range(rows)]
        self._held_proofs: dict[int, list[Evidence]] = {}
        self._raised: set[Alarm] = set()
        for r in here:
            self.excluded.setdefault(self.ids[r], set())
        if self.signed:
            assert self.keys is not None
            for row in np.flatnonzero(self._own_known.any(axis=1)).tolist():
                me, j = int(self._obs[row]), int(self._tgt[row])
                claim = Claim(
                    self.team,
                    self.session,
                    self.period,
                    self.ids[j],
                    self.ids[me],
                    tuple(self._own_x[row].tolist()),
                    tuple(self._own_known[row].tolist()),
                )
                signed = self.keys.sign(claim)
                self._own_claims[row] = signed
                self._store[row][claim.signer] = signed
                self._outbox[me].append(signed)
        self._version += 1

    @property
    def done(self) -> bool:
        """Every robot here has finished the period: the bound is reached, or a fixed point."""
        return self.settled or self.round >= self.bound

    @property
    def serving(self) -> bool:
        """A finished robot sends nothing more (every robot runs to the bound)."""
        return False

    def outgoing(self) -> Messages:
        """This round's bundle of every robot here: signed, the claims and proofs it has not
        sent yet (every claim it holds, with ``resend``); unsigned, its accepted rows."""
        senders = np.array(self._here, dtype=np.int64)
        s = senders.size
        last = self.round + 1 >= self.bound
        claims: list[tuple[SignedClaim, ...]] = []
        proofs: list[tuple[Evidence, ...]] = []
        bundle: list[int] = []
        target: list[int] = []
        rows: list[int] = []
        for b, r in enumerate(self._here):
            if self.signed:
                if self.resend:
                    held = {id(c): c for row in self._rows_of[r] for c in self._store[row].values()}
                    claims.append(tuple(held.values()))
                    proofs.append(tuple(self._all_proofs(r)))
                else:
                    claims.append(tuple(self._outbox[r]))
                    proofs.append(tuple(self._proofs[r]))
                self._outbox[r], self._proofs[r] = [], []
            else:
                for row in self._rows_of[r]:
                    bundle.append(b)
                    target.append(int(self._tgt[row]))
                    rows.append(row)
        at = np.array(rows, dtype=np.int64)
        x = self._x[at] if at.size else np.zeros((0, self.kappa), dtype=bool)
        w = self._known[at] if at.size else np.zeros((0, self.kappa), dtype=bool)
        signed = self.signed and (any(claims) or any(proofs))
        return Messages(
            self.ids,
            self.period,
            senders,
            np.full(s, self.round, dtype=np.int64),
            np.full(s, last, dtype=bool),
            np.full(s, -1, dtype=np.int64),
            np.array(bundle, dtype=np.int64),
            np.array(target, dtype=np.int64),
            x,
            w,
            np.zeros(at.size, dtype=bool),
            self.team,
            tuple(claims) if signed else None,
            tuple(proofs) if signed else None,
        )

    def deliver(self, delivery: Delivery) -> None:
        """The bundles that reached robots here in this round → what each robot holds."""
        for sent, index, receiver in delivery.parts:
            if sent.period != self.period:
                self._count("old period" if sent.period < self.period else "future period")
                continue
            starts, counts = sent._row_spans()
            for b, q in zip(index.tolist(), receiver.tolist(), strict=True):
                k = int(sent.sender[b])
                if not (0 <= q < len(self.ids)) or not self._is_here[q]:
                    continue
                if k == q:
                    self._count("own")
                    continue
                if k not in self._nbrs[q]:
                    self._count("not a neighbour")
                    continue
                rnd = int(sent.round[b])
                if (q, k, rnd) in self._seen:
                    # counted, but applied all the same: a bundle's sender is not authenticated,
                    # and a copy sent in another's name must not keep the genuine one out
                    self._count("repeat")
                self._seen.add((q, k, rnd))
                self._last[(q, k)] = max(self._last.get((q, k), -1), rnd)
                if sent.done[b]:
                    self._said_done.add((q, k))
                if self.signed:
                    claims, proofs = self._capped(q, *sent.signed(b))
                    if counts[b]:  # estimates without signatures: nothing to believe
                        self._count("unsigned")
                    for proof in proofs:
                        self._take_proof(q, proof)
                    for signed in claims:
                        self._take_claim(q, signed)
                else:
                    lo = int(starts[b])
                    for m in range(lo, lo + int(counts[b])):
                        self._take_report(q, k, int(sent.target[m]), sent.x[m], sent.w[m])
        self._settle_rows()

    def advance(self, *, quiet: bool = False) -> None:
        """End the round; ``quiet``: the transport delivered every bundle and nothing changed
        anywhere (a fixed point)."""
        self.round += 1
        if quiet:
            self.settled = True

    def snapshot(self) -> int:
        """What the robots here know now, as a version number (for :meth:`note_changes`)."""
        return self._version

    def note_changes(self, before: int) -> bool:
        """Whether a robot here learnt anything since :meth:`snapshot` gave ``before``."""
        return self._version != before

    def neighbours(self) -> dict[str, frozenset[str]]:
        """Per robot here, the robots it hears in the period."""
        return {self.ids[r]: frozenset(self.ids[k] for k in ks) for r, ks in self._nbrs.items()}

    def waiting(self) -> dict[str, set[str]]:
        """Per robot here, the neighbours whose bundle of this round has not come and that have
        not said this was their last."""
        if self.done:
            return {}
        out: dict[str, set[str]] = {}
        for r, ks in self._nbrs.items():
            for k in ks:
                if (r, k) not in self._said_done and self._last.get((r, k), -1) < self.round:
                    out.setdefault(self.ids[r], set()).add(self.ids[k])
        return out

    # --- the outcome ---------------------------------------------------------------------------

    def rows(self) -> tuple[Int, Int, Bool, Bool, Int]:
        """(observer, target, x, known, decided round) of the rows here, sorted by observer,
        then target; a row is decided in the round its estimates last changed."""
        return self._obs, self._tgt, self._x.copy(), self._known.copy(), self._changed.copy()

    def rounds(self) -> dict[int, int]:
        """Target index → the number of rounds after which no row about it changed its x."""
        out: dict[int, int] = {}
        for t, c in zip(self._tgt.tolist(), self._changed.tolist(), strict=True):
            out[t] = max(out.get(t, 0), c)
        return out

    def knowledge(self, kn: Knowledge) -> Knowledge:
        """The own knowledge the period started from → with ``agreed`` and ``known`` of the rows
        here (the others keep their own) and ``rounds``."""
        obs = kn.observations
        agreed, known = kn.agreed.copy(), kn.known.copy()
        o = np.asarray(obs.observer, dtype=np.int64).tolist()
        t = np.asarray(obs.target, dtype=np.int64).tolist()
        for i, (a, b) in enumerate(zip(o, t, strict=True)):
            row = self._row.get((a, b))
            if row is not None:
                agreed[i], known[i] = self._x[row], self._known[row]
        rounds = {h: (r, -1, -1) for h, r in self.rounds().items()}
        return replace(kn, agreed=agreed, known=known, rounds=rounds)

    # --- internals -----------------------------------------------------------------------------

    def _take_claim(self, q: int, c: SignedClaim) -> None:
        claim = c.claim
        j = self._index.get(claim.target)
        row = None if j is None else self._row.get((q, j))
        if row is None:
            return  # about a target q does not measure: not q's consensus
        if claim.team != self.team:
            self._count("other team")
            return
        if claim.period != self.period or claim.session != self.session:
            self._count("replayed")
            return
        if claim.kappa != self.kappa:
            self._count("malformed")
            return
        held = self._store[row].get(claim.signer)
        if held is c or (held is not None and held == c):
            return  # held already
        assert self.roster is not None
        reason = self.roster.check(c)  # before exclusion: a forgery is counted as one
        if reason is not None:
            self._count(reason)
            return
        if claim.signer in self.excluded[self.ids[q]]:
            self._count("excluded signer")
            return
        if held is None:
            self._store[row][claim.signer] = c
            self._outbox[q].append(c)
            self._learnt(row)
            return
        if held.claim == claim:
            return  # another valid signature of the same claim proves nothing
        self._exclude(q, Evidence(held, c))

    def _capped(
        self, q: int, claims: tuple[SignedClaim, ...], proofs: tuple[Evidence, ...]
    ) -> tuple[tuple[SignedClaim, ...], tuple[Evidence, ...]]:
        """A bundle's claims and proofs for robot q, cut to a bound on what correct robots send
        it — a correct robot holds one claim per signer of the roster and target, and sends q
        those about the targets q measures; the bound is four times that, and one proof per
        signer — so that a flood costs a bounded number of verifications (the rest is counted as
        ``too many claims`` or ``too many proofs``)."""
        assert self.roster is not None
        signers = max(1, len(self.roster.keys))
        most = 4 * signers * len(self._rows_of[q])
        mine = [c for c in claims if self._measures(q, c.claim.target)]
        if len(mine) > most or len(proofs) > signers:
            self._count("too many claims", max(0, len(mine) - most))
            self._count("too many proofs", max(0, len(proofs) - signers))
        return tuple(mine[:most]), proofs[:signers]

    def _measures(self, q: int, target: str) -> bool:
        j = self._index.get(target)
        return j is not None and (q, j) in self._row

    def _take_proof(self, q: int, proof: Evidence) -> None:
        if proof.signer in self.excluded[self.ids[q]]:
            return
        claims = (proof.first.claim, proof.second.claim)
        if any(c.team != self.team or c.session != self.session for c in claims):
            self._count("false proof")  # a proof of another run says nothing of this one
            return
        assert self.roster is not None
        if not self.roster.proves(proof):
            self._count("false proof")
            return
        self._exclude(q, proof)

    def _exclude(self, q: int, proof: Evidence) -> None:
        """Robot q holds a proof that ``proof.signer`` equivocated: exclude it, forward the
        proof, raise the alarm."""
        name = self.ids[q]
        signer = proof.signer
        target = proof.first.claim.target
        if signer == name:
            # Two claims in q's own name: q signed one, so its key signed the other too. A robot
            # does not exclude itself (it never counts its own claims), but says so, once.
            if name not in self._misused:
                self._misused.add(name)
                self._proofs[q].append(proof)
                self._held_proofs.setdefault(q, []).append(proof)
                self.alarms.append(Alarm("own key misused", name, target, -1, (signer,)))
            return
        if signer in self.excluded[name]:
            return
        self.excluded[name].add(signer)
        self._proofs[q].append(proof)
        self._held_proofs.setdefault(q, []).append(proof)
        self.alarms.append(Alarm("equivocation", name, target, -1, (signer,)))
        for row in self._rows_of[q]:
            if signer in self._store[row]:
                self._learnt(row)
        self._version += 1

    def _all_proofs(self, q: int) -> list[Evidence]:
        return list(self._held_proofs.get(q, []))

    def _take_report(self, q: int, k: int, t: int, x: Bool, w: Bool) -> None:
        row = self._row.get((q, t))
        if row is None or k == t:
            return  # not q's consensus, or the target speaking of itself
        if k in self._faulty[row]:
            return
        known = np.asarray(w, dtype=bool) | np.asarray(x, dtype=bool)
        value = np.asarray(x, dtype=bool) & known
        had = self._reported[row].get(k)
        if had is None:
            self._reported[row][k] = (value.copy(), known.copy())
            self._learnt(row)
            return
        h_value, h_known = had
        both = known & h_known
        if np.any(value[both] != h_value[both]):
            self._faulty[row].add(k)
            self._count("contradicting reports")
            self._learnt(row)
            return
        fresh = known & ~h_known
        if fresh.any():
            self._reported[row][k] = (h_value | (value & fresh), h_known | known)
            self._learnt(row)

    def _learnt(self, row: int) -> None:
        self._dirty.add(row)
        self._version += 1

    def _settle_rows(self) -> None:
        """Recompute what the rows that learnt something accept."""
        for row in sorted(self._dirty):
            x, known = self._accept(row)
            if np.any(x != self._x[row]):
                self._changed[row] = self.round + 1
            self._x[row], self._known[row] = x, known
        self._dirty = set()

    def _accept(self, row: int) -> tuple[Bool, Bool]:
        """A row → its accepted (x, known) from its own knowledge and what it holds."""
        q, j = int(self._obs[row]), int(self._tgt[row])
        ones = np.zeros(self.kappa, dtype=np.int64)
        zeros = np.zeros(self.kappa, dtype=np.int64)
        if self.signed:
            gone = self.excluded[self.ids[q]]
            skip = {self.ids[j], self.ids[q]}
            for signer, c in self._store[row].items():
                if signer in skip or signer in gone:
                    continue
                known = np.array(c.claim.known, dtype=bool)
                value = np.array(c.claim.x, dtype=bool)
                ones += known & value
                zeros += known & ~value
        else:
            for k, (value, known) in self._reported[row].items():
                if k in self._faulty[row]:
                    continue
                ones += known & value
                zeros += known & ~value
        one, zero = ones >= self.f + 1, zeros >= self.f + 1
        own_x, own_known = self._own_x[row], self._own_known[row]
        conflict = one & zero & ~own_known
        against = own_known & ((own_x & zero) | (~own_x & one))
        for kind, hit in (("conflict", conflict), ("contradicts own", against)):
            for sub in np.flatnonzero(hit).tolist():
                alarm = Alarm(kind, self.ids[q], self.ids[j], int(sub), ())
                if alarm not in self._raised:
                    self._raised.add(alarm)
                    self.alarms.append(alarm)
        known = own_known | (one ^ zero)
        x = np.where(own_known, own_x, one & ~zero)
        return np.asarray(x, dtype=np.bool_), np.asarray(known, dtype=np.bool_)

    def _count(self, reason: str, k: int = 1) -> None:
        self.counts[reason] = self.counts.get(reason, 0) + k
