"""Controlled integration benchmark: the predictions of planet swarm rows by the controlled scheme
(rulec.runtime.controlled) against the reference RK4 of S = 20 steps (``core.simulate_xy``).

    python bench/bench_controlled.py [--rows 1000,10000] [--repeat 7] [--agents 1000]

The rows are those a monitor predicts: every agent of a planet swarm (rulec.sim.campaign.swarm)
under every mode, at the start of each of its first periods (the world run by the simulator).
Printed: per kernel path (numpy, compiled where numba imports) and batch size, the best of
``--repeat`` runs in µs of CPU time per row of both schemes and their ratio; the law evaluations
per row (the reference 4 S, the controlled 6 n + 2 and 4 S more for a row that falls back); and on
all the swarm rows, the fraction that falls back, the percentiles of ε, and the largest ratio of
the controlled path's true error (against the reference) to its ε; and the same for ``--near``
random rows within 150 m of their waypoint. No figure is asserted.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rulec.api import load_monitor
from rulec.pipeline import load
from rulec.runtime import controlled, jit

ROOT = Path(__file__).resolve().parent.parent
RULESET = ROOT / "rulesets" / "planet.rules"
S = 20
XY = (0, 1)


def swarm_rows(core: Any, agents: int, periods: int) -> tuple[Any, Any, Any]:
    """Modes (B,), states (B, NS), parameters (B, NP): every agent of a planet swarm under every
    mode, at the start of each of ``periods`` periods of its world."""
    from rulec.sim.campaign import swarm
    from rulec.sim.world import World

    model = load(RULESET)
    world = World(swarm(RULESET, model, agents, 0), model, load_monitor(RULESET))
    Q, P = [], []
    for k in range(periods):
        Q.append(world.state.copy())
        P.append(world.P)
        world.step(k)
    Qs, Ps = np.concatenate(Q), np.concatenate(P)
    m = core.N_MODES
    return np.tile(np.arange(m), len(Qs)), np.repeat(Qs, m, axis=0), np.repeat(Ps, m, axis=0)


def best(fn: Callable[[], Any], repeat: int) -> float:
    """The best of ``repeat`` runs of fn (after a warm-up run), in s of the process's CPU time."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return min(times)


def kernels(value: str) -> None:
    os.environ["RULEC_KERNELS"] = value
    jit.compiled.cache_clear()


def timing(core: Any, rows: tuple[Any, Any, Any], n: int, repeat: int, path: str) -> str:
    """One line: µs per row of the reference and of the controlled scheme on one path."""
    mode, Q, P = (a[:n] for a in rows)
    kernels(path)
    t_ref = best(lambda: core.simulate_xy(mode, Q, P, XY, S, 0), repeat)
    t_ctl = best(lambda: controlled.controlled_by_mode(core, mode, Q, P, S, XY), repeat)
    us = 1e6 / n
    return (
        f"{path:>8} {n:>6} rows: reference {t_ref * us:7.2f} µs/row   controlled "
        f"{t_ctl * us:7.2f} µs/row   ratio {t_ctl / t_ref:.2f}"
    )


def accuracy(core: Any, rows: tuple[Any, Any, Any]) -> list[str]:
    """The fallback fraction, ε's percentiles, the law evaluations and the true error over ε."""
    mode, Q, P = rows
    kernels("numpy")
    pos, err, _ = controlled.controlled_by_mode(core, mode, Q, P, S, XY)
    _, ref, _ = core.simulate_xy(mode, Q, P, XY, S, 0)
    kept = err > 0
    back = 1 - kept.mean()
    n = controlled.steps(S)
    assert n is not None
    evals = 6 * n + 2 + back * 4 * S
    miss = np.sqrt(((pos - ref) ** 2).sum(axis=-1)).max(axis=-1)
    q = np.percentile(err[kept], [50, 90, 99, 100])
    return [
        f"{len(mode)} swarm rows: fallback {back:.4%}; law evaluations per row {evals:.1f} "
        f"against {4 * S} ({4 * S / evals:.2f}x fewer)",
        f"  eps (m) of the controlled rows: median {q[0]:.4f}, p90 {q[1]:.4f}, p99 {q[2]:.4f}, "
        f"max {q[3]:.4f} (budget {controlled.BUDGET * float(core.accuracy(P[0])):.2f})",
        f"  true error (m): max {miss[kept].max():.4f}; largest error / eps "
        f"{(miss[kept] / err[kept]).max():.3f}",
    ]


def near_waypoint(core: Any, rows: int, radius: float = 150.0) -> str:
    """Random rows within ``radius`` of their waypoint (there ``wrap(brg - psi)`` may jump at ±π
    within a period, outside the premise of the estimate): how many controlled rows miss their
    reference path by more than their ε, and by how much."""
    rng = np.random.default_rng(2)
    P = core.PARAMS[rng.integers(0, len(core.AGENT_TYPES), rows)].copy()
    r, a = rng.uniform(0, radius, rows), rng.uniform(-np.pi, np.pi, rows)
    psi, v = rng.uniform(-np.pi, np.pi, rows), rng.uniform(0, 30, rows)
    Q = np.column_stack([P[:, 10] + r * np.cos(a), P[:, 11] + r * np.sin(a), psi, v])
    mode = rng.integers(0, core.N_MODES, rows)
    kernels("numpy")
    pos, err, _ = controlled.controlled_by_mode(core, mode, Q, P, S, XY)
    _, ref, _ = core.simulate_xy(mode, Q, P, XY, S, 0)
    kept = err > 0
    miss = np.sqrt(((pos - ref) ** 2).sum(axis=-1)).max(axis=-1)[kept]
    over = miss > err[kept]
    ratio = (miss / err[kept]).max()
    worst = miss[over].max() if over.any() else 0.0
    return (
        f"{rows} rows within {radius:.0f} m of their waypoint: {kept.sum()} controlled, "
        f"{over.sum()} beyond their eps (largest error / eps {ratio:.2f}, error {worst:.3f} m)"
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="1000,10000")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--agents", type=int, default=1000)
    ap.add_argument("--periods", type=int, default=5)
    ap.add_argument("--near", type=int, default=100_000, help="rows near the waypoint (0: none)")
    args = ap.parse_args(argv)
    core = load_monitor(RULESET).core
    rows = swarm_rows(core, args.agents, args.periods)
    sizes = [int(r) for r in args.rows.split(",")]
    if max(sizes) > len(rows[0]):
        raise SystemExit(f"--rows up to {len(rows[0])} (agents x modes x periods)")
    for line in accuracy(core, rows):
        print(line)
    if args.near:
        print(near_waypoint(core, args.near))
    paths = ["numpy"] + (["compiled"] if _numba() else [])
    print(f"planet, S = {S}, best of {args.repeat} (CPU)")
    for path in paths:
        for n in sizes:
            print(timing(core, rows, n, args.repeat, path))
    os.environ.pop("RULEC_KERNELS", None)


def _numba() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    main()
