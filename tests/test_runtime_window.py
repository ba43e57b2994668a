"""Verification over a window (LANGUAGE.md §4.9, *Windows*; rulec.runtime.window) against a
brute-force window checker written apart from it.

The oracle enumerates, for every pair and every window of at most W periods ending in period k
over which the pair was measured, every sequence of modes the rules allow — the first a candidate
of its period (``PeriodVerdicts.candidates``), each next one a successor of the previous given the
period's agreed knowledge (the scalar layer's ``successors``, one mode at a time) — integrates each
with its own RK4 loop over the generated law from the measured state at the window's start (never
re-anchored), and finds the window unexplained when no sequence keeps the time-aligned distance of
every period within the accuracy. It prunes nothing. Without noise the Monitor's verdict must be
`misbehaving` exactly where the oracle finds a window unexplained or the period alone is
misbehaving, and every other verdict must be the one of the same monitors verifying each period
alone (window 1). Cooperative robots are never flagged, with noise too.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.pipeline import front_end
from rulec.runtime import verify as ver
from rulec.runtime.monitor import Monitor
from rulec.sim import campaign as cp
from rulec.sim.comm import links
from rulec.sim.monitors import monitors_for, step_together
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
PLANET = ROOT / "rulesets" / "planet.rules"
MODEL = front_end(PLANET).model
PACKAGE = rulec.load_monitor(PLANET)
CORE = PACKAGE.core
WINDOW = 3  # the oracle enumerates every sequence: 3 periods keep it quick


def rk4(mode: Any, Q: Any, P: Any, steps: int) -> tuple[Any, Any]:
    """The oracle's own integrator: modes (C,), states (C, NS), params (C, NP) → positions
    (C, steps + 1, 2) and the states at the end (C, NS), classic RK4 with T / steps."""

    def f(q: Any) -> Any:
        return CORE.dynamics(q, CORE.decode(mode, q, P), P)

    h = np.asarray(CORE.period(P), dtype=float)[:, None] / steps
    out = [np.asarray(CORE.pose_in_mode(mode, Q, P), dtype=float)[:, :2]]
    q = np.array(Q, dtype=float)
    for _ in range(steps):
        k1 = f(q)
        k2 = f(q + h / 2 * k1)
        k3 = f(q + h / 2 * k2)
        k4 = f(q + h * k3)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(np.asarray(CORE.pose_in_mode(mode, q, P), dtype=float)[:, :2])
    return np.stack(out, axis=1), q


class BruteForce:
    """Every window of at most ``w`` periods of every pair, every sequence of modes (σ = 0)."""

    def __init__(self, agents: Any, P: Any, w: int) -> None:
        self.agents, self.P, self.w = agents, P, w
        self.acc = np.asarray(CORE.accuracy(P), dtype=float)
        self.run: dict[tuple[int, int], int] = {}  # periods the pair has been measured in a row
        # (pair, first period of the window) → [(sequence, end state, distance so far)]
        self.seqs: dict[tuple[tuple[int, int], int], list[tuple[tuple[int, ...], Any, float]]] = {}
        self.best: dict[tuple[tuple[int, int], int], float] = {}  # the last period's, by window

    def period(self, k: int, v: Any, state: Any, path: Any) -> dict[tuple[int, int], Any]:
        """Period k's verdicts (for the candidates and the agreed knowledge), the true states
        (N, NS) at t_k and paths (N, S + 1, 2) → {pair: (some window j … k ending in period k is
        found unexplained: no sequence within accuracy over it, some over j … k − 1; whether a
        window's best distance is within rounding of the accuracy)}."""
        pairs = [(int(o), int(t)) for o, t in zip(v.observer, v.target, strict=True)]
        self.run = {p: self.run.get(p, 0) + 1 for p in pairs}
        old = self.seqs.items()
        self.seqs = {(p, j): s for (p, j), s in old if p in self.run and j > k - self.w}
        jobs: list[tuple[tuple[int, int], int, tuple[int, ...], Any, float]] = []
        for r, p in enumerate(pairs):
            h = p[1]
            team = {
                str(name): (bool(v.agreed[r, j]) if v.known[r, j] else None)
                for j, name in enumerate(CORE.REGIONS)
            }
            q = dict(zip(CORE.STATES, state[h].tolist(), strict=True))
            kind = {"agent": self.agents[h].type, "params": dict(self.agents[h].params)}
            for j in range(max(k - self.w + 1, k - self.run[p] + 1), k):
                for seq, end, dist in self.seqs[(p, j)]:
                    nxt = PACKAGE.successors([CORE.MODES[seq[-1]]], team, q, **kind)
                    for m in sorted(nxt):
                        jobs.append((p, j, (*seq, CORE.MODES.index(m)), end, dist))
            for m in np.flatnonzero(v.candidates[r]).tolist():
                jobs.append((p, k, (m,), state[h], 0.0))
        out = {p: (False, False) for p in pairs}
        if not jobs:
            return out
        mode = np.array([s[-1] for _, _, s, _, _ in jobs])
        Q = np.stack([e for *_, e, _ in jobs])
        tgt = np.array([p[1] for p, *_ in jobs])
        pos, end = rk4(mode, Q, self.P[tgt], path.shape[1] - 1)
        d = np.sqrt(((pos - path[tgt]) ** 2).sum(axis=-1)).max(axis=-1)
        fresh: dict[tuple[tuple[int, int], int], list[Any]] = {}
        for i, (p, j, seq, _, dist) in enumerate(jobs):
            fresh.setdefault((p, j), []).append((seq, end[i], max(dist, float(d[i]))))
        self.seqs = fresh
        best = {(p, j): min(dist for _, _, dist in found) for (p, j), found in fresh.items()}
        for p in pairs:
            acc = self.acc[p[1]]
            for j in range(max(k - self.w + 1, k - self.run[p] + 1), k + 1):
                now = best.get((p, j), math.inf)  # no sequence at all: unexplained
                before = -math.inf if j == k else self.best.get((p, j), math.inf)
                tie = abs(now - acc) < 1e-6 or abs(before - acc) < 1e-6
                found_now = now > acc and before <= acc
                out[p] = (out[p][0] or found_now, out[p][1] or tie)
        self.best = best
        return out


def campaign_scenario(index: int, kind: str | None = None) -> Any:
    """Run ``index`` of a planet campaign without noise (its behaviour, or ``kind``'s)."""
    sc = cp.scenario_for(MODEL, PLANET, 7, index)
    sc = dataclasses.replace(sc, noise=0.0)
    if kind == "none":
        agents = tuple(
            dataclasses.replace(a, behaviour=dataclasses.replace(a.behaviour, kind="cooperative"))
            for a in sc.agents
        )
        sc = dataclasses.replace(sc, agents=agents)
    return sc


def run_against_the_oracle(sc: Any, w: int, periods: int | None = None) -> dict[str, int]:
    """A scenario, simulated with monitors over a window of ``w`` periods and with monitors of
    one period, checked against the brute force period by period → counts of what was seen."""
    world = World(sc, MODEL, PACKAGE)
    mons = monitors_for(world, PACKAGE, keep_predictions=False, window=w, distance="aligned")
    world1 = World(sc, MODEL, PACKAGE)
    mons1 = monitors_for(world1, PACKAGE, keep_predictions=False, window=1, distance="aligned")
    oracle = BruteForce(sc.agents, world.P, w)
    rng, rng1 = np.random.default_rng(sc.seed), np.random.default_rng(sc.seed)

    def comm(xy: Any) -> Any:
        return links(sc.names, xy, sc.comm_range, sc.links)

    total = max(1, math.floor(sc.duration / world.period + 1e-9))
    seen = {"window": 0, "period": 0, "pairs": 0, "culprit": 0}
    culprits = {i for i, a in enumerate(sc.agents) if a.behaviour.misbehaving}
    for k in range(total if periods is None else min(periods, total)):
        snap, v = step_together(world, mons, k, comm, rng)
        _, v1 = step_together(world1, mons1, k, comm, rng1)
        assert np.array_equal(v.observer, v1.observer) and np.array_equal(v.target, v1.target)
        assert np.array_equal(v.single, v1.verdict), k
        found = oracle.period(k, v, snap.state, snap.positions)
        for r, (o, t) in enumerate(zip(v.observer.tolist(), v.target.tolist(), strict=True)):
            unexplained, tie = found[(o, t)]
            if tie:
                continue  # decided by rounding
            flagged = v.verdict[r] == ver.MISBEHAVING
            assert flagged == (unexplained or v1.verdict[r] == ver.MISBEHAVING), (k, o, t)
            assert bool(v.window[r]) == unexplained, (k, o, t)
            if not flagged:
                assert v.verdict[r] == v1.verdict[r] or (
                    v1.verdict[r] == ver.COOPERATIVE and v.verdict[r] == ver.UNCERTAIN
                )
            if t not in culprits:
                assert not flagged, f"a false alarm: period {k}, {o} → {t}"
            seen["pairs"] += 1
            seen["window"] += int(unexplained and v1.verdict[r] != ver.MISBEHAVING)
            seen["period"] += int(v1.verdict[r] == ver.MISBEHAVING)
            seen["culprit"] += int(flagged and t in culprits)
    return seen


# Runs of the planet campaign (seed 7, no noise) in which the window catches what no single
# period does: a culprit forced into Fast where the rules choose Goal.
WINDOW_ONLY = (2, 9)


@pytest.mark.parametrize("index", WINDOW_ONLY)
def test_the_window_catches_an_accumulated_deviation_as_the_brute_force_does(index: int) -> None:
    seen = run_against_the_oracle(campaign_scenario(index), WINDOW, periods=30)
    assert seen["window"] > 0, seen  # the window flagged periods that were explained alone


@settings(max_examples=4, deadline=None)
@given(index=st.integers(0, 10_000), cooperative=st.booleans())
def test_the_monitor_equals_the_brute_force_window_checker(index: int, cooperative: bool) -> None:
    sc = campaign_scenario(index, "none" if cooperative else None)
    seen = run_against_the_oracle(sc, WINDOW, periods=30)
    assert seen["pairs"] > 0


def test_a_window_of_one_period_is_the_verification_of_one_period() -> None:
    """Window 1 has no memory of hypotheses: its verdicts are those of the period alone."""
    sc = campaign_scenario(WINDOW_ONLY[0])
    world = World(sc, MODEL, PACKAGE)
    mons = monitors_for(world, PACKAGE, keep_predictions=False, window=1)
    assert mons.monitor.window is None
    rng = np.random.default_rng(sc.seed)
    _, v = step_together(world, mons, 0, lambda xy: links(sc.names, xy, None, None), rng)
    assert v.window is None and v.single is None


def test_past_the_bound_an_anchor_concludes_nothing() -> None:
    """With room for one hypothesis per anchor, a cooperative robot whose modes the monitors
    cannot tell apart (two candidates within accuracy) must not be flagged: the anchor that would
    need two hypotheses concludes nothing instead of dropping one."""
    sc = campaign_scenario(WINDOW_ONLY[0], "none")
    world = World(sc, MODEL, PACKAGE)
    mons = monitors_for(world, PACKAGE, keep_predictions=False, window=4, distance="aligned")
    assert mons.monitor.window is not None
    mons.monitor.window.limit = 1
    rng = np.random.default_rng(sc.seed)
    for k in range(40):
        _, v = step_together(world, mons, k, lambda xy: links(sc.names, xy, None, None), rng)
        assert not np.any(v.verdict == ver.MISBEHAVING), k
    assert mons.monitor.window.opened > 0  # the bound was reached


def test_noise_in_the_anchor_is_carried_by_the_uncertainty_box() -> None:
    """A cooperative robot flying over its waypoint (where the bearing of the goal turns with the
    position), its measured position at t_2 off by 2.5σ per axis and every other measurement
    exact: from that measured state its path turns the other way round the waypoint and leaves
    the accuracy within the window, but a state of the uncertainty box explains the window, so it
    is never flagged."""
    P = np.asarray(CORE.param_row("default", {"gx": 80.0, "gy": 0.0}), dtype=float)
    sigma = 0.7
    mon = Monitor(PACKAGE, {"A": rulec.Agent("default", {"gx": 80.0, "gy": 0.0})},
                  position_states=(0, 1), window=5, distance="aligned")  # fmt: skip
    mon.add_station("S")
    q = np.array([0.0, 0.0, 0.0, 18.0])
    worst = 0.0
    for k in range(12):
        samples = CORE.simulate(np.array([0]), q[None], P[None], CORE.SUBSTEPS)[0]
        path = samples[:, :2].copy()
        measured_state = q.copy()
        if k == 2:
            measured_state[:2] += 2.5 * sigma
        meas = rulec.Measurements(
            k, 2.0 * k, ["A"], np.array([[*measured_state[:2], q[2]]]), measured_state[None],
            path[None], sigma,
        )  # fmt: skip
        v = mon.period(meas, station="S")
        assert v.verdict_of("S", "A") != "misbehaving", k
        assert v.window_distance is not None
        worst = max(worst, float(v.window_distance[0]))
        q = samples[-1]
    assert worst > float(CORE.accuracy(P[None])[0])  # the box was needed


# --- the settings --------------------------------------------------------------------------------

SMALL = """ruleset w
period 1
accuracy 1
state x, y
input u
pose x, y heading 0
dynamics {
  der x = u
  der y = 0
}
mode A initial {
  u = 1
}
visibility { sensor range 10 }
"""


def test_window_and_distance_are_read_formatted_and_generated(tmp_path: Path) -> None:
    from rulec.pipeline import front_end_text
    from rulec.syntax.fmt import format_text

    plain = front_end_text(SMALL)
    assert plain.model is not None
    settings_ = (plain.model.window, plain.model.distance, plain.model.integration)
    assert settings_ == (1, "aligned", "reference")
    (tmp_path / "plain.rules").write_text(SMALL, encoding="utf-8")
    default = rulec.load_monitor(tmp_path / "plain.rules")
    core = default.core
    assert (core.WINDOW, core.DISTANCE, core.INTEGRATION) == (1, "aligned", "reference")
    assert Monitor(default).distance == "aligned"
    text = SMALL + "window 3\ndistance hausdorff\nintegration controlled\n"
    fe = front_end_text(text)
    assert fe.model is not None
    declared = (fe.model.window, fe.model.distance, fe.model.integration)
    assert declared == (3, "hausdorff", "controlled")
    assert format_text(text).text == text
    (tmp_path / "w.rules").write_text(text, encoding="utf-8")
    m = rulec.load_monitor(tmp_path / "w.rules")
    assert (m.core.WINDOW, m.core.DISTANCE, m.core.INTEGRATION) == (3, "hausdorff", "controlled")
    mon = Monitor(m, {"A": "default"})
    assert mon.window is not None and mon.window.size == 3 and mon.distance == "hausdorff"
    assert Monitor(m, window=1, distance="aligned").window is None


def test_a_package_generated_before_the_settings_keeps_its_verdicts(tmp_path: Path) -> None:
    """A core without WINDOW and DISTANCE (as generated before they existed, when every monitor
    compared paths by the Hausdorff distance) is read as window 1 and `hausdorff`, by the Monitor
    and by the scalar layer alike: a path three samples late along the predicted line is as far
    as the Hausdorff distance says, nearer than the same package generated now says."""
    from rulec.codegen import generate
    from rulec.codegen.loader import _import

    files = generate(front_end(PLANET).model, "rulesets/planet.rules")
    core = files["core.py"]
    for line in ("WINDOW = 1  #", 'DISTANCE = "aligned"  #'):
        (found,) = [x for x in core.splitlines() if x.startswith(line)]
        core = core.replace(found + "\n", "")
    assert core.count("substeps, DISTANCE\n") == 1
    files["core.py"] = core.replace("substeps, DISTANCE\n", "substeps\n")
    for name, body in files.items():
        (tmp_path / "legacy" / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "legacy" / name).write_text(body, encoding="utf-8")
    old = _import(tmp_path / "legacy", "rulec_monitor_legacy")
    assert not hasattr(old.core, "DISTANCE") and not hasattr(old.core, "WINDOW")
    mon = Monitor(old)
    assert (mon.window, mon.distance) == (None, "hausdorff")
    state = {"x": 0.0, "y": 0.0, "psi": 0.0, "v": 18.0}
    path = CORE.simulate(np.array([0]), np.array([[0.0, 0.0, 0.0, 18.0]]), CORE.param_row()[None],
                         20)[0, :, :2]  # fmt: skip
    late = path[np.clip(np.arange(21) - 3, 0, 20)]  # the same line, 3 samples late
    d_old = old.verify(["Goal"], state, late)["Goal"]
    d_new = PACKAGE.verify(["Goal"], state, late)["Goal"]
    assert d_old == pytest.approx(float(ver.hausdorff(path, late)))
    assert d_new == pytest.approx(float(ver.aligned(path, late)))
    assert d_old < d_new


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("window 2.5", "the window is 2.5; it is a whole number of periods, 1 … 20"),
        ("window 0", "the window is 0"),
        ("window 21", "the window is 21"),
        ("distance manhattan", "unknown distance `manhattan`; expected `aligned` or `hausdorff`"),
        ("window 2\nwindow 3", "a second `window` declaration"),
        ("distance aligned\ndistance aligned", "a second `distance` declaration"),
        ("param window = 3", "`window` is a reserved word"),
        (
            "integration euler",
            "unknown integration `euler`; expected `controlled` or `reference`",
        ),
        ("integration 4", "expected a name"),
        (
            "integration reference\nintegration controlled",
            "a second `integration` declaration",
        ),
        ("param integration = 3", "`integration` is a reserved word"),
    ],
)
def test_bad_settings_are_refused_with_a_clear_message(extra: str, message: str) -> None:
    from rulec.pipeline import front_end_text

    fe = front_end_text(SMALL + extra + "\n", "w.rules")
    found = [d for d in fe.diagnostics if d.severity == "error"]
    assert found, extra
    text = " ".join(d.message + " " + (d.hint or "") for d in found)
    assert message in text, text
    assert all(d.span.file == "w.rules" and d.span.line >= 15 for d in found)


