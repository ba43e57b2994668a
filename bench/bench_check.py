"""Benchmark of ``rulec check``: synthetic rulesets growing in modes, regions and rules.

Prints the check time (front end and Z3 checks separately) against the size; asserts nothing about
time. Run: ``python bench/bench_check.py [--quick]``.

Each ruleset has rings of sectors and nested discs (so the region facts have containments to find),
a few events over them and over the own state, and per mode a chain of rules: most modes' guards
exclude the earlier ones (``g and not (earlier)``), as a careful author writes them, the others are
free, so conflicts, redundancies and counterexamples are found too. A property is checked as well.
"""

from __future__ import annotations

import argparse
import random
import time
from collections import Counter

from rulec.checker import check_model
from rulec.pipeline import front_end_text

SIZES = [(3, 8, 6), (5, 16, 20), (10, 24, 50), (15, 32, 100), (20, 48, 180), (30, 64, 300)]


def regions(n: int) -> list[str]:
    """n region declarations: sectors in rings of four, then nested discs and a box."""
    out = []
    for i in range(n):
        ring, quarter = divmod(i, 4)
        if i % 5 == 4:
            out.append(f"region R{i} = disc(radius {100 * (ring + 1)})")
        elif i % 7 == 6:
            out.append(f"region R{i} = box(ahead 0 .. {50 * (ring + 1)}, left -20 .. 20)")
        else:
            b0 = 90 * quarter
            out.append(
                f"region R{i} = sector(range {100 * ring} .. {100 * (ring + 1)}, "
                f"bearing {b0} .. {b0 + 90})"
            )
    return out


def guard(rng: random.Random, n_regions: int, events: list[str]) -> str:
    """A random guard over events and regions."""
    atoms = [*events, *(f"R{rng.randrange(n_regions)}" for _ in range(3))]
    a, b = rng.sample(atoms, 2)
    return rng.choice([a, f"{a} and not {b}", f"{a} or {b}", f"not {a} and {b}"])


def ruleset(modes: int, n_regions: int, n_rules: int, seed: int = 0) -> str:
    """The text of one synthetic ruleset."""
    rng = random.Random(seed)
    events = ["near", "far", "fast", "left_side"]
    lines = [
        "ruleset bench",
        "param v = 10, d = 100",
        "require 0 < d",
        "period 1.0",
        "accuracy 2.0",
        "state x, y",
        "input u in {0, 1}",
        "pose x, y heading 0",
        "dynamics {",
        "  der x = v * u",
        "  der y = 0",
        "}",
        *regions(n_regions),
        "event near = " + " or ".join(f"R{i}" for i in range(min(4, n_regions))),
        "event far = not near and " + (f"R{n_regions - 1}" if n_regions > 4 else "true"),
        "event fast = x > 10",
        "event left_side = y > 0 and x < d",
    ]
    names = [f"M{i}" for i in range(modes)]
    lines += [
        f"mode {m}{' initial' if i == 0 else ''} {{ u = {i % 2} }}" for i, m in enumerate(names)
    ]
    per_mode = [n_rules // modes + (1 if i < n_rules % modes else 0) for i in range(modes)]
    for i, m in enumerate(names):
        earlier: list[str] = []
        for _ in range(per_mode[i]):
            g = guard(rng, n_regions, events)
            target = rng.choice([t for t in names if t != m])
            careful = i % 4 != 3
            shown = f"({g}) and not ({' or '.join(earlier)})" if careful and earlier else g
            lines.append(f"rule {m} -> {target} when {shown}")
            earlier.append(g)
    lines.append(f"property p: always (near implies not in {names[-1]})")
    return "\n".join(lines) + "\n"


def measure(modes: int, n_regions: int, n_rules: int) -> tuple[float, float, Counter[str]]:
    """One size → (front-end seconds, check seconds, findings by code)."""
    text = ruleset(modes, n_regions, n_rules)
    t0 = time.perf_counter()
    fe = front_end_text(text, "bench.rules")
    t1 = time.perf_counter()
    model = fe.require_model()
    found = check_model(model)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, Counter(d.code for d in found)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the three smallest sizes")
    args = parser.parse_args()
    print(f"{'modes':>5} {'regions':>7} {'rules':>5} {'front end':>10} {'check':>8}  findings")
    for modes, n_regions, n_rules in SIZES[:3] if args.quick else SIZES:
        front, check, codes = measure(modes, n_regions, n_rules)
        shown = ", ".join(f"{c} {n}" for c, n in sorted(codes.items()))
        print(
            f"{modes:>5} {n_regions:>7} {n_rules:>5} {front:>9.3f}s {check:>7.2f}s  {shown}",
            flush=True,
        )


if __name__ == "__main__":
    main()
