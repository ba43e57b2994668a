"""The `[world]` table of a scenario: the world departs from the monitors' model as it says (a lag
against the analytic first-order response, the drift against the closed form of a straight track,
the process noise's statistics, the dropout fraction), an absent or zero table changes nothing,
bad values are refused at their key, and the monitors judge a mismatched world without failing."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.api import load_monitor
from rulec.cli import main
from rulec.diagnostics import render_all
from rulec.runtime.verify import VERDICTS
from rulec.sim.mismatch import budget, plan_for, run_mismatch
from rulec.sim.perturb import drift, missing
from rulec.sim.run import simulate
from rulec.sim.scenario import ScenarioError, load_scenario
from rulec.sim.world import World
from rulec.sim.world_table import Blackout, Vortex, WorldPlan

ROOT = Path(__file__).resolve().parent.parent

EXAMPLE1 = """ruleset = "../rulesets/example1.rules"
duration = {duration}
seed = 4

[sensing]
noise = 0.0

[[agent]]
name = "A1"
state = {{ x = 0.0, y = 0.0 }}
params = {{ psi0_deg = {psi0} }}
"""
PLANET = """ruleset = "../rulesets/planet.rules"
duration = 2.0
seed = 4

[[agent]]
name = "A1"
type = "Skywalker"
state = {{ x = 0.0, y = 0.0, psi = 0.0, v = 15.0 }}
params = {{ gx = 10000.0, gy = 0.0 }}
behavior = {{ kind = "force", mode = "{mode}", from = 0.0 }}
"""
TEAM = """ruleset = "../rulesets/example1.rules"
duration = {duration}
seed = 2

[sensing]
noise = 0.5

[communication]
range = 5000.0

[[agent]]
name = "A1"
state = {{ x = 0.0, y = 0.0 }}

[[agent]]
name = "A2"
state = {{ x = 900.0, y = 0.0 }}
params = {{ psi0_deg = 180 }}

