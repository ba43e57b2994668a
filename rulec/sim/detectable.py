"""Detectable deviation: a run's true world and what its observers knew → how far the culprit's
true path is from every path the rules allow it over windows of W periods, given that knowledge.

    explained(model, core, run, deviation, window, distance, xy, within) → Explained

A robot that departs from the rules is only detectable by a sound monitor where no mode sequence
the rules allow *given what the observer knew* explains its path: an intruder outside every
observer's footprint could have made it turn. This module measures that, by brute force and apart
from the monitors' own window (``rulec.runtime.window``) and the generated predictor:

- for every observer o that judged the culprit c and every window [a, a + L − 1] of the periods in
  which o judged c one after the other (L = W, or fewer at the end of the run or where o stopped
  judging c: the monitors' anchors live as long), ending at or after c's deviation;
- every mode sequence m_a … m_a+L−1 with m_a ∈ δ(m, completion) for a mode m that o may
  remember c in before a, and each later m_j ∈ δ(m_j−1, completion), for some completion of what
  o knew of c's sub-events after the consensus of period j (``PeriodVerdicts.agreed`` where
  ``known``, the rest free) and c's own-state conditions at its true state at t_j — δ by
  :func:`rulec.model.reference.successors` (brute force over the completions). The modes
  remembered are those of §4.10 evaluated on the true world: before period 0 c's start (the
  initial mode, or any where the scenario starts it in another); where o judged c in a − 1, the
  successors δ allowed then of what it remembered before, whose path from c's true state at
  t_a−1 is within ``within`` of c's true path (every mode where none is); every mode where o did
  not judge c in a − 1. With σ = 0 these are the modes the monitors remember; under noise a mode
  a monitor finds within accuracy is within accuracy + 2m of the true path (below), so its
  memory is a subset, except where it holds no mode within accuracy, and then it judged c
  `misbehaving` in that period. Every sequence a monitor may keep is therefore enumerated here;
- each sequence integrated from c's true state at t_a without re-anchoring (period j from the state
  the sequence predicts at t_j; the generated dynamics are the model's definition), and compared
  with c's true sampled positions by the monitors' distance (``aligned``: time-aligned; or
  ``hausdorff``), the largest over the window's periods.

The window's *explainable deviation* for o is the smallest of those over its sequences; the run's
is the largest over windows and observers (:attr:`Explained.deviation`). A window with more than
:data:`BOUND` sequences at some period, or whose sequences enter a mode with a set-valued law (a
path is a set there, not a point), concludes nothing: it counts as explainable (the conservative
choice: it never makes a run detectable) and is counted in :attr:`Explained.open`.

With σ = 0 a monitor of window W anchored in a with this knowledge flags the culprit once the
deviation exceeds the accuracy (it keeps a subset of these sequences, from the same state). Under
noise the monitors start each window from the measured state and compare with measured samples,
each position off by at most the noise margin m = 3σ√2 (``Monitors.margin``, §4.6; the box search
of ``rulec.runtime.verify.verify_box`` moves the start by at most that much, 3σ per axis): a path
may then be explained while its deviation from the true path is up to accuracy + 2m (m for the
start, m for the samples). Monitors that integrate by the controlled scheme (LANGUAGE.md §4
item 4) judge a path by its distance less its error estimate ε ≤ BUDGET × accuracy, and their box
search judges a piece's centre by its distance less its ε and widens the piece's spread by twice
the largest ε of its grid points: such a monitor may forgive up to 3 × BUDGET × accuracy more,
which the bound adds. :func:`threshold` is that bound (``within``, for the modes
remembered), and a run is *detectable* when its explainable deviation exceeds it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec import expr as ex
from rulec.model import Model
from rulec.model.reference import successors
from rulec.runtime.controlled import BUDGET
from rulec.runtime.motion import integrate_by_mode, positions_by_mode

__all__ = ["BOUND", "Explained", "Run", "culprit_run", "explained", "threshold"]

Float = NDArray[np.float64]
Int = NDArray[np.int64]
BOUND = 4096
"""Mode sequences of one window at most (3^7 for a ruleset of 3 modes); past it the window counts
as explainable."""


@dataclass(frozen=True)
class Run:
    """What the oracle reads of a simulated run, per period k: the culprit's true state at t_k
    (K, NS) and true positions (K, S + 1, 2), the observers that judged it (a tuple per period) and
    what each knew of its sub-events after consensus (K periods of (n_k, NR) agreed and known, in
    the order of ``regions``)."""

    state: Float
    positions: Float
    observers: tuple[Int, ...]
    agreed: tuple[NDArray[np.bool_], ...]
    known: tuple[NDArray[np.bool_], ...]
    regions: tuple[str, ...]
    params: Float  # (NP,) the culprit's parameter row
    agent: str  # its agent type
    start: int | None = None  # the mode it is known to be in before t_0 (None: any)


@dataclass(frozen=True)
class Explained:
    """The run's explainable deviation (m; 0 without any window), the window (observer, first
    period, periods) that gives it, the windows measured and those that concluded nothing."""

    deviation: float
    worst: tuple[int, int, int] | None
    windows: int
    open: int


def culprit_run(
    snaps: Sequence[Any],
    steps: Sequence[Any],
    c: int,
    regions: Sequence[str],
    P: Float,
    agent: str,
    start: int | None = None,
) -> Run:
    """A simulated run — snapshots (``state``, ``positions``) and PeriodVerdicts (``observer``,
    ``target``, ``agreed``, ``known``) per period — and the culprit's index, the regions' names in
    the order of the knowledge's columns, its parameter row and type, and the mode it is known to
    be in before t_0 (None: any) → its :class:`Run`."""
    rows = [np.flatnonzero(np.asarray(st.target) == c) for st in steps]
    return Run(
        state=np.stack([np.asarray(s.state[c], dtype=float) for s in snaps]),
        positions=np.stack([np.asarray(s.positions[c], dtype=float) for s in snaps]),
        observers=tuple(
            np.asarray(st.observer, dtype=np.int64)[r] for st, r in zip(steps, rows, strict=True)
        ),
        agreed=tuple(
            np.asarray(st.agreed, dtype=bool)[r] for st, r in zip(steps, rows, strict=True)
        ),
        known=tuple(np.asarray(st.known, dtype=bool)[r] for st, r in zip(steps, rows, strict=True)),
        regions=tuple(str(r) for r in regions),
        params=np.asarray(P, dtype=float),
        agent=agent,
        start=start,
    )


def threshold(accuracy: float, sigma: float, controlled: bool = False) -> float:
    """The accuracy and the noise σ of the run, and whether the monitors integrate by the
    controlled scheme → the deviation past which a monitor under that noise must flag:
    accuracy + 2 × 3σ√2, plus 3 × BUDGET × accuracy under the controlled scheme (the module's
    docstring says why)."""
    forgiven = 3.0 * BUDGET * accuracy if controlled else 0.0
    return accuracy + 2.0 * 3.0 * sigma * math.sqrt(2.0) + forgiven


def explained(
    model: Model,
    core: Any,
    run: Run,
    deviation: int,
    window: int,
    distance: str,
    xy: tuple[int, int] | None,
    within: float,
    bound: int = BOUND,
) -> Explained:
    """A run of the culprit (:class:`Run`), its deviation (first period), the monitors' window
    and distance, the states that are the pose's x and y (if they are), and the distance from
    the true path up to which a monitor may find a mode within accuracy (:func:`threshold`) →
    its explainable deviation over the windows that end at or after the deviation (``bound``:
    the sequences of a window at most)."""
    windows = _windows(run, deviation, window)
    if not windows:
        return Explained(0.0, None, 0, 0)
    delta = _Delta(model, core, run)
    before = _remembered(core, run, delta, distance, xy, within)
    values, open_ = _search(core, run, windows, delta, before, distance, xy, bound)
    shut = [i for i in range(len(windows)) if not open_[i]]
    if not shut:
        return Explained(0.0, None, len(windows), len(windows))
    best = max(shut, key=lambda i: float(values[i]))
    return Explained(float(values[best]), windows[best], len(windows), int(open_.sum()))


def _windows(run: Run, deviation: int, w: int) -> list[tuple[int, int, int]]:
    """(observer, first period a, periods L) of every window: the observer judged the culprit
    in a … a + L − 1, L = W or fewer where the run ends or it stopped judging, ending at or
    after the deviation."""
    k = len(run.observers)
    judged = [set(o.tolist()) for o in run.observers]
    out = []
    for a in range(max(0, deviation - w + 1), k):
        for o in sorted(judged[a]):
            n = 1
            while n < w and a + n < k and o in judged[a + n]:
                n += 1
            if a + n - 1 >= deviation:
                out.append((o, a, n))
    return out


class _Delta:
    """δ's possible successors (NM,) of a mode in period k given what observer o knew, by brute
    force over the completions (:func:`rulec.model.reference.successors`), cached per knowledge
    where no guard reads a state."""

    def __init__(self, model: Model, core: Any, run: Run) -> None:
        self.model, self.run = model, run
        self.modes = tuple(str(m) for m in core.MODES)
        self.states = model.state_names
        self.reads = _guards_read_states(model)
        self.cache: dict[tuple[Any, ...], NDArray[np.bool_]] = {}

    def knowledge(self, k: int, o: int) -> dict[str, bool | None]:
        """Period k, observer o → {region: agreed value, None where unknown}."""
        r = int(np.flatnonzero(self.run.observers[k] == o)[0])
        agreed, known = self.run.agreed[k][r], self.run.known[k][r]
        return {
            name: (bool(agreed[j]) if known[j] else None) for j, name in enumerate(self.run.regions)
        }

    def __call__(self, k: int, o: int, sources: Sequence[int]) -> NDArray[np.bool_]:
        """Successors (NM,) of any of the ``sources`` modes in period k for observer o."""
        s = self.knowledge(k, o)
        q = {n: float(v) for n, v in zip(self.states, self.run.state[k], strict=True)}
        key = (tuple(sources), tuple(s.items()), tuple(q.values()) if self.reads else ())
        if key not in self.cache:
            names = [self.modes[m] for m in sources]
            nxt = successors(self.model, names, s, q, self.run.agent)
            self.cache[key] = np.array([m in nxt for m in self.modes], dtype=bool)
        return self.cache[key]


def _remembered(
    core: Any, run: Run, delta: _Delta, distance: str, xy: tuple[int, int] | None, within: float
) -> dict[tuple[int, int], tuple[int, ...]]:
    """(period k, observer o) → the modes o may remember c in before t_k (§4.10, from the true
    world): in the first period c's start, where o judged c in k − 1 the successors of what it
    remembered before that period whose path from c's true state is within ``within`` of c's
    true path (every mode where none is), else every mode."""
    nm, k = len(delta.modes), len(run.observers)
    every = tuple(range(nm))
    mode = np.tile(np.arange(nm, dtype=np.int64), k)
    q = np.repeat(run.state, nm, axis=0)
    P = np.ascontiguousarray(np.broadcast_to(run.params, (mode.size, run.params.size)))
    samples = integrate_by_mode(core, mode, q, P, run.positions.shape[1] - 1)
    path = positions_by_mode(core, mode, samples, P, xy)
    close = (_distance(distance, path, np.repeat(run.positions, nm, axis=0)) <= within).reshape(
        k, nm
    )
    out: dict[tuple[int, int], tuple[int, ...]] = {}
    after: dict[int, tuple[int, ...]] = {}  # what each observer remembers after period k − 1
    start = every if run.start is None else (run.start,)
    for j in range(k):
        now: dict[int, tuple[int, ...]] = {}
        for o in run.observers[j].tolist():
            prev = start if j == 0 else after.get(o, every)
            out[(j, o)] = prev
            kept = tuple(np.flatnonzero(delta(j, o, prev) & close[j]).tolist())
            now[o] = kept or every
        after = now
    return out


def _guards_read_states(model: Model) -> bool:
    """Whether some rule's guard reads a state, through lets and events."""
    todo: list[ex.Expr] = [r.guard for r in model.rules]
    seen: set[tuple[str, str]] = set()
    while todo:
        for r in ex.refs(todo.pop()):
            if r.kind == "state":
                return True
            if r.kind in ("let", "event") and (r.kind, r.name) not in seen:
                seen.add((r.kind, r.name))
                defs: Mapping[str, Any] = model.lets if r.kind == "let" else model.events
                todo.append(defs[r.name].expr)
    return False


