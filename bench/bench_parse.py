"""Benchmark of the front end on large inputs: parse and analysis time against the file size.

Prints a table; asserts nothing about time. Run: ``python bench/bench_parse.py [--quick]``.

Three shapes of input: many small declarations (the parser's steady cost per token), the same with
a syntax error at the end (then every declaration is parsed again on its own, to report each broken
one), and a flat expression of many terms (`a or a or ...`, refused as too deep as soon as the
parser has built 200 levels of it, whatever its length).

Measured on the shared 2-core machine under a load of about 5 (so several times slower than alone):
small declarations cost about 30 µs a byte (120 µs a token), parse and analysis: 60 KB in 1.1 s,
246 KB in 7.0 s, 968 KB in 30 s (41 s with one broken declaration, which re-parses every
declaration alone). The time is lark's LALR parser itself (its shift/reduce loop and tree
callbacks, ten reductions per operand through the precedence levels; keeping source positions is
about half of it), linear in the size; the analysis is a few percent of it. A flat `1 + 1 + ...`
of 200,000 terms (960 KB) is refused in 0.18 s; before the parser refused it while building the
tree it took 22 s.
"""

from __future__ import annotations

import argparse
import time

from rulec.pipeline import front_end_text
from rulec.syntax.parser import MAX_BYTES

HEADER = """ruleset big
param v = 10, r = 100
period 1.0
accuracy 2.0
state x, y
input u in {0, 1}
pose x, y heading 0
dynamics {
  der x = v * u
  der y = 0
}
region near = disc(radius r)
mode Idle initial { u = 0 }
"""


def declarations(n: int) -> str:
    return HEADER + "".join(f"event e{i} = near or x > {i}\n" for i in range(n))


def shapes(n: int) -> dict[str, str]:
    return {
        "declarations": declarations(n),
        "declarations, one broken": declarations(n) + "event broken = (near\n",
        "flat `or`": HEADER + "event e = " + " or ".join(["near"] * (8 * n)) + "\n",
        "flat `+`": HEADER + "param p = " + " + ".join(["1"] * (8 * n)) + "\n",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only")
    args = ap.parse_args()
    sizes = [500, 2000] if args.quick else [500, 2000, 8000, 30000]
    print(f"size cap: {MAX_BYTES} bytes")
    print(f"{'input':<26} {'bytes':>9} {'seconds':>8}  first diagnostic")
    for n in sizes:
        for name, text in shapes(n).items():
            start = time.perf_counter()
            fe = front_end_text(text, "big.rules")
            took = time.perf_counter() - start
            first = fe.diagnostics[0].message if fe.diagnostics else "-"
            print(f"{name:<26} {len(text.encode()):>9} {took:>8.2f}  {first[:60]}")


if __name__ == "__main__":
    main()
