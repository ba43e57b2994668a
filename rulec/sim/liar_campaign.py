"""Campaigns with liars: the random runs of ``rulec campaign``, some robots lying in the consensus,
judged with the resilient consensus, with plain eq. (8), and without liars.

    run_liar_campaign(ruleset, runs, seed, jobs, liars=K, f=F, strategy=S, claims=C)
        run i: scenario_for(model, ruleset, seed, i)        the team of ``rulec campaign``'s run i
               draw_liars(...)                               f, the liars, strategies and aims
               simulate_arms(...)                            three consensuses on one world
               → LiarRunSummary (small, picklable)
    LiarCampaignResult.table() / .write(out)                 text table, JSON, a PNG

Every run simulates one world and one set of measurements (the same noise) and judges them with
three monitors, each with its own memory of modes (LANGUAGE.md §4.7–4.10):

- **on**: the resilient consensus (:class:`rulec.runtime.resilient.ResilientProtocol`, f, signed
  claims or, with ``claims="unsigned"``, f + 1 agreeing neighbours), the liars lying;
- **off**: plain eq. (8) (:class:`rulec.runtime.protocol.Protocol`), the same liars lying the
  same way (:mod:`rulec.sim.liars`);
- **honest**: plain eq. (8), nobody lying (the verdicts of ``rulec campaign``).

The liars of run i come from ``numpy.random.default_rng([seed, i, LIARS])``, so its team, noise
and culprit are those of ``rulec campaign``'s run i whatever the liars. Unless given: f is 0, 1
or 2; the number of liars K is 0 when f = 0 and 1 … f otherwise (any robot, the culprit too);
one strategy of :data:`rulec.sim.liars.STRATEGIES` for all the run's liars (``mix``: one per
liar); each liar lies about every target it measures (``all``), about the culprit (``excuse``:
to make it look cooperative) or about one random robot other than itself (``frame``).

Definitions (per arm, over the verdicts of *correct* observers, the liars' own verdicts left
out):

- *wrong*: a verdict `cooperative` or `misbehaving` that differs from the verdict the same
  monitor, with the same memory, reaches from the truth (every sub-event of the target known,
  as the world has it). The guarantee of the resilient consensus with at most f liars besides
  the target is 0 wrong verdicts (a verdict is the truth's or `uncertain`); *framed*: wrong and
  `misbehaving`, *excused*: wrong and `cooperative`;
- *false alarm*: a `misbehaving` verdict on a robot that never misbehaves;
- *detected*: a correct observer judged the culprit `misbehaving` in a period ≥ its deviation
  (as in :mod:`rulec.sim.campaign`); *latency* = that period − the deviation. In the off arm such
  a verdict may be one of its wrong ones (a liar framing the culprit);
- costs per period: bundle copies delivered, claim copies delivered, claims signed (by correct
  robots and liars), signatures verified in the process (one roster for the team: each claim
  once) and ``Roster.check`` calls (each robot's checks: on board each is a verification),
  rounds, the alarms raised and exclusions held by correct robots, and the seconds spent in it.

The three arms and the truth verify the same candidate modes from the same measurements: every
mode's path of every measured pair is integrated once per period, with the world's motion in one
RK4 batch (as :func:`rulec.sim.monitors.step_together`), and each row of the uncertainty boxes'
integrations once (:class:`SharedMotion`); the numbers are those of separate integrations, every
operation being elementwise. The monitors therefore predict by the reference RK4 whatever the
ruleset's `integration` says (LANGUAGE.md §4 item 4), the table's paths exact and their errors 0.
A run costs about twice a run of ``rulec campaign``. ``periods``
limits each run to its first periods (the deviations of the planet generator start before 45 s).
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.model import Model
from rulec.progress import Progress
from rulec.runtime.claims import Claim, SignedClaim
from rulec.runtime.keys import Keyring, Roster, simulation_keys
from rulec.runtime.links import CachedLinks
from rulec.runtime.monitor import Knowledge, Monitor, PeriodVerdicts
from rulec.runtime.motion import integrate_by_mode, positions_by_mode
from rulec.runtime.protocol import (
    ConsensusRounds,
    Delivery,
    InProcessTransport,
    Messages,
    Protocol,
    Transport,
)
from rulec.runtime.resilient import ResilientProtocol
from rulec.runtime.verify import COOPERATIVE, MISBEHAVING, UNCERTAIN
from rulec.sim.campaign import GENERATORS, accuracy_of, period_of, scenario_for
from rulec.sim.campaign import _load as load_compiled
from rulec.sim.comm import links
from rulec.sim.liars import STRATEGIES, Liar, Liars, LiarState
from rulec.sim.monitors import monitors_for
from rulec.sim.scenario import Scenario
from rulec.sim.world import Decision, Snapshot, World

__all__ = [
    "ARMS",
    "CLAIMS",
    "LiarCampaignResult",
    "LiarRunSummary",
    "LiarSetup",
    "draw_liars",
    "run_liar_campaign",
    "simulate_arms",
]

ARMS = ("on", "off", "honest")
CLAIMS = ("signed", "unsigned", "off")
AIMS = ("all", "excuse", "frame")
FS = (0, 1, 2)
LIARS = 0x11A5  # the third word of a run's liar generator's seed
BLOCK = 2  # runs per task sent to a worker
TEAM = "rulec"
Bool = NDArray[np.bool_]
Int = NDArray[np.int64]


# --- the liars of a run -------------------------------------------------------------------------


@dataclass(frozen=True)
class LiarSetup:
    """The lying of one run: f, the kind of claims of the resilient arm, and the liars (robot,
    strategy, aim: ``all``, ``excuse`` or ``frame`` with the target aimed at)."""

    f: int
    claims: str
    liars: tuple[Liar, ...]
    aims: tuple[str, ...]
    strategy: str  # the run's strategy, or "mix"

    @property
    def names(self) -> frozenset[str]:
        return frozenset(x.robot for x in self.liars)


def draw_liars(
    scenario: Scenario,
    seed: int,
    index: int,
    *,
    liars: int | None = None,
    f: int | tuple[int, ...] | None = None,
    strategy: str | None = None,
    claims: str = "signed",
) -> LiarSetup:
    """Run ``index`` of the campaign ``seed`` and its scenario → its liars (module docstring):
    ``liars`` (K), ``f`` (a number, or numbers to draw it from), ``strategy`` (one of
    STRATEGIES, ``mix``, or None: one drawn for the run) fix what they say; the others are
    drawn."""
    rng = np.random.default_rng([seed, index, LIARS])
    names = scenario.names
    ff = f if isinstance(f, int) else int(rng.choice(FS if f is None else f))
    k = liars if liars is not None else (0 if ff == 0 else int(rng.integers(1, ff + 1)))
    k = min(k, len(names))
    chosen = sorted(rng.choice(len(names), k, replace=False).tolist()) if k else []
    run_strategy = str(rng.choice(STRATEGIES)) if strategy is None else strategy
    culprits = [a.name for a in scenario.agents if a.behaviour.misbehaving]
    out, aims = [], []
    for i in chosen:
        me = names[i]
        s = str(rng.choice(STRATEGIES)) if run_strategy == "mix" else run_strategy
        aim = str(rng.choice(AIMS))
        if aim == "excuse" and (not culprits or culprits[0] == me):
            aim = "frame"
        about: frozenset[str] | None = None
        if aim == "excuse":
            about = frozenset(culprits[:1])
        elif aim == "frame":
            others = [n for n in names if n != me and n not in culprits] or [
                n for n in names if n != me
            ]
            about = frozenset([str(rng.choice(others))]) if others else None
        out.append(Liar(me, s, about=about))
        aims.append(aim if about is not None else "all")
    return LiarSetup(ff, claims, tuple(out), tuple(aims), run_strategy)


# --- counting ---------------------------------------------------------------------------------


class CountingKeyring(Keyring):
    """A keyring that counts the claims it signs (the keys are ``ring``'s)."""

    def __init__(self, ring: Keyring) -> None:
        super().__init__({})
        self.inner, self.signed = ring, 0

    def __contains__(self, robot: object) -> bool:
        return robot in self.inner

    @property
    def robots(self) -> frozenset[str]:
        return self.inner.robots

    def sign(self, claim: Claim) -> SignedClaim:
        self.signed += 1
        return self.inner.sign(claim)

    def roster(self, team: str) -> Roster:
        return self.inner.roster(team)

    def private_bytes(self, robot: str) -> bytes:
        return self.inner.private_bytes(robot)


class CountingRoster(Roster):
    """A roster that counts the calls of :meth:`check` (each robot's checks)."""

    calls: int = 0

    def check(self, signed: SignedClaim) -> str | None:
        self.calls += 1
        return super().check(signed)


class Tap:
    """A transport that counts what another delivers: bundle copies and claim copies."""

    def __init__(self, inner: Transport) -> None:
        self.inner = inner
        self.reliable = inner.reliable
        self.copies = 0
        self.claim_copies = 0

    def exchange(self, round: int, outgoing: Messages, protocol: ConsensusRounds) -> Delivery:
        got = self.inner.exchange(round, outgoing, protocol)
        for sent, index, _ in got.parts:
            self.copies += int(index.size)
            if sent.claims is not None:
                self.claim_copies += sum(len(sent.claims[b]) for b in index.tolist())
        return got


# --- one run ------------------------------------------------------------------------------------


class SharedMotion:
    """A generated core whose ``simulate`` keeps every row's samples until :meth:`clear`: the
    arms of a run, and the truth, verify the same candidate modes from the same measured states
    (and the same states of the measurements' uncertainty boxes), so each row is integrated once
    per period. Every operation of the RK4 being elementwise (:mod:`rulec.runtime.motion`), a
    row integrated alone or in any batch gives the same numbers. Everything else is the core's."""

    def __init__(self, core: Any) -> None:
        self._core = core
        self._memo: dict[tuple[int, bytes, bytes, int], NDArray[np.float64]] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._core, name)

    def clear(self) -> None:
        self._memo.clear()

    def simulate(self, mode: Any, Q0: Any, P: Any, substeps: int | None = None) -> Any:
        """As the core's ``simulate`` on a batch (B,) of rows, each row computed once."""
        n = int(self._core.SUBSTEPS if substeps is None else substeps)
        m = np.asarray(mode)
        q, p = np.asarray(Q0, dtype=np.float64), np.asarray(P, dtype=np.float64)
        if m.ndim != 1 or q.ndim != 2 or p.ndim != 2:
            return self._core.simulate(mode, Q0, P, n)
        keys = [
            (int(a), b.tobytes(), c.tobytes(), n) for a, b, c in zip(m.tolist(), q, p, strict=True)
        ]
        memo = self._memo
        todo = [i for i, k in enumerate(keys) if k not in memo]
        if todo:
            new = np.asarray(self._core.simulate(m[todo], q[todo], p[todo], n), dtype=np.float64)
            for i, row in zip(todo, new, strict=True):
                memo[keys[i]] = row
        return np.stack([memo[k] for k in keys]) if keys else self._core.simulate(m, q, p, n)


