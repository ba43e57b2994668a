"""Monitors under the controlled integration (LANGUAGE.md §9, *The judged distance of a
controlled prediction*) and under the reference one, against the reference interpreter and the
simulated world.

The oracle of a prediction is the reference interpreter (``rulec.model.evaluate.simulate``, RK4 on
the Model's expressions, apart from the generated kernels and from rulec.runtime.controlled); the
oracle of a verdict is the simulation itself: every robot of the teams below follows the rules, so
any `misbehaving` verdict is false.

Mutants, each put in by hand and taken out again:
- ``judge`` comparing a controlled path without its error (``_judged`` returning ``distance``):
  killed by test_a_cooperative_targets_true_mode_is_judged_at_distance_0 (the distances of the
  true modes are the paths' errors, not 0) and by test_judge_subtracts_the_given_errors;
- ``_predict`` dropping the errors (zeros for the controlled rows): killed by the same first test;
- verify_box comparing its grid points' paths without their errors (``h = hd(...)`` alone in
  ``_fill``): killed by test_the_box_subtracts_the_errors_of_its_grid_points;
- the simulator integrating the candidates with the world's batch under `controlled` (the
  reference paths, errors 0): killed by test_the_simulator_judges_the_controlled_predictions.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import test_noise_guarantee as ng
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.model.evaluate import simulate as interpret
from rulec.pipeline import front_end
from rulec.runtime import controlled as ctl
from rulec.runtime import verify as ver
from rulec.runtime.monitor import Measurements, Monitor
from rulec.sim.campaign import swarm
from rulec.sim.comm import RangeLinks
from rulec.sim.monitors import monitors_for, step_together
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
PLANET = ROOT / "rulesets" / "planet.rules"
MODEL = front_end(PLANET).model
PACKAGE = rulec.load_monitor(PLANET)
CORE = PACKAGE.core
assert MODEL is not None


def candidates(mon: Monitor, Q: Any, types: list[str], path: Any = None) -> Any:
    """A station measuring targets T0 … in states Q (B, NS) at σ = 0 → the Monitor's candidates
    (one pair per target, in target order)."""
    b = Q.shape[0]
    ids = [f"T{i}" for i in range(b)]
    pose = np.asarray(CORE.pose_in_mode(np.zeros(b, dtype=np.int64), Q, params(types)))
    path = np.repeat(pose[:, None, :2], 21, axis=1) if path is None else path
    meas = Measurements(0, 0.0, ids, pose, Q, path, 0.0)
    cand = mon.candidates(mon.agree(mon.sense(mon.observe(meas, observers=[], station="S"))))
    assert np.array_equal(cand.observations.target, np.arange(b))
    return cand


def params(types: list[str]) -> Any:
    return np.stack([CORE.param_row(t) for t in types])


def monitor(integration: str | None, types: list[str]) -> Monitor:
    mon = rulec.monitor(PLANET, {f"T{i}": t for i, t in enumerate(types)}, integration=integration)
    mon.add_station("S")
    return mon


def reference(mode: str, q: Any, agent: str) -> Any:
    """The reference interpreter's positions (S + 1, 2) of one period."""
    names = MODEL.state_names
    samples = interpret(MODEL, mode, dict(zip(names, q.tolist(), strict=True)), agent)
    return np.array([[s["x"], s["y"]] for s in samples])


# --- the setting ---------------------------------------------------------------------------------


def test_the_setting_and_its_default(tmp_path: Path) -> None:
    """The shipped rulesets declare none: the reference. A package generated before the setting
    existed (no INTEGRATION) reads as the reference too; a bad name is refused."""
    from rulec.codegen import generate
    from rulec.codegen.loader import _import

    assert CORE.INTEGRATION == "reference" and Monitor(PACKAGE).integration == "reference"
    assert Monitor(PACKAGE, integration="controlled").integration == "controlled"
    files = generate(MODEL, "rulesets/planet.rules")
    (line,) = [x for x in files["core.py"].splitlines() if x.startswith("INTEGRATION = ")]
    files["core.py"] = files["core.py"].replace(line + "\n", "")
    for name, body in files.items():
        (tmp_path / "legacy" / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "legacy" / name).write_text(body, encoding="utf-8")
    old = _import(tmp_path / "legacy", "rulec_monitor_legacy_integration")
    assert not hasattr(old.core, "INTEGRATION")
    assert Monitor(old).integration == "reference"
    with pytest.raises(ValueError, match="unknown integration 'euler'"):
        Monitor(PACKAGE, integration="euler")


