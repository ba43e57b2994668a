"""Scale benchmark: wall time per period of the whole pipeline for swarms of N planet UAVs.

    python bench/bench_scale.py [--sizes 100,1000,10000] [--periods P] [--kernels numpy,compiled]
                                [--ruleset R] [--window W] [--integration I] [--bounds]
                                [--separate] [--profile N] [--warm-up K] [--heap keep|return]
                                [--repeat R]

A swarm (:func:`rulec.sim.campaign.swarm`) has one UAV per 500 m × 500 m cell, random types,
headings and waypoints, noise σ = 0.5 m, communication range 1.5 km and one UAV in a hundred
misbehaving. Each size runs K warm-up periods (default 2: the first also compiles the kernels of
the compiled path, and in both the process's heap grows to a period's peak), then P timed periods
on one core, through :func:`rulec.sim.monitors.step_together` (the world's motion and, under
``--integration reference``, the monitors' predictions in one RK4 batch), or with ``--separate``
through ``World.step`` then ``Monitors.step`` as ``rulec simulate`` does. As ``rulec simulate``
does, the process keeps its freed memory for the next period (:func:`rulec.runtime.heap.keep`);
``--heap return`` leaves malloc's defaults, to show what that saves.

Each kernel path (``$RULEC_KERNELS``, :mod:`rulec.runtime.jit`: chosen once per process) and each
size runs in a process of its own, so that the peak memory is that of one size; with ``--repeat R``
every size runs R times, the sizes in turn, and the fastest run of each is kept (a shared machine's
speed may drift by a quarter within minutes: rounds in turn let a drift reach every size alike).
Printed per path and size: ms per period (wall, and the process's CPU time, less inflated on a
shared machine), pairs and candidate modes per period, the peak resident memory, the machine's
memory copy rate before and after the run, the breakdown by stage (``Monitors.timings``, wall);
per path, the growth exponent of the time per period between
successive sizes, log(t2/t1) / log(N2/N1); per size, whether the paths gave identical
verdicts on the same swarm (every period's verdicts, candidates, sub-events after consensus and,
with a window, the window's findings). No figure is asserted.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: no threaded BLAS anywhere

import cProfile
import itertools
import json
import math
import pstats
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from rulec.api import load_monitor
from rulec.pipeline import load
from rulec.runtime.monitor import PeriodVerdicts
from rulec.sim.comm import RangeLinks
from rulec.sim.monitors import Monitors, monitors_for, stage, step_together
from rulec.sim.scenario import Scenario
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
RULESET = ROOT / "rulesets" / "planet.rules"
COMPARED = (
    *("observer", "target", "verdict", "alone", "candidates", "agreed", "known", "forced"),
    *("window", "single"),
)
"""The fields of the verdicts that the paths must give identically."""

Kept = dict[str, Any]
"""What a run keeps of a period's verdicts (:func:`compared`)."""


def compared(v: PeriodVerdicts) -> Kept:
    """A period's verdicts → the fields the paths are compared on, and the distances: what a
    timed run keeps of the period. Not the rest (the measured paths, 30 MB a period at
    N = 10,000): memory held from one period to the next is fresh memory every period, and its
    first touch, timed with the period, is no cost of the monitors'."""
    return {name: getattr(v, name) for name in (*COMPARED, "distances")}


def setup(
    n: int,
    seed: int = 0,
    ruleset: Path = RULESET,
    window: int | None = None,
    bounds: bool = False,
    integration: str | None = None,
) -> tuple[Scenario, World, Monitors]:
    """A swarm of n UAVs → its scenario, world and monitors (stage timings on); ``window``: the
    periods verified together, ``integration``: ``controlled`` or ``reference`` (each by default
    the ruleset's); ``bounds``: record each consensus's diameter and optimal rounds, as
    ``rulec simulate`` does."""
    from rulec.sim.campaign import swarm

    model, monitor = load(ruleset), load_monitor(ruleset)
    scenario = swarm(ruleset, model, n, seed)
    world = World(scenario, model, monitor)
    monitors = monitors_for(
        world, monitor, False, bounds, timings={}, window=window, integration=integration
    )
    return scenario, world, monitors


