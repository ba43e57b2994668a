"""The consensus bundles of a team over Zenoh: sessions, key expressions, a round's deadline.

:class:`ZenohTransport` is the :class:`rulec.runtime.protocol.Transport` of the robots that one
process runs (one robot on board; several in a test), over a Zenoh session in *peer* mode: no
router, multicast scouting off, explicit ``listen`` and ``connect`` endpoints
(:class:`Endpoints`; docs/NETWORK.md). Everything a team says is under ``rulec/<team>/``
(:func:`key`):

- ``rulec/<team>/consensus/<period>/<sender>/<receiver>``: one
  :class:`~rulec.runtime.protocol.Bundle` (``Bundle.encode()`` bytes) per robot, round and
  neighbour. Each robot subscribes to ``…/consensus/*/*/<id>`` only, so Zenoh carries a bundle
  to its receiver alone: a robot's traffic per round grows with its neighbours, not with the
  team (a put on a key per sender would reach every robot of the team). The period comes first
  so that a recorder or a router can select one period (``rulec/t/consensus/12/**``) without
  decoding anything; the sender lets a receiver drop a bundle from a robot it does not hear
  before decoding it. The round is only in the bundle (rounds follow each other within
  milliseconds, and a late bundle of the same period is still sound).
- ``rulec/<team>/observations/<id>``, ``rulec/<team>/verdicts/<id>``: what a robot measures (from
  a world or an autopilot bridge) and what it concludes (:mod:`rulec.runtime.frames`);
- ``rulec/<team>/hello/<id>``, ``rulec/<team>/control``: readiness and the end of a run.

A round ends when no robot here waits for a neighbour (its protocol's ``waiting()`` is empty once
the bundles that arrived are counted) or at its deadline (``round_timeout`` seconds after the round
began). Bundles of a later round or period are held until their round; a late bundle of the
current period is delivered at once (sound whenever it arrives); one of an earlier period is
dropped, as is a payload that does not decode, and both are counted in :attr:`counts`.

Only this module and the node and world processes import ``zenoh`` (the ``zenoh`` extra);
generated monitors never do.
"""

from __future__ import annotations

import json
import queue
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Self

import zenoh

if TYPE_CHECKING:
    from rulec.runtime.faults import FaultPlan
    from rulec.runtime.protocol import Bundle, ConsensusRounds, Delivery, Messages

    Rewrite = Callable[[Bundle, str, ConsensusRounds], Bundle | None]
    """What a robot here sends a neighbour in place of a bundle (None: nothing)."""

__all__ = [
    "Endpoints",
    "Inbox",
    "NetworkError",
    "ZenohTransport",
    "check_chunk",
    "config",
    "key",
    "open_session",
]

ROOT = "rulec"
_PERIOD = re.compile(r"[0-9]{1,10}")  # ASCII digits only: int() of other digits fails
HOLD_PERIODS = 2  # bundles of at most this many periods ahead are held; later ones dropped
MAX_HELD = 100_000  # undecoded bundles held for later periods, at most
MAX_SAMPLES_PER_ROUND = 1_000_000  # a round ends after this many samples, deadline or not
_CHUNK = re.compile(r"[^/*$#?\s]+")
_LOCATOR = re.compile(r"[a-z][a-z0-9+-]*/[^\s/][^\s]*")
_SOURCE = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")  # where in Zenoh's sources an error arose
DEFAULT_ROUND_TIMEOUT = 2.0
"""Seconds a round waits for the neighbours' bundles before it ends without them."""


class NetworkError(Exception):
    """A session that cannot be opened or an endpoint or name that Zenoh refuses; the message
    says which."""


def check_chunk(name: str, what: str) -> str:
    """A team name or robot id as one chunk of a key expression: non-empty, without ``/``,
    ``*``, ``$``, ``#``, ``?`` or white space. ValueError otherwise."""
    if not isinstance(name, str) or not _CHUNK.fullmatch(name):
        raise ValueError(
            f"{what} {name!r} cannot be a key chunk: use letters, digits, '-', '_', '.' "
            "(no '/', '*', '$', '#', '?' or spaces)"
        )
    return name


