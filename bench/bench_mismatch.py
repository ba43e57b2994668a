"""Detection under model mismatch: the same campaign runs at growing levels of one kind of
mismatch between the simulated world and the monitors' model (a `[world]` table, LANGUAGE.md §6).

    python bench/bench_mismatch.py [--ruleset rulesets/planet.rules] [--runs N] [--seed S]
                                   [--mismatch lag=0,0.2,0.4,0.8] [--mismatch wind=0,1,2,3]
                                   [--noise SIGMA] [--jobs J]

Each level runs the same N random runs of ``rulec campaign`` (run i of seed S: the same teams,
culprits and measurement noise draws), with the level's mismatch applied to the true motion (or,
for `dropout`, to what is measured). Printed, per kind and level: false alarms (runs / pairs),
detected and manifested misbehaviours, the detection rate, the share of judged verdicts that
are `uncertain`, the largest one-period model error of a cooperative robot (and its 99th
percentile), how many cooperative agent-periods exceed the accuracy advice's budget (θ − m,
rulec.sim.mismatch: an advice, not a guarantee, except at σ = 0 or for laws that translate with
their start), and the closed-form model error of a straight track where there is one;
then where false alarms start and where the advice puts it. The noise σ is fixed for every run
(default: accuracy / 20) so that the budget is one number. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

import time
from pathlib import Path

from rulec.pipeline import load
from rulec.sim.campaign import accuracy_of
from rulec.sim.mismatch import MISMATCH_KINDS, run_mismatch

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = (
    "lag=0,0.1,0.2,0.3,0.5,0.8",
    "speed_noise=0,0.2,0.4,0.6,1",
    "heading_noise=0,0.5,1,2,3",
    "wind=0,0.5,1,1.5,2,3",
    "shear=0,0.0005,0.001,0.002",
    "dropout=0,0.1,0.3,0.5",
)


def parse(text: str) -> tuple[str, list[float]]:
    """`KIND=L1,L2,...` → (kind, levels)."""
    kind, sep, levels = text.partition("=")
    if not sep or kind not in MISMATCH_KINDS:
        raise argparse.ArgumentTypeError(
            f"expected KIND=L1,L2,... with KIND one of {', '.join(MISMATCH_KINDS)}, not {text!r}"
        )
    try:
        values = [float(x) for x in levels.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"levels must be numbers, not {levels!r}") from None
    if not values or any(not (math.isfinite(v) and v >= 0) for v in values):
        raise argparse.ArgumentTypeError(f"levels must be finite numbers >= 0, not {levels!r}")
    return kind, values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ruleset", type=Path, default=ROOT / "rulesets" / "planet.rules")
    ap.add_argument("--runs", type=int, default=24, help="runs a level (default 24)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    ap.add_argument("--noise", type=float, default=None, help="σ (default: accuracy / 20)")
    ap.add_argument(
        "--mismatch",
        type=parse,
        action="append",
        help="KIND=LEVELS, repeatable (default: every kind at a few levels)",
    )
    args = ap.parse_args()
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    if args.noise is not None and not (math.isfinite(args.noise) and args.noise >= 0):
        ap.error("--noise must be a finite number >= 0")
    noise = args.noise if args.noise is not None else accuracy_of(load(args.ruleset)) / 20
    for kind, levels in args.mismatch or [parse(d) for d in DEFAULT]:
        t0 = time.perf_counter()
        try:
            result = run_mismatch(
                args.ruleset, kind, levels, args.runs, args.seed, args.jobs, noise
            )
        except ValueError as e:
            print(f"bench_mismatch: {e}", file=sys.stderr)
            sys.exit(2)
        print(result.table())
        print(f"({time.perf_counter() - t0:.0f} s)\n", flush=True)


if __name__ == "__main__":
    main()
