"""The explainable deviation of a culprit over a window (rulec.sim.detectable), the denominator of
the campaign's detection rate, against hand-built runs and against the monitors.

Mutants these tests kill (each was tried by hand on rulec/sim/detectable.py):

- unknown sub-events read as their agreed value (``_Delta.knowledge`` returning
  ``bool(agreed[j])`` everywhere): ``test_an_unknown_sub_event_makes_a_turn_explainable`` finds
  the turn explainable only because RING_B is unknown; the same run read as known is detectable;
- the first mode of a window a successor of the rules' initial mode only (``before`` always
  ``(0,)``): the same test (Right follows Right, not Goal, when only RING_B may be occupied);
- every mode remembered before a window but the first (``prev = start if j == 0 else
  every`` in ``_remembered``): ``test_the_modes_remembered_before_a_window_bound_its_first_mode``;
  every mode before the first too: ``test_the_start_mode_is_remembered``;
- each period re-anchored at the true state (``q`` reset to ``run.state[period]``):
  ``test_a_small_deviation_accumulates_over_the_window`` (Fast for Goal stays under the accuracy
  period by period);
- a window counted past its bound: ``test_past_the_bound_a_window_is_explainable``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.cli import main
from rulec.pipeline import front_end
from rulec.runtime import controlled
from rulec.runtime import verify as ver
from rulec.runtime.motion import integrate_by_mode, positions_by_mode
from rulec.sim import campaign as cp
from rulec.sim.comm import links
from rulec.sim.detectable import Run, culprit_run, explained, threshold
from rulec.sim.monitors import monitors_for, step_together
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
PLANET = ROOT / "rulesets" / "planet.rules"
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"
MODEL = front_end(PLANET).model
PACKAGE = rulec.load_monitor(PLANET)
CORE = PACKAGE.core
GOAL, RIGHT, FAST = (CORE.MODES.index(m) for m in ("Goal", "Right", "Fast"))
REGIONS = tuple(str(r) for r in CORE.REGIONS)
ACCURACY = 6.0


# --- hand-built runs ------------------------------------------------------------------------------


def flown(modes: list[int], q0: Any | None = None) -> tuple[Any, Any, Any]:
    """A default-type robot flying ``modes`` one period each from (0, 0) heading east at cruise
    towards (10000, 0) → (states at t_k (K, NS), positions (K, S + 1, 2), parameter row)."""
    P = np.asarray(CORE.param_row("default", {"gx": 10000.0, "gy": 0.0}), dtype=float)
    q = np.array([0.0, 0.0, 0.0, 18.0] if q0 is None else q0, dtype=float)
    states, paths = [], []
    for m in modes:
        samples = integrate_by_mode(CORE, np.array([m]), q[None], P[None], CORE.SUBSTEPS)
        states.append(q)
        paths.append(positions_by_mode(CORE, np.array([m]), samples, P[None], (0, 1))[0])
        q = samples[0, -1]
    return np.stack(states), np.stack(paths), P


def hand_run(
    modes: list[int],
    unknown: tuple[str, ...] = (),
    read_known: bool = False,
    start: int | None = None,
) -> Run:
    """One observer (1) judging the robot every period, knowing every sub-event is 0 except those
    in ``unknown`` (or, with ``read_known``, reading those as known 0 too), and that the robot
    was in ``start`` before the first period (None: any mode)."""
    states, paths, P = flown(modes)
    known = np.array([[read_known or r not in unknown for r in REGIONS]])
    agreed = np.zeros((1, len(REGIONS)), dtype=bool)
    k = len(modes)
    return Run(
        states,
        paths,
        tuple(np.array([1]) for _ in range(k)),
        tuple(agreed for _ in range(k)),
        tuple(known for _ in range(k)),
        REGIONS,
        P,
        "default",
        start,
    )


def deviation_of(run: Run, window: int, deviation: int = 0) -> float:
    return explained(MODEL, CORE, run, deviation, window, "aligned", (0, 1), ACCURACY).deviation


def test_an_unknown_sub_event_makes_a_turn_explainable() -> None:
    """A robot turning Right with nothing around: detectable where the observer knew every
    sub-event, explainable (exactly: the flown sequence is allowed) where RING_B was unknown, as
    an intruder behind in the ring keeps a Right turn going (Right -> Goal needs `clear`)."""
    modes = [RIGHT] * 5
    full = deviation_of(hand_run(modes), 5)
    assert full > threshold(ACCURACY, 0.0)
    assert deviation_of(hand_run(modes, ("RING_B",)), 5) == 0.0
    # what an oracle that ignores the unknowns computes
    assert deviation_of(hand_run(modes, ("RING_B",), read_known=True), 5) == full


def test_an_unknown_front_explains_a_turn_from_any_mode() -> None:
    """FRONT unknown: give way is possible, Right follows any mode."""
    assert deviation_of(hand_run([RIGHT, GOAL, RIGHT], ("FRONT",)), 3) == 0.0
    assert deviation_of(hand_run([RIGHT, GOAL, RIGHT]), 3) > ACCURACY


def test_the_start_mode_is_remembered() -> None:
    """A robot known to start in Goal that flies Right from t_0 with RING_B unknown: Right
    follows Right there, not Goal (run 82 of the planet campaign of seed 1: a swap caught in its
    first period)."""
    assert deviation_of(hand_run([RIGHT] * 5, ("RING_B",)), 5) == 0.0
    assert deviation_of(hand_run([RIGHT] * 5, ("RING_B",), start=GOAL), 5) > ACCURACY


def test_the_modes_remembered_before_a_window_bound_its_first_mode() -> None:
    """Goal for 5 periods, then Right, RING_B unknown throughout: the observer remembers Goal
    (the only mode within accuracy before), so the turn is detectable, although an intruder in
    the ring would keep a Right turn going. Mutant killed: every mode before a window."""
    run = hand_run([GOAL] * 5 + [RIGHT] * 5, ("RING_B",))
    several = hand_run([GOAL] * 5 + [RIGHT] * 5, ("RING_B", "FRONT"))
    for w in (1, 5):  # one period: the memory alone tells
        assert deviation_of(run, w, deviation=5) > threshold(ACCURACY, 0.0)
        assert deviation_of(several, w, deviation=5) == 0.0  # FRONT unknown: Right from Goal


def test_a_small_deviation_accumulates_over_the_window() -> None:
    """Fast instead of Goal, everything known clear: under the accuracy period by period (the
    ruleset's header: 4-5.5 m), over it across a window of 5 periods from one state."""
    run = hand_run([FAST] * 6)
    one, five = deviation_of(run, 1), deviation_of(run, 5)
    assert 0.0 < one <= ACCURACY < five


def test_windows_ending_before_the_deviation_do_not_count() -> None:
    run = hand_run([RIGHT] * 3 + [GOAL] * 5)
    assert deviation_of(run, 2, deviation=0) > ACCURACY
    assert deviation_of(run, 2, deviation=5) == 0.0  # Goal from period 3 on is the rules' choice


def test_past_the_bound_a_window_is_explainable() -> None:
    """A turn detectable with every sub-event known (one sequence per window: Goal throughout)
    counts as explainable once the bound is below that, and the windows are counted open."""
    run = hand_run([RIGHT] * 4)
    full = explained(MODEL, CORE, run, 0, 4, "aligned", (0, 1), ACCURACY)
    assert full.deviation > ACCURACY and full.open == 0
    found = explained(MODEL, CORE, run, 0, 4, "aligned", (0, 1), ACCURACY, bound=0)
    assert (found.deviation, found.open) == (0.0, found.windows) and found.windows == 4


def test_the_oracle_distances_are_the_monitors() -> None:
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(7, 21, 2)) * 10, rng.normal(size=(7, 21, 2)) * 10
    run = hand_run([FAST] * 3)
    for name, reference in (("aligned", ver.aligned_paths), ("hausdorff", ver.hausdorff_paths)):
        from rulec.sim.detectable import _distance

        assert np.allclose(_distance(name, a, b), reference(a, b), rtol=0, atol=1e-9)
        assert explained(MODEL, CORE, run, 0, 3, name, (0, 1), ACCURACY).deviation > 0
    assert math.isclose(threshold(6.0, 0.5), 6.0 + 6.0 * 0.5 * math.sqrt(2.0))


