"""The consensus as every robot runs it: one period's rounds, a pure state machine per robot.

:func:`rulec.runtime.consensus.logical_consensus` computes what a team agrees on, given every
observer's knowledge at once. A robot has only its own knowledge and the messages that reach it;
this module is what it sends and decides (LANGUAGE.md §4.7, docs/NETWORK.md):

- **Rows.** For each target j it measures, robot i holds its lower approximation x_ij (κ,) of
  j's sub-events, exact where V_ij (``Knowledge.x``, ``Knowledge.exact``), and a coverage bit
  vector w_ij = V_ij. A row about j from neighbour k updates it::

      x_ij ← x_ij ∨ (¬V_ij ∧ x_kj),      w_ij ← w_ij ∨ w_kj

  and ``known = w ∨ x``. Every message of the period is sound *whenever it arrives*: x_kj never
  holds a false 1 and w_kj = 1 only where x_kj is exact, so a lost, late or repeated message can
  only leave a sub-event unknown, never make one wrong. Only observers of j take part in j's
  consensus: a row about a target the receiver does not measure is ignored, as in
  :meth:`rulec.runtime.monitor.Monitor.agree`.
- **Bundles.** In each round a robot sends one :class:`Bundle` — all its rows, even none — to its
  neighbours. ``final`` marks a row that will not change any more; ``done`` a robot all of whose
  rows are final: its last bundle of the period, after which nobody waits for it.
- **Local termination.** A row (i, j) is final when w_ij is all ones (its estimates are exact),
  or when every neighbour of i has been heard in this period and each one that measures j has
  sent j as final (nothing can change it any more), or after the bound of R rounds (team size − 1
  by default: a reliable network reaches the fixed point within it, since the members of j's
  consensus are at most the team). A robot decides a target when its row is final.
- **Sending on.** A robot that has decided keeps sending its final rows, until every neighbour
  has said it is done or the bound is reached, in case its earlier bundles were lost; a row,
  once final, no longer changes (the verdict taken then stays the verdict).
- **Drops.** A bundle of another period, a copy already received (same sender and round), one
  from the robot itself (a Zenoh session hears its own puts) or from a robot that is not a
  neighbour is dropped and counted in :attr:`Protocol.counts`; a payload that does not decode
  raises :class:`MessageError` for the transport to count.

With every message delivered in the round it is sent (:class:`InProcessTransport`), the result
equals :func:`~rulec.runtime.consensus.logical_consensus` exactly. Everything is vectorised over
the rows of the robots a process runs — one robot on board, a whole team in the simulator: the
code is the same, only the batch differs. Transports deliver bundles (:class:`Transport`):
in process here, lossy in :mod:`rulec.runtime.faults`, over Zenoh in
:mod:`rulec.runtime.zenoh_transport`.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from numbers import Integral
from typing import TYPE_CHECKING, Any, TypeVar, runtime_checkable
from typing import Protocol as TypingProtocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rulec.runtime.claims import ClaimError, Evidence, SignedClaim

if TYPE_CHECKING:
    from rulec.runtime.links import Links
    from rulec.runtime.monitor import Knowledge

__all__ = [
    "VERSION",
    "Bundle",
    "ConsensusRounds",
    "Delivery",
    "InProcessTransport",
    "MessageError",
    "Messages",
    "Protocol",
    "Transport",
    "run_period",
]

Bool = NDArray[np.bool_]
Int = NDArray[np.int64]
Words = NDArray[np.uint64]

VERSION = 2
"""The version of the bundle format; a bundle of another version does not decode (version 2 added
the claims section of the resilient consensus)."""
MAGIC = b"rc"
_HEADER = struct.Struct("<2sBBIHHH")  # magic, version, flags, period, round, κ, rows
_DONE = 1
_CLAIMS = 2  # a claims section follows the bits
_COUNT = struct.Struct("<H")
MAX_CLAIMS = 0xFFFF
MAX_NAME = 255  # bytes of UTF-8 in a team, sender or target name
MAX_ROUND = 0xFFFF
MAX_PERIOD = 0xFFFFFFFF
MAX_ROWS = 0xFFFF
MAX_KAPPA = 0xFFFF


class MessageError(ValueError):
    """A payload that is not a bundle of this version (malformed, truncated, other version)."""


# --- the wire unit -----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Bundle:
    """What one robot sends in one round of one period: its rows, one per target it measures.

    ``x``, ``w`` (T, κ): the estimates and coverage of each target in ``targets``; ``final``
    (T,): rows that will not change any more; ``done``: every row is final (the sender's last
    bundle of the period). ``claims`` and ``evidence``: the signed claims and the proofs of
    equivocation the resilient consensus floods (:mod:`rulec.runtime.resilient`; empty in the
    plain one). The wire format (:meth:`encode`) is documented in docs/NETWORK.md.
    """

    team: str
    sender: str
    period: int
    round: int
    targets: tuple[str, ...]
    x: Bool
    w: Bool
    final: Bool
    done: bool = False
    claims: tuple[SignedClaim, ...] = ()
    evidence: tuple[Evidence, ...] = ()

    def __post_init__(self) -> None:
        x, w = np.asarray(self.x, dtype=bool), np.asarray(self.w, dtype=bool)
        final = np.asarray(self.final, dtype=bool)
        t = len(self.targets)
        if x.ndim != 2 or x.shape[0] != t or w.shape != x.shape or final.shape != (t,):
            raise ValueError(
                f"a bundle of {t} targets needs x and w of shape ({t}, κ) and final ({t},); "
                f"got {x.shape}, {w.shape}, {final.shape}"
            )
        for what, name in (("team", self.team), ("sender", self.sender)):
            _check_name(name, what)
        for name in self.targets:
            _check_name(name, "target")
        if not (0 <= int(self.period) <= MAX_PERIOD and 0 <= int(self.round) <= MAX_ROUND):
            raise ValueError(f"period {self.period} or round {self.round} out of range")
        if t > MAX_ROWS or x.shape[1] > MAX_KAPPA:
            raise ValueError(f"a bundle holds at most {MAX_ROWS} rows of {MAX_KAPPA} bits")
        for name, value in (("x", x), ("w", w), ("final", final)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "targets", tuple(self.targets))
        object.__setattr__(self, "done", bool(self.done))
        object.__setattr__(self, "claims", tuple(self.claims))
        object.__setattr__(self, "evidence", tuple(self.evidence))
        if len(self.claims) > MAX_CLAIMS or len(self.evidence) > MAX_CLAIMS:
            raise ValueError(f"a bundle holds at most {MAX_CLAIMS} claims and {MAX_CLAIMS} proofs")

    @property
    def kappa(self) -> int:
        return int(self.x.shape[1])

    def encode(self) -> bytes:
        """The bundle as bytes: a 14-byte header (``rc``, version, flags, period, round, κ,
        rows; little-endian), the team, sender and target names (a length byte, then UTF-8),
        then the bits x, w (row-major) and final, packed most significant bit first; then, with
        flag 2, the number of claims (u16), the signed claims, the number of proofs (u16) and
        the proofs (:mod:`rulec.runtime.claims`)."""
        signed = bool(self.claims or self.evidence)
        head = _HEADER.pack(
            MAGIC,
            VERSION,
            (_DONE if self.done else 0) | (_CLAIMS if signed else 0),
            int(self.period),
            int(self.round),
            self.kappa,
            len(self.targets),
        )
        names = b"".join(_name_bytes(n) for n in (self.team, self.sender, *self.targets))
        bits = np.concatenate([self.x.ravel(), self.w.ravel(), self.final])
        out = head + names + np.packbits(bits).tobytes()
        if signed:
            out += _COUNT.pack(len(self.claims)) + b"".join(c.encode() for c in self.claims)
            out += _COUNT.pack(len(self.evidence)) + b"".join(e.encode() for e in self.evidence)
        return out

    @classmethod
    def decode(cls, data: bytes) -> Bundle:
        """Bytes → the bundle they encode; MessageError if they are not one of this version."""
        if not isinstance(data, bytes | bytearray | memoryview):
            raise MessageError(f"a bundle is bytes, not {type(data).__name__}")
        raw = bytes(data)
        if len(raw) < _HEADER.size:
            raise MessageError(f"{len(raw)} bytes: shorter than the {_HEADER.size}-byte header")
        magic, version, flags, period, rnd, kappa, rows = _HEADER.unpack_from(raw)
        if magic != MAGIC:
            raise MessageError("not a rulec bundle (its first bytes are not 'rc')")
        if version != VERSION:
            raise MessageError(f"bundle version {version}; this runtime reads version {VERSION}")
        if flags & ~(_DONE | _CLAIMS):
            raise MessageError(f"unknown flags {flags:#04x}")
        at = _HEADER.size
        names: list[str] = []
        for _ in range(rows + 2):
            if at >= len(raw):
                raise MessageError("truncated in its names")
            n = raw[at]
            name = raw[at + 1 : at + 1 + n]
            if n == 0 or len(name) != n:
                raise MessageError("truncated or empty name")
            try:
                names.append(name.decode("utf-8"))
            except UnicodeDecodeError as e:
                raise MessageError(f"a name is not UTF-8: {e.reason}") from None
            at += 1 + n
        nbits = 2 * rows * kappa + rows
        nbytes = (nbits + 7) // 8
        claims: tuple[SignedClaim, ...] = ()
        evidence: tuple[Evidence, ...] = ()
        if flags & _CLAIMS:
            claims, evidence = _signed_section(raw, at + nbytes)
            raw = raw[: at + nbytes]
        body = raw[at:]
        if len(body) != nbytes:
            raise MessageError(
                f"{len(body)} bytes of bits; {rows} rows of {kappa} sub-events need "
                f"{(nbits + 7) // 8}"
            )
        bits = np.unpackbits(np.frombuffer(body, dtype=np.uint8)).astype(bool)
        if bits[nbits:].any():
            raise MessageError("padding bits are not zero")
        size = rows * kappa
        x = bits[:size].reshape(rows, kappa)
        w = bits[size : 2 * size].reshape(rows, kappa)
        final = bits[2 * size : nbits]
        try:
            return cls(names[0], names[1], period, rnd, tuple(names[2:]), x, w, final,
                       bool(flags & _DONE), claims, evidence)  # fmt: skip
        except ValueError as e:
            raise MessageError(str(e)) from None


def _signed_section(raw: bytes, at: int) -> tuple[tuple[SignedClaim, ...], tuple[Evidence, ...]]:
    """The claims section of a bundle, starting at ``at`` and running to the end of ``raw``."""
    if at > len(raw):
        raise MessageError("truncated in its bits")
    claims: list[SignedClaim] = []
    evidence: list[Evidence] = []
    try:
        count, at = _count(raw, at)
        for _ in range(count):
            claim, at = SignedClaim.parse(raw, at)
            claims.append(claim)
        count, at = _count(raw, at)
        for _ in range(count):
            proof, at = Evidence.parse(raw, at)
            evidence.append(proof)
    except ClaimError as e:
        raise MessageError(f"a claim does not decode: {e}") from None
    if at != len(raw):
        raise MessageError(f"{len(raw) - at} bytes after the claims section")
    if not claims and not evidence:
        raise MessageError("an empty claims section (its flag is set)")
    return tuple(claims), tuple(evidence)


def _count(raw: bytes, at: int) -> tuple[int, int]:
    if at + _COUNT.size > len(raw):
        raise MessageError("truncated in its claims section")
    return int(_COUNT.unpack_from(raw, at)[0]), at + _COUNT.size


def _check_name(name: object, what: str) -> None:
    if not isinstance(name, str) or not name or len(name.encode("utf-8")) > MAX_NAME:
        raise ValueError(f"a {what} is a non-empty name of at most {MAX_NAME} bytes: {name!r}")


def _name_bytes(name: str) -> bytes:
    b = name.encode("utf-8")
    return bytes([len(b)]) + b


# --- bundles in a batch ------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Messages:
    """Bundles of one period in columns, senders and targets as indices into ``ids``.

    Per bundle (S,): ``sender``, ``round``, ``done`` and ``receiver`` (the robot it was delivered
    to; -1 while it is only sent). Per row (M,): its ``bundle``, ``target``, ``x``, ``w`` (M, κ)
    and ``final``. A bundle delivered to k neighbours appears as k bundles. ``claims`` and
    ``evidence``: per bundle (S,), its signed claims and proofs (None: none in any bundle).
    """

    ids: tuple[str, ...]
    period: int
    sender: Int
    round: Int
    done: Bool
    receiver: Int
    bundle: Int
    target: Int
    x: Bool
    w: Bool
    final: Bool
    team: str = "rulec"
    claims: tuple[tuple[SignedClaim, ...], ...] | None = None
    evidence: tuple[tuple[Evidence, ...], ...] | None = None

    @property
    def kappa(self) -> int:
        return int(self.x.shape[1])

    def signed(self, b: int) -> tuple[tuple[SignedClaim, ...], tuple[Evidence, ...]]:
        """Bundle b's claims and proofs."""
        claims = () if self.claims is None else self.claims[b]
        return claims, () if self.evidence is None else self.evidence[b]

    @property
    def size(self) -> int:
        """The number of bundles."""
        return int(self.sender.size)

    @classmethod
    def empty(cls, ids: Sequence[str], period: int, kappa: int, team: str = "rulec") -> Messages:
        """No bundle."""
        z = np.zeros(0, dtype=np.int64)
        b = np.zeros((0, kappa), dtype=bool)
        return cls(tuple(ids), period, z, z, z.astype(bool), z, z, z, b, b, z.astype(bool), team)

    def copies(self, index: ArrayLike, receiver: ArrayLike) -> Delivery:
        """Bundles ``index`` (D,) delivered to ``receiver`` (D,) (rows are not copied)."""
        return Delivery(
            ((self, np.asarray(index, dtype=np.int64), np.asarray(receiver, dtype=np.int64)),)
        )

    def delivered(self) -> Delivery:
        """Every bundle delivered to its own ``receiver``."""
        return self.copies(np.arange(self.size), self.receiver)

    def take(self, index: ArrayLike, receiver: ArrayLike | None = None) -> Messages:
        """The bundles ``index`` (D,) with their rows, as a new batch (receivers replaced by
        ``receiver`` if given)."""
        idx = np.asarray(index, dtype=np.int64)
        starts, counts = self._row_spans()
        rows, new_bundle = _expand(starts[idx], counts[idx])
        return Messages(
            self.ids,
            self.period,
            self.sender[idx],
            self.round[idx],
            self.done[idx],
            self.receiver[idx] if receiver is None else np.asarray(receiver, dtype=np.int64),
            new_bundle,
            self.target[rows],
            self.x[rows],
            self.w[rows],
            self.final[rows],
            self.team,
            None if self.claims is None else tuple(self.claims[i] for i in idx.tolist()),
            None if self.evidence is None else tuple(self.evidence[i] for i in idx.tolist()),
        )

    def _row_spans(self) -> tuple[Int, Int]:
        """Per bundle, the index of its first row and its number of rows (rows are grouped by
        bundle, in bundle order)."""
        counts = np.bincount(self.bundle, minlength=self.size).astype(np.int64)
        return (np.cumsum(counts) - counts).astype(np.int64), counts

    def bundles(self) -> list[Bundle]:
        """One :class:`Bundle` per bundle, for the wire."""
        starts, counts = self._row_spans()
        out = []
        for b in range(self.size):
            s, c = int(starts[b]), int(counts[b])
            claims, evidence = self.signed(b)
            out.append(
                Bundle(
                    self.team,
                    self.ids[int(self.sender[b])],
                    self.period,
                    int(self.round[b]),
                    tuple(self.ids[int(t)] for t in self.target[s : s + c]),
                    self.x[s : s + c],
                    self.w[s : s + c],
                    self.final[s : s + c],
                    bool(self.done[b]),
                    claims,
                    evidence,
                )
            )
        return out

    @classmethod
    def of(
        cls,
        bundles: Iterable[Bundle],
        ids: Sequence[str],
        period: int,
        kappa: int,
        receiver: str,
        team: str = "rulec",
    ) -> tuple[Messages, dict[str, int]]:
        """Bundles received by ``receiver`` → (those of this team, period and κ whose sender is
        in ``ids``, as Messages; the counts of the others by reason). Rows about targets not in
        ``ids`` are left out (the receiver does not measure them)."""
        index = {name: i for i, name in enumerate(ids)}
        dropped: dict[str, int] = {}
        kept: list[tuple[Bundle, list[int]]] = []
        for b in bundles:
            reason = None
            if b.team != team:
                reason = "other team"
            elif b.period < period:
                reason = "old period"
            elif b.period > period:
                reason = "future period"
            elif b.kappa != kappa:
                reason = "malformed"
            elif b.sender not in index:
                reason = "unknown sender"
            if reason is not None:
                dropped[reason] = dropped.get(reason, 0) + 1
                continue
            kept.append((b, [r for r, t in enumerate(b.targets) if t in index]))
        me = index.get(receiver, -1)
        n = len(kept)
        rows = [r for _, rs in kept for r in rs]
        bundle_of = np.repeat(np.arange(n), [len(rs) for _, rs in kept]).astype(np.int64)

        signed = any(b.claims or b.evidence for b, _ in kept)

        def stack(attr: str) -> Bool:
            parts = [np.asarray(getattr(b, attr))[rs] for b, rs in kept]
            if not parts or not rows:
                return np.zeros((0, kappa), dtype=bool)
            return np.concatenate(parts).reshape(len(rows), kappa)

        return (
            cls(
                tuple(ids),
                period,
                np.array([index[b.sender] for b, _ in kept], dtype=np.int64),
                np.array([b.round for b, _ in kept], dtype=np.int64),
                np.array([b.done for b, _ in kept], dtype=bool),
                np.full(n, me, dtype=np.int64),
                bundle_of,
                np.array([index[b.targets[r]] for b, rs in kept for r in rs], dtype=np.int64),
                stack("x"),
                stack("w"),
                np.array([bool(b.final[r]) for b, rs in kept for r in rs], dtype=bool),
                team,
                tuple(b.claims for b, _ in kept) if signed else None,
                tuple(b.evidence for b, _ in kept) if signed else None,
            ),
            dropped,
        )


