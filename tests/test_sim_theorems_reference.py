"""Theorems 1 and 2 of the paper against a centralised monitor written here, on real geometry.

Teams are drawn by hypothesis as positions, headings, speeds and goals of aircraft around a target
(example1 and planet), with the modes they were in and whether each flies the rules or deviates;
the observers of the target talk over a path, a ring or a random connected graph of diameter ≥ 2.
`rulec.Monitor` judges every measured pair, once with the consensus's fixed point computed at once
and once round by round over the in-process transport (the per-robot protocol).

The reference below shares no code with the monitors. It reads the ruleset's Model (regions,
events, rules, decoders, dynamics, visibility) and runs it in plain Python, one agent at a time:
region membership and the farthest point of a sector from a sensor in closed form, the true
sub-events (every agent's position, the union of what the whole team could see), each observer's
visibility and own lower approximation, the consensus's fixed point per connected component of
the observers, δ over every completion of the unknown sub-events, its own RK4 over the period
(the measured path is flown with a step four times finer), its own distance (the ruleset's:
time-aligned by default, as the shipped rulesets are, or Hausdorff) and the verdict. Draws whose
outcome a rounding error could decide (a point within 1e-6 of a region's boundary, a distance
within 1e-6 of the accuracy) are discarded.

Mutants, each put in the library by hand, these tests run, and the mutant taken out again (the
consensus at once is rulec/runtime/consensus.py, round by round rulec/runtime/protocol.py):

- A consensus that ignores coverage and knows only its 1s (known = x), at once or round by
  round, fails both tests: under full coverage the team leaves its true 0s unknown and says
  `uncertain` where the centralised monitor is sure.
- A consensus that treats every 0 as exact (known everywhere), at once or round by round, fails
  both: an observer whose component has no seer of a region calls it empty when an agent it
  does not measure is there (in the Theorem 2 test, about targets other than the main one).
- A coverage that stops after one hop (w flooded for one round only), at once or round by round,
  fails test_theorem_2_every_observer_decides_as_the_centralised_monitor, and
  test_theorem_1_no_observer_is_ever_wrong in most runs: an observer two hops from the only
  seer of an empty region is left unsure of it.
- Visibility treated as all-true (every column of V set in logical_consensus, or the Monitor's
  V all ones) fails both: an observer keeps its own 0 for a region it cannot see.
- The V gate taken out of the update (x⁺ = x ∨ OR of the neighbours where V holds too, at once
  or in either of the protocol's joins) passes both, and every other test of the theorems: with
  lower approximations as inputs a seer's neighbours never hold a 1 it lacks, so the fixed point
  is the same. test_a_seer_keeps_its_own_value_whatever_its_neighbours_send, in
  test_runtime_consensus.py and test_runtime_protocol.py, kills it with inputs that break that
  contract.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache
from itertools import pairwise, product
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, target
from hypothesis import strategies as st

import rulec
from rulec import expr as ex
from rulec.model import Model, ir
from rulec.monitoring import monitor_options
from rulec.runtime.links import MatrixLinks
from rulec.runtime.protocol import InProcessTransport

ROOT = Path(__file__).resolve().parent.parent
NAMES = ("example1", "planet")
TOL = 1e-6  # metres, degrees: closer to a boundary than this, rounding may decide; not drawn
FINE = 4  # RK4 steps of the flown path per step of the predicted one
COOPERATIVE, UNCERTAIN, MISBEHAVING = "cooperative", "uncertain", "misbehaving"


# --- the ruleset run in plain Python --------------------------------------------------------


def _wrap(a: float) -> float:
    """An angle → the same angle in (-π, π]."""
    return a - 2 * math.pi * math.ceil((a - math.pi) / (2 * math.pi))


def _clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


CALLS = {"sin": "math.sin", "cos": "math.cos", "tan": "math.tan", "atan2": "math.atan2",
         "sqrt": "math.sqrt", "abs": "abs", "min": "min", "max": "max", "clip": "_clip",
         "hypot": "math.hypot", "floor": "math.floor", "wrap": "_wrap"}  # fmt: skip
ARGS = {"param": "P", "state": "Q", "input": "U", "region": "S"}


@dataclass
class Sector:
    """An annular sector r0 ≤ r < r1, bearing in [b0, b1) degrees (may wrap)."""

    r0: float
    r1: float
    b0: float
    b1: float

    def full(self) -> bool:
        return self.b1 - self.b0 >= 360.0

    def in_bearing(self, b: float) -> bool:
        return self.full() or (b - self.b0) % 360.0 < (self.b1 - self.b0) % 360.0


class Rules:
    """A ruleset's Model as Python functions of (P, Q, U, S): dicts of params, states, inputs
    and sub-events by name. Lets and events are written out where they are read."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.modes = model.mode_names
        self.regions = model.region_names
        self.states = model.state_names
        self.guards = [(r.sources, r.target, self.compile(r.guard)) for r in model.rules]
        self.laws = {m: {u: self.compile(e) for u, e in mode.decoder.items()}
                     for m, mode in model.modes.items()}  # fmt: skip
        self.rates = [self.compile(model.dynamics[s]) for s in self.states]
        self.pose = [self.compile(e) for e in (model.pose.x, model.pose.y, model.pose.heading)]
        self.period = self.compile(model.period)
        self.accuracy = self.compile(model.accuracy)
        vis = model.visibility
        self.table = dict(vis.rows) if isinstance(vis, ir.TableVisibility) else None
        self.sensor = self.compile(vis.range) if self.table is None else None  # type: ignore[union-attr]

    def source(self, e: ex.Expr) -> str:
        """An expression → Python source over P, Q, U, S."""
        s = self.source
        if isinstance(e, ex.Num):
            return repr(float(e.value))
        if isinstance(e, ex.Bool):
            return repr(bool(e.value))
        if isinstance(e, ex.Ref):
            if e.kind in ARGS:
                return f"{ARGS[e.kind]}[{e.name!r}]"
            if e.kind == "let":
                return f"({s(self.model.lets[e.name].expr)})"
            if e.kind == "event":
                return f"({s(self.model.events[e.name].expr)})"
            if e.kind == "constant":
                return repr(ex.CONSTANTS[e.name])
        if isinstance(e, ex.Call):
            return f"{CALLS[e.fn]}({', '.join(s(a) for a in e.args)})"
        if isinstance(e, ex.Neg):
            return f"(-{s(e.arg)})"
        if isinstance(e, ex.Arith):
            return f"({s(e.left)} {'**' if e.op == '^' else e.op} {s(e.right)})"
        if isinstance(e, ex.Compare):
            parts = [s(e.operands[0])]
            for op, operand in zip(e.ops, e.operands[1:], strict=True):
                parts += [op, s(operand)]
            return f"({' '.join(parts)})"
        if isinstance(e, ex.Not):
            return f"(not {s(e.arg)})"
        if isinstance(e, ex.And):
            return f"({s(e.left)} and {s(e.right)})"
        if isinstance(e, ex.Or):
            return f"({s(e.left)} or {s(e.right)})"
        if isinstance(e, ex.Implies):
            return f"((not {s(e.left)}) or {s(e.right)})"
        if isinstance(e, ex.Cond):
            return f"({s(e.then)} if {s(e.test)} else {s(e.orelse)})"
        raise TypeError(f"the reference does not read {type(e).__name__}")

    def compile(self, e: ex.Expr) -> Callable[..., Any]:
        env = {"math": math, "_clip": _clip, "_wrap": _wrap}
        fn: Callable[..., Any] = eval(f"lambda P, Q={{}}, U={{}}, S={{}}: {self.source(e)}", env)
        return fn

    def params(self, agent: str, overrides: dict[str, float]) -> dict[str, float]:
        """An agent type and overrides → every parameter, in dependency order."""
        kind = self.model.agents[agent]
        P: dict[str, float] = {}
        for name, p in self.model.params.items():
            given_ = overrides.get(name, kind.overrides.get(name))
            P[name] = float(self.compile(p.expr)(P) if given_ is None else given_)
        return P

    def sectors(self, P: dict[str, float]) -> list[Sector]:
        out = []
        for region in self.model.regions.values():
            shape = region.shape
            assert isinstance(shape, ir.Sector), "example1 and planet use sectors"
            r0, r1, b0, b1 = (self.compile(e)(P) for e in (shape.r0, shape.r1, shape.b0, shape.b1))
            out.append(Sector(r0, r1, b0, b1))
        return out

    def delta(self, mode: str, S: dict[str, bool], Q: dict[str, float], P: dict[str, float]) -> str:
        """The mode chosen from ``mode``: the target of the enabled rules, else ``mode``."""
        targets = {t for sources, t, g in self.guards if mode in sources and g(P, Q, {}, S)}
        assert len(targets) <= 1, "the checker proves the rules out of a mode exclusive"
        return targets.pop() if targets else mode

    def inputs(self, mode: str, Q: dict[str, float], P: dict[str, float]) -> dict[str, float]:
        return {u: law(P, Q) for u, law in self.laws[mode].items()}

    def where(self, mode: str, q: Sequence[float], P: dict[str, float]) -> tuple[float, ...]:
        """The pose (x, y, heading) of state q flying ``mode``."""
        Q = dict(zip(self.states, q, strict=True))
        U = self.inputs(mode, Q, P)
        return tuple(float(f(P, Q, U)) for f in self.pose)

    def flight(self, mode: str, q0: Sequence[float], P: dict[str, float], samples: int,
               fine: int = 1) -> np.ndarray:  # fmt: skip
        """Positions (samples + 1, 2) at t_k + iT/samples, flying ``mode`` from q0 with RK4 of
        step T / (samples · fine), the decoder's law evaluated at every stage."""
        h = self.period(P) / (samples * fine)

        def rate(q: list[float]) -> list[float]:
            Q = dict(zip(self.states, q, strict=True))
            U = self.inputs(mode, Q, P)
            return [float(f(P, Q, U)) for f in self.rates]

        q = [float(v) for v in q0]
        out = [self.where(mode, q, P)[:2]]
        for _ in range(samples):
            for _ in range(fine):
                k1 = rate(q)
                k2 = rate([a + h / 2 * b for a, b in zip(q, k1, strict=True)])
                k3 = rate([a + h / 2 * b for a, b in zip(q, k2, strict=True)])
                k4 = rate([a + h * b for a, b in zip(q, k3, strict=True)])
                q = [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
                     for a, b1, b2, b3, b4 in zip(q, k1, k2, k3, k4, strict=True)]  # fmt: skip
            out.append(self.where(mode, q, P)[:2])
        return np.array(out)


