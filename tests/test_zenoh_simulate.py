"""``rulec simulate --transport zenoh``: one node process per robot, whose verdicts must be those
of the in-process run, number for number (every verdict, distance, sub-event, consensus record and
log line), both on the numpy kernels (runs compared bit for bit take one kernel path).

Node processes talk over Zenoh on tcp/127.0.0.1 only (peer mode, no multicast scouting); every
process started here is waited for or stopped, every session closed.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")

from rulec.sim.networked import NetworkOptions, simulate_networked  # noqa: E402
from rulec.sim.result import RunResult  # noqa: E402
from rulec.sim.run import simulate  # noqa: E402
from rulec.sim.scenario import load_scenario  # noqa: E402

pytestmark = pytest.mark.usefixtures("numpy_kernels")
ROOT = Path(__file__).resolve().parents[1]
TRACE_FIELDS = (
    "candidates", "distances", "consensus_decided", "predicted", "measured", "agreed", "known",
    "own", "own_exact", "forced", "resolved",
)  # fmt: skip


def assert_same_run(a: RunResult, b: RunResult) -> None:
    """Every verdict, number and record of two runs of a scenario."""
    assert a.verdicts_json() == b.verdicts_json()
    assert set(a.monitors) == set(b.monitors)
    for pair, ta in a.monitors.items():
        tb = b.monitors[pair]
        assert (ta.verdicts, ta.alone) == (tb.verdicts, tb.alone), pair
        for f in TRACE_FIELDS:
            x, y = getattr(ta, f), getattr(tb, f)
            assert (x is None) == (y is None), (pair, f)
            if x is not None:
                np.testing.assert_array_equal(x, y, err_msg=f"{pair} {f}")
    assert a.consensus == b.consensus
    assert a.log == b.log


@pytest.mark.parametrize(
    ("name", "duration"),
    [
        ("example1_consensus", 35.0),  # H is flagged through the consensus from period 31 on
        ("example1_relay", None),  # a relay chain of five: several rounds per period
    ],
)
def test_simulate_over_zenoh_gives_the_in_process_verdicts(
    name: str, duration: float | None
) -> None:
    scenario, model = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    if duration is not None:
        scenario = replace(scenario, duration=duration)
    here = simulate(scenario, model)
    there = simulate_networked(scenario, model, net=NetworkOptions(start=60.0))
    assert_same_run(here, there)
    assert any(t.reputation[0] == "misbehaving" for t in here.monitors.values())


@pytest.mark.parametrize(
    ("name", "claims"),
    [
        ("planet_liar_frames", None),  # signed claims, f = 1: the liar fails
        ("planet_liar_excuses", "off"),  # plain eq. (8): the liars excuse A1 before A4
    ],
)
def test_liars_lie_over_zenoh_as_in_process(name: str, claims: str | None) -> None:
    """The world sends the liar plan with the observations and starts the nodes with the
    scenario's consensus; each liar's node lies through its transport's rewrite hook."""
    from rulec.sim.liar_table import with_claims

    scenario, model = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    scenario = replace(scenario, duration=12.0, resilience=with_claims(scenario.resilience, claims))
    here = simulate(scenario, model)
    there = simulate_networked(scenario, model, net=NetworkOptions(start=60.0))
    a, b = here.verdicts_json(), there.verdicts_json()
    ra, rb = a.pop("resilience"), b.pop("resilience")
    assert a == b
    for pair, ta in here.monitors.items():
        assert ta.verdicts == there.monitors[pair].verdicts, pair
    assert here.consensus == there.consensus
    assert ra["liars"] == rb["liars"] and rb["lies"] > 0  # the nodes lied
    if claims is None:
        assert here.reputation("A4", "A1")[0] == "cooperative"
        # the liar signs one lie for everyone: no correct robot is shown an equivocation (the
        # liar's own node sees its lie come back, which is not a correct robot's alarm)
        assert ra["alarms_by"] == rb["alarms_by"] == []
    else:
        assert here.reputation("A4", "A1")[0] != "misbehaving"
        assert here.reputation("A2", "A1")[0] == "misbehaving"


def test_a_keys_folder_of_another_team_runs_as_its_roster_team(tmp_path: Path) -> None:
    """A scenario's `[resilience] keys` of team `survey`: in process the claims are that team's;
    over Zenoh the world and its nodes run as `survey` too (a node refuses a roster of another
    team than its own), every node with the same fresh session, and the verdicts are equal."""
    from rulec.keyfiles import write_team
    from rulec.sim.liar_table import Resilience
    from rulec.sim.networked import consensus_options, network_team

    scenario, model = load_scenario(ROOT / "scenarios" / "planet_liar_frames.toml")
    write_team(tmp_path / "keys", "survey", list(scenario.names))
    r = scenario.resilience
    assert r is not None and r.claims == "signed"
    scenario = replace(
        scenario, duration=4.0, resilience=Resilience(r.f, "signed", tmp_path / "keys")
    )
    assert network_team(scenario, "sim") == "survey"
    assert network_team(replace(scenario, resilience=r), "sim") == "sim"  # keys of the run's own
    one, two = (consensus_options(scenario, "survey", tmp_path) for _ in range(2))
    sessions = [o[o.index("--session") + 1] for o in (one, two)]
    assert all(sessions) and sessions[0] != sessions[1]  # fresh for each run
    here = simulate(scenario, model)
    there = simulate_networked(
        scenario, model, net=NetworkOptions(start=60.0, logs=tmp_path / "nodes")
    )
    a, b = here.verdicts_json(), there.verdicts_json()
    a.pop("resilience"), b.pop("resilience")
    assert a == b
    assert here.consensus == there.consensus
    logs = sorted((tmp_path / "nodes").glob("*.jsonl"))
    assert len(logs) == len(scenario.names)
