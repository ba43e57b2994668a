"""Mismatch campaigns: the runs of a campaign (:mod:`rulec.sim.campaign`) repeated at growing levels
of one kind of model mismatch (a `[world]` table, LANGUAGE.md §6), and where false alarms start.

    run_mismatch(ruleset, kind, levels, runs, seed, jobs, noise) → MismatchResult
        per level, per run i: campaign.scenario_for(model, ruleset, seed, i)   the same team
                              with the level's WorldPlan (and the noise σ, if given)
                              campaign.simulate_loaded, campaign.summarise_run
    MismatchResult.table()    false alarms, detection, uncertain share, model error per level

Every level runs the same teams, culprits and measurement noise draws (the runs of the campaign
``seed``); only the world's departure from the model grows. The *model error* of an agent in a
period is the distance (the ruleset's, LANGUAGE.md §4.9) of its true path from the model's path in
its mode from its true state (``World.errors``): what a monitor with exact measurements would see.

The accuracy advice compared with: `rulec simulate` warns when the measurement noise alone can
exceed the accuracy (2m > accuracy with m = 3σ√2, the margin of LANGUAGE.md §4.6), and the noise
guarantee (LANGUAGE.md §9) holds while every measured position errs by at most m. The *budget*
θ − m, with θ = max(accuracy − m, m + accuracy / 8) at most the accuracy (accuracy − 2m for
m ≤ 7/16 of the accuracy), is an advice on how large a one-period model error e may be, not a
guarantee: the box search drops a piece of the start box once its spread is at most θ − m, which
is safe when the true path is within m of the measured one, and a model error moves the true
path away from every path the model predicts. The argument carries over to e ≤ θ − m only at
σ = 0, or for laws whose paths translate with their start (so that a start nearby explains the
shifted path); otherwise the campaigns measure where false alarms start, and the budget is what
they are compared with. :func:`predicted_error` gives e for each kind where it has a closed form
(a straight track at speed v over one period T).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from rulec.model import Model
from rulec.sim.campaign import (
    SUBSTEPS,
    RunSummary,
    _load,
    accuracy_of,
    digest_of,
    period_of,
    scenario_for,
    simulate_loaded,
    summarise_run,
)
from rulec.sim.result import FaultRecord
from rulec.sim.world_table import WorldPlan, world_limit

MISMATCH_KINDS = ("lag", "speed_noise", "heading_noise", "wind", "shear", "dropout")
"""The kinds of mismatch a campaign grows, and the unit of their level: lag τ (s), speed noise σ
(pose units / s), heading noise σ (deg), wind along +x (pose units / s), shear (1 / s: the drift
along x grows by that much per unit of y, y from the origin), dropout
(probability that an observer misses a target in a period)."""
UNITS = {
    "lag": "s",
    "speed_noise": "m/s",
    "heading_noise": "deg",
    "wind": "m/s",
    "shear": "1/s",
    "dropout": "",
}


def plan_for(kind: str, level: float, seed: int, step: float | None = None) -> WorldPlan:
    """A kind of mismatch, its level, the seed of a run and its integration step (period /
    substeps; None: unknown) → the run's WorldPlan; ValueError if the level is outside the
    limits of a `[world]` table (:func:`rulec.sim.world_table.world_limit`: a lag shorter
    than the step, a dropout above 1, a heading noise above 180°, ...)."""
    if kind not in MISMATCH_KINDS:
        raise ValueError(f"unknown mismatch `{kind}`; known: {', '.join(MISMATCH_KINDS)}")
    if not (math.isfinite(level) and level >= 0):
        raise ValueError(f"a mismatch level must be a finite number >= 0, not {level:g}")
    key = "heading_noise_deg" if kind == "heading_noise" else kind
    if (why := world_limit(key, level, step)) is not None:
        raise ValueError(f"mismatch {kind}={level:g}: {why}")
    by_kind: dict[str, dict[str, Any]] = {
        "lag": {"lag": level},
        "speed_noise": {"speed_noise": level},
        "heading_noise": {"heading_noise": math.radians(level)},
        "wind": {"wind": (level, 0.0)},
        "shear": {"shear": level},
        "dropout": {"dropout": level},
    }
    return WorldPlan(seed, **by_kind[kind])


def step_of(model: Model) -> float:
    """The integration step (s) of a campaign's runs of the ruleset: its period / substeps."""
    return period_of(model) / SUBSTEPS


