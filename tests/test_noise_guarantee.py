"""The noise guarantee (LANGUAGE.md §9, *Verification under noise*): while every measured position
errs by at most 3σ per coordinate and the noise is within the warned margin (2 · 3σ√2 ≤ accuracy),
no monitor ever calls a cooperative robot `misbehaving` — for every shipped control law, close to
the waypoints where the bearing of the goal is ill-conditioned, at the switching lines of the
laws, and with neighbours at region boundaries.

The oracle is the simulation itself: every robot follows the rules, so any `misbehaving` verdict
is false. The teams are verified with the shipped rulesets' default distance, the time-aligned one
(at least the Hausdorff one, so the stricter for a cooperative robot), and with `hausdorff`. The
search of the uncertainty box (rulec.runtime.verify.verify_box) and its spread estimate are
checked against dense sampling, with both distances (the oracle computes each apart from
rulec.runtime.verify), on planet's laws, on a law far more sensitive than any shipped one, and on
laws whose answer is known in closed form.

Mutants, each put in by hand with the default distance aligned, these tests run, and taken out
again: the Monitor without the box search (``Monitor._box`` returning at once) is killed by
test_planet_passing_over_its_waypoint_is_no_false_alarm (A2 flags A1) and by
test_no_false_misbehaving_while_the_noise_fits_the_margin (a false `misbehaving`); verify_box
dropping a piece whose centre's path is beyond θ whatever its spread (``hc > theta`` for
``hc - spread > theta``) is killed by test_the_box_finds_the_true_state_of_a_sensitive_law and
test_the_true_state_is_found_wherever_it_lies_in_the_box, with either distance.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.pipeline import front_end
from rulec.runtime import verify as ver
from rulec.sim.comm import links
from rulec.sim.monitors import PeriodVerdicts, monitors_for, step_together
from rulec.sim.scenario import AgentSpec, Behaviour, Scenario
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
NAMES = ("example1", "planet")
RULESETS = {name: ROOT / "rulesets" / f"{name}.rules" for name in NAMES}
MONITORS = {name: rulec.load_monitor(path) for name, path in RULESETS.items()}
MODELS = {name: front_end(path).model for name, path in RULESETS.items()}


class BoundedNoise:
    """A generator whose Gaussian draws are cut at 3σ per axis: errors within the margin."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def normal(self, loc: float, scale: float, shape: tuple[int, ...]) -> Any:
        return np.clip(self.rng.normal(loc, scale, shape), -3 * scale, 3 * scale)


def warned(name: str) -> float:
    """The largest noise without the warning: 2 · 3σ√2 ≤ accuracy."""
    core = MONITORS[name].core
    acc = float(np.min(core.accuracy(np.stack([core.param_row(t) for t in core.AGENT_TYPES]))))
    return acc / (6 * math.sqrt(2))


def aligned(a: Any, b: Any) -> Any:
    """Paths (..., S, 2) twice → the largest distance between their samples of one time."""
    return np.sqrt(((np.asarray(a) - np.asarray(b)) ** 2).sum(axis=-1)).max(axis=-1)


def hausdorff(a: Any, b: Any) -> Any:
    """Paths (..., S, 2) twice → the Hausdorff distance of their sets of samples."""
    d = np.sqrt(((np.asarray(a)[..., :, None, :] - np.asarray(b)[..., None, :, :]) ** 2).sum(-1))
    return np.maximum(d.min(axis=-1).max(axis=-1), d.min(axis=-2).max(axis=-1))


ORACLES = {"aligned": aligned, "hausdorff": hausdorff}  # the oracle of each of ver.DISTANCES


def run(
    name: str,
    agents: list[AgentSpec],
    noise: float,
    seed: int,
    periods: int,
    distance: str | None = None,
) -> Any:
    """Periods of a team of cooperative robots under bounded noise, verified with ``distance``
    (default the ruleset's, `aligned` for the shipped ones) → the verdicts of each."""
    model, monitor = MODELS[name], MONITORS[name]
    assert model is not None
    period = float(monitor.core.period(monitor.core.param_row()[None])[0])
    sc = Scenario("t.toml", RULESETS[name], periods * period, seed, 20, noise, 3000.0, None,
                  tuple(agents))  # fmt: skip
    world = World(sc, model, monitor)
    monitors = monitors_for(world, monitor, keep_predictions=False, distance=distance)
    assert monitors.monitor.distance == (distance or "aligned")
    rng = BoundedNoise(seed)

    def comm(xy: Any) -> Any:
        return links(sc.names, xy, sc.comm_range, sc.links)

    out: list[PeriodVerdicts] = []
    for k in range(periods):
        _, verdicts = step_together(world, monitors, k, comm, rng)  # type: ignore[arg-type]
        out.append(verdicts)
    return out


