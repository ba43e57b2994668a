"""Simulate: scenario file → :class:`~rulec.sim.result.RunResult`, the stages in order.

    load_scenario → load_monitor → World (truth) ┐
                                                 ├─ every period: world.step → comm graph →
                                                 └─ monitors.step (sensing, lower approximation,
                                                    consensus, prediction, verification, verdicts)

A run is reproducible from its seed: one ``numpy.random.Generator`` feeds all the noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rulec.diagnostics import Diagnostic, Span
from rulec.model import Model
from rulec.runtime.verify import VERDICTS
from rulec.sim.comm import links
from rulec.sim.monitors import Monitors, PeriodVerdicts, monitors_for
from rulec.sim.result import (
    ConsensusRecord,
    FaultRecord,
    MonitorTrace,
    ResilienceRecord,
    RunResult,
)
from rulec.sim.scenario import MAX_COORDINATE, Scenario, ScenarioError, load_scenario
from rulec.sim.world import Snapshot, World


@dataclass
class Options:
    """How much a run records: everything for a report, little for a benchmark or a campaign;
    ``window``, ``distance`` and ``integration``: the monitors' (None: the ruleset's,
    LANGUAGE.md §4.9, §4.4)."""

    keep_predictions: bool = True
    record_bounds: bool = True
    log: bool = True
    window: int | None = None
    distance: str | None = None
    integration: str | None = None


@dataclass(frozen=True)
class ScenarioRun:
    """A scenario run for a report: its result, the unmet expectations, whether it states any."""

    result: RunResult
    problems: list[str]
    expected: bool
    out: Path

    @property
    def summary(self) -> str:
        return summarise(self.result, self.problems, self.out, self.expected)


def run_scenario(
    path: str | Path,
    out: Path,
    warn: Callable[[Any, dict[str, str]], None] | None = None,
    claims: str | None = None,
) -> tuple[str, list[str]]:
    """A scenario file → its report in ``out``; (a text summary, the unmet expectations).

    ``warn`` receives the scenario's warnings (diagnostics) and its sources before the run;
    ``claims`` replaces the scenario's kind of consensus (``signed``, ``unsigned``, ``off``).
    """
    run = execute_scenario(path, out, warn, claims=claims)
    return run.summary, run.problems


def execute_scenario(
    path: str | Path,
    out: Path,
    warn: Callable[[Any, dict[str, str]], None] | None = None,
    progress: Callable[[int, int], None] | None = None,
    claims: str | None = None,
    window: int | None = None,
    distance: str | None = None,
    integration: str | None = None,
) -> ScenarioRun:
    """A scenario file → its report in ``out`` and the :class:`ScenarioRun`; ``progress(k, n)``
    is called after each of the n periods; ``claims`` replaces the scenario's kind of consensus
    (``rulec simulate --resilience``); ``window``, ``distance`` and ``integration`` the
    monitors' (``rulec simulate --window``, ``--distance``, ``--integration``; None: the
    ruleset's)."""
    from dataclasses import replace

    from rulec.report import write_report
    from rulec.sim.expect import check_expectations
    from rulec.sim.liar_table import with_claims

    scenario, model = load_scenario(path)
    if claims is not None:
        scenario = replace(scenario, resilience=with_claims(scenario.resilience, claims))
    if warn is not None and scenario.warnings:
        warn(scenario.warnings, {scenario.file: Path(scenario.file).read_text(encoding="utf-8")})
    options = Options(window=window, distance=distance, integration=integration)
    result = simulate(scenario, model, options, progress=progress)
    write_report(result, out, _accuracy(model))
    problems = check_expectations(scenario.expect, result)
    return ScenarioRun(result, problems, bool(scenario.expect), out)


def _accuracy(model: Model) -> float:
    from rulec.model.evaluate import Env, evaluate

    return float(evaluate(model.accuracy, Env(model.values())))