def _search(
    core: Any,
    run: Run,
    windows: list[tuple[int, int, int]],
    delta: _Delta,
    before: dict[tuple[int, int], tuple[int, ...]],
    distance: str,
    xy: tuple[int, int] | None,
    bound: int,
) -> tuple[Float, NDArray[np.bool_]]:
    """Every window's sequences, period by period in one batch over all windows (the first
    mode a successor of the modes remembered before it, ``before``) → each window's explainable
    deviation (inf where open) and whether it is open."""
    nm, n = len(delta.modes), len(windows)
    sets = np.asarray(getattr(core, "SET_VALUED", (False,) * nm), dtype=bool)
    value = np.full(n, np.inf)
    open_ = np.zeros(n, dtype=bool)
    steps = run.positions.shape[1] - 1
    for j in range(max(length for _, _, length in windows)):
        if j == 0:
            first = [np.flatnonzero(delta(a, o, before[(a, o)])) for o, a, _ in windows]
            win = np.repeat(np.arange(n), [f.size for f in first])
            mode = np.concatenate(first).astype(np.int64)
            q = run.state[[windows[i][1] for i in win.tolist()]]
            worst = np.zeros(win.size)
        else:  # the frontier: per sequence its window, last mode, state and largest distance
            win, mode, q, worst = _extend(windows, j, delta, win, mode, q, worst, nm)
        count = np.bincount(win, minlength=n)
        entering = np.bincount(win, weights=sets[mode].astype(float), minlength=n) > 0
        open_[(count > bound) | entering] = True
        go = ~open_[win]
        win, mode, q, worst = win[go], mode[go], q[go], worst[go]
        if win.size == 0:
            break
        period = np.array([windows[i][1] + j for i in win.tolist()], dtype=np.int64)
        P = np.broadcast_to(run.params, (win.size, run.params.size))
        samples = integrate_by_mode(core, mode, q, np.ascontiguousarray(P), steps)
        path = positions_by_mode(core, mode, samples, np.ascontiguousarray(P), xy)
        worst = np.maximum(worst, _distance(distance, path, run.positions[period]))
        q = samples[:, -1]
        last = np.array([windows[i][2] == j + 1 for i in win.tolist()], dtype=bool)
        np.minimum.at(value, win[last], worst[last])
    return value, open_