# --- simulated runs -------------------------------------------------------------------------------


def limit(sigma: float) -> float:
    return threshold(ACCURACY, sigma)


def short_run(
    sc: Any, periods: int, window: int, integration: str | None = None
) -> tuple[Any, list[Any], list[Any]]:
    """The first ``periods`` periods of a scenario with monitors over ``window`` periods (and
    that integration, default the ruleset's)."""
    world = World(sc, MODEL, PACKAGE)
    mons = monitors_for(
        world, PACKAGE, False, False, window=window, distance="aligned", integration=integration
    )
    rng = np.random.default_rng(sc.seed)
    snaps, steps = [], []
    for k in range(periods):
        snap, v = step_together(
            world, mons, k, lambda xy: links(sc.names, xy, sc.comm_range, sc.links), rng
        )
        snaps.append(snap)
        steps.append(v)
    return world, snaps, steps


@settings(max_examples=3, deadline=None)
@given(index=st.integers(0, 10_000))
def test_a_cooperative_robot_is_always_explained(index: int) -> None:
    """Every robot of a cooperative team (with the run's noise): every window of every observer
    has a sequence following the robot exactly (the knowledge is sound, the path the model's)."""
    sc = cp.scenario_for(MODEL, PLANET, 11, index)
    agents = tuple(
        dataclasses.replace(a, behaviour=dataclasses.replace(a.behaviour, kind="cooperative"))
        for a in sc.agents
    )
    sc = dataclasses.replace(sc, agents=agents)
    world, snaps, steps = short_run(sc, 20, 5)
    judged = 0
    for c in range(len(sc.agents)):
        run = culprit_run(snaps, steps, c, REGIONS, world.P[c], sc.agents[c].type, GOAL)
        found = explained(MODEL, CORE, run, 0, 5, "aligned", world.xy, limit(sc.noise))
        assert found.deviation <= 1e-9, (c, found)
        judged += found.windows
    assert judged > 0