RULES = {name: Rules(rulec.load(ROOT / "rulesets" / f"{name}.rules")) for name in NAMES}


def hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Point samples (N, 2), (M, 2) → their Hausdorff distance."""
    d = [[math.dist(p, q) for q in b] for p in a]
    return max(max(min(row) for row in d), max(min(col) for col in zip(*d, strict=True)))


def aligned(a: np.ndarray, b: np.ndarray) -> float:
    """Point samples (N, 2) taken at the same N times, twice → the largest distance of a time."""
    return max(math.dist(p, q) for p, q in zip(a, b, strict=True))


DISTANCES = {"aligned": aligned, "hausdorff": hausdorff}  # by the ruleset's `distance`


# --- geometry ---------------------------------------------------------------------------------


class Ambiguous(Exception):
    """A draw that rounding could decide: within TOL of a boundary."""


def body(pose: Sequence[float], p: Sequence[float]) -> tuple[float, float]:
    """World point p → (ahead, left) in the frame of pose (x, y, heading)."""
    dx, dy = p[0] - pose[0], p[1] - pose[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return dx * c + dy * s, dy * c - dx * s


def inside(sec: Sector, rel: tuple[float, float]) -> bool:
    """A point in the body frame is in the sector; Ambiguous if within TOL of its boundary."""
    r = math.hypot(*rel)
    b = math.degrees(math.atan2(rel[1], rel[0])) % 360.0
    edges = [abs(r - sec.r1)] + ([abs(r - sec.r0)] if sec.r0 > 0 else [])
    if not sec.full():
        for edge in (sec.b0, sec.b1):
            gap = abs((b - edge + 180.0) % 360.0 - 180.0)
            edges.append(r * math.radians(min(gap, 90.0)))
    if min(edges) < TOL:
        raise Ambiguous
    return sec.r0 <= r < sec.r1 and sec.in_bearing(b)


def farthest(sec: Sector, o: tuple[float, float]) -> float:
    """The largest distance from o (body frame) to the closed sector: on one of its arcs, at an
    end or opposite o (the distance along a radius is convex, along an arc unimodal)."""
    away = math.degrees(math.atan2(-o[1], -o[0])) % 360.0
    angles = [] if sec.full() else [sec.b0, sec.b1]
    if sec.in_bearing(away):
        angles.append(away)
    points = [(r * math.cos(math.radians(t)), r * math.sin(math.radians(t)))
              for r in (sec.r0, sec.r1) for t in angles]  # fmt: skip
    return max(math.dist(p, o) for p in points)


def closer(d: float, limit: float) -> bool:
    """d ≤ limit; Ambiguous if they are within TOL."""
    if abs(d - limit) < TOL:
        raise Ambiguous
    return d <= limit


# --- a team, and what the reference makes of it ------------------------------------------------


@dataclass
class Team:
    """Agents 0 … N-1: agent 0 is the main target, then its observers, then intruders that
    observe nobody. Per agent its type, parameter overrides, state, previous mode, whether the
    monitors know it, and the mode it flies; ``links`` among everyone."""

    name: str
    types: list[str]
    overrides: list[dict[str, float]]
    states: list[list[float]]
    previous: list[str]
    known_start: list[bool]
    deviate: list[int | None]  # None: flies the rules; else the offset of its mode from theirs
    observers: list[int]
    links: np.ndarray
    graph: str

    @property
    def n(self) -> int:
        return len(self.types)


@dataclass
class Reference:
    """The reference's view of a team, per agent and per (observer, target) pair."""

    P: list[dict[str, float]] = field(default_factory=list)
    pose: list[tuple[float, ...]] = field(default_factory=list)
    truth: list[list[bool]] = field(default_factory=list)  # s_h
    chosen: list[str] = field(default_factory=list)  # δ's choice from the previous mode
    flown: list[str] = field(default_factory=list)
    measured: list[np.ndarray] = field(default_factory=list)
    distance: list[dict[str, float]] = field(default_factory=list)
    prior: list[frozenset[str]] = field(default_factory=list)
    V: dict[tuple[int, int], list[bool]] = field(default_factory=dict)
    x0: dict[tuple[int, int], list[bool]] = field(default_factory=dict)
    agreed: dict[tuple[int, int], list[bool]] = field(default_factory=dict)
    known: dict[tuple[int, int], list[bool]] = field(default_factory=dict)
    group: dict[int, list[int]] = field(default_factory=dict)  # target → its observers
    hypotheses: dict[int, bool] = field(default_factory=dict)  # connected and covered
    bounds: dict[int, tuple[int, int]] = field(default_factory=dict)  # (diameter, optimal)