@dataclass(frozen=True, eq=False)
class Delivery:
    """What reached the robots of a process in one round: parts (sent, bundle, receiver), copy c
    of a part being bundle ``bundle[c]`` of the batch ``sent``, received by ``receiver[c]``. A
    radio broadcast is one sent batch and a copy per listener; nothing is copied row by row."""

    parts: tuple[tuple[Messages, Int, Int], ...] = ()

    @property
    def size(self) -> int:
        """The number of bundles delivered."""
        return sum(int(b.size) for _, b, _ in self.parts)

    def __add__(self, other: Delivery) -> Delivery:
        return Delivery(self.parts + other.parts)

    def messages(self) -> list[Messages]:
        """Each part as a batch of its own (receivers set), for inspection."""
        return [sent.take(b, r) for sent, b, r in self.parts]


def _expand(starts: Int, counts: Int) -> tuple[Int, Int]:
    """Spans (start, count) (D,) → (the indices they cover, the span of each), concatenated."""
    total = int(counts.sum())
    owner = np.repeat(np.arange(starts.size, dtype=np.int64), counts)
    first = (np.cumsum(counts) - counts).astype(np.int64)
    offset = np.arange(total, dtype=np.int64) - np.repeat(first, counts)
    return np.repeat(starts, counts) + offset, owner