@dataclass(frozen=True)
class ArmSummary:
    """What one arm (consensus) of a run showed (module docstring for the definitions)."""

    verdicts: int  # judged (observer, target, period) by correct observers
    uncertain: int
    wrong: int
    framed: int
    excused: int
    false_alarms: int  # misbehaving verdicts on robots that never misbehave
    detection: int | None  # first period ≥ the deviation a correct observer flagged the culprit
    periods: int
    rounds: int  # summed over the periods
    copies: int  # bundle copies delivered, summed over the periods
    claim_copies: int
    signed: int
    verified: int
    checks: int
    alarms: int  # raised by correct robots
    excluded: int  # (correct robot, signer) exclusions at the end of the run
    lies: int  # bundle copies a liar replaced
    withheld: int  # bundle copies a liar did not send
    seconds: float = field(default=0.0, compare=False)  # in the consensus, over the periods
    wrong_examples: tuple[tuple[str, str, int, str, str], ...] = ()  # obs, tgt, k, got, truth


@dataclass(frozen=True)
class LiarRunSummary:
    """One run of a liar campaign: the scenario's facts, its liars and each arm's summary."""

    index: int
    seed: int
    agents: int
    noise: float
    behaviour: str
    description: str
    periods: int
    deviation: int | None
    f: int
    claims: str
    strategy: str
    liars: tuple[str, ...]
    strategies: tuple[str, ...]
    aims: tuple[str, ...]
    arms: tuple[tuple[str, ArmSummary], ...]
    seconds: float = field(default=0.0, compare=False)

    def arm(self, name: str) -> ArmSummary | None:
        return dict(self.arms).get(name)

    def latency(self, name: str) -> int | None:
        a = self.arm(name)
        if a is None or a.detection is None or self.deviation is None:
            return None
        return a.detection - self.deviation