def hops(adj: np.ndarray, members: list[int], sources: list[int]) -> dict[int, int]:
    """Breadth-first hop distances within ``members`` from the nearest of ``sources``."""
    dist = {s: 0 for s in sources}
    queue = deque(sources)
    while queue:
        i = queue.popleft()
        for k in members:
            if adj[i, k] and k not in dist:
                dist[k] = dist[i] + 1
                queue.append(k)
    return dist


def sees(rules: Rules, ref: Reference, secs: list[list[Sector]],
         occ: dict[tuple[int, int], list[bool]], i: int, h: int,
         ) -> tuple[list[bool], Callable[[int], bool]] | None:  # fmt: skip
    """Whether observer i measures target h (None: not), and if so its V and which agents k it
    measures around h: with a `table`, i is in a region of h, sees the regions of that row and
    measures the agents in them; with a sensor, h is within i's range, a region is visible when
    its farthest point is, and i measures every agent within its range."""
    if rules.table is not None:
        where = [rules.regions[j] for j, o in enumerate(occ[i, h]) if o]
        if not where:
            return None
        V = [any(r in rules.table[w] for w in where) for r in rules.regions]
        return V, lambda k: any(o and v for o, v in zip(occ[k, h], V, strict=True))
    R = rules.sensor(ref.P[i])  # type: ignore[misc]
    if not closer(math.dist(ref.pose[i][:2], ref.pose[h][:2]), R):
        return None
    o = body(ref.pose[h], ref.pose[i])
    V = [closer(farthest(s, o), R) for s in secs[h]]
    return V, lambda k: closer(math.dist(ref.pose[i][:2], ref.pose[k][:2]), R)