[[agent]]
name = "A3"
state = {{ x = 0.0, y = 400.0 }}
"""


def _write(tmp_path: Path, text: str, name: str = "world.toml") -> Path:
    path = tmp_path / "scenarios" / name
    path.parent.mkdir(exist_ok=True)
    if not (tmp_path / "rulesets").exists():
        (tmp_path / "rulesets").symlink_to(ROOT / "rulesets")
    path.write_text(text)
    return path


def _world(tmp_path: Path, text: str) -> World:
    scenario, model = load_scenario(_write(tmp_path, text))
    return World(scenario, model, load_monitor(scenario.ruleset))


# --- the perturbations do what they say -----------------------------------------------------------


@pytest.mark.parametrize("tau", [0.3, 1.0])
def test_a_lagged_speed_step_is_the_first_order_response(tau: float, tmp_path: Path) -> None:
    """A Skywalker at cruise forced into Fast: the commanded acceleration steps from 0 to a_max
    (saturated all period); the actuator follows a(t) = a_max (1 − e^(−t/τ)), so v(t) = v0 +
    a_max (t − τ (1 − e^(−t/τ))) and x(t) its integral."""
    world = _world(tmp_path, PLANET.format(mode="Fast") + f"\n[world]\nlag = {tau}\n")
    a = world.model.values("Skywalker")["a_max"]
    snap = world.step(0)
    t = np.linspace(0.0, world.period, world.scenario.substeps + 1)
    decay = tau * (1 - np.exp(-t / tau))
    v = 15.0 + a * (t - decay)
    x = 15.0 * t + a * (t**2 / 2 - tau * t + tau * decay)
    ix, iv = 0, 3
    # RK4 with steps of h = T / 20 solves the lag to O((h/τ)^4): 1e-4 here
    assert np.allclose(snap.samples[0, :, iv], v, rtol=0, atol=1e-4)
    assert np.allclose(snap.samples[0, :, ix], x, rtol=0, atol=1e-4)
    # without the lag the step is immediate: v0 + a_max t
    plain = _world(tmp_path, PLANET.format(mode="Fast")).step(0)
    assert np.allclose(plain.samples[0, :, iv], 15.0 + a * t, atol=1e-9)


def test_a_lagged_turn_step_is_the_first_order_response(tmp_path: Path) -> None:
    """Forced into Right, the commanded turn rate steps from 0 to −omega_max (saturated over the
    period with τ = 2 s): psi(t) = −omega_max (t − τ (1 − e^(−t/τ)))."""
    tau = 2.0
    world = _world(tmp_path, PLANET.format(mode="Right") + f"\n[world]\nlag = {tau}\n")
    w = world.model.values("Skywalker")["omega_max"]
    snap = world.step(0)
    t = np.linspace(0.0, world.period, world.scenario.substeps + 1)
    assert np.allclose(snap.samples[0, :, 2], -w * (t - tau * (1 - np.exp(-t / tau))), atol=1e-6)
    # the actuators carry over: in period 1 the turn rate starts where period 0 ended
    assert world.truth is not None and world.truth.actual is not None
    assert world.truth.actual[0, 0] == pytest.approx(-w * (1 - math.exp(-world.period / tau)))


def test_a_lagged_heading_law_turns_the_pose_gradually(tmp_path: Path) -> None:
    """Example 1 forced into Left: the law commands theta = dtheta at once; with a lag the pose's
    heading after one period is psi0 + dtheta (1 − e^(−T/τ)), and the sub-events are sensed
    with it."""
    tau = 0.5
    text = EXAMPLE1.format(duration=3.0, psi0=0.0).replace(
        'name = "A1"', 'name = "A1"\nbehavior = { kind = "force", mode = "Left", from = 0.0 }'
    )
    world = _world(tmp_path, text + f"\n[world]\nlag = {tau}\n")
    dtheta = world.model.values()["dtheta"]
    world.step(0)
    heading = world.decide(1).pose[0, 2]
    assert heading == pytest.approx(dtheta * (1 - math.exp(-world.period / tau)), abs=1e-5)


def test_wind_and_shear_drift_a_straight_track_by_the_closed_form(tmp_path: Path) -> None:
    """Example 1 cruising alone along psi0: ẋ = v cos psi0 + wx + shear·y, ẏ = v sin psi0 + wy,
    so y = wy' t and x = (v cos psi0 + wx) t + shear wy' t² / 2 with wy' = v sin psi0 + wy
    (RK4 is exact on these polynomials)."""
    psi0, (wx, wy), shear = 30.0, (1.5, -2.0), 0.01
    text = EXAMPLE1.format(duration=20.0, psi0=psi0)
    text += f"\n[world]\nwind = [{wx}, {wy}]\nshear = {shear}\n"
    scenario, model = load_scenario(_write(tmp_path, text))
    result = simulate(scenario, model)
    v, psi = model.values()["v"], math.radians(psi0)
    t = np.arange(result.positions.shape[0]) * result.period / scenario.substeps
    vy = v * math.sin(psi) + wy
    x = (v * math.cos(psi) + wx) * t + shear * vy * t**2 / 2
    assert np.allclose(result.positions[:, 0, 0], x, atol=1e-8)
    assert np.allclose(result.positions[:, 0, 1], vy * t, atol=1e-8)
    assert set(result.modes[:, 0].tolist()) == {0}  # Cruise all along


def test_the_vortex_field_is_rankine() -> None:
    """drift() against the field written in polar form: tangential, counter-clockwise for a
    positive speed, magnitude s·d/R inside the radius and s·R/d outside, 0 at the centre."""
    plan = WorldPlan(0, vortex=Vortex((100.0, -50.0), 3.0, 200.0))
    rng = np.random.default_rng(1)
    d = rng.uniform(0, 800, 400)
    a = rng.uniform(-math.pi, math.pi, 400)
    x, y = 100.0 + d * np.cos(a), -50.0 + d * np.sin(a)
    wx, wy = drift(plan, x, y)
    magnitude = np.where(d <= 200.0, 3.0 * d / 200.0, 3.0 * 200.0 / d)
    assert np.allclose(wx, -magnitude * np.sin(a), atol=1e-9)
    assert np.allclose(wy, magnitude * np.cos(a), atol=1e-9)
    centre = drift(plan, np.array([100.0]), np.array([-50.0]))
    assert centre[0][0] == 0.0 and centre[1][0] == 0.0


def test_speed_and_heading_noise_have_the_stated_statistics(tmp_path: Path) -> None:
    """Over 1000 periods of Example 1 cruising along x, each period's displacement is (v + ε_v) T
    turned by ε_ψ: ε_v and ε_ψ have mean 0 and the σ given (within 3 standard errors), and
    successive periods are independent. The same seed gives the same motion."""
    sv, sh = 0.4, math.radians(2.0)
    text = EXAMPLE1.format(duration=1000.0, psi0=0.0).replace("seed = 4", "seed = 4\nsubsteps = 1")
    text += "\n[world]\nspeed_noise = 0.4\nheading_noise_deg = 2.0\nseed = 9\n"
    world = _world(tmp_path, text)
    ends = [world.step(k).positions[0, [0, -1]] for k in range(1000)]
    steps = np.array([b - a for a, b in ends])
    v, T = world.model.values()["v"], world.period
    ev = np.hypot(steps[:, 0], steps[:, 1]) / T - v
    eh = np.arctan2(steps[:, 1], steps[:, 0])
    n = ev.size
    for e, s in ((ev, sv), (eh, sh)):
        assert abs(e.mean()) < 3 * s / math.sqrt(n)
        assert abs(e.std() / s - 1) < 3 / math.sqrt(2 * n)
        assert abs(np.corrcoef(e[:-1], e[1:])[0, 1]) < 3 / math.sqrt(n)
    assert abs(np.corrcoef(ev, eh)[0, 1]) < 3 / math.sqrt(n)  # independent of each other
    a, b = _world(tmp_path, text), _world(tmp_path, text)
    for k in range(5):
        assert np.array_equal(a.step(k).positions, b.step(k).positions)


def test_dropouts_take_the_stated_share_and_blackouts_their_window(tmp_path: Path) -> None:
    """With dropout p, the share of (observer, target, period) measurements left out is p
    (within 3 standard errors of the pairs measured without it); a blackout leaves its pair
    unobserved in exactly the periods of its window, and nothing else of that pair."""
    base = TEAM.format(duration=20.0)
    s0, m0 = load_scenario(_write(tmp_path, base, "a.toml"))
    plain = simulate(s0, m0)
    measured = {p: np.array(t.verdicts) != "unobserved" for p, t in plain.monitors.items()}
    total = sum(int(m.sum()) for m in measured.values())
    p = 0.3
    s1, m1 = load_scenario(_write(tmp_path, base + f"\n[world]\ndropout = {p}\n", "b.toml"))
    dropped = simulate(s1, m1)
    kept = sum(int((np.array(t.verdicts) != "unobserved").sum()) for t in dropped.monitors.values())
    share = 1 - kept / total
    assert abs(share - p) < 3 * math.sqrt(p * (1 - p) / total), share
    text = base + '\n[world]\n[[world.blackout]]\nobserver = "A1"\ntarget = "A2"\nfrom = 10.0\n'
    text += "until = 15.0\n"
    s2, m2 = load_scenario(_write(tmp_path, text, "c.toml"))
    black = simulate(s2, m2)
    k = np.arange(black.periods) * black.period
    window = (k >= 10.0) & (k < 15.0)  # period 15 (t = 15 s) is measured again
    seen = np.array(black.monitors[("A1", "A2")].verdicts) != "unobserved"
    assert not seen[window].any() and seen[15]
    assert np.array_equal(seen[~window], measured[("A1", "A2")][~window])
    for pair, m in measured.items():
        if pair != ("A1", "A2"):
            assert np.array_equal(np.array(black.monitors[pair].verdicts) != "unobserved", m)


@settings(max_examples=25, deadline=None)
@given(
    p=st.floats(0.0, 1.0),
    k=st.integers(0, 10_000),
    seed=st.integers(0, 2**63 - 1),
    pairs=st.lists(st.tuples(st.integers(0, 5), st.integers(0, 5)), max_size=20),
)
def test_a_pairs_dropout_does_not_depend_on_the_others(
    p: float, k: int, seed: int, pairs: list[tuple[int, int]]
) -> None:
    """missing() of some pairs is missing() of all pairs, restricted to them."""
    names = tuple(f"A{i}" for i in range(6))
    plan = WorldPlan(seed, dropout=p, blackouts=(Blackout("A1", None, 3.0, 5.0),))
    every = np.array([(o, t) for o in range(6) for t in range(6)])
    full = missing(plan, names, k, 1.0, every[:, 0], every[:, 1]).reshape(6, 6)
    if pairs:
        some = np.array(pairs)
        assert np.array_equal(
            missing(plan, names, k, 1.0, some[:, 0], some[:, 1]), full[tuple(some.T)]
        )
    if p == 0.0:
        assert full.sum() == (6 if 3 <= k < 5 else 0)


# --- an absent or zero table changes nothing ----------------------------------------------------


COLREGS = """ruleset = "../rulesets/colregs.rules"
duration = 90.0
seed = 5