def run_periods(
    scenario: Scenario,
    world: World,
    monitors: Monitors,
    first: int,
    count: int,
    separate: bool,
    kept: list[Kept] | None = None,
) -> dict[str, float]:
    """Periods first .. first + count − 1 → totals: seconds per stage and in all, and the
    numbers of pairs and of candidate modes (keys #pairs, #paths); each period's compared
    fields (:func:`compared`) are appended to ``kept`` if given."""
    rng = np.random.default_rng(scenario.seed + first)
    comm_range = float(scenario.comm_range or np.inf)
    timings = monitors.timings if monitors.timings is not None else {}
    timings.clear()
    pairs = paths = 0
    t0, c0 = time.perf_counter(), time.process_time()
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
        if kept is not None:
            kept.append(compared(verdicts))
    cpu = time.process_time() - c0
    return {
        **timings,
        "total": time.perf_counter() - t0,
        "#cpu": cpu,
        "#pairs": pairs,
        "#paths": paths,
    }


def report(n: int, periods: int, totals: dict[str, float], peak_mb: float | None = None) -> str:
    """Totals of ``periods`` periods → one block of text: ms per period (wall, and the process's
    CPU time, which a machine shared with other work inflates less) and the breakdown."""
    ms = {k: 1e3 * v / periods for k, v in totals.items() if not k.startswith("#")}
    ms_cpu = 1e3 * totals.get("#cpu", math.nan) / periods
    memory = "" if peak_mb is None else f", peak {peak_mb:.0f} MB"
    lines = [
        f"N = {n:>6}: {ms.pop('total'):8.1f} ms per period (CPU {ms_cpu:.1f} ms)  "
        f"({totals['#pairs'] / periods:.0f} pairs, {totals['#paths'] / periods:.0f} candidate "
        f"modes after consensus, {periods} periods{memory})"
    ]
    accounted = sum(ms.values()) or 1.0
    for name, value in sorted(ms.items(), key=lambda kv: -kv[1]):
        lines.append(f"    {name:<18} {value:8.2f} ms  {100 * value / accounted:5.1f} %")
    return "\n".join(lines)


def verdict_arrays(kept: list[Kept]) -> dict[str, np.ndarray]:
    """The compared fields of every period → one array per compared field (periods
    concatenated), and the distances (compared for information only)."""
    out: dict[str, np.ndarray] = {}
    for name in (*COMPARED, "distances"):
        parts = [v[name] for v in kept]
        if all(p is not None for p in parts):
            out[name] = np.concatenate([np.asarray(p) for p in parts])
    return out