def predicted_error(
    kind: str, level: float, period: float, speed: float, distance: str = "aligned"
) -> float | None:
    """The one-period model error of a robot on a straight track at ``speed`` (3σ for the noise
    kinds), by ``distance`` (the ruleset's), where it has a closed form: wind w·T; speed noise
    3σ·T; heading noise 2·v·T·sin(3σ/2) time-aligned (the ends of the two paths), v·T·sin(3σ)
    Hausdorff (the end of a path turned by 3σ from the other path); None for the kinds that move a
    robot only while it turns or accelerates (lag), that depend on where it is (shear) or that
    change no path (dropout)."""
    if kind == "wind":
        return level * period
    if kind == "speed_noise":
        return 3 * level * period
    if kind == "heading_noise":
        turn = 3 * math.radians(level)
        if distance == "hausdorff":
            return speed * period * math.sin(min(turn, math.pi / 2))
        return 2 * speed * period * math.sin(min(turn, math.pi) / 2)
    return None


def budget(accuracy: float, noise: float) -> float:
    """The advised budget of a cooperative robot's one-period model error at measurement noise
    σ: θ − m (module docstring), 0 if the noise alone takes it all. An advice the campaigns are
    compared with, not a guarantee (proven only for σ = 0 or laws that translate with their
    start)."""
    m = 3 * noise * math.sqrt(2)
    theta = min(accuracy, max(accuracy - m, m + accuracy / 8))
    return max(theta - m, 0.0)


@dataclass(frozen=True)
class MismatchRun:
    """One run at one level: the campaign's summary and the cooperative agents' model errors."""

    level: float
    summary: RunSummary
    error_max: float  # the largest model error of a cooperative agent in a period (NaN: none)
    error_p99: float  # its 99th percentile over the cooperative agents' periods
    over: int  # cooperative agent-periods whose model error exceeds the budget


@dataclass(frozen=True)
class Job:
    """What every run of a mismatch campaign shares."""

    ruleset: Path
    seed: int
    kind: str
    noise: float | None  # the measurement noise σ of every run (None: the campaign's draw)
    budget: float | None  # of the model error, when the noise is given
    digest: str = ""  # the sha256 of the ruleset's text (campaign.digest_of); empty: hash the file


def run_one(job: Job, level: float, index: int) -> MismatchRun:
    """Run ``index`` of the campaign at one level of the mismatch → its MismatchRun."""
    model, monitor = _load(job.ruleset, job.digest)
    scenario = scenario_for(model, job.ruleset, job.seed, index, digest=job.digest)
    scenario = replace(
        scenario,
        noise=scenario.noise if job.noise is None else job.noise,
        world=plan_for(job.kind, level, scenario.seed, period_of(model) / scenario.substeps),
        description=f"{scenario.description}; {job.kind} {level:g}",
    )
    faults: list[FaultRecord] = []
    world, snaps, steps = simulate_loaded(scenario, model, monitor, faults=faults)
    summary = summarise_run(index, scenario, world, snaps, steps, faults)
    coop = np.array([not a.behaviour.misbehaving for a in scenario.agents])
    # Without a motion to perturb the world is the model: every model error is 0.
    errors = np.stack(world.errors)[:, coop] if world.errors else np.zeros((len(steps), 1))
    seen = errors[np.isfinite(errors)]
    limit = budget(accuracy_of(model), scenario.noise) if job.budget is None else job.budget
    return MismatchRun(
        level,
        summary,
        float(seen.max()) if seen.size else math.nan,
        float(np.percentile(seen, 99)) if seen.size else math.nan,
        int((seen > limit).sum()),
    )


