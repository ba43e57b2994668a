"""One robot's monitor as a process (``rulec node``): its measurements in, the team's consensus
over Zenoh, its verdicts out (docs/NETWORK.md).

Every period: the robot's :class:`~rulec.runtime.monitor.Observations` (from a Zenoh key where a
world or an autopilot bridge publishes them, or from a replayed track file) →
``Monitor.sense`` → the consensus :class:`~rulec.runtime.protocol.Protocol` with its neighbours
over :class:`~rulec.runtime.zenoh_transport.ZenohTransport` → ``Monitor.candidates`` →
``Monitor.judge``. With ``--keys``, ``--claims`` or ``--f`` the consensus is a
:class:`~rulec.runtime.resilient.ResilientProtocol` kept for the run (signed claims checked
against the roster of ``--keys``, read at start by :func:`load_keys`). The verdicts are put on
``rulec/<team>/verdicts/<id>`` (:func:`rulec.runtime.frames.verdicts_frame`) and logged as JSON
lines.

A frame of a period not after the last one run is dropped (``stale observations``): run again,
it would make the robot sign a second claim for the period, as an equivocator does. A frame's
fault and liar plans are followed only by a node of a simulated world (``--simulated``); any
other node runs the frame without them (``plans ignored``).

Before its first period a node says hello on ``rulec/<team>/hello/<id>`` (with the ids it has
heard), so that whoever starts a team knows when every robot hears every other. It stops at the
end-of-run message on ``rulec/<team>/control``, at SIGINT or SIGTERM, or when its source ends,
closing its session in every case.
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

import numpy as np

from rulec.runtime.frames import FrameError, ObservationsFrame, read_observations, verdicts_frame
from rulec.runtime.keys import Keyring, Roster
from rulec.runtime.monitor import Agent, Monitor, Observations, PeriodVerdicts
from rulec.runtime.protocol import Protocol
from rulec.runtime.resilient import ResilientProtocol
from rulec.runtime.verify import VERDICTS
from rulec.runtime.zenoh_transport import (
    DEFAULT_ROUND_TIMEOUT,
    Endpoints,
    Inbox,
    ZenohTransport,
    check_chunk,
    key,
    open_session,
)

__all__ = [
    "CLAIMS",
    "END",
    "NodeError",
    "NodeOptions",
    "RobotMonitor",
    "Stopped",
    "load_keys",
    "resolve_claims",
    "run_node",
]

HELLO_EVERY = 0.1  # seconds between looks at the hellos while a node waits for its first period
HELLO_CHANGED = 0.2  # at most this often a hello when what a node has heard changes
HELLO_REPEAT = 1.0  # and this often regardless
POLL = 0.2  # seconds between checks for a stop while waiting for data


class NodeError(Exception):
    """Options or inputs a node cannot run with; the message says which."""


class Stopped(Exception):
    """SIGINT or SIGTERM: stop after closing the session."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


END = "end of the run"
STALE = "stale observations"  # a frame of a period not after the last one run: dropped
IGNORED = "plans ignored"  # a frame's fault or liar plan, on a node not run by a simulated world
CLAIMS = ("signed", "unsigned")
"""The resilient consensus's variants (``--claims``): signed claims, or f + 1 agreeing reports."""


def resolve_claims(keys: str | None, f: int, claims: str | None, session: str = "") -> str | None:
    """The consensus options of a node → the variant it runs: ``signed`` (the default with a
    folder of ``keys``; it needs a ``session``, the run's name, since a claim signed in a run
    with the same session and keys verifies again), ``unsigned`` (no session: nothing carries
    it), or None (eq. 8, no liars tolerated); NodeError for a combination that cannot run."""
    if claims is not None and claims not in CLAIMS:
        raise NodeError(f"--claims is signed or unsigned, not {claims!r}")
    if not isinstance(f, int) or isinstance(f, bool) or f < 0:
        raise NodeError(f"--f is a number of liars >= 0, not {f!r}")
    mode = claims or ("signed" if keys is not None else None)
    if mode is None and f >= 1:
        raise NodeError(
            f"--f {f}: liars are tolerated with signed claims (--keys DIR) or with "
            "--claims unsigned"
        )
    if mode == "signed" and keys is None:
        raise NodeError("--claims signed needs --keys DIR: the roster and this robot's key")
    if mode == "unsigned" and keys is not None:
        raise NodeError("--claims unsigned uses no keys: leave out --keys, or sign the claims")
    if mode != "signed" and session:
        raise NodeError("--session goes with --keys: only signed claims carry it")
    if mode == "signed" and not session:
        raise NodeError(
            "--keys needs --session NAME: a name unique to the run, shared by the team "
            "(claims of another run with the same session and keys could be replayed)"
        )
    try:
        size = len(session.encode("utf-8"))
    except UnicodeEncodeError:
        size = -1
    if not 0 <= size <= 255:
        raise NodeError("--session: a run's name is UTF-8 text of at most 255 bytes")
    return mode