def _extend(
    windows: list[tuple[int, int, int]],
    j: int,
    delta: _Delta,
    win: Int,
    mode: Int,
    q: Float,
    worst: Float,
    nm: int,
) -> tuple[Int, Int, Float, Float]:
    """The sequences of the windows longer than j periods → their children in period a + j."""
    alive = np.array([windows[i][2] > j for i in win.tolist()], dtype=bool)
    win, mode, q, worst = win[alive], mode[alive], q[alive], worst[alive]
    allowed = np.zeros((win.size, nm), dtype=bool)
    for r, (i, m) in enumerate(zip(win.tolist(), mode.tolist(), strict=True)):
        o, a, _ = windows[i]
        allowed[r] = delta(a + j, o, (m,))
    parent, child = np.nonzero(allowed)
    return win[parent], child.astype(np.int64), q[parent], worst[parent]


def _distance(name: str, a: Float, b: Float) -> Float:
    """Paths a, b (C, S + 1, 2) → their distances (C,): ``aligned`` the largest distance of the
    samples of one time, ``hausdorff`` the Hausdorff distance of the two sets of samples."""
    d = np.sqrt(((a[:, :, None, :] - b[:, None, :, :]) ** 2).sum(axis=-1))
    if name == "aligned":
        out: Float = np.diagonal(d, axis1=1, axis2=2).max(axis=1)
        return out
    if name == "hausdorff":
        out = np.maximum(d.min(axis=2).max(axis=1), d.min(axis=1).max(axis=1))
        return out
    raise ValueError(f"unknown distance {name!r}; expected aligned or hausdorff")