def _run_block(job: Job, tasks: Sequence[tuple[float, int]]) -> list[MismatchRun]:
    return [run_one(job, level, i) for level, i in tasks]


@dataclass(frozen=True)
class MismatchResult:
    """The runs of a mismatch campaign, by level, and what it was compared with."""

    ruleset: str
    kind: str
    seed: int
    noise: float | None
    accuracy: float
    period: float
    speed: float  # the largest cruise speed of the ruleset's agent types (for predicted_error)
    levels: tuple[float, ...]
    runs: tuple[MismatchRun, ...]
    distance: str = "aligned"  # the ruleset's (for predicted_error)

    def rows(self) -> list[dict[str, Any]]:
        """One row per level: runs, false alarms, detection, uncertain share, model errors."""
        out = []
        for level in self.levels:
            rs = [r for r in self.runs if r.level == level]
            s = [r.summary for r in rs]
            manifested = [x for x in s if x.manifested]
            detected = [x for x in manifested if x.detection is not None]
            verdicts = sum(x.verdicts for x in s)
            errors = np.array([r.error_max for r in rs], dtype=float)
            p99 = np.array([r.error_p99 for r in rs], dtype=float)
            out.append(
                {
                    "level": level,
                    "runs": len(rs),
                    "false_alarm_runs": sum(bool(x.false_alarms) for x in s),
                    "false_alarm_pairs": sum(len(x.false_alarms) for x in s),
                    "manifested": len(manifested),
                    "detected": len(detected),
                    "detection_rate": len(detected) / len(manifested) if manifested else None,
                    "uncertain_share": sum(x.uncertain for x in s) / verdicts if verdicts else 0.0,
                    "error_max": _nanmax(errors),
                    "error_p99": _nanmax(p99),
                    "over_budget": sum(r.over for r in rs),
                    "predicted": self._predicted(level),
                }
            )
        return out

    def _predicted(self, level: float) -> float | None:
        return predicted_error(self.kind, level, self.period, self.speed, self.distance)

    def onset(self) -> float | None:
        """The smallest level with a false alarm (None: none at any level)."""
        hit = [r["level"] for r in self.rows() if r["false_alarm_runs"]]
        return min(hit) if hit else None

    def advised_onset(self) -> float | None:
        """The smallest level whose closed-form model error exceeds the budget (None: no closed
        form, no noise given, or within the budget at every level)."""
        if self.noise is None:
            return None
        limit = budget(self.accuracy, self.noise)
        hit = [
            level
            for level in self.levels
            if (e := self._predicted(level)) is not None and e > limit
        ]
        return min(hit) if hit else None

    def budget_onset(self) -> float | None:
        """The smallest level at which a cooperative robot's measured model error exceeded the
        advised budget in some period."""
        hit = [r["level"] for r in self.rows() if r["over_budget"]]
        return min(hit) if hit else None

    def accuracy_onset(self) -> float | None:
        """The smallest level at which a cooperative robot's measured model error exceeded the
        accuracy in some period."""
        hit = [r["level"] for r in self.rows() if r["error_max"] > self.accuracy]
        return min(hit) if hit else None

    def table(self) -> str:
        """The campaign as a Markdown table with a title and the advice compared."""
        unit = UNITS[self.kind]
        sigma = "the campaign's draws" if self.noise is None else f"{self.noise:g}"
        head = (
            f"mismatch {self.kind} on {self.ruleset}: {len(self.runs) // len(self.levels)} runs a "
            f"level, seed {self.seed}; measurement noise σ {sigma}; accuracy {self.accuracy:g}, "
            f"period {self.period:g} s"
        )
        if self.noise is not None:
            head += (
                f"; advised model-error budget θ − m = {budget(self.accuracy, self.noise):.3g}"
                " (an advice, not a guarantee)"
            )
        level = f"{self.kind} [{unit}]" if unit else self.kind
        cols = (
            f"| {level} | runs | false alarms (runs / pairs) | detected / manifested "
            "| rate | uncertain | model error max (p99) | agent-periods over budget "
            "| closed-form error |"
        )
        lines = [head, "", cols, "|" + "---|" * (cols.count("|") - 1)]
        for r in self.rows():
            rate = "-" if r["detection_rate"] is None else f"{100 * r['detection_rate']:.1f} %"
            pred = "-" if r["predicted"] is None else f"{r['predicted']:.3g}"
            cells = (
                f"{r['level']:g}",
                str(r["runs"]),
                f"{r['false_alarm_runs']} / {r['false_alarm_pairs']}",
                f"{r['detected']} / {r['manifested']}",
                rate,
                f"{100 * r['uncertain_share']:.2f} %",
                f"{r['error_max']:.3g} ({r['error_p99']:.3g})",
                str(r["over_budget"]),
                pred,
            )
            lines.append("| " + " | ".join(cells) + " |")
        onset, advised = self.onset(), self.advised_onset()
        over, beyond = self.budget_onset(), self.accuracy_onset()
        lines.append("")
        lines.append(
            "(at a level with false alarms, a culprit may be flagged for the mismatch rather than "
            "for its misbehaviour: the detection rate there overstates detection)"
        )
        lines.append(
            "false alarms start at "
            + ("no level tried" if onset is None else f"{self.kind} {onset:g} {unit}".rstrip())
            + "; the accuracy advice (closed-form error > budget) at "
            + ("no level tried" if advised is None else f"{advised:g} {unit}".rstrip())
            + "; the measured model error exceeds the budget from "
            + ("no level tried" if over is None else f"{over:g} {unit}".rstrip())
            + " and the accuracy from "
            + ("no level tried" if beyond is None else f"{beyond:g} {unit}".rstrip())
        )
        return "\n".join(lines)