@dataclass(frozen=True)
class NodeOptions:
    """What ``rulec node`` is asked (docs/NETWORK.md)."""

    ruleset: str
    robot: str
    team: str = "rulec"
    endpoints: Endpoints = field(default_factory=Endpoints)
    tracks: tuple[str, ...] = ()  # replay these track files; none: observations over Zenoh
    types: Mapping[str, str] = field(default_factory=dict)
    default_type: str | None = None
    sigma: float = 0.0
    comm_range: float | None = None
    peers: tuple[str, ...] = ()  # with tracks: wait until these robots are heard
    start_timeout: float = 30.0
    data_timeout: float | None = None  # seconds without data before the node gives up
    round_timeout: float = DEFAULT_ROUND_TIMEOUT
    max_rounds: int | None = None
    log: str | None = None  # JSON lines; None: standard output
    keys: str | None = None  # a folder of keys (roster.toml, <id>.key): signed claims
    f: int = 0  # liars tolerated besides the target
    claims: str | None = None  # "signed", "unsigned", or None: the plain consensus
    session: str = ""  # the run's name, signed into every claim (required with keys)
    simulated: bool = False  # accept the fault and liar plans of the frames (a simulated world)


# --- the monitor of one robot ------------------------------------------------------------------


class RobotMonitor:
    """One robot's monitors: sense → consensus over a transport → candidates → judge.

    ``monitor``: a :class:`Monitor` whose registry holds the team (ids are added from a period's
    roster as they come); ``robot``: the robot's id; ``team``: the consensus team's name;
    ``resilient``: the resilient consensus, run every period in place of a fresh
    :class:`~rulec.runtime.protocol.Protocol` (None: the plain one).
    """

    def __init__(
        self,
        monitor: Monitor,
        robot: str,
        team: str,
        max_rounds: int | None = None,
        resilient: ResilientProtocol | None = None,
    ) -> None:
        self.monitor, self.robot, self.team, self.max_rounds = monitor, robot, team, max_rounds
        self.resilient = resilient  # kept for the run: whom it excludes lasts
        self.kappa = len(monitor.core.REGIONS)
        self.fates = np.zeros((0, 2), dtype=np.int64)  # the last period's sent copies
        self.exchanges = 0  # the last period's rounds

    def register(self, agents: Mapping[str, Agent]) -> None:
        """Add the agents of a roster not registered yet."""
        known = set(self.monitor.ids)
        for name, a in agents.items():
            if name not in known:
                self.monitor.add(name, a.type, a.params, a.mode)

    def period(
        self, obs: Observations, neighbours: Sequence[str], transport: Any
    ) -> tuple[PeriodVerdicts, dict[int, int], dict[str, int], Any]:
        """The robot's observations of a period and the robots it hears → (its verdicts, the
        consensus rounds per target, the protocol's counts (the resilient one's refusals by
        reason, and its alarms as ``alarm: KIND``), the round in which each verdict's row was
        decided)."""
        from rulec.runtime.links import pair_links

        mon = self.monitor
        p: Protocol | ResilientProtocol = self.resilient or Protocol(
            self.kappa, team=self.team, max_rounds=self.max_rounds
        )
        links = pair_links(obs.ids, [(self.robot, n) for n in neighbours if n != self.robot])
        agreed = mon.agree(
            mon.sense(obs), links, transport=transport, protocol=p, robots=[self.robot]
        )
        self.fates = np.array(getattr(transport, "sent_fates", []), dtype=np.int64).reshape(-1, 2)
        self.exchanges = int(p.round)
        if hasattr(transport, "end_period"):
            transport.end_period()
        v = mon.judge(mon.candidates(agreed))
        r_obs, r_tgt, _, _, r_decided = p.rows()  # sorted by observer, then target
        n = len(obs.ids)
        decided = np.full(v.observer.size, -1, dtype=np.int64)
        if r_obs.size:
            keys, want = r_obs * n + r_tgt, v.observer * n + v.target
            at = np.minimum(np.searchsorted(keys, want), keys.size - 1)
            hit = keys[at] == want
            decided[hit] = r_decided[at[hit]]
        counts = dict(p.counts)
        if isinstance(p, ResilientProtocol):
            for alarm in p.alarms:
                counts[f"alarm: {alarm.kind}"] = counts.get(f"alarm: {alarm.kind}", 0) + 1
        return v, p.rounds(), counts, decided