def reference(team: Team) -> Reference:
    """Everything the reference concludes about a team (Ambiguous for a draw on a boundary)."""
    rules = RULES[team.name]
    ref = Reference()
    nm, n = len(rules.modes), team.n
    for a in range(n):
        P = rules.params(team.types[a], team.overrides[a])
        ref.P.append(P)
        ref.pose.append(rules.where(team.previous[a], team.states[a], P))
    secs = [rules.sectors(P) for P in ref.P]

    def occupies(k: int, h: int) -> list[bool]:
        return [inside(s, body(ref.pose[h], ref.pose[k])) for s in secs[h]]

    occ = {(k, h): occupies(k, h) for h in range(n) for k in range(n) if k != h}
    nr = len(rules.regions)
    for h in range(n):
        ref.truth.append([any(occ[k, h][j] for k in range(n) if k != h) for j in range(nr)])
    # Who measures whom, V and the own lower approximation.
    for h in range(n):
        ref.group[h] = []
        for i in team.observers:
            sight = None if i == h else sees(rules, ref, secs, occ, i, h)
            if sight is None:
                continue
            V, measures = sight
            ref.group[h].append(i)
            ref.V[i, h] = V
            seen = [k for k in range(n) if k != h and (k == i or measures(k))]
            ref.x0[i, h] = [any(occ[k, h][j] for k in seen) for j in range(nr)]
    # The consensus's fixed point, per connected component of each target's observers.
    for h, members in ref.group.items():
        left = set(members)
        components = []
        while left:
            comp = sorted(hops(team.links, members, [min(left)]))
            components.append(comp)
            left -= set(comp)
        for comp in components:
            for j in range(nr):
                seers = [i for i in comp if ref.V[i, h][j]]
                value = ref.truth[h][j] if seers else any(ref.x0[i, h][j] for i in comp)
                for i in comp:
                    ref.agreed.setdefault((i, h), [False] * nr)[j] = value
                    ref.known.setdefault((i, h), [False] * nr)[j] = bool(seers) or value
        covered = all(any(ref.V[i, h][j] for i in members) for j in range(nr))
        ref.hypotheses[h] = bool(members) and len(components) == 1 and covered
        diam = max((max(hops(team.links, members, [i]).values()) for i in members), default=0)
        optimal = 0
        for j in range(nr):
            seers = [i for i in members if ref.V[i, h][j]]
            if seers:
                optimal = max(optimal, max(hops(team.links, members, seers).values()))
        ref.bounds[h] = (diam, optimal)
    # What each agent does over the period, and how far each mode's path is from it.
    for h in range(n):
        Q = dict(zip(rules.states, team.states[h], strict=True))
        S = dict(zip(rules.regions, ref.truth[h], strict=True))
        chosen = rules.delta(team.previous[h], S, Q, ref.P[h])
        ref.chosen.append(chosen)
        dev = team.deviate[h]
        flown = chosen if dev is None else rules.modes[(rules.modes.index(chosen) + dev) % nm]
        ref.flown.append(flown)
        path = rules.flight(flown, team.states[h], ref.P[h], SAMPLES, FINE)
        ref.measured.append(path)
        acc = rules.accuracy(ref.P[h])
        ref.distance.append({})
        compare = DISTANCES[rules.model.distance]
        for m in rules.modes:
            d = compare(rules.flight(m, team.states[h], ref.P[h], SAMPLES), path)
            closer(d, acc)  # Ambiguous if rounding could decide the verdict
            ref.distance[h][m] = d
        ref.prior.append(frozenset([team.previous[h]] if team.known_start[h] else rules.modes))
    return ref