def _nanmax(a: Any) -> float:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else math.nan


def cruise_speed(model: Model) -> float:
    """The largest `v_cruise` (or `v`) of the ruleset's agent types (0 if it has none)."""
    speeds = [
        float(vals.get("v_cruise", vals.get("v", 0.0)))
        for t in model.agents
        for vals in [model.values(t)]
    ]
    return max(speeds, default=0.0)


def run_mismatch(
    ruleset: str | Path,
    kind: str,
    levels: Sequence[float],
    runs: int,
    seed: int = 0,
    jobs: int | None = None,
    noise: float | None = None,
) -> MismatchResult:
    """A ruleset, a kind of mismatch, its levels and the runs a level → the MismatchResult (the
    same for any ``jobs``, default os.cpu_count(); 1 runs in this process). ``noise``: the
    measurement noise σ of every run (None: the campaign's random levels)."""
    path = Path(ruleset).resolve()
    digest = digest_of(path)
    model, _ = _load(path, digest)
    for level in levels:
        plan_for(kind, level, 0, step_of(model))  # raises on an unknown kind or a bad level
    if noise is not None and not (math.isfinite(noise) and noise >= 0):
        raise ValueError(f"the noise σ must be a finite number >= 0, not {noise:g}")
    acc = accuracy_of(model)
    job = Job(path, seed, kind, noise, None if noise is None else budget(acc, noise), digest)
    tasks = [(float(level), i) for level in levels for i in range(runs)]
    jobs = max(1, jobs or os.cpu_count() or 1)
    if jobs == 1 or len(tasks) <= 1:
        done = _run_block(job, tasks)
    else:
        blocks = [tasks[lo : lo + 4] for lo in range(0, len(tasks), 4)]
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            done = [r for b in pool.map(_run_block, [job] * len(blocks), blocks) for r in b]
    return MismatchResult(
        model.name,
        kind,
        seed,
        noise,
        acc,
        period_of(model),
        cruise_speed(model),
        tuple(float(x) for x in levels),
        tuple(done),
        model.distance,
    )