# --- the state machine -------------------------------------------------------------------------


class Protocol:
    """The consensus rounds of the robots one process runs, one period at a time.

    ``kappa``: the number of sub-events per target; ``team``: the team's name, carried in every
    bundle; ``max_rounds``: the bound on the rounds (None: team size − 1, within which a
    reliable network reaches the fixed point; more gives lost bundles more chances). Use:
    :meth:`start` with the period's own knowledge, then, until :attr:`done`, :meth:`outgoing` →
    a transport → :meth:`deliver` → :meth:`advance` (:func:`run_period` does this), then
    :meth:`knowledge`.
    """

    TABLE = 2048
    """Up to this many robots here, their pairs are read from a (G, G) table (16 MB at most)
    rather than searched."""
    _starts = 0  # periods started by any protocol of this process

    def __init__(self, kappa: int, *, team: str = "rulec", max_rounds: int | None = None) -> None:
        if not isinstance(kappa, Integral) or kappa < 0:
            raise ValueError(f"kappa is a number of sub-events >= 0, not {kappa!r}")
        if max_rounds is not None and (not isinstance(max_rounds, int) or max_rounds < 0):
            raise ValueError(f"max_rounds is None (no limit) or >= 0, not {max_rounds!r}")
        _check_name(team, "team")
        self.kappa: int = int(kappa)
        self.team: str = team
        self.max_rounds: int | None = max_rounds
        self.counts: dict[str, int] = {}
        self.period: int = -1
        self.round: int = 0
        self.bound: int = 0
        self.settled: bool = False  # ended at a fixed point seen by a reliable transport
        self.started: int = 0  # which start of this process's protocols began the period
        self.ids: tuple[str, ...] = ()
        z, zb = np.zeros(0, dtype=np.int64), np.zeros((0, self.kappa), dtype=bool)
        no = np.zeros(0, dtype=bool)
        # rows (R,): key observer·N + target, sorted; estimates, visibility, coverage
        self._key: Int = z
        self._obs: Int = z
        self._tgt: Int = z
        self._x: Bool = zb
        self._v: Bool = zb
        self._w: Bool = zb
        self._final: Bool = no
        self._decided: Int = z
        self._changed: Int = z
        self._row_slot: Int = z  # the slot of each row's observer
        # x and w are views of these, padded with zeros to whole words (see _padded)
        self._xp: Bool = _padded(zb)
        self._wp: Bool = _padded(zb)
        self._not_v: Words | None = None  # ¬V as words (R, W), once a batch is joined by links
        # robots here (G,); index → slot among them (-1: not here)
        self._robots: Int = z
        self._done: Bool = no
        self._slot: Int = z
        self._rows_of: tuple[Int, Int] = (z, z)
        # neighbour pairs (P,): a (here) hears b, key a·N + b; what a has heard of b this period
        self._pa: Int = z
        self._pb: Int = z
        self._pkey: Int = z
        self._pair_slot: Int = z  # the slot of a
        self._by_sender: tuple[Int, Int] | None = None  # keys b·N + a sorted, and their pairs
        self._table: NDArray[np.int32] | None = None  # pairs by slots (a, b), see _pair_table
        self._heard: Bool = no
        self._kdone: Bool = no
        self._last: Int = z
        self._got: Bool = np.zeros((0, 4), dtype=bool)  # (P, rounds) bundles received
        # entries (E,), one per row and neighbour pair of its observer, grouped by row: row r's
        # are entry_start[r] + (pair − plo[r]) for its observer's pairs plo[r], plo[r] + 1, …
        self._holds: Bool = no
        self._fin: Bool = no
        self._plo: Int = z
        self._entry_start: Int = z
        self._entry_rows: Int = z  # the rows with at least one entry
        # what advance and _open read, kept until what they are computed from changes
        self._pending: Bool | None = None  # (R,) an entry holds and is not final
        self._heard_all: Bool | None = None  # (G,) every neighbour heard
        self._waiting: Bool | None = None  # (G,) a neighbour not done
        # the rows given to start (B,), and where each is among the rows here (-1: not here)
        self._given: tuple[Int, Int] | None = None
        self._given_at: Int = z
        self._outboxes: dict[int, Messages] = {}
        self._out_rows: dict[int, Int | None] = {}  # the rows sent (None: every row, in order)
        self._packed: dict[int, _Packed] = {}
        self._links_cache: _MemberLinks | None = None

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
        """Begin period ``period``: the rows (observer, target) (R,) of indices into ``ids``
        with the observers' own lower approximations ``x`` and where they are exact (R, κ),
        of which those whose observer is in ``robots`` are run here; ``links`` among ``ids``
        (who hears whom; None: nobody); ``team_size``: how many robots the team has (the
        bound on rounds is team_size − 1)."""
        if not isinstance(team_size, Integral) or team_size < 1:
            raise ValueError(f"team_size is a number of robots >= 1, not {team_size!r}")
        team_size = int(team_size)
        self.ids = tuple(ids)
        n = len(self.ids)
        index = {name: i for i, name in enumerate(self.ids)}
        missing = [r for r in robots if r not in index]
        if missing:
            raise ValueError(f"robot {missing[0]!r} is not among the period's ids")
        self.period, self.round, self.settled = int(period), 0, False
        Protocol._starts += 1
        self.started = Protocol._starts  # tells this period's state from any earlier one
        self.bound = team_size - 1 if self.max_rounds is None else self.max_rounds
        self.counts = {}
        here = np.array(sorted({index[r] for r in robots}), dtype=np.int64)
        self._robots = here
        self._slot = np.full(n, -1, dtype=np.int64)
        self._slot[here] = np.arange(here.size)
        obs, tgt = np.asarray(observer, dtype=np.int64), np.asarray(target, dtype=np.int64)
        xs, vs = np.asarray(x, dtype=bool), np.asarray(exact, dtype=bool)
        if xs.shape != (obs.size, self.kappa) or vs.shape != xs.shape or tgt.shape != obs.shape:
            raise ValueError(
                f"rows: observer {obs.shape}, target {tgt.shape}, x {xs.shape}, exact "
                f"{vs.shape}; expected (R,), (R,), (R, {self.kappa}), (R, {self.kappa})"
            )
        valid = (obs >= 0) & (obs < n)
        if np.any((tgt < 0) | (tgt >= n)) or np.any(~valid):
            raise ValueError(f"rows: observer and target are indices of the {n} ids")
        mine = valid & (self._slot[np.where(valid, obs, 0)] >= 0) & (obs != tgt)
        key = obs[mine] * n + tgt[mine]
        by_target = _stable_order(tgt[mine])
        order = by_target[_stable_order(obs[mine][by_target])]  # = argsort(key, "stable")
        self._key = key[order]
        if np.any(np.diff(self._key) == 0):
            raise ValueError("a row (observer, target) appears twice")
        self._obs, self._tgt = obs[mine][order], tgt[mine][order]
        self._given = (obs.copy(), tgt.copy())
        self._given_at = np.full(obs.size, -1, dtype=np.int64)
        self._given_at[np.flatnonzero(mine)[order]] = np.arange(order.size)
        self._v = vs[mine][order].copy()
        self._xp, self._wp = _padded(xs[mine][order]), _padded(self._v)
        self._x, self._w = self._xp[:, : self.kappa], self._wp[:, : self.kappa]
        self._not_v = None
        r = self._key.size
        self._decided = np.full(r, -1, dtype=np.int64)
        self._changed = np.zeros(r, dtype=np.int64)
        self._final = np.zeros(r, dtype=bool)
        self._row_slot = self._slot[self._obs]
        # the neighbour pairs (a here, b anyone), sorted by a then b
        if links is None:
            pa, pb = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        else:
            pa, pb = links.pairs()
            pa, pb = np.asarray(pa, dtype=np.int64), np.asarray(pb, dtype=np.int64)
        keep = (self._slot[pa] >= 0) & (pa != pb) if pa.size else pa.astype(bool)
        pkey = pa[keep] * n + pb[keep]
        if pkey.size > 1 and not np.all(pkey[1:] > pkey[:-1]):  # not sorted, or repeated
            pkey = np.sort(pkey)
            pkey = pkey[_group_starts(pkey)]
        self._pa, self._pb, self._pkey = pkey // n, pkey % n, pkey
        self._pair_slot = self._slot[self._pa]
        self._by_sender = self._table = None
        npairs = pkey.size
        self._heard = np.zeros(npairs, dtype=bool)
        self._kdone = np.zeros(npairs, dtype=bool)
        self._last = np.full(npairs, -1, dtype=np.int64)
        # entries (row, neighbour pair): whether that neighbour measures the row's target, and
        # whether it has sent it as final
        lo = np.searchsorted(self._pa, self._obs, "left")
        count = np.searchsorted(self._pa, self._obs, "right") - lo
        self._plo = lo.astype(np.int64)
        self._entry_start = (np.cumsum(count) - count).astype(np.int64)
        self._entry_rows = np.flatnonzero(count > 0)
        self._holds = np.zeros(int(count.sum()), dtype=bool)
        self._fin = np.zeros(self._holds.size, dtype=bool)
        self._pending = self._heard_all = self._waiting = None
        self._got = np.zeros((npairs, 4), dtype=bool)
        self._outboxes = {}
        self._out_rows = {}
        self._packed = {}
        self._links_cache = None
        self._done = np.zeros(here.size, dtype=bool)
        rlo = np.searchsorted(self._obs, here, "left")
        rhi = np.searchsorted(self._obs, here, "right")
        self._rows_of = (rlo.astype(np.int64), (rhi - rlo).astype(np.int64))
        self._finalise(np.asarray(self._w.all(axis=1) | (self.bound <= 0), dtype=np.bool_), 0)

    @property
    def done(self) -> bool:
        """Every robot here has decided every target it measures."""
        return bool(self._done.all())

    @property
    def serving(self) -> bool:
        """Some robot here, though it may have decided, still has a neighbour that has not
        said it is done, within the bound: it keeps sending its final rows, in case its
        earlier bundles were lost."""
        return self.round < self.bound and bool(self._open().any())

    def _open(self) -> Bool:
        """(G,) the robots here that still send: not done, or a neighbour not done."""
        if self._waiting is None:
            undone = self._pair_slot[~self._kdone]
            self._waiting = np.bincount(undone, minlength=self._robots.size) > 0
        return ~self._done | (self._waiting & (self.round < self.bound))

    def outgoing(self) -> Messages:
        """This round's bundles of the robots here: all their rows, from each robot until it
        has decided and heard every neighbour say it is done (or the bound is reached)."""
        send = np.flatnonzero(self._open())
        starts, counts = self._rows_of[0][send], self._rows_of[1][send]
        rows, bundle = _expand(starts, counts)
        every = rows.size == self._key.size  # then rows is 0, 1, …: the robots' spans cover them
        if every:
            tgt, x, w = self._tgt.copy(), self._x.copy(), self._w.copy()
            final = self._final.copy()
        else:
            tgt, x, w, final = self._tgt[rows], self._x[rows], self._w[rows], self._final[rows]
        out = Messages(
            self.ids,
            self.period,
            self._robots[send],
            np.full(send.size, self.round, dtype=np.int64),
            # done: no bundle follows, either every row is final or this is the last round
            self._done[send] | (self.round >= self.bound - 1),
            np.full(send.size, -1, dtype=np.int64),
            bundle,
            tgt,
            x,
            w,
            final,
            self.team,
        )
        self._count("bundles sent", send.size)
        self._count("rows sent", rows.size)
        self._outboxes[self.round] = out
        self._out_rows[self.round] = None if every else rows
        self._packed.pop(self.round, None)
        return out

    def deliver(self, inbox: Delivery) -> None:
        """Apply the bundles that reached the robots here; drop and count the others (see the
        module's docstring)."""
        for sent, index, receiver in inbox.parts:
            self._deliver(sent, index, receiver)

    def _deliver(self, sent: Messages, index: Int, rcv: Int) -> None:
        d = int(index.size)
        if d == 0:
            return
        if self._robots.size == 0:
            self._count("unknown receiver", d)
            return
        if sent.team != self.team:
            self._count("other team", d)
            return
        if sent.period != self.period:
            self._count("old period" if sent.period < self.period else "future period", d)
            return
        if sent.ids != self.ids:
            raise ValueError("the delivered bundles name agents by other ids than the period's")
        if sent.kappa != self.kappa:
            self._count("malformed", d)
            return
        n = len(self.ids)
        snd, rnd = sent.sender[index], sent.round[index]
        inside = (rcv >= 0) & (rcv < n)
        slot = np.where(inside, self._slot[np.where(inside, rcv, 0)], -1)
        ok = np.ones(d, dtype=bool)
        ok = self._drop(ok, slot < 0, "unknown receiver")
        ok = self._drop(ok, snd == rcv, "own")
        own = self._is_outbox(sent)
        pair = self._pair_by_sender(snd, rcv, slot) if own else self._pair(rcv, snd)
        ok = self._drop(ok, pair < 0, "not a neighbour")
        ok = self._drop(ok, ok & ~self._first(pair, rnd, ok), "duplicate")
        good = np.flatnonzero(ok)
        if good.size == 0:
            return
        gp = pair[good]
        self._got[gp, rnd[good]] = True
        if not self._heard[gp].all():
            self._heard[gp] = True
            self._heard_all = None
        done = sent.done[index[good]]
        if np.any(done & ~self._kdone[gp]):
            np.logical_or.at(self._kdone, gp, done)
            self._waiting = None
        if np.bincount(gp, minlength=self._pa.size).max(initial=0) <= 1:
            self._last[gp] = np.maximum(self._last[gp], rnd[good])
        else:
            np.maximum.at(self._last, gp, rnd[good])
        self._count("bundles received", good.size)
        if own:
            self._join_outbox(sent, gp)
        else:
            self._join_rows(sent, index[good], rcv[good], gp)

    def _join_rows(self, sent: Messages, bundles: Int, receivers: Int, pairs: Int) -> None:
        """Apply the rows of the accepted copies (D,): bundle ``bundles[c]`` of ``sent``
        received by ``receivers[c]`` over neighbour pair ``pairs[c]``."""
        starts, counts = sent._row_spans()
        m, copy = _expand(starts[bundles], counts[bundles])
        i, j = receivers[copy], sent.target[m]
        r = np.where(j != i, self._row(i, j), -1)
        has = r >= 0
        r, m, pl = r[has], m[has], pairs[copy[has]]
        self._mark(self._entry_start[r] + (pl - self._plo[r]), sent.final[m])
        live = ~self._final[r]  # a decided row no longer changes
        r, m = r[live], m[live]
        _or_rows(self._x, r, sent.x[m] & ~self._v[r])
        _or_rows(self._w, r, sent.w[m])

    def _join_outbox(self, sent: Messages, pairs: Int) -> None:
        """Apply the rows of a batch this protocol sent, its bundles accepted over the neighbour
        pairs ``pairs`` (D,): joined through the member links, the rows as words. A pair
        accepted brings every row its sender sent, as all of a robot's rows are sent. A decided
        row is left out: it no longer changes, and its entries are no longer read."""
        links = self._member_links()
        accepted = np.zeros(self._pa.size, dtype=bool)
        accepted[pairs] = True
        use = accepted[links.pair] & ~self._final[links.row]
        if use.all():
            r, s, e, starts = links.row, links.src, links.entry, links.starts
        else:
            keep = np.flatnonzero(use)
            r, s, e = links.row[keep], links.src[keep], links.entry[keep]
            starts = _group_starts(r)
        if r.size == 0:
            return
        box = self._packed_outbox(int(sent.round[0]))
        m = s if box.index is None else box.index[s]
        self._mark(e, sent.final[m])
        if self._not_v is None:
            self._not_v = _words(_padded(~self._v))
        x = np.take(box.x, m, axis=0) & np.take(self._not_v, r, axis=0)
        rows = r[starts]  # the receiving rows, each once
        _words(self._xp)[rows] |= np.bitwise_or.reduceat(x, starts, axis=0)
        _words(self._wp)[rows] |= np.bitwise_or.reduceat(np.take(box.w, m, axis=0), starts, axis=0)

    def _mark(self, entry: Int, final: Bool) -> None:
        """Entries (K,) whose neighbour has sent the row's target, ``final`` (K,) as final."""
        self._holds[entry] = True
        self._fin[entry[final]] = True
        self._pending = None

    def _packed_outbox(self, rnd: int) -> _Packed:
        """The outbox of round ``rnd`` as words."""
        box = self._packed.get(rnd)
        if box is None:
            out, rows = self._outboxes[rnd], self._out_rows[rnd]
            index = None
            if rows is not None:
                index = np.full(self._key.size, -1, dtype=np.int64)
                index[rows] = np.arange(rows.size)
            x, w = _words(_padded(out.x)), _words(_padded(out.w))
            box = self._packed[rnd] = _Packed(x, w, index)
        return box

    def _first(self, pair: Int, rnd: Int, ok: Bool) -> Bool:
        """Copies (pair, round) (D,) → not received before, and the first of equal ones."""
        top = int(rnd[ok].max(initial=0))
        if top >= self._got.shape[1]:
            grown = np.zeros((self._got.shape[0], max(2 * self._got.shape[1], top + 1)), bool)
            grown[:, : self._got.shape[1]] = self._got
            self._got = grown
        p, r = np.maximum(pair, 0), np.minimum(rnd, self._got.shape[1] - 1)
        fresh = ok.copy()  # (a robot without neighbours has no row of _got to look at)
        fresh[ok] = ~self._got[p[ok], r[ok]]
        cand = np.flatnonzero(fresh)
        if cand.size < 2 or (
            np.all(r[cand] == r[cand[0]])
            and np.bincount(p[cand], minlength=self._got.shape[0]).max() <= 1
        ):
            return np.asarray(fresh, dtype=np.bool_)  # one round, each pair once
        first = np.zeros(pair.size, dtype=bool)
        _, at = np.unique(p[cand] * self._got.shape[1] + r[cand], return_index=True)
        first[cand[at]] = True
        return first

    def _is_outbox(self, sent: Messages) -> bool:
        if sent.size == 0:
            return False
        box = self._outboxes.get(int(sent.round[0]))
        return box is sent

    def _member_links(self) -> _MemberLinks:
        """Who passes what to whom when every sender is run here too (see :class:`_MemberLinks`),
        computed once a period."""
        if self._links_cache is None:
            order = _stable_order(self._tgt)
            tg = self._tgt[order]
            first = _group_starts(tg)
            size = np.diff(np.append(first, tg.size))
            group = np.repeat(np.arange(first.size), size)  # of each row in target order
            lo, count = np.empty_like(order), np.empty_like(order)
            lo[order], count[order] = first[group], size[group]
            at, r = _expand(lo, count)  # each row with every row of its target, in row order
            s = order[at]
            keep = r != s
            r, s = r[keep], s[keep]
            pl = self._pair_here(self._obs[r], self._obs[s])
            keep = pl >= 0
            r, s, pl = r[keep], s[keep], pl[keep]
            e = self._entry_start[r] + (pl - self._plo[r])
            self._links_cache = _MemberLinks(r, s, pl, e, _group_starts(r))
        return self._links_cache

    def advance(self, *, quiet: bool = False) -> None:
        """End the round: mark the rows that can no longer change final, and the robots all of
        whose rows are final done. ``quiet``: the transport delivered every bundle of the round
        and no row changed, so none ever will (a fixed point): every row is final."""
        t = self.round + 1
        exact = self._w.all(axis=1)
        if self._heard_all is None:
            unheard = self._pair_slot[~self._heard]
            self._heard_all = np.bincount(unheard, minlength=self._robots.size) == 0
        if self._pending is None:
            self._pending = np.zeros(self._key.size, dtype=bool)
            if self._entry_rows.size:
                waiting_for = self._holds & ~self._fin
                first = self._entry_start[self._entry_rows]
                self._pending[self._entry_rows] = np.logical_or.reduceat(waiting_for, first)
        settled = self._heard_all[self._row_slot] & ~self._pending if self._key.size else exact
        self._finalise(np.asarray(exact | settled | (t >= self.bound) | quiet, dtype=np.bool_), t)
        if quiet:
            self.settled = True
        self.round = t

    def note_changes(self, before: tuple[Bool, Bool]) -> bool:
        """The rows' (x, w) at the start of the round → whether any changed (recording the round
        in which each row's x last changed)."""
        x0, w0 = before
        moved = np.any(self._x != x0, axis=1)
        self._changed[moved] = self.round + 1
        return bool(moved.any() or np.any(self._w != w0))

    def snapshot(self) -> tuple[Bool, Bool]:
        """The rows' (x, w) now, for :meth:`note_changes`."""
        return self._x.copy(), self._w.copy()

    def neighbours(self) -> dict[str, frozenset[str]]:
        """Per robot here, the robots it hears in the period (its links), done or not: a
        transport may drop a bundle from anyone else before decoding it."""
        out: dict[str, set[str]] = {self.ids[int(r)]: set() for r in self._robots}
        for a, b in zip(self._pa.tolist(), self._pb.tolist(), strict=True):
            out[self.ids[a]].add(self.ids[b])
        return {r: frozenset(ks) for r, ks in out.items()}

    def waiting(self) -> dict[str, set[str]]:
        """Per robot here that has not decided, the neighbours that have not said they are done
        and whose bundle of the current round has not arrived."""
        out: dict[str, set[str]] = {}
        wait = ~self._kdone & (self._last < self.round)
        for a, b in zip(self._pa[wait].tolist(), self._pb[wait].tolist(), strict=True):
            if not self._done[self._slot[a]]:
                out.setdefault(self.ids[a], set()).add(self.ids[b])
        return out

    # --- the outcome ---------------------------------------------------------------------------

    def rows(self) -> tuple[Int, Int, Bool, Bool, Int]:
        """(observer, target, x, known, decided round) of the rows run here, sorted by observer,
        then target; the decided round counts exchanges (0: final before any)."""
        return self._obs, self._tgt, self._x.copy(), self._x | self._w, self._decided.copy()

    def rounds(self) -> dict[int, int]:
        """Target index → the number of rounds after which no row about it changed its x."""
        if self._tgt.size == 0:
            return {}
        targets, inverse = np.unique(self._tgt, return_inverse=True)
        most = np.zeros(targets.size, dtype=np.int64)
        np.maximum.at(most, inverse, self._changed)
        return dict(zip(targets.tolist(), most.tolist(), strict=True))

    def knowledge(self, kn: Knowledge) -> Knowledge:
        """The own knowledge the period started from → with ``agreed`` and ``known`` of the rows
        run here (the others keep their own) and ``rounds`` (target → (rounds, -1, -1))."""
        obs = kn.observations
        o, t = np.asarray(obs.observer, dtype=np.int64), np.asarray(obs.target, dtype=np.int64)
        given = self._given
        if given is not None and np.array_equal(o, given[0]) and np.array_equal(t, given[1]):
            at = self._given_at  # the rows given to start
        else:
            at = _lookup(self._key, o * len(self.ids) + t)
        hit = at >= 0
        agreed, known = kn.agreed.copy(), kn.known.copy()
        agreed[hit] = self._x[at[hit]]
        known[hit] = self._x[at[hit]] | self._w[at[hit]]
        rounds = {t: (r, -1, -1) for t, r in self.rounds().items()}
        return replace(kn, agreed=agreed, known=known, rounds=rounds)

    # --- internals -----------------------------------------------------------------------------

    def _finalise(self, final: Bool, t: int) -> None:
        new = final & ~self._final
        self._decided[new] = t
        self._final |= final
        open_rows = np.bincount(self._row_slot[~self._final], minlength=self._robots.size)
        self._done = open_rows == 0

    def _drop(self, ok: Bool, bad: Bool, reason: str) -> Bool:
        hit = ok & bad
        self._count(reason, int(hit.sum()))
        return ok & ~bad

    def _count(self, reason: str, k: int) -> None:
        if k:
            self.counts[reason] = self.counts.get(reason, 0) + int(k)

    def _pair(self, a: Int, b: Int) -> Int:
        """Pairs (a here, b) → their index among the neighbour pairs, -1 if not neighbours."""
        return _lookup(self._pkey, a * len(self.ids) + b)

    def _pair_here(self, a: Int, b: Int) -> Int:
        """As :meth:`_pair`, for robots a and b both here."""
        table = self._pair_table()
        if table is None:
            return self._pair(a, b)
        return table[self._slot[a], self._slot[b]].astype(np.int64)

    def _pair_table(self) -> NDArray[np.int32] | None:
        """(G, G): the pair (a hears b) of robots here by their slots, -1 if not neighbours;
        None when more than :attr:`TABLE` robots are here."""
        g = self._robots.size
        if self._table is None and g <= self.TABLE:
            self._table = np.full((g, g), -1, dtype=np.int32)
            both = np.flatnonzero(self._slot[self._pb] >= 0)
            self._table[self._pair_slot[both], self._slot[self._pb[both]]] = both
        return self._table

    def _pair_by_sender(self, b: Int, a: Int, slot: Int) -> Int:
        """As :meth:`_pair` (a hears b), for b here and a of ``slot`` (-1: not here): read from
        the table, or searched by b first: a batch sent here is copied to the neighbours of
        each sender in turn, which makes these keys nearly sorted."""
        table = self._pair_table()
        if table is not None:
            at = table[np.maximum(slot, 0), self._slot[b]].astype(np.int64)
            return np.where(slot >= 0, at, -1)
        if self._by_sender is None:
            order = _stable_order(self._pb)  # by b, then a: the pairs are sorted by a
            self._by_sender = (self._pb[order] * len(self.ids) + self._pa[order], order)
        keys, order = self._by_sender
        at = _lookup(keys, b * len(self.ids) + a)
        return np.where(at >= 0, order[np.maximum(at, 0)], -1) if order.size else at

    def _row(self, i: Int, j: Int) -> Int:
        return _lookup(self._key, i * len(self.ids) + j)