def key(team: str, kind: str, *chunks: object) -> str:
    """``rulec/<team>/<kind>/<chunk>/…``: the key of a team's ``consensus`` (period, sender,
    receiver), ``observations`` or ``verdicts`` (id), ``hello`` (id) or ``control``. A chunk
    ``*`` is the wildcard of one chunk (for subscribers)."""
    parts = [ROOT, check_chunk(team, "team"), kind]
    for c in chunks:
        s = str(c)
        parts.append(s if s == "*" else check_chunk(s, "id"))
    return "/".join(parts)


@dataclass(frozen=True)
class Endpoints:
    """Where a session listens and which peers it connects to, as Zenoh locators
    (``tcp/127.0.0.1:7447``, ``tcp/[::]:0``, ``udp/…``, ``tls/…``); ``config_file``: a Zenoh
    configuration (JSON5) read first, for what the options do not cover (TLS, access control);
    ``gossip``: peers learn of each other's listeners through the peers they connect to, so a
    team forms a full mesh when each connects to one common peer."""

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config_file: str | None = None
    gossip: bool = True


def _reason(err: BaseException) -> str:
    """A Zenoh error's message without the places in Zenoh's sources it names."""
    text = _SOURCE.sub("", str(err))
    m = re.search(r'msg: "([^"]*)"', text)
    return (m.group(1) if m else text).strip()


def config(endpoints: Endpoints) -> zenoh.Config:
    """The Zenoh configuration of a peer: ``mode`` peer, multicast scouting off, the given
    endpoints (and the configuration file first, if any). NetworkError for a file or a locator
    Zenoh refuses."""
    for what, eps in (("listen", endpoints.listen), ("connect", endpoints.connect)):
        for ep in eps:
            if not _LOCATOR.fullmatch(ep):
                raise NetworkError(
                    f"--{what} {ep!r}: expected a Zenoh locator <protocol>/<address>, "
                    "e.g. tcp/127.0.0.1:7447"
                )
    try:
        if endpoints.config_file is not None:
            if not Path(endpoints.config_file).is_file():
                raise NetworkError(f"{endpoints.config_file}: no such Zenoh configuration file")
            try:
                c = zenoh.Config.from_file(endpoints.config_file)
            except zenoh.ZError as err:
                raise NetworkError(
                    f"{endpoints.config_file}: not a Zenoh configuration: {_reason(err)}"
                ) from None
        else:
            c = zenoh.Config()
        c.insert_json5("mode", json.dumps("peer"))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("scouting/gossip/enabled", json.dumps(endpoints.gossip))
        c.insert_json5("listen/endpoints", json.dumps(list(endpoints.listen)))
        c.insert_json5("connect/endpoints", json.dumps(list(endpoints.connect)))
    except zenoh.ZError as err:
        raise NetworkError(f"Zenoh configuration: {_reason(err)}") from None
    return c


def open_session(endpoints: Endpoints) -> zenoh.Session:
    """A session of a peer with these endpoints; close it (``with``) when done, or the
    interpreter may wait for it at exit. NetworkError if it cannot be opened (a listen address
    in use, a locator Zenoh does not read)."""
    try:
        return zenoh.open(config(endpoints))
    except zenoh.ZError as err:
        shown = ", ".join(endpoints.listen) or "no endpoint"
        raise NetworkError(
            f"cannot open a Zenoh session listening on {shown}: {_reason(err)}"
        ) from None


class Inbox:
    """A subscriber whose samples wait in a queue: (key, payload bytes), read with a timeout.

    ``skip`` (key → bool) drops samples before they are queued (a robot's own puts) and counts
    them in ``skipped``."""

    def __init__(
        self,
        session: zenoh.Session,
        key_expr: str | Sequence[str],
        skip: Callable[[str], bool] | None = None,
    ) -> None:
        self._queue: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
        self._skip = skip
        self.skipped = 0
        exprs = [key_expr] if isinstance(key_expr, str) else list(key_expr)
        self._subscribers = [session.declare_subscriber(k, self._put) for k in exprs]

    def _put(self, sample: zenoh.Sample) -> None:
        k = str(sample.key_expr)
        if self._skip is not None and self._skip(k):
            self.skipped += 1
            return
        self._queue.put((k, sample.payload.to_bytes()))

    def get(self, timeout: float) -> tuple[str, bytes] | None:
        """The next sample, waiting at most ``timeout`` seconds (None: none came)."""
        try:
            if timeout <= 0:
                return self._queue.get_nowait()
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def drain(self) -> list[tuple[str, bytes]]:
        """Every sample waiting now."""
        out: list[tuple[str, bytes]] = []
        while True:
            item = self.get(0)
            if item is None:
                return out
            out.append(item)

    def close(self) -> None:
        for sub in self._subscribers:
            sub.undeclare()  # type: ignore[no-untyped-call]
        self._subscribers = []