SAMPLES = 20  # the spec's substeps (LANGUAGE.md §4.4): the predicted path's RK4 steps


def successors(team: Team, ref: Reference, h: int, val: list[bool], known: list[bool],
               memo: dict[Any, str]) -> tuple[set[str], set[str]]:  # fmt: skip
    """(possible, forced) from the prior of target h: every mode δ chooses under some
    completion of the unknown sub-events; those it chooses under every one, from some mode."""
    rules = RULES[team.name]
    Q = dict(zip(rules.states, team.states[h], strict=True))
    free = [j for j, k in enumerate(known) if not k]
    possible: set[str] = set()
    forced: set[str] = set()
    for m in ref.prior[h]:
        outs = set()
        for bits in product((False, True), repeat=len(free)):
            s = list(val)
            for j, b in zip(free, bits, strict=True):
                s[j] = b
            key = (h, m, tuple(s))
            if key not in memo:
                memo[key] = rules.delta(m, dict(zip(rules.regions, s, strict=True)), Q, ref.P[h])
            outs.add(memo[key])
        possible |= outs
        if len(outs) == 1:
            forced |= outs
    return possible, forced


def verdict(possible: set[str], forced: set[str], distance: dict[str, float], acc: float) -> str:
    within = {m for m in possible if distance[m] <= acc}
    if not within:
        return MISBEHAVING
    return COOPERATIVE if within & forced else UNCERTAIN


