"""The simulator's monitors: its sensing, from the true world, into :class:`rulec.Monitor`.

Input per period: the true world (a :class:`~rulec.sim.world.Snapshot`), the communication links
(a dense adjacency matrix or :class:`~rulec.runtime.links.Links`) and a seeded random generator.
This module is the *source* of the measurements; everything the monitors conclude from them is
:class:`rulec.runtime.monitor.Monitor`'s:

1. **sensing** (here): every observer measures the positions of the agents in its footprint with
   its own Gaussian noise sample (its own position exactly); the target's heading and its other
   states come from its broadcast (the paper's trusted platform), its position is measured. Each
   observer draws, for each target, one sample per agent around it, so that the numbers are
   those of the monitors before they were split from the simulator;
2. **lower approximation**, **consensus**, **successors**, **prediction**, **verification** and
   the **verdicts**, alone and after consensus: ``Monitor.sense``, ``agree``, ``candidates``,
   ``judge`` (docs/MONITOR.md).

:func:`step_together` integrates the world's motion and the monitors' predictions of the
reference scheme in one RK4 batch (those of the controlled scheme apart): the Monitor says which
candidate paths to predict and judges the paths it is given. Each path gives the same numbers as
the direct computation on the same kernel path (tests/test_sim_campaign.py; under
``RULEC_KERNELS=auto`` a batch's size chooses the path, rulec.runtime.jit.use). An optional
``timings`` dict accumulates the wall time of each stage (:data:`STAGES`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.monitoring import position_states
from rulec.runtime import jit, sensing
from rulec.runtime.faults import FaultPlan, FaultyTransport
from rulec.runtime.links import CachedLinks, Links, MatrixLinks
from rulec.runtime.monitor import STAGES as MONITOR_STAGES
from rulec.runtime.monitor import (
    Agent,
    Candidates,
    Knowledge,
    Monitor,
    Observations,
    PeriodVerdicts,
    stage,
)
from rulec.runtime.motion import integrate_by_mode, motion_by_mode, positions_by_mode
from rulec.runtime.protocol import ConsensusRounds, InProcessTransport, Protocol, Transport
from rulec.runtime.resilient import ResilientProtocol
from rulec.sim.liar_table import Resilience
from rulec.sim.liars import LiarPlan, Liars, LiarState
from rulec.sim.perturb import missing
from rulec.sim.result import FaultRecord, ResilienceRecord
from rulec.sim.world import Decision, Snapshot, World
from rulec.sim.world_table import WorldPlan

__all__ = [
    "STAGES",
    "Monitors",
    "PeriodVerdicts",
    "monitors_for",
    "stage",
    "step_together",
]

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]
Rng = np.random.Generator
STAGES = ("pairs", "sensing", *MONITOR_STAGES)
"""The stages timed by ``Monitors`` (its sensing, then the Monitor's own); :func:`step_together`
adds world, comm, motion+prediction."""
KEPT = ("bundles sent", "rows sent", "bundles received")
"""The protocol's counts that are not drops."""


@dataclass
class Monitors:
    """The monitors of a simulated team: the simulator's sensing and the team's :class:`Monitor`
    (which remembers the modes each target may be in)."""

    monitor: Monitor
    P: Float  # (N, NP) the agents' parameter rows, in the scenario's order
    noise: float  # σ of every measured position, each axis
    names: tuple[str, ...]
    period_s: float
    faults: FaultPlan | None = None  # the consensus through it; crashed robots judge nothing
    fault_log: list[FaultRecord] = field(default_factory=list)  # one record per period
    world: WorldPlan | None = None  # a `[world]` table: its dropouts and blackouts
    resilience: Resilience | None = None  # which consensus, with a `[resilience]` table
    liars: LiarPlan | None = None  # who lies, with `[liars]` tables
    seed: int = 0  # of the scenario: the simulated team's keys
    resilience_log: list[ResilienceRecord] = field(default_factory=list)  # one per period
    _protocol: ResilientProtocol | None = field(default=None, init=False, repr=False)
    _liar_states: dict[str, LiarState] | None = field(default=None, init=False, repr=False)
    _team_keys: tuple[Any, Any] | None = field(default=None, init=False, repr=False)
    sensor_reach: float = field(init=False)
    region_reach: float = field(init=False)

    def __post_init__(self) -> None:
        self.sensor_reach, self.region_reach = sensing.reaches(self.core, self.P)

    @property
    def core(self) -> Any:
        return self.monitor.core

    @property
    def timings(self) -> dict[str, float] | None:
        return self.monitor.timings

    @property
    def margin(self) -> float:
        """3 standard deviations of a measured position (2-D), LANGUAGE.md §4.6."""
        return float(sensing.margin(np.float64(self.noise)))

    def step(self, snap: Snapshot, adjacency: Bool | Links, rng: Rng) -> PeriodVerdicts:
        """One period of every monitor: the world, the links (a dense (N, N) adjacency or
        Links) and the noise generator → the verdicts of every measured pair."""
        links = MatrixLinks(adjacency) if isinstance(adjacency, np.ndarray) else adjacency
        substeps = snap.samples.shape[1] - 1
        cand, noise = self.sense(snap, snap.positions[:, 0], links, rng, substeps)
        with stage(self.timings, "prediction"):
            paths, errors = self.monitor.predict_with_errors(cand)
        return self.verify(cand, noise, snap.positions, paths, errors=errors)

    def sense(
        self, d: Decision, start: Float, links: Links, rng: Rng, substeps: int
    ) -> tuple[Candidates, Float]:
        """The world at t_k, the true positions (N, 2) where the period's paths start, the links
        and the noise generator → the Monitor's candidates and the errors (B, S + 1, 2) of the
        measured paths of its pairs."""
        obs, noise = self.observe(d, start, rng, substeps)
        m = self.monitor
        cached = CachedLinks(links)
        if self.faults is None and self.resilience is None and self.liars is None:
            kn = m.agree(m.sense(obs), cached, transport=InProcessTransport(cached))
        else:
            kn = self._agree_through(self.faults, m.sense(obs), cached)
        return m.candidates(kn), noise

    @property
    def claims(self) -> str:
        """The consensus run: ``signed``, ``unsigned`` or ``off`` (plain eq. (8))."""
        return "off" if self.resilience is None else self.resilience.claims

    def _consensus(self, kappa: int) -> ConsensusRounds:
        """The period's protocol: eq. (8) afresh, or the run's resilient one (it keeps whom
        each robot excluded from one period to the next)."""
        if self.claims == "off":
            return Protocol(kappa)
        if self._protocol is None:
            assert self.resilience is not None
            keys, roster = self._keys()
            reliable = self.faults is None or self.faults.faultless
            self._protocol = ResilientProtocol(
                kappa,
                self.resilience.f,
                signed=self.claims == "signed",
                keys=keys,
                roster=roster,
                team="rulec" if roster is None else roster.team,
                resend=not reliable,
            )
        return self._protocol

    def _keys(self) -> tuple[Any, Any]:
        """The team's keyring and roster (signed claims), None otherwise."""
        if self.claims != "signed":
            return None, None
        if self._team_keys is None:
            from rulec.runtime.keys import simulation_keys
            from rulec.sim.liar_table import team_keys

            folder = None if self.resilience is None else self.resilience.keys
            if folder is None:
                self._team_keys = simulation_keys(self.names, self.seed)
            else:
                self._team_keys = team_keys(folder, self.names)
        return self._team_keys

    def _lying(self, kappa: int) -> dict[str, LiarState]:
        """Each liar's state, made once a run."""
        if self._liar_states is None:
            keys, roster = self._keys()
            plan = self.liars or LiarPlan()
            team = "rulec" if roster is None else roster.team
            self._liar_states = {
                x.robot: LiarState(
                    x, kappa, self.claims, keys=keys, team=team, period_s=plan.period
                )
                for x in plan.liars
            }
        return self._liar_states

    def _agree_through(self, plan: FaultPlan | None, kn: Knowledge, links: Links) -> Knowledge:
        """The consensus of the period run by every robot's protocol (eq. (8) or the resilient
        one) over the in-process transport, its liars lying, through the fault plan (if any);
        what it did is appended to ``fault_log`` and ``resilience_log``."""
        kappa = int(kn.x.shape[1])
        p = self._consensus(kappa)
        liars = self._lying(kappa)
        transport: Transport = InProcessTransport(links)
        lying = Liars(transport, liars) if liars else None
        if lying is not None:
            transport = lying
        faulty = FaultyTransport(transport, plan) if plan is not None else None
        agreed = self.monitor.agree(kn, links, transport=faulty or transport, protocol=p)
        if self.resilience is not None or self.liars is not None:
            self._record_resilience(kn.observations.k, p, lying)
        if faulty is None or plan is None:
            return agreed
        faulty.end_period()
        obs = kn.observations
        own, tgt = np.asarray(obs.observer, dtype=np.int64), np.asarray(obs.target, dtype=np.int64)
        decided = np.full(own.size, -1, dtype=np.int64)
        r_obs, r_tgt, _, _, r_decided = p.rows()  # sorted by observer, then target
        if r_obs.size:
            n = len(obs.ids)
            keys, want = r_obs * n + r_tgt, own * n + tgt
            at = np.minimum(np.searchsorted(keys, want), keys.size - 1)
            hit = keys[at] == want
            decided[hit] = r_decided[at[hit]]
        down = plan.down_mask(self.names, obs.k)
        self.fault_log.append(
            FaultRecord(
                obs.k,
                tuple(name for name, d in zip(self.names, down, strict=True) if d),
                dict(faulty.counts),
                {k: v for k, v in p.counts.items() if k not in KEPT},
                own,
                tgt,
                decided,
            )
        )
        return agreed

    def _record_resilience(self, k: int, p: ConsensusRounds, lying: Liars | None) -> None:
        """What the period's consensus refused and raised, and what the liars did."""
        now = dict(lying.counts) if lying is not None else {}  # a transport of the period
        active = () if self.liars is None else tuple(x.robot for x in self.liars.active(k))
        # a liar's own monitor sees its lies come back: what it raises is not a correct robot's
        alarms = tuple(a for a in getattr(p, "alarms", ()) if a.robot not in active)
        excluded = getattr(p, "excluded", {})
        self.resilience_log.append(
            ResilienceRecord(
                k,
                self.claims,
                0 if self.resilience is None else self.resilience.f,
                active,
                {c: now.get(c, 0) for c in ("lies", "withheld")},
                {c: n for c, n in sorted(p.counts.items()) if c not in KEPT},
                tuple(
                    (a.kind, a.robot, a.target, int(a.subevent), tuple(a.signers)) for a in alarms
                ),
                {r: tuple(sorted(s)) for r, s in sorted(excluded.items()) if s},
            )
        )

    def verify(
        self,
        cand: Candidates,
        noise: Float,
        positions: Float,
        paths: Float,
        ends: Float | None = None,
        errors: Float | None = None,
    ) -> PeriodVerdicts:
        """The errors (B, S + 1, 2) of the measured paths (:meth:`sense`'s, overwritten by the
        measured paths), the true positions (N, S + 1, 2) of the period, and the paths
        (C, S + 1, 2) of the candidates' rows and modes (and their states at the period's end
        (C, NS), if known, and their errors (C,), None: 0) → the verdicts."""
        with stage(self.timings, "verification"):
            measured = _measured(positions, np.asarray(cand.observations.target), noise)
        return self.monitor.judge(cand, paths, measured, ends, errors)

    def observe(
        self, d: Decision, start: Float, rng: Rng, substeps: int
    ) -> tuple[Observations, Float]:
        """Sensing: the world at t_k → every observer's measurements of the targets it measures
        (without their paths, which the world has not yet moved along) and the errors of the
        measured paths (B, S + 1, 2)."""
        with stage(self.timings, "pairs"):
            obs, tgt = self._pairs(d)
        with stage(self.timings, "sensing"):
            noise = self._noise(rng, (obs.size, substeps + 1, 2))
            tpose = d.pose[tgt]  # a new array (the gather)
            tpose[:, :2] = start[tgt] + noise[:, 0]
        with stage(self.timings, "lower"):
            row, xy = self._seen(d, obs, tgt, rng)
        with stage(self.timings, "successors"):
            q0 = self._broadcast_state(d, tgt, tpose[:, :2])
        # A crashed robot judges nothing, and a missing measurement is not judged: those pairs
        # go (the noise was drawn for them, so that the other pairs measure as they would
        # without the crash or the dropout).
        up = np.ones(obs.size, dtype=bool)
        if self.faults is not None and self.faults.crashes:
            up &= ~self.faults.down_mask(self.names, d.k)[obs]
        if self.world is not None and self.world.drops:
            up &= ~missing(self.world, self.names, d.k, self.period_s, obs, tgt)
        if not up.all():
            index = np.cumsum(up) - 1
            seen = up[row]
            row, xy = index[row[seen]], xy[seen]
            obs, tgt, tpose, q0, noise = obs[up], tgt[up], tpose[up], q0[up], noise[up]
        return self._observations(d, obs, tgt, tpose, q0, row, xy, substeps), noise

    # --- sensing ---------------------------------------------------------------------------------

    def _observations(
        self,
        d: Decision,
        obs: Int,
        tgt: Int,
        tpose: Float,
        q0: Float,
        row: Int,
        xy: Float,
        substeps: int | None = None,
    ) -> Observations:
        return Observations(
            k=d.k,
            t=d.k * self.period_s,
            ids=self.names,
            observer=obs,
            target=tgt,
            pose=tpose,
            state=q0,
            sigma=np.full(obs.size, self.noise),
            observer_pose=d.pose[obs],
            seen_pair=row,
            seen_pose=xy,
            seen_sigma=np.full(row.size, self.noise),
            substeps=substeps,
            finite=False,  # IEEE arithmetic: a law past the float range gives inf or NaN
        )

    def _noise(self, rng: np.random.Generator, shape: tuple[int, ...]) -> Float:
        if self.noise <= 0:
            return np.zeros(shape)
        out: Float = rng.normal(0.0, self.noise, shape)
        return out

    def _pairs(self, d: Decision) -> tuple[Int, Int]:
        """Every (observer, target) pair in which the observer measures the target, sorted by
        target, then observer."""
        return sensing.pairs(self.core, d.pose, self.P, self.sensor_reach)

    def _seen(self, d: Decision, obs: Int, tgt: Int, rng: Rng) -> tuple[Int, Float]:
        """The agents each observer measures around each of its targets, the observer itself
        included: (pair (E,), measured position (E, 2)). The noise is drawn for the padded slots
        of every pair (W agents around the target); the observer's own position is exact."""
        row, slot, other, width, _ = sensing.around(
            self.core, d.pose, self.P, obs, tgt, self.region_reach + self.margin
        )
        noise = self._noise(rng, (obs.size, width, 2))
        # Positions with noise; headings and altitudes as broadcast (what occupant filters read).
        if jit.use(row.size):
            from rulec.runtime import measured

            return row, measured.positions(d.pose, other, row, slot, obs, noise)
        error = noise.reshape(-1, 2)[row * width + slot]  # = noise[row, slot]
        error[other == obs[row]] = 0.0
        xy = d.pose[other]
        xy[:, :2] += error
        return row, xy

    def _lower(self, d: Decision, obs: Int, tgt: Int, tpose: Float, rng: Rng) -> tuple[Bool, Bool]:
        """Lower approximation (B, NR) and where it is exact, of each observer's measurements of
        the agents around the target (the target's pose as measured: ``tpose``)."""
        row, xy = self._seen(d, obs, tgt, rng)
        q0 = self._broadcast_state(d, tgt, tpose[:, :2])
        kn = self.monitor.sense(self._observations(d, obs, tgt, tpose, q0, row, xy))
        return kn.x, kn.exact

    def _broadcast_state(self, d: Decision, tgt: Int, xy: Float) -> Float:
        q0 = d.state[tgt]  # a copy (an index array)
        if self.monitor.position_states is not None:
            ix, iy = self.monitor.position_states
            q0[:, ix], q0[:, iy] = xy[:, 0], xy[:, 1]
        return q0


GATHER = 2048  # pairs per block of _measured (a block's gathered positions stay in cache)


def _measured(positions: Float, target: Int, noise: Float) -> Float:
    """True positions (N, S + 1, 2), the pairs' targets (B,) and the errors of their measured
    paths (B, S + 1, 2) → the measured paths positions[target] + noise, written over ``noise``
    block by block (no gather of the whole batch, no array as large)."""
    for lo in range(0, target.size, GATHER):
        rows = slice(lo, lo + GATHER)
        np.add(positions[target[rows]], noise[rows], out=noise[rows])
    return noise


def step_together(
    world: World, monitors: Monitors, k: int, comm: Callable[[Float], Links], rng: Rng
) -> tuple[Snapshot, PeriodVerdicts]:
    """Period k of a world and its monitors, the same numbers as ``world.step(k)`` then
    ``monitors.step(snap, comm(snap.pose[:, :2]), rng)`` on the same kernel path. The world
    moves by the reference RK4; predictions under the reference scheme share its batch (half the
    Python-level integration steps), those of the controlled scheme (``Monitor.controlled``) are
    integrated apart, their errors going to the verification.

    ``comm``: positions (N, 2) at t_k → the links. Stage timings (world, comm, motion and
    prediction, and the monitors' own) go to ``monitors.timings``.
    """
    core, n, t = world.monitor.core, world.P.shape[0], monitors.timings
    with stage(t, "world"):
        d = world.decide(k)
        start = world.start(d)
    with stage(t, "comm"):
        links = comm(d.pose[:, :2])
    cand, noise = monitors.sense(d, start, links, rng, world.scenario.substeps)
    steps = world.scenario.substeps
    if monitors.monitor.controlled(steps):
        with stage(t, "motion+prediction"):
            samples = world.bias(d, integrate_by_mode(core, d.mode, d.state, world.P, steps))
            moved = positions_by_mode(core, d.mode, samples, world.P, world.xy)
            paths, errors = monitors.monitor.predict_with_errors(cand)
        with stage(t, "world"):
            snap = world.move(d, samples, moved)
        return snap, monitors.verify(cand, noise, snap.positions, paths, errors=errors)
    with stage(t, "motion+prediction"):
        rows, modes = cand.rows, cand.modes
        mode = np.concatenate([d.mode, modes])
        Q0 = np.concatenate([d.state, np.asarray(cand.observations.state)[rows]])
        P = np.concatenate([world.P, cand.params_of(rows)])
        samples, positions, ends = motion_by_mode(core, mode, Q0, P, steps, world.xy, n)
        samples = world.bias(d, samples)  # the world's rows only
        positions[:n] = positions_by_mode(core, d.mode, samples, world.P, world.xy)
    with stage(t, "world"):
        snap = world.move(d, samples, positions[:n].copy())
    return snap, monitors.verify(cand, noise, snap.positions, positions[n:], ends[n:])


def monitors_for(
    world: World,
    monitor: Any,
    keep_predictions: bool = True,
    record_bounds: bool = True,
    timings: dict[str, float] | None = None,
    window: int | None = None,
    distance: str | None = None,
    integration: str | None = None,
) -> Monitors:
    """The monitors of a world's team, built from its scenario and Model; ``window``: the
    periods verified together, ``distance``: ``"aligned"`` or ``"hausdorff"``, ``integration``:
    ``"controlled"`` or ``"reference"`` (each by default the ruleset's)."""
    from rulec.sim.knowledge import corner_decidable

    core = monitor.core
    initial = str(core.MODES[core.INITIAL_MODE])
    agents = {
        a.name: Agent(a.type, dict(a.params), initial if a.mode is None else None)
        for a in world.scenario.agents
    }
    team = Monitor(
        monitor,
        agents,
        position_states=position_states(world.model),
        decidable=corner_decidable(world.model),
        window=window,
        distance=distance,
        integration=integration,
        keep_predictions=keep_predictions,
        record_bounds=record_bounds,
        timings=timings,
    )
    scenario = world.scenario
    return Monitors(
        team,
        world.P,
        scenario.noise,
        scenario.names,
        world.period,
        scenario.faults,
        world=scenario.world,
        resilience=scenario.resilience,
        liars=scenario.liars,
        seed=scenario.seed,
    )