class ZenohTransport:
    """The consensus of the robots ``robots`` of this process over a Zenoh session.

    Use as a context manager: it declares its subscriber on entry and undeclares it on exit (a
    transport opened with :meth:`open` owns its session and closes it too). ``round_timeout``:
    the seconds a round waits for the neighbours' bundles; ``clock``: a monotonic clock;
    ``plan``: a simulator's :class:`~rulec.runtime.faults.FaultPlan`, applied to every copy
    received (lost, or due ``delay`` rounds later), as
    :class:`~rulec.runtime.faults.LossyTransport` applies it in process; ``rewrite``: a hook
    ``(bundle, receiver, protocol) → bundle or None`` applied to each bundle of a robot here for
    each neighbour before it is encoded (what is sent instead; None: nothing): a simulated liar's
    lies (:meth:`rulec.sim.liars.LiarState.rewrite`).
    """

    reliable = False  # a robot never sees the whole team, so never a global fixed point

    def __init__(
        self,
        session: zenoh.Session,
        team: str,
        robots: Sequence[str],
        *,
        round_timeout: float = DEFAULT_ROUND_TIMEOUT,
        clock: Callable[[], float] = time.monotonic,
        plan: FaultPlan | None = None,
        rewrite: Rewrite | None = None,
    ) -> None:
        if not round_timeout > 0:
            raise ValueError(f"round_timeout is {round_timeout}; a number of seconds > 0")
        self.session = session
        self.team = check_chunk(team, "team")
        self.robots = tuple(check_chunk(r, "robot id") for r in robots)
        self.round_timeout = float(round_timeout)
        self.clock = clock
        self._counts: dict[str, int] = {}
        self._owned = False
        self._inbox: Inbox | None = None
        self._held: list[tuple[int, str, Bundle]] = []  # (due round, receiver, bundle)
        self._phys: dict[tuple[str, str], int] = {}  # (receiver, sender) → last round come
        self._said_done: set[tuple[str, str]] = set()
        self._phys_period = -1
        self.plan: FaultPlan | None = plan
        self.rewrite: Rewrite | None = rewrite
        self.sent_fates: list[tuple[int, int]] = []
        """With a plan: (due round, delay) of each copy sent since :meth:`end_period`, due -1
        for a lost one."""
        self._early: list[tuple[str, bytes]] = []  # of a later period, not decoded yet
        self._hearing: tuple[tuple[int, int, int], dict[str, frozenset[str]]] | None = None
        self._own = 0  # own puts dropped by closed inboxes
        self._prefix = key(team, "consensus") + "/"

    @classmethod
    def open(
        cls, endpoints: Endpoints, team: str, robots: Sequence[str], **options: Any
    ) -> ZenohTransport:
        """A transport over a new session that it closes on exit."""
        t = cls(open_session(endpoints), team, robots, **options)
        t._owned = True
        return t

    # --- lifetime --------------------------------------------------------------------------------

    def __enter__(self) -> Self:
        if self._inbox is None:
            mine = set(self.robots)
            prefix = self._prefix

            def own(k: str) -> bool:
                parts = k[len(prefix) :].split("/")
                return len(parts) == 3 and parts[1] in mine

            exprs = [key(self.team, "consensus", "*", "*", r) for r in self.robots]
            self._inbox = Inbox(self.session, exprs, own)
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Undeclare the subscribers (and close the session if this transport opened it)."""
        if self._inbox is not None:
            self._inbox.close()
            self._own += self._inbox.skipped
            self._inbox = None
        if self._owned and not self.session.is_closed():
            self.session.close()  # type: ignore[no-untyped-call]

    # --- the Transport interface -----------------------------------------------------------------

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        """Send this round's bundles — one put per neighbour of the sender, on
        ``rulec/<team>/consensus/<period>/<sender>/<receiver>``; a neighbour here gets it at
        once — then gather the bundles addressed to the robots here until none waits for a
        neighbour or the round's deadline passes."""
        from rulec.runtime.protocol import Delivery, Messages

        inbox = self._require()
        period = protocol.period
        if period != self._phys_period:
            self._phys, self._said_done, self._phys_period = {}, set(), period
        hears = self._hearing_of(protocol)
        here = set(self.robots)
        got: list[tuple[str, Bundle]] = []
        for honest in outgoing.bundles():
            data_of = {id(honest): (honest, honest.encode())}  # the bundle kept: its id stays its
            for q in sorted(hears.get(honest.sender, ())):
                b = honest
                if self.rewrite is not None:
                    lie = self.rewrite(honest, q, protocol)
                    if lie is None:
                        self._count("withheld by the rewrite")
                        continue
                    if lie is not honest:
                        self._count("rewritten")
                    b = lie
                encoded = data_of.get(id(b))
                if encoded is None:
                    encoded = data_of[id(b)] = (b, b.encode())
                data = encoded[1]
                self._count("copies sent")
                if self.plan is not None:  # the copy's fate, as the sender's side records it
                    delay = self.plan.fate(b.period, b.round, b.sender, q)
                    self.sent_fates.append((-1, 0) if delay is None else (b.round + delay, delay))
                if q in here:  # a neighbour in this process
                    self._arrive(q, b, round, got, True)
                else:
                    self.session.put(key(self.team, "consensus", b.period, b.sender, q), data)
                    self._count("bundles put")
        wanted = {(i, k) for i, ks in protocol.waiting().items() for k in ks}
        deadline = self.clock() + self.round_timeout
        keep: list[tuple[int, str, Bundle]] = []
        for held in self._held:  # held from earlier rounds: now due, still early, or too old
            due, q, b = held
            if b.period < period:
                self._count("old period")
            elif b.period == period and due <= round:
                self._deliver(q, b, round, due, got)
            else:
                keep.append(held)
        self._held = keep
        early, self._early = self._early, []
        for raw in early:  # held from earlier periods, undecoded
            self._sort(raw, period, round, hears, False, got)
        wanted = self._still(wanted, round)
        taken = 0
        while True:
            left = deadline - self.clock()
            if left <= 0 or taken >= MAX_SAMPLES_PER_ROUND:
                # the deadline holds however fast samples come (a flood, a replay)
                if wanted:
                    self._count("rounds ended at the deadline")
                break
            sample = inbox.get(0 if not wanted else left)
            if sample is None:
                if not wanted:
                    break
                continue
            taken += 1
            self._sort(sample, period, round, hears, True, got)
            wanted = self._still(wanted, round)
        out = Delivery()
        for r in self.robots:
            if r not in protocol.ids:
                continue
            to_r = [b for q, b in got if q == r]
            msgs, dropped = Messages.of(to_r, protocol.ids, period, protocol.kappa, r, self.team)
            for reason, n in dropped.items():
                self._count(reason, n)
            out = out + msgs.delivered()
        return out

    # --- internals -------------------------------------------------------------------------------

    def end_period(self) -> int:
        """The period is over here: drop the copies held for a later round of it (counted as
        ``held past the period``) and forget :attr:`sent_fates` → how many were dropped."""
        self.sent_fates = []
        late = [h for h in self._held if h[2].period <= self._phys_period]
        self._held = [h for h in self._held if h[2].period > self._phys_period]
        if late:
            self._count("held past the period", len(late))
        return len(late)

    def _require(self) -> Inbox:
        if self._inbox is None:
            raise RuntimeError("use a ZenohTransport in a `with` block: it declares a subscriber")
        return self._inbox

    def _hearing_of(self, protocol: ConsensusRounds) -> dict[str, frozenset[str]]:
        """Per robot here, the robots it hears in the protocol's period (cached per period);
        links are symmetric, so these are also the robots it sends to."""
        tag = (id(protocol), protocol.period, protocol.started)
        if self._hearing is None or self._hearing[0] != tag:
            self._hearing = (tag, protocol.neighbours())
        return self._hearing[1]

    def _sort(
        self,
        item: tuple[str, bytes],
        period: int,
        round: int,
        hears: dict[str, frozenset[str]],
        new: bool,
        got: list[tuple[str, Bundle]],
    ) -> None:
        """A sample → (its receiver here, its bundle) appended to ``got`` if it is due in this
        round of this period; otherwise it is dropped (an earlier period, a sender its receiver
        does not hear, a malformed payload) or held (a later period, undecoded; a later round),
        and counted (``held`` once, when new)."""
        k, payload = item
        parts = k[len(self._prefix) :].split("/")
        if not (k.startswith(self._prefix) and len(parts) == 3 and _PERIOD.fullmatch(parts[0])):
            self._count("malformed")
            return
        per, sender, receiver = int(parts[0]), parts[1], parts[2]
        if per < period:
            self._count("old period")
            return
        if per > period:
            if per > period + HOLD_PERIODS or len(self._early) >= MAX_HELD:
                self._count("future period")
                return
            self._early.append(item)
            if new:
                self._count("held")
            return
        if sender not in hears.get(receiver, ()):
            self._count("not a neighbour")
            return
        b = self._decode(k, payload)
        if b is not None:
            self._arrive(receiver, b, round, got, new)

    def _arrive(
        self, receiver: str, b: Bundle, round: int, got: list[tuple[str, Bundle]], new: bool
    ) -> None:
        """A copy of this period for a robot here: noted as come, then through the fault plan
        (if any: lost, or due some rounds later), then due now (into ``got``) or held."""
        pair = (receiver, b.sender)
        self._phys[pair] = max(self._phys.get(pair, -1), b.round)
        if b.done:
            self._said_done.add(pair)
        due = b.round
        if self.plan is not None:
            delay = self.plan.fate(b.period, b.round, b.sender, receiver)
            if delay is None:
                self._count("lost by the plan")
                return
            if delay:
                self._count("delayed by the plan")
            due += delay
        if due > round:
            self._held.append((due, receiver, b))
            if new:
                self._count("held")
            return
        self._deliver(receiver, b, round, due, got)

    def _deliver(
        self, receiver: str, b: Bundle, round: int, due: int, got: list[tuple[str, Bundle]]
    ) -> None:
        if due < round:
            self._count("late")
        if self.plan is not None:
            self._count("delivered")
            if due > b.round:
                self._count("delivered late by the plan")
        got.append((receiver, b))

    def _still(self, wanted: set[tuple[str, str]], round: int) -> set[tuple[str, str]]:
        """The (robot here, neighbour) pairs still waited for: the neighbour's copy of this
        round has not come (nor, without a fault plan, a copy saying it is done). With a plan
        a copy counts when it comes, whatever its fate: a neighbour sends in every round while
        the robot here has not decided, so once its copy of this round is in, every copy due
        now is (the copies of a link come in order)."""
        phys, done = self._phys, self._said_done
        if self.plan is None:
            return {w for w in wanted if phys.get(w, -1) < round and w not in done}
        return {w for w in wanted if phys.get(w, -1) < round}

    def _decode(self, k: str, payload: bytes) -> Bundle | None:
        """A sample → its bundle; None (counted) for a payload that does not decode, or whose
        key does not name its period and sender."""
        from rulec.runtime.protocol import Bundle, MessageError

        try:
            b = Bundle.decode(payload)
        except MessageError:
            self._count("malformed")
            return None
        if not k.startswith(f"{self._prefix}{b.period}/{b.sender}/") or b.team != self.team:
            self._count("malformed")
            return None
        return b

    def _count(self, what: str, n: int = 1) -> None:
        self._counts[what] = self._counts.get(what, 0) + n

    @property
    def counts(self) -> dict[str, int]:
        """What the transport did and dropped, by reason: ``bundles put``, ``own`` (a bundle
        that names a robot here as its sender), ``held`` (early), ``late``, ``old period``,
        ``not a neighbour``,
        ``malformed``, ``rounds ended at the deadline``, and the protocol's reasons for the
        bundles it refused to address (``other team``, ``unknown sender``, …)."""
        out = dict(self._counts)
        own = self._own + (0 if self._inbox is None else self._inbox.skipped)
        if own:
            out["own"] = own
        return out
