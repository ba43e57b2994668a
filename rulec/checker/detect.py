"""Detectability: Model → `indistinguishable` findings, pairs of modes monitors cannot tell apart.

A monitor flags a target when no candidate mode's path, integrated from the measured state over one
period, comes within ``accuracy`` of the measured path (LANGUAGE.md §4.9). A robot that flies mode b
where the rules choose mode a is therefore missed whenever the two paths from the same state stay
within the accuracy. This stage searches for such states with the generated monitor itself (its
RK4, its decoders and its ``DISTANCE``, :func:`rulec.runtime.verify.aligned` or
:func:`~rulec.runtime.verify.hausdorff`), so a finding predicts what ``rulec simulate`` does.

What is searched, for every agent type at its parameter values (:func:`search_box`): ``SAMPLES``
states drawn uniformly (fixed seed) from a box, positions (states the pose's x and y read) within
the largest extent of the regions, headings (states the pose's heading reads) in [-pi, pi], and
every other state between the smallest and the largest constant it is compared with, added to or
clipped against (its set-points; 0 joins a single one). A state counts for a pair when the two
modes' decoders give different inputs at every sample of both paths: the deviation lasts the whole
period (where one law becomes the other within the period, as Left becomes Cruise at offset L in
Example 1, there is no deviation left to detect). A pair is reported when some state counts and
the two sampled paths lie within the accuracy: that state is a real witness. The search is
sampled, so no finding is not a proof of separation.

Kept up (:func:`persist`): from the witnessing states, the robot keeps flying b while the rules keep
choosing a; the monitors predict a from the measured state each period, and flag the robot in the
first period where that one-period separation exceeds the accuracy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rulec import expr as ex
from rulec.checker.report import names, number, table
from rulec.diagnostics import Diagnostic, Related
from rulec.model.evaluate import Env, evaluate
from rulec.model.ir import Box, Disc, Model
from rulec.runtime import verify as ver
from rulec.runtime.integrate import rk4
from rulec.runtime.verify import box_distance

if TYPE_CHECKING:
    from rulec.checker.context import CheckOptions

Array = NDArray[np.float64]
SAMPLES = 256  # states searched per agent type
PATHS = 1024  # paths of one period per agent type, when that allows fewer states
PERSIST = 20  # periods a kept-up deviation is followed
FOLLOW = 8  # witnessing states followed per pair
SEED = 20240521
NUMBA = False  # a few thousand rows: the numpy kernels, without numba's start-up (~1.5 s)


@dataclass
class PairResult:
    """What the search found for modes a, b (indices, a < b) and one agent type."""

    agent: str
    accuracy: float
    counted: int  # states where the laws differ all period
    within: int  # of those, states where the paths stay within the accuracy
    separation: float  # the smallest separation found among the counted states
    witness: dict[str, float]
    flagged: dict[tuple[int, int], int | None] = field(default_factory=dict)
    apart: dict[tuple[int, int], int | None] = field(default_factory=dict)


def check_detectability(
    model: Model,
    reachable: Mapping[str, set[str]] | None = None,
    options: CheckOptions | None = None,
) -> list[Diagnostic]:
    """Model (and the modes reachable for each agent type) → ``indistinguishable`` warnings.

    Nothing for a ruleset without visibility: it cannot be simulated (LANGUAGE.md §9). The search
    stops at the deadline of ``options``: the pairs found by then, and a solver-unknown finding.
    """
    if model.visibility is None or len(model.modes) < 2:
        return []
    every = set(model.modes)
    reach = {a: (reachable or {}).get(a, every) for a in model.agents}
    spent = options.out_of_time if options is not None else None
    found = search(model, _monitor(model).core, reach, spent)
    out = [finding(model, pair, results) for pair, results in found.items()]
    if spent is not None and spent():
        assert options is not None
        out.append(not_searched(options.budget_reason(), partly=True))
    return out


def not_searched(reason: str, partly: bool = False) -> Diagnostic:
    """The finding when the search could not run, or not to its end (the check's time limit ran
    out)."""
    what = "not all pairs of modes were searched" if partly else "were not searched"
    return Diagnostic(
        "solver-unknown",
        "warning",
        f"the modes the monitors cannot tell apart {what} ({reason}); nothing is "
        "claimed about them",
        None,
        "raise the time limit (`rulec check --timeout SECONDS`)",
    )


def _monitor(model: Model) -> ModuleType:
    from rulec.checker.package import monitor_package

    return monitor_package(model)


# --- the search ---------------------------------------------------------------------------------


def search_box(model: Model, agent: str) -> dict[str, tuple[float, float]]:
    """Every state → the interval searched for one agent type (see the module docstring)."""
    values = model.values(agent)
    reach = _extent(model, values)
    position = {r.name for e in (model.pose.x, model.pose.y) for r in ex.refs(e, "state")}
    heading = {r.name for r in ex.refs(model.pose.heading, "state")} - position
    points = set_points(model, values)
    out = {}
    for s in model.state_names:
        if s in position:
            out[s] = (-reach, reach)
        elif s in heading:
            out[s] = (-math.pi, math.pi)
        elif points.get(s):
            vs = sorted(points[s] | ({0.0} if len(points[s]) == 1 else set()))
            out[s] = (vs[0], vs[-1])
        else:
            out[s] = (-reach, reach)
    return out


def _extent(model: Model, values: Mapping[str, float]) -> float:
    """The largest distance from the agent that a region reaches (1 if none is positive)."""
    env = Env(values)
    best = 0.0
    for region in model.regions.values():
        shape = region.shape
        if isinstance(shape, Disc):
            exprs: tuple[ex.Expr, ...] = (shape.radius,)
        elif isinstance(shape, Box):
            exprs = (shape.a0, shape.a1, shape.l0, shape.l1)
        else:
            exprs = (shape.r1,)
        for e in exprs:
            v = abs(float(evaluate(e, env)))
            best = max(best, v) if math.isfinite(v) else best
    return best if best > 0 else 1.0


def set_points(model: Model, values: Mapping[str, float]) -> dict[str, set[float]]:
    """States → the constants they are compared with, added to, subtracted from or clipped by."""
    exprs: list[ex.Expr] = [*model.dynamics.values(), *(let.expr for let in model.lets.values())]
    exprs += [e for mode in model.modes.values() for e in mode.decoder.values()]
    exprs += [ev.expr for ev in model.events.values()] + [r.guard for r in model.rules]
    out: dict[str, set[float]] = {}
    env = Env(values)
    for e in exprs:
        for node in e.walk():
            for s, c in _pairs(node):
                v = float(evaluate(c, env))
                if math.isfinite(v):
                    out.setdefault(s, set()).add(v)
    return out


def _pairs(node: ex.Expr) -> Iterable[tuple[str, ex.Expr]]:
    """(state, constant) operand pairs of one node: ``s - c``, ``c < s``, ``clip(s, lo, hi)``."""
    if isinstance(node, ex.Arith) and node.op in ("+", "-"):
        operands: tuple[ex.Expr, ...] = (node.left, node.right)
    elif isinstance(node, ex.Compare):
        operands = node.operands
    elif isinstance(node, ex.Call) and node.fn in ("clip", "min", "max"):
        operands = node.args
    else:
        return
    states = [o.name for o in operands if isinstance(o, ex.Ref) and o.kind == "state"]
    consts = [o for o in operands if _constant(o)]
    for s in states:
        yield from ((s, c) for c in consts)


def _constant(e: ex.Expr) -> bool:
    return all(r.kind in ("param", "constant") for r in ex.refs(e)) and not isinstance(e, ex.Bool)


def sample_states(box: Mapping[str, tuple[float, float]], n: int, seed: int) -> Array:
    """``n`` states (n, NS) drawn uniformly from the box, in state order."""
    rng = np.random.default_rng(seed)
    lo = np.array([b[0] for b in box.values()], dtype=float)
    hi = np.array([b[1] for b in box.values()], dtype=float)
    r = rng.random((n, len(lo)))
    out: Array = lo * (1 - r) + hi * r  # hi - lo may overflow where the box spans ±1e308
    return out


@dataclass(frozen=True)
class Paths:
    """One period of every mode from every state: samples and positions (by the monitor)."""

    core: Any
    states: Array  # (N, NS) the starting states
    params: Array  # (N, NP) their agent types' parameters
    samples: Array  # (N, NM, S + 1, NS) the path of mode j from state i
    positions: Array  # (N, NM, S + 1, 2)

    def inputs(self, law: int, along: int) -> Array:
        """(N, S, NU): the inputs of mode ``law`` along the path of mode ``along``, before each
        sample (the law in force over the period)."""
        q = self.samples[:, along, :-1]
        with np.errstate(all="ignore"):
            u = self.core.decode(np.full(q.shape[:-1], law), q, self.params[:, None, :])
        return np.asarray(u, dtype=float)


def paths(core: Any, Q: Array, P: Array) -> Paths:
    """States (N, NS), parameter rows (N, NP) → :class:`Paths`, by the monitor's own functions."""
    n, nm = Q.shape[0], int(core.N_MODES)
    modes = np.broadcast_to(np.arange(nm), (n, nm))
    rows = P[:, None, :]
    with np.errstate(all="ignore"):
        samples = core.simulate(
            modes, np.repeat(Q[:, None, :], nm, axis=1), rows, core.SUBSTEPS, compiled=NUMBA
        )
        positions = core.positions(modes[..., None], samples, rows[:, :, None, :])
    return Paths(core, Q, P, samples, positions)