# --- strategies -------------------------------------------------------------------------------


def graph(kind: str, nodes: list[int], n: int, draw: Any) -> np.ndarray:
    """A path, ring or random connected graph (spanning tree plus extra edges) on ``nodes``."""
    order = draw(st.permutations(nodes))
    edges = []
    if kind in ("path", "ring"):
        edges = list(pairwise(order))
        if kind == "ring" and len(order) > 2:
            edges.append((order[-1], order[0]))
    else:
        edges = [(order[k], order[draw(st.integers(0, k - 1))]) for k in range(1, len(order))]
        pairs = [(a, b) for a in nodes for b in nodes if a < b]
        edges += draw(st.lists(st.sampled_from(pairs), max_size=len(nodes) - 2))
    a = np.zeros((n, n), dtype=bool)
    for i, j in edges:
        a[i, j] = a[j, i] = True
    return a


@st.composite
def teams(draw: Any, connected: bool) -> Team:
    """A target at agent 0, 3–6 observers around it, up to 2 intruders; each agent's type,
    state, previous mode and behaviour; the observers' links a path, a ring or a random
    connected graph. Unless ``connected``, the links may also be any graph (the observers'
    groups split) and observers may be beyond the target's reach."""
    name = draw(st.sampled_from(NAMES))
    rules = RULES[name]
    n_obs, n_int = draw(st.integers(3, 6)), draw(st.integers(0, 2))
    n = 1 + n_obs + n_int
    types = [draw(st.sampled_from(sorted(rules.model.agents))) for _ in range(n)]
    unit = st.floats(0.0, 1.0)
    angle = st.floats(-math.pi, math.pi).map(lambda a: a + 0.01234)  # off the axes
    centre = (draw(st.floats(-500.0, 500.0)), draw(st.floats(-40.0, 200.0)))
    spots = [centre]
    for a in range(1, n):
        if name == "example1":
            reach = rules.params(types[0], {})["d2"] if a <= n_obs else 700.0
        else:
            sensor = rules.sensor(rules.params(types[a], {}))  # type: ignore[misc]
            reach = sensor if a <= n_obs else 600.0
        if not connected and a <= n_obs:
            reach *= 1.6  # some observers beyond the target's reach
        r, b = 20.0 + math.sqrt(draw(unit)) * (reach - 40.0), draw(angle)  # uniform in area
        spots.append((centre[0] + r * math.cos(b), centre[1] + r * math.sin(b)))
    overrides: list[dict[str, float]] = []
    states: list[list[float]] = []
    for a in range(n):
        x, y = spots[a]
        if name == "planet":
            psi = draw(angle)
            g = psi + draw(st.floats(-1.0, 1.0))  # the goal roughly ahead
            overrides.append({"gx": x + 5000 * math.cos(g), "gy": y + 5000 * math.sin(g)})
            states.append([x, y, psi, draw(st.floats(12.0, 28.0))])
        else:
            overrides.append({})
            states.append([x, y])
    previous = [draw(st.sampled_from(rules.modes)) for _ in range(n)]
    known_start = [draw(st.booleans()) for _ in range(n)]
    deviate = [draw(st.sampled_from([None, None, *range(1, len(rules.modes))])) for _ in range(n)]
    observers = list(range(1, 1 + n_obs))
    kind = draw(st.sampled_from(["path", "ring", "random"] + ([] if connected else ["any"])))
    if kind != "any":
        links = graph(kind, observers, n, draw)
    else:
        links = np.zeros((n, n), dtype=bool)
        pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
        for i, j in draw(st.lists(st.sampled_from(pairs), max_size=2 * n)):
            links[i, j] = links[j, i] = True
    return Team(name, types, overrides, states, previous, known_start, deviate, observers,
                links, kind)  # fmt: skip