def summarise(result: RunResult, problems: list[str], out: Path, expected: bool = True) -> str:
    """The verdict matrix and the expectations as text (``expected``: the scenario states some;
    if not, the text says "no expectations" rather than that they are met)."""
    names = result.names
    rows = [["observer \\ target", *names]]
    flagged: dict[tuple[str, int], list[str]] = {}
    for o in names:
        cells = [o]
        for t in names:
            rep, first = result.reputation(o, t) if o != t else ("-", None)
            if first is not None:
                flagged.setdefault((t, first), []).append(o)
            cells.append(rep)
        rows.append(cells)
    lines = [
        f"{result.scenario_file}: {result.periods} periods of {result.period:g} s, "
        f"{len(names)} agents ({', '.join(sorted(result.misbehaving)) or 'none'} "
        "misbehaving)",
        *table(rows),
    ]
    order = {n: i for i, n in enumerate(names)}
    for (t, first), by in sorted(flagged.items(), key=lambda f: (order[f[0][0]], f[0][1])):
        when = f"period {first} ({first * result.period:g} s)"
        lines.append(f"{t} flagged misbehaving from {when} by {', '.join(by)}")
    if result.faults is not None:
        lines.append(fault_summary(result.faults, names, result.period))
    if result.resilience is not None:
        lines.append(resilience_summary(result.resilience))
    if problems:
        lines += ["expectations NOT met:", *(f"  - {p}" for p in problems)]
    else:
        lines.append("expectations met" if expected else "no expectations")
    lines.append(f"report: {out / 'report.html'}")
    return "\n".join(lines)


def fault_summary(
    faults: tuple[FaultRecord, ...], names: tuple[str, ...], period: float | None = None
) -> str:
    """A run's fault records → one line: the bundle copies sent, lost, delivered late and too
    late, and the periods each crashed robot was down."""
    total = {k: sum(f.counts.get(k, 0) for f in faults) for k in ("sent", "lost", "delayed")}
    late = sum(f.counts.get("late", 0) for f in faults)
    down = [
        f"{n} {len(ks)} period{'s' if len(ks) != 1 else ''} from period {ks[0]}"
        + ("" if period is None else f" ({ks[0] * period:g} s)")
        for n in names
        if (ks := [f.period for f in faults if n in f.down])
    ]
    return (
        f"faults: {total['sent']} bundle copies sent, {total['lost']} lost, "
        f"{total['delayed']} delivered late, {late} too late for their period; down: "
        + (", ".join(down) or "none")
    )


def resilience_summary(records: tuple[ResilienceRecord, ...]) -> str:
    """A run's resilience records → one line: the consensus, the liars, what was refused and
    the alarms raised (who about whom)."""
    from rulec.sim.result import resilience_totals

    t = resilience_totals(records)
    how = {"signed": "signed claims", "unsigned": "unsigned reports", "off": "plain eq. (8)"}
    head = f"resilience: {how[t['claims']]}, f = {t['f']}"
    liars = ", ".join(t["liars"]) or "none"
    refused = sum(t["refused"].values())
    reasons = ", ".join(f"{c} {n}" for c, n in t["refused"].items())
    alarms = sum(t["alarms"].values())
    said = "; ".join(
        f"{a['robot']}: {a['kind']} about {a['target']}"
        + (f" ×{a['count']}" if a["count"] > 1 else "")
        for a in t["alarms_by"]
    )
    return (
        f"{head}; liars: {liars} ({t['lies']} copies lied, {t['withheld']} withheld); "
        f"refused {refused}"
        + (f" ({reasons})" if reasons else "")
        + f"; alarms {alarms}"
        + (f" ({said})" if said else "")
    )


