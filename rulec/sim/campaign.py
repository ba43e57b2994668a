"""Campaigns: a ruleset and a number of runs → many random scenarios, simulated on all cores, and
what the monitors achieved over them (false alarms, detection rate and latency, consensus).

    run_campaign(ruleset, runs, seed, jobs) → CampaignResult
        run i: scenario_for(model, ruleset, seed, i)   random team, geometry, noise, culprit
               simulate_loaded(...)                     the pipeline of rulec.sim.run.simulate
               summarise_run(...)                       → RunSummary (small, picklable)
    CampaignResult.table() / .write(out)                text table, campaign.json, PNG plots

Every run's scenario and noise come from ``numpy.random.default_rng([seed, i])``, so a campaign
is reproducible and its results do not depend on the number of worker processes. Each worker
loads the ruleset's model and monitor once.

Scenarios are built per ruleset by a generator (:data:`GENERATORS`): for ``planet`` 3–6 UAVs of
random types whose routes meet head-on, crossing or overtaking; for ``example1`` 2–3 aircraft on
nominal tracks that meet head-on or crossing. One robot misbehaves (``stuck``, ``force``,
``swap``, ``delay`` or ``bias``, LANGUAGE.md §6) or none does; the sensing noise σ takes one of
five levels from 0 to accuracy/10 (its 3σ√2 margin is then 0.42·accuracy; ``noise_max`` changes
the top level). :func:`swarm` builds the large teams of the scale benchmark.

Definitions used in the table:

- *false alarm*: an observer ends with the reputation `misbehaving` for a cooperative robot;
- *manifested*: the culprit's mode differed from the rules' choice in some period, or its heading
  bias was active; the *deviation* is the first such period;
- *detected*: some observer judged the culprit `misbehaving` in a period ≥ the deviation;
  *latency* = that period − the deviation (0: caught in the period it deviated); a `misbehaving`
  verdict on the culprit before its deviation is *premature* (it still behaved);
- *detectable*: the culprit's explainable deviation over the monitors' window (every mode sequence
  the rules allow given what an observer knew, :mod:`rulec.sim.detectable`) exceeds the accuracy
  plus twice the noise margin: the denominator of the detection rate that a sound monitor can meet;
- *consensus-decided*: a verdict that differs from the one the observer reaches on its own
  knowledge alone (``MonitorTrace.consensus_decided``).

With ``loss`` > 0 every run's consensus goes through a :class:`~rulec.runtime.faults.FaultPlan`
that loses each bundle copy with that probability (seeded by the run's noise seed, so that the
same run at another loss level has the same team, noise and culprit): ``bench/bench_loss.py``
compares detection and `uncertain` verdicts across loss levels.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.model import Model
from rulec.model.ir import MAX_WINDOW
from rulec.progress import Progress
from rulec.runtime.faults import FaultPlan
from rulec.runtime.monitor import INTEGRATIONS, controlled_scheme, integration_in
from rulec.runtime.motion import integrate_by_mode, positions_by_mode
from rulec.runtime.verify import DISTANCES, MISBEHAVING, UNCERTAIN, VERDICTS, distance_in
from rulec.sim.comm import Links, links
from rulec.sim.detectable import culprit_run, explained, threshold
from rulec.sim.generate import DEFAULT_LAYOUT, Draft, Layout, Profile, draft
from rulec.sim.monitors import PeriodVerdicts, monitors_for, step_together
from rulec.sim.result import FaultRecord
from rulec.sim.run import Options
from rulec.sim.scenario import AgentSpec, Behaviour, Scenario
from rulec.sim.world import Snapshot, World

KINDS = ("none", "stuck", "force", "swap", "delay", "bias")
ONE_MODE = ("none", "delay", "bias")  # the behaviours of a ruleset of one mode
NOISE_LEVELS = (0.0, 0.25, 0.5, 0.75, 1.0)  # × the largest noise σ (default accuracy / 10)
FAST = Options(keep_predictions=False, record_bounds=False, log=False)
BLOCK = 4  # runs per task sent to a worker
SUBSTEPS = 20  # integration steps a period of every run
Rng = np.random.Generator


# --- scenario generators ----------------------------------------------------------------------


Track = tuple[float, tuple[float, float]]  # heading (rad), start (x, y)


def _ahead(p: tuple[float, float], heading: float, d: float) -> tuple[float, float]:
    """A point, a heading (rad) and a distance → the point that far ahead."""
    return p[0] + d * math.cos(heading), p[1] + d * math.sin(heading)


def _tracks(
    rng: Rng, speeds: Sequence[float], geometry: str, t_conflict: float, spacing: float
) -> list[Track]:
    """Straight tracks through a common area, one per speed: the first two meet in ``geometry``
    at about t_conflict (head-on, crossing at 60–120 deg, or overtaking: same heading, the second
    starting 10–25 s of closing speed behind the alert radius ``spacing / 2``); the others pass
    near the area at about the same time, with any heading, starting ``spacing`` from the rest."""
    centre = (float(rng.uniform(-500, 500)), float(rng.uniform(-500, 500)))
    ref = float(rng.uniform(-math.pi, math.pi))
    turn = {"head-on": math.pi, "overtaking": 0.0}.get(
        geometry, float(rng.choice((-1, 1)) * rng.uniform(math.radians(60), math.radians(120)))
    )
    tracks = []
    for i in range(2):
        run_in = speeds[i] * (t_conflict + float(rng.uniform(-3, 3)))
        tracks.append(_track(centre, ref + turn * i, float(rng.uniform(-40, 40)), run_in))
    if geometry == "overtaking":
        gap = spacing / 2 + abs(speeds[1] - speeds[0]) * float(rng.uniform(10, 25))
        tracks[1] = (ref, _ahead(tracks[0][1], ref, -gap))
    for v in speeds[2:]:
        for _ in range(100):
            heading = float(rng.uniform(-math.pi, math.pi))
            t = t_conflict + float(rng.uniform(-10, 10))
            track = _track(centre, heading, float(rng.uniform(-150, 150)), v * t)
            if min(math.dist(track[1], other) for _, other in tracks) >= spacing:
                break
        tracks.append(track)
    return tracks


def _track(centre: tuple[float, float], heading: float, lateral: float, run_in: float) -> Track:
    """A track ``lateral`` to the left of the centre, starting ``run_in`` before it."""
    point = _ahead(centre, heading + math.pi / 2, lateral)
    return heading, _ahead(point, heading, -run_in)


def _misbehaviour(rng: Rng, kind: str, modes: Sequence[str], before: float) -> Behaviour:
    """A behaviour of ``kind`` with random parameters: modes of the ruleset, a start time in
    [0, before), 1–3 periods of delay, a heading bias of ±10–30 deg."""
    start = float(rng.uniform(0.0, max(before, 1e-9)))
    if kind in ("stuck", "force"):
        return Behaviour(kind, str(rng.choice(modes)), start)
    if kind == "swap":
        a, b = rng.choice(len(modes), 2, replace=False)
        return Behaviour(kind, modes[int(a)], instead=modes[int(b)])
    if kind == "delay":
        return Behaviour(kind, periods=int(rng.integers(1, 4)))
    if kind == "bias":
        sign = float(rng.choice((-1.0, 1.0)))
        return Behaviour(kind, start=start, heading=sign * math.radians(rng.uniform(10, 30)))
    return Behaviour()


def _planet(model: Model, rng: Rng) -> Draft:
    """3–6 UAVs of random types at cruise speed towards waypoints beyond a common area; the first
    two meet head-on, crossing or overtaking (the faster from behind, closing from the ring)."""
    n = int(rng.integers(3, 7))
    geometry = str(rng.choice(("head-on", "crossing", "overtaking")))
    types = [str(t) for t in rng.choice(list(model.agents), n)]
    if geometry == "overtaking":
        types[:2] = _slow_first(types[:2], model)
    speed = [float(model.values(t)["v_cruise"]) for t in types]
    t_conflict = float(rng.uniform(30, 50))
    spacing = 2 * float(model.values()["d_alert"])
    agents = []
    for i, (heading, (x, y)) in enumerate(_tracks(rng, speed, geometry, t_conflict, spacing)):
        goal = _ahead((x, y), heading, 6000.0)
        state = {"x": x, "y": y, "psi": heading, "v": speed[i]}
        params = {"gx": goal[0], "gy": goal[1]}
        agents.append(AgentSpec(f"A{i + 1}", types[i], state, params, None, Behaviour()))
    comm = float(rng.uniform(1000, 3000))
    return Draft(tuple(agents), t_conflict + 60.0, comm, geometry, t_conflict)


def _slow_first(types: list[str], model: Model) -> list[str]:
    """Two agent types → the pair ordered slower first, made different if they are equal."""
    speed = {t: float(model.values(t)["v_cruise"]) for t in model.agents}
    if speed[types[0]] == speed[types[1]]:
        others = [t for t in model.agents if speed[t] != speed[types[0]]]
        types = [types[0], others[0]] if others else types
    return sorted(types, key=speed.__getitem__)


def _example1(model: Model, rng: Rng) -> Draft:
    """2–3 aircraft of Example 1 on straight nominal tracks (x0, y0, psi0: the start and the
    heading) through a common area; the first two meet head-on or crossing."""
    n = int(rng.integers(2, 4))
    geometry = str(rng.choice(("head-on", "crossing")))
    v = float(model.values()["v"])
    t_conflict = float(rng.uniform(25, 45))
    spacing = float(model.values()["d2"]) + 100.0
    agents = []
    for i, (heading, (x, y)) in enumerate(_tracks(rng, [v] * n, geometry, t_conflict, spacing)):
        params = {"x0": x, "y0": y, "psi0": heading}
        agents.append(
            AgentSpec(f"A{i + 1}", "default", {"x": x, "y": y}, params, None, Behaviour())
        )
    comm = float(rng.uniform(1000, 5000))
    return Draft(tuple(agents), t_conflict + 60.0, comm, geometry, t_conflict)


GENERATORS: dict[str, Callable[[Model, Rng], Draft]] = {"planet": _planet, "example1": _example1}


def accuracy_of(model: Model) -> float:
    """The ruleset's verification accuracy (m)."""
    from rulec.model.evaluate import Env, evaluate

    return float(evaluate(model.accuracy, Env(model.values())))