# Runs of the planet campaign of seed 1 (σ set to 0), first 30 periods: culprits of every
# behaviour, some detectable (0, 1, 82: a swap from t_0), some not (13: stuck Right with RING_B
# unseen).
LINKED = (0, 1, 13, 34, 82)
DETECTABLE = {0: True, 1: True, 13: False, 82: True}


@settings(max_examples=3, deadline=None)
@given(index=st.integers(0, 10_000))
def test_detectable_runs_are_detected_without_noise_random(index: int) -> None:
    check_detectable_is_detected(index)


@pytest.mark.parametrize("index", LINKED)
def test_detectable_runs_are_detected_without_noise(index: int) -> None:
    check_detectable_is_detected(index)


def check_detectable_is_detected(index: int) -> None:
    """With σ = 0, monitors of window 5 keep only sequences the oracle enumerates (their first
    mode a successor of the modes they remember, from the same state), so a run the oracle calls
    detectable has its culprit judged `misbehaving` at or after the deviation, in a window the
    oracle found unexplained at the latest."""
    sc = dataclasses.replace(cp.scenario_for(MODEL, PLANET, 1, index), noise=0.0)
    world, snaps, steps = short_run(sc, 30, 5)
    summary = cp.summarise_run(index, sc, world, snaps, steps, window=5, distance="aligned")
    if summary.detectable:
        assert summary.detection is not None, summary
        assert summary.explainable is not None and summary.explainable > ACCURACY
    if index in DETECTABLE:
        assert summary.manifested and summary.detectable is DETECTABLE[index], summary
    if index == 13:
        assert summary.detection is None


@pytest.mark.parametrize("index", LINKED)
def test_detectable_runs_are_detected_by_controlled_monitors(index: int) -> None:
    """With σ = 0 and window 1, monitors of the controlled integration judge a path by its
    distance less its error: the oracle's threshold then counts 3 · BUDGET · accuracy more
    (rulec.sim.detectable.threshold), and a run it calls detectable is detected. The runs'
    integration is recorded as in effect: `controlled` as asked, `reference` for a window of 5 and
    by default (the shipped ruleset declares none)."""
    sc = dataclasses.replace(cp.scenario_for(MODEL, PLANET, 1, index), noise=0.0)
    world, snaps, steps = short_run(sc, 30, 1, "controlled")
    summary = cp.summarise_run(
        index, sc, world, snaps, steps, window=1, distance="aligned", integration="controlled"
    )
    assert summary.integration == "controlled"
    if summary.detectable:
        assert summary.detection is not None, summary
        assert summary.explainable is not None
        assert summary.explainable > ACCURACY * (1 + 3 * controlled.BUDGET)
    reference = cp.summarise_run(
        index, sc, world, snaps, steps, window=1, distance="aligned", integration="reference"
    )
    assert reference.integration == "reference"
    assert threshold(ACCURACY, 0.0, True) == ACCURACY + 3 * controlled.BUDGET * ACCURACY
    assert (
        threshold(ACCURACY, 0.1, True)
        == threshold(ACCURACY, 0.1) + 3 * controlled.BUDGET * ACCURACY
    )
    windowed = cp.summarise_run(
        index, sc, world, snaps, steps, window=5, distance="aligned", integration="controlled"
    )
    assert windowed.integration == "reference"
    default = cp.summarise_run(index, sc, world, snaps, steps, window=1, distance="aligned")
    assert default.integration == "reference"