def differ(p: Paths, a: int, b: int) -> NDArray[np.bool_]:
    """(N,): the laws of a and b give different inputs at every sample of both paths."""
    out = np.ones(p.states.shape[0], dtype=bool)
    for j in (a, b):
        ua, ub = p.inputs(a, j), p.inputs(b, j)
        with np.errstate(all="ignore"):
            tol = 1e-12 * (1.0 + np.maximum(np.abs(ua), np.abs(ub)))
            out &= np.all(np.any(~(np.abs(ua - ub) <= tol), axis=-1), axis=-1)
    return out


def samples_per_agent(n_modes: int) -> int:
    """States searched per agent type: SAMPLES, fewer for many modes (PATHS paths, at least 64)."""
    return min(SAMPLES, max(64, PATHS // n_modes))


def search(
    model: Model,
    core: Any,
    reachable: Mapping[str, set[str]],
    spent: Callable[[], bool] | None = None,
) -> dict[tuple[int, int], list[PairResult]]:
    """Every agent type's states → the pairs of modes (a < b) whose paths come within the accuracy
    for some agent type (for which at least one of them is reachable), with what was found."""
    agents = list(model.agents)
    n = samples_per_agent(len(model.modes))
    Q = np.concatenate([sample_states(search_box(model, a), n, SEED) for a in agents])
    P = np.repeat(np.stack([np.asarray(core.param_row(a), dtype=float) for a in agents]), n, axis=0)
    who = np.repeat(np.arange(len(agents)), n)
    acc = np.asarray(core.accuracy(P), dtype=float)
    p = paths(core, Q, P)
    modes = list(model.modes)
    out: dict[tuple[int, int], list[PairResult]] = {}
    jobs: list[tuple[PairResult, int, int, NDArray[np.int64]]] = []
    pairs = ((a, b) for a in range(len(modes)) for b in range(a + 1, len(modes)))
    sets = SetSearch(core, p)
    for a, b in pairs:
        if spent is not None and spent():  # the pairs are quadratic in the modes
            break
        if sets.involves(a, b):
            sep, counted = sets.separation(a, b)
        else:
            sep = _distance(core, p.positions[:, a], p.positions[:, b])
            counted = differ(p, a, b) & np.isfinite(sep)
        within = counted & (sep <= acc)
        for k, agent in enumerate(agents):
            mine = who == k
            if not (within & mine).any() or not {modes[a], modes[b]} & reachable[agent]:
                continue
            res = _result(model, agent, p, sep, counted & mine, within & mine, acc)
            out.setdefault((a, b), []).append(res)
            rows = np.flatnonzero(within & mine)
            follow = rows[np.argsort(sep[rows])][:FOLLOW]
            for m, f in ((a, b), (b, a)):
                if modes[m] not in reachable[agent]:
                    continue
                if not sets.involves(a, b):
                    jobs.append((res, m, f, follow))
                elif (mine_rows := sets.deviating(m, f, follow, acc)).size:
                    res.flagged[m, f] = _latest(sets.follow(m, f, mine_rows, acc[mine_rows]))
    if jobs:
        _follow(core, p, acc, jobs)
    return out


CORNERS = 3  # bounded inputs whose corners are flown; more are flown at their midpoint


class SetSearch:
    """Pairs of modes where one law is set-valued: a robot flying mode b where the rules choose a
    is missed when its path lies within a's explanation, the boxes of a's reachable set enlarged
    by the accuracy (:func:`rulec.runtime.verify.box_distance`), or within the accuracy of a's
    path for a fixed law. The paths b flies are its law's for a fixed law, and for a set-valued
    one its midpoint's and each corner's (every bounded input held at a bound, for the first
    CORNERS of them). A path counts where, at every sample, b's input lies outside what a's law
    allows there; the separation of a state is the least over the paths and both directions."""

    def __init__(self, core: Any, p: Paths) -> None:
        self.core, self.p = core, p
        self.set_valued = np.asarray(core.SET_VALUED, dtype=bool)
        self._flights: dict[int, list[tuple[Array, Array, Array]]] = {}
        self._boxes: dict[int, tuple[Array, Array]] = {}
        # (rules, flown) → per state the least distance of a deviating path of flown from the
        # explanation of rules, and which of flown's paths gives it
        self._best: dict[tuple[int, int], tuple[Array, NDArray[np.int64]]] = {}

    def involves(self, a: int, b: int) -> bool:
        return bool(self.set_valued[a] or self.set_valued[b])

    def separation(self, a: int, b: int) -> tuple[Array, NDArray[np.bool_]]:
        """(N,) the least distance of a path of one mode from the other's explanation, and
        whether some path counts (its input leaves the other's law all period)."""
        n = self.p.states.shape[0]
        sep = np.full(n, np.inf)
        for chosen, flown in ((a, b), (b, a)):
            best, which = np.full(n, np.inf), np.zeros(n, dtype=np.int64)
            for v, (samples, xy, u) in enumerate(self.flights(flown)):
                counted = self._outside(chosen, samples[:, :-1], u)
                d = self._explained(chosen, xy)
                ok = counted & np.isfinite(d) & (d < best)
                best, which = np.where(ok, d, best), np.where(ok, v, which)
            self._best[chosen, flown] = (best, which)
            sep = np.minimum(sep, best)
        counted_any = np.isfinite(sep)
        return sep, counted_any

    def deviating(
        self, rules: int, flown: int, rows: NDArray[np.int64], acc: Array
    ) -> NDArray[np.int64]:
        """The rows (of ``rows``) from which a path of ``flown`` deviating from ``rules``'s law
        all period stays within ``rules``'s explanation."""
        best, _ = self._best[rules, flown]
        out: NDArray[np.int64] = rows[best[rows] <= acc[rows]]
        return out

    def follow(
        self, rules: int, flown: int, rows: NDArray[np.int64], acc: Array
    ) -> NDArray[np.int64]:
        """Kept up: from ``rows`` (K,), the robot keeps flying the path of ``flown`` closest to
        ``rules``'s explanation (the same corner, period after period) while the rules keep
        choosing ``rules``; the monitors explain each period from its start → (K,) the period,
        counting from 1, in which the deviation is first flagged; 0: not within PERSIST."""
        _, which = self._best[rules, flown]
        variants = self.variants(flown)
        P = self.p.params[rows]
        flights = self.flights(flown)
        q = np.stack([flights[int(which[i])][0][i, -1] for i in rows]) if rows.size else P[:, :0]
        flagged = np.zeros(rows.size, dtype=np.int64)
        for k in range(2, PERSIST + 1):
            if flagged.all():
                break
            samples = np.empty((rows.size, self.p.samples.shape[-2], q.shape[-1]))
            xy = np.empty((rows.size, self.p.samples.shape[-2], 2))
            for v in np.unique(which[rows]).tolist():
                part = which[rows] == v
                got = self._fly_states(flown, variants[v], q[part], P[part])
                samples[part], xy[part] = got[0], got[1]
            d = self._explained_from(rules, q, P, xy)
            flagged[(flagged == 0) & (d > acc)] = k
            q = samples[:, -1]
        return flagged

    def flights(self, m: int) -> list[tuple[Array, Array, Array]]:
        """The paths mode m flies: (samples (N, S + 1, NS), positions (N, S + 1, 2), inputs
        (N, S, NU) before each sample)."""
        if m not in self._flights:
            if not self.set_valued[m]:
                p = self.p
                self._flights[m] = [(p.samples[:, m], p.positions[:, m], p.inputs(m, m))]
            else:
                P = self.p.params
                self._flights[m] = [
                    self._fly_states(m, r, self.p.states, P) for r in self.variants(m)
                ]
        return self._flights[m]

    def variants(self, m: int) -> list[Array | None]:
        """Per flown path of m: where each input sits between its bounds, None for a fixed law."""
        return self._corners(m) if self.set_valued[m] else [None]

    def _corners(self, m: int) -> list[Array | None]:
        """Where each input sits between its bounds (0: lower, 1: upper) for each flown path."""
        nu = int(self.core.N_INPUTS)
        mid = np.full(nu, 0.5)
        bounded = [int(i) for i in np.flatnonzero(np.asarray(self.core.BOUNDED)[m])]
        out: list[Array | None] = [mid]
        for k in range(2 ** min(len(bounded), CORNERS)):
            r = mid.copy()
            for j, i in enumerate(bounded[:CORNERS]):
                r[i] = float((k >> j) & 1)
            out.append(r)
        return out

    def _law(self, m: int, q: Array, P: Array, r: Array) -> Array:
        with np.errstate(all="ignore"):
            lo, hi = self.core.ilaw(np.full(q.shape[:-1], m), q, q, P)
            return np.asarray(lo + r * (hi - lo), dtype=float)

    def _fly_states(
        self, m: int, r: Array | None, Q: Array, P: Array
    ) -> tuple[Array, Array, Array]:
        """One period of m from states Q (K, NS): its law's path (r None) or the path with each
        input at fraction r between its bounds → samples, positions, inputs before each sample."""
        core = self.core
        steps = self.p.samples.shape[-2] - 1
        mode = np.full(P.shape[0], m)
        if r is None:
            with np.errstate(all="ignore"):
                samples = np.asarray(core.simulate(mode, Q, P, steps, compiled=NUMBA), dtype=float)
                u = np.asarray(
                    core.decode(mode[:, None], samples[:, :-1], P[:, None, :]), dtype=float
                )
        else:
            law = r

            def f(q: Array) -> Array:
                return np.asarray(core.dynamics(q, self._law(m, q, P, law), P), dtype=float)

            samples = rk4(f, Q, np.asarray(core.period(P)) / steps, steps)
            u = self._law(m, samples[:, :-1], P[:, None, :], law)
        with np.errstate(all="ignore"):
            xy = np.asarray(core.positions(mode[:, None], samples, P[:, None, :]), dtype=float)
        return samples, xy, u

    def _outside(self, m: int, q: Array, u: Array) -> NDArray[np.bool_]:
        """(N,): at every sample q (N, S, NS), the inputs u (N, S, NU) leave what m allows."""
        P = self.p.params[:, None, :]
        with np.errstate(all="ignore"):
            lo, hi = self.core.ilaw(np.full(q.shape[:-1], m), q, q, P)
            tol = 1e-12 * (1.0 + np.maximum(np.abs(lo), np.abs(hi)))
            out = np.any((u < lo - tol) | (u > hi + tol), axis=-1)
        return np.asarray(np.all(out, axis=-1))

    def _explained_from(self, m: int, Q: Array, P: Array, xy: Array) -> Array:
        """(K,): how far paths xy (K, S + 1, 2) are from m's explanation from states Q (K, NS)."""
        steps = self.p.samples.shape[-2] - 1
        mode = np.full(Q.shape[0], m)
        with np.errstate(all="ignore"):
            if self.set_valued[m]:
                lo, hi = self.core.position_boxes(mode, Q, Q, P, steps)
                return np.asarray(box_distance(lo, hi, xy), dtype=float)
            samples = self.core.simulate(mode, Q, P, steps, compiled=NUMBA)
            own = self.core.positions(mode[:, None], samples, P[:, None, :])
        return _distance(self.core, np.asarray(own, dtype=float), xy)

    def _explained(self, m: int, xy: Array) -> Array:
        """(N,): how far paths xy (N, S + 1, 2) are from m's explanation from the same states."""
        if not self.set_valued[m]:
            return _distance(self.core, self.p.positions[:, m], xy)
        if m not in self._boxes:
            Q, P = self.p.states, self.p.params
            steps = self.p.samples.shape[-2] - 1
            with np.errstate(all="ignore"):
                self._boxes[m] = self.core.position_boxes(np.full(Q.shape[0], m), Q, Q, P, steps)
        lo, hi = self._boxes[m]
        return np.asarray(box_distance(lo, hi, xy), dtype=float)


def _result(
    model: Model,
    agent: str,
    p: Paths,
    sep: Array,
    counted: NDArray[np.bool_],
    within: NDArray[np.bool_],
    acc: Array,
) -> PairResult:
    """One agent type's rows of one pair → what was found: the closest counted state and counts."""
    i = int(np.argmin(np.where(counted, sep, np.inf)))
    witness = dict(zip(model.state_names, map(float, p.states[i]), strict=True))
    return PairResult(
        agent, float(acc[i]), int(counted.sum()), int(within.sum()), float(sep[i]), witness
    )


def _follow(
    core: Any, p: Paths, acc: Array, jobs: Sequence[tuple[PairResult, int, int, NDArray[np.int64]]]
) -> None:
    """Fill each result's kept-up periods, all jobs (rules mode, flown mode, rows) in one batch."""
    rules = np.concatenate([np.full(len(rows), m) for _, m, _, rows in jobs])
    flown = np.concatenate([np.full(len(rows), f) for _, _, f, rows in jobs])
    rows = np.concatenate([rows for *_, rows in jobs])
    flagged, apart = persist(
        core,
        p.samples[rows, flown, -1],
        p.samples[rows, rules, -1],
        p.params[rows],
        rules,
        flown,
        acc[rows],
    )
    start = 0
    for res, m, f, chosen in jobs:
        part = slice(start, start + len(chosen))
        start += len(chosen)
        res.flagged[m, f] = _latest(flagged[part])
        res.apart[m, f] = _latest(apart[part])


def _distance(core: Any, a: Array, b: Array) -> Array:
    """A generated core, sampled paths (..., S + 1, 2) → the monitors' distance (...), the
    core's ``DISTANCE`` (time-aligned or Hausdorff), NaN where a path overflowed; paths
    (K, S + 1, 2) of one shape by the monitors' numpy kernels (``verify.aligned_paths``,
    ``verify.hausdorff_paths``: the numbers of ``verify.aligned`` and ``verify.hausdorff``), never
    the compiled ones, whose start-up (numba's, ~1 s) would be most of ``rulec check``."""
    name = ver.distance_in(core)
    pa, pb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    with np.errstate(all="ignore"):
        if pa.ndim == 3 and pa.shape == pb.shape and pa.shape[-1] == 2:
            paths = ver.aligned_paths if name == "aligned" else ver.hausdorff_paths
            return np.asarray(paths(pa, pb), dtype=float)
        compare = ver.aligned if name == "aligned" else ver.hausdorff
        return np.asarray(compare(pa, pb), dtype=float)


def _latest(periods: NDArray[np.int64]) -> int | None:
    """The latest period over some states, None when one of them is 0 (never, within PERSIST)."""
    return None if (periods == 0).any() else int(periods.max())


def persist(
    core: Any,
    q_fly: Array,
    q_rule: Array,
    P: Array,
    rules: NDArray[np.int64],
    flown: NDArray[np.int64],
    acc: Array,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """States (K, NS) at the end of period 1, where the robot flew ``flown`` (K,) and the rules
    chose ``rules`` (K,) (``q_rule``: where ``rules`` took it), both kept up → (K,) the period,
    counting from 1, in which a monitor first flags the deviation, and (K,) the first period at
    whose end the robot is more than the accuracy from the rules' path; 0: not within PERSIST."""
    n = q_fly.shape[0]
    flagged = np.zeros(n, dtype=np.int64)
    apart = np.where(_gap(core, q_fly, q_rule, P, flown, rules) > acc, 1, 0)
    both = np.concatenate([flown, rules, rules])
    for k in range(2, PERSIST + 1):
        if flagged.all() and apart.all():
            break
        with np.errstate(all="ignore"):
            rows = np.concatenate([P, P, P])
            start = np.concatenate([q_fly, q_fly, q_rule])
            samples = core.simulate(both, start, rows, core.SUBSTEPS, compiled=NUMBA)
            xy = core.positions(both[:, None], samples, rows[:, None, :])
        sep = _distance(core, xy[n : 2 * n], xy[:n])
        flagged[(flagged == 0) & (sep > acc)] = k
        q_fly, q_rule = samples[:n, -1], samples[2 * n :, -1]
        apart[(apart == 0) & (_gap(core, q_fly, q_rule, P, flown, rules) > acc)] = k
    return flagged, apart


def _gap(
    core: Any, q1: Array, q2: Array, P: Array, m1: NDArray[np.int64], m2: NDArray[np.int64]
) -> Array:
    """(K,): the distance between the positions of states q1 (in modes m1) and q2 (in m2)."""
    with np.errstate(all="ignore"):
        d = core.positions(m1, q1, P) - core.positions(m2, q2, P)
    return np.asarray(np.hypot(d[:, 0], d[:, 1]), dtype=float)


# --- the finding --------------------------------------------------------------------------------


def finding(model: Model, pair: tuple[int, int], results: Sequence[PairResult]) -> Diagnostic:
    """One pair of modes, with what the search found for each agent type → its warning."""
    modes = list(model.modes)
    a, b = (modes[i] for i in pair)
    best = min(results, key=lambda r: r.separation)
    counted = sum(r.counted for r in results)
    share = sum(r.within for r in results) / counted
    sets = model.modes[a].set_valued or model.modes[b].set_valued
    near = (
        "a path of one comes within {} of the other's reachable set"
        if sets
        else "their paths come within {} of each other"
    ).format(_num(best.separation))
    message = (
        f"modes `{a}` and `{b}` cannot be told apart within one period: from one state {near} "
        f"(accuracy "
        f"{number(best.accuracy)}), at {share:.0%} of the {counted} states searched where their "
        f"laws differ; {_kept_up(modes, pair, results)}"
    )
    who = [r.agent for r in results]
    if len(who) < len(model.agents):
        word = "agent type" if len(who) == 1 else "agent types"
        message += f" (for {word} {names(who)})"
    return Diagnostic(
        "indistinguishable",
        "warning",
        message,
        model.modes[b].span,
        _hint(best.accuracy),
        (Related(model.modes[a].span, f"`{a}`, the other mode"),),
        _counterexample(model, a, b, best),
        tuple(_details(model, pair, results)),
    )


def _num(x: float) -> str:
    return number(round(x, 3))


def _kept_up(modes: Sequence[str], pair: tuple[int, int], results: Sequence[PairResult]) -> str:
    """What a deviation kept up period after period does, in both directions, over agent types."""
    parts = []
    for rules, flown in (pair, pair[::-1]):
        got = [r.flagged[rules, flown] for r in results if (rules, flown) in r.flagged]
        if not got:
            continue
        what = f"`{modes[flown]}` flown for `{modes[rules]}`"
        if any(g is None for g in got):
            parts.append(
                f"{what} is not flagged within {PERSIST} periods from some of those states"
            )
        else:
            parts.append(f"{what} is flagged by period {max(g for g in got if g is not None)}")
    if not parts:  # a set-valued law: its paths are not followed past one period
        return "a robot flying one where the rules choose the other is not flagged there"
    return "kept up, " + " and ".join(parts)


def _hint(acc: float) -> str:
    return (
        "lengthen the period, verify several periods together (`window N`), or make the two "
        "laws differ more; measurement noise narrows the "
        "margin further: with position errors up to 3σ on each axis, the measured start and every "
        f"sample may stray by 3σ√2, so a deviation is flagged for sure only where it exceeds the "
        f"accuracy {number(acc)} by more than that"
    )


def _counterexample(model: Model, a: str, b: str, best: PairResult) -> dict[str, Any]:
    return {
        "modes": [a, b],
        "agent": best.agent,
        "state": best.witness,
        "separation": best.separation,
        "accuracy": best.accuracy,
        "params": dict(model.values(best.agent)),
    }


def _details(model: Model, pair: tuple[int, int], results: Sequence[PairResult]) -> list[str]:
    """A table per agent type (closest separation, share within accuracy, the witness state),
    what was searched, and how far a kept-up deviation takes the robot from the rules' path."""
    rows = [
        [
            r.agent,
            _num(r.separation),
            f"{r.within} of {r.counted}",
            ", ".join(f"{s} = {_num(v)}" for s, v in r.witness.items()),
        ]
        for r in results
    ]
    out = table(["agent type", "closest", "within accuracy", "state at the closest"], rows)
    box = search_box(model, results[0].agent)
    ranges = ", ".join(f"{s} in [{_num(lo)}, {_num(hi)}]" for s, (lo, hi) in box.items())
    n = samples_per_agent(len(model.modes))
    out.append(
        f"searched: {n} random states per agent type at its parameter values ({ranges} "
        f"for `{results[0].agent}`); states where a law becomes the other within the period "
        "do not count"
    )
    modes = list(model.modes)
    apart = []
    for rules, flown in (pair, pair[::-1]):
        got = [r.apart[rules, flown] for r in results if (rules, flown) in r.apart]
        if got and all(g is not None for g in got):
            latest = max(g for g in got if g is not None)
            apart.append(
                (f"period {latest} for `{modes[flown]}` flown for `{modes[rules]}`", latest)
            )
    if apart:
        out.append(
            "kept up, a deviation takes the robot more than the accuracy from the rules' path by "
            + " and ".join(p for p, _ in apart)
            + "; "
            + _window_advice(model.window, model.distance, max(n for _, n in apart))
        )
    return out


def _window_advice(window: int, distance: str, latest: int) -> str:
    """What the ruleset's ``window`` makes of a deviation that leaves the accuracy of the rules'
    path by period ``latest`` (counted from 1), and the window that would follow it that far.
    The end of a period is one of the samples the time-aligned distance compares; the Hausdorff
    distance may stay smaller, so only ``aligned`` is sure to see the gap."""
    aligned = "" if distance == "aligned" else " with `distance aligned`"
    if window > 1 and window >= latest:
        return (
            f"with `window {window}` the monitors verify {window} periods together from the "
            f"state measured at the window's start, so{aligned} they flag it by period {latest} "
            "wherever what they know of the sub-events leaves the rules no other sequence of modes"
        )
    how = "each period alone" if window == 1 else f"only {window} periods together"
    return (
        f"but the monitors verify {how}, from the state measured at its start, so they flag it "
        "only once it reaches a state from which the two laws part by more than the accuracy; "
        f"`window {max(latest, 2)}`{aligned} (LANGUAGE.md §4.9) would follow it over "
        f"{max(latest, 2)} periods from one measured state and flag it by period {latest}"
    )