def period_of(model: Model) -> float:
    """The ruleset's period (s) with its default parameters."""
    from rulec.model.evaluate import Env, evaluate

    return float(evaluate(model.period, Env(model.values())))


def scenario_for(
    model: Model,
    ruleset: Path,
    seed: int,
    index: int,
    noise_max: float | None = None,
    loss: float = 0.0,
    layout: Layout = DEFAULT_LAYOUT,
    digest: str = "",
) -> Scenario:
    """Run ``index`` of the campaign ``seed`` → its random Scenario (team, geometry, noise σ
    from 0 to ``noise_max``, default accuracy / 10, seed of the noise, one culprit of a random
    behaviour or none; with ``loss`` > 0, a fault plan losing that share of the consensus's
    bundles, seeded by the noise seed). The team is the ruleset's preset (:data:`GENERATORS`)
    with the default ``layout``, else drafted from the ruleset (:mod:`rulec.sim.generate`);
    ``digest``: the sha256 of the ruleset's text (:func:`digest_of`; empty: hash the file)."""
    rng = np.random.default_rng([seed, index])
    team = draft_for(model, ruleset, rng, layout, digest)
    file = f"<campaign {model.name} seed {seed} run {index}>"
    return scenario_of(model, ruleset, team, rng, file, noise_max, loss)


def draft_for(
    model: Model, ruleset: Path, rng: Rng, layout: Layout = DEFAULT_LAYOUT, digest: str = ""
) -> Draft:
    """The team of one run: the ruleset's preset with the default layout, else the generic
    draft of its profile (``digest``: as for :func:`profile_of`); DraftError if its robots
    cannot be placed."""
    if layout.default and model.name in GENERATORS:
        return GENERATORS[model.name](model, rng)
    return draft(profile_of(ruleset, digest), rng, layout)


