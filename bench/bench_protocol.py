"""The per-robot protocol in process against the consensus fixed point computed at once.

    python bench/bench_protocol.py [--sizes 100,1000,10000] [--periods P]

For swarms of N planet UAVs (as ``bench_scale.py``: one per 500 m × 500 m cell, communication
range 1.5 km), the own knowledge of P periods is computed once; then each period's consensus is
timed both ways on the same knowledge, alternately, on one core: ``Monitor.agree`` without a
transport (:func:`rulec.runtime.consensus.logical_consensus` on every target's group) and with
the in-process transport (every robot runs :class:`rulec.runtime.protocol.Protocol`; the
simulator's default). Printed: ms per period of each, their ratio (the figure to read on a busy
machine), rounds, bundles and rows sent per period. The agreed knowledge of both is checked to
be equal; no time is asserted.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import time
from pathlib import Path

import numpy as np

from rulec.api import load_monitor
from rulec.pipeline import load
from rulec.runtime.links import CachedLinks, RangeLinks
from rulec.runtime.monitor import Knowledge, Monitor
from rulec.runtime.protocol import InProcessTransport, Protocol
from rulec.sim.monitors import monitors_for
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
RULESET = ROOT / "rulesets" / "planet.rules"


def knowledge(n: int, periods: int) -> tuple[Monitor, list[tuple[Knowledge, RangeLinks]]]:
    """A swarm of n → its Monitor and the own knowledge and links of ``periods`` periods."""
    from rulec.sim.campaign import swarm

    model, package = load(RULESET), load_monitor(RULESET)
    scenario = swarm(RULESET, model, n, 0)
    world = World(scenario, model, package)
    team = monitors_for(world, package, False, False)
    rng = np.random.default_rng(0)
    out = []
    for k in range(periods):
        snap = world.step(k)
        obs, _ = team.observe(snap, snap.positions[:, 0], rng, scenario.substeps)
        links = RangeLinks(snap.pose[:, :2], float(scenario.comm_range or np.inf))
        out.append((team.monitor.sense(obs), links))
    return team.monitor, out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="100,1000,10000", help="swarm sizes, comma-separated")
    p.add_argument("--periods", type=int, default=4, help="periods per size (4)")
    args = p.parse_args(argv)
    print(f"{'N':>6} {'fixed point':>12} {'protocol':>10} {'ratio':>6} {'rounds':>7} "
          f"{'bundles':>8} {'rows':>8}")  # fmt: skip
    for n in (int(s) for s in args.sizes.split(",")):
        monitor, periods = knowledge(n, args.periods)
        at_once = by_rounds = 0.0
        rounds = bundles = rows = 0
        for kn, links in periods:
            t0 = time.perf_counter()
            a = monitor.agree(kn, links)
            t1 = time.perf_counter()
            cached = CachedLinks(links)
            proto = Protocol(int(kn.x.shape[1]))
            b = monitor.agree(kn, cached, transport=InProcessTransport(cached), protocol=proto)
            t2 = time.perf_counter()
            at_once += t1 - t0
            by_rounds += t2 - t1
            if not (np.array_equal(a.agreed, b.agreed) and np.array_equal(a.known, b.known)):
                raise SystemExit(f"N = {n}: the protocol and the fixed point disagree")
            rounds += proto.round
            bundles += proto.counts.get("bundles sent", 0)
            rows += proto.counts.get("rows sent", 0)
        k = len(periods)
        print(
            f"{n:>6} {1e3 * at_once / k:>9.1f} ms {1e3 * by_rounds / k:>7.1f} ms "
            f"{by_rounds / at_once:>6.1f} {rounds / k:>7.1f} {bundles / k:>8.0f} {rows / k:>8.0f}"
        )


if __name__ == "__main__":
    main()
