"""Liars in a simulated team: robots that send something else than their honest bundles.

A :class:`Liar` is a robot, a strategy (:data:`STRATEGIES`), a window of the run in seconds and
the targets it lies ``about`` (None: every target it measures; its own id: about itself). What it
sends is decided per bundle and per receiver by :meth:`LiarState.lie`, from what it would
honestly send, in the three kinds of consensus (``mode``):

- ``"signed"``: :class:`~rulec.runtime.resilient.ResilientProtocol` with signed claims. The liar
  signs its lies with its own key (it holds no other); it relays the other claims and proofs it
  holds as a correct robot does (except ``drop``).
- ``"unsigned"``: the resilient protocol without keys: rows x (accepted ones) and w (where x is
  exact) per target.
- ``"off"``: plain eq. (8) (:class:`~rulec.runtime.protocol.Protocol`): rows x and w, OR-ed by
  the receivers. There one liar is enough: a false 1 is OR-ed into every row that does not see
  the sub-event, a false w makes unseen zeros exact, a stale row of an old period passes for this
  period's, a target's rows about itself are believed.

The liar's *own knowledge* of a target j is its lower approximation x0 and where it is exact k0
(x0 ⊆ k0), as the protocol held them before the period's first exchange; for a target it lies
about, with "all" the mask of every sub-event:

================  ======================================================================
``flip``          x = ¬x0, known = all (what it does not know is claimed occupied)
``always-1``      x = all, known = all
``always-0``      x = none, known = all
``false-coverage``  x = x0, known = all: its unseen zeros claimed exact
``equivocate``    the ``flip`` lie to the neighbours at even positions of its sorted
                  neighbours, its honest knowledge to the others (signed: two valid claims
                  of one slot, a proof of equivocation once both meet)
``drop``          nothing about j, its own or relayed; nothing at all when it lies about
                  every target (no bundle)
``replay``        signed: its honest claims and, besides, the claims about j it held in the
                  previous period (valid signatures, of an old period); rows: its last row
                  about j of the previous period sent as this period's (none before it has one)
``forge``         signed: its honest claims and, besides, the ``flip`` claim in the name of
                  every other robot of the period (not the target), signed with its own key;
                  rows: a link names its sender, so a row in another's name is its own: as
                  ``flip``
================  ======================================================================

About itself (its own id in ``about``) its own knowledge is nothing (x0 = k0 = none): ``always-0``
and ``false-coverage`` say its regions are empty, ``flip`` and ``always-1`` that they are full;
rows or claims about itself are added to its bundles (plain eq. (8) believes them; the resilient
protocol never counts a target about itself).

A liar's own protocol runs honestly beside its lies, so it sees them come back and would prove
itself an equivocator: a liar never sends a proof against itself.

Every lie is a function of the liar's honest bundle, its own knowledge, the period, the receiver
and (``replay``) the previous period — never of the round: a round in which nothing changes is
followed by rounds in which nothing changes, so the in-process fixed-point shortcut (a reliable
transport's quiet round ends the period) stays valid with liars.

:class:`Liars` is a transport placed under the fault plan (``FaultyTransport(Liars(
InProcessTransport(links), …), plan)``) or over the in-process transport alone: of the copies the
inner transport delivers, those whose sender is an active liar are replaced by what the liar sends
that receiver (or dropped). Over Zenoh the same :meth:`LiarState.rewrite` is the
:class:`~rulec.runtime.zenoh_transport.ZenohTransport`'s ``rewrite`` hook of a liar's node.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from numpy.typing import NDArray

from rulec.runtime.claims import Claim, SignedClaim
from rulec.runtime.protocol import Bundle, Delivery, Messages

if TYPE_CHECKING:
    from rulec.runtime.keys import Keyring
    from rulec.runtime.protocol import ConsensusRounds, Transport
    from rulec.runtime.resilient import ResilientProtocol

__all__ = [
    "MODES",
    "STRATEGIES",
    "Liar",
    "LiarPlan",
    "LiarState",
    "Liars",
    "node_liar",
    "plan_json",
    "plan_of",
]

Bool = NDArray[np.bool_]
Int = NDArray[np.int64]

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
MODES = ("signed", "unsigned", "off")
TOLERANCE = 1e-9  # seconds, as the fault plan's windows


@dataclass(frozen=True)
class Liar:
    """Robot ``robot`` lies with ``strategy`` during [start, end) (seconds) about the targets
    ``about`` (None: every target it measures; its own id: about itself)."""

    robot: str
    strategy: str
    start: float = 0.0
    end: float = math.inf
    about: frozenset[str] | None = None

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise ValueError(f"unknown liar strategy {self.strategy!r}; one of {STRATEGIES}")
        if not (math.isfinite(self.start) and self.start >= 0 and self.end > self.start):
            raise ValueError(f"liar {self.robot!r}: the window needs 0 <= start < end")

    def active(self, period: int, period_s: float) -> bool:
        """Whether the liar lies in ``period`` (t = period · period_s in [start, end))."""
        t = period * period_s
        return self.start - TOLERANCE <= t < self.end - TOLERANCE


@dataclass(frozen=True)
class LiarPlan:
    """The liars of a run, by robot, and the period T in seconds that places their windows."""

    liars: tuple[Liar, ...] = ()
    period: float = 1.0

    def __post_init__(self) -> None:
        robots = [x.robot for x in self.liars]
        if len(set(robots)) != len(robots):
            raise ValueError("a robot lies with one strategy")

    def robots(self) -> frozenset[str]:
        return frozenset(x.robot for x in self.liars)

    def active(self, period: int) -> tuple[Liar, ...]:
        """The liars that lie in ``period``."""
        return tuple(x for x in self.liars if x.active(period, self.period))

    def of(self, robot: str) -> Liar | None:
        return next((x for x in self.liars if x.robot == robot), None)


@dataclass
class _Period:
    """What a liar knows in one period: its own knowledge by target (x0, k0), its neighbours
    sorted, the period's ids, its honest claims and rows of the period by target."""

    period: int
    started: int
    own: dict[str, tuple[Bool, Bool]]
    neighbours: tuple[str, ...]
    ids: tuple[str, ...]
    claims: dict[str, dict[str, SignedClaim]] = field(default_factory=dict)
    rows: dict[str, tuple[Bool, Bool]] = field(default_factory=dict)


