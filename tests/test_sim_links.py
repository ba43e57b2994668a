"""The simulator's period loop (rulec.sim.run.run_periods) with links found on the spatial grid.

The oracle is the loop as it was: every period the networkx communication graph of the positions
at the start of the period (rulec.sim.comm.comm_graph), as a dense (N, N) adjacency matrix. On
every shipped scenario (range links, explicit pairs, faults, liars) and on a random swarm, every
period's verdicts are the same, field for field. Mutants killed: the links of the positions at
the end of the period (``snap.positions[:, -1]``), the scenario's pairs ignored
(example1_hidden_cause, whose links are pairs).
"""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import ROOT

from rulec.api import load_monitor
from rulec.runtime import jit
from rulec.runtime.monitor import PeriodVerdicts
from rulec.sim.campaign import swarm
from rulec.sim.comm import adjacency, comm_graph
from rulec.sim.monitors import monitors_for
from rulec.sim.run import run_periods
from rulec.sim.scenario import Scenario, load_scenario
from rulec.sim.world import World

SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def _dense_loop(scenario: Scenario, world: World, monitors: object, periods: int) -> list[Any]:
    rng = np.random.default_rng(scenario.seed)
    out = []
    for k in range(periods):
        snap = world.step(k)
        g = comm_graph(scenario.names, snap.pose[:, :2], scenario.comm_range, scenario.links)
        out.append(monitors.step(snap, adjacency(g, scenario.names), rng))  # type: ignore[attr-defined]
    return out


def _same(a: PeriodVerdicts, b: PeriodVerdicts) -> None:
    for f in fields(PeriodVerdicts):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f.name
        else:
            assert x == y, f.name


def _both(scenario: Scenario, model: object, cap: int) -> tuple[list[Any], list[Any]]:
    """Both loops over the scenario's periods, at most ``cap`` of them."""
    got = []
    for grid in (True, False):
        package = load_monitor(scenario.ruleset)
        world = World(scenario, model, package)  # type: ignore[arg-type]
        monitors = monitors_for(world, package)
        periods = min(cap, math.floor(scenario.duration / world.period + 1e-9))
        if grid:
            got.append(run_periods(scenario, world, monitors, periods)[1])
        else:
            got.append(_dense_loop(scenario, world, monitors, periods))
    return got[0], got[1]


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_period_is_judged_as_with_the_dense_graph_on_a_shipped_scenario(path: Path) -> None:
    scenario, model = load_scenario(path)
    grid, dense = _both(scenario, model, 40)
    for a, b in zip(grid, dense, strict=True):
        _same(a, b)


def test_every_period_is_judged_as_with_the_dense_graph_in_a_swarm(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Both loops on one kernel path: under ``auto`` the first loop's early batches take the
    numpy kernels until a large one (the consensus of the swarm's pairs) has taken the compiled
    ones, and the controlled predictions of the two paths differ in the last bits."""
    if jit.compiled():
        monkeypatch.setenv("RULEC_KERNELS", "compiled")
    ruleset = ROOT / "rulesets" / "planet.rules"
    from rulec.pipeline import load

    model = load(ruleset)
    scenario = swarm(ruleset, model, 80, seed=5, cell=400.0)
    grid, dense = _both(scenario, model, 4)
    assert sum(v.observer.size for v in grid) > 500
    for a, b in zip(grid, dense, strict=True):
        _same(a, b)