def false_alarms(steps: list[PeriodVerdicts]) -> list[tuple[int, int, int, Any]]:
    """(period, observer, target, distances) of every `misbehaving` verdict (all are false)."""
    return [
        (k, int(v.observer[i]), int(v.target[i]), np.round(v.distances[i], 2))
        for k, v in enumerate(steps)
        for i in np.flatnonzero(v.verdict == ver.MISBEHAVING)
    ]


def agent(name: str, i: int, kind: str, state: dict[str, float], params: dict[str, float],
          mode: str | None = None) -> AgentSpec:  # fmt: skip
    return AgentSpec(f"A{i}", kind, state, params, mode, Behaviour())


# --- the false alarm that started it --------------------------------------------------------------


def test_planet_passing_over_its_waypoint_is_no_false_alarm() -> None:
    # A1 flies straight at its waypoint 50 m ahead and passes over it in the second period; which
    # way it then turns depends on centimetres, and a measurement error of a metre made A2's
    # prediction turn the other way (12 of 30 seeds flagged A1 before the uncertainty box).
    team = [
        agent("planet", 0, "default", {"x": 0.0, "y": 0.0, "psi": 0.0, "v": 18.0},
              {"gx": 50.0, "gy": 0.3}),
        agent("planet", 1, "default", {"x": 0.0, "y": 600.0, "psi": 0.0, "v": 18.0},
              {"gx": 9000.0, "gy": 600.0}),
    ]  # fmt: skip
    for seed in range(8):
        for distance in ver.DISTANCES:
            assert false_alarms(run("planet", team, 0.5, seed, 4, distance)) == [], (seed, distance)


def test_the_guarantee_does_not_blunt_detection() -> None:
    # The paper's experiment: A2 does FAST where the rules demand RIGHT; its 3 observers flag it.
    from rulec.sim.campaign import simulate_loaded
    from rulec.sim.scenario import load_scenario

    sc, model = load_scenario(ROOT / "scenarios" / "planet_a2_fast.toml")
    _, _, steps = simulate_loaded(sc, model, MONITORS["planet"])
    flagged = {
        (int(v.observer[i]), int(v.target[i]))
        for v in steps
        for i in np.flatnonzero(v.verdict == ver.MISBEHAVING)
    }
    assert flagged == {(0, 1), (2, 1), (3, 1)}


# --- the property -------------------------------------------------------------------------------


@st.composite
def planet_teams(draw: Any) -> tuple[list[AgentSpec], float]:
    """A robot close to its waypoint (heading for it, past it, or circling), in any mode, and
    neighbours at its region boundaries or measuring it from afar."""
    core = MONITORS["planet"].core
    kind = draw(st.sampled_from(core.AGENT_TYPES))
    values = dict(zip(core.PARAM_NAMES, core.param_row(kind).tolist(), strict=True))
    rho = draw(st.floats(0.0, 120.0))
    at = draw(st.floats(-math.pi, math.pi))
    gx, gy = draw(st.floats(-50.0, 50.0)), draw(st.floats(-50.0, 50.0))
    x, y = gx + rho * math.cos(at), gy + rho * math.sin(at)
    to_goal = math.atan2(gy - y, gx - x)
    psi = to_goal + draw(st.sampled_from([0.0, math.pi]) | st.floats(-math.pi, math.pi))
    v = draw(st.floats(values["v_cruise"], values["v_max"]))
    mode = draw(st.none() | st.sampled_from(core.MODES))
    team = [agent("planet", 0, kind, {"x": x, "y": y, "psi": psi, "v": v}, {"gx": gx, "gy": gy},
                  mode)]  # fmt: skip
    for i in range(1, draw(st.integers(1, 3)) + 1):
        r = draw(st.sampled_from([values["d_alert"], values["d_detect"]]) | st.floats(550, 780))
        r += draw(st.floats(-3.0, 3.0))
        bearing = math.radians(draw(st.sampled_from([30, 110, 250, 330, 90, 270]))
                               + draw(st.floats(-2.0, 2.0)))  # fmt: skip
        ox, oy = x + r * math.cos(psi + bearing), y + r * math.sin(psi + bearing)
        heading = draw(st.floats(-math.pi, math.pi))
        goal = {"gx": ox + 5000 * math.cos(heading), "gy": oy + 5000 * math.sin(heading)}
        team.append(agent("planet", i, draw(st.sampled_from(core.AGENT_TYPES)),
                          {"x": ox, "y": oy, "psi": heading, "v": 18.0}, goal,
                          draw(st.none() | st.sampled_from(core.MODES))))  # fmt: skip
    return team, draw(st.floats(0.05, warned("planet")))