def scenario_of(
    model: Model,
    ruleset: Path,
    team: Draft,
    rng: Rng,
    file: str,
    noise_max: float | None = None,
    loss: float = 0.0,
) -> Scenario:
    """A drafted team and the run's random generator (after the draft) → the run's Scenario,
    named ``file``: the culprit and its behaviour, the noise σ, the seed of the noise and the
    fault plan."""
    modes = model.mode_names
    kind = str(rng.choice(KINDS if len(modes) > 1 else ONE_MODE))
    culprit = int(rng.integers(len(team.agents)))
    behaviour = _misbehaviour(rng, kind, modes, max(team.conflict - 5.0, 0.0))
    agents = tuple(
        AgentSpec(a.name, a.type, a.state, a.params, a.mode, behaviour) if i == culprit else a
        for i, a in enumerate(team.agents)
    )
    top = accuracy_of(model) / 10.0 if noise_max is None else noise_max
    noise = float(rng.choice(NOISE_LEVELS)) * top
    run_seed = int(rng.integers(2**31))
    faults = None
    if loss > 0:
        faults = FaultPlan(seed=run_seed, loss=loss, period=period_of(model))
    return Scenario(
        file=file,
        ruleset=ruleset,
        duration=team.duration,
        seed=run_seed,
        substeps=SUBSTEPS,
        noise=noise,
        comm_range=team.comm_range,
        links=None,
        agents=agents,
        description=f"{team.geometry}; {describe(behaviour, agents[culprit].name)}",
        faults=faults,
    )


def describe(b: Behaviour, name: str) -> str:
    """A behaviour → a short text (``A2 stuck Right from 12.0 s``)."""
    if not b.misbehaving:
        return "all cooperative"
    detail = {
        "stuck": f"{b.mode} from {b.start:.1f} s",
        "force": f"{b.mode} at {b.start:.1f} s",
        "swap": f"{b.mode} -> {b.instead}",
        "delay": f"{b.periods} periods",
        "bias": f"{math.degrees(b.heading):+.1f} deg from {b.start:.1f} s",
    }[b.kind]
    return f"{name} {b.kind} {detail}"


