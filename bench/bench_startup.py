"""Start-up benchmark: wall and CPU time of a whole ``rulec`` command, interpreter start included.

    python bench/bench_startup.py [--runs 10] [--cold] [--imports] [-- COMMAND ARGS...]

Runs ``python -m rulec COMMAND ARGS`` (default ``check rulesets/example1.rules``) ``--runs``
times, one process each, and prints the minimum and median of the wall time and of the process's
CPU time (user + system: less inflated than the wall time on a machine shared with other work),
then the same for ``python -c pass`` (the interpreter alone). ``--cold``: every run with an empty
cache folder (``$RULEC_CACHE``: the parser's tables analysed and the monitor package generated
afresh), as a first run after an installation or an upgrade. ``--imports``: the modules that took
longest to import in one more run (``python -X importtime``, cumulative, the top level only).
Whether Python writes bytecode (``$PYTHONDONTWRITEBYTECODE``) changes the figures: without
bytecode, every module of rulec is compiled again on every run. No figure is asserted.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ["check", "rulesets/example1.rules"]


def timed(command: list[str], runs: int, cold: bool) -> tuple[list[float], list[float]]:
    """A command → its wall and CPU seconds in each of ``runs`` processes."""
    python_path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    walls, cpus = [], []
    for _ in range(runs):
        with tempfile.TemporaryDirectory(prefix="bench-startup-") as cache:
            env = {**os.environ, "PYTHONPATH": python_path}
            if cold:
                env["RULEC_CACHE"] = cache
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, check=False)
            walls.append(time.perf_counter() - t0)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return walls, cpus


def line(name: str, walls: list[float], cpus: list[float]) -> str:
    """Seconds of some runs → one line of minima and medians, in ms."""
    w, c = (
        (1e3 * min(walls), 1e3 * statistics.median(walls)),
        (1e3 * min(cpus), 1e3 * statistics.median(cpus)),
    )
    return (
        f"{name:<40} wall min {w[0]:6.0f} ms, median {w[1]:6.0f} ms;  "
        f"CPU min {c[0]:6.0f} ms, median {c[1]:6.0f} ms  ({len(walls)} runs)"
    )


def imports(command: list[str], top: int = 12) -> list[str]:
    """One run under ``-X importtime`` → the ``top`` slowest top-level imports (cumulative)."""
    run = subprocess.run(
        [sys.executable, "-X", "importtime", *command[1:]],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    rows = []
    for text in run.stderr.splitlines():
        parts = text.split("|")
        if len(parts) == 3 and parts[2].startswith(" ") and not parts[2].startswith("  "):
            try:
                rows.append((int(parts[1]), parts[2].strip()))
            except ValueError:
                continue
    rows.sort(reverse=True)
    return [f"    {name:<40} {us / 1e3:7.1f} ms" for us, name in rows[:top]]


def main(argv: list[str] | None = None) -> None:
    """Parse the options, time the command and the bare interpreter, print the figures."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=10, help="processes per command (default 10)")
    p.add_argument("--cold", action="store_true", help="an empty cache folder for every run")
    p.add_argument("--imports", action="store_true", help="the slowest imports of one run")
    p.add_argument("command", nargs="*", help="the rulec command (default: check example1)")
    args = p.parse_args(argv)
    command = [sys.executable, "-m", "rulec", *(args.command or DEFAULT)]
    bytecode = "no bytecode written" if sys.flags.dont_write_bytecode else "bytecode written"
    print(f"rulec {' '.join(args.command or DEFAULT)} ({bytecode}{', cold' if args.cold else ''})")
    print(line("rulec " + " ".join(args.command or DEFAULT), *timed(command, args.runs, args.cold)))
    print(line("python -c pass", *timed([sys.executable, "-c", "pass"], args.runs, False)))
    if args.imports:
        print("slowest imports (cumulative, one run):")
        print("\n".join(imports(command)))


if __name__ == "__main__":
    main()