@st.composite
def example1_teams(draw: Any) -> tuple[list[AgentSpec], float]:
    """A robot at the switching lines of its laws (offset 0 and L), in any mode, and neighbours at
    its region boundaries."""
    core = MONITORS["example1"].core
    values = dict(zip(core.PARAM_NAMES, core.param_row().tolist(), strict=True))
    offset = draw(st.sampled_from([0.0, values["L"]])) + draw(st.floats(-3.0, 3.0))
    x = draw(st.floats(-100.0, 100.0))
    mode = draw(st.none() | st.sampled_from(core.MODES))
    team = [agent("example1", 0, "default", {"x": x, "y": offset}, {}, mode)]
    for i in range(1, draw(st.integers(1, 3)) + 1):
        r = draw(st.sampled_from([values["d1"], values["d2"]]) | st.floats(100, 590))
        r = min(r + draw(st.floats(-3.0, 3.0)), values["d2"] - 1.0)
        bearing = math.radians(draw(st.sampled_from([0, 90, 180, 270])) + draw(st.floats(-20, 20)))
        ox, oy = x + r * math.cos(bearing), offset + r * math.sin(bearing)
        psi0 = draw(st.sampled_from([0.0, math.pi]))
        team.append(agent("example1", i, "default", {"x": ox, "y": oy},
                          {"x0": ox, "y0": oy, "psi0": psi0},
                          draw(st.none() | st.sampled_from(core.MODES))))  # fmt: skip
    return team, draw(st.floats(0.05, warned("example1")))


TEAMS = {"planet": planet_teams(), "example1": example1_teams()}


@settings(max_examples=80, deadline=None)
@given(st.sampled_from(NAMES).flatmap(lambda n: st.tuples(st.just(n), TEAMS[n])),
       st.integers(0, 2**31 - 1))  # fmt: skip
def test_no_false_misbehaving_while_the_noise_fits_the_margin(case: Any, seed: int) -> None:
    """With the rulesets' default distance, the time-aligned one."""
    name, (team, noise) = case
    periods = 3
    assert false_alarms(run(name, team, noise, seed, periods)) == []


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(NAMES).flatmap(lambda n: st.tuples(st.just(n), TEAMS[n])),
       st.integers(0, 2**31 - 1))  # fmt: skip
def test_no_false_misbehaving_with_the_hausdorff_distance(case: Any, seed: int) -> None:
    name, (team, noise) = case
    assert false_alarms(run(name, team, noise, seed, 3, "hausdorff")) == []


# --- the spread estimate ------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(rho=st.floats(0.0, 80.0), at=st.floats(-math.pi, math.pi),
       turn=st.sampled_from([0.0, math.pi]) | st.floats(-math.pi, math.pi),
       mode=st.integers(0, 2), seed=st.integers(0, 2**31 - 1),
       distance=st.sampled_from(ver.DISTANCES))  # fmt: skip