def compare(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> str:
    """Two paths' verdict arrays → one line: identical, or which fields differ and in how many
    rows; and the largest difference of the finite distances."""
    differ = []
    for name in COMPARED:
        if (name in a) != (name in b):
            differ.append(f"{name} (present on one path only)")
        elif name in a and (a[name].shape != b[name].shape or not np.array_equal(a[name], b[name])):
            if a[name].shape != b[name].shape:
                differ.append(f"{name} (shapes {a[name].shape} and {b[name].shape})")
            else:
                rows = np.any((a[name] != b[name]).reshape(len(a[name]), -1), axis=1)
                differ.append(f"{name} ({int(rows.sum())} rows)")
    rows = len(a.get("verdict", ()))
    if differ:
        return f"DIFFERENT verdicts: {', '.join(differ)} of {rows} rows"
    da, db = a.get("distances"), b.get("distances")
    gap = ""
    if da is not None and db is not None and da.shape == db.shape:
        finite = np.isfinite(da) & np.isfinite(db)
        same_inf = np.array_equal(np.isfinite(da), np.isfinite(db))
        worst = float(np.max(np.abs(da[finite] - db[finite]), initial=0.0))
        gap = f"; distances differ by at most {worst:.3g} m" + ("" if same_inf else " (inf apart)")
    return f"identical verdicts ({rows} rows){gap}"


def one_size(args: argparse.Namespace) -> None:
    """The worker: one size on the path of this process; prints its block, writes its figures
    (JSON) and its verdict arrays (npz) next to ``args.out``."""
    from rulec.runtime import heap, jit

    n, compiled = args.one, jit.compiled()  # a bad $RULEC_KERNELS fails here, before the run
    if args.heap == "keep":
        heap.keep()
    periods = args.periods or (20 if n <= 100 else 5 if n <= 1000 else 2)
    scenario, world, monitors = setup(
        n, args.seed, args.ruleset, args.window, args.bounds, args.integration
    )
    warm = max(1, args.warm_up)  # the first compiles the kernels
    run_periods(scenario, world, monitors, 0, warm, args.separate)
    kept: list[Kept] = []
    totals = run_periods(scenario, world, monitors, warm, periods, args.separate, kept)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = Path(args.out)
    out.write_text(
        json.dumps(
            {
                "n": n,
                "periods": periods,
                "ms": 1e3 * totals["total"] / periods,
                "cpu_ms": 1e3 * totals["#cpu"] / periods,
                "peak_mb": peak,
                "compiled": compiled,
                "report": report(n, periods, totals, peak),
            }
        )
    )
    np.savez(out.with_suffix(".npz"), allow_pickle=False, **verdict_arrays(kept))


def bandwidth(mb: int = 64) -> float:
    """The machine's memory copy rate now, GB/s (read and write, the best of three copies of
    ``mb`` MB), measured by the parent before and after each run: a neighbour's memory traffic
    slows large swarms more than small ones, whose working set stays in cache, so this says how
    far a run's growth exponent can be trusted."""
    a = np.ones(mb * 2**20 // 8)
    b = np.empty_like(a)
    np.copyto(b, a)  # the pages touched once
    best = math.inf
    for _ in range(3):
        t = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t)
    return 2 * a.nbytes / best / 1e9


def growth(figures: list[dict[str, Any]]) -> str:
    """Successive sizes' figures → the exponents of the time per period between them, wall
    (and CPU)."""
    parts = []
    for a, b in itertools.pairwise(figures):
        size = math.log(b["n"] / a["n"])
        wall, cpu = math.log(b["ms"] / a["ms"]) / size, math.log(b["cpu_ms"] / a["cpu_ms"]) / size
        parts.append(f"N {a['n']} → {b['n']}: {wall:.2f} ({cpu:.2f})")
    return "growth exponent of the time per period, wall (CPU): " + (
        "; ".join(parts) or "one size only"
    )


def run_path(path: str, sizes: list[int], args: argparse.Namespace, work: Path) -> list[Any]:
    """Every size on one kernel path, each run in a process of its own, ``args.repeat`` rounds of
    all the sizes in turn (so that a drift of the machine's speed reaches every size alike) → per
    size the figures of its run of least CPU time (None where every run failed), whose block is
    printed."""
    python_path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "RULEC_KERNELS": path, "PYTHONPATH": python_path}
    common = ["--seed", str(args.seed), "--ruleset", str(args.ruleset)]
    common += ["--periods", str(args.periods), "--warm-up", str(args.warm_up), "--heap", args.heap]
    common += ["--window", str(args.window)] if args.window is not None else []
    common += ["--integration", args.integration] if args.integration is not None else []
    common += ["--bounds"] if args.bounds else []
    common += ["--separate"] if args.separate else []
    best: dict[int, Any] = dict.fromkeys(sizes)
    for r in range(max(1, args.repeat)):
        for n in sizes:
            out = work / f"{path}-{n}-{r}.json"
            command = [sys.executable, __file__, "--one", str(n), "--out", str(out), *common]
            before = bandwidth()  # here, not in the run, whose peak memory it would raise
            done = subprocess.run(command, env=env, check=False, stderr=subprocess.PIPE, text=True)
            gbs = min(before, bandwidth())
            if done.returncode != 0:
                last = (done.stderr.strip().splitlines() or ["no message"])[-1]
                print(f"N = {n:>6}: the {path} path failed: {last}", flush=True)
                continue
            got = {**json.loads(out.read_text()), "verdicts": str(out.with_suffix(".npz"))}
            got["report"] += f"\n    (memory copy {gbs:.1f} GB/s, the lower of before and after)"
            if best[n] is None or got["cpu_ms"] < best[n]["cpu_ms"]:
                best[n] = got
    runs = "" if args.repeat <= 1 else f" (the fastest of {args.repeat} runs)"
    for n in sizes:
        if best[n] is not None:
            print(best[n]["report"] + runs, flush=True)
    return [best[n] for n in sizes]


