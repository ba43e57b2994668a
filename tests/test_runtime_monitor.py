"""The public Monitor (rulec.runtime.monitor): its documented example, bad input, ids that come
and go, a station, and the Monitor against a direct computation written apart from it."""

from __future__ import annotations

import ast
import itertools
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rulec
from rulec.runtime.monitor import Measurements, Monitor, Observations

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"
PLANET = ROOT / "rulesets" / "planet.rules"


def test_the_documented_example_prints_what_the_docs_say() -> None:
    text = (ROOT / "docs" / "MONITOR.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text, re.S)
    printed = re.search(r"prints\n\n```text\n(.*?)```", text, re.S)
    assert code is not None and printed is not None
    run = subprocess.run(
        [sys.executable, "-c", code.group(1)], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert run.stdout == printed.group(1)


OPTIONAL = {"zenoh_transport.py": {"zenoh"}, "keys.py": {"cryptography"}, "jit.py": {"numba"}}
"""Runtime modules that a client imports on purpose, with the optional dependency they bring
(the `zenoh` extra; numba, the `fast` extra, imported by jit.py on the first kernel's use); the
runtime's package and generated monitors never import them at import."""


def test_the_runtime_imports_only_numpy_the_standard_library_and_itself() -> None:
    for path in sorted((ROOT / "rulec" / "runtime").glob("*.py")):
        allowed = set(sys.stdlib_module_names) | {"numpy", "__future__"}
        allowed |= OPTIONAL.get(path.name, set())
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                ok = name.split(".")[0] in allowed or name.startswith("rulec.runtime")
                assert ok or name == "rulec.runtime", (path.name, name)


def test_the_runtime_package_and_a_monitor_do_not_bring_optional_dependencies() -> None:
    code = (
        "import sys, rulec.runtime, rulec.runtime.monitor, rulec.runtime.protocol, "
        "rulec.runtime.faults; "
        "print(sorted(m for m in ('zenoh', 'rulec.runtime.zenoh_transport', 'numba') "
        "if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]"


# --- a small two-aircraft situation ---------------------------------------------------------------


def two_aircraft(**kw: Any) -> Measurements:
    S = 20
    t = np.linspace(0.0, 1.0, S + 1)
    east = np.stack([20.0 * t, np.zeros(S + 1)], axis=1)
    fields: dict[str, Any] = {
        "k": 0,
        "t": 0.0,
        "ids": ["A1", "A2"],
        "pose": [[0.0, 0.0, 0.0], [500.0, 20.0, np.pi]],
        "state": {"x": [0.0, 500.0], "y": [0.0, 20.0]},
        "path": np.stack([east, [500.0, 20.0] - east]),
        "sigma": 0.5,
    }
    fields.update(kw)
    return Measurements(**fields)


@pytest.fixture
def mon() -> Monitor:
    m = rulec.monitor(EXAMPLE1)
    m.add("A1", "default", mode="Cruise")
    m.add("A2", "default", {"psi0": np.pi}, mode="Cruise")
    m.add_station("tower")
    return m


BAD_MEASUREMENTS = [
    ({"pose": [[0.0, 0.0, 0.0]]}, "Measurements.pose has shape (1, 3); expected (2, 3)"),
    ({"path": np.zeros((2, 1, 2))}, "Measurements.path has shape (2, 1, 2); expected (2, S + 1"),
    (
        {"pose": [[0.0, np.nan, 0.0], [500.0, 20.0, np.pi]]},
        "Measurements.pose: the values of 'A1' are not all finite (NaN or infinite)",
    ),
    ({"sigma": [0.5, -1.0]}, "Measurements.sigma of 'A2' is -1; a standard deviation is ≥ 0"),
    ({"sigma": [0.5, np.inf]}, "Measurements.sigma: the values of 'A2' are not all finite"),
    ({"ids": ["A1", "A1"]}, "Measurements.ids: id 'A1' appears twice"),
    ({"ids": ["A1", ""]}, "Measurements.ids: an id is a non-empty string, not ''"),
    ({"k": -1}, "the period number k is a whole number ≥ 0, not -1"),
    ({"t": float("nan")}, "Measurements.t is nan; it must be finite"),
    ({"state": np.zeros((2, 3))}, "Measurements.state has 3 columns; the ruleset has 2 states"),
    ({"state": {"x": [0.0, 1.0]}}, "Measurements.state: missing 'y'; the ruleset's states are"),
    ({"state": {"x": [0.0, 1.0], "y": [0, 1], "z": [0, 0]}}, "unknown state 'z'"),
    ({"state": {"x": [0.0, 1.0], "y": [0.0, np.nan]}}, "Measurements.state: the values of 'A2'"),
    ({"ids": ["A1", "B7"]}, "unknown id 'B7': register each agent with Monitor.add"),
    ({"ids": ["A1", "tower"]}, "'tower' is a station, not an agent to measure"),
]


@pytest.mark.parametrize(("change", "message"), BAD_MEASUREMENTS)
def test_bad_measurements_are_refused_with_a_clear_message(
    mon: Monitor, change: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValueError) as err:
        mon.period(two_aircraft(**change), links=[("A1", "A2")])
    assert message in str(err.value)
    assert mon.judged == 0 and mon.keys.size == 0  # nothing remembered from a refused period


BAD_REGISTRATIONS = [
    (("A3", "Glider"), "unknown agent type 'Glider'; expected one of 'default'"),
    (("A3", "default", {"speed": 1.0}), "unknown parameter 'speed'"),
    (("A3", "default", None, "Hover"), "unknown mode 'Hover'; expected one of 'Cruise'"),
    (("A1",), "id 'A1' is already registered"),
    (("",), "an id is a non-empty string"),
]


@pytest.mark.parametrize(("args", "message"), BAD_REGISTRATIONS)
def test_bad_registrations_are_refused(mon: Monitor, args: tuple[Any, ...], message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        mon.add(*args)


def test_bad_calls_are_refused(mon: Monitor) -> None:
    meas = two_aircraft()
    with pytest.raises(ValueError, match="observer 'A9' is not among the measured ids"):
        mon.observe(meas, observers=["A9"])
    with pytest.raises(ValueError, match="unknown station 'A1'; register it with add_station"):
        mon.observe(meas, station="A1")
    with pytest.raises(ValueError, match=re.escape("adjacency has shape (3, 3); expected (2, 2)")):
        mon.period(meas, links=np.zeros((3, 3), dtype=bool))
    cand = mon.candidates(mon.agree(mon.sense(mon.observe(meas))))
    with pytest.raises(ValueError, match="judge: measured paths have shape"):
        mon.judge(cand, measured=np.zeros((2, 5, 2)))
    with pytest.raises(ValueError, match="judge: paths have shape"):
        mon.judge(cand, paths=np.zeros((1, 21, 2)))
    obs = mon.observe(meas)
    with pytest.raises(ValueError, match="'A1' → 'A2' appears twice"):
        Observations(**{**_fields(obs), "observer": [0, 0], "target": [1, 1]})
    with pytest.raises(ValueError, match="'A1' observes itself"):
        Observations(**{**_fields(obs), "observer": [0, 1], "target": [0, 0]})
    with pytest.raises(ValueError, match=re.escape("target: an index is outside 0 … 1")):
        Observations(**{**_fields(obs), "target": [1, 2]})


def _fields(obs: Observations) -> dict[str, Any]:
    from dataclasses import fields

    return {f.name: getattr(obs, f.name) for f in fields(obs)}


# --- the Monitor against a direct computation, pair by pair --------------------------------------
#
# The oracle below is written apart from rulec.runtime.monitor: it loops over every ordered pair of
# ids, asks the generated core one pair at a time who measures whom, what is visible and which
# agents lie in which region, runs the consensus as the plain fixed point of its update rule, and
# takes the successors, distances and verdicts from the scalar layer (LANGUAGE.md §8). Without
# noise the Monitor must agree with it exactly, period after period, with ids that come and go.

PACKAGES = {"example1": rulec.load_monitor(EXAMPLE1), "planet": rulec.load_monitor(PLANET)}


class Oracle:
    """The monitors of §4.5–10, one pair at a time (σ = 0)."""

    def __init__(
        self,
        m: Any,
        agents: dict[str, tuple[str, dict[str, float], str | None]],
        station: str | None = None,
    ) -> None:
        self.m, self.core, self.station = m, m.core, station
        self.P = {i: self.core.param_row(t, p) for i, (t, p, _) in agents.items()}
        self.agents = agents
        self.start = {i: mode for i, (_, _, mode) in agents.items()}
        self.memory: dict[tuple[str, str], frozenset[str]] = {}
        self.first = True

    def measures(self, o: str, h: str, pose: dict[str, Any]) -> bool:
        core, P = self.core, self.P
        if core.VISIBILITY == "table":
            rel = _body(pose[h], pose[o][:2])
            return bool(core.in_regions(rel[None], P[h][None]).any())
        return bool(core.measurable(pose[o], P[o], pose[h], P[h], pose[h][None, :2])[0])

    def own(self, o: str, h: str, pose: dict[str, Any]) -> tuple[Any, Any]:
        """(x, V) of observer o about target h: the agents it measures inside h's regions (a
        station: every agent, every region visible)."""
        core, P = self.core, self.P
        x = np.zeros(len(core.REGIONS), dtype=bool)
        if o == self.station:
            V = np.ones(len(core.REGIONS), dtype=bool)
        else:
            V = np.asarray(core.visibility(pose[h], P[h], pose[o], P[o], 0.0), dtype=bool)
        for a in pose:
            seen = a == o or o == self.station
            if not seen:
                seen = bool(core.measurable(pose[o], P[o], pose[h], P[h], pose[a][None, :2])[0])
            if a != h and seen:
                x |= np.asarray(core.in_regions(_body(pose[h], pose[a][:2]), P[h]), dtype=bool)
        return x, V

    def period(
        self, pose: dict[str, Any], state: dict[str, Any], path: dict[str, Any], links: set[Any]
    ) -> dict[tuple[str, str], dict[str, Any]]:
        m, core = self.m, self.core
        ids = list(pose)
        if self.station is None:
            pairs = [(o, h) for h in ids for o in ids if o != h and self.measures(o, h, pose)]
        else:
            pairs = [(self.station, h) for h in ids]
        own = {p: self.own(*p, pose) for p in pairs}
        agreed = {}
        for h in ids:
            group = [o for o, t in pairs if t == h]
            x = {o: own[(o, h)][0].copy() for o in group}
            w = {o: own[(o, h)][1].copy() for o in group}
            V = {o: own[(o, h)][1] for o in group}
            for _ in range(len(group) + 1):  # to the fixed point of the update (eq. 8)
                nx = {o: x[o] | ~V[o] & _any([x[k] for k in group if frozenset((o, k)) in links])
                      for o in group}  # fmt: skip
                w = {o: w[o] | _any([w[k] for k in group if frozenset((o, k)) in links])
                     for o in group}  # fmt: skip
                x = nx
            for o in group:
                agreed[(o, h)] = (x[o], w[o] | x[o])
        out, memory = {}, {}
        for o, h in pairs:
            everything = frozenset(core.MODES)
            start = everything if self.start[h] is None else frozenset([self.start[h]])
            prev = self.memory.get((o, h), start if self.first else everything)
            q = dict(zip(core.STATES, state[h], strict=True))
            ax, ak = agreed[(o, h)]
            team = {r: (bool(ax[j]) if ak[j] else None) for j, r in enumerate(core.REGIONS)}
            x, V = own[(o, h)]
            alone = {r: (bool(x[j]) if V[j] or x[j] else None) for j, r in enumerate(core.REGIONS)}
            kind = {"agent": self.agents[h][0], "params": self.agents[h][1]}
            succ = m.successors(sorted(prev), team, q, **kind)
            dist = m.verify(sorted(succ), q, path[h], **kind)
            acc = float(core.accuracy(self.P[h][None])[0])
            within = frozenset(k for k, d in dist.items() if d <= acc)
            memory[(o, h)] = within or everything
            out[(o, h)] = {
                "verdict": m.verdict(sorted(prev), team, q, path[h], **kind),
                "alone": m.verdict(sorted(prev), alone, q, path[h], **kind),
                "candidates": frozenset(succ),
                "distances": dist,
                "agreed": team,
            }
        self.memory, self.first = memory, False
        return out


def _any(values: list[Any]) -> Any:
    return np.any(values, axis=0) if values else False


def _body(pose: Any, xy: Any) -> Any:
    d = np.asarray(xy, dtype=float) - pose[:2]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def random_team(name: str, rng: np.random.Generator, n: int) -> dict[str, Any]:
    """n agents of the ruleset's types within the regions' reach of one another."""
    core = PACKAGES[name].core
    agents = {}
    for i in range(n):
        kind = str(rng.choice(core.AGENT_TYPES))
        params = {"psi0": float(rng.uniform(-np.pi, np.pi))} if name == "example1" else {}
        mode = None if rng.random() < 0.5 else str(rng.choice(core.MODES))
        agents[f"V{i}"] = (kind, params, mode)
    return agents


def random_states(name: str, rng: np.random.Generator, ids: list[str]) -> Any:
    xy = rng.uniform(-450, 450, (len(ids), 2))
    if name == "example1":
        return xy
    return np.column_stack(
        [xy, rng.uniform(-np.pi, np.pi, len(ids)), rng.uniform(14, 24, len(ids))]
    )


def motion(m: Any, P: Any, state: Any, rng: np.random.Generator) -> tuple[Any, Any, Any]:
    """Each agent in a random mode over one period, some pushed off their path: (the modes of
    the pose at t_k, paths (N, S + 1, 2), states at t_k+1)."""
    core, n = m.core, state.shape[0]
    mode = rng.integers(0, len(core.MODES), n)
    samples = core.simulate(mode, state, P, core.SUBSTEPS)
    paths = np.asarray(core.positions(mode[:, None], samples, P[:, None, :]), dtype=float)
    push = rng.random(n) < 0.25
    paths[push] += rng.uniform(-15, 15, (int(push.sum()), 1, 2))
    return mode, paths, samples[:, -1]


@pytest.mark.parametrize("name", ["example1", "planet"])
@pytest.mark.parametrize("seed", range(6))
def test_monitor_equals_the_pair_by_pair_oracle(name: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    m = PACKAGES[name]
    agents = random_team(name, rng, int(rng.integers(3, 7)))
    ids = list(agents)
    # The oracle verifies each period alone (tests/test_runtime_window.py checks windows).
    team = {i: rulec.Agent(*a) for i, a in agents.items()}
    mon = Monitor(m, team, keep_predictions=False, window=1)
    oracle = Oracle(m, agents)
    tower = Monitor(m, team, window=1)
    tower.add_station("tower")
    everything = Oracle(m, agents, "tower")
    P = np.stack([oracle.P[i] for i in ids])
    state = random_states(name, rng, ids)
    prev_mode = rng.integers(0, len(m.core.MODES), len(ids))
    for k in range(4):
        present = [i for i in ids if rng.random() < 0.8] or ids[:2]
        at = [ids.index(i) for i in present]
        pose = np.asarray(m.core.pose_in_mode(prev_mode, state, P), dtype=float)
        prev_mode, path, nxt = motion(m, P, state, rng)
        links = {frozenset(p) for p in itertools.pairwise(present) if rng.random() < 0.7}
        meas = Measurements(k, k * 1.0, present, pose[at], state[at], path[at], 0.0)
        seen = [{i: a[j] for i, j in zip(present, at, strict=True)} for a in (pose, state, path)]
        got = mon.period(meas, links=[tuple(sorted(p)) for p in links])
        same(mon, got, oracle, oracle.period(*seen, links), k)
        got = tower.period(meas, observers=[], station="tower")
        same(tower, got, everything, everything.period(*seen, set()), k)
        state = nxt


def same(mon: Monitor, got: Any, oracle: Oracle, want: dict[Any, Any], k: int) -> None:
    """The Monitor's verdicts of period k are the oracle's, pair by pair."""
    ids, modes = got.ids, mon.core.MODES
    rows = {
        (ids[o], ids[h]): r for r, (o, h) in enumerate(zip(got.observer, got.target, strict=True))
    }
    assert set(rows) == set(want), k
    records = mon.records(got)
    for pair, w in want.items():
        r = rows[pair]
        assert got.verdict_of(*pair) == w["verdict"], (k, pair)
        assert records[r]["verdict_alone"] == w["alone"], (k, pair)
        assert {modes[j] for j in np.flatnonzero(got.candidates[r])} == w["candidates"]
        assert records[r]["agreed"] == w["agreed"], (k, pair)
        for mode, d in w["distances"].items():
            assert got.distances[r, modes.index(mode)] == d, (k, pair, mode)
        assert mon.remembered(*pair) == oracle.memory[pair]


# --- noise: per-measurement σ, never a false 1, exact where it says -------------------------------


def crowd(name: str, rng: np.random.Generator) -> tuple[Any, Any, Any]:
    """An observer at the origin, a target it sees wholly or partly, and agents straddling the
    observer's footprint edge and the target's region boundaries: (true states, poses, P)."""
    core = PACKAGES[name].core
    n = int(rng.integers(4, 9))
    # Half the time the target's outer region touches the observer's footprint from inside
    # (planet: 500 m regions, a 900 m sensor), with agents along the edge where they touch.
    touch = rng.random() < 0.5
    r_t = 400.0 - rng.uniform(0, 6) if touch else rng.uniform(0, 420)
    target = r_t * np.array([np.cos(b := rng.uniform(-np.pi, np.pi)), np.sin(b)])
    edge_r = 900.0 if name == "planet" else 600.0
    ring = b + rng.normal(0, 0.01, n) if touch else rng.uniform(-np.pi, np.pi, n)
    at_edge = edge_r + rng.uniform(-5, 5, n)
    near_region = rng.choice([300.0, 500.0] if name == "planet" else [300.0, 600.0], n)
    near_region = near_region + rng.uniform(-5, 5, n)
    others = np.where(
        (rng.random(n) < 0.5)[:, None],
        at_edge[:, None] * np.stack([np.cos(ring), np.sin(ring)], axis=1),
        target + near_region[:, None] * np.stack([np.cos(ring), np.sin(ring)], axis=1),
    )
    xy = np.concatenate([[[0.0, 0.0]], [target], others])
    N = xy.shape[0]
    if name == "planet":
        kinds = rng.choice(core.AGENT_TYPES, N)
        P = np.stack([core.param_row(str(k)) for k in kinds])
        Q = np.column_stack([xy, rng.uniform(-np.pi, np.pi, N), np.full(N, 18.0)])
    else:
        P = np.stack([core.param_row("default", {"psi0": float(a)}) for a in rng.uniform(-3, 3, N)])
        Q = xy
    mode = rng.integers(0, len(core.MODES), N)
    return Q, np.asarray(core.pose_in_mode(mode, Q, P), dtype=float), P


@pytest.mark.parametrize("name", ["example1", "planet"])
@pytest.mark.parametrize("seed", range(25))
def test_lower_approximation_under_per_measurement_noise_is_sound(name: str, seed: int) -> None:
    """Each agent measured with its own σ (0 to 1.5 m), its error within 3σ per axis: no observer
    (every agent, with its footprint, and a station) claims a sub-event that is not there, and
    where it says a sub-event is exact it is right — also for an agent measured just outside a
    footprint that truly holds it, and with the observers' own positions in error."""
    rng = np.random.default_rng(seed)
    m = PACKAGES[name]
    core = m.core
    Q, pose, P = crowd(name, rng)
    N = Q.shape[0]
    ids = [f"U{i}" for i in range(N)]
    mon = Monitor(m, keep_predictions=False)
    for i in range(N):
        mon._register(ids[i], P[i], np.ones(len(core.MODES), dtype=bool), False)
    mon.add_station("radar")
    sigma = rng.choice([0.0, 0.3, 1.5], N)
    err = np.clip(rng.normal(0, 1, (N, 2)), -3, 3) * sigma[:, None]
    seen_pose = pose.copy()
    seen_pose[:, :2] += err
    path = np.repeat(seen_pose[:, None, :2], core.SUBSTEPS + 1, axis=1)
    meas = Measurements(0, 0.0, ids, seen_pose, Q + np.pad(err, ((0, 0), (0, Q.shape[1] - 2))),
                        path, sigma)  # fmt: skip
    truth = np.stack([
        core.subevents(pose[h : h + 1], np.delete(pose[:, :2], h, 0)[None],
                       np.ones((1, N - 1), bool), P[h : h + 1])[0]
        for h in range(N)
    ])  # fmt: skip
    kn = mon.sense(mon.observe(meas, station="radar"))
    tgt = np.asarray(kn.observations.target)
    assert kn.x.shape[0] > N  # the vehicles observe too, not only the station
    assert not (kn.x & ~truth[tgt]).any(), "a false 1"
    assert (kn.x[kn.exact] == truth[tgt][kn.exact]).all(), "declared exact, but wrong"
    station = np.asarray(kn.observations.observer) == N
    if not sigma.any():
        assert (kn.exact[station]).all() and (kn.x[station] == truth[tgt[station]]).all()
    # Each observer's own sensing, as a simulator has it: it measures what its footprint truly
    # holds (nothing else is listed), from where it is measured to be (its own σ).
    obs, tgt, row, other = [], [], [], []
    for h in range(N):
        for o in range(N):
            if o == h or not core.measurable(pose[o], P[o], pose[h], P[h], pose[h][None, :2])[0]:
                continue
            for a in range(N):
                inside = core.measurable(pose[o], P[o], pose[h], P[h], pose[a][None, :2])[0]
                if a != h and (a == o or inside):
                    row.append(len(obs))
                    other.append(a)
            obs.append(o)
            tgt.append(h)
    own = Observations(0, 0.0, ids, obs, tgt, seen_pose[tgt], meas.state[tgt], sigma[tgt],
                       seen_pose[obs], row, seen_pose[other, :2], sigma[other],
                       observer_sigma=sigma[obs])  # fmt: skip
    kn = mon.sense(own)
    h = np.asarray(kn.observations.target)
    assert not (kn.x & ~truth[h]).any(), "a false 1"
    assert (kn.x[kn.exact] == truth[h][kn.exact]).all(), "declared exact, but wrong"


def test_an_observers_own_position_error_widens_its_visibility_margin() -> None:
    """A planet UAV (900 m sensor) 402 m behind a target whose 500 m ring reaches 902 m: the ring
    is not wholly in its footprint. Measured 4 m closer than it is (σ = 1.5 m), it would think
    it is, and would miss the agent at 901 m in the ring; its own σ keeps V = 0."""
    m = PACKAGES["planet"]
    mon = Monitor(m, {"O": "default", "T": "default", "A": "default"})
    ring = m.core.REGIONS.index("RING_F")
    state = [[402.0, 0.0, 0.0, 18.0], [0.0] * 4]
    pose = [[402.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    # O observes T; it measures itself (4 m off), and A at (901, 0) is outside its footprint.
    obs = Observations(0, 0.0, ["O", "T", "A"], [0], [1], pose[:1], state[:1], [0.0],
                       [[4.0, 0.0, 0.0]], [0], [[4.0, 0.0]], [1.5],
                       observer_sigma=[1.5])  # fmt: skip
    kn = mon.sense(obs)
    assert not kn.visible[0, ring] and not kn.exact[0, ring]
    exact = mon.sense(replace(obs, observer_sigma=[0.0]))  # as if it knew itself exactly
    assert exact.visible[0, ring] and exact.exact[0, ring] and not exact.x[0, ring]


def test_a_pair_not_measured_is_forgotten_and_starts_again_from_every_mode(mon: Monitor) -> None:
    links = [("A1", "A2")]
    first = mon.period(two_aircraft(), links=links)
    assert first.candidates.sum(axis=1).tolist() == [2, 2]  # the successors of Cruise
    assert mon.remembered("A1", "A2") == frozenset({"Cruise"})
    alone = two_aircraft(k=1, ids=["A1"], pose=[[0.0, 0.0, 0.0]], state=[[0.0, 0.0]],
                         path=two_aircraft().path[:1])  # fmt: skip
    assert mon.period(alone, links=links).observer.size == 0  # A2 is gone: nobody is measured
    assert mon.remembered("A1", "A2") is None and mon.remembered("A2", "A1") is None
    back = mon.period(two_aircraft(k=2, t=2.0), links=links)
    assert back.candidates.sum(axis=1).tolist() == [3, 2]  # the successors of every mode
    assert mon.remembered("A1", "A2") == frozenset({"Cruise"})


def test_the_order_of_ids_changes_nothing() -> None:
    rng = np.random.default_rng(11)
    m = PACKAGES["planet"]
    agents = random_team("planet", rng, 6)
    ids = list(agents)
    P = np.stack([m.core.param_row(t, p) for t, p, _ in agents.values()])
    state = random_states("planet", rng, ids)
    pose = np.asarray(m.core.pose_in_mode(np.zeros(6, dtype=np.int64), state, P), dtype=float)
    _, path, _ = motion(m, P, state, rng)
    sigma = rng.uniform(0, 0.5, 6)
    out = []
    for order in (np.arange(6), rng.permutation(6)):
        mon = rulec.monitor(PLANET, {i: rulec.Agent(*agents[i]) for i in ids})
        meas = Measurements(0, 0.0, [ids[i] for i in order], pose[order], state[order],
                            path[order], sigma[order])  # fmt: skip
        links = [(a, b) for a in ids for b in ids if a < b]
        out.append({(r["observer"], r["target"]): r for r in mon.records(mon.period(meas, links))})
    assert out[0] == out[1] and len(out[0]) > 6


def test_observations_given_in_order_or_shuffled_are_the_same() -> None:
    """Observations sort their rows by target then observer and the seen entries by pair
    (stably); rows and entries given in that order already are copied, not gathered: the same
    columns as from the rows shuffled, read-only, the caller's arrays left writable; rows in
    order with their entries not are sorted still. Mutants killed: the shortcut taken without
    looking at the entries' order, or on rows sorted by observer then target."""
    rng = np.random.default_rng(5)
    n, e = 7, 30
    pairs = [(o, t) for t in range(n) for o in range(n) if o != t and rng.random() < 0.6]
    obs, tgt = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    b = obs.size
    ids = tuple(f"a{i}" for i in range(n))
    pose, state, own = rng.normal(size=(b, 3)), rng.normal(size=(b, 4)), rng.normal(size=(b, 3))
    sigma, pair = rng.uniform(0, 1, b), np.sort(rng.integers(0, b, e))
    seen_pose, seen_sigma, outside = (
        rng.normal(size=(e, 2)),
        rng.uniform(0, 1, e),
        rng.random(e) < 0.3,
    )

    def make(order: Any, entries: Any = None) -> Observations:
        """The rows in ``order``, the entries in ``entries`` (default: by their rows, stably)."""
        rank = np.empty(b, dtype=np.int64)
        rank[order] = np.arange(b)
        if entries is None:
            entries = np.argsort(rank[pair], kind="stable")
        return Observations(0, 0.0, ids, obs[order], tgt[order], pose[order], state[order],
                            sigma[order], own[order], rank[pair][entries], seen_pose[entries],
                            seen_sigma[entries], seen_outside=outside[entries])  # fmt: skip

    given = make(np.arange(b))
    names = ("observer", "target", "pose", "state", "sigma", "observer_pose", "seen_pair")
    names += ("seen_pose", "seen_sigma", "seen_outside")
    for other in (make(rng.permutation(b)), make(np.lexsort((tgt, obs)))):
        for name in names:
            assert np.array_equal(getattr(given, name), getattr(other, name)), name
            assert not getattr(given, name).flags.writeable
    assert own.flags.writeable and outside.flags.writeable
    shuffled = rng.permutation(e)
    mixed = make(np.arange(b), shuffled)
    by = np.argsort(pair[shuffled], kind="stable")
    assert np.array_equal(mixed.seen_pair, pair[shuffled][by])
    assert np.array_equal(mixed.seen_pose, seen_pose[shuffled][by])


def test_observations_in_order_share_no_memory_with_the_callers_arrays() -> None:
    """Rows and entries given in order are kept as the checks made them where those are new
    arrays, and copied otherwise: no column shares memory with an array the caller holds (the
    caller may change its arrays afterwards). Mutant killed: ``observer_pose`` or
    ``seen_outside`` (taken as given by the checks) among the columns kept."""
    rng = np.random.default_rng(8)
    b, e = 5, 9
    ids = tuple(f"a{i}" for i in range(b + 1))
    given: dict[str, Any] = {
        "observer": np.zeros(b, dtype=np.int64),
        "target": np.arange(1, b + 1),
        "pose": rng.normal(size=(b, 3)),
        "state": rng.normal(size=(b, 4)),
        "sigma": rng.uniform(0, 1, b),
        "observer_pose": rng.normal(size=(b, 3)),
        "seen_pair": np.sort(rng.integers(0, b, e)),
        "seen_pose": rng.normal(size=(e, 2)),
        "seen_sigma": rng.uniform(0, 1, e),
        "path": rng.normal(size=(b, 3, 2)),
        "wholly": np.zeros(b, dtype=bool),
        "observer_sigma": rng.uniform(0, 1, b),
        "seen_outside": rng.random(e) < 0.5,
    }
    made = Observations(0, 0.0, ids, **given)
    for name, value in given.items():
        assert not np.shares_memory(getattr(made, name), value), name
        assert np.array_equal(getattr(made, name), value), name


@pytest.mark.parametrize("enabled", [True, False])
def test_the_rounds_leave_the_garbage_collector_as_they_found_it(enabled: bool) -> None:
    """The collector is paused while the rounds are made, and left on or off as it was (also when
    making them fails). Mutant killed: ``gc.enable()`` whatever the state before."""
    import gc

    from rulec.runtime.monitor import _collector_paused

    was = gc.isenabled()
    try:
        (gc.enable if enabled else gc.disable)()
        with _collector_paused():
            assert not gc.isenabled()
        assert gc.isenabled() == enabled
        with pytest.raises(KeyError), _collector_paused():
            raise KeyError
        assert gc.isenabled() == enabled
    finally:
        (gc.enable if was else gc.disable)()