def test_a_resolved_box_holds_no_state_that_explains_better(
    rho: float, at: float, turn: float, mode: int, seed: int, distance: str
) -> None:
    """Dense sampling of the box is the oracle: where verify_box rejects a candidate, no sampled
    state of the box has a path within the noise margin of the measured one (so the box cannot
    hold the true state), and the true mode is never rejected."""
    core = MONITORS["planet"].core
    P = core.param_row()[None].copy()
    P[0, core.PARAM_NAMES.index("gx")] = P[0, core.PARAM_NAMES.index("gy")] = 0.0
    x, y = rho * math.cos(at), rho * math.sin(at)
    q = np.array([[x, y, math.atan2(-y, -x) + turn, 18.0]])
    rng = np.random.default_rng(seed)
    sigma = 0.5
    e = np.clip(rng.normal(0, sigma, (1, 21, 2)), -3 * sigma, 3 * sigma)
    measured = core.simulate(np.array([mode]), q, P, 20)[..., :2] + e
    # The candidate: any mode, from the measured start.
    cand = (mode + rng.integers(0, 3)) % 3
    q0 = q.copy()
    q0[:, :2] += e[:, 0]

    def paths(rows: Any, Q: Any) -> Any:
        return core.simulate(np.full(rows.shape, cand), Q, np.repeat(P, rows.size, 0), 20)[..., :2]

    margin = 3 * sigma * math.sqrt(2)
    acc = float(core.accuracy(P)[0])
    centre = paths(np.zeros(1, dtype=np.int64), q0)
    box = ver.verify_box(paths, q0, (0, 1), np.array([3 * sigma]), centre, measured,
                         np.array([acc]), np.array([margin]),
                         distance=ver.distance_of(distance))  # fmt: skip
    g = np.linspace(-3 * sigma, 3 * sigma, 41)
    Q = np.repeat(q0, g.size**2, 0)
    Q[:, 0] += np.repeat(g, g.size)
    Q[:, 1] += np.tile(g, g.size)
    dense = ORACLES[distance](paths(np.zeros(Q.shape[0], dtype=np.int64), Q), measured)
    assert box.within[0] == (box.distance[0] <= acc)
    if not box.within[0]:
        assert dense.min() > margin, "a state explaining within the noise margin was missed"
    if cand == mode:
        assert box.within[0], "the true mode from the true state explains the measured path"


@settings(max_examples=40, deadline=None)
@given(k=st.floats(0.05, 1.0), bend=st.floats(0.0, 0.05), seed=st.integers(0, 2**31 - 1),
       distance=st.sampled_from(ver.DISTANCES))  # fmt: skip
def test_the_box_finds_the_true_state_of_a_sensitive_law(
    k: float, bend: float, seed: int, distance: str
) -> None:
    """A law far more sensitive to the position than any shipped one (the heading turns by k
    radians per metre of x and bend per square metre of y, so a box of ±1.5 m holds many headings):
    only states within centimetres of the true one explain the measured path, and the quadtree
    must find them. Dense sampling is the oracle of the rejections."""
    rng = np.random.default_rng(seed)
    sigma, acc, speed = 0.5, 6.0, 18.0
    t = np.linspace(0.0, 2.0, 21)

    def paths(rows: Any, Q: Any) -> Any:
        heading = k * Q[:, 0] + bend * Q[:, 1] ** 2
        step = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
        return Q[:, None, :2] + speed * t[None, :, None] * step[:, None, :]

    q = rng.uniform(-20, 20, (1, 2))
    e = np.clip(rng.normal(0, sigma, (1, 21, 2)), -3 * sigma, 3 * sigma)
    measured = paths(None, q) + e
    q0 = q + e[:, 0]
    margin = 3 * sigma * math.sqrt(2)
    compare = ver.distance_of(distance)
    box = ver.verify_box(paths, q0, (0, 1), np.array([3 * sigma]), paths(None, q0), measured,
                         np.array([acc]), np.array([margin]), distance=compare)  # fmt: skip
    assert box.within[0], "the true state explains the measured path within the noise margin"
    assert box.resolved[0]
    assert box.distance[0] <= acc
    # A candidate that turned the other way is rejected, and rightly so.
    other = measured.copy()
    other[0, :, 1] = 2 * other[0, 0, 1] - other[0, :, 1]  # mirrored about the start
    box = ver.verify_box(paths, q0, (0, 1), np.array([3 * sigma]), paths(None, q0), other,
                         np.array([acc]), np.array([margin]), distance=compare)  # fmt: skip
    if not box.within[0]:
        g = np.linspace(-3 * sigma, 3 * sigma, 81)
        Q = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2) + q0
        assert min(ORACLES[distance](paths(None, Q[i : i + 2000]), other).min()
                   for i in range(0, Q.shape[0], 2000)) > margin  # fmt: skip


@settings(max_examples=80, deadline=None)
@given(half=st.floats(0.5, 4.0), acc=st.floats(1.0, 6.0), share=st.floats(0.0, 0.5),
       at=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
       seed=st.integers(0, 2**31 - 1), distance=st.sampled_from(ver.DISTANCES))  # fmt: skip
