"""Benchmark of set-valued laws: the reachable-set enclosure against the RK4 point prediction.

Prints, for the unicycle with `turn in -3 deg .. 3 deg` and `v in 8 .. 12` over one period of 1 s
(20 samples), the time of ``core.position_boxes`` and of ``core.simulate`` for batches of targets,
and the width of the last box against the spread of sampled extreme paths for several numbers of
sub-steps. Asserts nothing about time. Run: ``python bench/bench_setlaws.py [--quick]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import rulec
from rulec.runtime import enclose

RULES = """
ruleset unicycle
period 1.0
accuracy 1.0
state x, y, psi
input turn in -5 deg .. 5 deg
input v in 0 .. 20
pose x, y heading psi
dynamics {
  der x = v * cos(psi)
  der y = v * sin(psi)
  der psi = turn
}
region R = disc(radius 50)
mode Hold initial { turn in -3 deg .. 3 deg  v in 8 .. 12 }
mode Straight { turn = 0  v = 10 }
rule Hold -> Straight when R
visibility { sensor range 200 }
"""


def spread(q0: np.ndarray, n: int = 64) -> np.ndarray:
    """The bounding box widths (2,) of the end points of constant-extreme paths (exact here)."""
    ends = []
    for turn in np.radians(np.linspace(-3, 3, n)):
        for v in (8.0, 12.0):
            psi = q0[2] + turn * 1.0
            if abs(turn) < 1e-12:
                x, y = v * np.cos(q0[2]), v * np.sin(q0[2])
            else:
                x = v / turn * (np.sin(psi) - np.sin(q0[2]))
                y = -v / turn * (np.cos(psi) - np.cos(q0[2]))
            ends.append((x, y))
    e = np.array(ends)
    out: np.ndarray = e.max(axis=0) - e.min(axis=0)
    return out


def timed(f: Any, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    path = Path(tempfile.mkdtemp()) / "unicycle.rules"
    path.write_text(RULES)
    core = rulec.load_monitor(path).core
    sizes = [1, 100, 1000] if args.quick else [1, 100, 1000, 10000]
    print("targets  enclosure [ms]  RK4 point [ms]")
    for n in sizes:
        k = np.zeros(n, dtype=np.int64)
        P = core.param_rows(["default"] * n)
        q = np.tile([0.0, 0.0, 0.3], (n, 1))
        te = timed(lambda: core.position_boxes(k, q, q, P, 20), 3)  # noqa: B023
        tp = timed(lambda: core.simulate(k, q, P, 20), 3)  # noqa: B023
        print(f"{n:7d}  {te * 1e3:14.1f}  {tp * 1e3:14.1f}")
    q0 = np.array([0.0, 0.0, 0.3])
    exact = spread(q0)
    print("sub-steps per sample  width x / bounding box  width y / bounding box")
    for refine in (1, 2, 4, 8):
        old = enclose.REFINE
        enclose.REFINE = refine
        try:
            lo, hi = core.enclose(np.array([0]), q0[None], q0[None], core.param_rows(["default"]))
        finally:
            enclose.REFINE = old
        width = hi[0, -1, :2] - lo[0, -1, :2]
        print(f"{refine:20d}  {width[0] / exact[0]:22.4f}  {width[1] / exact[1]:22.4f}")


if __name__ == "__main__":
    main()
