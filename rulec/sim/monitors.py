"""Monitors: what every robot concludes each period about every neighbour it measures.

Input per period: the true world (a :class:`~rulec.sim.world.Snapshot`), the communication
adjacency and a seeded random generator. For every observer–target pair (i, h) in one batch:

1. **sensing**: i measures the positions of the agents in its footprint with Gaussian noise (its
   own position exactly); the target's heading and its other states come from its broadcast (the
   paper's trusted platform), its position is measured;
2. **lower approximation** and visibility V (LANGUAGE.md §4.5–6), with the noise margin;
3. **logical consensus** per target among its observers over the communication graph (§4.7);
4. **prediction**: the exact successors of the modes the target may be in (§4.8);
5. **verification**: Hausdorff distance of each candidate's path to the measured path (§4.9);
6. **verdict** of the period (§4.10), and the same verdict from i's own knowledge alone, to tell
   which verdicts only the consensus decided.

The monitors reach the generated module only through its API (``core``, ``predictor``) and each
other only through the consensus. Nothing loops over agents in Python except the grouping of pairs
by target for the consensus.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import consensus as cons
from rulec.runtime import verify as ver
from rulec.sim.spatial import neighbour_slots
from rulec.sim.world import Snapshot

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]
SQRT2 = float(np.sqrt(2.0))


@dataclass(frozen=True)
class PeriodVerdicts:
    """The monitors' conclusions of one period, one row per measured pair."""

    observer: Int  # (B,)
    target: Int  # (B,)
    verdict: Int  # (B,) codes of rulec.runtime.verify
    alone: Int  # (B,) the verdict from the observer's own knowledge
    candidates: Bool  # (B, NM)
    distances: Float  # (B, NM), inf where not a candidate
    agreed: Bool  # (B, NR) sub-events after consensus
    known: Bool  # (B, NR)
    predicted: Float | None  # (B, NM, S + 1, 2)
    measured: Float  # (B, S + 1, 2)
    rounds: dict[int, tuple[int, int, int]]  # target → (rounds, diameter, optimal)