@dataclass
class _Arm:
    """One arm's running state in a run: its monitor and protocol, what it counted."""

    name: str
    monitor: Monitor
    lying: bool
    protocol: ResilientProtocol | None = None
    states: dict[str, LiarState] = field(default_factory=dict)
    keys: CountingKeyring | None = None
    roster: CountingRoster | None = None
    verdicts: list[PeriodVerdicts] = field(default_factory=list)
    truth: list[Int] = field(default_factory=list)
    rounds: int = 0
    copies: int = 0
    claim_copies: int = 0
    alarms: int = 0
    lies: int = 0
    withheld: int = 0
    seconds: float = 0.0


def simulate_arms(
    scenario: Scenario, model: Model, package: Any, setup: LiarSetup, session: str = ""
) -> tuple[World, list[Snapshot], dict[str, _Arm]]:
    """A scenario and its liars → the world, its snapshots and the three arms (module
    docstring), each judged period by period, with the truth's verdicts of its own memory."""
    world = World(scenario, model, package)
    # The reference integration: the arms share the table of every mode's reference path.
    sensing = monitors_for(world, package, False, False, integration="reference")
    motion = SharedMotion(sensing.monitor.core)
    kappa = len(sensing.core.REGIONS)
    ring, _ = simulation_keys(scenario.names, seed=scenario.seed, team=TEAM)
    arms: dict[str, _Arm] = {}
    claims = setup.claims
    for name in ARMS:
        if name == "on" and claims == "off":
            continue
        mode = claims if name == "on" else "off"
        monitor = (
            sensing.monitor
            if name == "honest"
            else monitors_for(world, package, False, False, integration="reference").monitor
        )
        monitor.core = motion
        arm = _Arm(name, monitor, lying=name != "honest")
        if name == "on":
            arm.keys = CountingKeyring(ring)
            arm.roster = CountingRoster(TEAM, ring.roster(TEAM).keys)
            arm.protocol = ResilientProtocol(
                kappa,
                setup.f,
                signed=claims == "signed",
                keys=arm.keys if claims == "signed" else None,
                roster=arm.roster if claims == "signed" else None,
                team=TEAM,
                session=session,
                resend=False,
            )
        if arm.lying:
            arm.states = {
                x.robot: LiarState(
                    x,
                    kappa,
                    mode,
                    keys=arm.keys if mode == "signed" else None,
                    team=TEAM,
                    session=session,
                    period_s=world.period,
                )
                for x in setup.liars
            }
        arms[name] = arm
    rng = np.random.default_rng(scenario.seed)
    periods = max(1, math.floor(scenario.duration / world.period + 1e-9))
    snaps = []
    for k in range(periods):
        motion.clear()
        d = world.decide(k)
        start = world.start(d)
        comm = CachedLinks(links(scenario.names, d.pose[:, :2], scenario.comm_range, None))
        obs, noise = sensing.observe(d, start, rng, scenario.substeps)
        own = sensing.monitor.sense(obs)
        snap, table = _move_and_predict(world, motion, d, own, scenario.substeps)
        snaps.append(snap)
        tgt = np.asarray(obs.target, dtype=np.int64)
        truth_bits = np.asarray(d.subevents, dtype=bool)[tgt]
        exact = replace(own, agreed=truth_bits, known=np.ones_like(truth_bits))
        measured = snap.positions[tgt] + noise
        for arm in arms.values():
            t0 = time.perf_counter()
            agreed = _agree(arm, own, comm, kappa)
            arm.seconds += time.perf_counter() - t0
            truth = _judge(copy.copy(arm.monitor), exact, measured, table)
            got = _judge(arm.monitor, agreed, measured, table)
            if not (
                np.array_equal(truth.observer, got.observer)
                and np.array_equal(truth.target, got.target)
            ):
                raise AssertionError("the truth's verdicts are not of the same pairs")
            arm.verdicts.append(got)
            arm.truth.append(np.asarray(truth.verdict, dtype=np.int64))
    return world, snaps, arms