def test_a_window_and_a_pose_not_of_states_use_the_reference() -> None:
    steps = int(CORE.SUBSTEPS)
    assert Monitor(PACKAGE, position_states=(0, 1), integration="controlled").controlled(steps)
    assert not Monitor(PACKAGE, position_states=(0, 1)).controlled(steps)  # the default
    assert not Monitor(PACKAGE, integration="controlled").controlled(steps)  # x, y not states
    assert not Monitor(
        PACKAGE, position_states=(0, 1), window=3, integration="controlled"
    ).controlled(steps)
    assert not Monitor(PACKAGE, position_states=(0, 1), integration="reference").controlled(steps)


# --- predictions against the reference interpreter -----------------------------------------------


def targets(rng: np.random.Generator, b: int, near: float, far: float) -> tuple[Any, list[str]]:
    """b planet targets of random types between ``near`` and ``far`` metres from their
    waypoint, any heading, speeds 0 … v_max."""
    types = [str(t) for t in rng.choice(CORE.AGENT_TYPES, b)]
    rows = []
    for t in types:
        values = MODEL.values(t)
        rho, at = rng.uniform(near, far), rng.uniform(-math.pi, math.pi)
        psi, v = rng.uniform(-math.pi, math.pi), rng.uniform(0.0, values["v_max"])
        rows.append([values["gx"] + rho * math.cos(at), values["gy"] + rho * math.sin(at), psi, v])
    return np.array(rows), types


def interpreter_misses(Q: Any, types: list[str]) -> Any:
    """The Monitor's controlled predictions of every candidate of targets Q → how far each is
    from the reference interpreter's path, less its error (> 0: the estimate missed), and the
    errors; errors ≤ accuracy / 20 checked."""
    mon = monitor("controlled", types)
    cand = candidates(mon, Q, types)
    paths, errors = mon.predict_with_errors(cand)
    acc = np.asarray(CORE.accuracy(params(types)))[cand.rows]
    assert np.all((errors >= 0) & (errors <= ctl.BUDGET * acc))
    miss = np.empty(cand.rows.size)
    for i, (r, m) in enumerate(zip(cand.rows, cand.modes, strict=True)):
        want = reference(CORE.MODES[m], Q[r], types[r])
        miss[i] = float(ver.aligned(paths[i], want)) - errors[i]
    return miss, errors


@pytest.mark.parametrize("seed", range(3))
def test_controlled_predictions_are_within_their_errors_of_the_interpreter(seed: int) -> None:
    """Every candidate of 40 targets 200 m to 5 km from their waypoints: the Monitor's
    controlled path is within its error ε of the reference interpreter's path, sample by sample,
    ε ≤ accuracy / 20 (the premise the judged distance rests on, where the Monitor uses it);
    most rows controlled (ε > 0)."""
    miss, errors = interpreter_misses(*targets(np.random.default_rng(seed), 40, 200.0, 5000.0))
    assert np.all(miss <= 0.0), miss.max()
    assert np.count_nonzero(errors) > errors.size // 2


def test_the_estimate_near_a_waypoint() -> None:
    """Passing 15-18 m from its waypoint at 21 m/s, the law turns fastest (the bearing of the
    goal swings) and clips its turn rate: the paths of 4 and 2 steps missed alike (the estimate
    7.3 and 2.4 cm where the paths were 11.1 and 4.7 cm from the reference). The clip changes
    branch within the period: the rows are the reference's (ε = 0, rulec.runtime.branches);
    with the branches not compared (``kinked`` ignored in controlled_by_mode) this fails."""
    goal = MODEL.values("default")
    Q = np.array([[-14.509, -5.0, 0.607, 21.417], [4.277, -17.57, 2.167, 21.263]])
    Q[:, 0] += goal["gx"]
    Q[:, 1] += goal["gy"]
    mode = np.array([CORE.MODES.index("Goal")] * 2)
    paths, errors, _ = ctl.controlled_by_mode(CORE, mode, Q, params(["default"] * 2), 20, (0, 1))
    want = np.stack([reference("Goal", q, "default") for q in Q])
    assert np.all(ver.aligned(paths, want) <= errors), (ver.aligned(paths, want), errors)


def test_with_the_reference_every_prediction_is_the_worlds_rk4() -> None:
    """`reference`: errors 0 and the generated RK4's positions bit for bit."""
    rng = np.random.default_rng(3)
    types = [str(t) for t in rng.choice(CORE.AGENT_TYPES, 8)]
    Q = np.c_[rng.uniform(-2000, 2000, (8, 2)), rng.uniform(-3, 3, 8), rng.uniform(5, 30, 8)]
    mon = monitor("reference", types)
    cand = candidates(mon, Q, types)
    paths, errors = mon.predict_with_errors(cand)
    P = params(types)[cand.rows]
    want = np.asarray(CORE.simulate(cand.modes, Q[cand.rows], P, 20))[..., :2]
    assert np.array_equal(paths, want) and not errors.any()


