"""Faults of the consensus messages: a pure, seeded plan of losses, delays, partitions and crashes.

A :class:`FaultPlan` says, for every bundle of the protocol (``rulec.runtime.protocol``: what one
robot sends in one round of one period), whether it is delivered and how many rounds late:

    plan.fate(period, round, sender, receiver) -> int | None     # delay in rounds, None = lost

and which robots are down: ``plan.down(robot, period)``. A crashed robot sends and receives
nothing and judges nothing; when it restarts its monitor has no memory (the simulator drops its
rows while it is down, and the Monitor forgets a pair it did not judge).

The fate is a function of (seed, period, round, sender, receiver) only, so an in-process run
(:class:`LossyTransport`) and a networked one with the same plan deliver the same bundles in the
same rounds. It is computed, in this order:

1. lost if the sender or the receiver is down in the period;
2. lost if a partition active in the period puts sender and receiver in two different groups
   (a robot named in no group keeps its links);
3. lost with probability ``loss``: ``u < loss``, where u = (h >> 11) · 2⁻⁵³ ∈ [0, 1) and h is
   :func:`message_hash` of (seed, period, round, sender, receiver);
4. else delivered ``lo + h' mod (hi − lo + 1)`` rounds late, ``(lo, hi) = delay``, where h' is
   :func:`splitmix64` of h xor 1 (only drawn when lo < hi).

A time t of the plan (seconds) falls in period ⌊t / T⌋; a window [t0, t1) holds period k when
t0 ≤ k·T < t1 (each up to 10⁻⁹ s), T = ``period``.

:class:`LossyTransport` delivers the protocol's bundles in process through a plan;
:class:`FaultyTransport` applies a plan where bundles arrive, over any other transport (a
networked one: each receiver drops the copies the plan loses and holds the delayed ones).

Every function has a vectorised form over arrays of senders and receivers (:meth:`FaultPlan.fates`,
:meth:`FaultPlan.down_mask`) so that a simulator needs no Python loop per message; the scalar forms
call them.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from rulec.runtime.links import Links
    from rulec.runtime.protocol import ConsensusRounds, Delivery, Messages, Transport

__all__ = [
    "LOST",
    "Crash",
    "FaultPlan",
    "FaultyTransport",
    "LossyTransport",
    "Partition",
    "id_key",
    "message_hash",
    "splitmix64",
]

Bool = NDArray[np.bool_]
Int = NDArray[np.int64]
U64 = NDArray[np.uint64]
LOST = -1
"""What :meth:`FaultPlan.fates` holds for a lost bundle."""
TOLERANCE = 1e-9  # seconds: a window's bounds are compared up to this
MASK64 = (1 << 64) - 1
MAX_DELAY = 1000  # rounds


def splitmix64(z: U64) -> U64:
    """SplitMix64's output function (Steele, Lea, Flood 2014) on an array of uint64, wrapping:
    z += 0x9E3779B97F4A7C15; z = (z ^ z >> 30) · 0xBF58476D1CE4E5B9; z = (z ^ z >> 27) ·
    0x94D049BB133111EB; z ^ z >> 31."""
    z = np.asarray(z, dtype=np.uint64) + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    out: U64 = z ^ (z >> np.uint64(31))
    return out


def id_key(robot: str) -> int:
    """A robot id → its 64-bit key: the first 8 bytes (little-endian) of the BLAKE2b digest of
    ``b"rulec.faults:" + id`` in UTF-8."""
    digest = hashlib.blake2b(b"rulec.faults:" + robot.encode("utf-8"), digest_size=8).digest()
    return int.from_bytes(digest, "little")


@lru_cache(maxsize=64)
def _keys(ids: tuple[str, ...]) -> U64:
    """Ids (N,) → their keys (N,) as uint64."""
    return np.array([id_key(i) for i in ids], dtype=np.uint64)


def message_hash(seed: int, period: ArrayLike, round: ArrayLike, sender: U64, receiver: U64) -> U64:
    """The 64-bit hash of bundles: seed, period, round (broadcast integer arrays ≥ 0) and the
    id keys of sender and receiver (:func:`id_key`) → h, chained through :func:`splitmix64`:
    h = mix(seed); h = mix(h ^ period); h = mix(h ^ round); h = mix(h ^ sender);
    h = mix(h ^ receiver)."""
    p = np.asarray(period, dtype=np.int64).astype(np.uint64)
    r = np.asarray(round, dtype=np.int64).astype(np.uint64)
    h = splitmix64(np.atleast_1d(np.asarray(seed & MASK64, dtype=np.uint64)))
    for part in (p, r, np.asarray(sender, dtype=np.uint64), np.asarray(receiver, dtype=np.uint64)):
        h = splitmix64(np.atleast_1d(h ^ part))
    return h


@dataclass(frozen=True)
class Partition:
    """Groups of robot ids whose links to other groups are cut during [start, end) (seconds)."""

    groups: tuple[frozenset[str], ...]
    start: float = 0.0
    end: float = math.inf

    def __post_init__(self) -> None:
        seen: set[str] = set()
        for g in self.groups:
            if seen & g:
                raise ValueError(f"partition: {sorted(seen & g)[0]!r} is in two groups")
            seen |= g
        _check_window(self.start, self.end, "partition")


@dataclass(frozen=True)
class Crash:
    """A robot down during [start, end) (seconds; ``end`` = its restart, inf: never)."""

    robot: str
    start: float = 0.0
    end: float = math.inf

    def __post_init__(self) -> None:
        _check_window(self.start, self.end, f"crash of {self.robot!r}")


def _check_window(start: float, end: float, what: str) -> None:
    if not (math.isfinite(start) and start >= 0 and end > start):
        raise ValueError(f"{what}: the window [{start:g}, {end:g}) needs 0 <= start < end")


@dataclass(frozen=True)
class FaultPlan:
    """A seeded plan of faults (see the module docstring for the fate of a bundle).

    ``loss``: the probability that a bundle is lost; ``delay``: (lo, hi) rounds, each bundle
    delivered a seeded number of rounds late in [lo, hi] (lo = hi: fixed); ``partitions``,
    ``crashes``: their windows in seconds; ``period``: T in seconds, to place those windows.
    """

    seed: int = 0
    loss: float = 0.0
    delay: tuple[int, int] = (0, 0)
    partitions: tuple[Partition, ...] = ()
    crashes: tuple[Crash, ...] = ()
    period: float = 1.0
    _groups: dict[tuple[int, tuple[str, ...]], Int] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if not (isinstance(self.seed, int) and 0 <= self.seed <= MASK64):
            raise ValueError(f"seed must be an integer from 0 to 2**64 - 1, not {self.seed!r}")
        if not 0.0 <= self.loss <= 1.0:
            raise ValueError(f"loss must be a probability from 0 to 1, not {self.loss!r}")
        lo, hi = self.delay
        if not 0 <= lo <= hi <= MAX_DELAY:
            raise ValueError(f"delay must be rounds 0 <= lo <= hi <= {MAX_DELAY}, not {lo}, {hi}")
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period must be positive and finite, not {self.period!r}")

    # --- when ------------------------------------------------------------------------------------

    def _holds(self, start: float, end: float, period: int) -> bool:
        t = period * self.period
        return start - TOLERANCE <= t < end - TOLERANCE

    def down(self, robot: str, period: int) -> bool:
        """Whether ``robot`` is crashed in ``period`` (it sends, receives and judges nothing)."""
        return any(c.robot == robot and self._holds(c.start, c.end, period) for c in self.crashes)

    def down_mask(self, ids: Sequence[str], period: int) -> Bool:
        """Ids (N,) → which of them are down in ``period`` (N,)."""
        down = {c.robot for c in self.crashes if self._holds(c.start, c.end, period)}
        return np.fromiter((i in down for i in ids), dtype=bool, count=len(ids))

    def restarts(self, robot: str, period: int) -> bool:
        """Whether ``robot`` comes back up in ``period`` (down in the one before)."""
        return period > 0 and self.down(robot, period - 1) and not self.down(robot, period)

    def _labels(self, ids: tuple[str, ...], period: int) -> Int:
        """(P, N): per partition active in ``period``, each id's group (-1: in none)."""
        key = (period, ids)
        if key not in self._groups:
            rows = []
            for p in self.partitions:
                if self._holds(p.start, p.end, period):
                    where = {r: g for g, members in enumerate(p.groups) for r in members}
                    rows.append([where.get(i, -1) for i in ids])
            if len(self._groups) > 4096:
                self._groups.clear()
            self._groups[key] = np.array(rows, dtype=np.int64).reshape(len(rows), len(ids))
        return self._groups[key]

    def cut(self, ids: Sequence[str], period: int, sender: ArrayLike, receiver: ArrayLike) -> Bool:
        """Indices into ``ids`` of senders and receivers (broadcast) → whether a partition
        active in ``period`` cuts the link between them."""
        labels = self._labels(tuple(ids), period)
        s, r = np.asarray(sender, dtype=np.int64), np.asarray(receiver, dtype=np.int64)
        ls, lr = labels[:, s], labels[:, r]
        out: Bool = np.any((ls >= 0) & (lr >= 0) & (ls != lr), axis=0)
        return out

    # --- fates -----------------------------------------------------------------------------------

    def fates(
        self,
        ids: Sequence[str],
        period: int,
        round: ArrayLike,
        sender: ArrayLike,
        receiver: ArrayLike,
    ) -> Int:
        """Vectorised fate: ids (N,), a period, rounds and indices into ``ids`` of senders and
        receivers (broadcast to one shape) → the delay of each bundle in rounds, ``LOST`` (-1)
        where it is lost."""
        ids = tuple(ids)
        r, s, q = np.broadcast_arrays(
            np.asarray(round, dtype=np.int64),
            np.asarray(sender, dtype=np.int64),
            np.asarray(receiver, dtype=np.int64),
        )
        shape = s.shape
        r, s, q = r.ravel(), s.ravel(), q.ravel()
        down = self.down_mask(ids, period)
        lost = down[s] | down[q]
        if self.partitions:
            lost |= self.cut(ids, period, s, q)
        lo, hi = self.delay
        delay = np.full(s.shape, lo, dtype=np.int64)
        if (self.loss > 0 or lo < hi) and s.size:
            keys = _keys(ids)
            h = message_hash(self.seed, period, r, keys[s], keys[q])
            if self.loss > 0:
                u = (h >> np.uint64(11)).astype(np.float64) * 2.0**-53
                lost |= u < self.loss
            if lo < hi:
                extra = splitmix64(h ^ np.uint64(1)) % np.uint64(hi - lo + 1)
                delay += extra.astype(np.int64)
        out: Int = np.where(lost, LOST, delay).reshape(shape)
        return out

    def fate(self, period: int, round: int, sender: str, receiver: str) -> int | None:
        """The bundle ``sender`` sends ``receiver`` in ``round`` of ``period`` → its delay in
        rounds, None if it is lost."""
        ids = (sender, receiver) if sender != receiver else (sender,)
        d = int(self.fates(ids, period, round, 0, len(ids) - 1))
        return None if d == LOST else d

    @property
    def faultless(self) -> bool:
        """Whether the plan delivers every bundle in its round, to and from every robot."""
        return self.loss == 0 and self.delay == (0, 0) and not self.partitions and not self.crashes

    def robots(self) -> frozenset[str]:
        """Every robot id the plan names."""
        named: Iterable[str] = (
            *(c.robot for c in self.crashes),
            *(r for p in self.partitions for g in p.groups for r in g),
        )
        return frozenset(named)


