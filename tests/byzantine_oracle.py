"""An explicit-state reference of the resilient consensus, written from its specification.

One target j and one period, in plain Python (sets, dicts and tuples; no numpy), for clarity
rather than speed. What goes in is a :class:`Case`: the robots 0 … n−1, the target, its members
(the observers that measure it), a symmetric adjacency, each member's own knowledge (``x0``,
``exact``), the liars with a strategy each, which copies the network loses, how many rounds
to run and whether robots re-send their whole store each round (an unreliable transport).
What comes out is an :class:`Outcome`: per correct member the accepted vector (1, 0 or None:
unknown), after the last round and after every round, its alarms and the signers it excluded.

- :func:`run_signed`: certified propagation of signed claims (Dolev–Strong / Koo). Signatures
  are abstract: a :class:`Claim` is a tuple naming its signer, with ``sig`` "valid" (it
  verifies), "forged" (it names a signer but does not verify) or "none" (unsigned). A liar can
  make a valid claim only in its own name; it may relay, drop or replay valid claims of others.
- :func:`run_unsigned`: f+1 agreeing neighbours (CPA, Koo 2004): every member sends its current
  accepted row each round; links are authenticated (a receiver knows who sent what), so there is
  no forging in this variant.
- :func:`signed_bound`, :func:`unsigned_bound`: the closed-form liveness bounds t*(r, l).

A round t (0, 1, …) is: every robot sends, the copies not lost are delivered, every receiver
updates; ``history[t + 1]`` is the accepted vectors after round t, ``history[0]`` those before
any exchange (the own knowledge alone). Receivers take the copies in sender order, and of one
bundle its proofs before its claims. Choices where the specification leaves room:

- a proof of equivocation is checked, kept and forwarded (once) by every robot that receives
  it, member of the target's consensus or not, since exclusion is of a robot for the run;
- a claim about a target the receiver does not measure is ignored before it is checked;
- unsigned, a neighbour that reports both values of a sub-event is no longer counted, without
  an alarm (nothing proves it to anyone else), and counted as "contradicting reports";
- ``counts`` are those of the correct robots (and of the target unless it lies).

Liar strategies (a liar knows the truth s; "all" = every sub-event claimed known):

========================  ================================================================
``flip``                  claims ¬s, all known
``always-1``              claims 1, all known
``always-0``              claims 0, all known
``equivocate``            signed: ¬s to every other neighbour, s to the rest (two valid
                          claims); unsigned: ¬s and s alternating over rounds and neighbours
``drop``                  sends nothing, relays nothing
``replay``                signed: valid claims of the previous period (its own and every
                          member's, ¬s, all known) besides its honest claim; unsigned: a row
                          of the previous period (dropped as old)
``forge``                 signed only: claims ¬s in every other member's name (not verifying),
                          one unsigned, one by an unknown signer and a false proof that the
                          first other member equivocated, besides its honest claim
``false-coverage``        claims its own x0 with every sub-event known (its zeros as exact)
========================  ================================================================

Every liar except ``drop`` sends its lie in every round and relays every distinct valid claim
of another signer that it has heard (both claims of an equivocator too): each once, in the
round after it heard it, or all of them in every round with ``resend``. It relays no proofs.
The target may lie too (``target_lies``): it sends claims (or rows) of all ones in its own name,
which nobody counts.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

Bits = tuple[bool, ...]
Value = int | None  # an accepted sub-event: 1, 0 or None (unknown)

STRATEGIES = (
    "flip",
    "always-1",
    "always-0",
    "equivocate",
    "drop",
    "replay",
    "forge",
    "false-coverage",
)
UNSIGNED_STRATEGIES = tuple(s for s in STRATEGIES if s != "forge")

TEAM, SESSION, PERIOD = "team", "s1", 5


# --- inputs -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One target's consensus in one period.

    ``adjacency``: per robot, the set of its neighbours (symmetric, no self loops).
    ``x0``/``exact``: per member, its lower approximation and where it is exact (κ bits each).
    ``truth``: the target's true sub-events s (liars lie about them). ``liars``: robot →
    strategy, robots other than the target, at most f of them unless ``beyond`` (outside the
    guarantee, to compare runs). ``lost``: the copies (round, sender, receiver) the network
    loses. ``rounds``: how many rounds to run. ``resend``: robots re-send their whole
    store every round (as over an unreliable transport) instead of only what is new.
    """

    n: int
    target: int
    members: frozenset[int]
    adjacency: tuple[frozenset[int], ...]
    x0: Mapping[int, Bits]
    exact: Mapping[int, Bits]
    truth: Bits
    f: int
    liars: Mapping[int, str] = field(default_factory=dict)
    lost: frozenset[tuple[int, int, int]] = frozenset()
    rounds: int | None = None
    resend: bool = False
    target_lies: bool = False
    beyond: bool = False  # allow more than f liars: outside the guarantee, to compare runs

    def __post_init__(self) -> None:
        """Check the case is one the specification describes."""
        if self.target in self.members:
            raise ValueError("the target is never a member of its own consensus")
        if self.target in self.liars:
            raise ValueError("the target lies through target_lies, not as one of the liars")
        if len(self.liars) > self.f and not self.beyond:
            raise ValueError(f"{len(self.liars)} liars; at most f = {self.f}")
        for a in range(self.n):
            if a in self.adjacency[a] or any(a not in self.adjacency[b] for b in self.adjacency[a]):
                raise ValueError("the adjacency is symmetric without self loops")
        for s in self.liars.values():
            if s not in STRATEGIES:
                raise ValueError(f"unknown strategy {s!r}")
        if set(self.x0) != set(self.members) or set(self.exact) != set(self.members):
            raise ValueError("x0 and exact are given for the members, exactly")

    @property
    def kappa(self) -> int:
        return len(self.truth)

    @property
    def correct(self) -> frozenset[int]:
        """The correct members."""
        return frozenset(m for m in self.members if m not in self.liars)

    @property
    def run_rounds(self) -> int:
        """The rounds to run: given, or n (more than any fixed point needs)."""
        return self.n if self.rounds is None else self.rounds

    def known(self, i: int) -> Bits:
        """Member i's own known mask: x0 ∨ exact (a measured 1 is exact too)."""
        return tuple(a or b for a, b in zip(self.x0[i], self.exact[i], strict=True))

    def own(self, i: int) -> tuple[Value, ...]:
        """Member i's own knowledge as values: x0 where known, None elsewhere."""
        return tuple(int(x) if k else None for x, k in zip(self.x0[i], self.known(i), strict=True))