# --- the monitors ------------------------------------------------------------------------------


@cache
def package(name: str) -> tuple[Any, dict[str, Any]]:
    """The generated monitor package of a ruleset and the Monitor's options from its Model."""
    path = ROOT / "rulesets" / f"{name}.rules"
    return rulec.load_monitor(path), monitor_options(RULES[name].model)


def monitors(team: Team, ref: Reference, by_rounds: bool) -> Any:
    """The team's verdicts of the period through rulec.Monitor: the consensus at once, or round
    by round over the in-process transport."""
    rules = RULES[team.name]
    ids = [f"a{a}" for a in range(team.n)]
    agents = {ids[a]: rulec.Agent(team.types[a], team.overrides[a],
                                  team.previous[a] if team.known_start[a] else None)
              for a in range(team.n)}  # fmt: skip
    generated, options = package(team.name)
    # The reference's own RK4 is the language's reference scheme, and its distances are compared
    # to 1e-6: the Monitor predicts by it too (the controlled scheme's distances are lower bounds
    # within its error estimates: tests/test_controlled_monitors.py).
    mon = rulec.Monitor(generated, agents, **options, integration="reference")
    meas = rulec.Measurements(
        k=0,
        t=0.0,
        ids=ids,
        pose=np.array(ref.pose),
        state=np.array(team.states),
        path=np.stack(ref.measured),
    )
    assert len(rules.regions) == len(mon.core.REGIONS)
    observers = [ids[i] for i in team.observers]
    kn = mon.sense(mon.observe(meas, observers))
    if by_rounds:
        agreed = mon.agree(kn, team.links, transport=InProcessTransport(MatrixLinks(team.links)))
    else:
        agreed = mon.agree(kn, team.links)
    return mon.judge(mon.candidates(agreed))


# --- the tests ---------------------------------------------------------------------------------