@dataclass
class Monitors:
    """The monitors of a whole team and what they remember: the modes each target may be in."""

    core: Any
    predictor: Any
    P: Float
    noise: float
    position_states: tuple[int, int] | None
    keep_predictions: bool = True
    record_bounds: bool = True
    start: Bool | None = None  # (N, NM): what observers know of each agent's mode before t_0
    keys: Int = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    memory: Bool = field(init=False)
    table: bool = field(init=False)

    def __post_init__(self) -> None:
        self.memory = np.zeros((0, len(self.core.MODES)), dtype=bool)
        self.table = self.core.VISIBILITY == "table"

    @property
    def margin(self) -> float:
        """3 standard deviations of a measured position (2-D), LANGUAGE.md §4.6."""
        return 3.0 * self.noise * SQRT2

    def step(self, snap: Snapshot, adjacency: Bool, rng: np.random.Generator) -> PeriodVerdicts:
        """One period of every monitor."""
        obs, tgt = self._pairs(snap)
        n_agents = snap.pose.shape[0]
        b = obs.size
        pose = snap.pose
        noise_t = self._noise(rng, (b, snap.positions.shape[1], 2))
        measured = snap.positions[tgt] + noise_t
        tpose = pose[tgt].copy()
        tpose[:, :2] = measured[:, 0]
        x0, exact = self._lower(snap, obs, tgt, tpose, rng)
        agreed, known, rounds = self._consensus(obs, tgt, x0, exact, adjacency, n_agents)
        q0 = self._broadcast_state(snap, tgt, measured[:, 0])
        x_val, x_known = self._conditions(q0, tgt)
        prev = self._remember(obs, tgt, n_agents, snap.k)
        alone_p, alone_f = self.predictor.successors(prev, x0, exact, x_val, x_known)
        poss, forced = self.predictor.successors(prev, agreed, known, x_val, x_known)
        Pt = self.P[tgt]
        predicted = self.core.predict(alone_p, q0, Pt, measured.shape[1] - 1)
        distances = np.where(alone_p, ver.hausdorff(predicted, measured[:, None]), np.inf)
        close = distances <= np.asarray(self.core.accuracy(Pt))[:, None]
        verdict = ver.verdict(close & poss, forced)
        alone = ver.verdict(close & alone_p, alone_f)
        within = close & poss
        self._store(obs, tgt, n_agents, np.where(within.any(axis=1)[:, None], within, True))
        return PeriodVerdicts(
            obs,
            tgt,
            verdict,
            alone,
            poss,
            np.where(poss, distances, np.inf),
            agreed,
            known,
            predicted if self.keep_predictions else None,
            measured,
            rounds,
        )

    # --- sensing ---------------------------------------------------------------------------------

    def _noise(self, rng: np.random.Generator, shape: tuple[int, ...]) -> Float:
        if self.noise <= 0:
            return np.zeros(shape)
        return rng.normal(0.0, self.noise, shape)

    def _pairs(self, snap: Snapshot) -> tuple[Int, Int]:
        """Every (observer, target) pair in which the observer measures the target."""
        pose = snap.pose
        reach = self._reach()
        slots, mask = neighbour_slots(pose[:, :2], reach)
        obs = np.repeat(np.arange(pose.shape[0]), slots.shape[1])[mask.ravel()]
        tgt = slots.ravel()[mask.ravel()]
        if self.table:
            rel = _to_body(pose[tgt], pose[obs, :2])
            ok = self.core.in_regions(rel, self.P[tgt]).any(axis=-1)
        else:
            ok = self.core.measurable(
                pose[obs], self.P[obs], pose[tgt], self.P[tgt], pose[tgt, None, :2]
            )[:, 0]
        order = np.lexsort((obs[ok], tgt[ok]))
        return obs[ok][order], tgt[ok][order]

    def _reach(self) -> float:
        zero = np.zeros((self.P.shape[0], 2))
        reach = float(np.max(self.core.region_max_distances(zero, self.P), initial=0.0))
        if self.table:
            return reach
        R, _ = self.core._footprint(self.P)
        return float(np.max(R, initial=0.0))

    def _lower(
        self, snap: Snapshot, obs: Int, tgt: Int, tpose: Float, rng: np.random.Generator
    ) -> tuple[Bool, Bool]:
        """Lower approximation (B, NR) and where it is exact, from each observer's measurements."""
        pose = snap.pose
        zero = np.zeros((pose.shape[0], 2))
        reach = float(np.max(self.core.region_max_distances(zero, self.P), initial=0.0))
        slots, mask = neighbour_slots(pose[:, :2], reach + self.margin)
        cand, used = slots[tgt], mask[tgt]
        xy_true = pose[cand, :2]
        itself = cand == obs[:, None]
        seen = self.core.measurable(pose[obs], self.P[obs], tpose, self.P[tgt], xy_true)
        used = used & (seen | itself)
        xy = xy_true + np.where(itself[..., None], 0.0, self._noise(rng, xy_true.shape))
        V = self.core.visibility(tpose, self.P[tgt], pose[obs], self.P[obs], self.margin)
        return tuple(self.core.lower(tpose, self.P[tgt], V, xy, used, 2 * self.margin))

    def _broadcast_state(self, snap: Snapshot, tgt: Int, xy: Float) -> Float:
        q0 = snap.state[tgt].copy()
        if self.position_states is not None:
            ix, iy = self.position_states
            q0[:, ix], q0[:, iy] = xy[:, 0], xy[:, 1]
        return q0

    def _conditions(self, q0: Float, tgt: Int) -> tuple[Bool, Bool]:
        """Own-state conditions at the measured state, unknown where the noise can flip them."""
        Pt = self.P[tgt]
        x_val = np.asarray(self.core.conditions(q0, Pt), dtype=bool)
        if self.position_states is None or self.noise <= 0:
            return x_val, np.ones_like(x_val)
        ix, iy = self.position_states
        known = np.ones_like(x_val)
        for dx in (-1.0, 1.0):
            for dy in (-1.0, 1.0):
                q = q0.copy()
                q[:, ix] += dx * self.margin
                q[:, iy] += dy * self.margin
                known &= np.asarray(self.core.conditions(q, Pt), dtype=bool) == x_val
        return x_val, known

    # --- consensus -------------------------------------------------------------------------------

    def _consensus(
        self, obs: Int, tgt: Int, x0: Bool, exact: Bool, adjacency: Bool, n_agents: int
    ) -> tuple[Bool, Bool, dict[int, tuple[int, int, int]]]:
        """Per target, the logical consensus among the robots that measure it (pairs sorted by
        target): the agreed sub-events and what is known, per pair; rounds per target."""
        if obs.size == 0:
            return x0, exact, {}
        targets, start, count = np.unique(tgt, return_index=True, return_counts=True)
        width = int(count.max())
        slot = np.arange(obs.size) - np.repeat(start, count)
        row = np.repeat(np.arange(targets.size), count)
        nr = x0.shape[1]
        X = np.zeros((targets.size, width, nr), dtype=bool)
        V = np.zeros_like(X)
        X[row, slot], V[row, slot] = x0, exact
        members = np.full((targets.size, width), -1, dtype=np.int64)
        members[row, slot] = obs
        valid = members >= 0
        safe = np.where(valid, members, 0)
        A = adjacency[safe[:, :, None], safe[:, None, :]] & valid[:, :, None] & valid[:, None, :]
        A &= ~np.eye(width, dtype=bool)[None]
        res = cons.logical_consensus(X, V, A)
        rounds = {}
        for t, h in enumerate(targets.tolist()):
            if self.record_bounds:
                k = int(count[t])
                a = A[t, :k, :k]
                rounds[h] = (
                    int(res.rounds[t]),
                    cons.diameter(a),
                    cons.optimal_rounds(V[t, :k], a)[0],
                )
            else:
                rounds[h] = (int(res.rounds[t]), -1, -1)
        return np.asarray(res.x)[row, slot], np.asarray(res.known)[row, slot], rounds

    # --- memory: the modes each target may be in ------------------------------------------------

    def _remember(self, obs: Int, tgt: Int, n: int, k: int) -> Bool:
        """The modes each pair's target may be in before t_k (all modes for a new pair)."""
        keys = obs * n + tgt
        nm = len(self.core.MODES)
        prev = np.ones((keys.size, nm), dtype=bool)
        if k == 0 and self.start is not None:
            prev = self.start[tgt].copy()
        if self.keys.size:
            at = np.searchsorted(self.keys, keys)
            at = np.minimum(at, self.keys.size - 1)
            hit = self.keys[at] == keys
            prev[hit] = self.memory[at[hit]]
        return prev

    def _store(self, obs: Int, tgt: Int, n: int, modes: Bool) -> None:
        keys = obs * n + tgt
        order = np.argsort(keys)
        self.keys, self.memory = keys[order], modes[order]


def _to_body(pose: Float, xy: Float) -> Float:
    """World points (..., 2) → the body frame (ahead, left) of poses (..., 3)."""
    d = xy - pose[..., :2]
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
