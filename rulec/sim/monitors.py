"""Monitors: what every robot concludes each period about every neighbour it measures.

Input per period: the true world (a :class:`~rulec.sim.world.Snapshot`), the communication links
(a dense adjacency matrix or :class:`~rulec.sim.comm.Links`) and a seeded random generator. For
every observer–target pair (i, h) in one batch:

1. **sensing**: i measures the positions of the agents in its footprint with Gaussian noise (its
   own position exactly); the target's heading and its other states come from its broadcast (the
   paper's trusted platform), its position is measured;
2. **lower approximation** and visibility V (LANGUAGE.md §4.5–6), with the noise margin;
3. **logical consensus** per target among its observers over the communication graph (§4.7),
   batched over all targets;
4. **prediction**: the exact successors of the modes the target may be in (§4.8), and their paths;
5. **verification**: Hausdorff distance of each candidate's path to the measured path (§4.9);
6. **verdict** of the period (§4.10), and the same verdict from i's own knowledge alone, to tell
   which verdicts only the consensus decided.

The monitors reach the generated module only through its API (``core``, ``predictor``) and each
other only through the consensus. Nothing loops over agents or pairs in Python, and memory grows
with the number of pairs, never with N²:

- the lower approximation is evaluated on the (pair, measured agent) entries in use only;
- the consensus reads the links within each target's group of observers (``Links.among``);
- only candidate paths are integrated (one row per pair and candidate mode) and compared, in
  cache-sized blocks; the modes possible alone but not after consensus are predicted only where
  they can change the verdict alone (unless the predictions are kept for a report);
- :func:`step_together` integrates the world's motion and the predictions in one RK4 batch.

Each of these gives the same numbers as the direct computation (tests/test_sim_campaign.py). An
optional ``timings`` dict accumulates the wall time of each stage (:data:`STAGES`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from time import perf_counter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import consensus as cons
from rulec.runtime import geometry as _geo
from rulec.runtime import verify as ver
from rulec.sim.comm import Links, MatrixLinks
from rulec.sim.spatial import neighbour_slots
from rulec.sim.world import (
    Decision,
    Snapshot,
    World,
    _position_states,
    integrate_by_mode,
    positions_by_mode,
)

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]
Rng = np.random.Generator
SQRT2 = float(np.sqrt(2.0))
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
CHUNK = 64  # candidate paths per block of the Hausdorff distance (its buffers stay in cache)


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
    # (B, NM): False where a candidate is within accuracy only because the prediction from the
    # measurement's uncertainty box could not be resolved (rulec.runtime.verify.verify_box)
    resolved: Bool | None = None


@dataclass(frozen=True)
class Sensed:
    """What the observers of one period measured and know, before the candidates' paths."""

    obs: Int  # (B,)
    tgt: Int  # (B,)
    noise: Float  # (B, S + 1, 2) the error of each measured position of the target's path
    q0: Float  # (B, NS) the target's state at t_k, position measured
    alone: tuple[Bool, Bool]  # (possible, forced) from the observer's own knowledge
    team: tuple[Bool, Bool]  # (possible, forced) after consensus
    agreed: Bool  # (B, NR)
    known: Bool  # (B, NR)
    rounds: dict[int, tuple[int, int, int]]