[sensing]
noise = 2.0

[[agent]]
name = "V1"
state = { x = 0.0, y = 0.0, psi = 0.0, v = 5.0 }

[[agent]]
name = "V2"
state = { x = 3000.0, y = 100.0, psi_deg = 180, v = 4.0 }
"""
BIASED = TEAM.format(duration=12.0).replace(
    'name = "A3"', 'name = "A3"\nbehavior = { kind = "bias", heading_deg = 20, from = 3.0 }'
)


@pytest.mark.parametrize(
    "source", ["example1_stuck.toml", "planet_a2_fast.toml", "colregs", "bias"]
)
def test_a_zero_world_moves_exactly_as_the_model(
    source: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Forced through the perturbed integrator with every level 0, a scenario gives the same
    positions and verdicts as the generated RK4, a set-valued law's signal (colregs) and a
    heading bias included: the integrator is the model's."""
    if source in ("colregs", "bias"):
        path = _write(tmp_path, COLREGS if source == "colregs" else BIASED)
    else:
        path = ROOT / "scenarios" / source
    scenario, model = load_scenario(path)
    if source.endswith(".toml"):
        scenario = replace(scenario, duration=min(scenario.duration, 20.0))
    before = simulate(scenario, model)
    with monkeypatch.context() as m:
        m.setattr(WorldPlan, "moves", property(lambda self: True))
        after = simulate(replace(scenario, world=WorldPlan(7)), model)
    assert np.array_equal(before.positions, after.positions)
    assert before.log == after.log
    for pair, trace in before.monitors.items():
        assert trace.verdicts == after.monitors[pair].verdicts, pair