@dataclass(frozen=True, eq=False)
class _MemberLinks:
    """Per link (L,), grouped by receiving row: ``row`` r, ``src`` s (row s's target is row
    r's, and r's observer hears s's), their neighbour ``pair`` and the ``entry`` of (r, pair);
    ``starts`` (U,): the first link of each receiving row."""

    row: Int
    src: Int
    pair: Int
    entry: Int
    starts: Int


@dataclass(frozen=True, eq=False)
class _Packed:
    """An outbox's estimates ``x`` and coverage ``w`` as words (M, W) (:func:`_words`);
    ``index`` (R,): each row's row in the outbox (-1: not sent; None: the outbox holds every
    row, in order)."""

    x: Words
    w: Words
    index: Int | None


def _padded(bits: Bool) -> Bool:
    """Bits (M, κ) → (M, 8·W), W = max(1, ⌈κ/8⌉): the bits, then False up to whole words."""
    out = np.zeros((bits.shape[0], 8 * max(1, -(-bits.shape[1] // 8))), dtype=bool)
    out[:, : bits.shape[1]] = bits
    return out


def _words(padded: Bool) -> Words:
    """Padded bits (M, 8·W) (:func:`_padded`) → a view of them as words (M, W), 8 bits (one
    byte each, 0 or 1) to a word: ``|`` and ``&`` of words are those of the bits."""
    return padded.view(np.uint64)


def _group_starts(keys: Int) -> Int:
    """Sorted keys (L,) → the index of the first of each run of equal keys."""
    if keys.size == 0:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.concatenate([[True], keys[1:] != keys[:-1]]))


def _stable_order(values: Int) -> Int:
    """``np.argsort(values, kind="stable")`` (equal values in their order), by a radix sort when
    they fit in 16 bits (agent indices of a team of up to 65,536)."""
    if values.size and int(values.min()) >= 0 and int(values.max()) <= 0xFFFF:
        return np.argsort(values.astype(np.uint16), kind="stable").astype(np.int64)
    return np.argsort(values, kind="stable").astype(np.int64)


def _or_rows(into: Bool, rows: Int, values: Bool) -> None:
    """into[rows[m]] |= values[m] for every m, repeated rows included."""
    some = np.flatnonzero(values.any(axis=1))
    if some.size == 0:
        return
    r, v = rows[some], values[some]
    if r.size > 1 and np.any(r[1:] < r[:-1]):
        order = np.argsort(r, kind="stable")
        r, v = r[order], v[order]
    starts = _group_starts(r)
    into[r[starts]] |= np.logical_or.reduceat(v, starts, axis=0)


def _lookup(sorted_keys: Int, keys: Int) -> Int:
    """Keys → their positions in sorted_keys, -1 where absent."""
    if sorted_keys.size == 0:
        return np.full(keys.shape, -1, dtype=np.int64)
    at = np.minimum(np.searchsorted(sorted_keys, keys), sorted_keys.size - 1)
    return np.where(sorted_keys[at] == keys, at, -1).astype(np.int64)


R = TypeVar("R", bound="ConsensusRounds")


# --- transports --------------------------------------------------------------------------------


class ConsensusRounds(TypingProtocol):
    """What transports and :func:`run_period` use of a consensus run round by round:
    :class:`Protocol` (eq. 8) or :class:`rulec.runtime.resilient.ResilientProtocol` (liars)."""

    period: int
    round: int
    ids: tuple[str, ...]
    kappa: int
    started: int
    counts: dict[str, int]

    @property
    def done(self) -> bool: ...

    @property
    def serving(self) -> bool: ...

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
    ) -> None: ...

    def outgoing(self) -> Messages: ...

    def deliver(self, delivery: Delivery) -> None: ...

    def advance(self, *, quiet: bool = False) -> None: ...

    def snapshot(self) -> Any: ...

    def note_changes(self, before: Any) -> bool: ...

    def neighbours(self) -> dict[str, frozenset[str]]: ...

    def waiting(self) -> dict[str, set[str]]: ...

    def rows(self) -> tuple[Int, Int, Bool, Bool, Int]: ...

    def rounds(self) -> dict[int, int]: ...

    def knowledge(self, kn: Knowledge) -> Knowledge: ...


@runtime_checkable
class Transport(TypingProtocol):
    """Delivers the bundles of a round among robots: in process, lossy, over a network."""

    reliable: bool
    """Every bundle reaches every neighbour in the round it is sent (then a round that changes
    nothing is a fixed point)."""

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        """This round's bundles of the robots of ``protocol`` → the bundles that reach them in
        this round (each copy with its receiver)."""
        ...


class InProcessTransport:
    """Every bundle to every neighbour of its sender, in the round it is sent: links among the
    period's ids (None: nobody hears anybody)."""

    reliable = True

    def __init__(self, links: Links | None) -> None:
        self.links = links
        self._pairs: tuple[Int, Int] | None = None

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        """Copies of each bundle, one per neighbour of its sender."""
        if self._pairs is None:
            z = np.zeros(0, dtype=np.int64)
            heard, speaker = (z, z) if self.links is None else self.links.pairs()
            order = _stable_order(speaker)  # (a hears b) grouped by b
            self._pairs = (speaker[order], heard[order])
        by_speaker, listener = self._pairs
        lo = np.searchsorted(by_speaker, outgoing.sender, "left")
        hi = np.searchsorted(by_speaker, outgoing.sender, "right")
        at, bundle = _expand(lo, hi - lo)
        return outgoing.copies(bundle, listener[at])


def run_period(protocol: R, transport: Transport) -> R:
    """Drive a started protocol through its rounds over a transport until every robot here has
    decided and, over an unreliable transport, no neighbour may still need its bundles (see
    :attr:`Protocol.serving`). With a reliable transport, a round that changes no row ends the
    period (the fixed point: every later round would change nothing)."""
    while not protocol.done or (not transport.reliable and protocol.serving):
        before = protocol.snapshot()
        inbox = transport.exchange(protocol.round, protocol.outgoing(), protocol)
        protocol.deliver(inbox)
        moved = protocol.note_changes(before)
        protocol.advance(quiet=transport.reliable and not moved)
    return protocol
