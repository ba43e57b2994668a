"""Scale benchmark: wall time per period of the whole pipeline for swarms of N planet UAVs.

    python bench/bench_scale.py [--sizes 100,1000,10000] [--periods P] [--separate] [--profile N]

A swarm (:func:`rulec.sim.campaign.swarm`) has one UAV per 500 m × 500 m cell, random types,
headings and waypoints, noise σ = 0.5 m, communication range 1.5 km and one UAV in a hundred
misbehaving. Each size runs one warm-up period, then P timed periods on one core, through
:func:`rulec.sim.monitors.step_together` (the world's motion and the monitors' predictions in one
RK4 batch), or with ``--separate`` through ``World.step`` then ``Monitors.step`` as
``rulec simulate`` does. Printed: ms per period, the breakdown by stage (``Monitors.timings``),
pairs and candidate paths per period, and the peak memory. No figure is asserted.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: no threaded BLAS anywhere

import cProfile
import pstats
import resource
import time
from pathlib import Path
from typing import Any

import numpy as np

from rulec.api import load_monitor
from rulec.pipeline import load
from rulec.sim.comm import RangeLinks
from rulec.sim.monitors import Monitors, monitors_for, stage, step_together
from rulec.sim.scenario import Scenario
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
RULESET = ROOT / "rulesets" / "planet.rules"


def setup(n: int, seed: int = 0) -> tuple[Scenario, World, Monitors]:
    """A swarm of n UAVs → its scenario, world and monitors (stage timings on)."""
    from rulec.sim.campaign import swarm

    model, monitor = load(RULESET), load_monitor(RULESET)
    scenario = swarm(RULESET, model, n, seed)
    world = World(scenario, model, monitor)
    monitors = monitors_for(world, monitor, False, False, timings={})
    return scenario, world, monitors


def run_periods(
    scenario: Scenario, world: World, monitors: Monitors, first: int, count: int, separate: bool
) -> dict[str, float]:
    """Periods first .. first + count − 1 → totals: seconds per stage and in all, and the
    numbers of pairs and of candidate modes (keys #pairs, #paths)."""
    rng = np.random.default_rng(scenario.seed + first)
    comm_range = float(scenario.comm_range or np.inf)
    timings = monitors.timings if monitors.timings is not None else {}
    timings.clear()
    pairs = paths = 0
    t0 = time.perf_counter()
    for k in range(first, first + count):
        if separate:
            with stage(timings, "world"):
                snap = world.step(k)
            with stage(timings, "comm"):
                links = RangeLinks(snap.pose[:, :2], comm_range)
            verdicts = monitors.step(snap, links, rng)
        else:
            _, verdicts = step_together(
                world, monitors, k, lambda xy: RangeLinks(xy, comm_range), rng
            )
        pairs += verdicts.observer.size
        paths += int(verdicts.candidates.sum())
    return {**timings, "total": time.perf_counter() - t0, "#pairs": pairs, "#paths": paths}


def report(n: int, periods: int, totals: dict[str, float]) -> str:
    """Totals of ``periods`` periods → one block of text: ms per period and the breakdown."""
    ms = {k: 1e3 * v / periods for k, v in totals.items() if not k.startswith("#")}
    lines = [
        f"N = {n:>6}: {ms.pop('total'):8.1f} ms per period  "
        f"({totals['#pairs'] / periods:.0f} pairs, {totals['#paths'] / periods:.0f} candidate "
        f"modes after consensus, {periods} periods)"
    ]
    accounted = sum(ms.values())
    for name, value in sorted(ms.items(), key=lambda kv: -kv[1]):
        lines.append(f"    {name:<18} {value:8.2f} ms  {100 * value / accounted:5.1f} %")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Parse the options, run every size, print the figures."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="100,1000,10000", help="swarm sizes, comma-separated")
    p.add_argument("--periods", type=int, default=0, help="timed periods (default by size)")
    p.add_argument("--separate", action="store_true", help="World.step then Monitors.step")
    p.add_argument("--profile", type=int, default=0, metavar="N", help="cProfile one size")
    args = p.parse_args(argv)
    if args.profile:
        profile(args.profile, args.separate)
        return
    for n in (int(s) for s in args.sizes.split(",")):
        periods = args.periods or (20 if n <= 100 else 5 if n <= 1000 else 2)
        scenario, world, monitors = setup(n)
        run_periods(scenario, world, monitors, 0, 1, args.separate)  # warm-up
        print(report(n, periods, run_periods(scenario, world, monitors, 1, periods, args.separate)))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory: {peak:.0f} MB")


def profile(n: int, separate: bool) -> None:
    """The hot spots of a few periods of one size (cProfile, internal time)."""
    scenario, world, monitors = setup(n)
    run_periods(scenario, world, monitors, 0, 1, separate)
    prof = cProfile.Profile()
    box: dict[str, Any] = {}
    prof.runcall(lambda: box.update(run_periods(scenario, world, monitors, 1, 3, separate)))
    pstats.Stats(prof).sort_stats("tottime").print_stats(25)


if __name__ == "__main__":
    main()