def test_a_table_that_neither_moves_nor_drops_changes_nothing(tmp_path: Path) -> None:
    """`[world]` with only zeros (and a seed) gives the verdicts of the file without it."""
    text = TEAM.format(duration=10.0)
    zero = "\n[world]\nlag = 0\nwind = [0, 0]\nspeed_noise = 0\ndropout = 0\nseed = 3\n"
    a, model = load_scenario(_write(tmp_path, text, "a.toml"))
    b, _ = load_scenario(_write(tmp_path, text + zero, "b.toml"))
    assert b.world is not None and not b.world.moves and not b.world.drops
    assert simulate(a, model).log == simulate(b, model).log


# --- bad values are refused at their key ---------------------------------------------------------

WORLD = """
[world]
lag = 0.5
speed_noise = 0.2
heading_noise_deg = 1.0
wind = [1.0, 0.0]
dropout = 0.1
seed = 5

[world.vortex]
centre = [0.0, 100.0]
speed = 2.0
radius = 50.0

[[world.blackout]]
observer = "A1"
from = 2.0
until = 6.0
"""
LINE = TEAM.format(duration=10.0).count("\n") + 1  # of the blank line before `[world]`


def _bad(old: str, new: str) -> str:
    assert old in WORLD
    return TEAM.format(duration=10.0) + WORLD.replace(old, new)