def compare(team: Team, by_rounds: bool) -> tuple[Reference, Any, dict[tuple[int, int], str]]:
    """Run the Monitor and the reference on a team; check every pair against the reference's
    distributed monitor and return (reference, verdicts, the centralised verdict per pair)."""
    try:
        ref = reference(team)
    except Ambiguous:
        assume(False)
        raise
    rules = RULES[team.name]
    out = monitors(team, ref, by_rounds)
    pairs = {(int(i), int(h)) for i, h in zip(out.observer, out.target, strict=True)}
    assert pairs == set(ref.V), "who measures whom"
    memo: dict[Any, str] = {}
    central = {}
    for r, (i, h) in enumerate(zip(out.observer.tolist(), out.target.tolist(), strict=True)):
        modes = rules.modes
        acc = rules.accuracy(ref.P[h])
        assert list(out.own[r]) == ref.x0[i, h], "own lower approximation"
        assert list(out.own_exact[r]) == ref.V[i, h], "visibility"
        assert list(out.agreed[r]) == ref.agreed[i, h], "agreed sub-events"
        assert list(out.known[r]) == ref.known[i, h], "where they are known"
        poss, forced = successors(team, ref, h, ref.agreed[i, h], ref.known[i, h], memo)
        assert {modes[m] for m in np.flatnonzero(out.candidates[r])} == poss
        assert {modes[m] for m in np.flatnonzero(out.forced[r])} == forced
        for m in poss:
            assert out.distances[r, modes.index(m)] == pytest.approx(ref.distance[h][m], abs=1e-6)
        assert out.verdict[r] == ["cooperative", "uncertain", "misbehaving"].index(
            verdict(poss, forced, ref.distance[h], acc)
        )
        exact = [v or x for v, x in zip(ref.V[i, h], ref.x0[i, h], strict=True)]
        alone = successors(team, ref, h, ref.x0[i, h], exact, memo)
        assert out.alone[r] == [COOPERATIVE, UNCERTAIN, MISBEHAVING].index(
            verdict(*alone, ref.distance[h], acc)
        )
        # The centralised monitor: the true sub-events, the same prior.
        truth = dict(zip(rules.regions, ref.truth[h], strict=True))
        Q = dict(zip(rules.states, team.states[h], strict=True))
        successors_true = {rules.delta(m, truth, Q, ref.P[h]) for m in ref.prior[h]}
        central[i, h] = verdict(successors_true, successors_true, ref.distance[h], acc)
    return ref, out, central


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(teams(connected=True), st.booleans())
def test_theorem_2_every_observer_decides_as_the_centralised_monitor(
    team: Team, by_rounds: bool
) -> None:
    ref, out, central = compare(team, by_rounds)
    assume(ref.hypotheses[0])  # the target's regions are all seen by some observer
    assume(ref.bounds[0][0] >= 2)  # multi-hop
    verdicts = ["cooperative", "uncertain", "misbehaving"]
    checked = 0
    for r, (i, h) in enumerate(zip(out.observer.tolist(), out.target.tolist(), strict=True)):
        if not ref.hypotheses[h]:
            continue
        checked += 1
        # Theorem 1: every observer ends with 1·s_h, within the optimal rounds ≤ diam(G).
        assert list(out.agreed[r]) == ref.truth[h]
        assert all(out.known[r])
        rounds, d, opt = out.rounds[h]
        assert (d, opt) == ref.bounds[h]
        assert rounds <= opt <= d
        # Theorem 2: the verdict is the centralised one.
        assert verdicts[int(out.verdict[r])] == central[i, h]
    assert checked >= len(ref.group[0]) >= 3
    # Steer the draws towards teams in which the consensus changes what observers conclude.
    rows = np.flatnonzero(out.target == 0)
    target(float(np.count_nonzero(out.alone[rows] != out.verdict[rows])), label="changed")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(teams(connected=False), st.booleans())
def test_theorem_1_no_observer_is_ever_wrong(team: Team, by_rounds: bool) -> None:
    ref, out, central = compare(team, by_rounds)
    verdicts = ["cooperative", "uncertain", "misbehaving"]
    for r, (i, h) in enumerate(zip(out.observer.tolist(), out.target.tolist(), strict=True)):
        agreed, known = list(out.agreed[r]), list(out.known[r])
        assert all(a <= s for a, s in zip(agreed, ref.truth[h], strict=True))  # never a false 1
        assert all(a == s for a, s, k in zip(agreed, ref.truth[h], known, strict=True) if k)
        said = verdicts[int(out.verdict[r])]
        assert said in (central[i, h], UNCERTAIN)  # never the opposite of the truth
        if team.deviate[h] is None:
            assert said != MISBEHAVING  # a target that flies the rules is never accused
