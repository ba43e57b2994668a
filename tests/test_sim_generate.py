"""Campaigns of any ruleset: the generic scenario generator (rulec.sim.generate).

- every generated scenario is valid: written as a scenario file (rulec.sim.scenario_file) it
  loads through the scenario loader as the same scenario, for random seeds and layouts of the
  shipped rulesets and of a ruleset no preset knows (tests/data/campaign/aisle.rules), and for
  random rulesets of the fuzz generator (bench/fuzz.py);
- the teams meet: the true world (rulec.sim.world, with no monitor in the loop) has regions
  occupied in every run, and the rules leave the initial mode in most;
- campaigns of rulesets it has never seen run, detect what manifests and raise no false alarm;
- the presets of planet and example1 are used with the default layout, the generic generator
  with any team option (tests/test_sim_campaign.py: the presets' campaigns are as they were).
"""

from __future__ import annotations

import math
import random
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec.api import load_monitor
from rulec.cli import main
from rulec.pipeline import front_end_text, load
from rulec.sim import campaign as cp
from rulec.sim.generate import (
    FAR,
    GEOMETRIES,
    DraftError,
    Layout,
    Profile,
    _most_periods,
    draft,
    parse_agents,
)
from rulec.sim.scenario import Scenario, load_scenario
from rulec.sim.scenario_file import scenario_text
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
AISLE = ROOT / "tests" / "data" / "campaign" / "aisle.rules"
RULESETS = {
    "aisle": AISLE,
    "colregs": ROOT / "rulesets" / "colregs.rules",
    "adsb": ROOT / "rulesets" / "adsb.rules",
    "planet": ROOT / "rulesets" / "planet.rules",
    "example1": ROOT / "rulesets" / "example1.rules",
}


def _round_trip(scenario: Scenario, folder: Path) -> Scenario:
    """A scenario → written into ``folder`` and loaded back by the scenario loader."""
    path = folder / "run.toml"
    path.write_text(scenario_text(scenario, folder), encoding="utf-8")
    loaded, _ = load_scenario(path)
    return loaded


def _assert_same(got: Scenario, want: Scenario) -> None:
    """The loaded scenario is the generated one (a bias heading within rounding of degrees)."""
    assert got.ruleset == want.ruleset.resolve()
    for key in ("duration", "seed", "substeps", "noise", "comm_range", "description"):
        assert getattr(got, key) == getattr(want, key), key
    assert (got.faults is None) == (want.faults is None)
    assert len(got.agents) == len(want.agents)
    for a, b in zip(got.agents, want.agents, strict=True):
        assert (a.name, a.type, a.mode) == (b.name, b.type, b.mode)
        assert dict(a.state) == dict(b.state) and dict(a.params) == dict(b.params)
        ba, bb = a.behaviour, b.behaviour
        assert (ba.kind, ba.mode, ba.instead, ba.periods, ba.start) == (
            bb.kind,
            bb.mode,
            bb.instead,
            bb.periods,
            bb.start,
        )
        assert math.isclose(ba.heading, bb.heading, rel_tol=1e-12, abs_tol=1e-15)
    assert not [w for w in got.warnings if "noise" not in w.message]


layouts = st.builds(
    Layout,
    st.one_of(st.none(), st.tuples(st.integers(2, 4), st.integers(0, 3)).map(
        lambda t: (t[0], t[0] + t[1])
    )),
    st.one_of(st.none(), st.floats(1.0, 5000.0)),
    st.sampled_from(GEOMETRIES),
)  # fmt: skip


@pytest.mark.parametrize("name", list(RULESETS))
@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(seed=st.integers(0, 2**32 - 1), index=st.integers(0, 10_000), layout=layouts)
def test_generated_scenarios_load_as_they_were_made(
    name: str, seed: int, index: int, layout: Layout, tmp_path: Path
) -> None:
    path = RULESETS[name]
    model = load(path)
    scenario = cp.scenario_for(model, path, seed, index, layout=layout, loss=0.1 * (index % 2))
    _assert_same(_round_trip(scenario, tmp_path), scenario)
    lo, hi = layout.agents or (2, 5)
    assert lo <= len(scenario.agents) <= hi


