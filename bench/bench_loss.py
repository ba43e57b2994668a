"""Detection under message loss: the same campaign runs at several loss levels of the consensus.

    python bench/bench_loss.py [--ruleset rulesets/planet.rules] [--runs N] [--seed S]
                               [--loss 0,0.1,0.2,0.3] [--jobs J]
    python bench/bench_loss.py --scenario scenarios/example1_relay.toml [--seeds K] [--loss ...]

Each level runs the same N random runs of ``rulec campaign`` (the same teams, noise and
culprits: run i of seed S), the consensus of every period through a fault plan that loses each
bundle copy with the level's probability (0: the fault-free consensus). Printed, per level:
manifested and detected misbehaviours, the detection rate, the latency (periods from the first
deviation to the first `misbehaving` verdict by any observer), the runs whose detection came
later than at 0 % loss, the share of judged (observer, target, period) verdicts that are
`uncertain`, false alarms, and the share of bundle copies lost. Nothing is asserted.

With ``--scenario``, one scenario instead, at each loss level with K fault seeds: per pair that
flags a misbehaving target without faults, its detection latency (periods from its first
`misbehaving` verdict without faults to its first with them; a pair that never flags counts as
missed), and the share of `uncertain` verdicts.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import time
from pathlib import Path

from rulec.runtime.faults import FaultPlan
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


def scenario_table(path: str, levels: list[float], seeds: int) -> str:
    """One scenario at several loss levels, ``seeds`` fault seeds each → a Markdown table."""
    from dataclasses import replace

    from rulec.sim.run import simulate
    from rulec.sim.scenario import load_scenario

    scenario, model = load_scenario(path)
    base = simulate(scenario, model)
    flagged = {
        pair: trace.reputation[1]
        for pair, trace in base.monitors.items()
        if trace.reputation[0] == "misbehaving"
    }
    cols = (
        "| loss | runs | pairs flagging without faults | flagged in the same period | later "
        "(mean delay, periods) | never | uncertain verdicts |"
    )
    lines = [
        f"{path}: {base.periods} periods; without faults "
        + ", ".join(f"{o} flags {t} at {k}" for (o, t), k in sorted(flagged.items())),
        "",
        cols,
        "|" + "---|" * (cols.count("|") - 1),
    ]
    period = base.period
    for loss in levels:
        same = later = never = 0
        delays: list[int] = []
        uncertain = judged = 0
        for seed in range(seeds):
            plan = FaultPlan(seed=seed, loss=loss, period=period)
            run = simulate(replace(scenario, faults=plan), model)
            for pair, k in flagged.items():
                _, first = run.reputation(*pair)
                if first is None:
                    never += 1
                elif k is not None and first > k:
                    later += 1
                    delays.append(first - k)
                else:
                    same += 1
            for trace in run.monitors.values():
                judged += sum(v != "unobserved" for v in trace.verdicts)
                uncertain += sum(v == "uncertain" for v in trace.verdicts)
        mean = f"{sum(delays) / len(delays):.1f}" if delays else "-"
        lines.append(
            f"| {100 * loss:.0f} % | {seeds} | {len(flagged)} | {same} | {later} ({mean}) "
            f"| {never} | {100 * uncertain / max(judged, 1):.2f} % |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ruleset", default=str(ROOT / "rulesets" / "planet.rules"))
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--loss", default="0,0.1,0.2,0.3", help="loss levels, comma-separated")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--scenario", default=None, help="one scenario file instead of a campaign")
    ap.add_argument("--seeds", type=int, default=10, help="fault seeds per level (--scenario)")
    args = ap.parse_args()
    levels = [float(x) for x in args.loss.split(",")]
    if not levels or levels[0] != 0.0 or not all(0 <= x <= 1 for x in levels):
        ap.error("--loss: probabilities from 0 to 1, the first 0 (the level compared with)")
    if args.scenario is not None:
        print(scenario_table(args.scenario, levels, args.seeds))
        return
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