@contextmanager
def stage(timings: dict[str, float] | None, name: str) -> Iterator[None]:
    """Add the wall time of the block to ``timings[name]`` (nothing if timings is None)."""
    if timings is None:
        yield
        return
    t0 = perf_counter()
    yield
    timings[name] = timings.get(name, 0.0) + perf_counter() - t0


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
    timings: dict[str, float] | None = None  # stage → accumulated seconds, if given
    # Per own-state condition, whether the corner test decides it (rulec.sim.knowledge); None:
    # none is decided while there is noise.
    corner_decidable: tuple[bool, ...] | None = None
    memory: Bool = field(init=False)
    table: bool = field(init=False)
    sensor_reach: float = field(init=False)
    region_reach: float = field(init=False)

    def __post_init__(self) -> None:
        self.memory = np.zeros((0, len(self.core.MODES)), dtype=bool)
        self.table = self.core.VISIBILITY == "table"
        zero = np.zeros((self.P.shape[0], 2))
        self.region_reach = float(np.max(self.core.region_max_distances(zero, self.P), initial=0.0))
        if self.table:
            self.sensor_reach = self.region_reach
        else:
            R, _ = self.core.footprint(self.P)
            self.sensor_reach = float(np.max(R, initial=0.0))

    @property
    def margin(self) -> float:
        """3 standard deviations of a measured position (2-D), LANGUAGE.md §4.6."""
        return 3.0 * self.noise * SQRT2

    def step(self, snap: Snapshot, adjacency: Bool | Links, rng: Rng) -> PeriodVerdicts:
        """One period of every monitor: the world, the links (a dense (N, N) adjacency or
        Links) and the noise generator → the verdicts of every measured pair."""
        links = MatrixLinks(adjacency) if isinstance(adjacency, np.ndarray) else adjacency
        substeps = snap.samples.shape[1] - 1
        sensed = self.sense(snap, snap.positions[:, 0], links, rng, substeps)
        with stage(self.timings, "prediction"):
            paths = self.paths(sensed, *self.candidates(sensed))
        return self.verify(sensed, snap.positions, paths)

    def sense(self, d: Decision, start: Float, links: Links, rng: Rng, substeps: int) -> Sensed:
        """Stages 1–3 and the successors of stage 4: the world at t_k, the true positions (N, 2)
        where the period's paths start, the links and the noise generator → the pairs, their
        measurement errors, lower approximation, consensus and possible modes (alone, team)."""
        with stage(self.timings, "pairs"):
            obs, tgt = self._pairs(d)
        with stage(self.timings, "sensing"):
            noise = self._noise(rng, (obs.size, substeps + 1, 2))
            tpose = d.pose[tgt].copy()
            tpose[:, :2] = start[tgt] + noise[:, 0]
        with stage(self.timings, "lower"):
            x0, exact = self._lower(d, obs, tgt, tpose, rng)
        with stage(self.timings, "consensus"):
            agreed, known, rounds = self._consensus(obs, tgt, x0, exact, links)
        with stage(self.timings, "successors"):
            q0 = self._broadcast_state(d, tgt, tpose[:, :2])
            x_val, x_known = self._conditions(q0, tgt)
            prev = self._remember(obs, tgt, d.pose.shape[0], d.k)
            # A measured 1 is exact too (a lower approximation is never a false 1).
            alone = self.predictor.successors(prev, x0, exact | x0, x_val, x_known)
            team = self.predictor.successors(prev, agreed, known, x_val, x_known)
        return Sensed(obs, tgt, noise, q0, alone, team, agreed, known, rounds)

    def candidates(self, sensed: Sensed) -> tuple[Int, Int]:
        """(rows, modes) (C,) of the paths to predict first: the pairs' modes possible after
        consensus (and alone); all those possible alone if the predictions are kept."""
        alone, team = sensed.alone[0], sensed.team[0]
        rows, modes = np.nonzero(alone if self.keep_predictions else alone & team)
        return rows, modes

    def paths(self, sensed: Sensed, rows: Int, modes: Int) -> Float:
        """Candidates (rows, modes) (C,) → their predicted paths (C, S + 1, 2) from the targets'
        measured states."""
        Pc = self.P[sensed.tgt[rows]]
        steps = sensed.noise.shape[1] - 1
        samples = integrate_by_mode(self.core, modes, sensed.q0[rows], Pc, steps)
        return positions_by_mode(self.core, modes, samples, Pc, self.position_states)

    def verify(self, sensed: Sensed, positions: Float, paths: Float) -> PeriodVerdicts:
        """Stages 5–6: the true positions (N, S + 1, 2) of the period and the paths (C, S + 1, 2)
        of :meth:`candidates` → the verdicts; the candidates within accuracy are remembered.

        The verdict alone needs the paths of the modes possible alone but not after consensus
        only where they can change it (:meth:`_needed`); those are predicted here."""
        with stage(self.timings, "verification"):
            measured = positions[sensed.tgt] + sensed.noise
            rows, modes = self.candidates(sensed)
            distances = np.full(sensed.alone[0].shape, np.inf)
            resolved = np.ones(distances.shape, dtype=bool)
            distances[rows, modes] = _hausdorff(paths, measured[rows])
        self._sets(sensed, rows, modes, measured, distances, resolved)
        self._box(sensed, rows, modes, paths, measured, distances, resolved)
        with stage(self.timings, "verification"):
            more_rows, more_modes = np.nonzero(self._needed(sensed, distances, resolved))
        if more_rows.size:
            with stage(self.timings, "prediction"):
                more = self.paths(sensed, more_rows, more_modes)
            with stage(self.timings, "verification"):
                distances[more_rows, more_modes] = _hausdorff(more, measured[more_rows])
            self._sets(sensed, more_rows, more_modes, measured, distances, resolved)
            self._box(sensed, more_rows, more_modes, more, measured, distances, resolved)
        with stage(self.timings, "verification"):
            return self._verdicts(sensed, distances, resolved, measured, rows, modes, paths)

    def _box(
        self,
        sensed: Sensed,
        rows: Int,
        modes: Int,
        paths: Float,
        measured: Float,
        distances: Float,
        resolved: Bool,
    ) -> None:
        """Candidates (rows, modes) (C,) whose path from the measured state is not within
        accuracy: verify them again from the measurement's uncertainty box
        (:func:`rulec.runtime.verify.verify_box`: the target's position within 3σ per
        coordinate), updating ``distances`` and ``resolved`` (B, NM) in place. Nothing to do
        without noise, or where the pose's x and y are not states."""
        if self.noise <= 0 or self.position_states is None or rows.size == 0:
            return
        with stage(self.timings, "box"):
            acc = np.asarray(self.core.accuracy(self.P[sensed.tgt]), dtype=float)
            sets = np.asarray(self.core.SET_VALUED, dtype=bool)[modes]  # verified by _sets
            far = np.flatnonzero((distances[rows, modes] > acc[rows]) & ~sets)
            if far.size == 0:
                return
            r, m = rows[far], modes[far]
            Pc = self.P[sensed.tgt[r]]
            steps = sensed.noise.shape[1] - 1

            def from_states(idx: Int, Q: Float) -> Float:
                samples = integrate_by_mode(self.core, m[idx], Q, Pc[idx], steps)
                return positions_by_mode(self.core, m[idx], samples, Pc[idx], self.position_states)

            box = ver.verify_box(
                from_states,
                sensed.q0[r],
                self.position_states,
                np.full(far.size, 3.0 * self.noise),
                paths[far],
                measured[r],
                acc[r],
                np.full(far.size, self.margin),
                distance=_hausdorff,
            )
            distances[r, m] = box.distance
            resolved[r, m] = box.resolved

    def _sets(
        self,
        sensed: Sensed,
        rows: Int,
        modes: Int,
        measured: Float,
        distances: Float,
        resolved: Bool,
    ) -> None:
        """Candidates (rows, modes) (C,) whose mode has a set-valued law: verify them against
        its reachable set (:func:`rulec.runtime.verify.verify_sets`) from the measurement's
        uncertainty box (the position within 3σ per coordinate, where the pose's x and y are
        states), updating ``distances`` and ``resolved`` (B, NM) in place."""
        pick = np.flatnonzero(np.asarray(self.core.SET_VALUED, dtype=bool)[modes])
        if pick.size == 0:
            return
        with stage(self.timings, "sets"):
            r, m = rows[pick], modes[pick]
            lo, hi = sensed.q0[r].copy(), sensed.q0[r].copy()
            if self.noise > 0 and self.position_states is not None:
                axes = list(self.position_states)
                lo[:, axes] -= 3.0 * self.noise
                hi[:, axes] += 3.0 * self.noise
            found = self.core.verify_sets(m, lo, hi, self.P[sensed.tgt[r]], measured[r])
            distances[r, m] = found.distance
            resolved[r, m] = found.resolved

    def _close(self, sensed: Sensed, distances: Float) -> Bool:
        """Distances (B, NM) → within the accuracy of the target."""
        close: Bool = distances <= np.asarray(self.core.accuracy(self.P[sensed.tgt]))[:, None]
        return close

    def _needed(self, sensed: Sensed, distances: Float, resolved: Bool) -> Bool:
        """(B, NM): the modes possible alone, not yet predicted, whose distance can change the
        verdict alone (LANGUAGE.md §4.10, :func:`rulec.runtime.verify.verdict`): it is
        `cooperative` if a close and resolved candidate is forced, else `uncertain` if one is
        close, else `misbehaving`. Skipping a mode is therefore exact where a predicted close
        resolved candidate is forced, or where one is close and no unpredicted mode is forced."""
        (possible, forced), team = sensed.alone, sensed.team[0]
        rest = possible & ~team if not self.keep_predictions else np.zeros_like(possible)
        close = self._close(sensed, distances) & possible
        cooperative = np.any(close & forced & resolved, axis=1, keepdims=True)
        uncertain = np.any(close, axis=1, keepdims=True) & ~np.any(
            rest & forced, axis=1, keepdims=True
        )
        needed: Bool = rest & ~(cooperative | uncertain)
        return needed

    def _verdicts(
        self,
        sensed: Sensed,
        distances: Float,
        resolved: Bool,
        measured: Float,
        rows: Int,
        modes: Int,
        paths: Float,
    ) -> PeriodVerdicts:
        """Distances (B, NM) of the candidates → the verdicts of the period; remember the
        candidates within accuracy."""
        obs, tgt = sensed.obs, sensed.tgt
        (alone_p, alone_f), (poss, forced) = sensed.alone, sensed.team
        close = self._close(sensed, distances)
        within: Bool = close & poss
        some = np.any(within, axis=1, keepdims=True)
        self._store(obs, tgt, self.P.shape[0], np.where(some, within, True))
        predicted = None
        if self.keep_predictions:
            predicted = np.full((*alone_p.shape, *paths.shape[1:]), np.nan)
            predicted[rows, modes] = paths
        return PeriodVerdicts(
            obs,
            tgt,
            ver.verdict(within, forced, resolved),
            ver.verdict(close & alone_p, alone_f, resolved),
            poss,
            np.where(poss, distances, np.inf),
            sensed.agreed,
            sensed.known,
            predicted,
            measured,
            sensed.rounds,
            resolved | ~poss,
        )

    # --- sensing ---------------------------------------------------------------------------------

    def _noise(self, rng: np.random.Generator, shape: tuple[int, ...]) -> Float:
        if self.noise <= 0:
            return np.zeros(shape)
        return rng.normal(0.0, self.noise, shape)

    def _pairs(self, d: Decision) -> tuple[Int, Int]:
        """Every (observer, target) pair in which the observer measures the target, sorted by
        target, then observer."""
        pose = d.pose
        slots, mask = neighbour_slots(pose[:, :2], self.sensor_reach)
        obs = np.repeat(np.arange(pose.shape[0]), slots.shape[1])[mask.ravel()]
        tgt = slots.ravel()[mask.ravel()]
        if self.table:
            rel = _geo.relative(pose[tgt], pose[obs])
            ok = self.core.in_regions(rel, self.P[tgt]).any(axis=-1)
        else:
            ok = self.core.measurable(
                pose[obs], self.P[obs], pose[tgt], self.P[tgt], pose[tgt, None, :2]
            )[:, 0]
        order = np.lexsort((obs[ok], tgt[ok]))
        return obs[ok][order], tgt[ok][order]

    def _lower(self, d: Decision, obs: Int, tgt: Int, tpose: Float, rng: Rng) -> tuple[Bool, Bool]:
        """Lower approximation (B, NR) and where it is exact, from each observer's measurements
        of the agents within the regions' reach of the target (the noise is drawn for the padded
        slots of every pair; only the slots measured are evaluated)."""
        pose = d.pose
        slots, mask = neighbour_slots(pose[:, :2], self.region_reach + self.margin)
        cand = slots[tgt]
        noise = self._noise(rng, (*cand.shape, 2))
        row, slot = np.nonzero(mask[tgt])
        other = cand[row, slot]
        o, h = obs[row], tgt[row]
        # What the observer's sensors pick up depends on where things truly are (the target's
        # true pose places a table's regions); how they are judged uses the measured pose.
        seen = self.core.measurable(pose[o], self.P[o], pose[h], self.P[h], pose[other, None, :2])
        itself = other == o
        keep = seen[:, 0] | itself
        row, slot, other, itself = row[keep], slot[keep], other[keep], itself[keep]
        # Positions with noise; headings and altitudes as broadcast (what occupant filters read).
        xy = pose[other, None, :].copy()
        xy[..., :2] += np.where(itself[:, None, None], 0.0, noise[row, slot, None])
        V = self.core.visibility(tpose, self.P[tgt], pose[obs], self.P[obs], self.margin)
        return self._lower_rows(tpose, tgt, V, row, xy)

    def _lower_rows(
        self, tpose: Float, tgt: Int, V: Bool, row: Int, xy: Float
    ) -> tuple[Bool, Bool]:
        """``core.lower`` with one measured agent per row — positions xy (E, 1, 2) seen in pairs
        ``row`` (E,), sorted — OR-ed per pair → (x, exact) (B, NR)."""
        n = row.size
        ones = np.ones((n, 1), dtype=bool)
        everywhere = np.ones((n, V.shape[1]), dtype=bool)
        x_e, exact_e = self.core.lower(
            tpose[row], self.P[tgt[row]], everywhere, xy, ones, 2 * self.margin
        )
        x, near = np.zeros_like(V), np.zeros_like(V)
        if n:
            first = np.flatnonzero(np.r_[True, row[1:] != row[:-1]])
            x[row[first]] = np.logical_or.reduceat(x_e, first, axis=0)
            near[row[first]] = np.logical_or.reduceat(~exact_e, first, axis=0)
        return x, V & ~near

    def _broadcast_state(self, d: Decision, tgt: Int, xy: Float) -> Float:
        q0 = d.state[tgt].copy()
        if self.position_states is not None:
            ix, iy = self.position_states
            q0[:, ix], q0[:, iy] = xy[:, 0], xy[:, 1]
        return q0

    def _conditions(self, q0: Float, tgt: Int) -> tuple[Bool, Bool]:
        """Own-state conditions at the measured state, unknown where the noise can flip them."""
        Pt = self.P[tgt]
        x_val = np.asarray(self.core.conditions(q0, Pt), dtype=bool)
        if self.position_states is None or self.noise <= 0 or x_val.shape[-1] == 0:
            return x_val, np.ones_like(x_val)
        ix, iy = self.position_states
        decidable = self.corner_decidable or (False,) * x_val.shape[-1]
        known = np.broadcast_to(np.array(decidable, dtype=bool), x_val.shape).copy()
        for dx in (-1.0, 1.0):
            for dy in (-1.0, 1.0):
                q = q0.copy()
                q[:, ix] += dx * self.margin
                q[:, iy] += dy * self.margin
                known &= np.asarray(self.core.conditions(q, Pt), dtype=bool) == x_val
        return x_val, known

    # --- consensus -------------------------------------------------------------------------------

    def _consensus(
        self, obs: Int, tgt: Int, x0: Bool, exact: Bool, links: Links
    ) -> tuple[Bool, Bool, dict[int, tuple[int, int, int]]]:
        """Per target, the logical consensus among the robots that measure it (pairs sorted by
        target), all targets in one batch: the agreed sub-events and what is known, per pair;
        rounds per target."""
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
        A = links.among(members)
        res = cons.logical_consensus(X, V, A)
        rounds = self._rounds(targets, count, res.rounds, V, A)
        return np.asarray(res.x)[row, slot], np.asarray(res.known)[row, slot], rounds

    def _rounds(
        self, targets: Int, count: Int, rounds: Int, V: Bool, A: Bool
    ) -> dict[int, tuple[int, int, int]]:
        """Target → (rounds, diameter, optimal rounds); the bounds only if ``record_bounds``
        (else -1)."""
        if not self.record_bounds:
            return {h: (r, -1, -1) for h, r in zip(targets.tolist(), rounds.tolist(), strict=True)}
        out = {}
        for t, h in enumerate(targets.tolist()):
            k = int(count[t])
            a = A[t, :k, :k]
            out[h] = (int(rounds[t]), cons.diameter(a), cons.optimal_rounds(V[t, :k], a)[0])
        return out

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
    sensed = monitors.sense(d, start, links, rng, world.scenario.substeps)
    with stage(t, "motion+prediction"):
        rows, modes = monitors.candidates(sensed)
        mode = np.concatenate([d.mode, modes])
        Q0 = np.concatenate([d.state, sensed.q0[rows]])
        P = np.concatenate([world.P, monitors.P[sensed.tgt[rows]]])
        samples = integrate_by_mode(core, mode, Q0, P, world.scenario.substeps)
        samples[:n] = world.bias(d, samples[:n])
        positions = positions_by_mode(core, mode, samples, P, world.xy)
    with stage(t, "world"):
        snap = world.move(d, samples[:n].copy(), positions[:n].copy())
    return snap, monitors.verify(sensed, snap.positions, positions[n:])