def _move_and_predict(
    world: World, motion: SharedMotion, d: Decision, kn: Knowledge, substeps: int
) -> tuple[Snapshot, NDArray[np.float64]]:
    """The world's motion over period d.k and the predicted path of every mode of every
    measured pair (B, NM, S + 1, 2), in one RK4 batch as
    :func:`rulec.sim.monitors.step_together`: the paths depend on the measured states, not on
    the knowledge, so every arm's verdicts (and the truth's) take theirs from this table."""
    core, n = motion, world.P.shape[0]
    obs = kn.observations
    pairs, modes = int(np.asarray(obs.target).size), len(core.MODES)
    rows = np.repeat(np.arange(pairs, dtype=np.int64), modes)
    mode = np.concatenate([d.mode, np.tile(np.arange(modes, dtype=np.int64), pairs)])
    Q0 = np.concatenate([d.state, np.asarray(obs.state, dtype=np.float64)[rows]])
    target_params = np.asarray(kn.P, dtype=np.float64)[np.asarray(obs.target, dtype=np.int64)]
    P = np.concatenate([world.P, target_params[rows]])
    samples = integrate_by_mode(core, mode, Q0, P, substeps)
    samples[:n] = world.bias(d, samples[:n])
    positions = positions_by_mode(core, mode, samples, P, world.xy)
    snap = world.move(d, samples[:n].copy(), positions[:n].copy())
    table = positions[n:].reshape(pairs, modes, *positions.shape[1:])
    return snap, table


def _judge(m: Monitor, kn: Knowledge, measured: Any, table: NDArray[np.float64]) -> PeriodVerdicts:
    """A monitor's verdicts of a period from a knowledge, the paths taken from ``table``."""
    cand = m.candidates(kn)
    return m.judge(cand, table[cand.rows, cand.modes], measured)


def _agree(arm: _Arm, kn: Knowledge, comm: CachedLinks, kappa: int) -> Knowledge:
    """One arm's consensus of a period (the fixed point for ``honest``)."""
    if arm.name == "honest":
        return arm.monitor.agree(kn, comm)
    protocol: ConsensusRounds = arm.protocol if arm.protocol is not None else Protocol(kappa)
    liars = Liars(InProcessTransport(comm), arm.states)
    tap = Tap(liars)
    agreed = arm.monitor.agree(kn, comm, transport=tap, protocol=protocol)
    arm.rounds += int(getattr(protocol, "round", 0))
    arm.copies += tap.copies
    arm.claim_copies += tap.claim_copies
    arm.lies += liars.counts["lies"]
    arm.withheld += liars.counts["withheld"]
    if isinstance(protocol, ResilientProtocol):
        # a liar's own protocol sees its lies come back: its alarms are not a correct robot's
        arm.alarms += sum(a.robot not in arm.states for a in protocol.alarms)
    return agreed


