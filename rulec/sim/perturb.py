"""Perturb: a :class:`~rulec.sim.world_table.WorldPlan` → the true motion of a period and the
measurements that go missing, where the world is not the monitors' model.

Input per period: the modes the agents enter, their states at t_k, the heading turn of `bias`
agents, which agents fly a set-valued law and its input signal. Output: the true samples (N, S +
1, NS) over the period. The motion is the ruleset's dynamics f(q, u) integrated by the same RK4
(``rulec.runtime.integrate``, one step at a time), with:

- **lag**: the inputs u that move the robot are actuator states that follow the law's commanded
  inputs c(q) to first order, du/dt = (c − u) / τ, across periods (at the start, u = c);
- **speed and heading noise**: per agent and period, a speed error ε_v ~ N(0, σ_v) and a heading
  error ε_ψ ~ N(0, σ_ψ), held over the period: the velocity (ẋ, ẏ) is turned by ε_ψ (and by a
  `bias` agent's heading bias) and its norm s becomes max(s + ε_v, 0) where s > 0 (a velocity
  of norm 0 has no direction and stays 0);
- **drift**: the field :func:`drift` added to (ẋ, ẏ).

The states the pose reads as x and y are the position; the other states keep the dynamics' own
derivatives (a robot's broadcast heading and speed state what its autopilot believes). The
noise comes from ``numpy.random.default_rng([WORLD_SEED, plan.seed])``, two normal draws per
agent and period, whatever the σ, so that runs at two noise levels share their draws.

:func:`missing` says which (observer, target) measurements of a period are missing: drawn per
period from ``default_rng([DROP_SEED, plan.seed, k])`` (one uniform number per ordered pair of
agents, so that a pair's fate does not depend on the others), and the blackout windows.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime.faults import TOLERANCE
from rulec.runtime.integrate import rk4
from rulec.sim.world_table import WorldPlan

Array = NDArray[np.float64]
Bool = NDArray[np.bool_]
WORLD_SEED = 0x3D1F  # with the plan's seed: the process noise
DROP_SEED = 0xD40  # with the plan's seed and the period: the dropouts


def drift(plan: WorldPlan, x: Array, y: Array) -> tuple[Array, Array]:
    """Positions x, y (...) → the drift (wx, wy) there: the constant `wind`, plus `shear` · y
    along x, plus the Rankine vortex (tangential, ``speed`` · d / R within the radius R of the
    centre, ``speed`` · R / d beyond it, counter-clockwise for a positive speed, 0 at the
    centre)."""
    wx = np.full(np.shape(x), plan.wind[0]) + plan.shear * y
    wy = np.full(np.shape(y), plan.wind[1])
    v = plan.vortex
    if v is not None:
        dx, dy = x - v.centre[0], y - v.centre[1]
        d2 = dx * dx + dy * dy
        R = v.radius
        with np.errstate(divide="ignore", invalid="ignore"):
            gain = np.where(d2 <= R * R, v.speed / R, v.speed * R / np.where(d2 > 0, d2, 1.0))
        wx = wx - gain * dy
        wy = wy + gain * dx
    return wx, wy


@dataclass
class Truth:
    """The true motion of a team under a plan, and the state it carries from period to period:
    the actuators' inputs (with a lag) and the process noise's generator."""

    plan: WorldPlan
    core: Any  # the generated core of the ruleset
    P: Array  # (N, NP)
    xy: tuple[int, int]  # the states that are the pose's x and y
    period: float
    actual: Array | None = None  # (N, NU): the actuators' inputs at t_k (a lag only)
    rng: np.random.Generator = field(init=False)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([WORLD_SEED, self.plan.seed])

    def begin(self, mode: NDArray[np.int64], Q: Array) -> None:
        """The team's start: with a lag, the actuators at the start modes' commanded inputs."""
        if self.plan.lag > 0:
            self.actual = np.array(self.core.decode(mode, Q, self.P), dtype=float)

    def motion(
        self,
        mode: NDArray[np.int64],
        Q: Array,
        n: int,
        turn: Array,
        free: Bool,
        signal: Array | None,
    ) -> Array:
        """Modes (N,), states (N, NS) at t_k, n steps, the heading turn (N,) of `bias` agents
        (radians, 0 for the others), which agents fly a set-valued law with the fractions
        ``signal`` (n, F, NU) of their input bounds (F: those agents) → the true samples (N, n + 1,
        NS). With a lag the actuators move on to t_k+1."""
        core, P, plan = self.core, self.P, self.plan
        N, ns = Q.shape
        eps = self.rng.standard_normal((N, 2))
        dv = plan.speed_noise * eps[:, 0]
        angle = turn + plan.heading_noise * eps[:, 1]
        c, s = np.cos(angle), np.sin(angle)
        ix, iy = self.xy
        lag = plan.lag
        chosen = np.nonzero(free)[0]
        held: dict[str, Array] = {}

        def command(q: Array) -> Array:
            u = np.array(core.decode(mode, q, P), dtype=float)
            if chosen.size:
                lo, hi = core.ilaw(mode[chosen], q[chosen], q[chosen], P[chosen])
                u[chosen] = lo + held["r"] * (hi - lo)
            return u

        def f(z: Array) -> Array:
            q = z[:, :ns]
            cmd = command(q)
            u = z[:, ns:] if lag > 0 else cmd
            d = np.array(core.dynamics(q, u, P), dtype=float)
            dx, dy = d[:, ix].copy(), d[:, iy].copy()
            vx, vy = c * dx - s * dy, s * dx + c * dy
            speed = np.hypot(vx, vy)
            norm = np.maximum(speed + dv, 0.0) / np.where(speed > 0, speed, 1.0)
            scale = np.where(speed > 0, norm, 1.0)
            wx, wy = drift(plan, q[:, ix], q[:, iy])
            d[:, ix] = vx * scale + wx
            d[:, iy] = vy * scale + wy
            if lag > 0:
                return np.concatenate([d, (cmd - u) / lag], axis=1)
            return d

        z = Q if self.actual is None or lag <= 0 else np.concatenate([Q, self.actual], axis=1)
        out = np.empty((N, n + 1, z.shape[1]))
        out[:, 0] = z
        h = np.full(N, self.period / n)
        with np.errstate(all="ignore"):
            for k in range(n):  # one RK4 step at a time, a set-valued law's signal held over it
                if signal is not None:
                    held["r"] = signal[k]
                z = rk4(f, z, h, 1)[:, -1]
                out[:, k + 1] = z
        if lag > 0:
            self.actual = out[:, -1, ns:].copy()
        result: Array = out[:, :, :ns]
        return result


def missing(
    plan: WorldPlan, names: tuple[str, ...], k: int, period: float, obs: NDArray[Any], tgt: Any
) -> Bool:
    """Period k's (observer, target) pairs (B,) → which measurements are missing (B,): a dropout
    drawn per ordered pair of agents with probability `dropout`, or a blackout window holding
    the period (start ≤ k·T < end) that names the observer (or every one) and the target (or
    every one)."""
    obs, tgt = np.asarray(obs, dtype=np.int64), np.asarray(tgt, dtype=np.int64)
    out = np.zeros(obs.size, dtype=bool)
    if plan.dropout > 0:
        n = len(names)
        u = np.random.default_rng([DROP_SEED, plan.seed, k]).random((n, n))
        out |= u[obs, tgt] < plan.dropout
    t = k * period
    index = {name: i for i, name in enumerate(names)}
    for b in plan.blackouts:
        if not b.start - TOLERANCE <= t < b.end - TOLERANCE:
            continue
        hit = np.ones(obs.size, dtype=bool)
        if b.observer is not None:
            hit &= obs == index[b.observer]
        if b.target is not None:
            hit &= tgt == index[b.target]
        out |= hit
    return out