def test_bad_monitor_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="window must be a whole number ≥ 1, not 0"):
        Monitor(PACKAGE, window=0)
    with pytest.raises(ValueError, match="unknown distance 'set'"):
        Monitor(PACKAGE, distance="set")


def test_the_aligned_distance_sees_timing_the_hausdorff_one_does_not() -> None:
    """Stop-and-go along the predicted line: close as a set, far at the same sample times."""
    t = np.linspace(0.0, 1.0, 21)
    predicted = np.stack([20.0 * t, 0 * t], axis=1)[None]
    measured = np.stack([20.0 * np.clip(2 * t - 1, 0, 1), 0 * t], axis=1)[None]  # waits, rushes
    assert float(ver.hausdorff_paths(predicted, measured)[0]) <= 1.0 + 1e-9
    assert float(ver.aligned_paths(predicted, measured)[0]) == pytest.approx(10.0)
    assert float(ver.aligned(predicted, measured)[0]) == pytest.approx(10.0)


def test_the_window_reusing_the_periods_predictions_concludes_as_integrating_them() -> None:
    """The window reuses the predictions of the period's candidates (their paths and end states,
    ``judge(..., ends=...)``) rather than integrating them again: the same verdicts, distances
    and hypotheses as a window given no end states (which integrates them), on a noisy swarm
    (kills a reuse that takes another candidate's row, or the path's first sample as its end)."""
    from rulec.sim.campaign import swarm
    from rulec.sim.comm import RangeLinks
    from rulec.sim.monitors import Monitors

    def run(reuse: bool) -> list[Any]:
        scenario = swarm(PLANET, MODEL, 40, 5)
        world = World(scenario, MODEL, PACKAGE)
        monitors = monitors_for(world, PACKAGE, False, False, window=3)
        if not reuse:
            plain = Monitors.verify

            def verify(cand: Any, noise: Any, positions: Any, paths: Any, ends: Any = None) -> Any:
                return plain(monitors, cand, noise, positions, paths)

            monitors.verify = verify  # type: ignore[method-assign]
        rng = np.random.default_rng(5)
        return [
            step_together(world, monitors, k, lambda xy: RangeLinks(xy, 1500.0), rng)[1]
            for k in range(5)
        ]

    got, want = run(True), run(False)
    hypotheses = 0
    for v, w in zip(got, want, strict=True):
        for name in ("verdict", "alone", "distances", "window", "window_distance", "hypotheses"):
            assert np.array_equal(getattr(v, name), getattr(w, name)), name
        hypotheses += int(np.sum(w.hypotheses))
    assert hypotheses > 0
