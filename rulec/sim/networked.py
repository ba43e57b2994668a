"""``rulec simulate --transport zenoh``: the world in this process, every robot a ``rulec node``
process, the consensus between them over Zenoh on this machine (docs/NETWORK.md).

Per period, in lock step: the world moves and senses exactly as in :func:`rulec.sim.run.simulate`
(the same random draws, :meth:`rulec.sim.monitors.Monitors.observe`), puts each robot's
observations rows, its neighbours in the communication graph and the roster on
``rulec/<team>/observations/<id>`` (:func:`rulec.runtime.frames.observations_frame`), and waits
for every robot's verdicts on ``rulec/<team>/verdicts/<id>``; they are assembled into the team's
:class:`~rulec.runtime.monitor.PeriodVerdicts`, with the consensus's diameter and optimal rounds
computed here from the links and the robots' visibility, and the run into the same
:class:`~rulec.sim.result.RunResult` as in process. A node that exits or stays silent past the
period's time limit stops the run with a :class:`NetworkRunError` that names it and shows the
end of its error output. A scenario's fault plan goes to the nodes with their observations; each
node's transport applies it to the copies it receives (:class:`ZenohTransport`), and the fault
records are assembled from the fates of the copies the nodes sent.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.model import Model
from rulec.runtime import consensus as cons
from rulec.runtime.faults import FaultPlan
from rulec.runtime.frames import (
    FrameError,
    VerdictsFrame,
    observations_frame,
    read_verdicts,
)
from rulec.runtime.monitor import Agent, PeriodVerdicts
from rulec.runtime.zenoh_transport import (
    DEFAULT_ROUND_TIMEOUT,
    Endpoints,
    Inbox,
    check_chunk,
    key,
    open_session,
)
from rulec.sim.comm import adjacency, comm_graph
from rulec.sim.liars import plan_json
from rulec.sim.monitors import KEPT, monitors_for
from rulec.sim.result import FaultRecord, ResilienceRecord, RunResult
from rulec.sim.run import Options, _result, check_bounded
from rulec.sim.scenario import Scenario
from rulec.sim.world import Snapshot, World

__all__ = ["NetworkOptions", "NetworkRunError", "free_ports", "simulate_networked"]

Bool = NDArray[np.bool_]
TEAM = "sim"
TAIL = 2000  # characters of a failed node's error output shown
WORLD_HELLO = 0.25  # seconds between the world's hellos while the nodes gather


class NetworkRunError(Exception):
    """A networked run that could not finish (a node that failed or stayed silent); the message
    says which node, in which period, and why."""


@dataclass(frozen=True)
class NetworkOptions:
    """Time limits of a networked run, in seconds: ``start`` for every node to hear every
    other, ``round`` for a consensus round to wait for a neighbour, ``period`` for every node's
    verdicts of a period (beyond the rounds' own limits); ``logs``: the folder of the nodes' JSON
    lines logs (None: a temporary one)."""

    start: float = 120.0
    round: float = DEFAULT_ROUND_TIMEOUT
    period: float = 60.0
    logs: Path | None = None
    team: str = TEAM


def free_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    """n TCP ports free on ``host`` now (held open together, so that they differ)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind((host, 0))
            socks.append(s)
        return [int(s.getsockname()[1]) for s in socks]
    finally:
        for s in socks:
            s.close()


def roster(scenario: Scenario, core: Any) -> dict[str, Agent]:
    """Each agent's type, parameters and the mode known before the first period, as the
    in-process monitors register them (:func:`rulec.sim.monitors.monitors_for`)."""
    initial = str(core.MODES[core.INITIAL_MODE])
    return {
        a.name: Agent(a.type, dict(a.params), initial if a.mode is None else None)
        for a in scenario.agents
    }


class Nodes:
    """The node processes of a team, one per robot; on exit every one still running is stopped
    (SIGTERM, then SIGKILL after a grace period)."""

    def __init__(self, commands: Mapping[str, list[str]], logs: Path) -> None:
        self.logs = logs
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._err: dict[str, Any] = {}
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [root, env.get("PYTHONPATH")]))
        for name, cmd in commands.items():
            err = (logs / f"{name}.stderr").open("wb")
            self._err[name] = err
            self.procs[name] = subprocess.Popen(
                cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err, env=env
            )

    def __enter__(self) -> Nodes:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop(grace=0.0 if kind is not None else 10.0)

    def failed(self) -> tuple[str, int] | None:
        """A node that has exited (its name and status), if any."""
        for name, p in self.procs.items():
            code = p.poll()
            if code is not None:
                return name, code
        return None

    def stderr(self, name: str) -> str:
        path = self.logs / f"{name}.stderr"
        try:
            text = path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        return text[-TAIL:]

    def stop(self, grace: float) -> dict[str, int]:
        """Wait up to ``grace`` seconds for the nodes to exit, then terminate and kill the
        others; their exit statuses."""
        end = time.monotonic() + grace
        for p in self.procs.values():
            left = end - time.monotonic()
            if left > 0:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(left)
        for p in self.procs.values():
            if p.poll() is None:
                p.terminate()
        for p in self.procs.values():
            try:
                p.wait(5.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for err in self._err.values():
            err.close()
        return {n: int(p.returncode) for n, p in self.procs.items()}


def node_command(
    ruleset: Path,
    robot: str,
    team: str,
    listen: str,
    world: str,
    opts: NetworkOptions,
    log: Path,
    consensus: Sequence[str] = (),
) -> list[str]:
    """The command line of one robot's node, which follows the fault and liar plans the world
    sends (``--simulated``); ``consensus``: its options of the resilient consensus, ``--f``,
    ``--claims``, ``--keys``, ``--session``."""
    return [
        sys.executable, "-m", "rulec", "node", str(ruleset), "--id", robot, "--team", team,
        "--listen", listen, "--connect", world, "--round-timeout", f"{opts.round}",
        "--log", str(log), "--simulated", *consensus,
    ]  # fmt: skip


def consensus_options(
    scenario: Scenario, team: str, folder: Path, session: str | None = None
) -> list[str]:
    """A scenario's `[resilience]` → the nodes' options: none for plain eq. (8); ``--f`` and
    ``--claims``, and with signed claims ``--keys`` (the scenario's folder of keys, or a team's
    keys written into ``folder``: fresh ones, whose signatures differ from the in-process run's,
    what is accepted does not) and ``--session``: ``session``, or a fresh name for the run (so
    that no claim of an earlier run with the same keys verifies in this one)."""
    r = scenario.resilience
    if r is None or r.claims == "off":
        return []
    out = ["--f", str(r.f), "--claims", r.claims]
    if r.claims == "signed":
        keys = r.keys
        if keys is None:
            from rulec.keyfiles import write_team

            keys = folder
            write_team(keys, team, scenario.names)
        out += ["--keys", str(keys), "--session", session or uuid.uuid4().hex]
    return out


def network_team(scenario: Scenario, team: str) -> str:
    """The team a networked run of ``scenario`` runs as: with signed claims and a folder of
    keys, the team of its roster (as in process, where the claims are that team's); ``team``
    otherwise. NetworkRunError for a roster whose team cannot name a Zenoh key."""
    r = scenario.resilience
    if r is None or r.claims != "signed" or r.keys is None:
        return team
    from rulec.keyfiles import ROSTER, load_roster

    name = load_roster(r.keys / ROSTER).team
    try:
        check_chunk(name, "the roster's team")
    except ValueError as e:
        raise NetworkRunError(f"{scenario.file}: {r.keys / ROSTER}: {e}") from None
    return name


def simulate_networked(
    scenario: Scenario,
    model: Model,
    options: Options | None = None,
    net: NetworkOptions | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RunResult:
    """A loaded scenario and its Model → the RunResult of its run with one node process per
    robot over Zenoh on 127.0.0.1; NetworkRunError if a node fails."""
    from rulec.api import load_monitor

    opts, net = options or Options(), net or NetworkOptions()
    net = replace(net, team=network_team(scenario, net.team))
    names = scenario.names
    plan = scenario.faults  # applied by each node's transport to the copies it receives
    lies = None if scenario.liars is None else plan_json(scenario.liars)  # each liar's node lies
    lying = scenario.resilience is not None or scenario.liars is not None
    resilience: list[ResilienceRecord] = []
    for n in names:
        try:
            check_chunk(n, "agent name")
        except ValueError as e:
            raise NetworkRunError(f"{scenario.file}: {e}") from None
    monitor = load_monitor(scenario.ruleset)
    world = World(scenario, model, monitor)
    monitors = monitors_for(world, monitor, opts.keep_predictions, opts.record_bounds)
    agents = roster(scenario, monitor.core)
    rng = np.random.default_rng(scenario.seed)
    periods = max(1, math.floor(scenario.duration / world.period + 1e-9))
    start = monitor.core.pose_in_mode(world.mode, world.state, world.P)[:, None, :2]
    check_bounded(scenario, start, -1)
    ports = free_ports(len(names) + 1)
    world_ep = f"tcp/127.0.0.1:{ports[0]}"
    snaps: list[Snapshot] = []
    steps: list[PeriodVerdicts] = []
    records: list[FaultRecord] = []
    with tempfile.TemporaryDirectory(prefix="rulec-nodes-") as tmp:
        logs = net.logs or Path(tmp)
        logs.mkdir(parents=True, exist_ok=True)
        with open_session(Endpoints(listen=(world_ep,))) as session:
            verdicts = Inbox(session, key(net.team, "verdicts", "*"))
            hellos = Inbox(session, key(net.team, "hello", "*"))
            consensus = consensus_options(scenario, net.team, Path(tmp) / "keys")
            commands = {
                n: node_command(
                    scenario.ruleset, n, net.team, f"tcp/127.0.0.1:{p}", world_ep, net,
                    logs / f"{n}.jsonl", consensus,
                )
                for n, p in zip(names, ports[1:], strict=True)
            }  # fmt: skip
            try:
                with Nodes(commands, logs) as nodes:
                    _wait_ready(session, hellos, nodes, names, net)
                    hellos.close()
                    for k in range(periods):
                        snap = world.step(k)
                        check_bounded(scenario, snap.positions, k)
                        g = comm_graph(names, snap.pose[:, :2], scenario.comm_range, scenario.links)
                        A = adjacency(g, names)
                        obs, noise = monitors.observe(
                            snap, snap.positions[:, 0], rng, scenario.substeps
                        )
                        measured = snap.positions[np.asarray(obs.target)] + noise
                        obs = replace(obs, path=measured)
                        for i, n in enumerate(names):
                            heard = [names[j] for j in np.flatnonzero(A[i])]
                            frame = observations_frame(n, obs, heard, agents, plan, lies)
                            session.put(key(net.team, "observations", n), frame)
                        got = _collect(verdicts, nodes, names, k, net)
                        steps.append(assemble(got, names, A, opts.record_bounds))
                        if plan is not None:
                            records.append(fault_record(got, names, steps[-1], plan, k))
                        if lying:
                            resilience.append(resilience_record(got, scenario, k))
                        snaps.append(snap)
                        if progress is not None:
                            progress(k + 1, periods)
                    session.put(key(net.team, "control"), json.dumps({"end": True}))
                    codes = nodes.stop(grace=30.0)
                    bad = {n: c for n, c in codes.items() if c != 0}
                    if bad:
                        n, c = next(iter(bad.items()))
                        raise NetworkRunError(
                            f"node {n} exited with status {c} after the run\n{nodes.stderr(n)}"
                        )
            finally:
                verdicts.close()
    faults = tuple(records) if plan is not None else None
    kept = tuple(resilience) if lying else None
    return _result(scenario, model, monitor, world, snaps, steps, opts, faults, kept)


def run_scenario_networked(
    path: str | Path,
    out: Path,
    warn: Callable[[Any, dict[str, str]], None] | None = None,
    claims: str | None = None,
) -> tuple[str, list[str]]:
    """A scenario file → its report in ``out``, run over Zenoh (the nodes' logs in
    ``out/nodes``); (a text summary, the unmet expectations), as
    :func:`rulec.sim.run.run_scenario`."""
    from rulec.report import write_report
    from rulec.report.folders import claim
    from rulec.sim.expect import check_expectations
    from rulec.sim.liar_table import with_claims
    from rulec.sim.run import _accuracy, summarise
    from rulec.sim.scenario import load_scenario

    scenario, model = load_scenario(path)
    if claims is not None:
        scenario = replace(scenario, resilience=with_claims(scenario.resilience, claims))
    if warn is not None and scenario.warnings:
        warn(scenario.warnings, {scenario.file: Path(scenario.file).read_text(encoding="utf-8")})
    claim(out, "simulate")
    result = simulate_networked(scenario, model, net=NetworkOptions(logs=out / "nodes"))
    write_report(result, out, _accuracy(model))
    problems = check_expectations(scenario.expect, result)
    return summarise(result, problems, out, bool(scenario.expect)), problems


def _wait_ready(
    session: Any, hellos: Inbox, nodes: Nodes, names: Sequence[str], net: NetworkOptions
) -> None:
    """Until every node has heard the world and every other node (their hellos say so)."""
    heard: dict[str, tuple[set[str], bool]] = {}
    want = set(names)
    end = time.monotonic() + net.start
    control = key(net.team, "control")
    said = -math.inf
    while True:
        if time.monotonic() - said >= WORLD_HELLO:
            session.put(control, json.dumps({"hello": True}))
            said = time.monotonic()
        for _, payload in hellos.drain():
            try:
                m = json.loads(payload.decode("utf-8"))
                heard[str(m["id"])] = ({str(h) for h in m["heard"]}, bool(m["world"]))
            except (UnicodeDecodeError, ValueError, KeyError, TypeError):
                continue
        ready = [n for n in names if n in heard and heard[n][1] and heard[n][0] >= want - {n}]
        if len(ready) == len(names):
            return
        dead = nodes.failed()
        if dead is not None:
            n, code = dead
            raise NetworkRunError(
                f"node {n} exited with status {code} before the run began\n{nodes.stderr(n)}"
            )
        if time.monotonic() > end:
            late = [n for n in names if n not in ready]
            raise NetworkRunError(
                f"after {net.start:g} s, {len(late)} of {len(names)} nodes do not hear the "
                f"whole team yet: {', '.join(late[:10])}"
            )
        time.sleep(0.05)


def _collect(
    inbox: Inbox, nodes: Nodes, names: Sequence[str], k: int, net: NetworkOptions
) -> dict[str, VerdictsFrame]:
    """Every node's verdicts of period k."""
    got: dict[str, VerdictsFrame] = {}
    end = time.monotonic() + net.period + len(names) * net.round
    while len(got) < len(names):
        item = inbox.get(0.1)
        if item is not None:
            try:
                f = read_verdicts(item[1])
            except FrameError as e:
                raise NetworkRunError(f"period {k}: {item[0]}: {e}") from None
            if f.verdicts.k == k and f.robot in names:
                got[f.robot] = f
            continue
        dead = nodes.failed()
        if dead is not None:
            n, code = dead
            raise NetworkRunError(
                f"node {n} exited with status {code} in period {k}\n{nodes.stderr(n)}"
            )
        if time.monotonic() > end:
            late = [n for n in names if n not in got]
            raise NetworkRunError(
                f"period {k}: no verdicts from {', '.join(late[:10])} within "
                f"{end - time.monotonic() + net.period:g} s"
            )
    return got


def fault_record(
    frames: Mapping[str, VerdictsFrame],
    names: Sequence[str],
    team: PeriodVerdicts,
    plan: FaultPlan,
    k: int,
) -> FaultRecord:
    """What the fault plan did in period k, as the in-process record says it: the fate of every
    copy the nodes sent (lost; delivered, late or not, if due by the team's last round; held
    past the period otherwise), the protocol's drops, and the rounds in which the rows were
    decided, in the order of the team's verdicts."""
    fates = [f.fates for f in frames.values() if f.fates is not None]
    both = np.concatenate(fates) if fates else np.zeros((0, 2), dtype=np.int64)
    due, delay = both[:, 0], both[:, 1]
    last = max((f.exchanges for f in frames.values()), default=0) - 1  # the team's last round
    arrived = (due >= 0) & (due <= last)
    counts = {
        "sent": int(due.size),
        "lost": int(np.count_nonzero(due < 0)),
        "delivered": int(np.count_nonzero(arrived)),
        "delayed": int(np.count_nonzero(arrived & (delay > 0))),
        "late": int(np.count_nonzero(due > last)),
    }
    dropped: dict[str, int] = {}
    for f in frames.values():
        for c, n in f.counts.items():
            if not c.startswith("transport: ") and c not in KEPT:
                dropped[c] = dropped.get(c, 0) + n
    where = {
        (int(o), int(t)): int(d)
        for f in frames.values()
        if f.decided is not None
        for o, t, d in zip(f.verdicts.observer, f.verdicts.target, f.decided, strict=True)
    }
    decided = np.array(
        [where.get((int(o), int(t)), -1) for o, t in zip(team.observer, team.target, strict=True)],
        dtype=np.int64,
    )
    down = plan.down_mask(tuple(names), k)
    return FaultRecord(
        k,
        tuple(n for n, d in zip(names, down, strict=True) if d),
        counts,
        dict(sorted(dropped.items())),
        np.asarray(team.observer, dtype=np.int64),
        np.asarray(team.target, dtype=np.int64),
        decided,
    )


def resilience_record(
    frames: Mapping[str, VerdictsFrame], scenario: Scenario, k: int
) -> ResilienceRecord:
    """What the consensus did with liars in period k, from the nodes' counts: the liars lying,
    the copies their nodes rewrote and withheld, the refusals by reason and the alarms of the
    nodes that are not lying (as in process). A node
    reports its alarms by kind only, so an alarm's target is left empty, its sub-event -1, and
    nobody's exclusions are known here."""
    r = scenario.resilience
    liars = () if scenario.liars is None else tuple(x.robot for x in scenario.liars.active(k))
    refused: dict[str, int] = {}
    alarms: list[tuple[str, str, str, int, tuple[str, ...]]] = []
    sent = {"lies": 0, "withheld": 0}
    for robot, f in sorted(frames.items()):
        for c, n in f.counts.items():
            if c == "transport: rewritten":
                sent["lies"] += n
            elif c == "transport: withheld by the rewrite":
                sent["withheld"] += n
            elif c.startswith("alarm: "):
                if robot not in liars:  # a liar's node sees its own lies come back
                    alarms += [(c[len("alarm: ") :], robot, "", -1, ())] * n
            elif not c.startswith("transport: ") and c not in KEPT:
                refused[c] = refused.get(c, 0) + n
    return ResilienceRecord(
        k,
        "off" if r is None else r.claims,
        0 if r is None else r.f,
        liars,
        sent,
        dict(sorted(refused.items())),
        tuple(alarms),
        {},
    )


def assemble(
    frames: Mapping[str, VerdictsFrame], names: Sequence[str], A: Bool, bounds: bool = True
) -> PeriodVerdicts:
    """The robots' verdicts of a period → the team's, rows sorted by target then observer;
    ``rounds`` per target: the most rounds a robot's rows of it changed in, and (if ``bounds``)
    the diameter and optimal rounds of its observers' links (-1 otherwise)."""
    parts = [frames[n].verdicts for n in names if n in frames]
    first = parts[0]

    def cat(name: str) -> Any:
        values = [getattr(p, name) for p in parts]
        if any(v is None for v in values):
            return None
        return np.concatenate(values)

    order = np.lexsort((cat("observer"), cat("target")))
    fields: dict[str, Any] = {
        f: (None if (v := cat(f)) is None else v[order])
        for f in (
            "observer", "target", "verdict", "alone", "candidates", "distances", "agreed",
            "known", "predicted", "measured", "resolved", "own", "own_exact", "forced",
        )
    }  # fmt: skip
    rounds: dict[int, int] = {}
    for f in frames.values():
        for t, r in f.rounds.items():
            rounds[t] = max(rounds.get(t, 0), r)
    tgt, obs, exact = fields["target"], fields["observer"], fields["own_exact"]
    records: dict[int, tuple[int, int, int]] = {}
    for t, r in sorted(rounds.items()):
        if not bounds or exact is None:
            records[t] = (r, -1, -1)
            continue
        rows = np.flatnonzero(tgt == t)
        members = obs[rows]
        a = A[np.ix_(members, members)]
        records[t] = (r, cons.diameter(a), cons.optimal_rounds(exact[rows], a)[0])
    return PeriodVerdicts(rounds=records, ids=tuple(first.ids), k=int(first.k), **fields)