def summarise_arm(
    arm: _Arm, scenario: Scenario, setup: LiarSetup, deviation: int | None, examples: int = 5
) -> ArmSummary:
    """An arm's verdicts and counts over a run → its ArmSummary."""
    names = scenario.names
    liars = {names.index(n) for n in setup.names}
    never = np.array([not a.behaviour.misbehaving for a in scenario.agents])
    culprits = [i for i, a in enumerate(scenario.agents) if a.behaviour.misbehaving]
    verdicts = uncertain = wrong = framed = excused = alarms = 0
    detection: int | None = None
    shown: list[tuple[str, str, int, str, str]] = []
    from rulec.runtime.verify import VERDICTS

    for k, (v, truth) in enumerate(zip(arm.verdicts, arm.truth, strict=True)):
        obs, tgt = np.asarray(v.observer), np.asarray(v.target)
        verdict = np.asarray(v.verdict)
        correct = ~np.isin(obs, list(liars))
        verdicts += int(correct.sum())
        uncertain += int((correct & (verdict == UNCERTAIN)).sum())
        bad = correct & (verdict != UNCERTAIN) & (verdict != truth)
        wrong += int(bad.sum())
        framed += int((bad & (verdict == MISBEHAVING)).sum())
        excused += int((bad & (verdict == COOPERATIVE)).sum())
        alarms += int((correct & (verdict == MISBEHAVING) & never[tgt]).sum())
        for r in np.flatnonzero(bad)[: max(0, examples - len(shown))].tolist():
            shown.append(
                (
                    names[int(obs[r])],
                    names[int(tgt[r])],
                    k,
                    VERDICTS[int(verdict[r])],
                    VERDICTS[int(truth[r])],
                )
            )
        if culprits and detection is None and deviation is not None and k >= deviation:
            hit = correct & (tgt == culprits[0]) & (verdict == MISBEHAVING)
            if hit.any():
                detection = k
    excluded = 0
    if arm.protocol is not None:
        gone = arm.protocol.excluded.items()
        excluded = sum(len(s) for r, s in gone if r not in arm.states)
    return ArmSummary(
        verdicts=verdicts,
        uncertain=uncertain,
        wrong=wrong,
        framed=framed,
        excused=excused,
        false_alarms=alarms,
        detection=detection,
        periods=len(arm.verdicts),
        rounds=arm.rounds,
        copies=arm.copies,
        claim_copies=arm.claim_copies,
        signed=arm.keys.signed if arm.keys is not None else 0,
        verified=arm.roster.checked if arm.roster is not None else 0,
        checks=arm.roster.calls if arm.roster is not None else 0,
        alarms=arm.alarms,
        excluded=excluded,
        lies=arm.lies,
        withheld=arm.withheld,
        seconds=arm.seconds,
        wrong_examples=tuple(shown),
    )


def _deviation(world: World, snaps: Sequence[Snapshot], c: int) -> int | None:
    """The first period robot c's mode differed from the rules' choice or its heading bias was
    active (as :mod:`rulec.sim.campaign`)."""
    from rulec.sim.campaign import _deviation as first

    return first(world, snaps, c)[0]


# --- the campaign ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class LiarPlan:
    """What every run of a liar campaign shares."""

    ruleset: Path
    seed: int
    liars: int | None = None
    f: int | tuple[int, ...] | None = None
    strategy: str | None = None
    claims: str = "signed"
    noise_max: float | None = None
    periods: int | None = None  # the first periods of each run only (None: the whole run)


def _load(ruleset: Path) -> tuple[Model, Any]:
    """The ruleset's model and monitor, loaded once per process and version of its text (the
    plain campaign's cache, keyed by path and sha256: an edited file is compiled again)."""
    return load_compiled(ruleset)


def run_one(plan: LiarPlan, index: int) -> LiarRunSummary:
    """Run ``index`` of a liar campaign → its summary (in any process)."""
    model, package = _load(plan.ruleset)
    t0 = time.perf_counter()
    scenario = scenario_for(model, plan.ruleset, plan.seed, index, plan.noise_max)
    if plan.periods is not None:
        short = min(scenario.duration, plan.periods * period_of(model))
        scenario = replace(scenario, duration=short)
    setup = draw_liars(
        scenario,
        plan.seed,
        index,
        liars=plan.liars,
        f=plan.f,
        strategy=plan.strategy,
        claims=plan.claims,
    )
    world, snaps, arms = simulate_arms(scenario, model, package, setup, session=f"run {index}")
    culprits = [i for i, a in enumerate(scenario.agents) if a.behaviour.misbehaving]
    deviation = _deviation(world, snaps, culprits[0]) if culprits else None
    kind = scenario.agents[culprits[0]].behaviour.kind if culprits else "none"
    return LiarRunSummary(
        index=index,
        seed=scenario.seed,
        agents=len(scenario.agents),
        noise=scenario.noise,
        behaviour=kind,
        description=scenario.description,
        periods=len(snaps),
        deviation=deviation,
        f=setup.f,
        claims=setup.claims,
        strategy=setup.strategy,
        liars=tuple(x.robot for x in setup.liars),
        strategies=tuple(x.strategy for x in setup.liars),
        aims=setup.aims,
        arms=tuple(
            (name, summarise_arm(arm, scenario, setup, deviation)) for name, arm in arms.items()
        ),
        seconds=time.perf_counter() - t0,
    )


def _run_block(plan: LiarPlan, indices: Sequence[int]) -> list[LiarRunSummary]:
    return [run_one(plan, i) for i in indices]


