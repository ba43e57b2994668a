"""World: the true motion of a team, agents of the ruleset's types following or breaking the rules.

Input: a Scenario, its Model and the generated monitor module of the ruleset. Each period
:meth:`World.step` computes every agent's sub-events from the true positions of the others, the
mode the rules choose, the mode the agent actually enters (its behaviour, LANGUAGE.md §6), and the
motion over the period through the generated dynamics and RK4 integrator. Everything is vectorised
over agents; behaviours act through boolean masks. An agent in a mode with a set-valued law flies a
seeded random input signal within the law's bounds (:func:`_rk4_signal`).

``step`` is three parts, so that the motion can be integrated in one batch with other paths (the
monitors' predictions, :func:`rulec.sim.monitors.step_together`): :meth:`World.decide` (up to the
modes entered), the generated RK4 (:func:`rulec.runtime.motion.integrate_by_mode`, shared with the
monitors) corrected by :meth:`World.bias`, and :meth:`World.move`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.model import Model
from rulec.monitoring import position_states as _position_states
from rulec.runtime import verify as ver
from rulec.runtime.integrate import rk4
from rulec.runtime.motion import integrate_by_mode, positions_by_mode
from rulec.runtime.spatial import neighbour_slots
from rulec.sim.perturb import Truth
from rulec.sim.scenario import Scenario, ScenarioError

Array = NDArray[np.float64]
SIGNAL_SEED = 0x5E7  # with the scenario's seed: the input signals of set-valued laws


@dataclass
class Behaviours:
    """The behaviours of a team as arrays over agents (what each one does instead of the rules)."""

    kind: NDArray[np.str_]
    mode: NDArray[np.int64]  # stuck/force: the mode; swap: the mode replaced (-1: none)
    instead: NDArray[np.int64]  # swap: the mode entered instead
    start: Array  # seconds
    periods: NDArray[np.int64]  # delay
    heading: Array  # bias, radians
    _masks: dict[str, NDArray[np.bool_]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def of_kind(self, kind: str) -> NDArray[np.bool_]:
        """The agents (N,) whose behaviour is ``kind`` (computed once per kind)."""
        if kind not in self._masks:
            self._masks[kind] = self.kind == kind
        return self._masks[kind]

    @classmethod
    def of(cls, scenario: Scenario, modes: tuple[str, ...]) -> Behaviours:
        bs = [a.behaviour for a in scenario.agents]
        idx = {m: i for i, m in enumerate(modes)}
        return cls(
            kind=np.array([b.kind for b in bs]),
            mode=np.array([idx.get(b.mode or "", -1) for b in bs], dtype=np.int64),
            instead=np.array([idx.get(b.instead or "", -1) for b in bs], dtype=np.int64),
            start=np.array([b.start for b in bs], dtype=float),
            periods=np.array([b.periods for b in bs], dtype=np.int64),
            heading=np.array([b.heading for b in bs], dtype=float),
        )


@dataclass
class Decision:
    """The world at t_k once the cooperation managers ran, before the motion of period k."""

    k: int
    state: Array  # (N, NS) at t_k
    pose: Array  # (N, 3) at t_k (inputs of the previous mode)
    subevents: NDArray[np.bool_]  # (N, NR)
    rules_mode: NDArray[np.int64]  # what the rules choose
    mode: NDArray[np.int64]  # what each agent does


@dataclass
class Snapshot(Decision):
    """The world at t_k, before and after the cooperation managers ran, and its motion."""

    samples: Array  # (N, substeps + 1, NS) over [t_k, t_k+1]
    positions: Array  # (N, substeps + 1, 2)


@dataclass
class World:
    scenario: Scenario
    model: Model
    monitor: Any
    P: Array = field(init=False)
    state: Array = field(init=False)
    mode: NDArray[np.int64] = field(init=False)
    period: float = field(init=False)
    behaviours: Behaviours = field(init=False)
    reach: float = field(init=False)
    xy: tuple[int, int] | None = field(init=False)  # the states that are the pose's x and y
    # per period (with `delay` behaviours in the team): the sub-events and states at t_k of the
    # `delay` agents, in the order of their indices
    history: list[tuple[NDArray[np.bool_], Array]] = field(default_factory=list)
    signals: np.random.Generator = field(init=False)  # the inputs of set-valued laws
    truth: Truth | None = field(init=False, default=None)  # a `[world]` table that moves
    errors: list[Array] = field(default_factory=list)  # with `truth`: per period, see `bias`

    def __post_init__(self) -> None:
        core = self.monitor.core
        sc = self.scenario
        self.P = np.stack([core.param_row(a.type, dict(a.params)) for a in sc.agents])
        self.state = np.array(
            [[a.state.get(s, 0.0) for s in core.STATES] for a in sc.agents], dtype=float
        ).reshape(len(sc.agents), len(core.STATES))
        self.mode = np.array(
            [core.MODES.index(a.mode) if a.mode else core.INITIAL_MODE for a in sc.agents],
            dtype=np.int64,
        )
        periods = np.asarray(core.period(self.P), dtype=float)
        if not np.allclose(periods, periods[0]):
            raise ScenarioError([_problem(sc, "the agents' types have different periods")])
        self.period = float(periods[0])
        self.behaviours = Behaviours.of(sc, tuple(core.MODES))
        far = core.region_max_distances(np.zeros((len(sc.agents), 2)), self.P)
        self.reach = float(np.max(far, initial=0.0))  # 0 for a ruleset without regions
        self.xy = _position_states(self.model)
        self.signals = np.random.default_rng([SIGNAL_SEED, sc.seed])
        if np.any(self.behaviours.kind == "bias") and self.xy is None:
            raise ScenarioError(
                [_problem(sc, "a `bias` behaviour needs a pose whose x and y are states")]
            )
        if sc.world is not None and sc.world.moves:
            if self.xy is None:
                raise ScenarioError(
                    [_problem(sc, "a `[world]` motion needs a pose whose x and y are states")]
                )
            self.truth = Truth(sc.world, core, self.P, self.xy, self.period)
            self.truth.begin(self.mode, self.state)

    def step(self, k: int) -> Snapshot:
        """Advance the world over period k: sense, decide, move."""
        core = self.monitor.core
        d = self.decide(k)
        raw = integrate_by_mode(core, d.mode, d.state, self.P, self.scenario.substeps)
        samples = self.bias(d, raw)
        return self.move(d, samples, positions_by_mode(core, d.mode, samples, self.P, self.xy))

    def decide(self, k: int) -> Decision:
        """Period k up to the decision: every agent's sub-events, the rules' choice and the mode
        it enters."""
        core = self.monitor.core
        if self.truth is not None and self.truth.actual is not None:
            pose = core.pose(self.state, self.truth.actual, self.P)  # the lagged inputs
        else:
            pose = core.pose_in_mode(self.mode, self.state, self.P)
        slots, mask = neighbour_slots(pose[:, :2], self.reach)
        S = _subevents(core, pose, slots, mask, self.P)
        late = self._delayed()
        if late.size:  # what the `delay` agents read periods later: their rows
            self.history.append((S[late], self.state[late]))
        rules_mode = core.step(self.mode, S, self.state, self.P)
        return Decision(k, self.state, pose, S, rules_mode, self._behave(k, rules_mode))

    def start(self, d: Decision) -> Array:
        """The positions (N, 2) at t_k in the modes entered: the first sample of the motion."""
        core = self.monitor.core
        return positions_by_mode(core, d.mode, d.state[:, None, :], self.P, self.xy)[:, 0]

    def move(self, d: Decision, samples: Array, positions: Array) -> Snapshot:
        """The decision and its motion — samples (N, S + 1, NS) from :meth:`bias` and their
        positions (N, S + 1, 2) — → the snapshot of period k; the world moves to t_k+1."""
        self.state = samples[:, -1].copy()
        self.mode = d.mode
        return Snapshot(d.k, d.state, d.pose, d.subevents, d.rules_mode, d.mode, samples, positions)

    def _behave(self, k: int, rules_mode: NDArray[np.int64]) -> NDArray[np.int64]:
        """The mode every agent enters at t_k, given what the rules choose."""
        b, t = self.behaviours, k * self.period
        mode = rules_mode.copy()
        active = t >= b.start - 1e-9
        stuck = b.of_kind("stuck") & active
        mode[stuck] = b.mode[stuck]
        first = b.of_kind("force") & active & (t - b.start < self.period - 1e-9)
        mode[first] = b.mode[first]
        swap = b.of_kind("swap") & (rules_mode == b.mode)
        mode[swap] = b.instead[swap]
        for j, i in enumerate(self._delayed().tolist()):
            late = k - int(b.periods[i])
            if late < 0:
                mode[i] = self.mode[i]
            else:
                S_late, Q_late = self.history[late]
                mode[i] = self.monitor.core.step(
                    self.mode[i : i + 1], S_late[j : j + 1], Q_late[j : j + 1], self.P[i : i + 1]
                )[0]
        return mode

    def _delayed(self) -> NDArray[np.int64]:
        """The indices of the `delay` agents, ascending."""
        return np.flatnonzero(self.behaviours.of_kind("delay"))

    def bias(self, d: Decision, samples: Array) -> Array:
        """The generated RK4 samples of every agent in its mode → the true ones: a `bias` agent
        (once active) is integrated again with its velocity turned by its heading bias.

        With a `[world]` table that moves, every agent is integrated again under it
        (:class:`rulec.sim.perturb.Truth`), and ``errors`` receives the period's model errors
        (N,): the distance (the ruleset's, §4.9) of each agent's true path from the path of the
        model in its mode from its true state (NaN for a set-valued law or an active `bias`)."""
        b = self.behaviours
        biased = np.nonzero((b.kind == "bias") & (d.k * self.period >= b.start - 1e-9))[0]
        if self.truth is not None:
            return self._truth(d, samples, biased)
        if biased.size:
            samples[biased] = _rk4_biased(
                self.monitor.core,
                d.mode[biased],
                d.state[biased],
                self.P[biased],
                b.heading[biased],
                self.period,
                self.scenario.substeps,
                self.xy or (0, 1),
            )
        free = np.asarray(self.monitor.core.SET_VALUED, dtype=bool)[d.mode]
        free[biased] = False
        chosen = np.nonzero(free)[0]
        if chosen.size:
            samples[chosen] = _rk4_signal(
                self.monitor.core,
                d.mode[chosen],
                d.state[chosen],
                self.P[chosen],
                self.period,
                self.scenario.substeps,
                self.signals,
            )
        return samples

    def _truth(self, d: Decision, samples: Array, biased: NDArray[np.int64]) -> Array:
        """The true samples of the period under the `[world]` table (see :meth:`bias`)."""
        assert self.truth is not None and self.xy is not None
        core, n = self.monitor.core, self.scenario.substeps
        turn = np.zeros(d.mode.size)
        turn[biased] = self.behaviours.heading[biased]
        free = np.asarray(core.SET_VALUED, dtype=bool)[d.mode]
        free[biased] = False
        chosen = int(np.count_nonzero(free))
        signal = _signal(self.signals, n, chosen, int(core.N_INPUTS)) if chosen else None
        true = self.truth.motion(d.mode, d.state, n, turn, free, signal)
        xy = list(self.xy)
        compare = ver.distance_of(ver.distance_in(core))
        error = np.asarray(compare(true[..., xy], samples[..., xy]), dtype=float)
        error[free] = np.nan
        error[biased] = np.nan
        self.errors.append(error)
        return true


def _subevents(
    core: Any, pose: Array, slots: NDArray[np.int64], mask: NDArray[np.bool_], P: Array
) -> NDArray[np.bool_]:
    """Every agent's sub-events (N, NR) from its pose (N, D) and its neighbours' (slots, mask
    (N, K)): ``core.subevents`` of each (agent, neighbour) pair alone — whole poses: filters read
    them — OR-ed over the agent's neighbours. The same sub-events as ``core.subevents`` on the
    padded slots (each point is tested on its own, then OR-ed), without testing the padding."""
    row, at = np.nonzero(mask)  # by agent
    out = np.zeros((pose.shape[0], len(core.REGIONS)), dtype=bool)
    if row.size == 0:
        return out
    one = np.ones((row.size, 1), dtype=bool)
    each = core.subevents(pose[row], pose[slots[row, at]][:, None, :], one, P[row])
    first = np.flatnonzero(np.concatenate([[True], row[1:] != row[:-1]]))
    out[row[first]] = np.logical_or.reduceat(np.asarray(each, dtype=bool), first, axis=0)
    return out


def _rk4_biased(
    core: Any, mode: Any, Q: Array, P: Array, bias: Array, T: float, n: int, xy: tuple[int, int]
) -> Array:
    """The generated closed loop integrated by the same RK4 (``rulec.runtime.integrate``), with
    the position derivatives rotated by ``bias``."""
    c, s = np.cos(bias)[:, None], np.sin(bias)[:, None]
    ix, iy = xy

    def f(q: Array) -> Array:
        d = np.array(core.deriv(mode, q, P), dtype=float)
        dx, dy = d[:, ix].copy(), d[:, iy].copy()
        d[:, ix] = c[:, 0] * dx - s[:, 0] * dy
        d[:, iy] = s[:, 0] * dx + c[:, 0] * dy
        return d

    out: Array = rk4(f, Q, np.full(Q.shape[0], T / n), n)
    return out


def _rk4_signal(
    core: Any, mode: Any, Q: Array, P: Array, T: float, n: int, rng: np.random.Generator
) -> Array:
    """The motion of agents (B,) in set-valued modes under a random input signal within the
    bounds: each bounded input at a fraction r of the way from its lower bound to its upper one
    (at the current state), r held over each of the n steps of the period. Per agent and period,
    a third of the time r is one extreme (0 or 1 per input) held all period, a third one uniform
    value held all period, a third a new uniform value every step. Inputs with a fixed law follow
    it. The same RK4 (``rulec.runtime.integrate``)."""
    b = Q.shape[0]
    r = _signal(rng, n, b, int(core.N_INPUTS))
    held: dict[str, Array] = {}

    def f(q: Array) -> Array:
        lo, hi = core.ilaw(mode, q, q, P)
        u = lo + held["r"] * (hi - lo)
        return np.asarray(core.dynamics(q, u, P), dtype=float)

    out = np.empty((b, n + 1, Q.shape[1]))
    out[:, 0] = Q
    q = Q
    for k in range(n):  # one RK4 step at a time, the signal held over it
        held["r"] = r[k]
        q = rk4(f, q, np.full(b, T / n), 1)[:, -1]
        out[:, k + 1] = q
    return out


def _signal(rng: np.random.Generator, n: int, b: int, nu: int) -> Array:
    """The input signal of b agents in set-valued modes over n steps → the fractions r (n, b,
    nu) of the way from each input's lower bound to its upper one (:func:`_rk4_signal`)."""
    r = rng.random((n, b, nu))
    kind = rng.integers(0, 3, b)
    r[:, kind < 2] = r[0, kind < 2]
    r[:, kind == 0] = np.round(r[:, kind == 0])
    return r


def _problem(sc: Scenario, message: str) -> Any:
    from rulec.diagnostics import Diagnostic, Span

    return Diagnostic("scenario", "error", message, Span(sc.file, 1, 1, 1, 2))