def test_judge_subtracts_the_given_errors() -> None:
    """judge(paths, errors): each given path's distance is max(d − ε, 0); no errors: d."""
    rng = np.random.default_rng(4)
    types = ["default"] * 4
    Q = np.c_[rng.uniform(-900, 900, (4, 2)), rng.uniform(-3, 3, 4), np.full(4, 18.0)]
    measured = np.stack([reference("Goal", Q[r], "default") for r in range(4)])
    mon = monitor("reference", types)
    cand = candidates(mon, Q, types, measured)
    paths = mon.predict(cand) + 0.5  # every sample 0.5 m off on each axis
    errors = rng.uniform(0, 1.0, cand.rows.size)
    plain = mon.judge(cand, paths)
    mon = monitor("reference", types)
    cand = candidates(mon, Q, types, measured)
    given_ = mon.judge(cand, paths, errors=errors)
    d = plain.distances[cand.rows, cand.modes]
    assert np.array_equal(given_.distances[cand.rows, cand.modes], np.maximum(d - errors, 0.0))
    assert np.any(d - errors < 0) and np.any(d - errors > 0)
    with pytest.raises(ValueError, match=r"judge: errors have shape \(2,\); expected"):
        mon.judge(cand, paths, errors=[0.0, 0.0])
    with pytest.raises(ValueError, match="an error of a path is negative or not finite"):
        mon.judge(cand, paths, errors=np.full(cand.rows.size, -1.0))


# --- verdicts of cooperative teams ---------------------------------------------------------------


def run_swarm(n: int, seed: int, noise: float, integration: str | None, periods: int) -> Any:
    sc = swarm(PLANET, MODEL, n, seed, noise=noise)
    assert not any(a.behaviour.misbehaving for a in sc.agents)
    world = World(sc, MODEL, PACKAGE)
    mons = monitors_for(world, PACKAGE, integration=integration)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(periods):
        snap, v = step_together(world, mons, k, lambda xy: RangeLinks(xy, 1500.0), rng)
        out.append((snap, v))
    return out


@settings(max_examples=8, deadline=None)
@given(st.integers(8, 40), st.integers(0, 2**31 - 1))
def test_a_cooperative_targets_true_mode_is_judged_at_distance_0(n: int, seed: int) -> None:
    """σ = 0, controlled: no `misbehaving` verdict, and every target's true mode, a candidate
    predicted from its true state and compared with its true path (the world's RK4), is judged
    at distance exactly 0: the path is within its error of the reference one."""
    found = 0
    for snap, v in run_swarm(n, seed, 0.0, "controlled", 3):
        assert not np.any(v.verdict == ver.MISBEHAVING)
        true = snap.mode[v.target]
        cand = v.candidates[np.arange(true.size), true]
        assert np.all(v.distances[np.arange(true.size), true][cand] == 0.0)
        found += int(cand.sum())
    assert found > 0


def test_the_simulator_judges_the_controlled_predictions() -> None:
    """step_together under `controlled` keeps the controlled paths of the candidates (not the
    reference ones of the world's batch): they are what Monitors.step predicts, and differ from
    the reference's; under `reference` the two give the same verdicts, distances and paths."""
    got, ref = (run_swarm(30, 7, 0.5, i, 1)[0][1] for i in ("controlled", None))
    assert got.predicted is not None and ref.predicted is not None
    both = np.isfinite(got.predicted) & np.isfinite(ref.predicted)
    apart = np.abs(got.predicted - ref.predicted)[both]
    assert 0 < apart.max() < ctl.BUDGET * 6.0
    assert np.array_equal(got.verdict, ref.verdict)


@pytest.mark.parametrize("integration", ["controlled", None])
def test_the_two_pipelines_agree_under_either_integration(integration: str | None) -> None:
    """step_together = world.step then Monitors.step, verdict, distance and path alike."""
    from rulec.sim import comm

    sc = swarm(PLANET, MODEL, 60, 2)
    worlds = [World(sc, MODEL, PACKAGE) for _ in range(2)]
    mons = [monitors_for(w, PACKAGE, integration=integration) for w in worlds]
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    for k in range(3):
        snap1 = worlds[0].step(k)
        g = comm.comm_graph(sc.names, snap1.pose[:, :2], sc.comm_range, sc.links)
        v1 = mons[0].step(snap1, comm.adjacency(g, sc.names), r1)
        snap2, v2 = step_together(worlds[1], mons[1], k, lambda xy: RangeLinks(xy, 1500.0), r2)
        assert np.array_equal(snap1.positions, snap2.positions)
        for name in ("verdict", "alone", "candidates", "distances", "resolved"):
            assert np.array_equal(getattr(v1, name), getattr(v2, name)), (k, name)
        assert np.array_equal(v1.predicted, v2.predicted, equal_nan=True)  # type: ignore[arg-type]


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(ng.NAMES).flatmap(lambda n: st.tuples(st.just(n), ng.TEAMS[n])),
       st.integers(0, 2**31 - 1), st.booleans())  # fmt: skip