# --- the campaign's options -----------------------------------------------------------------------


def test_the_campaign_overrides_window_and_distance(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    args = ["campaign", str(EXAMPLE1), "--runs", "2", "--jobs", "1", "--window", "3"]
    assert main([*args, "--distance", "aligned", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| detectable over the window (W = 3, aligned) |" in out
    assert "| not detectable | all |" in out
    data = json.loads((tmp_path / "campaign.json").read_text(encoding="utf-8"))
    assert {(r["window"], r["distance"]) for r in data["runs"]} == {(3, "aligned")}
    assert {r["integration"] for r in data["runs"]} == {"reference"}  # a window: the reference
    assert [r for r in data["runs"] if r["manifested"] and r["explainable"] is None] == []
    assert data["detectable_rows"][-1]["name"] == "not detectable"


BAD_OPTIONS = [
    (["--window", "0"], "--window must be from 1 to 20 periods, not 0"),
    (["--window", "21"], "--window must be from 1 to 20 periods, not 21"),
    (["--window", "2.5"], "--window takes a whole number of periods, 1 to 20, not '2.5'"),
    (["--distance", "euclid"], "--distance must be one of aligned, hausdorff, not 'euclid'"),
    (
        ["--integration", "euler"],
        "--integration must be one of controlled, reference, not 'euler'",
    ),
]


@pytest.mark.parametrize(("extra", "message"), BAD_OPTIONS)
def test_bad_window_options_are_refused(
    extra: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["campaign", str(EXAMPLE1), "--runs", "1", *extra]) == 2
    assert capsys.readouterr().err == f"rulec: error: {message}\n"
    scenario = ROOT / "scenarios" / "example1_cooperative.toml"
    assert main(["simulate", str(scenario), "-o", str(tmp_path / "o"), *extra]) == 2
    assert capsys.readouterr().err == f"rulec: error: {message}\n"


def test_window_options_with_liars_or_zenoh_are_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["campaign", str(PLANET), "--runs", "1", "--liars", "1", "--window", "5"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "rulec: error: --window cannot be combined with the liar options (--liars, --f, ...)\n"
    )
    scenario = ROOT / "scenarios" / "example1_cooperative.toml"
    args = ["simulate", str(scenario), "--transport", "zenoh", "--distance", "aligned"]
    assert main([*args, "-o", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err == (
        "rulec: error: --window, --distance and --integration need the in-process transport, "
        "not --transport zenoh\n"
    )
    args = ["simulate", str(scenario), "--transport", "zenoh", "--integration", "reference"]
    assert main([*args, "-o", str(tmp_path / "o")]) == 2
    assert "need the in-process transport" in capsys.readouterr().err
    args = ["campaign", str(PLANET), "--runs", "1", "--liars", "1", "--integration", "reference"]
    assert main(args) == 2
    assert capsys.readouterr().err == (
        "rulec: error: --integration cannot be combined with the liar options (--liars, --f, ...)\n"
    )


def test_simulate_takes_the_window(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Run 2 of the planet campaign of seed 7 without noise, written out as a scenario: its
    culprit forced into Fast for Goal is caught by windows of 5 periods only."""
    from rulec.sim.scenario_file import scenario_text

    sc = dataclasses.replace(cp.scenario_for(MODEL, PLANET, 7, 2), noise=0.0, duration=20.0)
    file = tmp_path / "run2.toml"
    file.write_text(scenario_text(sc, tmp_path), encoding="utf-8")
    caught = "A1 flagged misbehaving from period 7 (14 s) by A3, A4"
    assert main(["simulate", str(file), "-o", str(tmp_path / "one")]) == 0
    assert caught not in capsys.readouterr().out
    args = ["--window", "5", "--distance", "aligned", "-o", str(tmp_path / "five")]
    assert main(["simulate", str(file), *args]) == 0
    assert caught in capsys.readouterr().out