def knowledge(truth: Bits, views: Sequence[str], ones: Sequence[bool]) -> tuple[Bits, Bits]:
    """The truth s (κ,), a member's view of each sub-event ("whole", "partial" or "none") and
    the measured ones of its partial views → its (x0, exact): exact and equal to s where it
    sees wholly; a partial view holds a measured 1 only where s is 1 (and ``ones`` says so)."""
    x0, exact = [], []
    for s, view, one in zip(truth, views, ones, strict=True):
        exact.append(view == "whole")
        x0.append(s if view == "whole" else (view == "partial" and s and one))
    return tuple(x0), tuple(exact)


def symmetric(n: int, edges: Iterable[tuple[int, int]]) -> tuple[frozenset[int], ...]:
    """Undirected edges among 0 … n−1 → each robot's neighbours."""
    out: list[set[int]] = [set() for _ in range(n)]
    for a, b in edges:
        if a != b:
            out[a].add(b)
            out[b].add(a)
    return tuple(frozenset(s) for s in out)


# --- outputs ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Alarm:
    """An alarm raised by ``robot`` about ``target``: kind "equivocation" (``subevent`` None),
    "conflict" (f+1 signers or neighbours each way: unknown) or "contradiction" (an f+1
    certificate against the own value, which is kept); ``signers``: who is implicated."""

    kind: str
    robot: int
    target: int
    subevent: int | None
    signers: frozenset[int]


@dataclass
class Outcome:
    """Per correct member: ``accepted`` after the last round, ``history`` (round → accepted
    after that many rounds), its ``alarms`` (in the order raised, each once per sub-event or
    equivocating signer), the signers (or neighbours) it ``excluded``, and ``counts`` of what
    it refused by reason."""

    accepted: dict[int, tuple[Value, ...]]
    history: list[dict[int, tuple[Value, ...]]]
    alarms: dict[int, list[Alarm]]
    excluded: dict[int, frozenset[int]]
    counts: dict[str, int]

    def resolved_at(self, r: int, sub: int) -> int | None:
        """The first round count after which member r's sub-event ``sub`` is known and stays
        known to the end (None: unknown at the end)."""
        if self.history[-1][r][sub] is None:
            return None
        t = len(self.history) - 1
        while t > 0 and self.history[t - 1][r][sub] is not None:
            t -= 1
        return t

    def rounds(self) -> int:
        """The number of rounds after which no correct member's accepted ones change (as eq. 8's
        ``rounds``: its x only)."""
        last = 0
        for t in range(1, len(self.history)):
            if any(
                _ones(self.history[t][r]) != _ones(self.history[t - 1][r]) for r in self.accepted
            ):
                last = t
        return last


