"""Benchmark: the vectorised predictor and verifier against a per-pair Python loop.

For 10 to 10,000 observer-target pairs of Example 1 (random states, modes and knowledge), time
(1) the vectorised path: ``predictor.successors_q`` then ``core.verify`` on the whole batch, and
(2) a straightforward loop: the scalar layer's ``successors`` and ``simulate`` and a Hausdorff
distance per pair. Prints the time per pair and the ratio; asserts nothing about time.

Run: ``python bench/bench_predictor.py``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import rulec
from rulec.runtime.verify import hausdorff

ROOT = Path(__file__).resolve().parent.parent
M = rulec.load_monitor(ROOT / "rulesets" / "example1.rules")
core, pred = M.core, M.predictor


def situations(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    s_val = rng.random((n, core.N_REGIONS)) < 0.2
    return {
        "M": np.eye(core.N_MODES, dtype=bool)[rng.integers(0, core.N_MODES, n)],
        "S_val": s_val,
        "S_known": rng.random((n, core.N_REGIONS)) < 0.7,
        "Q": rng.uniform(-300, 300, (n, core.N_STATES)),
        "P": core.param_rows(["default"] * n),
        "measured": rng.uniform(-300, 300, (n, core.SUBSTEPS + 1, 2)),
    }


def vectorised(d: dict[str, np.ndarray]) -> np.ndarray:
    known = np.ones_like(d["Q"], dtype=bool)
    possible, _ = pred.successors_q(d["M"], d["S_val"], d["S_known"], d["Q"], known, d["P"])
    within, _ = core.verify(possible, d["Q"], d["P"], d["measured"])
    return within


def loop(d: dict[str, np.ndarray]) -> np.ndarray:
    out = np.zeros(d["M"].shape, dtype=bool)
    for b in range(len(d["Q"])):
        modes = [M.MODES[k] for k in np.flatnonzero(d["M"][b])]
        s = {
            r: (bool(v) if k else None)
            for r, v, k in zip(M.REGIONS, d["S_val"][b], d["S_known"][b], strict=True)
        }
        q = dict(zip(M.STATES, d["Q"][b].tolist(), strict=True))
        for mode in M.successors(modes, s, q):
            k = M.MODES.index(mode)
            traj = M.simulate(mode, q)
            xy = core.positions(k, traj, d["P"][b])
            out[b, k] = hausdorff(xy, d["measured"][b]) <= core.accuracy(d["P"][b])
    return out


def timed(fn, d):  # type: ignore[no-untyped-def]
    start = time.perf_counter()
    result = fn(d)
    return time.perf_counter() - start, result


def main() -> None:
    print(f"{'pairs':>7} {'vectorised/pair':>16} {'loop/pair':>12} {'ratio':>8}")
    for n in (10, 100, 1000, 10000):
        d = situations(n)
        tv, rv = timed(vectorised, d)
        tl, rl = timed(loop, d)
        assert np.array_equal(rv, rl), "the two paths disagree"
        print(f"{n:>7} {tv / n * 1e6:>13.1f} us {tl / n * 1e6:>9.1f} us {tl / tv:>7.1f}x")


if __name__ == "__main__":
    main()