def run_liar_campaign(
    ruleset: str | Path,
    runs: int,
    seed: int = 0,
    jobs: int | None = None,
    *,
    liars: int | None = None,
    f: int | Sequence[int] | None = None,
    strategy: str | None = None,
    claims: str = "signed",
    noise_max: float | None = None,
    periods: int | None = None,
    progress: bool = False,
) -> LiarCampaignResult:
    """A ruleset file and a number of runs → the LiarCampaignResult (runs in order; the same
    for any ``jobs``, default os.cpu_count(); 1 runs in this process). ``liars``, ``f`` (a
    number, or several to draw each run's from), ``strategy`` (a strategy or ``mix``),
    ``claims`` (``signed``, ``unsigned`` or ``off``): see the module docstring; ``periods``:
    only the first periods of each run (None: whole runs); ValueError for a value out of
    range."""
    if claims not in CLAIMS:
        raise ValueError(f"claims is one of {', '.join(CLAIMS)}, not {claims!r}")
    if strategy is not None and strategy != "mix" and strategy not in STRATEGIES:
        known = ", ".join((*STRATEGIES, "mix"))
        raise ValueError(f"unknown liar strategy {strategy!r} (known: {known})")
    if liars is not None and liars < 0:
        raise ValueError(f"the number of liars is >= 0, not {liars}")
    fs = None if f is None else (f if isinstance(f, int) else tuple(int(x) for x in f))
    if fs is not None and (fs == () or min((fs,) if isinstance(fs, int) else fs) < 0):
        raise ValueError(f"f is a number of liars >= 0 (or several), not {f!r}")
    if periods is not None and periods < 1:
        raise ValueError(f"periods is None (whole runs) or >= 1, not {periods}")
    plan = LiarPlan(Path(ruleset).resolve(), seed, liars, fs, strategy, claims, noise_max, periods)
    model, _ = _load(plan.ruleset)
    if model.name not in GENERATORS:
        scenario_for(model, plan.ruleset, seed, 0)  # raises with the list of known rulesets
    jobs = max(1, jobs or os.cpu_count() or 1)
    bar = Progress(runs, label=f"{model.name} liars ") if progress else None
    t0 = time.perf_counter()
    summaries = sorted(_execute(plan, runs, jobs, bar), key=lambda r: r.index)
    wall = time.perf_counter() - t0
    return LiarCampaignResult(
        model.name, seed, jobs, accuracy_of(model), claims, tuple(summaries), wall
    )


def _execute(
    plan: LiarPlan, runs: int, jobs: int, bar: Progress | None
) -> Iterator[LiarRunSummary]:
    """The runs' summaries, in completion order, in this process or in ``jobs`` workers."""
    if jobs == 1 or runs <= 1:
        for i in range(runs):
            yield run_one(plan, i)
            if bar is not None:
                bar.advance()
        return
    blocks = [list(range(lo, min(lo + BLOCK, runs))) for lo in range(0, runs, BLOCK)]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures: list[Future[list[LiarRunSummary]]] = [
            pool.submit(_run_block, plan, b) for b in blocks
        ]
        try:
            for fut in as_completed(futures):
                done = fut.result()
                if bar is not None:
                    bar.advance(len(done))
                yield from done
        except BaseException:
            pool.shutdown(cancel_futures=True)
            raise


# --- the result ---------------------------------------------------------------------------------


def aggregate(label: str, runs: Sequence[LiarRunSummary]) -> dict[str, Any]:
    """Runs → per arm: verdicts, wrong (framed / excused), false alarms, uncertain share,
    detection (of the runs whose culprit the honest arm detected), latency (mean, and mean
    excess over the honest arm's), costs per period."""
    out: dict[str, Any] = {"group": label, "runs": len(runs)}
    out["liars_mean"] = float(np.mean([len(r.liars) for r in runs])) if runs else 0.0
    honest = [r for r in runs if r.latency("honest") is not None]
    for name in ARMS:
        got = [(r, a) for r in runs if (a := r.arm(name)) is not None]
        if not got:
            continue
        periods = sum(a.periods for _, a in got) or 1
        verdicts = sum(a.verdicts for _, a in got)
        lat = [x for r in honest if (x := r.latency(name)) is not None]
        extra = [
            x - (r.latency("honest") or 0) for r in honest if (x := r.latency(name)) is not None
        ]
        out[name] = {
            "verdicts": verdicts,
            "wrong": sum(a.wrong for _, a in got),
            "wrong_runs": sum(a.wrong > 0 for _, a in got),
            "framed": sum(a.framed for _, a in got),
            "excused": sum(a.excused for _, a in got),
            "false_alarms": sum(a.false_alarms for _, a in got),
            "uncertain_share": sum(a.uncertain for _, a in got) / verdicts if verdicts else 0.0,
            "detected": sum(r.latency(name) is not None for r, _ in got),
            "detected_of_honest": len(lat),
            "honest_detected": len(honest),
            "detection_rate": len(lat) / len(honest) if honest else None,
            "latency_mean": float(np.mean(lat)) if lat else None,
            "latency_max": int(max(lat)) if lat else None,
            "extra_latency_mean": float(np.mean(extra)) if extra else None,
            "rounds": sum(a.rounds for _, a in got) / periods,
            "copies": sum(a.copies for _, a in got) / periods,
            "claim_copies": sum(a.claim_copies for _, a in got) / periods,
            "signed": sum(a.signed for _, a in got) / periods,
            "verified": sum(a.verified for _, a in got) / periods,
            "checks": sum(a.checks for _, a in got) / periods,
            "ms": 1e3 * sum(a.seconds for _, a in got) / periods,
            "alarms": sum(a.alarms for _, a in got),
            "excluded": sum(a.excluded for _, a in got),
        }
    return out


_NONE = ArmSummary(0, 0, 0, 0, 0, 0, None, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.0)