def table(rows: list[list[str]], gap: int = 2) -> list[str]:
    """Rows of cells → lines in which every column starts at one offset: each column as wide
    as its widest cell, then ``gap`` spaces (trailing spaces dropped)."""
    widths = [max(len(r[j]) for r in rows if j < len(r)) for j in range(max(map(len, rows)))]
    return [
        "".join(c.ljust(w + gap) for c, w in zip(r, widths, strict=False)).rstrip() for r in rows
    ]


def simulate_file(path: str | Path, options: Options | None = None) -> RunResult:
    """A scenario file → the result of running it."""
    scenario, model = load_scenario(path)
    return simulate(scenario, model, options)


def simulate(
    scenario: Scenario,
    model: Model,
    options: Options | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RunResult:
    """A loaded scenario and its Model → RunResult."""
    from rulec.api import load_monitor

    opts = options or Options()
    monitor = load_monitor(scenario.ruleset)
    world = World(scenario, model, monitor)
    monitors = monitors_for(
        world,
        monitor,
        opts.keep_predictions,
        opts.record_bounds,
        window=opts.window,
        distance=opts.distance,
        integration=opts.integration,
    )
    periods = max(1, math.floor(scenario.duration / world.period + 1e-9))
    snaps, steps = run_periods(scenario, world, monitors, periods, progress)
    faults = tuple(monitors.fault_log) if scenario.faults is not None else None
    lying = scenario.resilience is not None or scenario.liars is not None
    resilience = tuple(monitors.resilience_log) if lying else None
    return _result(scenario, model, monitor, world, snaps, steps, opts, faults, resilience)


def run_periods(
    scenario: Scenario,
    world: World,
    monitors: Monitors,
    periods: int,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[list[Snapshot], list[PeriodVerdicts]]:
    """The world and its monitors → each period's snapshot and verdicts, periods 0 .. periods − 1,
    the noise drawn from the scenario's seed. The links of a period are those of the positions at
    its start (:func:`rulec.sim.comm.links`: by range on the spatial grid, no N × N matrix, or the
    scenario's pairs)."""
    rng = np.random.default_rng(scenario.seed)
    start = world.monitor.core.pose_in_mode(world.mode, world.state, world.P)[:, None, :2]
    check_bounded(scenario, start, -1)
    snaps: list[Snapshot] = []
    steps: list[PeriodVerdicts] = []
    for k in range(periods):
        snap = world.step(k)
        check_bounded(scenario, snap.positions, k)
        now = links(scenario.names, snap.pose[:, :2], scenario.comm_range, scenario.links)
        steps.append(monitors.step(snap, now, rng))
        snaps.append(snap)
        if progress is not None:
            progress(k + 1, periods)
    return snaps, steps


def check_bounded(scenario: Scenario, positions: Any, k: int) -> None:
    """Positions (N, S, 2) of the agents in period k (-1: at the start) → nothing, or a
    ScenarioError naming the first agent that is not finite or farther than MAX_COORDINATE."""
    with np.errstate(all="ignore"):
        far = np.abs(np.nan_to_num(positions, nan=np.inf)).max(axis=(1, 2), initial=0.0)
    bad = np.nonzero(far > MAX_COORDINATE)[0]
    if bad.size == 0:
        return
    agent = scenario.agents[int(bad[0])]
    when = "at the start" if k < 0 else f"in period {k}"
    worst = "not finite" if not np.isfinite(far[bad[0]]) else f"{far[bad[0]]:.3g} from the origin"
    message = (
        f"agent `{agent.name}` leaves the simulated world {when}: its position is {worst}; "
        f"positions are simulated up to {MAX_COORDINATE:g} from the origin"
    )
    span = Span(scenario.file, agent.line, 1, agent.line, 2)
    hint = "check its `state` and `params` against the ruleset's dynamics"
    try:
        sources = {scenario.file: Path(scenario.file).read_text(encoding="utf-8")}
    except (OSError, UnicodeDecodeError):
        sources = {}
    raise ScenarioError([Diagnostic("scenario", "error", message, span, hint)], sources)


def _result(
    scenario: Scenario,
    model: Model,
    monitor: Any,
    world: World,
    snaps: list[Snapshot],
    steps: list[PeriodVerdicts],
    opts: Options,
    faults: tuple[FaultRecord, ...] | None = None,
    resilience: tuple[ResilienceRecord, ...] | None = None,
) -> RunResult:
    names = scenario.names
    positions = np.concatenate(
        [snaps[0].positions[:, :1]] + [s.positions[:, 1:] for s in snaps], axis=1
    ).transpose(1, 0, 2)
    modes = np.stack([s.mode for s in snaps])
    values = [{**model.values(a.type), **a.params} for a in scenario.agents]
    goals = tuple(_goal(v) for v in values)
    consensus = tuple(
        ConsensusRecord(k, names[h], r, d, o)
        for k, st in enumerate(steps)
        for h, (r, d, o) in sorted(st.rounds.items())
    )
    log = (
        tuple(
            _log_record(
                k,
                s,
                st,
                names,
                monitor,
                None if faults is None else faults[k],
                None if resilience is None else resilience[k],
            )
            for k, (s, st) in enumerate(zip(snaps, steps, strict=True))
        )
        if opts.log
        else ()
    )
    return RunResult(
        scenario_file=scenario.file,
        ruleset_name=model.name,
        ruleset_file=model.file,
        period=world.period,
        substeps=scenario.substeps,
        names=names,
        types=tuple(a.type for a in scenario.agents),
        mode_names=tuple(monitor.core.MODES),
        misbehaving=frozenset(a.name for a in scenario.agents if a.behaviour.misbehaving),
        positions=positions,
        modes=modes,
        goals=goals,
        monitors=_traces(steps, names, len(monitor.core.MODES), scenario.substeps),
        consensus=consensus,
        log=log,
        description=scenario.description,
        region_names=tuple(str(r) for r in monitor.core.REGIONS),
        rules_modes=np.stack([s.rules_mode for s in snaps]),
        subevents=np.stack([s.subevents for s in snaps]).astype(bool),
        accuracy=tuple(
            float(a) for a in np.broadcast_to(monitor.core.accuracy(world.P), len(names))
        ),
        warnings=tuple(_warning_text(w) for w in scenario.warnings),
        faults=faults,
        resilience=resilience,
    )


def _warning_text(d: Diagnostic) -> str:
    """A scenario's warning → one line: where, what, and the hint."""
    where = "" if d.span is None else f"{d.span.file}:{d.span.line}:{d.span.column}: "
    hint = f" ({d.hint})" if d.hint else ""
    return f"{where}{d.message}{hint}"


def _goal(values: dict[str, float]) -> tuple[float, float] | None:
    """An agent's waypoint (`gx`, `gy`) to draw, if it has one within the simulated world."""
    goal = (values.get("gx", math.nan), values.get("gy", math.nan))
    return goal if all(abs(g) <= MAX_COORDINATE for g in goal) else None


_EXTRA = ("agreed", "known", "own", "own_exact", "forced", "resolved")
"""What a MonitorTrace records of PeriodVerdicts beyond the verdicts and paths, when given."""
_BY_REGION = ("agreed", "known", "own", "own_exact")


def _traces(
    steps: list[PeriodVerdicts], names: tuple[str, ...], nm: int, substeps: int
) -> dict[tuple[str, str], MonitorTrace]:
    """Per (observer, target) pair, its verdict and evidence in every period."""
    pairs = sorted(
        {(int(o), int(t)) for st in steps for o, t in zip(st.observer, st.target, strict=True)}
    )
    K = len(steps)
    nr = steps[0].agreed.shape[1] if steps else 0
    out: dict[tuple[str, str], MonitorTrace] = {}
    for o, t in pairs:
        verdicts = ["unobserved"] * K
        alone = ["unobserved"] * K
        cand = np.zeros((K, nm), dtype=bool)
        dist = np.full((K, nm), np.nan)
        decided = np.zeros(K, dtype=bool)
        pred = np.full((K, nm, substeps + 1, 2), np.nan)
        meas = np.full((K, substeps + 1, 2), np.nan)
        extra = {f: np.zeros((K, nr if f in _BY_REGION else nm), dtype=bool) for f in _EXTRA}
        missing: set[str] = set()
        for k, st in enumerate(steps):
            rows = np.nonzero((st.observer == o) & (st.target == t))[0]
            if rows.size == 0:
                continue
            r = int(rows[0])
            verdicts[k] = VERDICTS[int(st.verdict[r])]
            alone[k] = VERDICTS[int(st.alone[r])]
            cand[k] = st.candidates[r]
            dist[k] = np.where(st.candidates[r], st.distances[r], np.nan)
            decided[k] = st.verdict[r] != st.alone[r]
            if st.predicted is not None:
                pred[k] = np.where(st.candidates[r][:, None, None], st.predicted[r], np.nan)
            meas[k] = st.measured[r]
            for f, a in extra.items():
                value = getattr(st, f)
                if value is None:
                    missing.add(f)
                else:
                    a[k] = value[r]
        out[(names[o], names[t])] = MonitorTrace(
            names[o],
            names[t],
            tuple(verdicts),
            cand,
            dist,
            decided,
            pred,
            meas,
            tuple(alone),
            **{f: None if f in missing else a for f, a in extra.items()},
        )
    return out


def _log_record(
    k: int,
    snap: Snapshot,
    st: PeriodVerdicts,
    names: tuple[str, ...],
    monitor: Any,
    faults: FaultRecord | None = None,
    resilience: ResilienceRecord | None = None,
) -> dict[str, Any]:
    core = monitor.core
    regions = core.REGIONS
    mon: list[dict[str, Any]] = []
    for r in range(st.observer.size):
        cand = [core.MODES[m] for m in np.nonzero(st.candidates[r])[0]]
        mon.append(
            {
                "observer": names[int(st.observer[r])],
                "target": names[int(st.target[r])],
                "agreed": {
                    regions[j]: (bool(st.agreed[r, j]) if st.known[r, j] else None)
                    for j in range(len(regions))
                },
                "candidates": cand,
                "distances": {
                    core.MODES[m]: float(st.distances[r, m])
                    for m in np.nonzero(st.candidates[r])[0]
                },
                "verdict": VERDICTS[int(st.verdict[r])],
                "verdict_alone": VERDICTS[int(st.alone[r])],
            }
        )
        if faults is not None:
            mon[-1]["decided_round"] = int(faults.decided[r])
    record = {
        "period": k,
        "modes": {n: core.MODES[int(m)] for n, m in zip(names, snap.mode, strict=True)},
        "rules_chose": {n: core.MODES[int(m)] for n, m in zip(names, snap.rules_mode, strict=True)},
        "subevents": {
            n: [regions[j] for j in np.nonzero(snap.subevents[i])[0]] for i, n in enumerate(names)
        },
        "consensus": {
            names[h]: {"rounds": r, "diameter": d, "optimal": o}
            for h, (r, d, o) in sorted(st.rounds.items())
        },
        "monitors": mon,
    }
    if faults is not None:
        record["faults"] = {"down": list(faults.down), **faults.counts, "dropped": faults.dropped}
    if resilience is not None:
        record["resilience"] = {
            "claims": resilience.claims,
            "f": resilience.f,
            "liars": list(resilience.liars),
            **resilience.sent,
            "refused": dict(resilience.refused),
            "alarms": [
                {
                    "kind": kind,
                    "robot": robot,
                    "target": target,
                    "subevent": sub,
                    "signers": list(signers),
                }
                for kind, robot, target, sub, signers in resilience.alarms
            ],
            "excluded": {r: list(s) for r, s in resilience.excluded.items()},
        }
    return record