# --- sources -----------------------------------------------------------------------------------


class ZenohSource:
    """Observations frames put on ``rulec/<team>/observations/<id>``; the end-of-run message on
    ``rulec/<team>/control``."""

    def __init__(self, session: Any, team: str, robot: str) -> None:
        self.robot = robot
        self.frames = Inbox(session, key(team, "observations", robot))
        self.control = Inbox(session, key(team, "control"))
        self.bad = 0
        self.world = False  # heard the world's hello

    def poll(self, timeout: float) -> ObservationsFrame | str | None:
        """The next frame, :data:`END`, or None if nothing came within ``timeout``."""
        for _, payload in self.control.drain():
            message = _json(payload)
            if message.get("end"):
                return END
            if message.get("hello"):
                self.world = True
        item = self.frames.get(timeout)
        if item is None:
            return None
        try:
            frame = read_observations(item[1])
        except FrameError:
            self.bad += 1
            return None
        if frame.robot != self.robot:  # another robot's observations on this one's key
            self.bad += 1
            return None
        return frame

    def close(self) -> None:
        self.frames.close()
        self.control.close()


def _json(payload: bytes) -> dict[str, Any]:
    try:
        out = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return {}
    return out if isinstance(out, dict) else {}


def track_frames(options: NodeOptions, monitor: Monitor) -> Iterator[ObservationsFrame]:
    """A robot's periods from replayed track files: every period in which the robot is measured,
    its pairs (``Monitor.observe`` with ``observers=[id]``) and the vehicles within the
    communication range of its measured position (default: the largest sensor reach)."""
    from rulec.replay import _comm_range, _timing, _types
    from rulec.tracks import grid_for, load, resample
    from rulec.tracks.measure import measurements, state_map

    model = _model(options.ruleset)
    core = monitor.core
    loaded = load(options.tracks)
    names = loaded.tracks.names
    if options.robot not in names:
        raise NodeError(f"--id {options.robot}: no vehicle of that id in the tracks")
    types = _types(core, names, options.types, options.default_type)
    period, P = _timing(core, types)
    for v in names:
        if v not in monitor.ids:
            monitor.add(v, types[v])
    comm = _comm_range(core, P, options.comm_range)
    grid = grid_for(loaded.tracks, period, int(core.SUBSTEPS), None, None)
    smap = state_map(model)
    width = int(getattr(core, "POSE_COLUMNS", 3))
    for k0 in range(0, grid.count, 128):
        samples = resample(loaded.tracks, grid, k0, min(grid.count, k0 + 128))
        for meas in measurements(samples, names, smap, grid, options.sigma, width)[0]:
            if options.robot not in meas.ids:
                continue
            obs = monitor.observe(meas, observers=[options.robot])
            xy = np.asarray(meas.path)[:, 0]
            me = meas.ids.index(options.robot)
            near = np.hypot(*(xy - xy[me]).T) < comm
            heard = tuple(
                i for i, n in zip(meas.ids, near, strict=True) if n and i != options.robot
            )
            yield ObservationsFrame(options.robot, obs, heard)


def _model(ruleset: str) -> Any:
    from rulec.api import load

    return load(ruleset)


# --- the process -------------------------------------------------------------------------------


def _handlers() -> dict[int, Any]:
    def stop(signum: int, frame: FrameType | None) -> None:
        raise Stopped(signum)

    old: dict[int, Any] = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        old[int(s)] = signal.signal(s, stop)
    return old