@dataclass(frozen=True)
class LiarCampaignResult:
    """The runs of a liar campaign, in run order, and how it was run."""

    ruleset: str
    seed: int
    jobs: int
    accuracy: float
    claims: str
    runs: tuple[LiarRunSummary, ...]
    wall: float = field(default=0.0, compare=False)

    def by_f(self) -> list[dict[str, Any]]:
        """One aggregate row per f present, then all runs."""
        fs = sorted({r.f for r in self.runs})
        rows = [aggregate(f"f = {f}", [r for r in self.runs if r.f == f]) for f in fs]
        return [*rows, aggregate("all", list(self.runs))]

    def by_strategy(self) -> list[dict[str, Any]]:
        """One aggregate row per (f ≥ 1, strategy) present, liars in the run."""
        out = []
        for f in sorted({r.f for r in self.runs if r.f >= 1}):
            for s in (*STRATEGIES, "mix"):
                rs = [r for r in self.runs if r.f == f and r.strategy == s and r.liars]
                if rs:
                    out.append(aggregate(f"f = {f}, {s}", rs))
        return out

    def by_aim(self) -> list[dict[str, Any]]:
        """One aggregate row per aim of the liars (runs whose liars share one aim)."""
        out = []
        for aim in AIMS:
            rs = [r for r in self.runs if r.liars and set(r.aims) == {aim}]
            if rs:
                out.append(aggregate(aim, rs))
        return out

    @property
    def wrong_runs(self) -> list[LiarRunSummary]:
        """Runs in which the resilient arm gave a wrong verdict."""
        return [r for r in self.runs if (r.arm("on") or _NONE).wrong > 0]

    def table(self) -> str:
        return format_table(self)

    def to_json(self) -> dict[str, Any]:
        return {
            "ruleset": self.ruleset,
            "seed": self.seed,
            "jobs": self.jobs,
            "claims": self.claims,
            "wall_seconds": round(self.wall, 3),
            "accuracy": self.accuracy,
            "by_f": self.by_f(),
            "by_strategy": self.by_strategy(),
            "by_aim": self.by_aim(),
            "runs": [_run_json(r) for r in self.runs],
        }

    def write(self, out: Path) -> list[Path]:
        """liar_campaign.json, liar_campaign.txt and liar_campaign.png into ``out``; the files
        written. Raises OutputError before writing anything if ``out`` is a folder rulec did
        not write."""
        from rulec.report.figures import render
        from rulec.report.folders import check_folder, claim

        check_folder(out)
        claim(out, "campaign")
        files = [out / "liar_campaign.json", out / "liar_campaign.txt", out / "liar_campaign.png"]
        files[0].write_text(json.dumps(self.to_json(), indent=1) + "\n", encoding="utf-8")
        files[1].write_text(self.table() + "\n", encoding="utf-8")
        files[2].write_bytes(render(lambda fig: _draw(fig, self), 13.0, 8.0))
        return files


def _run_json(r: LiarRunSummary) -> dict[str, Any]:
    d = asdict(r)
    d["arms"] = {name: asdict(a) for name, a in r.arms}
    return d


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _num(x: float | None, fmt: str = ".2f") -> str:
    return "-" if x is None else format(x, fmt)


def format_table(c: LiarCampaignResult) -> str:
    """A LiarCampaignResult → Markdown tables: by f, by f and strategy, by aim; and the cost."""
    on = "resilient (" + c.claims + ")"
    head = (
        f"liar campaign {c.ruleset}: {len(c.runs)} runs, seed {c.seed}, {c.jobs} jobs, "
        f"{c.wall:.0f} s wall; arms: on = {on}, off = plain eq. (8) with the same liars, "
        "honest = plain eq. (8) without liars"
    )
    cols = (
        "| runs | group | liars | wrong on (framed / excused) | wrong off (framed / excused) "
        "| false alarms on / off | detected on / off / of honest | latency on / honest "
        "| extra latency on | uncertain on / off / honest |"
    )
    lines = [head, ""]
    for title, rows in (
        ("by f", c.by_f()),
        ("by f and strategy", c.by_strategy()),
        ("by aim", c.by_aim()),
    ):
        lines += [f"### {title}", "", cols, _rule(cols)]
        lines += [_row(r) for r in rows]
        lines.append("")
    cost = (
        "| group | arm | ms | rounds | bundle copies | claim copies | claims signed "
        "| verified (in process) | checks (on board) | alarms (runs' total) | exclusions |"
    )
    lines += ["### cost per period of the consensus", "", cost, _rule(cost)]
    for r in [*c.by_f(), *c.by_strategy()]:
        for name in ARMS:
            a = r.get(name)
            if a is None or name == "honest":
                continue
            lines.append(
                f"| {r['group']} | {name} | {a['ms']:.1f} | {a['rounds']:.2f} | {a['copies']:.1f} "
                f"| {a['claim_copies']:.1f} | {a['signed']:.1f} | {a['verified']:.1f} "
                f"| {a['checks']:.1f} | {a['alarms']} | {a['excluded']} |"
            )
    return "\n".join(lines)


def _rule(cols: str) -> str:
    return "|" + "---|" * (cols.count("|") - 1)


def _row(r: dict[str, Any]) -> str:
    on, off, honest = r.get("on"), r.get("off"), r.get("honest")

    def wrong(a: dict[str, Any] | None) -> str:
        return "-" if a is None else f"{a['wrong']} ({a['framed']} / {a['excused']})"

    def det(a: dict[str, Any] | None) -> str:
        return "-" if a is None else str(a["detected_of_honest"])

    h = honest["honest_detected"] if honest else 0
    cells = (
        str(r["runs"]),
        r["group"],
        f"{r['liars_mean']:.2f}",
        wrong(on),
        wrong(off),
        f"{on['false_alarms'] if on else '-'} / {off['false_alarms'] if off else '-'}",
        f"{det(on)} / {det(off)} / {h}",
        f"{_num(on['latency_mean'] if on else None)} / "
        f"{_num(honest['latency_mean'] if honest else None)}",
        _num(on["extra_latency_mean"] if on else None),
        f"{_pct(on['uncertain_share'] if on else None)} / "
        f"{_pct(off['uncertain_share'] if off else None)} / "
        f"{_pct(honest['uncertain_share'] if honest else None)}",
    )
    return "| " + " | ".join(cells) + " |"


