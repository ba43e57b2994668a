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

:func:`step_together` integrates the world's motion and the monitors' predictions in one RK4
batch: the Monitor says which candidate paths to predict and judges the paths it is given. Each
path gives the same numbers as the direct computation (tests/test_sim_campaign.py). An optional
``timings`` dict accumulates the wall time of each stage (:data:`STAGES`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.monitoring import position_states
from rulec.runtime import sensing
from rulec.runtime import verify as ver
from rulec.runtime.faults import FaultPlan, LossyTransport
from rulec.runtime.links import CachedLinks, Links, MatrixLinks
from rulec.runtime.monitor import (
    Agent,
    Candidates,
    Knowledge,
    Monitor,
    Observations,
    PeriodVerdicts,
    stage,
)
from rulec.runtime.motion import integrate_by_mode, positions_by_mode
from rulec.runtime.protocol import InProcessTransport, Protocol
from rulec.sim.perturb import missing
from rulec.sim.result import FaultRecord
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
STAGES = (
    "pairs",
    "sensing",
    "lower",
    "consensus",
    "successors",
    "prediction",
    "verification",
    "box",
    "sets",
)
"""The stages timed by ``Monitors``; :func:`step_together` adds world, comm, motion+prediction."""
_hausdorff = ver.hausdorff_paths  # the monitors' distance of paths (C, S, 2) → (C,)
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
            paths = self.monitor.predict(cand)
        return self.verify(cand, noise, snap.positions, paths)

    def sense(
        self, d: Decision, start: Float, links: Links, rng: Rng, substeps: int
    ) -> tuple[Candidates, Float]:
        """The world at t_k, the true positions (N, 2) where the period's paths start, the links
        and the noise generator → the Monitor's candidates and the errors (B, S + 1, 2) of the
        measured paths of its pairs."""
        obs, noise = self.observe(d, start, rng, substeps)
        m = self.monitor
        cached = CachedLinks(links)
        if self.faults is None:
            kn = m.agree(m.sense(obs), cached, transport=InProcessTransport(cached))
        else:
            kn = self._agree_through(self.faults, m.sense(obs), cached)
        return m.candidates(kn), noise

    def _agree_through(self, plan: FaultPlan, kn: Knowledge, links: Links) -> Knowledge:
        """The consensus of the period run by every robot's protocol over a LossyTransport of
        the plan; what it did is appended to ``fault_log``."""
        p = Protocol(int(kn.x.shape[1]))
        transport = LossyTransport(links, plan)
        agreed = self.monitor.agree(kn, links, transport=transport, protocol=p)
        transport.end_period()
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
                dict(transport.counts),
                {k: v for k, v in p.counts.items() if k not in KEPT},
                own,
                tgt,
                decided,
            )
        )
        return agreed

    def verify(
        self, cand: Candidates, noise: Float, positions: Float, paths: Float
    ) -> PeriodVerdicts:
        """The true positions (N, S + 1, 2) of the period, and the paths (C, S + 1, 2) of the
        candidates' rows and modes → the verdicts."""
        with stage(self.timings, "verification"):
            measured = positions[np.asarray(cand.observations.target)] + noise
        return self.monitor.judge(cand, paths, measured)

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
            tpose = d.pose[tgt].copy()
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
        itself = other == obs[row]
        # Positions with noise; headings and altitudes as broadcast (what occupant filters read).
        xy = d.pose[other].copy()
        xy[:, :2] += np.where(itself[:, None], 0.0, noise[row, slot])
        return row, xy

    def _lower(self, d: Decision, obs: Int, tgt: Int, tpose: Float, rng: Rng) -> tuple[Bool, Bool]:
        """Lower approximation (B, NR) and where it is exact, of each observer's measurements of
        the agents around the target (the target's pose as measured: ``tpose``)."""
        row, xy = self._seen(d, obs, tgt, rng)
        q0 = self._broadcast_state(d, tgt, tpose[:, :2])
        kn = self.monitor.sense(self._observations(d, obs, tgt, tpose, q0, row, xy))
        return kn.x, kn.exact

    def _broadcast_state(self, d: Decision, tgt: Int, xy: Float) -> Float:
        q0 = d.state[tgt].copy()
        if self.monitor.position_states is not None:
            ix, iy = self.monitor.position_states
            q0[:, ix], q0[:, iy] = xy[:, 0], xy[:, 1]
        return q0


def step_together(
    world: World, monitors: Monitors, k: int, comm: Callable[[Float], Links], rng: Rng
) -> tuple[Snapshot, PeriodVerdicts]:
    """Period k of a world and its monitors, the same numbers as ``world.step(k)`` then
    ``monitors.step(snap, comm(snap.pose[:, :2]), rng)``, with one RK4 batch for the world's
    motion and the monitors' predictions (half the Python-level integration steps).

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
    with stage(t, "motion+prediction"):
        rows, modes = cand.rows, cand.modes
        mode = np.concatenate([d.mode, modes])
        Q0 = np.concatenate([d.state, np.asarray(cand.observations.state)[rows]])
        P = np.concatenate([world.P, cand.target_params[rows]])
        samples = integrate_by_mode(core, mode, Q0, P, world.scenario.substeps)
        samples[:n] = world.bias(d, samples[:n])
        positions = positions_by_mode(core, mode, samples, P, world.xy)
    with stage(t, "world"):
        snap = world.move(d, samples[:n].copy(), positions[:n].copy())
    return snap, monitors.verify(cand, noise, snap.positions, positions[n:])


def monitors_for(
    world: World,
    monitor: Any,
    keep_predictions: bool = True,
    record_bounds: bool = True,
    timings: dict[str, float] | None = None,
) -> Monitors:
    """The monitors of a world's team, built from its scenario and Model."""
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
    )