def test_no_false_misbehaving_with_either_integration(case: Any, seed: int, quiet: bool) -> None:
    """The teams of the noise guarantee (tests/test_noise_guarantee.py, which runs the default,
    controlled), at σ = 0 and under bounded noise, controlled and reference."""
    name, (team, noise) = case
    for integration in ("controlled", "reference"):
        steps = run_team(name, team, 0.0 if quiet else noise, seed, integration)
        assert ng.false_alarms(steps) == [], integration


def run_team(name: str, team: Any, noise: float, seed: int, integration: str) -> Any:
    from rulec.sim.scenario import Scenario

    model, package = ng.MODELS[name], ng.MONITORS[name]
    period = float(package.core.period(package.core.param_row()[None])[0])
    sc = Scenario("t.toml", ng.RULESETS[name], 3 * period, seed, 20, noise, 3000.0, None,
                  tuple(team))  # fmt: skip
    world = World(sc, model, package)
    mons = monitors_for(world, package, keep_predictions=False, integration=integration)
    assert mons.monitor.integration == integration
    rng = ng.BoundedNoise(seed)
    return [
        step_together(world, mons, k, lambda xy: RangeLinks(xy, 3000.0), rng)[1]  # type: ignore[arg-type]
        for k in range(3)
    ]


# --- the box search with errors ------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(st.floats(0.05, 0.3), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.integers(0, 2**31 - 1))
def test_the_box_subtracts_the_errors_of_its_grid_points(
    error: float, ax: float, ay: float, seed: int
) -> None:
    """The true state at a corner of the box, the measured path its reference path exactly, and
    paths that are off by their error (pushed one way): the corner's judged distance is 0, so
    the search accepts at distance 0 (without the errors, at the error); a path no state of the
    box explains is rejected at its centre's distance less its error. A straight-line law (the
    paths translate with the start)."""
    rng = np.random.default_rng(seed)
    sigma, acc = 0.5, 6.0
    t = np.linspace(0.0, 2.0, 21)
    velocity = rng.uniform(-20, 20, 2)

    def truth(Q: Any) -> Any:
        return Q[:, None, :2] + t[None, :, None] * velocity[None, None, :]

    away = np.array([ax, ay]) / max(math.hypot(ax, ay), 1e-9) if (ax or ay) else np.array([1.0, 0])

    def paths(rows: Any, Q: Any) -> tuple[Any, Any]:
        return truth(Q) + error * away, np.full(Q.shape[0], error)

    q0 = rng.uniform(-50, 50, (1, 2))
    corner = q0 + 3 * sigma * np.sign(rng.uniform(-1, 1, (1, 2)))
    measured = truth(corner)
    margin = 3 * sigma * math.sqrt(2)
    centre, centre_error = paths(None, q0)
    far = measured.copy()
    far[..., 0] += 2 * acc  # no state of the box explains this one
    args = (q0, (0, 1), np.array([3 * sigma]))
    box = ver.verify_box(paths, *args, centre, measured, np.array([acc]), np.array([margin]),
                         distance=ver.distance_of("aligned"), errors=centre_error)  # fmt: skip
    assert box.within[0] and box.distance[0] <= 1e-9  # 0 up to the rounding of the shift
    box = ver.verify_box(paths, *args, centre, far, np.array([acc]), np.array([margin]),
                         distance=ver.distance_of("aligned"), errors=centre_error)  # fmt: skip
    assert not box.within[0]
    plain = float(ver.aligned(centre[0], far[0]))
    assert box.distance[0] == pytest.approx(max(plain - error, 0.0))


def test_a_controlled_monitor_judges_given_paths_only_with_their_errors() -> None:
    """Paths given to a controlled monitor without their errors are refused: judged as if exact,
    its own predictions could be judged farther than their reference paths. Mutant killed: the
    check dropped from ``judge``."""
    rng = np.random.default_rng(3)
    Q, types = targets(rng, 4, 500.0, 2000.0)
    mon = monitor("controlled", types)
    assert mon.controlled(int(CORE.SUBSTEPS))
    cand = candidates(mon, Q, types)
    paths, errors = mon.predict_with_errors(cand)
    with pytest.raises(ValueError, match="give the errors of the paths"):
        mon.judge(cand, paths)
    assert mon.judge(cand, paths, errors=errors).verdict.size == 4