BAD = {
    "unknown key": (_bad("seed = 5", "lagg = 5"), 8, "`[world]`: unknown key `lagg`"),
    "lag negative": (_bad("lag = 0.5", "lag = -1"), 3, "`lag` must be seconds from 0"),
    "lag stiff": (_bad("lag = 0.5", "lag = 0.01"), 3,
                  "`lag` must be 0 or at least the integration step (0.05 s"),
    "lag type": (_bad("lag = 0.5", 'lag = "slow"'), 3, "`lag` must be a number, not str"),
    "speed noise": (_bad("speed_noise = 0.2", "speed_noise = -0.2"), 4,
                    "`speed_noise` must be a std-dev from 0"),
    "heading noise": (_bad("heading_noise_deg = 1.0", "heading_noise_deg = 200"), 5,
                      "`heading_noise_deg` must be a std-dev in degrees from 0 to 180"),
    "heading twice": (_bad("heading_noise_deg = 1.0", "heading_noise_deg = 1\nheading_noise = 1"),
                      6, "give `heading_noise` or `heading_noise_deg`, not both"),
    "wind short": (_bad("wind = [1.0, 0.0]", "wind = [1.0]"), 6,
                   "`wind` must be two numbers [x, y]"),
    "wind nan": (_bad("wind = [1.0, 0.0]", "wind = [nan, 0.0]"), 6,
                 "`wind` must be two numbers [x, y]"),
    "dropout range": (_bad("dropout = 0.1", "dropout = 1.5"), 7,
                      "`dropout` must be a probability from 0 to 1, not 1.5"),
    "seed": (_bad("seed = 5", "seed = -5"), 8, "`seed` must be a non-negative integer, not int"),
    "vortex radius": (_bad("radius = 50.0", "radius = 0.0"), 13, "`radius` must be positive"),
    "vortex missing": (_bad("radius = 50.0\n", ""), 10, "`[world.vortex]` needs `radius`"),
    "vortex key": (_bad("speed = 2.0", "sped = 2.0"), 12, "`[world.vortex]`: unknown key `sped`"),
    "vortex centre": (_bad("centre = [0.0, 100.0]", 'centre = "here"'), 11,
                      "`centre` must be two numbers [x, y]"),
    "blackout robot": (_bad('observer = "A1"', 'observer = "A9"'), 16,
                       "`observer`: unknown robot `A9`"),
    "blackout order": (_bad("until = 6.0", "until = 1.0"), 18,
                       "`until` (1 s) must come after `from` (2 s)"),
    "blackout key": (_bad("until = 6.0", "untill = 6.0"), 18,
                     "`[[world.blackout]]`: unknown key `untill`"),
    "not a table": (TEAM.format(duration=10.0).replace("seed = 2", "seed = 2\nworld = 3"), 4,
                    "`world` must be a table, not int 3"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_world_values_are_refused_at_their_key(case: str, tmp_path: Path) -> None:
    text, line, message = BAD[case]
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    shown = render_all(err.value.diagnostics, err.value.sources)
    found = [d for d in err.value.diagnostics if d.message.startswith(message)]
    assert found, shown
    expected = line if case == "not a table" else LINE + line - 1
    assert found[0].span is not None and found[0].span.line == expected, shown
    assert found[0].span.file == str(path)


def test_a_bad_table_is_a_message_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, _bad("dropout = 0.1", "dropout = 2"))
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 1
    out = capsys.readouterr()
    err = out.out + out.err
    assert "`dropout` must be a probability from 0 to 1" in err and "Traceback" not in err
    assert f"{path}:{LINE + 6}:1: error[scenario]" in err
    assert not (tmp_path / "out").exists()


def test_the_table_is_read_into_a_plan(tmp_path: Path) -> None:
    scenario, _ = load_scenario(_write(tmp_path, TEAM.format(duration=10.0) + WORLD))
    assert scenario.world == WorldPlan(
        5,
        0.5,
        0.2,
        math.radians(1.0),
        (1.0, 0.0),
        0.0,
        Vortex((0.0, 100.0), 2.0, 50.0),
        0.1,
        (Blackout("A1", None, 2.0, 6.0),),
    )


# --- the monitors judge a mismatched world --------------------------------------------------


@settings(max_examples=4, deadline=None)
@given(
    lag=st.sampled_from([0.0, 0.05, 0.5, 3.0]),
    speed=st.floats(0.0, 5.0),
    heading=st.floats(0.0, 60.0),
    wind=st.tuples(st.floats(-30.0, 30.0), st.floats(-30.0, 30.0)),
    shear=st.floats(-0.05, 0.05),
    vortex=st.booleans(),
    dropout=st.floats(0.0, 1.0),
)
def test_the_monitors_never_fail_under_mismatch(
    lag: float,
    speed: float,
    heading: float,
    wind: tuple[float, float],
    shear: float,
    vortex: bool,
    dropout: float,
) -> None:
    """A shipped team under any mix of mismatches: the run completes, every verdict is a verdict,
    the positions are finite."""
    scenario, model = load_scenario(ROOT / "scenarios" / "example1_consensus.toml")
    plan = WorldPlan(
        1,
        lag,
        speed,
        math.radians(heading),
        wind,
        shear,
        Vortex((0.0, 0.0), 5.0, 300.0) if vortex else None,
        dropout,
    )
    result = simulate(replace(scenario, duration=8.0, world=plan), model)
    assert np.isfinite(result.positions).all()
    for trace in result.monitors.values():
        assert set(trace.verdicts) <= {*VERDICTS, "unobserved"}


def test_a_mismatch_campaign_finds_where_false_alarms_start() -> None:
    """planet (accuracy 6 m, period 2 s) at σ = 0: no false alarm without wind, false alarms at a
    wind of 5 m/s (10 m a period), and the advice puts the onset there too."""
    result = run_mismatch(ROOT / "rulesets" / "planet.rules", "wind", [0.0, 5.0], 1, 3, 1, 0.0)
    rows = result.rows()
    assert rows[0]["false_alarm_runs"] == 0 and rows[0]["error_max"] == 0.0
    assert rows[1]["false_alarm_runs"] > 0
    assert 9.9 <= rows[1]["error_max"] < 11.0  # 10 m on a straight track, a little less turning
    assert result.onset() == 5.0 == result.advised_onset() == result.budget_onset()
    assert result.accuracy_onset() == 5.0
    assert "false alarms start at wind 5 m/s" in result.table()
    assert "advised model-error budget θ − m = 6 (an advice, not a guarantee)" in result.table()
    assert budget(5.0, 0.0) == 5.0
    assert budget(6.0, 0.3) == pytest.approx(6.0 - 2 * 0.9 * math.sqrt(2))
    assert plan_for("heading_noise", 2.0, 1).heading_noise == pytest.approx(math.radians(2.0))
    with pytest.raises(ValueError, match="unknown mismatch"):
        plan_for("gust", 1.0, 0)


@pytest.mark.parametrize(
    ("kind", "level", "message"),
    [
        ("lag", 0.02, "a shorter lag is too stiff for the RK4"),
        ("dropout", 1.5, "`dropout` must be a probability from 0 to 1, not 1.5"),
        ("heading_noise", 200.0, "from 0 to 180, not 200"),
        ("wind", math.inf, "a mismatch level must be a finite number"),
        ("speed_noise", 2e6, "`speed_noise` must be a std-dev from 0 to 1e+06"),
    ],
)
def test_a_mismatch_level_keeps_the_world_table_s_limits(
    kind: str, level: float, message: str
) -> None:
    """A mismatch plan is refused where the same value in a `[world]` table is: planet's step
    is 2 s / 20 = 0.1 s, so a lag of 0.02 s is too stiff; the lag of one step is not."""
    with pytest.raises(ValueError, match=re.escape(message)):
        run_mismatch(ROOT / "rulesets" / "planet.rules", kind, [0.0, level], 1, 0, 1, 0.0)
    assert plan_for("lag", 0.1, 0, 0.1).lag == 0.1
    with pytest.raises(ValueError, match="too stiff"):
        plan_for("lag", 0.05, 0, 0.1)


def test_the_bench_refuses_a_bad_level_with_a_message() -> None:
    """bench_mismatch.py: a message and exit status 2, never a traceback."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for args in (["--mismatch", "lag=0,0.02,0.1"], ["--mismatch", "wind=inf"], ["--noise", "inf"]):
        done = subprocess.run(
            [sys.executable, str(ROOT / "bench" / "bench_mismatch.py"), *args, "--runs", "2"],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
        assert done.returncode == 2, (args, done.stderr)
        assert "Traceback" not in done.stderr and "must be" in done.stderr, (args, done.stderr)


def test_speed_noise_leaves_a_robot_at_rest_at_rest(tmp_path: Path) -> None:
    """LANGUAGE.md §6: the speed error scales a velocity of norm s > 0 to max(s + ε_v, 0); a
    velocity of norm 0 has no direction and stays 0, whatever ε_v."""
    moving = EXAMPLE1.format(duration=20.0, psi0=30.0)
    moving += "\n[world]\nspeed_noise = 5.0\nheading_noise_deg = 10.0\nseed = 3\n"
    still = moving.replace("psi0_deg = 30.0", "psi0_deg = 30.0, v = 0.0")
    assert still != moving
    a, b = _world(tmp_path, moving), _world(tmp_path, still)
    for k in range(10):
        assert np.abs(a.step(k).positions[0, -1]).max() > 0  # the cruising robot moves
        assert not b.step(k).positions[0].any()  # the one at rest stays at the origin
