"""Campaigns under message loss: the same runs at every loss level, no false alarm, the share of
bundle copies lost as the plan says."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from rulec.pipeline import load
from rulec.sim.campaign import Plan, run_one, scenario_for

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"


def test_a_loss_level_changes_only_the_fault_plan_of_a_run() -> None:
    model = load(EXAMPLE1)
    for index in range(5):
        plain = scenario_for(model, EXAMPLE1, 7, index)
        lossy = scenario_for(model, EXAMPLE1, 7, index, loss=0.2)
        assert plain.faults is None
        assert lossy.faults is not None and lossy.faults.loss == 0.2
        assert lossy.faults.seed == lossy.seed
        assert replace(lossy, faults=None) == plain


def test_lossy_runs_raise_no_false_alarm_and_lose_their_share() -> None:
    for index in (0, 3):
        base = run_one(Plan(EXAMPLE1, 5), index)
        lossy = run_one(Plan(EXAMPLE1, 5, loss=0.3), index)
        assert base.copies == (0, 0, 0) and base.loss == 0.0
        assert lossy.loss == 0.3 and lossy.false_alarms == () and lossy.premature is None
        sent, lost, _ = lossy.copies
        if sent:
            assert 0.15 < lost / sent < 0.45
        assert (lossy.agents, lossy.periods, lossy.verdicts) == (base.agents, base.periods,
                                                                 base.verdicts)  # fmt: skip
