"""The consensus over Zenoh on this machine: the network's round trip, a round among node
processes, and a simulated period end to end.

    python bench/bench_zenoh.py [TEAMS] [PERIODS]

1. the round trip of a 64-byte put between two processes on loopback (a put, an echo, a put
   back), median over 1,000;
2. one consensus round among TEAMS node processes (default 4,16,64), each a robot running the
   protocol (`rulec.runtime.protocol`) over `ZenohTransport` on tcp/127.0.0.1, κ = 8, a random
   geometric graph of mean degree about 5, each robot observing its neighbours: the median time
   of a round (an exchange: put a bundle, wait for the neighbours') and its ratio to the round
   trip, over PERIODS periods (default 10) started together by a coordinator, and the CPU time
   a node spends per round (protocol and transport: what bounds a round when the processes
   outnumber the cores);
3. a period of `rulec simulate --transport zenoh scenarios/example1_relay.toml` end to end (the
   world moves and senses, puts the observations, every node senses, agrees, judges and puts its
   verdicts back), median, against the same period in process.

Every process is started and stopped here; sessions listen on 127.0.0.1 only.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rulec.runtime.links import MatrixLinks  # noqa: E402
from rulec.runtime.protocol import Protocol, run_period  # noqa: E402
from rulec.runtime.zenoh_transport import (  # noqa: E402
    Endpoints,
    Inbox,
    ZenohTransport,
    key,
    open_session,
)

TEAM = "bench"
KAPPA = 8


# --- 1. the round trip -------------------------------------------------------------------------


def echo(listen: str) -> None:
    """A process that puts back every ``bench/ping`` as ``bench/pong`` until ``bench/stop``."""
    stop = threading.Event()
    with open_session(Endpoints((listen,))) as s:
        back = s.declare_publisher("bench/pong")
        ping = s.declare_subscriber("bench/ping", lambda x: back.put(x.payload.to_bytes()))
        done = s.declare_subscriber("bench/stop", lambda x: stop.set())
        stop.wait(120)
        ping.undeclare()
        done.undeclare()
        back.undeclare()


def round_trip(trips: int = 1000) -> float:
    """Median seconds of a 64-byte put and its echo from another process."""
    from rulec.sim.networked import Nodes, free_ports

    mine, theirs = free_ports(2)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, __file__, "echo", f"tcp/127.0.0.1:{theirs}"]
        with (
            Nodes({"echo": cmd}, Path(tmp)) as nodes,
            open_session(Endpoints((f"tcp/127.0.0.1:{mine}",), (f"tcp/127.0.0.1:{theirs}",))) as s,
        ):
            got = threading.Semaphore(0)
            sub = s.declare_subscriber("bench/pong", lambda x: got.release())
            pub = s.declare_publisher("bench/ping")
            payload = bytes(64)
            end = time.monotonic() + 60
            while not got.acquire(timeout=0.05):  # until the echo is up and subscribed
                pub.put(payload)
                assert time.monotonic() < end, "the echo process does not answer"
            while got.acquire(timeout=0.2):
                pass
            times = []
            for _ in range(trips + 100):
                t0 = time.perf_counter()
                pub.put(payload)
                if not got.acquire(timeout=5):
                    raise RuntimeError("a ping was lost")
                times.append(time.perf_counter() - t0)
            s.put("bench/stop", b"")
            sub.undeclare()
            pub.undeclare()
            nodes.stop(10)
    return statistics.median(times[100:])


# --- 2. a consensus round among processes ------------------------------------------------------


def case(n: int, k: int) -> tuple[tuple[str, ...], Any, Any, Any, Any, Any]:
    """The same knowledge in every process: ids, rows (observer, target), x, V, adjacency."""
    rng = np.random.default_rng(1000 * n + k)
    ids = tuple(f"r{i}" for i in range(n))
    p = rng.random((n, 2)) * np.sqrt(n)
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    A = (d < 1.3) & ~np.eye(n, dtype=bool)
    obs, tgt = np.nonzero(A)  # each robot observes its neighbours
    truth = rng.random((n, KAPPA)) < 0.5
    V = rng.random((obs.size, KAPPA)) < 0.3
    x = truth[tgt] & (V | (rng.random((obs.size, KAPPA)) < 0.2))
    return ids, obs.astype(np.int64), tgt.astype(np.int64), x, V, A


class Timed:
    """A transport that records the seconds of each exchange."""

    def __init__(self, inner: ZenohTransport) -> None:
        self.inner, self.reliable, self.times = inner, inner.reliable, []

    def exchange(self, round: int, outgoing: Any, protocol: Any) -> Any:
        t0 = time.perf_counter()
        out = self.inner.exchange(round, outgoing, protocol)
        self.times.append(time.perf_counter() - t0)
        return out


def node(robot: str, n: int, listen: str, coordinator: str) -> None:
    """A robot: hello until the first period; per period the protocol over Zenoh, then its
    timings on ``rulec/bench/verdicts/<id>``; stop at the end message."""
    from rulec.node import Hello

    with (
        open_session(Endpoints((listen,), (coordinator,))) as s,
        ZenohTransport(s, TEAM, [robot], round_timeout=10) as tr,
    ):
        control = Inbox(s, key(TEAM, "control"))
        hello = Hello(s, TEAM, robot)
        world, started = False, False
        while True:
            if not started:
                hello.say(world)
            item = control.get(0.1)
            if item is None:
                continue
            m = json.loads(item[1])
            if m.get("hello"):
                world = True
            if m.get("end"):
                break
            if "period" not in m:
                continue
            started = True
            k = int(m["period"])
            ids, obs, tgt, x, V, A = case(n, k)
            p = Protocol(KAPPA, team=TEAM)
            p.start(k, ids, obs, tgt, x, V, [robot], MatrixLinks(A), n)
            timed = Timed(tr)
            t0, c0 = time.perf_counter(), time.process_time()
            run_period(p, timed)  # type: ignore[arg-type]
            took, cpu = time.perf_counter() - t0, time.process_time() - c0
            result = {"id": robot, "k": k, "rounds": timed.times, "seconds": took, "cpu": cpu}
            s.put(key(TEAM, "verdicts", robot), json.dumps(result))
        hello.close()
        control.close()


def team_rounds(n: int, periods: int) -> dict[str, float]:
    """Median seconds of a round (all rounds; after the first of each period) and of a period,
    among n node processes."""
    from rulec.sim.networked import NetworkOptions, Nodes, _wait_ready, free_ports

    ports = free_ports(n + 1)
    here = f"tcp/127.0.0.1:{ports[0]}"
    names = [f"r{i}" for i in range(n)]
    rounds: list[float] = []
    later: list[float] = []
    whole: list[float] = []
    counts: list[int] = []
    cpu: list[float] = []
    with tempfile.TemporaryDirectory() as tmp, open_session(Endpoints((here,))) as s:
        hellos = Inbox(s, key(TEAM, "hello", "*"))
        results = Inbox(s, key(TEAM, "verdicts", "*"))
        commands = {
            r: [sys.executable, __file__, "node", r, str(n), f"tcp/127.0.0.1:{p}", here]
            for r, p in zip(names, ports[1:], strict=True)
        }
        t0 = time.monotonic()
        with Nodes(commands, Path(tmp)) as nodes:
            _wait_ready(s, hellos, nodes, names, NetworkOptions(start=300.0, team=TEAM))
            started = time.monotonic() - t0
            for k in range(periods):
                s.put(key(TEAM, "control"), json.dumps({"period": k}))
                got: dict[str, Any] = {}
                end = time.monotonic() + 120
                while len(got) < n:
                    item = results.get(0.5)
                    if item is not None:
                        m = json.loads(item[1])
                        if m["k"] == k:
                            got[m["id"]] = m
                    if time.monotonic() > end:
                        raise RuntimeError(f"period {k}: {n - len(got)} nodes did not answer")
                for m in got.values():
                    cpu.append(m["cpu"] / max(1, len(m["rounds"])))
                    rounds += m["rounds"]
                    later += m["rounds"][1:]
                    whole.append(m["seconds"])
                    counts.append(len(m["rounds"]))
            s.put(key(TEAM, "control"), json.dumps({"end": True}))
            nodes.stop(30)
        hellos.close()
        results.close()
    return {
        "round": statistics.median(rounds),
        "later": statistics.median(later) if later else float("nan"),
        "period": statistics.median(whole),
        "rounds": statistics.median(counts),
        "start": started,
        "cpu": statistics.median(cpu),
    }


# --- 3. a period end to end --------------------------------------------------------------------


def period_latency() -> tuple[float, float]:
    """Median seconds of a period of example1_relay: over Zenoh, in process."""
    from rulec.sim.networked import NetworkOptions, simulate_networked
    from rulec.sim.run import simulate
    from rulec.sim.scenario import load_scenario

    scenario, model = load_scenario(ROOT / "scenarios" / "example1_relay.toml")

    def timed(run: Any, **kw: Any) -> float:
        marks: list[float] = []
        run(scenario, model, progress=lambda k, n: marks.append(time.perf_counter()), **kw)
        return statistics.median(np.diff(marks).tolist())

    return timed(simulate_networked, net=NetworkOptions()), timed(simulate)


def main(argv: list[str]) -> None:
    if argv and argv[0] == "echo":
        echo(argv[1])
        return
    if argv and argv[0] == "node":
        node(argv[1], int(argv[2]), argv[3], argv[4])
        return
    import argparse

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("teams", nargs="?", default="4,16,64", help="team sizes (default 4,16,64)")
    p.add_argument("periods", nargs="?", type=int, default=10, help="periods (default 10)")
    args = p.parse_args(argv)
    try:
        teams = [int(t) for t in args.teams.split(",")]
    except ValueError:
        p.error(f"TEAMS is a comma-separated list of team sizes, not {args.teams!r}")
    periods = args.periods
    rtt = round_trip()
    print(f"round trip of a 64-byte put, two processes: {rtt * 1e6:.0f} µs (median of 1000)")
    for n in teams:
        r = team_rounds(n, periods)
        print(
            f"{n:3d} nodes: round {r['round'] * 1e3:.2f} ms ({r['round'] / rtt:.1f}× the round "
            f"trip), after a period's first {r['later'] * 1e3:.2f} ms "
            f"({r['later'] / rtt:.1f}×); {r['rounds']:.0f} rounds, period {r['period'] * 1e3:.1f} "
            f"ms; a node's CPU per round {r['cpu'] * 1e3:.2f} ms; started in {r['start']:.1f} s"
        )
    zenoh_s, here_s = period_latency()
    print(
        f"a period of example1_relay end to end: {zenoh_s * 1e3:.1f} ms over Zenoh (5 node "
        f"processes), {here_s * 1e3:.1f} ms in process ({zenoh_s / here_s:.1f}×)"
    )


if __name__ == "__main__":
    main(sys.argv[1:])