# --- the plot -----------------------------------------------------------------------------------


def _draw(fig: Any, c: LiarCampaignResult) -> None:
    """Four panels: wrong verdicts per strategy (on, off); detection over the manifested runs and
    the share of uncertain verdicts per f, each arm a bar; the on arm's cost per period per f."""
    (ax1, ax2), (ax3, ax4) = fig.subplots(2, 2)
    rows = [r for r in c.runs if r.liars]
    strategies = [s for s in (*STRATEGIES, "mix") if any(r.strategy == s for r in rows)]
    arms = [a for a in ARMS if any(r.arm(a) is not None for r in c.runs)]
    wrong: dict[str, list[float]] = {
        a: [sum((r.arm(a) or _NONE).wrong for r in rows if r.strategy == s) for s in strategies]
        for a in arms
        if a != "honest"
    }
    _grouped(ax1, strategies, wrong, c.claims, [[f"{v:g}" for v in vs] for vs in wrong.values()])
    ax1.set_ylabel("wrong verdicts (correct observers)")
    ax1.set_title(f"wrong verdicts by liar strategy ({len(rows)} runs with liars)")
    ax1.tick_params(axis="x", labelrotation=20)
    groups = [(f"f = {f}", [r for r in c.runs if r.f == f]) for f in sorted({r.f for r in c.runs})]
    names = [g for g, _ in groups]
    rate: dict[str, list[float]] = {}
    labels: dict[str, list[str]] = {}
    unc: dict[str, list[float]] = {}
    for a in arms:
        rate[a], labels[a], unc[a] = [], [], []
        for _, rs in groups:
            seen = [r for r in rs if r.deviation is not None and r.behaviour != "none"]
            hit = [r for r in seen if r.latency(a) is not None]
            rate[a].append(100 * len(hit) / len(seen) if seen else 0.0)
            lat = [x for r in hit if (x := r.latency(a)) is not None]
            mean = f"{np.mean(lat):.1f}" if lat else "-"
            labels[a].append(f"{len(hit)}/{len(seen)}\nlat {mean}")
            judged = sum((r.arm(a) or _NONE).verdicts for r in rs)
            unc[a].append(100 * sum((r.arm(a) or _NONE).uncertain for r in rs) / max(1, judged))
    _grouped(ax2, names, rate, c.claims, list(labels.values()))
    ax2.set_ylim(0, 125)
    ax2.set_ylabel("detected / manifested runs [%]")
    ax2.set_title("culprit detected by a correct observer (mean latency, periods)")
    _grouped(ax3, names, unc, c.claims, [[f"{v:.1f}" for v in vs] for vs in unc.values()])
    ax3.set_ylabel("uncertain verdicts [%]")
    ax3.set_title("share of uncertain verdicts (correct observers)")
    if "on" in arms:
        agg = {g["group"]: g["on"] for g in c.by_f()[:-1] if "on" in g}
        cost = {
            "bundle copies": [agg[n]["copies"] for n in names],
            "claim copies": [agg[n]["claim_copies"] for n in names],
            "claims signed": [agg[n]["signed"] for n in names],
            "verified (in process)": [agg[n]["verified"] for n in names],
            "checks (on board)": [agg[n]["checks"] for n in names],
        }
        _grouped(ax4, names, cost, None, [[f"{v:.0f}" for v in vs] for vs in cost.values()])
        ax4.set_yscale("log")
        ax4.set_ylabel("per period (the whole team)")
        ax4.set_title(f"cost of the resilient consensus ({c.claims}) per period")


COLOURS = {"on": "#2ca02c", "off": "#d62728", "honest": "#1f77b4"}


def _grouped(
    ax: Any,
    names: list[str],
    series: dict[str, list[float]],
    claims: str | None,
    labels: list[list[str]],
) -> None:
    """Bars of several series side by side per name, each bar labelled on top."""
    width = 0.8 / max(1, len(series))
    xs = np.arange(len(names))
    palette = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b")
    for i, ((key, values), texts) in enumerate(zip(series.items(), labels, strict=True)):
        colour = COLOURS.get(key, palette[i % len(palette)]) if claims is not None else palette[i]
        label = _label(key, claims) if claims is not None else key
        bars = ax.bar(xs + (i - (len(series) - 1) / 2) * width, values, width, color=colour,
                      label=label)  # fmt: skip
        for bar, text in zip(bars, texts, strict=True):
            top = (bar.get_x() + bar.get_width() / 2, bar.get_height())
            ax.annotate(text, top, ha="center", va="bottom", fontsize=7)
    ax.set_xticks(xs, names)
    ax.legend(fontsize=8)


def _label(name: str, claims: str | None) -> str:
    return {
        "on": f"resilient ({claims})",
        "off": "plain eq. (8), liars",
        "honest": "plain eq. (8), no liars",
    }[name]