def swarm(
    ruleset: Path,
    model: Model,
    n: int,
    seed: int = 0,
    cell: float = 500.0,
    noise: float = 0.5,
    comm_range: float = 1500.0,
    duration: float = 60.0,
) -> Scenario:
    """N robots of a planet-like ruleset (states x, y, psi, v; params gx, gy) at constant density:
    one per ``cell`` × ``cell`` square of a near-square grid (a random position inside it), random
    types, headings and waypoints 2–6 km away, and round(N / 100) of them misbehaving."""
    rng = np.random.default_rng([seed, n])
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    cells = rng.permutation(cols * rows)[:n]
    x = (cells % cols + rng.uniform(0.1, 0.9, n)) * cell
    y = (cells // cols + rng.uniform(0.1, 0.9, n)) * cell
    psi = rng.uniform(-math.pi, math.pi, n)
    bearing = psi + rng.uniform(-math.pi / 4, math.pi / 4, n)
    reach = rng.uniform(2000.0, 6000.0, n)
    types = [str(t) for t in rng.choice(list(model.agents), n)]
    bad = set(rng.choice(n, round(n / 100), replace=False).tolist())
    agents = []
    for i in range(n):
        kind = str(rng.choice(KINDS[1:])) if i in bad else "none"
        speed = float(model.values(types[i])["v_cruise"])
        agents.append(
            AgentSpec(
                f"U{i}",
                types[i],
                {"x": float(x[i]), "y": float(y[i]), "psi": float(psi[i]), "v": speed},
                {
                    "gx": float(x[i] + reach[i] * math.cos(bearing[i])),
                    "gy": float(y[i] + reach[i] * math.sin(bearing[i])),
                },
                None,
                _misbehaviour(rng, kind, model.mode_names, duration / 2),
            )
        )
    return Scenario(
        f"<swarm of {n}>", ruleset, duration, seed, 20, noise, comm_range, None, tuple(agents)
    )


# --- one run ------------------------------------------------------------------------------------


def simulate_loaded(
    scenario: Scenario,
    model: Model,
    monitor: Any,
    options: Options = FAST,
    faults: list[FaultRecord] | None = None,
) -> tuple[World, list[Snapshot], list[PeriodVerdicts]]:
    """A scenario with its model and loaded monitor → (world, snapshots, verdicts per period).

    The stages and the use of the random generator of :func:`rulec.sim.run.simulate`, so the
    same scenario gives the same verdicts, through :func:`rulec.sim.monitors.step_together`
    (one RK4 batch per period) and :func:`rulec.sim.comm.links`. With a scenario's fault plan,
    ``faults`` (a list) receives the record of each period.
    """
    world = World(scenario, model, monitor)
    monitors = monitors_for(
        world,
        monitor,
        options.keep_predictions,
        options.record_bounds,
        window=options.window,
        distance=options.distance,
        integration=options.integration,
    )
    if faults is not None:
        monitors.fault_log = faults
    rng = np.random.default_rng(scenario.seed)
    periods = max(1, math.floor(scenario.duration / world.period + 1e-9))

    def comm(xy: NDArray[np.float64]) -> Links:
        return links(scenario.names, xy, scenario.comm_range, scenario.links)

    snaps, steps = [], []
    for k in range(periods):
        snap, verdicts = step_together(world, monitors, k, comm, rng)
        snaps.append(snap)
        steps.append(verdicts)
    return world, snaps, steps


@dataclass(frozen=True)
class RunSummary:
    """What one run of a campaign showed (see the module docstring for the definitions)."""

    index: int
    seed: int
    agents: int
    noise: float
    behaviour: str  # one of KINDS
    description: str
    periods: int
    manifested: bool
    deviation: int | None  # first period the culprit departed from the rules
    deviated: str  # how it first departed: "RULES->ACTUAL" modes, or "bias"
    detection: int | None  # first misbehaving verdict on the culprit, ≥ deviation
    premature: int | None  # first misbehaving verdict on the culprit before its deviation
    false_alarms: tuple[tuple[str, str, int], ...]  # (observer, target, first period)
    verdicts: int  # judged (observer, target, period) triples
    decided: tuple[int, int, int]  # consensus-decided verdicts, by team verdict
    detection_by_consensus: bool | None  # no observer flagging first would have alone
    seconds: float = field(default=0.0, compare=False)
    loss: float = 0.0  # the probability that a consensus bundle is lost
    uncertain: int = 0  # judged (observer, target, period) triples whose verdict is uncertain
    copies: tuple[int, int, int] = (0, 0, 0)  # consensus bundle copies sent, lost, too late
    # The culprit's accumulated deviation: the largest, over the windows of the monitors' W
    # periods that end at or after its deviation, distance between its path and the path of the
    # rules' choices from its state at the window's start (m; None: nothing manifested).
    accumulated: float | None = None
    window: int = 1  # the monitors' window (periods)
    distance: str = "aligned"  # the monitors' distance of paths
    integration: str = "reference"  # how the monitors integrated their predictions (in effect)
    # The culprit's explainable deviation (rulec.sim.detectable): the largest, over the windows
    # ending at or after its deviation and the observers that judged it over them, distance
    # between its true path and the closest path of a mode sequence the rules allow given what
    # the observer knew (m; None: nothing manifested); `detectable`: it exceeds the accuracy
    # plus twice the noise margin; `open_windows`: windows past the oracle's bound.
    explainable: float | None = None
    detectable: bool | None = None
    open_windows: int = 0

    @property
    def latency(self) -> int | None:
        """Periods from the deviation to the detection."""
        if self.detection is None or self.deviation is None:
            return None
        return self.detection - self.deviation


def verdict_cube(steps: Sequence[PeriodVerdicts], n: int) -> tuple[NDArray[Any], NDArray[Any]]:
    """Verdicts per period → (team, alone) codes (K, N observers, N targets), -1 unobserved."""
    team = np.full((len(steps), n, n), -1, dtype=np.int64)
    alone = team.copy()
    for k, st in enumerate(steps):
        team[k, st.observer, st.target] = st.verdict
        alone[k, st.observer, st.target] = st.alone
    return team, alone


def summarise_run(
    index: int,
    scenario: Scenario,
    world: World,
    snaps: Sequence[Snapshot],
    steps: Sequence[PeriodVerdicts],
    faults: Sequence[FaultRecord] = (),
    window: int | None = None,
    distance: str | None = None,
    integration: str | None = None,
) -> RunSummary:
    """One simulated run (and its fault records, if any) → its RunSummary; ``window``,
    ``distance`` and ``integration``: the monitors' (None: the ruleset's)."""
    names = scenario.names
    core = world.monitor.core
    window = int(getattr(core, "WINDOW", 1)) if window is None else window
    distance = distance_in(core) if distance is None else distance
    chosen = integration_in(core) if integration is None else integration
    controlled = controlled_scheme(chosen, window, world.xy, scenario.substeps)
    accumulated, found, detectable = None, None, None
    team, alone = verdict_cube(steps, len(names))
    flagged = team == MISBEHAVING
    culprits = [i for i, a in enumerate(scenario.agents) if a.behaviour.misbehaving]
    false_alarms = tuple(
        (names[o], names[t], int(np.argmax(flagged[:, o, t])))
        for o, t in zip(*np.nonzero(flagged.any(axis=0)), strict=True)
        if t not in culprits
    )
    kind, deviation, detection, premature, by_consensus = "none", None, None, None, None
    how = ""
    if culprits:
        c = culprits[0]
        kind = scenario.agents[c].behaviour.kind
        deviation, how = _deviation(world, snaps, c)
        if deviation is not None:
            accumulated = _accumulated(world, snaps, c, deviation, window)
            agent = scenario.agents[c]
            start = int(core.INITIAL_MODE) if agent.mode is None else None
            run = culprit_run(snaps, steps, c, core.REGIONS, world.P[c], agent.type, start)
            accuracy = float(np.asarray(core.accuracy(world.P[c : c + 1]))[0])
            limit = threshold(accuracy, scenario.noise, controlled)
            found = explained(world.model, core, run, deviation, window, distance, world.xy, limit)
            detectable = found.deviation > limit
        hits = np.nonzero(flagged[:, :, c].any(axis=1))[0]
        early = hits[hits < deviation] if deviation is not None else hits
        late = hits[hits >= deviation] if deviation is not None else hits[:0]
        premature = int(early[0]) if early.size else None
        if late.size:
            detection = int(late[0])
            flaggers = flagged[detection, :, c]
            by_consensus = bool(not (alone[detection, flaggers, c] == MISBEHAVING).any())
    judged = team >= 0
    decided = judged & (team != alone)
    by_team = [int((decided & (team == v)).sum()) for v in range(len(VERDICTS))]
    return RunSummary(
        index=index,
        seed=scenario.seed,
        agents=len(names),
        noise=scenario.noise,
        behaviour=kind,
        description=scenario.description,
        periods=len(steps),
        manifested=deviation is not None,
        deviation=deviation,
        deviated=how,
        detection=detection,
        premature=premature,
        false_alarms=false_alarms,
        verdicts=int(judged.sum()),
        decided=(by_team[0], by_team[1], by_team[2]),
        detection_by_consensus=by_consensus,
        loss=0.0 if scenario.faults is None else scenario.faults.loss,
        uncertain=int((team == UNCERTAIN).sum()),
        copies=(_total(faults, "sent"), _total(faults, "lost"), _total(faults, "late")),
        accumulated=accumulated,
        window=window,
        distance=distance,
        integration="controlled" if controlled else "reference",
        explainable=None if found is None else found.deviation,
        detectable=detectable,
        open_windows=0 if found is None else found.open,
    )


def _accumulated(world: World, snaps: Sequence[Snapshot], c: int, deviation: int, w: int) -> float:
    """Robot c's accumulated deviation over windows of ``w`` periods (RunSummary.accumulated):
    from its true state at each window's start, the modes the rules choose (δ from its mode before
    the window, on its true sub-events and the rules' own predicted state) integrated period by
    period, against its true path; the largest time-aligned distance over the windows."""
    core, k = world.monitor.core, len(snaps)
    starts = [int(a) for a in range(max(0, deviation - w + 1), k)]
    if not starts:
        return 0.0
    P = np.repeat(world.P[c][None], len(starts), axis=0)
    q = np.stack([snaps[a].state[c] for a in starts])
    initial = int(core.INITIAL_MODE)
    mode = np.array([snaps[a - 1].mode[c] if a > 0 else initial for a in starts], dtype=np.int64)
    worst = np.zeros(len(starts))
    first = np.array(starts, dtype=np.int64)
    for j in range(w):
        at = first + j
        on = at < k
        if not on.any():
            break
        S = np.stack([snaps[int(i)].subevents[c] for i in at[on]])
        mode[on] = np.asarray(core.step(mode[on], S, q[on], P[on]), dtype=np.int64)
        steps = snaps[0].samples.shape[1] - 1
        samples = integrate_by_mode(core, mode[on], q[on], P[on], steps)
        rules = positions_by_mode(core, mode[on], samples, P[on], world.xy)
        flown = np.stack([snaps[int(i)].positions[c] for i in at[on]])
        with np.errstate(all="ignore"):
            gap = np.sqrt(((rules - flown) ** 2).sum(axis=-1)).max(axis=-1)
        worst[on] = np.fmax(worst[on], gap)
        q[on] = samples[:, -1]
    # Only windows that end at or after the deviation count.
    ends = np.minimum(first + w - 1, k - 1)
    return float(np.max(worst[ends >= deviation], initial=0.0))


def _total(faults: Sequence[FaultRecord], what: str) -> int:
    """The sum of one count of the transport over a run's fault records."""
    return sum(f.counts.get(what, 0) for f in faults)


def _deviation(world: World, snaps: Sequence[Snapshot], c: int) -> tuple[int | None, str]:
    """The first period in which robot c's mode differed from the rules' choice or its heading
    bias was active (the World's own test), and how (``Goal->Fast``: the rules chose Goal, it
    flew Fast; ``bias``); (None, "") if never."""
    b, modes = world.behaviours, world.monitor.core.MODES
    for k, snap in enumerate(snaps):
        if b.kind[c] == "bias" and k * world.period >= b.start[c] - 1e-9:
            return k, "bias"
        if snap.mode[c] != snap.rules_mode[c]:
            return k, f"{modes[snap.rules_mode[c]]}->{modes[snap.mode[c]]}"
    return None, ""


# --- the campaign ---------------------------------------------------------------------------------


_WORKER: dict[str, Any] = {}
_LOADING = threading.Lock()  # workers may be threads of one process (dask)


def digest_of(ruleset: Path) -> str:
    """A ruleset file → the sha256 (hex) of its bytes: with its path, the key of what a process
    compiled from it, so that an edited file is compiled again."""
    return hashlib.sha256(ruleset.read_bytes()).hexdigest()


def _load(ruleset: Path, digest: str = "") -> tuple[Model, Any]:
    """The ruleset's model and monitor, loaded once per process and version of its text:
    ``digest`` is the sha256 of the text (:func:`digest_of`; read from the file if empty)."""
    key = f"load {ruleset} {digest or digest_of(ruleset)}"
    with _LOADING:
        if key not in _WORKER:
            from rulec.api import load_monitor
            from rulec.pipeline import load

            _WORKER[key] = (load(ruleset), load_monitor(ruleset))
    cached: tuple[Model, Any] = _WORKER[key]
    return cached


def ruleset_here(plan: Plan) -> Path:
    """The plan's ruleset as a file of this machine: its path if that file holds the plan's
    text (or the plan carries none), else a copy of the text in a folder of the temporary
    directory named by its digest (a worker on another machine)."""
    if not plan.source:
        return plan.ruleset
    digest = plan.digest or hashlib.sha256(plan.source.encode("utf-8")).hexdigest()
    key = f"here {plan.ruleset} {digest}"
    with _LOADING:
        if key not in _WORKER:
            _WORKER[key] = _materialise(plan.ruleset, plan.source, digest)
    here: Path = _WORKER[key]
    return here


def _materialise(path: Path, text: str, digest: str) -> Path:
    """A ruleset's path, text and digest → a file of this machine that holds the text."""
    try:
        if hashlib.sha256(path.read_bytes()).hexdigest() == digest:
            return path
    except OSError:
        pass
    folder = Path(tempfile.gettempdir()) / f"rulec-campaign-{digest[:16]}"
    folder.mkdir(exist_ok=True)
    copy = folder / path.name
    try:  # a copy left by an earlier run (or by anyone) is used only if it holds the text
        same = hashlib.sha256(copy.read_bytes()).hexdigest() == digest
    except OSError:
        same = False
    if not same:
        part = folder / f".{path.name}.{os.getpid()}.{threading.get_ident()}"
        part.write_text(text, encoding="utf-8")
        part.replace(copy)  # atomic: another worker may be writing the same
    return copy


def profile_of(ruleset: Path, digest: str = "") -> Profile:
    """The ruleset's generator profile, probed once per process and version of its text
    (``digest``: as for :func:`_load`)."""
    digest = digest or digest_of(ruleset)
    key = f"profile {ruleset} {digest}"
    if key not in _WORKER:
        model, monitor = _load(ruleset, digest)
        _WORKER[key] = Profile.of(model, monitor.core)
    profile: Profile = _WORKER[key]
    return profile


@dataclass(frozen=True)
class Plan:
    """What every run of a campaign shares: the ruleset (its path, the sha256 of its text, and
    the text for workers on other machines), the seed, the largest noise σ, the consensus's
    loss, the teams' layout and the monitors' window, distance and integration."""

    ruleset: Path
    seed: int
    noise_max: float | None = None
    loss: float = 0.0
    layout: Layout = DEFAULT_LAYOUT
    source: str = ""  # the ruleset's text; empty: read it from ``ruleset``
    digest: str = ""  # the sha256 of the text (digest_of); empty: hash the file when loaded
    window: int | None = None  # the monitors' window; None: the ruleset's
    distance: str | None = None  # the monitors' distance; None: the ruleset's
    integration: str | None = None  # the monitors' integration; None: the ruleset's


def run_one(plan: Plan, index: int) -> RunSummary:
    """Run ``index`` of a campaign → its summary (in any process, on any machine)."""
    ruleset = ruleset_here(plan)
    model, monitor = _load(ruleset, plan.digest)
    t0 = time.perf_counter()
    scenario = scenario_for(
        model, ruleset, plan.seed, index, plan.noise_max, plan.loss, plan.layout, plan.digest
    )
    faults: list[FaultRecord] = []
    options = replace(
        FAST, window=plan.window, distance=plan.distance, integration=plan.integration
    )
    world, snaps, steps = simulate_loaded(scenario, model, monitor, options, faults)
    summary = summarise_run(
        index, scenario, world, snaps, steps, faults, plan.window, plan.distance, plan.integration
    )
    return RunSummary(**{**asdict(summary), "seconds": time.perf_counter() - t0})


def _run_block(plan: Plan, indices: Sequence[int]) -> list[RunSummary]:
    """A block of runs in one worker (fewer round trips than one task per run)."""
    return [run_one(plan, i) for i in indices]


@dataclass(frozen=True)
class CampaignResult:
    """The runs of a campaign, in run order, and how it was run."""

    ruleset: str
    seed: int
    jobs: int
    accuracy: float
    runs: tuple[RunSummary, ...]
    wall: float = field(default=0.0, compare=False)

    def rows(self) -> list[dict[str, Any]]:
        """One aggregate row per behaviour (in KINDS order, those present) and one for all."""
        groups = [(k, [r for r in self.runs if r.behaviour == k]) for k in KINDS]
        out = [aggregate(k, rs) for k, rs in groups if rs]
        return [*out, aggregate("all", list(self.runs))]

    def deviation_rows(self) -> list[dict[str, Any]]:
        """Per way of first departing from the rules (``Goal->Fast``, ``bias``, ...): manifested
        runs, detected ones and the rate, most frequent first."""
        manifested = [r for r in self.runs if r.manifested]
        out = []
        for how in sorted({r.deviated for r in manifested}):
            rs = [r for r in manifested if r.deviated == how]
            hit = sum(r.detection is not None for r in rs)
            row = {"deviated": how, "manifested": len(rs), "detected": hit}
            out.append({**row, "detection_rate": hit / len(rs)})
        return sorted(out, key=lambda r: -r["manifested"])

    def window_rows(self) -> list[dict[str, Any]]:
        """The manifested runs whose accumulated deviation over the window exceeds the accuracy,
        per behaviour and per first deviation (then all of them), and those whose does not:
        runs, detected ones, the rate and the latency (mean, median, max)."""
        manifested = [r for r in self.runs if r.manifested and r.accumulated is not None]
        over = [r.accumulated > self.accuracy for r in manifested]  # type: ignore[operator]
        acc = f"{self.accuracy:g} m"
        return _rows_by_kind(manifested, over, f"> {acc}", f"≤ {acc}")

    def detectable_rows(self) -> list[dict[str, Any]]:
        """The manifested runs whose explainable deviation over the window exceeds the accuracy
        plus twice the noise margin (RunSummary.detectable), per behaviour and per first
        deviation (then all of them), and the manifested runs that are not detectable: runs,
        detected ones, the rate and the latency (mean, median, max)."""
        manifested = [r for r in self.runs if r.manifested and r.detectable is not None]
        over = [bool(r.detectable) for r in manifested]
        return _rows_by_kind(manifested, over, "detectable", "not detectable")

    @property
    def false_alarm_runs(self) -> list[RunSummary]:
        """Runs in which some cooperative robot was ended up flagged."""
        return [r for r in self.runs if r.false_alarms]

    def table(self) -> str:
        """The campaign as a text table (the README's table)."""
        return format_table(self)

    def to_json(self) -> dict[str, Any]:
        """Everything as plain JSON: how it was run, the aggregate rows and every run."""
        return {
            "ruleset": self.ruleset,
            "seed": self.seed,
            "jobs": self.jobs,
            "wall_seconds": round(self.wall, 3),
            "accuracy": self.accuracy,
            "rows": self.rows(),
            "deviation_rows": self.deviation_rows(),
            "window_rows": self.window_rows(),
            "detectable_rows": self.detectable_rows(),
            "runs": [{**asdict(r), "latency": r.latency} for r in self.runs],
        }

    def write(self, out: Path) -> list[Path]:
        """campaign.json, campaign.txt and the plots into ``out``; the files written. Raises
        OutputError before writing anything if ``out`` is a folder rulec did not write."""
        from rulec.report.folders import check_folder, claim

        check_folder(out)
        claim(out, "campaign")
        files = [out / "campaign.json", out / "campaign.txt"]
        files[0].write_text(json.dumps(self.to_json(), indent=1) + "\n", encoding="utf-8")
        files[1].write_text(self.table() + "\n", encoding="utf-8")
        return files + write_plots(self, out)


def aggregate(kind: str, runs: Sequence[RunSummary]) -> dict[str, Any]:
    """Runs of one behaviour → counts, detection rate over manifested runs, latency statistics,
    false alarms and the share of consensus-decided verdicts."""
    culprit = [r for r in runs if r.behaviour != "none"]
    manifested = [r for r in culprit if r.manifested]
    detected = [r for r in manifested if r.detection is not None]
    lat = np.array([r.latency for r in detected], dtype=float)
    verdicts = sum(r.verdicts for r in runs)
    decided = np.sum([r.decided for r in runs], axis=0) if runs else np.zeros(3)
    return {
        "behaviour": kind,
        "runs": len(runs),
        "misbehaving_runs": len(culprit),
        "manifested": len(manifested),
        "detected": len(detected),
        "detection_rate": len(detected) / len(manifested) if manifested else None,
        "latency_mean": float(lat.mean()) if lat.size else None,
        "latency_median": float(np.median(lat)) if lat.size else None,
        "latency_max": int(lat.max()) if lat.size else None,
        "by_consensus": sum(bool(r.detection_by_consensus) for r in detected),
        "premature": sum(r.premature is not None for r in culprit),
        "false_alarm_runs": sum(bool(r.false_alarms) for r in runs),
        "false_alarm_pairs": sum(len(r.false_alarms) for r in runs),
        "verdicts": verdicts,
        "decided": [int(d) for d in decided],
        "decided_share": float(np.sum(decided)) / verdicts if verdicts else 0.0,
    }


def _rows_by_kind(
    runs: Sequence[RunSummary], over: Sequence[bool], yes: str, no: str
) -> list[dict[str, Any]]:
    """Manifested runs and whether each passes a test → detection rows of those that pass, per
    behaviour and per first deviation, then of all that pass (``yes``) and all that do not
    (``no``)."""
    passed = [r for r, o in zip(runs, over, strict=True) if o]
    out = []
    for kind in KINDS[1:]:
        rs = [r for r in passed if r.behaviour == kind]
        if rs:
            out.append(_detection_row("behaviour", kind, rs))
    for how in sorted({r.deviated for r in passed}):
        out.append(_detection_row("deviated", how, [r for r in passed if r.deviated == how]))
    out.append(_detection_row("all", yes, passed))
    out.append(_detection_row("all", no, [r for r, o in zip(runs, over, strict=True) if not o]))
    return out


def _detection_row(group: str, name: str, runs: Sequence[RunSummary]) -> dict[str, Any]:
    """Manifested runs → runs, detected, rate and latency statistics."""
    lat = np.array([r.latency for r in runs if r.latency is not None], dtype=float)
    return {
        "group": group,
        "name": name,
        "runs": len(runs),
        "detected": int(lat.size),
        "detection_rate": lat.size / len(runs) if runs else None,
        "latency_mean": float(lat.mean()) if lat.size else None,
        "latency_median": float(np.median(lat)) if lat.size else None,
        "latency_max": int(lat.max()) if lat.size else None,
    }


def format_table(c: CampaignResult) -> str:
    """A CampaignResult → a Markdown table with a title line and the notes it needs."""
    noise = sorted({r.noise for r in c.runs})
    head = (
        f"campaign {c.ruleset}: {len(c.runs)} runs, seed {c.seed}, {c.jobs} jobs, "
        f"{c.wall:.0f} s wall; noise σ {noise[0]:g}–{noise[-1]:g} m "
        f"(accuracy {c.accuracy:g} m)"
    )
    cols = (
        "| behaviour | runs | manifested | detected | rate | latency mean / median / max "
        "| by consensus | premature | false alarms (runs / pairs) | consensus-decided verdicts |"
    )
    lines = [head, "", cols, _rule(cols), *(_table_row(row) for row in c.rows())]
    how = "| first deviation (rules' mode -> flown) | manifested runs | detected | rate |"
    lines += ["", how, _rule(how)]
    for r in c.deviation_rows():
        rate = f"{100 * r['detection_rate']:.1f} %"
        lines.append(f"| {r['deviated']} | {r['manifested']} | {r['detected']} | {rate} |")
    window = max((r.window for r in c.runs), default=1)
    distance = c.runs[0].distance if c.runs else "aligned"
    over = (
        f"| detectable over the window (W = {window}, {distance}) | behaviour or first deviation "
        "| manifested runs | detected | rate | latency mean / median / max |"
    )
    lines += ["", over, _rule(over)]
    for r in c.detectable_rows():
        first, second = (r["name"], "all") if r["group"] == "all" else ("detectable", r["name"])
        lines.append(_latency_line(first, second, r))
    opened = sum(r.open_windows for r in c.runs)
    lines += [
        "",
        f"detectable: the culprit's explainable deviation (the path of every mode sequence the "
        f"rules allow given what an observer knew, over a window) exceeds the accuracy "
        f"{c.accuracy:g} m + 2 × 3σ√2; {opened} windows past the bound counted as explainable",
    ]
    return "\n".join(lines)


def _latency_line(first: str, second: str, r: dict[str, Any]) -> str:
    """A detection row → its Markdown line after two label cells."""
    rate = "-" if r["detection_rate"] is None else f"{100 * r['detection_rate']:.1f} %"
    lat = (
        "-"
        if r["latency_mean"] is None
        else f"{r['latency_mean']:.2f} / {r['latency_median']:g} / {r['latency_max']}"
    )
    return f"| {first} | {second} | {r['runs']} | {r['detected']} | {rate} | {lat} |"


def _rule(cols: str) -> str:
    """The Markdown separator line for a header line."""
    return "|" + "---|" * (cols.count("|") - 1)


def _table_row(r: dict[str, Any]) -> str:
    """One aggregate row → its Markdown line."""
    if r["misbehaving_runs"]:
        rate = "-" if r["detection_rate"] is None else f"{100 * r['detection_rate']:.1f} %"
        lat = (
            "-"
            if r["latency_mean"] is None
            else f"{r['latency_mean']:.2f} / {r['latency_median']:g} / {r['latency_max']}"
        )
        det = (str(r["manifested"]), str(r["detected"]), rate, lat, str(r["by_consensus"]))
        pre = str(r["premature"])
    else:
        det, pre = ("-", "-", "-", "-", "-"), "-"
    d = r["decided"]
    share = f"{100 * r['decided_share']:.2f} % (→ coop {d[0]}, unc {d[1]}, mis {d[2]})"
    fa = f"{r['false_alarm_runs']} / {r['false_alarm_pairs']}"
    return "| " + " | ".join((r["behaviour"], str(r["runs"]), *det, pre, fa, share)) + " |"


# --- plots --------------------------------------------------------------------------------------


def write_plots(c: CampaignResult, out: Path) -> list[Path]:
    """The campaign's PNGs into ``out``: detection by behaviour, and by noise level."""
    from rulec.report.figures import render

    files = [out / "campaign_detection.png", out / "campaign_noise.png"]
    files[0].write_bytes(render(lambda fig: _draw_detection(fig, c), 11.0, 4.0))
    files[1].write_bytes(render(lambda fig: _draw_noise(fig, c), 11.0, 4.0))
    return files


def _draw_detection(fig: Any, c: CampaignResult) -> None:
    """Detection rate over manifested runs, and latency, per behaviour."""
    rows = [r for r in c.rows() if r["behaviour"] not in ("none", "all")]
    names = [r["behaviour"] for r in rows]
    ax1, ax2 = fig.subplots(1, 2)
    rates = [100 * (r["detection_rate"] or 0.0) for r in rows]
    labels = [f"{r['detected']}/{r['manifested']}" for r in rows]
    detectable = {
        d["name"]: d for d in c.detectable_rows() if d["group"] == "behaviour" and d["runs"]
    }
    if detectable:  # beside each bar, the rate over the runs the rules' knowledge cannot excuse
        x = np.arange(len(names))
        ax1.bar(x - 0.2, rates, 0.4, color="#1f77b4", label="of manifested runs")
        d_rows = [detectable.get(k) for k in names]
        d_rates = [100 * (d["detection_rate"] or 0.0) if d else 0.0 for d in d_rows]
        ax1.bar(x + 0.2, d_rates, 0.4, color="#2ca02c", label="of detectable runs")
        inside = {"ha": "center", "va": "top", "fontsize": 8, "rotation": 90, "color": "white"}
        for i, (label, d) in enumerate(zip(labels, d_rows, strict=True)):
            ax1.annotate(label, (x[i] - 0.2, rates[i] - 2), **inside)
            if d:
                text = f"{d['detected']}/{d['runs']}"
                ax1.annotate(text, (x[i] + 0.2, d_rates[i] - 2), **inside)
        ax1.set_xticks(x, names)
        ax1.legend(loc="lower right", fontsize=8)
        ax1.set_ylabel("detected runs [%]")
    else:
        _bars(ax1, names, rates, labels, "#1f77b4")
        ax1.set_ylabel("detected / manifested runs [%]")
    ax1.set_ylim(0, 110)
    ax1.set_title(f"{c.ruleset}: detection rate ({len(c.runs)} runs)")
    lat = [[r.latency for r in c.runs if r.behaviour == k and r.latency is not None] for k in names]
    ax2.boxplot([x or [0] for x in lat], tick_labels=names)
    ax2.set_ylabel("latency [periods from the deviation]")
    ax2.set_title("first misbehaving verdict by any observer")


def _bars(ax: Any, names: list[str], values: list[float], labels: list[str], colour: str) -> None:
    """A bar chart with a label on top of every bar."""
    bars = ax.bar(names, values, color=colour)
    for bar, label in zip(bars, labels, strict=True):
        top = (bar.get_x() + bar.get_width() / 2, bar.get_height())
        ax.annotate(label, top, ha="center", va="bottom", fontsize=8)


def _draw_noise(fig: Any, c: CampaignResult) -> None:
    """False alarms, detection rate and consensus-decided verdicts per noise level."""
    levels = sorted({r.noise for r in c.runs})
    groups = [aggregate(f"{s:g}", [r for r in c.runs if r.noise == s]) for s in levels]
    names = [f"{s:.2f}" for s in levels]
    ax1, ax2, ax3 = fig.subplots(1, 3)
    alarms = [g["false_alarm_pairs"] for g in groups]
    counts = [f"{g['false_alarm_pairs']} / {g['runs']}" for g in groups]
    _bars(ax1, names, alarms, counts, "#d62728")
    ax1.set_ylim(0, max(1, *alarms) * 1.2)
    ax1.set_title("false alarms (pairs / runs at that σ)")
    rates = [100 * (g["detection_rate"] or 0.0) for g in groups]
    _bars(ax2, names, rates, [f"{x:.0f}" for x in rates], "#1f77b4")
    ax2.set_ylim(0, 110)
    ax2.set_title("detection rate [% of manifested]")
    share = [100 * g["decided_share"] for g in groups]
    _bars(ax3, names, share, [f"{x:.1f}" for x in share], "#2ca02c")
    ax3.set_title("verdicts decided by consensus [%]")
    for ax in (ax1, ax2, ax3):
        ax.set_xlabel(f"noise σ [m] (accuracy {c.accuracy:g} m)")


def run_campaign(
    ruleset: str | Path,
    runs: int,
    seed: int = 0,
    jobs: int | None = None,
    progress: bool = False,
    noise_max: float | None = None,
    loss: float = 0.0,
    layout: Layout = DEFAULT_LAYOUT,
    scheduler: str | None = None,
    window: int | None = None,
    distance: str | None = None,
    integration: str | None = None,
) -> CampaignResult:
    """A ruleset file and a number of runs → the CampaignResult (runs in order; the same for any
    ``jobs``, default os.cpu_count(); jobs = 1 runs in this process). ``noise_max``: the
    largest noise σ (default accuracy / 10); ``loss``: the probability that a bundle copy of
    the consensus is lost (0: the fault-free consensus); ``layout``: the teams (the ruleset's
    preset by default, :mod:`rulec.sim.generate` otherwise); ``scheduler``: the address of a
    Dask scheduler whose workers run the campaign instead (:mod:`rulec.sim.cluster`; ``jobs``
    is then ignored); ``window``, ``distance`` and ``integration``: the monitors' (None: the
    ruleset's, LANGUAGE.md §4.9, §4.4); ``progress``: a progress bar on stderr."""
    path = Path(ruleset).resolve()
    text = path.read_bytes()
    digest = hashlib.sha256(text).hexdigest()
    check_window(window, distance, integration)
    plan = Plan(
        path,
        seed,
        noise_max,
        loss,
        layout,
        digest=digest,
        window=window,
        distance=distance,
        integration=integration,
    )
    model, _ = _load(plan.ruleset, digest)
    if not (layout.default and model.name in GENERATORS):
        profile_of(plan.ruleset, digest)  # DraftError now, if the robots cannot be placed
    bar = Progress(runs, label=f"{model.name} ") if progress else None
    t0 = time.perf_counter()
    if scheduler is not None:
        from rulec.sim.cluster import run_on_cluster

        plan = replace(plan, source=text.decode("utf-8"))
        jobs, done = run_on_cluster(scheduler, plan, _blocks(runs), bar)
    else:
        jobs = max(1, jobs or os.cpu_count() or 1)
        done = list(_execute(plan, runs, jobs, bar))
    summaries = sorted(done, key=lambda r: r.index)
    wall = time.perf_counter() - t0
    return CampaignResult(model.name, seed, jobs, accuracy_of(model), tuple(summaries), wall)


def check_window(window: int | None, distance: str | None, integration: str | None = None) -> None:
    """The monitors' window, distance and integration of a campaign → nothing, or ValueError
    saying what is wrong: a window is a whole number of periods 1 … MAX_WINDOW (as the
    language's `window`), a distance one of DISTANCES, an integration one of INTEGRATIONS."""
    if window is not None and (
        isinstance(window, bool) or not isinstance(window, int) or not 1 <= window <= MAX_WINDOW
    ):
        raise ValueError(
            f"the window is {window!r}; it is a whole number of periods, 1 … {MAX_WINDOW}"
        )
    if distance is not None and distance not in DISTANCES:
        raise ValueError(f"the distance is {distance!r}; expected one of {', '.join(DISTANCES)}")
    if integration is not None and integration not in INTEGRATIONS:
        raise ValueError(
            f"the integration is {integration!r}; expected one of {', '.join(INTEGRATIONS)}"
        )


def _blocks(runs: int) -> list[list[int]]:
    """The run indices 0 .. runs - 1 in blocks of BLOCK, one task each."""
    return [list(range(lo, min(lo + BLOCK, runs))) for lo in range(0, runs, BLOCK)]


def _execute(plan: Plan, runs: int, jobs: int, bar: Progress | None) -> Iterator[RunSummary]:
    """The runs' summaries, in completion order, in this process or in ``jobs`` workers."""
    if jobs == 1 or runs <= 1:
        for i in range(runs):
            yield run_one(plan, i)
            if bar is not None:
                bar.advance()
        return
    blocks = _blocks(runs)
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures: list[Future[list[RunSummary]]] = [pool.submit(_run_block, plan, b) for b in blocks]
        try:
            for fut in as_completed(futures):
                done = fut.result()
                if bar is not None:
                    bar.advance(len(done))
                yield from done
        except BaseException:
            pool.shutdown(cancel_futures=True)
            raise
