"""Benchmark of the sensor-footprint check: rulesets with a field of view and regions of every kind.

Prints the time of the visibility stage (``unmonitorable`` findings; wall and processor time) and of
the whole check against the number of regions and the field of view; asserts nothing about time.
Run: ``python bench/bench_footprint.py [--quick]``.

Each ruleset has three agent types (two with equal values, one with a longer range and larger
regions), and regions in a repeating pattern: discs, sectors and ring sectors of several widths and
boxes, a third of them too large for the sensor.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

from rulec.checker import check_model, visibility
from rulec.checker.context import CheckOptions
from rulec.pipeline import front_end_text

SIZES = [6, 12, 24, 48]
FOVS = [90, 120, 200, 300]


def regions(n: int) -> list[str]:
    """n region declarations, all different; every third is larger than the sensor's reach."""
    kinds = [
        "disc(radius {r})",
        "sector(range 0 .. {r}, bearing 315 .. 45)",
        "sector(range {r0} .. {r}, bearing 0 .. 180)",
        "sector(range 0 .. {r}, bearing 0 .. 270)",
        "box(ahead -{h} .. {h}, left 0 .. {r})",
        "sector(range {r0} .. {r}, bearing 90 .. 120)",
    ]
    out = []
    for i in range(n):
        r = 80 + 3 * i if i % 3 else 400 + 5 * i  # no two alike, so nothing is shared
        shape = kinds[i % len(kinds)].format(r=f"{r} * k", r0=f"{r // 2} * k", h=f"{r // 4} * k")
        out.append(f"region R{i} = {shape}")
    return out


def ruleset(n: int, fov: int) -> str:
    """The text of one ruleset with n regions and a sensor of that field of view (degrees)."""
    lines = [
        "ruleset bench_footprint",
        "param k = 1, reach = 300",
        "period 1.0",
        "accuracy 2.0",
        "state x, y",
        "input u in {0, 1}",
        "pose x, y heading 0",
        "dynamics {",
        "  der x = u",
        "  der y = 0",
        "}",
        *regions(n),
        "event near = " + " or ".join(f"R{i}" for i in range(n)),
        "mode Idle initial { u = 0 }",
        "mode Go { u = 1 }",
        "rule Idle -> Go when near",
        "rule Go -> Idle when not near",
        "agent a { reach = 300 }",
        "agent b { reach = 300 }",
        "agent c { reach = 360, k = 1.1 }",
        f"visibility {{ sensor range reach fov {fov} deg }}",
    ]
    return "\n".join(lines) + "\n"


def measure(n: int, fov: int) -> tuple[float, float, float, Counter[str]]:
    """One ruleset → (visibility seconds, of processor time, whole check seconds, findings)."""
    model = front_end_text(ruleset(n, fov), "bench.rules").require_model()
    options = CheckOptions(time_limit=None).started()
    t0, c0 = time.perf_counter(), time.process_time()
    visibility.check_visibility(model, options)
    t1, c1 = time.perf_counter(), time.process_time()
    found = check_model(model, CheckOptions(time_limit=None))
    t2 = time.perf_counter()
    return t1 - t0, c1 - c0, t2 - t1, Counter(d.code for d in found)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the two smallest sizes")
    args = parser.parse_args()
    print(f"{'regions':>7} {'fov':>5} {'visibility':>11} {'(cpu)':>8} {'check':>8}  findings")
    for n in SIZES[:2] if args.quick else SIZES:
        for fov in FOVS:
            vis, cpu, check, codes = measure(n, fov)
            shown = ", ".join(f"{c} {k}" for c, k in sorted(codes.items()))
            print(f"{n:>7} {fov:>5} {vis:>10.3f}s {cpu:>7.3f}s {check:>7.2f}s  {shown}", flush=True)


if __name__ == "__main__":
    main()