# --- an in-process transport through a plan ----------------------------------------------------


class FaultyTransport:
    """Another transport (in process, over a network) with a plan's faults applied where the
    bundles arrive: of the copies ``inner`` delivers, those the plan loses are dropped, and
    one sent in round r with fate d is held until round r + d (delivered at once if the network
    brought it later than that). Over :class:`~rulec.runtime.protocol.InProcessTransport` this is
    :class:`LossyTransport` (the same bundles in the same rounds); over a networked transport
    every receiver applies the same fates, so a networked run loses what an in-process one does.
    ``counts`` as LossyTransport's, ``sent`` counting the copies ``inner`` delivered."""

    def __init__(self, inner: Transport, plan: FaultPlan) -> None:
        self.inner = inner
        self.plan = plan
        self.reliable = bool(inner.reliable) and plan.faultless
        self.counts: dict[str, int] = {"sent": 0, "lost": 0, "delivered": 0, "delayed": 0}
        self.counts["late"] = 0
        self._period: int | None = None
        self._held: dict[int, list[tuple[Messages, Int, Int]]] = {}
        self.log: list[tuple[int, int, Int, Int, Int]] | None = None
        """If set to a list, every exchange appends (period, round sent, sender, receiver,
        fate) of the copies ``inner`` delivered in it (arrays), for tests."""

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        """This round's bundles through ``inner`` → those of them and of the held ones whose
        round (sending round + fate) has come."""
        from rulec.runtime.protocol import Delivery

        if self._period != outgoing.period:
            self.end_period()
            self._period = outgoing.period
        parts: list[tuple[Messages, Int, Int]] = []
        for sent, index, receiver in self.inner.exchange(round, outgoing, protocol).parts:
            sent_in = sent.round[index]
            fate = self.plan.fates(sent.ids, sent.period, sent_in, sent.sender[index], receiver)
            if self.log is not None:
                for r in np.unique(sent_in).tolist():
                    at = sent_in == r
                    self.log.append(
                        (sent.period, r, sent.sender[index][at], receiver[at], fate[at])
                    )
            self.counts["sent"] += int(fate.size)
            self.counts["lost"] += int(np.count_nonzero(fate == LOST))
            due = np.where(fate == LOST, -1, sent_in + fate)
            now = (due >= 0) & (due <= round)
            self.counts["delayed"] += int(np.count_nonzero(now & (fate > 0)))
            parts.append((sent, index[now], receiver[now]))
            for d in np.unique(due[due > round]).tolist():
                held = due == d
                self._held.setdefault(int(d), []).append((sent, index[held], receiver[held]))
        due_now = self._held.pop(round, [])
        self.counts["delayed"] += sum(int(index.size) for _, index, _ in due_now)
        arrived = Delivery(tuple(p for p in [*parts, *due_now] if p[1].size))
        self.counts["delivered"] += arrived.size
        return arrived

    def end_period(self) -> int:
        """Drop the copies still held (their period has ended) → how many were dropped."""
        late = sum(int(index.size) for held in self._held.values() for _, index, _ in held)
        self.counts["late"] += late
        self._held = {}
        self._period = None
        return late

    @property
    def held(self) -> int:
        """The copies held for a later round of the current period."""
        return sum(int(index.size) for held in self._held.values() for _, index, _ in held)


class LossyTransport(FaultyTransport):
    """The protocol's bundles delivered in process through a :class:`FaultPlan`: a
    :class:`FaultyTransport` over :class:`~rulec.runtime.protocol.InProcessTransport`.

    Each bundle goes to every neighbour of its sender over ``links`` (among the period's ids),
    one copy per neighbour, and each copy meets its fate: lost, delivered in the round it is
    sent, or held and delivered ``d`` rounds later. A held copy whose round never comes — its
    period ended first (:meth:`end_period`, or an exchange of another period) — is dropped.
    ``counts``: ``sent`` copies, ``lost``, ``delivered``, ``delayed`` (delivered late) and
    ``late`` (dropped at the end of their period), summed over the periods it carried.
    """

    def __init__(self, links: Links | None, plan: FaultPlan) -> None:
        from rulec.runtime.protocol import InProcessTransport

        super().__init__(InProcessTransport(links), plan)
        self.links = links