def test_a_large_team_stays_within_the_loader_s_limits(tmp_path: Path) -> None:
    """60 robots of planet: the run is cut to the predicted samples the loader allows."""
    path = RULESETS["planet"]
    scenario = cp.scenario_for(load(path), path, 0, 0, layout=Layout(agents=(60, 60)))
    assert len(scenario.agents) == 60 and scenario.duration >= 2.0
    _assert_same(_round_trip(scenario, tmp_path), scenario)


def _fuzz() -> Any:
    import importlib.util

    spec = importlib.util.spec_from_file_location("rulec_bench_fuzz", ROOT / "bench" / "fuzz.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_random_rulesets_give_valid_scenarios_or_say_why(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Rulesets of the fuzz generator with a sensor: those that compile either get scenarios that
    load as they were made, or a DraftError that names the ruleset."""
    monkeypatch.setenv("RULEC_CACHE", str(tmp_path / "cache"))
    fuzz = _fuzz()
    drafted = refused = 0
    for k in range(40):
        text = fuzz.Generator(random.Random(k), f"g{k}").ruleset(visible=True)
        fe = front_end_text(text)
        if not fe.ok or fe.model is None:
            continue
        path = tmp_path / f"g{k}.rules"
        path.write_text(text, encoding="utf-8")
        model, core = load(path), load_monitor(path).core
        try:
            profile = Profile.of(model, core)
        except DraftError as err:
            assert f"`g{k}`" in str(err)
            refused += 1
            continue
        for i in range(3):
            rng = np.random.default_rng([k, i])
            team = draft(profile, rng, Layout(geometry=GEOMETRIES[i % len(GEOMETRIES)]))
            scenario = cp.scenario_of(model, path, team, rng, "<fuzz>")
            _assert_same(_round_trip(scenario, tmp_path), scenario)
        drafted += 1
    assert drafted >= 5, (drafted, refused)


# --- the teams meet -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(RULESETS))
def test_teams_meet_and_the_rules_fire(name: str) -> None:
    """In the true world of 6 runs of the generic generator (cooperative robots), some region
    of some robot is occupied in every run, and some robot leaves the initial mode in most."""
    path = RULESETS[name]
    model, monitor = load(path), load_monitor(path)
    profile = Profile.of(model, monitor.core)
    occupied = fired = 0
    for i in range(6):
        team = draft(profile, np.random.default_rng([11, i]), Layout(geometry=GEOMETRIES[i % 3]))
        scenario = Scenario("<t>", path, team.duration, i, 20, 0.0, None, None, team.agents)
        world = World(scenario, model, monitor)
        periods = math.floor(team.duration / world.period + 1e-9)
        snaps = [world.step(k) for k in range(periods)]
        occupied += any(s.subevents.any() for s in snaps)
        fired += any((s.mode != monitor.core.INITIAL_MODE).any() for s in snaps)
    assert occupied == 6
    assert fired >= 5


def test_what_the_probes_find() -> None:
    """Heading, speed and goal-like parameters of the shipped rulesets and the aisle one."""
    found = {}
    for name, path in RULESETS.items():
        p = Profile.of(load(path), load_monitor(path).core)
        found[name] = (p.heading, p.speed_state and p.speed_state[0], p.altitude, p.anchors)
    assert found == {
        "aisle": (("state", 2), None, None, (("gx", "gy"),)),
        "colregs": (("state", 2), 3, None, ()),
        "adsb": (("state", 3), 4, 2, ()),
        "planet": (("state", 2), 3, None, (("gx", "gy"),)),
        "example1": (("param", "psi0"), None, None, (("x0", "y0"),)),
    }
    planet = Profile.of(load(RULESETS["planet"]), load_monitor(RULESETS["planet"]).core)
    assert [(k.name, k.speed) for k in planet.kinds] == [
        ("default", 18.0),  # v_cruise of each type, into the speed state v
        ("Locomove", 20.0),
        ("Skywalker", 15.0),
    ]
    colregs = Profile.of(load(RULESETS["colregs"]), load_monitor(RULESETS["colregs"]).core)
    (vessel,) = colregs.kinds  # no speed parameter: crossing d_clear (0.5 NM) in 6 periods
    assert math.isclose(vessel.speed, 926.0 / (6 * 30.0)) and vessel.reach == 926.0
    aisle = Profile.of(load(AISLE), load_monitor(AISLE).core)
    assert [(k.name, k.speed, k.reach, k.sensor) for k in aisle.kinds] == [
        ("default", 1.5, 9.0, 15.0),
        ("Fast", 2.2, 9.0, 15.0),
    ]


@pytest.mark.parametrize("name", ["aisle", "planet", "example1"])
def test_goals_lie_far_ahead_on_each_track(name: str) -> None:
    """Each robot's goal-like parameters are the point FAR × scale ahead of its start on the
    heading its pose has there."""
    path = RULESETS[name]
    model, monitor = load(path), load_monitor(path)
    profile = Profile.of(model, monitor.core)
    ((px, py),) = profile.anchors
    for i in range(4):
        team = draft(profile, np.random.default_rng([5, i]), Layout(geometry=GEOMETRIES[i]))
        for a in team.agents:
            P = monitor.core.param_row(a.type, dict(a.params))[None]
            Q = np.array([[a.state[s] for s in model.state_names]])
            pose = monitor.core.pose_in_mode(np.array([monitor.core.INITIAL_MODE]), Q, P)[0]
            dx, dy = a.params[px] - a.state["x"], a.params[py] - a.state["y"]
            scale = max(k.scale for k in profile.kinds)
            assert math.isclose(math.hypot(dx, dy), FAR * scale, rel_tol=1e-9)
            turn = math.remainder(math.atan2(dy, dx) - pose[2], 2 * math.pi)
            assert abs(turn) < 1e-9


def test_a_parameter_read_otherwise_than_against_x_is_no_goal(tmp_path: Path) -> None:
    text = AISLE.read_text(encoding="utf-8").replace(
        "let brg = atan2(gy - y, gx - x)",
        "param x_wall = 50\nlet brg = atan2(gy - y, gx - x) + 0.001 * ((x - x_wall) + x_wall)",
    )
    path = tmp_path / "wall.rules"
    path.write_text(text, encoding="utf-8")
    profile = Profile.of(load(path), load_monitor(path).core)
    assert profile.anchors == (("gx", "gy"),)


def test_a_run_lasts_as_long_as_the_scenario_loader_allows() -> None:
    """The longest run of N robots of M modes is what the loader's own check accepts, one more
    period is refused."""
    from rulec.sim.reader import Reader
    from rulec.sim.scenario import _check_length

    for agents, modes in ((2, 3), (100, 3), (100, 40), (30, 7)):
        most = _most_periods(agents, modes)
        for periods, ok in ((most, True), (most + 1, False)):
            r = Reader("<t>", "")
            _check_length(r, periods * 2.0, 2.0, agents, modes, 20)
            assert (not r.problems) == ok, (agents, modes, periods)


# --- campaigns of rulesets no preset knows --------------------------------------------------------


@pytest.mark.parametrize(("name", "runs"), [("aisle", 8), ("colregs", 3), ("adsb", 2)])
def test_campaign_of_an_unseen_ruleset(name: str, runs: int) -> None:
    result = cp.run_campaign(RULESETS[name], runs, seed=1, jobs=1)
    assert [r.index for r in result.runs] == list(range(runs))
    assert [r.false_alarms for r in result.runs] == [()] * runs
    assert all(r.premature is None for r in result.runs)
    for r in result.runs:
        if r.detection is not None:
            assert r.manifested and r.latency is not None and r.latency >= 0
    if name == "aisle":  # modes whose laws part: what manifests is caught
        rows = {row["behaviour"]: row for row in result.rows()}
        assert rows["all"]["manifested"] >= 3
        assert rows["all"]["detected"] >= 0.6 * rows["all"]["manifested"]


def test_presets_with_the_default_layout_generic_with_any_option() -> None:
    model = load(RULESETS["planet"])
    path = RULESETS["planet"]
    preset = cp.scenario_for(model, path, 4, 2)
    assert preset == cp.scenario_for(model, path, 4, 2, layout=Layout())
    assert 3 <= len(preset.agents) <= 6 and preset.agents[0].params.keys() == {"gx", "gy"}
    generic = cp.scenario_for(model, path, 4, 2, layout=Layout(agents=(7, 7)))
    assert len(generic.agents) == 7
    crossing = cp.scenario_for(model, path, 4, 2, layout=Layout(geometry="crossing"))
    assert crossing.description.startswith("crossing;")


# --- the command ----------------------------------------------------------------------------------


def test_campaign_command_on_an_unseen_ruleset(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["campaign", str(AISLE), "--runs", "2", "--jobs", "1", "--agents", "3"]
    assert main([*args, "--geometry", "head-on", "--area", "4"]) == 0
    out = capsys.readouterr().out
    assert "campaign aisle: 2 runs" in out and "| all | 2 |" in out


BAD_OPTIONS = [
    (["--agents", "1"], "--agents must be N or LO-HI with 2 <= LO <= HI <= 100, not 1"),
    (["--agents", "5-3"], "--agents must be N or LO-HI with 2 <= LO <= HI <= 100, not 5-3"),
    (["--agents", "many"], "--agents must be N or LO-HI (such as 4 or 3-8), not 'many'"),
    (["--area", "-1"], "--area must be a positive length up to 1e9, not -1"),
    (["--area", "nan"], "--area must be a positive length up to 1e9, not nan"),
    (
        ["--geometry", "spiral"],
        "--geometry must be one of head-on, crossing, overtaking, random, mixed, not 'spiral'",
    ),
    (
        ["--scheduler", " "],
        "--scheduler must be the address of a Dask scheduler, such as tcp://HOST:8786",
    ),
]


@pytest.mark.parametrize(("extra", "message"), BAD_OPTIONS)
def test_bad_team_options_are_refused(
    extra: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["campaign", str(AISLE), "--runs", "2", *extra]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"rulec: error: {message}\n" and captured.out == ""


def test_team_options_are_refused_with_liars(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["campaign", str(AISLE), "--runs", "2", "--liars", "1", "--agents", "3"]
    assert main([*args, "--scheduler", "tcp://127.0.0.1:8786"]) == 2
    assert capsys.readouterr().err == (
        "rulec: error: --agents, --scheduler cannot be combined with the liar options "
        "(--liars, --f, ...)\n"
    )


def test_a_ruleset_whose_robots_cannot_be_placed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = AISLE.read_text(encoding="utf-8").replace(
        "pose x, y heading psi", "pose x + 1, y heading psi"
    )
    path = tmp_path / "aisle.rules"
    path.write_text(text, encoding="utf-8")
    assert main(["campaign", str(path), "--runs", "2", "--jobs", "1"]) == 2
    assert capsys.readouterr().err == (
        "rulec: error: ruleset `aisle`: its pose's x and y are not states, so a campaign cannot "
        "place its robots\n"
    )


def test_parse_agents() -> None:
    assert parse_agents("4") == (4, 4) and parse_agents(" 3-8 ") == (3, 8)
    with pytest.raises(ValueError, match="N or LO-HI"):
        parse_agents("3-")
