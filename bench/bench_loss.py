"""Detection under message loss: the same campaign runs at several loss levels of the consensus.

    python bench/bench_loss.py [--ruleset rulesets/planet.rules] [--runs N] [--seed S]
                               [--loss 0,0.1,0.2,0.3] [--jobs J]

Each level runs the same N random runs of ``rulec campaign`` (the same teams, noise and
culprits: run i of seed S), the consensus of every period through a fault plan that loses each
bundle copy with the level's probability (0: the fault-free consensus). Printed, per level:
manifested and detected misbehaviours, the detection rate, the latency (periods from the first
deviation to the first `misbehaving` verdict by any observer), the runs whose detection came
later than at 0 % loss, the share of judged (observer, target, period) verdicts that are
`uncertain`, false alarms, and the share of bundle copies lost. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import time
from pathlib import Path

from rulec.sim.campaign import CampaignResult, aggregate, run_campaign

ROOT = Path(__file__).resolve().parent.parent


def table(results: list[CampaignResult]) -> str:
    """Campaigns of the same runs at several loss levels → a Markdown table."""
    base = {r.index: r for r in results[0].runs}
    cols = (
        "| loss | runs | manifested | detected | rate | latency mean / median / max "
        "| detected later than at 0 % | not detected that were | uncertain verdicts "
        "| false alarms (runs / pairs) | bundle copies lost |"
    )
    lines = [cols, "|" + "---|" * (cols.count("|") - 1)]
    for c in results:
        row = aggregate("all", list(c.runs))
        lat = (
            "-"
            if row["latency_mean"] is None
            else f"{row['latency_mean']:.2f} / {row['latency_median']:g} / {row['latency_max']}"
        )
        rate = "-" if row["detection_rate"] is None else f"{100 * row['detection_rate']:.1f} %"
        later = missed = 0
        for r in c.runs:
            b = base[r.index]
            if b.latency is not None and r.latency is not None and r.latency > b.latency:
                later += 1
            if b.detection is not None and r.detection is None:
                missed += 1
        uncertain = sum(r.uncertain for r in c.runs)
        verdicts = sum(r.verdicts for r in c.runs)
        sent = sum(r.copies[0] for r in c.runs)
        lost = sum(r.copies[1] for r in c.runs)
        lost_share = f"{100 * lost / sent:.1f} % of {sent}" if sent else "-"
        loss = c.runs[0].loss if c.runs else 0.0
        lines.append(
            f"| {100 * loss:.0f} % | {len(c.runs)} | {row['manifested']} | {row['detected']} "
            f"| {rate} | {lat} | {later} | {missed} "
            f"| {100 * uncertain / max(verdicts, 1):.2f} % ({uncertain} of {verdicts}) "
            f"| {row['false_alarm_runs']} / {row['false_alarm_pairs']} | {lost_share} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ruleset", default=str(ROOT / "rulesets" / "planet.rules"))
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--loss", default="0,0.1,0.2,0.3", help="loss levels, comma-separated")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    levels = [float(x) for x in args.loss.split(",")]
    if not levels or levels[0] != 0.0 or not all(0 <= x <= 1 for x in levels):
        ap.error("--loss: probabilities from 0 to 1, the first 0 (the level compared with)")
    results = []
    t0 = time.perf_counter()
    for loss in levels:
        t = time.perf_counter()
        results.append(run_campaign(args.ruleset, args.runs, args.seed, args.jobs, loss=loss))
        print(f"loss {loss:g}: {time.perf_counter() - t:.0f} s", flush=True)
    wall = time.perf_counter() - t0
    name = results[0].ruleset
    print(
        f"\nloss campaign {name}: {args.runs} runs per level, seed {args.seed}, "
        f"{args.jobs} jobs, {wall:.0f} s wall"
    )
    print(table(results))


if __name__ == "__main__":
    main()