def _record(
    v: PeriodVerdicts, robot: str, rounds: Mapping[int, int], counts: Mapping[str, int], s: float
) -> dict[str, Any]:
    ids = v.ids
    return {
        "k": int(v.k),
        "robot": robot,
        "verdicts": [
            {
                "target": ids[int(t)],
                "verdict": VERDICTS[int(c)],
                "alone": VERDICTS[int(a)],
            }
            for t, c, a in zip(v.target.tolist(), v.verdict.tolist(), v.alone.tolist(), strict=True)
        ],
        "rounds": {ids[t]: r for t, r in sorted(rounds.items())},
        "counts": dict(sorted(counts.items())),
        "seconds": round(s, 6),
    }


def run_node(options: NodeOptions, out: TextIO | None = None) -> str:
    """Run a robot's monitor until its source ends, the end-of-run message, or a signal
    (:class:`Stopped` is raised after the session is closed). Returns why it stopped."""
    from rulec.api import load_monitor
    from rulec.monitoring import monitor_options

    check_chunk(options.robot, "--id")
    check_chunk(options.team, "--team")
    claims = resolve_claims(options.keys, options.f, options.claims, options.session)
    keyring, roster = load_keys(options)
    model = _model(options.ruleset)
    monitor = Monitor(load_monitor(options.ruleset), None, **monitor_options(model))
    resilient = None
    if claims is not None:
        resilient = ResilientProtocol(
            len(monitor.core.REGIONS),
            options.f,
            signed=claims == "signed",
            keys=keyring,
            roster=roster,
            team=options.team,
            session=options.session,
            max_rounds=options.max_rounds,
        )
    robot = RobotMonitor(monitor, options.robot, options.team, options.max_rounds, resilient)
    old = _handlers()
    try:
        with (
            contextlib.ExitStack() as files,
            open_session(options.endpoints) as session,
            ZenohTransport(
                session, options.team, [options.robot], round_timeout=options.round_timeout
            ) as transport,
        ):
            log = out or sys.stdout
            if options.log is not None:
                log = files.enter_context(Path(options.log).open("a", encoding="utf-8"))
            return _loop(options, session, robot, transport, log)
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def load_keys(options: NodeOptions) -> tuple[Keyring | None, Roster | None]:
    """``--keys DIR`` → (this robot's keyring, the team's roster), both checked (the roster is
    of the node's team, the robot is in it, its key matches): KeyFileError (a RulecError, with
    the file, line and column of every problem) or NodeError; (None, None) without keys."""
    from rulec.keyfiles import ROSTER, load_keyring, load_roster

    if options.keys is None:
        return None, None
    folder = Path(options.keys)
    if not folder.is_dir():
        raise NodeError(f"--keys {folder}: no such folder")
    roster = load_roster(folder / ROSTER, team=options.team)
    return load_keyring(folder, [options.robot], roster), roster


def _loop(
    options: NodeOptions, session: Any, robot: RobotMonitor, transport: ZenohTransport, log: TextIO
) -> str:
    team, me = options.team, options.robot
    hello = Hello(session, team, me)
    verdict_key = key(team, "verdicts", me)
    source = None if options.tracks else ZenohSource(session, team, me)
    try:
        if source is None:
            hello.wait(options.peers, options.start_timeout)
            frames: Iterator[ObservationsFrame] = track_frames(options, robot.monitor)
        else:
            frames = _zenoh_frames(source, hello, options)
        reason = "source ended"
        last: int | None = None  # the last period run
        dropped: dict[str, int] = {}  # frames dropped and plans ignored over the run
        for frame in frames:
            if isinstance(frame, str):
                reason = frame
                break
            k = int(frame.observations.k)
            if last is not None and k <= last:  # run again, it would sign a second claim of k
                dropped[STALE] = dropped.get(STALE, 0) + 1
                log.write(json.dumps({"robot": me, "k": k, "dropped": STALE, "last": last}))
                log.write("\n")
                log.flush()
                continue
            last = k
            t0 = time.perf_counter()
            before = transport.counts
            robot.register(frame.agents)
            plans = frame.faults is not None or frame.liars is not None
            ignored = plans and not options.simulated
            if ignored:
                dropped[IGNORED] = dropped.get(IGNORED, 0) + 1
            else:
                transport.plan = frame.faults
                if frame.liars is not None and transport.rewrite is None:
                    transport.rewrite = _lies(frame.liars, robot)
            v, rounds, counts, decided = robot.period(
                frame.observations, frame.neighbours, transport
            )
            after = transport.counts  # this period's, by reason
            counts = {
                **counts,
                **({IGNORED: 1} if ignored else {}),
                **{
                    f"transport: {c}": n - before.get(c, 0)
                    for c, n in after.items()
                    if n != before.get(c, 0)
                },
            }
            seconds = time.perf_counter() - t0
            session.put(
                verdict_key,
                verdicts_frame(
                    me, v, rounds, counts, seconds, decided, robot.fates, robot.exchanges
                ),
            )
            log.write(json.dumps(_record(v, me, rounds, counts, seconds)) + "\n")
            log.flush()
        end: dict[str, Any] = {"robot": me, "stopped": reason}
        if dropped:
            end["counts"] = dict(sorted(dropped.items()))
        log.write(json.dumps(end) + "\n")
        log.flush()
        return reason
    finally:
        hello.close()
        if source is not None:
            source.close()


