"""Verdicts under faults, against the truth the simulator knows.

In every period of a simulated team (the example1 scenarios, noise 0, random fault plans), with
the same measurements and the same memory of modes, three knowledges of each target's sub-events
are judged:

- K_faults: the consensus through a LossyTransport of the plan (crashed observers removed);
- K_free: the fault-free consensus (the fixed point, ``Monitor.agree`` without a transport);
- K_truth: the target's true sub-events s from the world, every one known.

What is tested, precisely: every sub-event known in K_faults is s (exact), and K_faults knows
no more than K_free; the verdict from K_faults is either the verdict from K_truth or
`uncertain`, and likewise either the verdict from K_free or `uncertain`. So a target that the
full knowledge judges cooperative — every cooperative target, since with exact sub-events its
own mode is forced and its path within accuracy — is never `misbehaving` under faults, and a
target that the full knowledge judges misbehaving (its deviation is manifest) is never
`cooperative` under faults. (The argument: less knowledge, consistent with s, makes the exact
predictor's possible modes a superset and its forced modes a subset.)
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec.api import load_monitor
from rulec.runtime.faults import Crash, FaultPlan, LossyTransport, Partition
from rulec.runtime.links import CachedLinks, MatrixLinks
from rulec.runtime.monitor import Knowledge, Monitor, PeriodVerdicts
from rulec.runtime.verify import COOPERATIVE, MISBEHAVING, UNCERTAIN
from rulec.sim.comm import adjacency, comm_graph
from rulec.sim.monitors import monitors_for
from rulec.sim.run import simulate
from rulec.sim.scenario import Scenario, load_scenario
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
NAMES = ("example1_consensus", "example1_hidden_cause", "example1_relay", "example1_stuck")
_LOADED: dict[str, tuple[Scenario, Any]] = {}


def _load(name: str) -> tuple[Scenario, Any]:
    if name not in _LOADED:
        _LOADED[name] = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    return _LOADED[name]


@st.composite
def plans(draw: st.DrawFn, names: tuple[str, ...], periods: int) -> FaultPlan:
    window = st.tuples(st.integers(0, periods), st.integers(1, periods))
    parts = []
    if draw(st.booleans()):
        order = draw(st.permutations(names))
        cut = draw(st.integers(1, len(names) - 1))
        start, length = draw(window)
        parts.append(
            Partition((frozenset(order[:cut]), frozenset(order[cut:])), start, start + length)
        )
    crashes = []
    if draw(st.booleans()):
        start, length = draw(window)
        crashes.append(Crash(draw(st.sampled_from(names)), start, start + length))
    lo = draw(st.integers(0, 1))
    return FaultPlan(
        seed=draw(st.integers(0, 2**32)),
        loss=draw(st.sampled_from((0.1, 0.3, 0.6, 0.9))),
        delay=(lo, lo + draw(st.integers(0, 2))),
        partitions=tuple(parts),
        crashes=tuple(crashes),
    )


def _judge(m: Monitor, kn: Knowledge, measured: Any) -> PeriodVerdicts:
    cand = m.candidates(kn)
    return m.judge(cand, m.predict(cand), measured)


def _check_period(
    m: Monitor, kn: Knowledge, links: CachedLinks, plan: FaultPlan, truth: Any, measured: Any
) -> PeriodVerdicts:
    """The three knowledges of one period judged with the same memory; the faulty one is
    returned (and remembered by ``m``)."""
    faulty = m.agree(kn, links, transport=LossyTransport(links, plan))
    free = m.agree(kn, links)
    exact = replace(kn, agreed=truth, known=np.ones_like(truth))
    known = faulty.known
    assert np.array_equal(faulty.agreed[known], truth[known]), "a known sub-event is not s"
    assert not (known & ~free.known).any(), "more known than without faults"
    v_truth = _judge(copy.copy(m), exact, measured).verdict
    v_free = _judge(copy.copy(m), free, measured).verdict
    out = _judge(m, faulty, measured)
    v = out.verdict
    assert np.all((v == v_truth) | (v == UNCERTAIN)), (v, v_truth)
    assert np.all((v == v_free) | (v == UNCERTAIN)), (v, v_free)
    return out


def _run(name: str, plan: FaultPlan, periods: int) -> list[PeriodVerdicts]:
    base, model = _load(name)
    scenario = replace(base, noise=0.0, faults=plan)
    pkg = load_monitor(scenario.ruleset)
    world = World(scenario, model, pkg)
    mons = monitors_for(world, pkg)
    rng = np.random.default_rng(scenario.seed)
    out = []
    cooperative = np.array([not a.behaviour.misbehaving for a in scenario.agents])
    for k in range(periods):
        snap = world.step(k)
        g = comm_graph(scenario.names, snap.pose[:, :2], scenario.comm_range, scenario.links)
        links = CachedLinks(MatrixLinks(adjacency(g, scenario.names)))
        obs, noise = mons.observe(snap, snap.positions[:, 0], rng, scenario.substeps)
        down = plan.down_mask(scenario.names, k)
        assert not down[np.asarray(obs.observer)].any(), "a crashed robot judges"
        m = mons.monitor
        kn = m.sense(obs)
        tgt = np.asarray(obs.target)
        truth = np.asarray(snap.subevents, dtype=bool)[tgt]
        measured = snap.positions[tgt] + noise
        v = _check_period(m, kn, links, plan, truth, measured)
        assert not np.any((v.verdict == MISBEHAVING) & cooperative[tgt]), "a false alarm"
        out.append(v)
    return out


@settings(
    deadline=None, max_examples=10, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(st.data())
def test_faults_only_ever_turn_a_verdict_into_uncertain(data: st.DataObject) -> None:
    name = data.draw(st.sampled_from(NAMES))
    scenario, _ = _load(name)
    periods = data.draw(st.integers(4, 12))
    plan = data.draw(plans(scenario.names, periods))
    _run(name, plan, periods)


def test_a_misbehaving_target_is_still_flagged_through_loss_and_never_called_cooperative() -> None:
    """example1_relay at 30 % loss: H (stuck) is flagged by some observer, and no verdict on
    it is cooperative where the truth says misbehaving."""
    steps = _run("example1_relay", FaultPlan(seed=3, loss=0.3, delay=(0, 1)), 8)
    h = _load("example1_relay")[0].names.index("H")
    on_h = np.concatenate([s.verdict[s.target == h] for s in steps])
    assert (on_h == MISBEHAVING).any()
    assert not (on_h == COOPERATIVE).any()


def test_a_crashed_robot_restarts_without_memory() -> None:
    """example1_relay with O1 down in periods 3-5: it judges nothing then, and in period 6 it
    remembers nothing of before (every mode is possible for its targets again)."""
    scenario, model = _load("example1_relay")
    who, other = "O1", "H"
    plan = FaultPlan(crashes=(Crash(who, 3.0, 6.0),))
    sc = replace(scenario, faults=plan)
    pkg = load_monitor(sc.ruleset)
    world = World(sc, model, pkg)
    mons = monitors_for(world, pkg)
    rng = np.random.default_rng(sc.seed)
    seen = []
    for k in range(8):
        snap = world.step(k)
        g = comm_graph(sc.names, snap.pose[:, :2], sc.comm_range, sc.links)
        if k == 6:
            # before judging period 6: nothing remembered of the pair
            assert mons.monitor.remembered(who, other) is None
        v = mons.step(snap, adjacency(g, sc.names), rng)
        seen.append(v.verdict_of(who, other))
    assert seen[3:6] == ["unobserved"] * 3
    assert "unobserved" not in seen[:3] + seen[6:]
    assert [r.down for r in mons.fault_log] == [()] * 3 + [(who,)] * 3 + [()] * 2


@pytest.mark.parametrize("name", ["example1_relay", "planet_a2_fast"])
def test_an_empty_faults_table_changes_no_verdict(name: str) -> None:
    scenario, model = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    scenario = replace(scenario, duration=min(scenario.duration, 24.0))
    plain = simulate(scenario, model)
    lossless = simulate(replace(scenario, faults=FaultPlan(seed=1)), model)
    assert plain.faults is None and lossless.faults is not None
    assert plain.monitors.keys() == lossless.monitors.keys()
    for pair, trace in plain.monitors.items():
        assert trace.verdicts == lossless.monitors[pair].verdicts
    assert plain.verdicts_json()["consensus"] == lossless.verdicts_json()["consensus"]
    assert all(f.counts["lost"] == f.counts["late"] == 0 for f in lossless.faults)


def test_the_run_records_counts_and_each_pairs_decision_round() -> None:
    scenario, model = load_scenario(ROOT / "scenarios" / "example1_relay.toml")
    plan = FaultPlan(seed=2, loss=0.25, delay=(0, 2), crashes=(Crash("O2", 2.0, 4.0),))
    result = simulate(replace(scenario, duration=6.0, faults=plan), model)
    assert result.faults is not None and len(result.faults) == result.periods
    for k, (f, log) in enumerate(zip(result.faults, result.log, strict=True)):
        assert log["faults"]["down"] == list(f.down) == (["O2"] if k in (2, 3) else [])
        assert {"sent", "lost", "delivered", "delayed", "late"} <= log["faults"].keys()
        bound = len(result.names) - 1
        rounds = [m["decided_round"] for m in log["monitors"]]
        assert rounds and all(0 <= r <= bound for r in rounds)
    total = result.verdicts_json()["faults"]
    assert total["sent"] == sum(f.counts["sent"] for f in result.faults) > 0
    assert 0 < total["lost"] < total["sent"]
    assert not math.isnan(float(total["delivered"]))