class LiarState:
    """One liar's lies, bundle by bundle (see the module's docstring).

    ``kappa``: sub-events per target; ``mode``: ``signed``, ``unsigned`` or ``off``; ``keys``: a
    keyring with the liar's private key (signed); ``team``, ``session``: those of the claims.
    :meth:`rewrite` (bundle, receiver, protocol) is the hook: the protocol tells the liar its own
    knowledge when a period starts; :meth:`lie` does the same from what :meth:`know` was told.
    """

    def __init__(
        self,
        liar: Liar,
        kappa: int,
        mode: str,
        *,
        keys: Keyring | None = None,
        team: str = "rulec",
        session: str = "",
        period_s: float = 1.0,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode is one of {MODES}, not {mode!r}")
        if mode == "signed" and (keys is None or liar.robot not in keys):
            raise ValueError(f"a liar of signed claims needs its own key ({liar.robot!r})")
        self.liar, self.kappa, self.mode = liar, int(kappa), mode
        self.keys, self.team, self.session = keys, team, session
        self.period_s = float(period_s)
        self._now: _Period | None = None
        self._before: _Period | None = None
        self._signed: dict[tuple[int, str, str, bytes], SignedClaim] = {}
        self._key: Ed25519PrivateKey | None = None
        self.counts: dict[str, int] = {}

    # --- what the liar knows -------------------------------------------------------------------

    def know(
        self,
        period: int,
        own: Mapping[str, tuple[Bool, Bool]],
        neighbours: Iterable[str],
        ids: Sequence[str],
        started: int = 0,
    ) -> None:
        """A period begins: the liar's own knowledge by target (x0, known) (κ,) each, its
        neighbours and the period's ids."""
        if self._now is not None and self._now.period < period:
            self._before = self._now
        elif self._now is not None and self._now.period > period:
            self._before = None  # another run from its start
        known = {
            t: (np.asarray(x, dtype=bool), np.asarray(k, dtype=bool) | np.asarray(x, dtype=bool))
            for t, (x, k) in own.items()
        }
        self._now = _Period(
            int(period),
            int(started),
            known,
            tuple(sorted(set(neighbours) - {self.liar.robot})),
            tuple(ids),
        )
        if len(self._signed) > 4096:
            self._signed.clear()

    def _refresh(self, protocol: ConsensusRounds) -> None:
        """Read the liar's own knowledge from a protocol whose period has just begun."""
        now = self._now
        if now is not None and now.period == protocol.period and now.started == protocol.started:
            return
        ids = protocol.ids
        me = ids.index(self.liar.robot) if self.liar.robot in ids else -1
        obs, tgt, x, known, _ = protocol.rows()
        own = {
            ids[int(t)]: (x[r], known[r])
            for r, t in enumerate(np.asarray(tgt).tolist())
            if int(obs[r]) == me
        }
        neighbours = protocol.neighbours().get(self.liar.robot, frozenset())
        self.know(protocol.period, own, neighbours, ids, protocol.started)

    def active(self, period: int) -> bool:
        return self.liar.active(period, self.period_s)

    def rewrite(self, bundle: Bundle, receiver: str, protocol: ConsensusRounds) -> Bundle | None:
        """The hook of a transport: the liar's honest bundle, a receiver and the protocol that
        made the bundle → what the liar sends that receiver (None: nothing)."""
        self._refresh(protocol)
        return self.lie(bundle, receiver)

    # --- the lies ------------------------------------------------------------------------------

    def lie(self, bundle: Bundle, receiver: str) -> Bundle | None:
        """The liar's honest bundle and a receiver → what it sends the receiver in its place
        (None: nothing); the bundle itself outside the liar's window."""
        now = self._now
        if now is None or bundle.sender != self.liar.robot or bundle.period != now.period:
            return bundle
        self._note(now, bundle)
        if not self.active(bundle.period):
            return bundle
        about = self._about(now)
        if self.liar.strategy == "drop" and self.liar.about is None:
            self._count("withheld")
            return None
        self._count("lies")
        if self.mode == "signed":
            return self._signed_lie(now, bundle, receiver, about)
        return self._row_lie(now, bundle, receiver, about)

    def _about(self, now: _Period) -> tuple[str, ...]:
        """The targets lied about this period, in the period's id order."""
        if self.liar.about is None:
            return tuple(t for t in now.ids if t in now.own)
        me = self.liar.robot
        return tuple(t for t in now.ids if t in self.liar.about and (t in now.own or t == me))

    def _note(self, now: _Period, bundle: Bundle) -> None:
        """Keep what the liar honestly sends in the period (for ``replay`` in the next)."""
        for c in bundle.claims:
            now.claims.setdefault(c.claim.target, {})[c.claim.signer] = c
        for r, t in enumerate(bundle.targets):
            now.rows[t] = (np.array(bundle.x[r]), np.array(bundle.w[r]))

    def _own(self, now: _Period, target: str) -> tuple[Bool, Bool]:
        """(x0, known) of a target; nothing about itself."""
        if target == self.liar.robot or target not in now.own:
            z = np.zeros(self.kappa, dtype=bool)
            return z, z.copy()
        return now.own[target]

    def _content(self, now: _Period, target: str, receiver: str) -> tuple[Bool, Bool] | None:
        """The (x, known) the liar claims of a target to a receiver; None: nothing."""
        x0, k0 = self._own(now, target)
        every = np.ones(self.kappa, dtype=bool)
        s = self.liar.strategy
        if s == "equivocate":
            at = now.neighbours.index(receiver) if receiver in now.neighbours else 0
            s = "flip" if at % 2 == 0 else "honest"
        if s in ("flip", "forge"):
            return ~x0, every
        if s == "always-1":
            return every.copy(), every
        if s == "always-0":
            return np.zeros(self.kappa, dtype=bool), every
        if s == "false-coverage":
            return x0.copy(), every
        if s == "honest":
            return x0.copy(), k0.copy()
        return None  # drop; replay is handled by the callers

    def _signed_lie(
        self, now: _Period, bundle: Bundle, receiver: str, about: tuple[str, ...]
    ) -> Bundle:
        me, s = self.liar.robot, self.liar.strategy
        lied = set(about)
        claims: list[SignedClaim] = []
        for c in bundle.claims:
            t = c.claim.target
            if t not in lied or s in ("replay", "forge"):
                claims.append(c)  # its honest claims, besides which it lies
            elif s != "drop" and c.claim.signer != me:
                claims.append(c)  # relays, as a correct robot
        evidence = tuple(  # never a proof against itself (its honest part holds its lies)
            e
            for e in bundle.evidence
            if e.signer != me and not (s == "drop" and e.first.claim.target in lied)
        )
        for t in about:
            if s == "replay":
                before = self._before
                if before is not None and before.period < now.period:
                    claims.extend(before.claims.get(t, {}).values())
                continue
            content = self._content(now, t, receiver)
            if content is None:
                continue
            if s == "forge":
                for other in now.ids:
                    if other not in (me, t):
                        claims.append(self._sign(now, t, other, content))
                continue
            claims.append(self._sign(now, t, me, content))
        return Bundle(
            bundle.team,
            bundle.sender,
            bundle.period,
            bundle.round,
            bundle.targets,
            bundle.x,
            bundle.w,
            bundle.final,
            bundle.done,
            _unique(claims),
            evidence,
        )

    def _sign(
        self, now: _Period, target: str, signer: str, content: tuple[Bool, Bool]
    ) -> SignedClaim:
        """The liar's claim about ``target`` in ``signer``'s name, signed with its own key."""
        x, known = content
        claim = Claim(
            self.team,
            self.session,
            now.period,
            target,
            signer,
            tuple(bool(b) for b in x & known),
            tuple(bool(b) for b in known),
        )
        memo = (now.period, target, signer, claim.message())
        got = self._signed.get(memo)
        if got is None:
            assert self.keys is not None
            if signer == self.liar.robot:
                got = self.keys.sign(claim)
            else:  # another's name, the liar's key: the signature does not verify
                if self._key is None:
                    raw = self.keys.private_bytes(self.liar.robot)
                    self._key = Ed25519PrivateKey.from_private_bytes(raw)
                got = SignedClaim(claim, self._key.sign(claim.message()))
            self._signed[memo] = got
        return got

    def _row_lie(
        self, now: _Period, bundle: Bundle, receiver: str, about: tuple[str, ...]
    ) -> Bundle:
        s = self.liar.strategy
        targets: list[str] = []
        xs: list[Bool] = []
        ws: list[Bool] = []
        final: list[bool] = []
        lies: dict[str, tuple[Bool, Bool] | None] = {}
        for t in about:
            if s == "replay":
                before = self._before
                old = before.rows.get(t) if before is not None else None
                if old is None:
                    continue  # nothing old to replay yet: its honest row
                lies[t] = old
            else:
                content = self._content(now, t, receiver)
                lies[t] = None if content is None else (content[0] & content[1], content[1])
        for r, t in enumerate(bundle.targets):
            if t not in lies:
                targets.append(t)
                xs.append(np.asarray(bundle.x[r]))
                ws.append(np.asarray(bundle.w[r]))
                final.append(bool(bundle.final[r]))
        for t, row in lies.items():
            if row is None:
                continue
            targets.append(t)
            xs.append(row[0])
            ws.append(row[1])
            final.append(True)
        empty = np.zeros((0, self.kappa), dtype=bool)
        return Bundle(
            bundle.team,
            bundle.sender,
            bundle.period,
            bundle.round,
            tuple(targets),
            np.array(xs, dtype=bool).reshape(-1, self.kappa) if xs else empty,
            np.array(ws, dtype=bool).reshape(-1, self.kappa) if ws else empty,
            np.array(final, dtype=bool),
            bundle.done,
            (),
            (),
        )

    def _count(self, what: str) -> None:
        self.counts[what] = self.counts.get(what, 0) + 1


def _unique(claims: Iterable[SignedClaim]) -> tuple[SignedClaim, ...]:
    """Claims in order, each once."""
    seen: set[tuple[bytes, bytes]] = set()
    out = []
    for c in claims:
        k = (c.claim.message(), c.signature)
        if k not in seen:
            seen.add(k)
            out.append(c)
    return tuple(out)


class Liars:
    """A transport whose liars lie: of the copies ``inner`` delivers, each whose sender is an
    active liar is replaced by what that liar sends its receiver (:meth:`LiarState.lie`), or
    dropped. ``liars``: robot → its :class:`LiarState`. ``counts``: ``lies`` (copies replaced)
    and ``withheld`` (copies a liar did not send), summed over the periods."""

    def __init__(self, inner: Transport, liars: Mapping[str, LiarState]) -> None:
        self.inner = inner
        self.liars = dict(liars)
        self.reliable = bool(inner.reliable)
        self.counts: dict[str, int] = {"lies": 0, "withheld": 0}

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        """The inner transport's copies, the liars' replaced."""
        delivered = self.inner.exchange(round, outgoing, protocol)
        ids = protocol.ids
        # a replaying liar keeps what it sends even before its window opens
        active = {
            ids.index(r): s
            for r, s in self.liars.items()
            if r in ids and (s.active(protocol.period) or s.liar.strategy == "replay")
        }
        if not active:
            return delivered
        lying = np.array(sorted(active), dtype=np.int64)
        parts: list[tuple[Messages, Int, Int]] = []
        lies: dict[int, list[Bundle]] = {}
        for sent, index, receiver in delivered.parts:
            sender = sent.sender[index]
            liar = np.isin(sender, lying)
            if not liar.any():
                parts.append((sent, index, receiver))
                continue
            honest = ~liar
            if honest.any():
                parts.append((sent, index[honest], receiver[honest]))
            cache: dict[int, Bundle] = {}
            for b, q in zip(index[liar].tolist(), receiver[liar].tolist(), strict=True):
                if b not in cache:
                    cache[b] = sent.take([b]).bundles()[0]
                state = active[int(sent.sender[b])]
                got = state.rewrite(cache[b], ids[q], protocol)
                if got is cache[b]:
                    parts.append((sent, np.array([b]), np.array([q])))
                    continue
                if got is None:
                    self.counts["withheld"] += 1
                    continue
                self.counts["lies"] += 1
                lies.setdefault(int(q), []).append(got)
        for q, bundles in sorted(lies.items()):
            msgs, _ = Messages.of(
                bundles, ids, protocol.period, protocol.kappa, ids[q], outgoing.team
            )
            parts.append((msgs, np.arange(msgs.size, dtype=np.int64), msgs.receiver))
        return Delivery(tuple(p for p in parts if p[1].size))


# --- over the network ----------------------------------------------------------------------------


def plan_json(plan: LiarPlan) -> dict[str, Any]:
    """A liar plan as JSON (for the simulator's observations frames): the period and, per liar,
    its robot, strategy, window (an end at infinity as null) and targets (null: every one)."""
    return {
        "period": plan.period,
        "liars": [
            {
                "robot": x.robot,
                "strategy": x.strategy,
                "from": x.start,
                "until": None if math.isinf(x.end) else x.end,
                "about": None if x.about is None else sorted(x.about),
            }
            for x in plan.liars
        ],
    }


def plan_of(data: Any) -> LiarPlan:
    """:func:`plan_json`'s JSON → the plan; ValueError if it is not one."""
    try:
        liars = tuple(
            Liar(
                str(x["robot"]),
                str(x["strategy"]),
                float(x["from"]),
                math.inf if x["until"] is None else float(x["until"]),
                None if x["about"] is None else frozenset(str(t) for t in x["about"]),
            )
            for x in data["liars"]
        )
        return LiarPlan(liars, float(data["period"]))
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"not a liar plan: {e}") from None


def node_liar(
    data: Any, robot: str, kappa: int, resilient: ResilientProtocol | None
) -> LiarState | None:
    """A node's part of a simulator's liar plan (:func:`plan_json`): the robot's liar state,
    lying in the node's consensus (``resilient``; None: plain eq. (8)) with its own key, or None
    if the robot does not lie. Its :meth:`LiarState.rewrite` is the node's transport's hook."""
    plan = plan_of(data)
    liar = plan.of(robot)
    if liar is None:
        return None
    if resilient is None:
        return LiarState(liar, kappa, "off", period_s=plan.period)
    mode = "signed" if resilient.signed else "unsigned"
    return LiarState(
        liar,
        kappa,
        mode,
        keys=resilient.keys,
        team=resilient.team,
        session=resilient.session,
        period_s=plan.period,
    )