def test_the_true_state_is_found_wherever_it_lies_in_the_box(
    half: float, acc: float, share: float, at: tuple[float, float], seed: int, distance: str
) -> None:
    """A robot standing still: the path from q is q at every sample, so the distance to the
    measured samples (either distance) is exactly the largest |q - m_s|. The true state anywhere
    in the box, each measured sample within the margin of it, and 2 · margin ≤ accuracy: the box
    accepts it and settles it. Where it rejects a measured path, no state of the box is within the
    margin of it."""
    rng = np.random.default_rng(seed)
    margin = share * acc

    def paths(rows: Any, Q: Any) -> Any:
        return np.repeat(Q[:, None, :], 11, axis=1)

    q0 = np.zeros((1, 2))
    truth = np.array([at]) * half
    e = rng.normal(size=(1, 11, 2))
    e *= rng.uniform(0, margin, (1, 11, 1)) / np.linalg.norm(e, axis=-1, keepdims=True)
    measured = paths(None, truth) + e
    args = (np.array([half]), paths(None, q0), measured, np.array([acc]), np.array([margin]))
    compare = ver.distance_of(distance)
    box = ver.verify_box(paths, q0, (0, 1), *args, distance=compare)
    assert box.within[0] and box.resolved[0]
    # A measured path that no state of the box explains within the margin is rejected.
    far = measured + rng.uniform(-3, 3, (1, 1, 2)) * (half + acc)
    box = ver.verify_box(paths, q0, (0, 1), args[0], args[1], far, args[3], args[4],
                         distance=compare)  # fmt: skip
    g = np.linspace(-half, half, 161)
    Q = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    best = np.linalg.norm(Q[:, None, :] - far[0][None], axis=-1).max(axis=1).min()
    if not box.within[0]:
        assert best > margin
    if best <= margin - 2 * half / 160:
        assert box.within[0]


@settings(max_examples=60, deadline=None)
@given(coef=st.lists(st.floats(-3.0, 3.0), min_size=10, max_size=10), r=st.floats(0.01, 2.0))
def test_the_spread_bounds_a_quadratic_law_and_is_exact_for_a_linear_one(
    coef: list[float], r: float
) -> None:
    """_spread against dense sampling, for p(c + x) = J x + Q(x) (one sample, two coordinates)."""
    J = np.array(coef[:4]).reshape(2, 2)
    a, b, c = np.array(coef[4:6]), np.array(coef[6:8]), np.array(coef[8:10])

    def law(x: Any, quadratic: bool) -> Any:
        q = x[..., :1] ** 2 * a + 2 * x[..., :1] * x[..., 1:] * b + x[..., 1:] ** 2 * c
        return x @ J.T + (q if quadratic else 0.0)

    steps = np.array([[(i - 1) * r, (j - 1) * r] for i in range(3) for j in range(3)])
    g = np.linspace(-r, r, 81)
    dense = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    for quadratic in (False, True):
        G = law(steps, quadratic).reshape(1, 3, 3, 1, 2)
        G[0, 0, 1] = G[0, 1, 0] = G[0, 1, 2] = np.nan  # the grid points _spread does not read
        spread = float(ver._spread(G)[0])
        true = float(np.linalg.norm(law(dense, quadratic), axis=-1).max())
        assert spread >= true - 1e-9
        if not quadratic:
            assert spread <= true + 1e-9
        else:
            assert spread <= 4 * true + 1e-9


def test_what_the_box_cannot_settle_is_at_best_uncertain() -> None:
    """A law that turns by 20 radians per metre cannot be settled in one halving: the candidate
    counts as within accuracy, unresolved, and a period it alone explains is `uncertain`."""
    t = np.linspace(0.0, 2.0, 21)

    def paths(rows: Any, Q: Any) -> Any:
        step = np.stack([np.cos(20 * Q[:, 0]), np.sin(20 * Q[:, 0])], axis=-1)
        return Q[:, None, :2] + 18.0 * t[None, :, None] * step[:, None, :]

    q0 = np.zeros((1, 2))
    measured = paths(None, q0 + 0.3)
    box = ver.verify_box(paths, q0, (0, 1), np.array([1.5]), paths(None, q0), measured,
                         np.array([6.0]), np.array([2.1]), depth=1)  # fmt: skip
    assert box.within[0] and not box.resolved[0]
    assert box.distance[0] <= 6.0
    within, forced = box.within[None], np.ones((1, 1), dtype=bool)
    assert ver.verdict(within, forced, box.resolved[None])[0] == ver.UNCERTAIN
    assert ver.verdict(within, forced)[0] == ver.COOPERATIVE