def _lies(plan: Mapping[str, Any], robot: RobotMonitor) -> Any:
    """A simulator's liar plan (``rulec.sim.liars.plan_json``) → the robot's lies, as its
    transport's ``rewrite`` hook (None: it does not lie)."""
    from rulec.sim.liars import node_liar

    try:
        state = node_liar(plan, robot.robot, robot.kappa, robot.resilient)
    except ValueError as e:
        raise NodeError(f"the world's liar plan: {e}") from None
    return None if state is None else state.rewrite


def _zenoh_frames(source: ZenohSource, hello: Hello, options: NodeOptions) -> Iterator[Any]:
    """Frames from the world (or a bridge), saying hello until the first; :data:`END` at the
    end-of-run message; NodeError after ``data_timeout`` seconds without a frame."""
    started = False
    quiet_since = time.monotonic()
    next_hello = 0.0
    while True:
        now = time.monotonic()
        if not started and now >= next_hello:
            hello.say(source.world)
            next_hello = now + HELLO_EVERY
        got = source.poll(HELLO_EVERY if not started else POLL)
        if got == END:
            yield END
            return
        if isinstance(got, ObservationsFrame):
            started = True
            quiet_since = time.monotonic()
            yield got
            continue
        limit = options.data_timeout
        if limit is not None and time.monotonic() - quiet_since > limit:
            where = key(options.team, "observations", options.robot)
            raise NodeError(f"no observations for {limit:g} s on {where}")


class Hello:
    """Readiness: a node puts ``{"id", "heard", "world"}`` on ``rulec/<team>/hello/<id>`` and
    records the hellos of the others. It says hello again when what it has heard changes (at
    most every :data:`HELLO_CHANGED` seconds) and otherwise every :data:`HELLO_REPEAT` seconds,
    so that a team of n robots forms in O(n²) messages, not O(n²) every tenth of a second."""

    def __init__(self, session: Any, team: str, robot: str) -> None:
        self.session, self.team, self.robot = session, team, robot
        self.heard: dict[str, set[str]] = {}  # id → the ids it has heard
        self.inbox = Inbox(session, key(team, "hello", "*"), lambda k: k.endswith("/" + robot))
        self._said: tuple[tuple[str, ...], bool] | None = None
        self._when = -math.inf

    def say(self, world: bool = False, force: bool = False) -> None:
        for _, payload in self.inbox.drain():
            message = _json(payload)
            who, heard = message.get("id"), message.get("heard", [])
            if isinstance(who, str) and isinstance(heard, list):
                self.heard[who] = {str(h) for h in heard}
        state = (tuple(sorted(self.heard)), world)
        since = time.monotonic() - self._when
        if not (force or since >= HELLO_REPEAT or (state != self._said and since >= HELLO_CHANGED)):
            return
        message = {"id": self.robot, "heard": list(state[0]), "world": world}
        self.session.put(key(self.team, "hello", self.robot), json.dumps(message))
        self._said, self._when = state, time.monotonic()

    def wait(self, peers: Sequence[str], timeout: float) -> None:
        """Say hello until every peer has been heard and has heard this robot; NodeError after
        ``timeout`` seconds."""
        end = time.monotonic() + timeout
        while True:
            self.say()
            if all(self.robot in self.heard.get(p, set()) for p in peers):
                self.say(force=True)  # once more: the last peer hears that it was heard
                return
            if time.monotonic() > end:
                missing = [p for p in peers if self.robot not in self.heard.get(p, set())]
                raise NodeError(f"after {timeout:g} s, not heard from: {', '.join(missing)}")
            time.sleep(HELLO_EVERY)

    def close(self) -> None:
        self.inbox.close()
