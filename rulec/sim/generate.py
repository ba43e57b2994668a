"""Scenario drafts for any ruleset: a Model and its generated monitor → random teams whose robots
meet, so that the regions of the rules get occupied, their transitions fire and a misbehaviour
(LANGUAGE.md §6) can show.

    Profile.of(model, core) → Profile      what the ruleset says of placing a robot, probed once
                                            through the generated core (below)
    draft(profile, rng, layout) → Draft    one random team: types, starts, headings, goals

What the probes find, for each agent type sharing the default type's period:

- *position*: the pose's x and y must be states (a ruleset whose pose is computed cannot be
  placed, :class:`DraftError`); *altitude*: the state that is the pose's altitude, if one is;
- *heading*: a state or a parameter that turns the pose's heading by as much as it changes (``psi``
  of a unicycle, ``psi0`` of Example 1's nominal track); without one the robots fly as the
  dynamics make them, and the generator places them along the path they fly;
- *goal-like parameters* (*anchors*): parameters that the ruleset reads only as a difference
  with the x or the y state, i.e. the coordinates of a point (a waypoint ``gx - x``; a nominal
  track's point ``x - x0``); they are put on the robot's track, far ahead (``require``s may read
  them too: a value that breaks one is not used, below);
- *speed*: a state that sets how fast the pose moves (``v``) is given the type's speed parameter
  (one named like ``v``, ``speed`` or ``v_cruise``; 0.7 × one named ``v_max``), and without such
  a parameter the speed at which a robot crosses its farthest region in 6 periods; a ruleset
  whose dynamics set the speed (Example 1's ``v``) keeps it;
- *scale*: the farthest any region extends (``region_max_distances``), the nearest region's
  outer edge, the sensor range; the band of the altitude filters.

A team (:class:`Layout`: the number of robots, the side of the area their tracks meet in, the
geometry): the first two robots meet at one point at the meeting time — ``head-on``, ``crossing``
(45–135 deg) or ``overtaking`` (the slower ahead, the other just behind) — and every other robot
passes a random point of the area, with any heading, within a period of the same time
(``random``: every robot so; ``mixed``, the default: one of the three pair geometries at random).
They start 0.6–1.2 × the scale from where they meet (at most 60 periods of travel; one period
when the initial mode's law is set-valued, since robots there fly a random input signal within
its bounds and would stray from their tracks), so that they come together from outside or from
the edge of their regions, and the run lasts until they are about twice the scale apart again.
Each robot's start is corrected by its own path flown alone (every region empty, the rules and
the generated RK4 of the monitor), so that it is at its meeting point at its meeting time
whatever its dynamics do when nothing is near. Parameters that would break a ``require`` of the
ruleset, or make a parameter, the period or the accuracy unfit, are left at the type's values.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec import expr as ex
from rulec.model import Model
from rulec.model.ir import SensorVisibility
from rulec.monitoring import position_states
from rulec.runtime.motion import integrate_by_mode
from rulec.sim.scenario import MAX_PERIODS, MAX_WORK, AgentSpec, Behaviour, agent_values

Array = NDArray[np.float64]
Rng = np.random.Generator

PAIRS = ("head-on", "crossing", "overtaking")
GEOMETRIES = (*PAIRS, "random", "mixed")
AGENTS = (2, 5)  # robots in a team, by default
MAX_AGENTS = 100
SUBSTEPS = 20  # of every campaign run
MAX_MEET = 60  # periods of travel before the meeting, at most
MAX_AFTER = 60  # periods after it, at most
WANDER = 1  # periods before the meeting, at most, when the initial mode's law is set-valued
FAR = 50.0  # × the scale: how far ahead anchors are put
SPEED_NAME = re.compile(r"(v|u|speed|vel|velocity)(_?(cruise|nom|nominal|ref|des|desired|c|0))?")
SPEED_MAX = re.compile(r"(v|speed|vel|velocity)_?max")


class DraftError(ValueError):
    """A ruleset the generator cannot place robots of; the message says why."""


@dataclass(frozen=True)
class Draft:
    """What a ruleset's generator decides: the agents (all cooperative), the duration, the
    communication range, the geometry and when the conflict is (s)."""

    agents: tuple[AgentSpec, ...]
    duration: float
    comm_range: float
    geometry: str
    conflict: float


@dataclass(frozen=True)
class Layout:
    """What a campaign asks of its teams; None: the generator's default (a ruleset's preset, if
    it has one, is used only when all three are None)."""

    agents: tuple[int, int] | None = None  # the fewest and the most robots of a team
    area: float | None = None  # side of the square the tracks meet in (the pose's unit)
    geometry: str | None = None  # one of GEOMETRIES

    @property
    def default(self) -> bool:
        return self.agents is None and self.area is None and self.geometry is None

    def problem(self) -> str | None:
        """What is wrong with the layout (as the campaign's options say it), or None."""
        if self.agents is not None:
            lo, hi = self.agents
            if not 2 <= lo <= hi <= MAX_AGENTS:
                got = str(lo) if lo == hi else f"{lo}-{hi}"
                return f"--agents must be N or LO-HI with 2 <= LO <= HI <= {MAX_AGENTS}, not {got}"
        if self.area is not None and not (math.isfinite(self.area) and 0 < self.area <= 1e9):
            return f"--area must be a positive length up to 1e9, not {self.area:g}"
        if self.geometry is not None and self.geometry not in GEOMETRIES:
            return f"--geometry must be one of {', '.join(GEOMETRIES)}, not {self.geometry!r}"
        return None


DEFAULT_LAYOUT = Layout()


def parse_agents(text: str) -> tuple[int, int]:
    """``N`` or ``LO-HI`` → (lo, hi); ValueError with the expected form otherwise."""
    lo, dash, hi = text.strip().partition("-")
    try:
        pair = (int(lo), int(hi) if dash else int(lo))
    except ValueError:
        raise ValueError(f"--agents must be N or LO-HI (such as 4 or 3-8), not {text!r}") from None
    return pair


# --- the profile ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Kind:
    """One agent type as the generator sees it (lengths in the pose's unit)."""

    name: str
    speed: float  # its speed when placed (per s); 0: it does not move by itself
    reach: float  # the farthest any of its regions extends
    near: float  # the outer edge of its nearest region
    sensor: float  # its sensor range (inf: a visibility table)

    @property
    def scale(self) -> float:
        """The distance at which robots of this type start to interact."""
        if self.reach > 0:
            return self.reach
        if math.isfinite(self.sensor) and self.sensor > 0:
            return self.sensor
        return 10.0


@dataclass(frozen=True)
class Profile:
    """What the generator knows of a ruleset (see the module docstring)."""

    model: Model
    core: Any
    kinds: tuple[Kind, ...]
    period: float
    xy: tuple[int, int]
    heading: tuple[str, int | str] | None  # ("state", index) or ("param", name)
    speed_state: tuple[int, float, float] | None  # (index, a, b): speed = a + b × state
    altitude: int | None
    band: float  # width of the narrowest altitude filter (inf: none)
    anchors: tuple[tuple[str | None, str | None], ...]  # (x parameter, y parameter)
    wander: bool = False  # the initial mode's law is set-valued: robots fly random inputs

    @classmethod
    def of(cls, model: Model, core: Any) -> Profile:
        """A Model and its generated core → its Profile; DraftError if robots cannot be placed."""
        xy = position_states(model)
        if xy is None:
            raise DraftError(
                f"ruleset `{model.name}`: its pose's x and y are not states, so a campaign cannot "
                "place its robots"
            )
        if model.visibility is None:
            raise DraftError(
                f"ruleset `{model.name}` has no `visibility`, so its monitors cannot know what an "
                "observer measures"
            )
        types = _same_period(core, tuple(model.agents))
        period = float(np.asarray(core.period(core.param_row(types[0])), dtype=float))
        altitude = _state_of(model, model.pose.altitude)
        heading = _heading_var(model, core, xy)
        anchors = _anchors(model, xy)
        band = _band(model) if altitude is not None else math.inf
        known = cls(model, core, (), period, xy, heading, None, altitude, band, anchors)
        known = replace(known, speed_state=_speed_state(known, types[0]))
        scales = {t: _scale(model, core, t) for t in types}
        kinds = tuple(Kind(t, _speed(known, t, scales[t][0]), *scales[t]) for t in types)
        wander = bool(np.asarray(core.SET_VALUED, dtype=bool)[int(core.INITIAL_MODE)])
        return replace(known, kinds=kinds, wander=wander)


def _same_period(core: Any, types: tuple[str, ...]) -> tuple[str, ...]:
    """The agent types whose period is the default type's (a team shares one period)."""
    periods = [float(np.asarray(core.period(core.param_row(t)), dtype=float)) for t in types]
    return tuple(t for t, p in zip(types, periods, strict=True) if math.isclose(p, periods[0]))


def _state_of(model: Model, e: ex.Expr | None) -> int | None:
    """The index of the state an expression is, if it is a plain state."""
    if isinstance(e, ex.Ref) and e.kind == "state":
        return model.state_names.index(e.name)
    return None


def _pose(core: Any, Q: Array, P: Array) -> Array:
    """States (B, NS) and params (B, NP) → poses (B, 3+) in the initial mode."""
    mode = np.full(Q.shape[0], int(core.INITIAL_MODE), dtype=np.int64)
    with np.errstate(all="ignore"):
        return np.asarray(core.pose_in_mode(mode, Q, P), dtype=float)


def _base_state(model: Model, xy: tuple[int, int]) -> Array:
    """A state off the axes (so that bearings and distances change with x and y), others 0.5."""
    Q = np.full(len(model.states), 0.5)
    Q[list(xy)] = (311.7, -173.3)
    return Q


def _heading_var(model: Model, core: Any, xy: tuple[int, int]) -> tuple[str, int | str] | None:
    """The state, or else the parameter, that turns the heading by as much as it changes."""
    plain = _state_of(model, model.pose.heading)
    if plain is not None:
        return ("state", plain)
    Q = _base_state(model, xy)
    P = core.param_row()
    names = dict.fromkeys(r.name for r in ex.refs(model.pose.heading, "state"))
    for name in names:
        i = model.state_names.index(name)
        rows = np.repeat(Q[None], 3, axis=0)
        rows[:, i] += (0.0, 0.37, -1.1)
        if _turns(_pose(core, rows, np.repeat(P[None], 3, axis=0))[:, 2]):
            return ("state", i)
    for name in dict.fromkeys(r.name for r in ex.refs(model.pose.heading, "param")):
        p0 = float(P[list(core.PARAM_NAMES).index(name)])
        Ps = np.stack([core.param_row("default", {name: p0 + d}) for d in (0.0, 0.37, -1.1)])
        if _turns(_pose(core, np.repeat(Q[None], 3, axis=0), Ps)[:, 2]):
            return ("param", name)
    return None


def _turns(h: Array) -> bool:
    """Headings at a variable's value, +0.37 and -1.1 → whether they turned by as much."""
    with np.errstate(all="ignore"):
        d = np.asarray(np.remainder(h[1:] - h[0] + math.pi, 2 * math.pi) - math.pi)
    return bool(np.all(np.isfinite(d)) and np.allclose(d, (0.37, -1.1), atol=1e-9))


def _expressions(model: Model) -> list[ex.Expr]:
    """Every expression of the ruleset but its ``require``s, tests and properties."""
    out = [p.expr for p in model.params.values()] + [model.period, model.accuracy]
    out += [let.expr for let in model.lets.values()] + list(model.dynamics.values())
    out += [e.expr for e in model.events.values()] + [r.guard for r in model.rules]
    pose = model.pose
    out += [pose.x, pose.y, pose.heading, *([pose.altitude] if pose.altitude else [])]
    for m in model.modes.values():
        out += [*m.decoder.values(), *(b for pair in m.bounds.values() for b in pair)]
    for region in model.regions.values():
        shape = region.shape
        out += [getattr(shape, f) for f in shape.__dataclass_fields__]
        out += [e for f in region.filters for e in (f.lo, f.hi)]
    if isinstance(model.visibility, SensorVisibility):
        out += [model.visibility.range, *([model.visibility.fov] if model.visibility.fov else [])]
    return out


def _anchors(model: Model, xy: tuple[int, int]) -> tuple[tuple[str | None, str | None], ...]:
    """The parameters that move with x and with y (see the module docstring), paired in
    declaration order."""
    x, y = (model.state_names[i] for i in xy)
    xs, ys = _read_against(model, x), _read_against(model, y)
    n = max(len(xs), len(ys))
    return tuple((xs[k] if k < len(xs) else None, ys[k] if k < len(ys) else None) for k in range(n))


def _read_against(model: Model, state: str) -> list[str]:
    """The parameters that the ruleset reads only as a difference with ``state`` (``gx - x``,
    ``x - x0``), in declaration order."""
    subtracted: set[str] = set()
    paired: set[int] = set()  # the ids of their Ref nodes in such differences
    reads: list[ex.Ref] = []
    for e in _expressions(model):
        for node in e.walk():
            if isinstance(node, ex.Ref) and node.kind == "param":
                reads.append(node)
            if isinstance(node, ex.Arith) and node.op == "-":
                ends = (node.left, node.right)
                if any(
                    isinstance(r, ex.Ref) and r.kind == "state" and r.name == state for r in ends
                ):
                    for r in ends:
                        if isinstance(r, ex.Ref) and r.kind == "param":
                            subtracted.add(r.name)
                            paired.add(id(r))
    elsewhere = {r.name for r in reads if id(r) not in paired}
    return [p for p in model.params if p in subtracted - elsewhere]


def _scale(model: Model, core: Any, typ: str) -> tuple[float, float, float]:
    """An agent type → (reach, near, sensor): its farthest region's extent, its nearest region's
    outer edge, its sensor range (inf with a visibility table)."""
    from rulec.model.evaluate import Env, evaluate

    P = core.param_row(typ)
    with np.errstate(all="ignore"):
        far = np.asarray(core.region_max_distances(np.zeros(2), P), dtype=float).ravel()
    far = far[np.isfinite(far) & (far > 0) & (far < 1e12)]
    sensor = math.inf
    if isinstance(model.visibility, SensorVisibility):
        value = float(evaluate(model.visibility.range, Env(model.values(typ))))
        sensor = value if math.isfinite(value) and value > 0 else math.inf
    if far.size == 0:
        return 0.0, 0.0, sensor
    return float(far.max()), float(far.min()), sensor


def _band(model: Model) -> float:
    """The width of the narrowest altitude filter of the regions (inf: none)."""
    from rulec.model.evaluate import Env, evaluate

    env = Env(model.values())
    widths = [
        float(evaluate(f.hi, env)) - float(evaluate(f.lo, env))
        for r in model.regions.values()
        for f in r.filters
        if f.quantity == "height"
    ]
    fit = [w for w in widths if math.isfinite(w) and w > 0]
    return min(fit, default=math.inf)


def _speed_param(model: Model, typ: str) -> float | None:
    """The type's speed as a parameter names it (``v``, ``speed``, ``v_cruise``; 0.7 ×
    ``v_max``)."""
    values = model.values(typ)
    for pattern, factor in ((SPEED_NAME, 1.0), (SPEED_MAX, 0.7)):
        for name, value in values.items():
            if pattern.fullmatch(name.lower()) and math.isfinite(value) and value > 0:
                return factor * float(value)
    return None


def _speed_state(p: Profile, typ: str) -> tuple[int, float, float] | None:
    """The state that sets how fast the pose moves, with speed = a + b × state (linear: checked
    at 1, 2 and 3), if one does."""
    skip = {*p.xy, p.altitude, p.heading[1] if p.heading and p.heading[0] == "state" else None}
    for i in range(len(p.model.states)):
        if i in skip:
            continue
        speeds = [_speed_at(p, typ, {i: s}) for s in (1.0, 2.0, 3.0)]
        a, b = 2 * speeds[0] - speeds[1], speeds[1] - speeds[0]
        if abs(b) > 1e-9 and math.isclose(a + 3 * b, speeds[2], rel_tol=1e-6, abs_tol=1e-9):
            return i, a, b
    return None


def _speed_at(p: Profile, typ: str, states: dict[int, float]) -> float:
    """How fast a robot of ``typ`` moves at the start, heading 0 and anchors ahead, with some
    states set."""
    Q, overrides = _placed(p, typ, (0.0, 0.0), 0.0, 1000.0)
    for i, value in states.items():
        Q[i] = value
    P = p.core.param_row(typ, overrides)
    mode = np.array([int(p.core.INITIAL_MODE)], dtype=np.int64)
    with np.errstate(all="ignore"):
        d = np.asarray(p.core.deriv(mode, Q[None], P[None]), dtype=float)[0]
        speed = float(np.hypot(d[p.xy[0]], d[p.xy[1]]))
    return speed if math.isfinite(speed) else 0.0


def _speed(p: Profile, typ: str, reach: float) -> float:
    """The type's speed when placed (see the module docstring)."""
    if p.speed_state is None:
        return _speed_at(p, typ, {})
    target = _speed_param(p.model, typ)
    if target is None:
        scale = reach if reach > 0 else 10.0
        target = scale / (6 * p.period)
    return target


# --- one robot ------------------------------------------------------------------------------------


def _placed(
    p: Profile, typ: str, at: tuple[float, float], heading: float, far: float
) -> tuple[Array, dict[str, float]]:
    """A robot at ``at`` heading ``heading`` (rad), its anchors ``far`` ahead → (its state (NS,),
    its parameter overrides); the speed state at the type's speed once the kinds are known.
    Overrides that do not :func:`fit` are left out."""
    core, model = p.core, p.model
    Q = np.zeros(len(model.states))
    Q[list(p.xy)] = at
    overrides = dict(_anchor_values(p, at, heading, far))
    if p.heading is not None and p.heading[0] == "state":
        Q[int(p.heading[1])] = _wrap(heading)
    elif p.heading is not None:
        name = str(p.heading[1])
        zero = core.param_row(typ, {**overrides, name: 0.0})
        h0 = float(_pose(core, Q[None], zero[None])[0, 2])
        if math.isfinite(h0):
            overrides[name] = _wrap(heading - h0)
    if not fits(model, typ, overrides, p.period):
        overrides = {}
    kind = next((k for k in p.kinds if k.name == typ), None)
    if p.speed_state is not None and kind is not None:
        i, a, b = p.speed_state
        Q[i] = (kind.speed - a) / b
    return Q, overrides


def _anchor_values(
    p: Profile, at: tuple[float, float], heading: float, far: float
) -> list[tuple[str, float]]:
    """The anchors' values for a robot at ``at``: the point ``far`` ahead on its heading."""
    ahead = _ahead(at, heading, far)
    return [(n, ahead[axis]) for pair in p.anchors for axis, n in enumerate(pair) if n is not None]


def _wrap(angle: float) -> float:
    """An angle (rad) → the same in (-pi, pi]."""
    from rulec.runtime.numeric import wrap

    return float(np.asarray(wrap(angle)))


def fits(model: Model, typ: str, params: dict[str, float], period: float) -> bool:
    """Whether parameter overrides keep the ruleset's ``require``s, finite parameters, and a
    positive finite accuracy and the team's period (what the scenario loader checks)."""
    from rulec.model.evaluate import Env, evaluate

    values = agent_values(model, typ, params)
    if not all(math.isfinite(v) for v in values.values()):
        return False
    env = Env(values)
    if not all(bool(evaluate(r.expr, env)) for r in model.requires):
        return False
    t, acc = float(evaluate(model.period, env)), float(evaluate(model.accuracy, env))
    ok = math.isfinite(acc) and acc > 0 and math.isfinite(t)
    return ok and math.isclose(t, period, rel_tol=1e-9)


# --- the team -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Track:
    """Where and when a robot is to be: its meeting point, period of meeting and heading, and
    its altitude (if the pose has one)."""

    kind: Kind
    meet: tuple[float, float]
    period: int
    heading: float
    altitude: float = 0.0


def draft(p: Profile, rng: Rng, layout: Layout) -> Draft:
    """A profile, a random generator and a layout → one random team (see the module docstring)."""
    lo, hi = layout.agents or AGENTS
    n = int(rng.integers(lo, hi + 1))
    geometry = layout.geometry or "mixed"
    if geometry == "mixed":
        geometry = str(rng.choice(PAIRS))
    kinds = [p.kinds[int(i)] for i in rng.integers(len(p.kinds), size=n)]
    if geometry == "overtaking":
        kinds[:2] = sorted(kinds[:2], key=lambda k: k.speed)
    scale = max(k.scale for k in kinds)
    area = layout.area if layout.area is not None else scale
    travel = max(k.speed for k in kinds) * p.period
    meet = MAX_MEET if travel <= 0 else math.ceil(rng.uniform(0.6, 1.2) * scale / travel)
    meet = int(min(max(meet, 2), MAX_MEET)) if not p.wander else WANDER
    after = MAX_AFTER if travel <= 0 else math.ceil(2 * scale / travel) + 3
    after = int(min(max(after, 5), MAX_AFTER))
    tracks = _tracks(rng, kinds, geometry, meet, area)
    if math.isfinite(p.band):
        heights = rng.uniform(-0.25, 0.25, n) * p.band
        tracks = [
            _Track(t.kind, t.meet, t.period, t.heading, float(z))
            for t, z in zip(tracks, heights, strict=True)
        ]
    agents = _place(p, tracks, FAR * scale)
    periods = min(meet + after, _most_periods(n, len(p.model.modes)))
    comm = float(rng.uniform(1.0, 3.0)) * scale
    return Draft(agents, periods * p.period, comm, geometry, meet * p.period)


def _tracks(rng: Rng, kinds: Sequence[Kind], geometry: str, meet: int, area: float) -> list[_Track]:
    """Each robot's meeting point, period and heading (see the module docstring)."""
    half = area / 2
    centre = (float(rng.uniform(-half, half)), float(rng.uniform(-half, half)))
    ref = float(rng.uniform(-math.pi, math.pi))
    near = min(k.near if k.near > 0 else k.scale for k in kinds)
    tracks = []
    if geometry != "random":
        turn = {"head-on": math.pi, "overtaking": 0.0}.get(
            geometry, float(rng.choice((-1.0, 1.0)) * rng.uniform(math.pi / 4, 3 * math.pi / 4))
        )
        for i in range(2):
            heading = ref + turn * i
            side = float(rng.uniform(-0.15, 0.15)) * near
            point = _ahead(centre, heading + math.pi / 2, side)
            if geometry == "overtaking" and i == 1:
                point = _ahead(point, heading, -float(rng.uniform(0.2, 0.6)) * near)
            tracks.append(_Track(kinds[i], point, meet, heading))
    for kind in kinds[len(tracks) :]:
        dx, dy = rng.uniform(-half, half, 2)
        k = max(1, meet + int(rng.integers(-1, 2)))
        heading = float(rng.uniform(-math.pi, math.pi))
        tracks.append(_Track(kind, (centre[0] + float(dx), centre[1] + float(dy)), k, heading))
    return tracks


def _ahead(p: tuple[float, float], heading: float, d: float) -> tuple[float, float]:
    """A point, a heading (rad) and a distance → the point that far ahead."""
    return float(p[0] + d * math.cos(heading)), float(p[1] + d * math.sin(heading))


def _place(p: Profile, tracks: Sequence[_Track], far: float) -> tuple[AgentSpec, ...]:
    """Tracks → the robots, each started where its path flown alone takes it to its meeting
    point at its meeting period."""
    starts = [_ahead(t.meet, t.heading, -t.kind.speed * t.period * p.period) for t in tracks]
    where = _solo(p, tracks, starts, far)
    agents = []
    for i, t in enumerate(tracks):
        at = where[t.period, i]
        shift = (t.meet[0] - at[0], t.meet[1] - at[1])
        start = starts[i]
        if all(math.isfinite(s) and abs(s) < 1e9 for s in shift):
            start = (start[0] + shift[0], start[1] + shift[1])
        Q, overrides = _robot(p, t, start, far)
        state = {s: float(Q[k]) for k, s in enumerate(p.model.state_names)}
        agents.append(AgentSpec(f"A{i + 1}", t.kind.name, state, overrides, None, Behaviour()))
    return tuple(agents)


def _robot(
    p: Profile, t: _Track, at: tuple[float, float], far: float
) -> tuple[Array, dict[str, float]]:
    """The robot of a track started at ``at`` → its state and parameter overrides."""
    Q, overrides = _placed(p, t.kind.name, at, t.heading, far)
    if p.altitude is not None:
        Q[p.altitude] = t.altitude
    return Q, overrides


def _solo(
    p: Profile, tracks: Sequence[_Track], starts: Sequence[tuple[float, float]], far: float
) -> Array:
    """Every robot flown alone from its start (no region occupied: the rules, the generated
    RK4) → its positions (periods + 1, N, 2) at the periods' starts."""
    core = p.core
    rows = [_robot(p, t, s, far) for t, s in zip(tracks, starts, strict=True)]
    Q = np.stack([q for q, _ in rows])
    P = np.stack([core.param_row(t.kind.name, o) for t, (_, o) in zip(tracks, rows, strict=True)])
    periods = max(t.period for t in tracks)
    mode = np.full(len(tracks), int(core.INITIAL_MODE), dtype=np.int64)
    empty = np.zeros((len(tracks), len(core.REGIONS)), dtype=bool)
    out = np.empty((periods + 1, len(tracks), 2))
    out[0] = Q[:, list(p.xy)]
    with np.errstate(all="ignore"):
        for k in range(periods):
            mode = np.asarray(core.step(mode, empty, Q, P), dtype=np.int64)
            Q = integrate_by_mode(core, mode, Q, P, SUBSTEPS)[:, -1]
            out[k + 1] = Q[:, list(p.xy)]
    return out


def _most_periods(agents: int, modes: int) -> int:
    """The most periods a run of ``agents`` robots may last (the scenario loader's limits)."""
    pairs = max(1, agents * (agents - 1))
    return max(1, min(MAX_PERIODS, MAX_WORK // (pairs * modes * (SUBSTEPS + 1))))