@np.errstate(all="ignore")  # IEEE arithmetic: a path past the float range gives inf, silently
def _hausdorff(a: Float, b: Float) -> Float:
    """Paths a, b (C, S, 2) → their Hausdorff distances (C,), in blocks of CHUNK rows.

    The same numbers as :func:`rulec.runtime.verify.hausdorff` (squared distances summed in the
    same order; the square root, being monotone, is taken after the min and max), on contiguous
    coordinates and reused buffers that stay in cache.
    """
    ax, ay, bx, by = (np.ascontiguousarray(p[..., i]) for p in (a, b) for i in (0, 1))
    out = np.empty(a.shape[0])
    block = (min(CHUNK, a.shape[0]), a.shape[1], b.shape[1])
    dx, dy = np.empty(block), np.empty(block)
    for lo in range(0, a.shape[0], CHUNK):
        rows = slice(lo, lo + CHUNK)
        x, y = dx[: out[rows].size], dy[: out[rows].size]
        np.subtract(ax[rows, :, None], bx[rows, None, :], out=x)
        np.subtract(ay[rows, :, None], by[rows, None, :], out=y)
        np.multiply(x, x, out=x)
        np.multiply(y, y, out=y)
        np.add(x, y, out=x)
        out[rows] = np.maximum(x.min(axis=2).max(axis=1), x.min(axis=1).max(axis=1))
    return np.sqrt(out)


def start_knowledge(scenario: Any, core: Any) -> Bool:
    """What observers know of each agent's mode before t_0 (N, NM): the initial mode, unless the
    scenario starts the agent elsewhere (then any mode)."""
    start = np.zeros((len(scenario.agents), len(core.MODES)), dtype=bool)
    for i, a in enumerate(scenario.agents):
        if a.mode is None:
            start[i, core.INITIAL_MODE] = True
        else:
            start[i] = True
    return start


def monitors_for(
    world: World,
    monitor: Any,
    keep_predictions: bool = True,
    record_bounds: bool = True,
    timings: dict[str, float] | None = None,
) -> Monitors:
    """The monitors of a world's team, built from its scenario and Model."""
    from rulec.sim.knowledge import corner_decidable

    return Monitors(
        monitor.core,
        monitor.predictor,
        world.P,
        world.scenario.noise,
        _position_states(world.model),
        keep_predictions,
        record_bounds,
        start_knowledge(world.scenario, monitor.core),
        timings=timings,
        corner_decidable=corner_decidable(world.model),
    )
