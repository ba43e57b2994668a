"""Integration kernel benchmark: the generated RK4 of planet against a plain numpy kernel.

    python bench/bench_kernel.py [--rows 1000,10000] [--repeat 7]

Rows of random planet UAVs (states, types and modes drawn at random, 20 RK4 steps of one period)
are integrated by the generated ``core.simulate``: the numpy kernel (``RULEC_KERNELS=numpy``,
one array per state, each mode's rows together) and the compiled one (numba, where it imports);
and by ``plain``: the same arithmetic written by hand in numpy, one array per state, every row under
its own mode by ``np.where`` over the three laws' parameters (no per-mode grouping, no function per
mode). Printed: the best of ``--repeat`` runs in ms of CPU time, and each kernel's time over the
plain one's.
No figure is asserted.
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
from rulec.runtime import jit
from rulec.runtime import numeric as num

ROOT = Path(__file__).resolve().parent.parent
STEPS = 20


def situation(core: Any, rows: int, seed: int = 0) -> tuple[Any, Any, Any]:
    """Random modes (B,), states (B, 4) and parameter rows (B, NP) of planet UAVs."""
    rng = np.random.default_rng(seed)
    Q = np.column_stack(
        [
            rng.uniform(-2e4, 2e4, rows),
            rng.uniform(-2e4, 2e4, rows),
            rng.uniform(-np.pi, np.pi, rows),
            rng.uniform(10, 25, rows),
        ]
    )
    return rng.integers(0, core.N_MODES, rows), Q, core.PARAMS[rng.integers(0, 3, rows)]


def plain(mode: Any, Q0: Any, P: Any, h: float, n: int) -> Any:
    """planet's closed loop by hand, one array per state, each row's law chosen by np.where."""
    p = np.ascontiguousarray(P.T)
    offset = np.where(mode == 1, p[7], 0.0)  # Right steers dpsi to the right of the goal
    target = np.where(mode == 2, p[1], p[0])  # Fast flies at v_max

    def field(x: Any, y: Any, psi: Any, v: Any) -> tuple[Any, ...]:
        err = num.wrap(np.arctan2(p[11] - y, p[10] - x) - offset - psi)
        omega = np.minimum(np.maximum(p[5] * err, -p[3]), p[3])
        acc = np.minimum(np.maximum(p[6] * (target - v), -p[2]), p[2])
        return v * np.cos(psi), v * np.sin(psi), omega, acc

    q = list(np.ascontiguousarray(Q0.T))
    out = np.empty((n + 1, 4, len(mode)))
    out[0] = q
    for k in range(n):
        k1 = field(*q)
        k2 = field(*(a + h / 2 * b for a, b in zip(q, k1, strict=True)))
        k3 = field(*(a + h / 2 * b for a, b in zip(q, k2, strict=True)))
        k4 = field(*(a + h * b for a, b in zip(q, k3, strict=True)))
        steps = zip(q, k1, k2, k3, k4, strict=True)
        q = [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in steps]
        out[k + 1] = q
    return out.transpose(2, 0, 1)


def best(fn: Callable[[], Any], repeat: int) -> float:
    """The best of ``repeat`` runs of fn, in ms of the process's CPU time (after one warm-up run;
    on a shared machine the CPU time is less inflated than the wall time)."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return 1e3 * min(times)


def with_kernels(value: str, fn: Callable[[], Any]) -> Callable[[], Any]:
    """fn run with ``$RULEC_KERNELS`` = value."""

    def run() -> Any:
        os.environ["RULEC_KERNELS"] = value
        jit.compiled.cache_clear()
        return fn()

    return run


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="1000,10000")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    core = load_monitor(ROOT / "rulesets" / "planet.rules").core
    has_numba = jit.choice() != "numpy" and _numba()
    print(f"planet, {STEPS} RK4 steps, best of {args.repeat} (CPU ms; ratio to plain)")
    for rows in [int(r) for r in args.rows.split(",")]:
        print(figures(core, rows, args.repeat, has_numba))
    os.environ.pop("RULEC_KERNELS", None)


def figures(core: Any, rows: int, repeat: int, compiled: bool) -> str:
    """One line: the best times of the plain, numpy and compiled kernels on ``rows`` rows."""
    mode, Q, P = situation(core, rows)
    h = float(core.period(P[0]) / STEPS)
    t_plain = best(lambda: plain(mode, Q, P, h, STEPS), repeat)

    def sim() -> Any:
        return core.simulate(mode, Q, P, STEPS)

    t_numpy = best(with_kernels("numpy", sim), repeat)
    line = f"{rows:>7} rows: plain {t_plain:8.2f}   numpy {t_numpy:8.2f} ({t_numpy / t_plain:.2f})"
    if compiled:
        t_comp = best(with_kernels("compiled", sim), repeat)
        line += f"   compiled {t_comp:8.2f} ({t_comp / t_plain:.2f})"
    return line


def _numba() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    main()
