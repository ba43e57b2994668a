"""The monitors' lower approximation under measurement noise (LANGUAGE.md §4.6), as a property.

With measurement errors within the noise margin, for every observer–target pair: x is never a false
1, and wherever it is declared exact it equals the target's true sub-event — for the sensor
footprint of planet and the visibility table of example1, observers and agents near region
boundaries included.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.pipeline import front_end
from rulec.sim.monitors import monitors_for
from rulec.sim.scenario import AgentSpec, Behaviour, Scenario
from rulec.sim.world import Decision, World

ROOT = Path(__file__).resolve().parent.parent
SIGMA = 0.5


class BoundedNoise:
    """A generator whose Gaussian draws are cut at 3σ per axis: errors within the margin."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def normal(self, loc: float, scale: float, shape: tuple[int, ...]) -> Any:
        return np.clip(self.rng.normal(loc, scale, shape), -3 * scale, 3 * scale)


def _world(name: str, xy: np.ndarray, headings: np.ndarray) -> tuple[World, Any]:
    ruleset = ROOT / "rulesets" / f"{name}.rules"
    model = front_end(ruleset).model
    assert model is not None
    monitor = rulec.load_monitor(ruleset)
    agents = tuple(
        AgentSpec(f"A{i}", "default", _state(name, p, h), {}, None, Behaviour())
        for i, (p, h) in enumerate(zip(xy, headings, strict=True))
    )
    sc = Scenario("t.toml", ruleset, 10.0, 0, 20, SIGMA, None, (), agents)
    return World(sc, model, monitor), monitor


def _state(name: str, p: np.ndarray, heading: float) -> dict[str, float]:
    if name == "planet":
        return {"x": float(p[0]), "y": float(p[1]), "psi": float(heading), "v": 18.0}
    return {"x": float(p[0]), "y": float(p[1])}


@settings(max_examples=200, deadline=None)
@given(
    name=st.sampled_from(["example1", "planet"]),
    n=st.integers(2, 7),
    seed=st.integers(0, 2**31 - 1),
)
def test_lower_approximation_is_never_a_false_1_and_exact_where_it_says(
    name: str, n: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    # A crowd around the first agent, half of it within metres of a region's outer radius.
    r = rng.choice([300.0, 500.0, 600.0], n - 1) + rng.uniform(-4, 4, n - 1)
    b = rng.uniform(-np.pi, np.pi, n - 1)
    ring = np.stack([r * np.cos(b), r * np.sin(b)], axis=1)
    spread = rng.uniform(-650, 650, (n - 1, 2))
    xy = np.concatenate([[[0.0, 0.0]], np.where(rng.random((n - 1, 1)) < 0.5, ring, spread)])
    headings = rng.uniform(-np.pi, np.pi, n) if name == "planet" else np.zeros(n)
    world, monitor = _world(name, xy, headings)
    core = monitor.core
    mons = monitors_for(world, monitor)
    pose = core.pose_in_mode(world.mode, world.state, world.P)
    truth = np.stack([
        core.subevents(pose[h : h + 1], np.delete(pose[:, :2], h, 0)[None],
                       np.ones((1, n - 1), bool), world.P[h : h + 1])[0]
        for h in range(n)
    ])  # fmt: skip
    d = Decision(0, world.state, pose, truth, world.mode, world.mode)
    obs, tgt = mons._pairs(d)
    if obs.size == 0:
        return
    noise = BoundedNoise(seed)
    tpose = pose[tgt].copy()
    tpose[:, :2] += noise.normal(0.0, SIGMA, (obs.size, 2))
    x, exact = mons._lower(d, obs, tgt, tpose, noise)  # type: ignore[arg-type]
    assert not (x & ~truth[tgt]).any(), "a false 1"
    assert (x[exact] == truth[tgt][exact]).all(), "declared exact, but wrong"