def _count(counts: dict[str, int], reason: str) -> None:
    counts[reason] = counts.get(reason, 0) + 1


def _ones(row: tuple[Value, ...]) -> tuple[bool, ...]:
    return tuple(v == 1 for v in row)


# --- the signed variant -------------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """(team, session, period, target, signer, x, known) and how it is signed: ``sig`` is
    "valid" (verifies against the signer's key), "forged" (does not) or "none"."""

    team: str
    session: str
    period: int
    target: int
    signer: int
    x: Bits
    known: Bits
    sig: str = "valid"

    def content(self) -> tuple[Bits, Bits]:
        return self.x, self.known


@dataclass(frozen=True)
class Evidence:
    """Two claims of one signer about one target and period that differ."""

    first: Claim
    second: Claim


Item = Claim | Evidence


def _refusal(c: Claim, n: int) -> str | None:
    """Why a receiver refuses a claim, or None if it is valid (checked in the specification's
    order: unsigned, unknown signer, forged, replayed)."""
    if c.sig == "none":
        return "unsigned"
    if not 0 <= c.signer < n:
        return "unknown signer"
    if c.sig != "valid":
        return "forged"
    if (c.team, c.session, c.period) != (TEAM, SESSION, PERIOD):
        return "replayed"
    return None


def _claim(case: Case, signer: int, x: Bits, known: Bits, *, period: int = PERIOD,
           sig: str = "valid") -> Claim:  # fmt: skip
    return Claim(TEAM, SESSION, period, case.target, signer, x, known, sig)


class _SignedMember:
    """What one robot holds: its store (signer → the first valid claim; empty if it does not
    measure the target), whom it excluded, the items to send next round, its alarms; and, for
    a liar's relays, every distinct valid claim of another signer it heard (``heard``, those of
    the last round ``heard_fresh``). Every robot checks, keeps and forwards proofs: exclusion is
    of a robot, for the run, not of one target's consensus."""

    def __init__(self, case: Case, me: int) -> None:
        self.case, self.me = case, me
        self.member = me in case.members
        own = [_claim(case, me, case.x0[me], case.known(me))] if self.member else []
        self.store: dict[int, Claim] = dict.fromkeys([me] if own else [], *own)
        self.evidence: dict[int, Evidence] = {}
        self.excluded: set[int] = set()
        self.fresh: list[Item] = list(own)  # round 0 sends the own claim
        self.next: list[Item] = []
        self.alarms: list[Alarm] = []
        self._raised: set[tuple[str, int | None, frozenset[int]]] = set()
        self.heard: list[Claim] = []
        self.heard_fresh: list[Claim] = []
        self._heard_next: list[Claim] = []

    def outgoing(self, resend: bool) -> list[Item]:
        """This round's items: what was first stored last round, or everything held."""
        if resend:
            return [*self.store.values(), *self.evidence.values()]
        return list(self.fresh)

    def receive(self, item: Item, counts: dict[str, int]) -> None:
        """One item received: refuse and count, store, or prove an equivocation."""
        if isinstance(item, Evidence):
            self._evidence(item, counts)
            return
        if not self.member or item.target != self.case.target:
            return  # not this robot's consensus: ignored before anything is checked
        reason = _refusal(item, self.case.n)
        if reason is not None:
            _count(counts, reason)
            return
        s = item.signer
        if s != self.me and item not in self.heard:
            self.heard.append(item)
            self._heard_next.append(item)
        if s in self.excluded:
            return
        held = self.store.get(s)
        if held is None:
            self.store[s] = item
            self.next.append(item)
        elif held.content() != item.content():
            self._exclude(Evidence(held, item))

    def _evidence(self, e: Evidence, counts: dict[str, int]) -> None:
        a, b = e.first, e.second
        if a.signer in self.excluded:
            return  # proven already: nothing to check
        bad = _refusal(a, self.case.n) or _refusal(b, self.case.n)
        same = (a.team, a.session, a.period, a.target, a.signer) == (
            b.team, b.session, b.period, b.target, b.signer)  # fmt: skip
        if bad is not None or not same or a.content() == b.content():
            _count(counts, "false proof")
            return
        self._exclude(e)

    def _exclude(self, e: Evidence) -> None:
        """Exclude an equivocator and forward the proof, whether this member found it (two
        claims received) or received it: proofs flood as claims do."""
        s = e.first.signer
        if s in self.excluded:
            return
        self.excluded.add(s)
        self.evidence[s] = e
        self.next.append(e)
        self.alarm("equivocation", None, frozenset({s}))

    def alarm(self, kind: str, sub: int | None, signers: frozenset[int]) -> None:
        key = (kind, sub, signers if sub is None else frozenset())  # once per sub-event/signer
        if key not in self._raised:
            self._raised.add(key)
            self.alarms.append(Alarm(kind, self.me, self.case.target, sub, signers))

    def end_round(self) -> None:
        self.fresh, self.next = self.next, []
        self.heard_fresh, self._heard_next = self._heard_next, []

    def relays(self, resend: bool) -> list[Claim]:
        """A liar's relays this round (see the module's docstring)."""
        return list(self.heard if resend else self.heard_fresh)

    def accepted(self) -> tuple[Value, ...]:
        """The accept rule on the current store (alarms raised as a side effect)."""
        case, f, out = self.case, self.case.f, []
        own = case.own(self.me)
        for sub in range(case.kappa):
            signers: dict[int, set[int]] = {0: set(), 1: set()}
            for s, c in self.store.items():
                if s in (case.target, self.me) or s in self.excluded or not c.known[sub]:
                    continue
                signers[int(c.x[sub])].add(s)
            cert = [v for v in (0, 1) if len(signers[v]) >= f + 1]
            if own[sub] is not None:
                if 1 - own[sub] in cert:
                    self.alarm("contradiction", sub, frozenset(signers[1 - own[sub]]))
                out.append(own[sub])
            elif len(cert) == 2:
                self.alarm("conflict", sub, frozenset(signers[0] | signers[1]))
                out.append(None)
            else:
                out.append(cert[0] if cert else None)
        return tuple(out)


def _not_truth(truth: Bits) -> Bits:
    return tuple(not s for s in truth)


def _all(case: Case, value: bool) -> Bits:
    return (value,) * case.kappa


def signed_lie(case: Case, liar: int, to: int, t: int) -> list[Item]:
    """The claims (and proofs) a liar sends to neighbour ``to`` in round t besides its
    relays."""
    strategy, every = case.liars[liar], _all(case, True)
    lie = {"flip": _not_truth(case.truth), "always-1": _all(case, True),
           "always-0": _all(case, False)}  # fmt: skip
    if strategy in lie:
        return [_claim(case, liar, lie[strategy], every)]
    if strategy == "false-coverage":
        return [_claim(case, liar, case.x0[liar], every)]
    if strategy == "equivocate":
        odd = sorted(case.adjacency[liar]).index(to) % 2 == 1
        return [_claim(case, liar, case.truth if odd else _not_truth(case.truth), every)]
    honest = _claim(case, liar, case.x0[liar], case.known(liar))
    if strategy == "replay":
        old = [_claim(case, m, _not_truth(case.truth), every, period=PERIOD - 1)
               for m in sorted(case.members)]  # fmt: skip
        return [honest, *old]
    if strategy == "forge":
        forged = [_claim(case, m, _not_truth(case.truth), every, sig="forged")
                  for m in sorted(case.members) if m != liar]  # fmt: skip
        unsigned = _claim(case, liar, _not_truth(case.truth), every, sig="none")
        stranger = _claim(case, case.n, _not_truth(case.truth), every)
        framed: list[Item] = [Evidence(replace(c, x=case.truth), c) for c in forged[:1]]
        return [honest, *forged, unsigned, stranger, *framed]
    return []  # drop


def run_signed(case: Case) -> Outcome:
    """The signed variant on a case → its outcome (see the module's docstring)."""
    members = {m: _SignedMember(case, m) for m in range(case.n)}
    correct = sorted(case.correct)
    counts: dict[str, int] = {}
    history = [{r: members[r].accepted() for r in correct}]
    for t in range(case.run_rounds):
        sends: list[tuple[int, int, list[Item]]] = []
        for u in range(case.n):
            for q in sorted(case.adjacency[u]):
                items = _signed_items(case, members, u, q, t)
                if items and (t, u, q) not in case.lost:
                    sends.append((u, q, items))
        for _, q, items in sends:  # in sender order; of one bundle, proofs first
            proofs = [i for i in items if isinstance(i, Evidence)]
            honest = q not in case.liars and not (q == case.target and case.target_lies)
            for item in [*proofs, *(i for i in items if isinstance(i, Claim))]:
                members[q].receive(item, counts if honest else {})  # a liar's are not counted
        for m in members.values():
            m.end_round()
        history.append({r: members[r].accepted() for r in correct})
    return Outcome(
        accepted=dict(history[-1]),
        history=history,
        alarms={r: list(members[r].alarms) for r in correct},
        excluded={r: frozenset(members[r].excluded) for r in correct},
        counts=counts,
    )


def _signed_items(
    case: Case, members: dict[int, _SignedMember], u: int, q: int, t: int
) -> list[Item]:
    """What robot u sends to its neighbour q in round t."""
    if u == case.target and case.target_lies:
        return [_claim(case, u, _all(case, True), _all(case, True))]
    if u not in case.liars:  # correct; one that does not measure the target sends proofs only
        return members[u].outgoing(case.resend)
    if case.liars[u] == "drop":
        return []
    return [*signed_lie(case, u, q, t), *members[u].relays(case.resend)]


# --- the unsigned variant -----------------------------------------------------------------------


@dataclass(frozen=True)
class Row:
    """A plain row about the target: ``x`` (the accepted ones), ``w`` (the accepted mask), and
    the period it belongs to."""

    x: Bits
    w: Bits
    period: int = PERIOD


def _row(values: Sequence[Value]) -> Row:
    return Row(tuple(v == 1 for v in values), tuple(v is not None for v in values))


def unsigned_lie(case: Case, liar: int, to: int, t: int) -> Row | None:
    strategy, every = case.liars[liar], _all(case, True)
    if strategy == "flip":
        return Row(_not_truth(case.truth), every)
    if strategy in ("always-1", "always-0"):
        return Row(_all(case, strategy == "always-1"), every)
    if strategy == "false-coverage":
        return Row(case.x0[liar], every)
    if strategy == "equivocate":
        flip = (sorted(case.adjacency[liar]).index(to) + t) % 2 == 0
        return Row(_not_truth(case.truth) if flip else case.truth, every)
    if strategy == "replay":
        return Row(_not_truth(case.truth), every, PERIOD - 1)
    if strategy == "forge":
        raise ValueError("forge needs signatures: the unsigned variant's links are authenticated")
    return None  # drop


class _UnsignedMember:
    """A correct member: per neighbour and sub-event the values it reported known, the
    neighbours it stopped counting, its alarms."""

    def __init__(self, case: Case, me: int) -> None:
        self.case, self.me = case, me
        self.reported: dict[int, list[set[int]]] = {}
        self.excluded: set[int] = set()
        self.alarms: list[Alarm] = []
        self._raised: set[tuple[str, int | None, frozenset[int]]] = set()

    def receive(self, k: int, row: Row, counts: dict[str, int]) -> None:
        if row.period != PERIOD:
            _count(counts, "old period" if row.period < PERIOD else "future period")
            return
        if k == self.case.target:
            return
        seen = self.reported.setdefault(k, [set() for _ in range(self.case.kappa)])
        for sub in range(self.case.kappa):
            if row.x[sub] or row.w[sub]:
                seen[sub].add(int(row.x[sub]))
                if len(seen[sub]) == 2 and k not in self.excluded:
                    self.excluded.add(k)  # no alarm: the proof is not transferable
                    _count(counts, "contradicting reports")

    def alarm(self, kind: str, sub: int | None, who: frozenset[int]) -> None:
        key = (kind, sub, frozenset())  # once per sub-event
        if key not in self._raised:
            self._raised.add(key)
            self.alarms.append(Alarm(kind, self.me, self.case.target, sub, who))

    def accepted(self) -> tuple[Value, ...]:
        f, out = self.case.f, []
        own = self.case.own(self.me)
        for sub in range(self.case.kappa):
            said: dict[int, set[int]] = {0: set(), 1: set()}
            for k, seen in self.reported.items():
                if k not in self.excluded:
                    for v in seen[sub]:
                        said[v].add(k)
            cert = [v for v in (0, 1) if len(said[v]) >= f + 1]
            if own[sub] is not None:
                if 1 - own[sub] in cert:
                    self.alarm("contradiction", sub, frozenset(said[1 - own[sub]]))
                out.append(own[sub])
            elif len(cert) == 2:
                self.alarm("conflict", sub, frozenset(said[0] | said[1]))
                out.append(None)
            else:
                out.append(cert[0] if cert else None)
        return tuple(out)


def run_unsigned(case: Case) -> Outcome:
    """The unsigned variant on a case → its outcome (see the module's docstring)."""
    correct = sorted(case.correct)
    # liars receive too, as correct members do (only what they refuse is seen: their counts)
    members = {r: _UnsignedMember(case, r) for r in sorted(case.members)}
    counts: dict[str, int] = {}
    now = {r: members[r].accepted() for r in correct}
    history = [dict(now)]
    for t in range(case.run_rounds):
        for u in range(case.n):
            for q in sorted(case.adjacency[u]):
                row = _unsigned_row(case, now, u, q, t)
                if row is None or (t, u, q) in case.lost:
                    continue
                if q in members:
                    members[q].receive(u, row, counts if q in case.correct else {})
                elif row.period != PERIOD and not (q == case.target and case.target_lies):
                    # a bundle of another period is refused by anyone
                    _count(counts, "old period" if row.period < PERIOD else "future period")
        now = {r: members[r].accepted() for r in correct}
        history.append(dict(now))
    return Outcome(
        accepted=dict(now),
        history=history,
        alarms={r: list(members[r].alarms) for r in correct},
        excluded={r: frozenset(members[r].excluded) for r in correct},
        counts=counts,
    )


def _unsigned_row(
    case: Case, now: dict[int, tuple[Value, ...]], u: int, q: int, t: int
) -> Row | None:
    if u == case.target:
        return Row(_all(case, True), _all(case, True)) if case.target_lies else None
    if u in case.liars:
        return unsigned_lie(case, u, q, t)
    if u in now:
        return _row(now[u])
    return None  # not a member


# --- closed forms -------------------------------------------------------------------------------


def hops(adjacency: Sequence[frozenset[int]], among: frozenset[int], source: int) -> dict[int, int]:
    """Breadth-first hop distances from ``source`` over the links among ``among``."""
    dist = {source: 0}
    queue = deque([source])
    while queue:
        a = queue.popleft()
        for b in sorted(adjacency[a]):
            if b in among and b not in dist:
                dist[b] = dist[a] + 1
                queue.append(b)
    return dist


def signed_bound(case: Case, r: int, sub: int) -> float:
    """t*(r, l), signed: 0 if r knows l itself, else the (f+1)-th smallest hop distance in G_C
    (the links among correct members) from r to a correct member s ≠ r that knows l itself;
    infinity if fewer than f+1 are reachable."""
    if case.known(r)[sub]:
        return 0
    dist = hops(case.adjacency, case.correct, r)
    d = sorted(dist[s] for s in case.correct if s != r and s in dist and case.known(s)[sub])
    return d[case.f] if len(d) > case.f else float("inf")


def unsigned_bound(case: Case, r: int, sub: int) -> float:
    """t*(r, l), unsigned: the first t with r ∈ A_t, A_0 = the correct members knowing l
    themselves, A_{t+1} = A_t ∪ {c ∈ C : |N(c) ∩ A_t| ≥ f+1}; infinity if never."""
    reached = {c for c in case.correct if case.known(c)[sub]}
    t = 0
    while r not in reached:
        grown = reached | {
            c for c in case.correct if len(case.adjacency[c] & reached) >= case.f + 1
        }
        if grown == reached:
            return float("inf")
        reached, t = grown, t + 1
    return t


def diameter_among(adjacency: Sequence[frozenset[int]], among: frozenset[int]) -> float:
    """The diameter of the graph induced on ``among`` (infinity if it is disconnected)."""
    worst = 0
    for a in among:
        dist = hops(adjacency, among, a)
        if len(dist) < len(among):
            return float("inf")
        worst = max(worst, *dist.values())
    return worst