def main(argv: list[str] | None = None) -> None:
    """Parse the options, run every path and size, print the figures and the comparison."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="100,1000,10000", help="swarm sizes, comma-separated")
    p.add_argument("--periods", type=int, default=0, help="timed periods (default by size)")
    p.add_argument(
        "--kernels",
        default="numpy,compiled",
        help="kernel paths ($RULEC_KERNELS), comma-separated; the first is the reference",
    )
    p.add_argument("--ruleset", type=Path, default=RULESET, help="a planet-like ruleset")
    p.add_argument(
        "--window", type=int, default=None, metavar="W", help="periods verified together"
    )
    p.add_argument(
        "--integration",
        choices=("controlled", "reference"),
        default=None,
        help="how the monitors integrate their predictions (default the ruleset's)",
    )
    p.add_argument("--bounds", action="store_true", help="record consensus diameters and rounds")
    p.add_argument("--separate", action="store_true", help="World.step then Monitors.step")
    p.add_argument("--seed", type=int, default=0, help="the swarm's seed")
    p.add_argument("--profile", type=int, default=0, metavar="N", help="cProfile one size")
    p.add_argument(
        "--warm-up", type=int, default=2, metavar="K", help="untimed periods first (at least 1)"
    )
    p.add_argument(
        "--heap",
        choices=("keep", "return"),
        default="keep",
        help="keep freed memory for the next period (as rulec simulate does) or malloc's defaults",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="R",
        help="run every size R times, in turn, and keep each size's fastest run",
    )
    p.add_argument("--one", type=int, default=0, help=argparse.SUPPRESS)  # the worker's size
    p.add_argument("--out", default="", help=argparse.SUPPRESS)  # the worker's figures
    args = p.parse_args(argv)
    if args.one:
        one_size(args)
        return
    if args.profile:
        profile(args)
        return
    sizes = [int(s) for s in args.sizes.split(",")]
    paths = [k.strip() for k in args.kernels.split(",") if k.strip()]
    window = "the ruleset's window" if args.window is None else f"window {args.window}"
    chosen = args.integration or "the ruleset's"
    integration = f"{chosen} integration"
    heap = "heap kept" if args.heap == "keep" else "malloc's defaults"
    print(f"{args.ruleset.name}, {window}, {integration}, seed {args.seed}, {heap}", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp:
        figures = {}
        for path in paths:
            print(f"--- {path} path (RULEC_KERNELS={path})", flush=True)
            figures[path] = run_path(path, sizes, args, Path(tmp))
            print(growth([f for f in figures[path] if f is not None]), flush=True)
        reference = paths[0]
        for path in paths[1:]:
            for i, n in enumerate(sizes):
                if figures[reference][i] is None or figures[path][i] is None:
                    continue
                a = dict(np.load(figures[reference][i]["verdicts"]))
                b = dict(np.load(figures[path][i]["verdicts"]))
                compiled = "compiled" if figures[path][i]["compiled"] else "numpy kernels"
                print(f"{path} ({compiled}) vs {reference}, N = {n}: {compare(a, b)}")


def profile(args: argparse.Namespace) -> None:
    """The hot spots of a few periods of one size (cProfile, internal time), on the path of
    ``$RULEC_KERNELS``."""
    n = args.profile
    scenario, world, monitors = setup(
        n, args.seed, args.ruleset, args.window, args.bounds, args.integration
    )
    run_periods(scenario, world, monitors, 0, 1, args.separate)
    prof = cProfile.Profile()
    box: dict[str, Any] = {}
    prof.runcall(lambda: box.update(run_periods(scenario, world, monitors, 1, 3, args.separate)))
    pstats.Stats(prof).sort_stats("tottime").print_stats(25)


if __name__ == "__main__":
    main()
