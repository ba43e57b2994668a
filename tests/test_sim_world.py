"""The world's motion: a heading bias turns the velocity and nothing else."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rulec
from rulec.sim.world import Decision, World, _rk4_biased

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("bias_deg", [0.0, 20.0, -35.0])
def test_a_heading_bias_rotates_the_path_of_a_straight_flight(bias_deg: float) -> None:
    core = rulec.load_monitor(ROOT / "rulesets" / "example1.rules").core
    P = core.param_row()[None]
    Q = np.zeros((1, 2))
    mode = np.array([0])  # Cruise: straight along +x at v
    plain = core.simulate(mode, Q, P, 20)
    bias = np.radians(bias_deg)
    turned = _rk4_biased(core, mode, Q, P, np.array([bias]), 1.0, 20, (0, 1))
    rot = np.array([[np.cos(bias), -np.sin(bias)], [np.sin(bias), np.cos(bias)]])
    np.testing.assert_allclose(turned[0], plain[0] @ rot.T, atol=1e-9)
    if bias_deg == 0.0:
        assert (turned == plain).all()


PACKAGES = {p.stem: rulec.load_monitor(p) for p in sorted((ROOT / "rulesets").glob("*.rules"))}


@pytest.mark.parametrize("name", sorted(PACKAGES))
@pytest.mark.parametrize("seed", range(4))
def test_the_sub_events_pair_by_pair_are_those_of_the_padded_slots(name: str, seed: int) -> None:
    """The world's sub-events, each (agent, neighbour) pair tested alone and OR-ed per agent,
    against ``core.subevents`` on the padded neighbour slots (the oracle), for every shipped
    ruleset: agents on a lattice of whole metres in a few clusters (many at a region's edge,
    some at one position), headings in whole degrees, random types, agents with
    no neighbour. Mutants killed: the padding tested too (``mask`` ignored: slot 0 counts), the
    OR taken over the first neighbour only, the rows of ``reduceat`` shifted by one agent."""
    from rulec.runtime.spatial import neighbour_slots
    from rulec.sim.world import _subevents

    core = PACKAGES[name].core
    rng = np.random.default_rng(seed)
    n = 150
    types = list(core.AGENT_TYPES)
    P = core.param_rows([types[i] for i in rng.integers(0, len(types), n)])
    reach = float(np.max(core.region_max_distances(np.zeros((n, 2)), P), initial=0.0))
    spread = max(1, int(reach * rng.choice([0.5, 2.0, 8.0])))
    xy = rng.integers(-spread, spread + 1, (n, 2)).astype(float)
    xy[rng.random(n) < 0.1] = xy[0]  # a few at one position
    heading = np.radians(rng.integers(0, 360, n).astype(float))
    extra = [rng.integers(0, 50, n).astype(float)] if int(core.POSE_COLUMNS) == 4 else []
    pose = np.stack([xy[:, 0], xy[:, 1], heading, *extra], axis=1)
    slots, mask = neighbour_slots(pose[:, :2], reach)
    want = np.asarray(core.subevents(pose, pose[slots], mask, P), dtype=bool)
    got = _subevents(core, pose, slots, mask, P)
    assert got.dtype == np.bool_ and got.shape == want.shape
    assert np.array_equal(got, want)
    assert want.any() and not want.all()  # the case means something


@pytest.mark.parametrize("seed", [1, 2])
def test_a_delayed_agent_enters_what_the_rules_chose_its_periods_before(seed: int) -> None:
    """A `delay` agent's mode at t_k is the rules' step from its mode before, on its sub-events
    and state of period k − periods (its own mode before that many periods exist), read here
    from the decisions of those periods (the oracle), not from the world's history; the other
    agents keep no history. Mutants killed: the history's rows taken by agent index (every
    agent's rows kept no more), a delay one period short (``late = k − periods + 1``)."""
    from rulec.api import load_monitor
    from rulec.pipeline import load
    from rulec.sim.campaign import swarm

    ruleset = ROOT / "rulesets" / "planet.rules"
    model, package = load(ruleset), load_monitor(ruleset)
    world = World(swarm(ruleset, model, 300, seed), model, package)
    late = np.flatnonzero(world.behaviours.kind == "delay")
    assert late.size == 1
    i, p = int(late[0]), int(world.behaviours.periods[late[0]])
    decisions, before = [], []
    for k in range(p + 6):
        before.append(int(world.mode[i]))
        d = world.decide(k)
        decisions.append(d)
        world.move(d, *_motion(world, d))
        if k < p:
            assert d.mode[i] == before[k]
        else:
            old = decisions[k - p]
            want = package.core.step(np.array([before[k]]), old.subevents[i : i + 1],
                                     old.state[i : i + 1], world.P[i : i + 1])[0]  # fmt: skip
            assert d.mode[i] == want
    assert all(S.shape[0] == 1 for S, _ in world.history)


def _motion(world: World, d: Decision) -> tuple[np.ndarray, np.ndarray]:
    """The world's samples and positions of a decision (as ``World.step`` computes them)."""
    from rulec.runtime.motion import integrate_by_mode, positions_by_mode

    core = world.monitor.core
    raw = integrate_by_mode(core, d.mode, d.state, world.P, world.scenario.substeps)
    samples = world.bias(d, raw)
    return samples, positions_by_mode(core, d.mode, samples, world.P, world.xy)
