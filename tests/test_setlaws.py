"""Set-valued control laws: the reachable-set prediction against dense sampling of the inputs.

The oracle is independent of the generated code: a small numpy evaluator of the Model's expression
trees (:func:`evaluate_batch`) and a fine RK4 of its own, driven by input signals drawn within the
bounds (piecewise constant with many switches per period, and bang-bang extremes). Every sampled
path must lie inside the boxes of ``core.enclose`` at every sample time, hence be verified
(never ``misbehaving``); two mutants of the enclosure (no a-priori enclosure, the midpoint input
only) are killed by the same check.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rulec
from rulec import expr as ex
from rulec.model.ir import Model
from rulec.runtime import enclose as enc
from rulec.runtime import interval as iv
from rulec.runtime import numeric as num
from rulec.runtime import verify as ver
from rulec.runtime.integrate import rk4

Array = np.ndarray

UNICYCLE = """
ruleset unicycle
param v0 = 10, w = 3 deg/s
period 1.0
accuracy 1.0
state x, y, psi
input turn in -5 deg/s .. 5 deg/s
input v in 0 .. 20
pose x, y heading psi
dynamics {
  der x = v * cos(psi)
  der y = v * sin(psi)
  der psi = turn
}
region R = disc(radius 50)
mode Hold initial { turn in -w .. w  v in 8 .. 12 }
mode Free { turn in -5 deg/s .. 5 deg/s  v = v0 }
mode Straight { turn = 0  v = v0 }
rule Hold -> Free when R
rule Free -> Hold when not R
visibility { sensor range 200 }
"""

# speed as a state, acceleration and a turn rate that shrinks with speed as bounded inputs
SPEED = """
ruleset speed
param amax = 2, vmax = 30
period 2.0
accuracy 1.0
state x, y, psi, v
input a in -5 .. 5
input turn in -1 .. 1
pose x, y heading psi
let k = 0.2 / (1 + 0.05 * v)
dynamics {
  der x = v * cos(psi)
  der y = v * sin(psi)
  der psi = turn
  der v = a if v < vmax else min(a, 0)
}
region R = disc(radius 50)
mode Go initial { a in -amax .. amax  turn in -k .. k }
mode Brake { a in -amax .. -amax / 2  turn = 0 }
rule Go -> Brake when R
visibility { sensor range 200 }
"""


def _compile(tmp_path: Path, text: str, name: str) -> tuple[Model, Any]:
    path = tmp_path / f"{name}.rules"
    path.write_text(text)
    return rulec.load(path), rulec.load_monitor(path).core


@pytest.fixture(scope="module")
def unicycle(tmp_path_factory: pytest.TempPathFactory) -> tuple[Model, Any]:
    return _compile(tmp_path_factory.mktemp("uni"), UNICYCLE, "unicycle")


@pytest.fixture(scope="module")
def speed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Model, Any]:
    return _compile(tmp_path_factory.mktemp("speed"), SPEED, "speed")


# --- the oracle: an evaluator of expression trees and a fine RK4, both written here ---------------

UNARY: dict[str, Callable[[Array], Array]] = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "sqrt": np.sqrt,
    "abs": np.abs,
    "floor": np.floor,
    "round": np.round,
}


def evaluate_batch(e: ex.Expr, env: dict[str, Any], model: Model) -> Any:
    """A resolved expression over arrays: names from ``env`` (params, states, inputs) and lets."""
    r = lambda x: evaluate_batch(x, env, model)  # noqa: E731
    match e:
        case ex.Num(value=v) | ex.Bool(value=v):
            return v
        case ex.Ref(kind="constant", name=n):
            return ex.CONSTANTS[n]
        case ex.Ref(kind="let", name=n):
            return r(model.lets[n].expr)
        case ex.Ref(name=n):
            return env[n]
        case ex.Neg(arg=a):
            return -r(a)
        case ex.Arith(op=op, left=a, right=b):
            x, y = r(a), r(b)
            return {"+": x + y, "-": x - y, "*": x * y, "/": x / y}[op] if op != "^" else x**y
        case ex.Call(fn=fn, args=args):
            vals = [r(a) for a in args]
            if fn in UNARY:
                return UNARY[fn](vals[0])
            if fn == "min":
                return functools.reduce(np.minimum, vals)
            if fn == "max":
                return functools.reduce(np.maximum, vals)
            if fn == "clip":
                return np.minimum(np.maximum(vals[0], vals[1]), vals[2])
            if fn == "atan2":
                return np.arctan2(vals[0], vals[1])
            if fn == "hypot":
                return np.hypot(vals[0], vals[1])
            if fn == "wrap":
                return (vals[0] + np.pi) % (2 * np.pi) - np.pi
        case ex.Compare(ops=(op,), operands=(a, b)):
            x, y = r(a), r(b)
            return {"<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y}[op]
        case ex.And(left=a, right=b):
            return r(a) & r(b)
        case ex.Or(left=a, right=b):
            return r(a) | r(b)
        case ex.Not(arg=a):
            return ~r(a)
        case ex.Cond(then=t, test=c, orelse=o):
            return np.where(r(c), r(t), r(o))
    raise TypeError(type(e).__name__)


def _env(model: Model, agent: str, q: Array, u: Array | None = None) -> dict[str, Any]:
    env: dict[str, Any] = dict(model.values(agent))
    env.update({s: q[..., i] for i, s in enumerate(model.state_names)})
    if u is not None:
        env.update({n: u[..., i] for i, n in enumerate(model.input_names)})
    return env


def law_inputs(model: Model, mode: str, q: Array, r: Array, agent: str = "default") -> Array:
    """The inputs (N, NU) of a sampled signal: ``r`` (N, NU) in [0, 1] places each bounded input
    between its bounds at the current state; a fixed input follows its law."""
    m = model.modes[mode]
    env = _env(model, agent, q)
    out = np.empty((q.shape[0], len(model.inputs)))
    for i, name in enumerate(model.input_names):
        if name in m.bounds:
            lo, hi = (
                np.broadcast_to(evaluate_batch(b, env, model), q.shape[:1]) for b in m.bounds[name]
            )
            out[:, i] = lo + r[:, i] * (hi - lo)
        else:
            out[:, i] = np.broadcast_to(evaluate_batch(m.decoder[name], env, model), q.shape[:1])
    return out


@np.errstate(all="ignore")  # a random law may divide by 0 somewhere: such a path is dropped
def sampled_paths(
    model: Model,
    mode: str,
    q0: Array,
    n: int,
    seed: int,
    substeps: int = 20,
    fine: int = 40,
    switches: int = 25,
) -> Array:
    """``n`` paths (n, substeps + 1, NS) from q0 (NS,) under signals within the mode's bounds:
    a third bang-bang (each input at a bound, switching at random fine steps), a third
    piecewise uniform with ``switches`` switches, a third constant extremes (all corners
    cycled). RK4 with ``fine`` steps per sample step, the signal constant over each step."""
    rng = np.random.default_rng(seed)
    nu, steps = len(model.inputs), substeps * fine
    period = float(
        rulec.model.evaluate.evaluate(model.period, rulec.model.evaluate.Env(model.values()))
    )
    h = period / steps
    kinds = np.arange(n) % 3
    levels = rng.random((n, switches + 1, nu))
    levels[kinds == 0] = np.round(levels[kinds == 0])
    corners = (np.arange(n)[:, None] >> np.arange(nu)[None, :]) & 1
    levels[kinds == 2] = corners[kinds == 2][:, None, :]
    cuts = np.sort(rng.integers(0, steps, (n, switches)), axis=1)
    dyn = list(model.dynamics.values())

    def f(q: Array, u: Array) -> Array:
        env = _env(model, "default", q, u)
        return np.stack(
            [np.broadcast_to(evaluate_batch(e, env, model), q.shape[:1]) for e in dyn], axis=-1
        )

    q = np.repeat(np.asarray(q0, dtype=float)[None, :], n, axis=0)
    out = np.empty((n, substeps + 1, q.shape[1]))
    out[:, 0] = q
    for k in range(steps):
        piece = np.sum(cuts <= k, axis=1)
        r = levels[np.arange(n), piece]
        u = law_inputs(model, mode, q, r)  # the input is held over the step (a measurable signal)
        k1 = f(q, u)
        k2 = f(q + h / 2 * k1, u)
        k3 = f(q + h / 2 * k2, u)
        k4 = f(q + h * k3, u)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (k + 1) % fine == 0:
            out[:, (k + 1) // fine] = q
    return out


def _boxes(
    core: Any, model: Model, mode: str, q0: Array, substeps: int = 20
) -> tuple[Array, Array]:
    k = np.array([list(model.modes).index(mode)])
    P = core.param_rows(["default"])
    q = np.asarray(q0, dtype=float)[None, :]
    lo, hi = core.enclose(k, q, q, P, substeps)
    return lo[0], hi[0]


def _outside(paths: Array, lo: Array, hi: Array, tol: float = 1e-9) -> float:
    """How far (the largest excess over all paths, samples and states) the paths leave the boxes."""
    pad = tol * (1 + np.abs(paths))
    excess = np.maximum(lo - pad - paths, paths - hi - pad)
    return float(np.max(excess, initial=-np.inf))


STARTS = [np.array([0.0, 0.0, 0.3]), np.array([5.0, -3.0, 2.9]), np.array([0.0, 0.0, -1.5])]


@pytest.mark.parametrize("start", range(len(STARTS)))
@pytest.mark.parametrize("mode", ["Hold", "Free", "Straight"])
def test_unicycle_paths_lie_in_the_boxes(
    unicycle: tuple[Model, Any], mode: str, start: int
) -> None:
    model, core = unicycle
    q0 = STARTS[start]
    lo, hi = _boxes(core, model, mode, q0)
    paths = sampled_paths(model, mode, q0, 90, seed=start)
    assert _outside(paths, lo, hi) <= 0.0


@pytest.mark.parametrize("seed", range(4))
def test_speed_input_paths_lie_in_the_boxes(speed: tuple[Model, Any], seed: int) -> None:
    model, core = speed
    rng = np.random.default_rng(100 + seed)
    q0 = np.array(
        [rng.normal(0, 20), rng.normal(0, 20), rng.uniform(-np.pi, np.pi), rng.uniform(0, 32)]
    )
    for mode in model.modes:
        lo, hi = _boxes(core, model, mode, q0)
        paths = sampled_paths(model, mode, q0, 60, seed=seed)
        assert _outside(paths, lo, hi) <= 0.0, (mode, q0)


# A stopped vehicle (v = 0) or one heading along an axis starts with a derivative of no width in
# x or y; the a-priori enclosure once widened every state of a failing row, the speed with the
# position, so the position's sweep grew as fast as its box and the box became the whole line.
DEGENERATE = [
    np.array([0.0, 0.0, 0.3, 0.0]),
    np.array([0.0, 0.0, 0.0, 5.0]),
    np.array([0.0, 0.0, np.pi / 2, 0.5]),
]


@pytest.mark.parametrize("start", range(len(DEGENERATE)))
def test_a_derivative_of_no_width_still_gives_bounded_boxes(
    speed: tuple[Model, Any], start: int
) -> None:
    model, core = speed
    q0 = DEGENERATE[start]
    for mode in model.modes:
        lo, hi = _boxes(core, model, mode, q0)
        assert np.all(np.isfinite(lo) & np.isfinite(hi)), (mode, q0)
        # bounded by the motion the bounds allow: |v| <= v0 + amax * period, over a period
        reach = (q0[3] + 5 * 2.0) * 2.0
        assert np.all(np.abs(hi[:, :2] - q0[:2]) <= reach + 1e-6), (mode, q0)
        assert np.all(np.abs(lo[:, :2] - q0[:2]) <= reach + 1e-6), (mode, q0)
        paths = sampled_paths(model, mode, q0, 60, seed=start)
        assert _outside(paths, lo, hi) <= 0.0, (mode, q0)


def test_a_cooperative_path_is_never_misbehaving(unicycle: tuple[Model, Any]) -> None:
    """The measured path of every sampled signal is verified: its distance to the boxes is 0."""
    model, core = unicycle
    n = 60
    q0 = STARTS[0]
    paths = sampled_paths(model, "Hold", q0, n, seed=9)
    M = np.zeros((n, len(model.modes)), dtype=bool)
    M[:, 0] = True
    Q0 = np.repeat(q0[None, :], n, axis=0)
    within, distance = core.verify(M, Q0, core.param_rows(["default"] * n), paths[..., :2])
    assert within[:, 0].all() and (distance[:, 0] == 0).all()
    forced = M.copy()
    assert (ver.verdict(within, forced) != ver.MISBEHAVING).all()


def test_a_path_outside_the_bounds_is_flagged(unicycle: tuple[Model, Any]) -> None:
    """Hold allows 8 to 12 m/s: a path at 15 m/s is 3 m past the last box after one period."""
    _, core = unicycle
    t = np.linspace(0.0, 1.0, 21)
    measured = np.stack([15.0 * t, np.zeros_like(t)], axis=-1)[None]
    M = np.array([[True, False, False]])
    within, distance = core.verify(M, np.zeros((1, 3)), core.param_rows(["default"]), measured)
    assert not within[0, 0]
    assert distance[0, 0] == pytest.approx(3.0, abs=0.01)
    assert ver.verdict(within, M)[0] == ver.MISBEHAVING


def test_the_enclosure_is_not_absurdly_loose(unicycle: tuple[Model, Any]) -> None:
    """Over one period the boxes of the unicycle's position are at most 1.1 times as wide as the
    spread of the sampled paths (the bounding box of the reachable set, approached by the extremes),
    plus 1 cm."""
    model, core = unicycle
    for mode in ("Hold", "Free"):
        q0 = STARTS[0]
        lo, hi = _boxes(core, model, mode, q0)
        paths = sampled_paths(model, mode, q0, 300, seed=4)
        spread = paths[:, -1, :2].max(axis=0) - paths[:, -1, :2].min(axis=0)
        width = hi[-1, :2] - lo[-1, :2]
        assert np.all(width <= 1.1 * spread + 0.01), (mode, width, spread)


def test_a_fixed_law_encloses_its_own_rk4_path(unicycle: tuple[Model, Any]) -> None:
    """A mode without bounds keeps the RK4 point prediction; its interval enclosure holds it."""
    model, core = unicycle
    k = np.array([2])
    q = STARTS[1][None, :]
    P = core.param_rows(["default"])
    lo, hi = core.enclose(k, q, q, P, 20)
    path = core.simulate(k, q, P, 20)
    assert _outside(path, lo, hi) <= 0.0
    assert not model.modes["Straight"].set_valued and not core.SET_VALUED[2]


# --- random expression dynamics ----------------------------------------------------------------


def _random_term(rng: np.random.Generator, depth: int) -> str:
    leaves = ["x", "y", "z", "u1", "u2", "0.5", "c"]
    if depth == 0 or rng.random() < 0.25:
        return str(rng.choice(leaves))
    kind = rng.integers(0, 9)
    a, b = _random_term(rng, depth - 1), _random_term(rng, depth - 1)
    return [
        f"({a} + {b})",
        f"({a} - {b})",
        f"({a} * {b})",
        f"sin({a})",
        f"cos({a})",
        f"min({a}, {b})",
        f"abs({a})",
        f"({a} / (2 + {b} ^ 2))",
        f"({a} if {b} > 0 else 0.3 * {a})",
    ][kind]


def _random_ruleset(seed: int) -> str:
    rng = np.random.default_rng(seed)
    ders = [f"0.5 * sin({_random_term(rng, 3)}) + 0.3 * {_random_term(rng, 2)}" for _ in range(3)]
    lo1, lo2 = rng.uniform(-1, 0, 2)
    return f"""
ruleset random{seed}
param c = {rng.uniform(-1, 1):.3f}
period 1.0
accuracy 1.0
state x, y, z
input u1 in -2 .. 2
input u2 in -2 .. 2
pose x, y heading z
dynamics {{
  der x = {ders[0]}
  der y = {ders[1]}
  der z = clip({ders[2]}, -3, 3)
}}
region R = disc(radius 5)
mode A initial {{ u1 in {lo1:.3f} .. {lo1 + 1:.3f}  u2 in {lo2:.3f} .. 0.5 + 0.1 * abs(x) }}
mode B {{ u1 = 0.2 * y  u2 in -1 .. 1 }}
rule A -> B when R
visibility {{ sensor range 20 }}
"""


@pytest.mark.parametrize("seed", range(6))
def test_random_dynamics_paths_lie_in_the_boxes(tmp_path: Path, seed: int) -> None:
    model, core = _compile(tmp_path, _random_ruleset(seed), f"random{seed}")
    rng = np.random.default_rng(seed)
    for mode in ("A", "B"):
        q0 = rng.uniform(-1, 1, 3)
        lo, hi = _boxes(core, model, mode, q0)
        paths = sampled_paths(model, mode, q0, 45, seed=seed)
        finite = np.all(np.isfinite(paths), axis=(1, 2))
        assert _outside(paths[finite], lo, hi) <= 0.0, (seed, mode)


# --- mutants: the same check must fail -----------------------------------------------------------


def test_mutant_without_a_priori_enclosure_is_killed(
    unicycle: tuple[Model, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Using F(X_j) (the box at the start of the sub-step) instead of F(B) misses the motion
    within the sub-step: the extreme paths leave the boxes."""
    model, core = unicycle

    def no_a_priori(field: Any, lo: Array, hi: Array, s: Array, guess: Any) -> Any:
        f_lo, f_hi = field(lo, hi)
        return lo - 1e300, hi + 1e300, f_lo, f_hi

    monkeypatch.setattr(enc, "_a_priori", no_a_priori)
    lo, hi = _boxes(core, model, "Hold", STARTS[0])
    paths = sampled_paths(model, "Hold", STARTS[0], 90, seed=0)
    assert _outside(paths, lo, hi) > 1e-4


def test_mutant_midpoint_only_is_killed(unicycle: tuple[Model, Any]) -> None:
    """Predicting the midpoint input alone (the nominal law) does not hold the sampled paths."""
    model, core = unicycle
    k = np.array([0])
    q = STARTS[0][None, :]
    mid = core.simulate(k, q, core.param_rows(["default"]), 20)[0]
    paths = sampled_paths(model, "Hold", STARTS[0], 30, seed=1)
    assert _outside(paths, mid, mid) > 0.1


# --- the interval runtime against dense sampling --------------------------------------------------

IV_UNARY = [
    (iv.sin, np.sin),
    (iv.cos, np.cos),
    (iv.tan, np.tan),
    (iv.sqrt, np.sqrt),
    (iv.abs_, np.abs),
    (iv.floor, np.floor),
    (iv.round_, np.round),
    (iv.wrap, num.wrap),
    (iv.neg, np.negative),
]
IV_BINARY = [
    (iv.add, np.add),
    (iv.sub, np.subtract),
    (iv.mul, np.multiply),
    (iv.div, np.divide),
    (iv.atan2, np.arctan2),
    (iv.hypot, np.hypot),
    (iv.min_, np.minimum),
    (iv.max_, np.maximum),
    (iv.power, np.power),
]


def _intervals(rng: np.random.Generator, n: int, scale: float) -> tuple[Array, Array]:
    c = rng.normal(0, scale, n)
    w = np.abs(rng.normal(0, scale, n)) * (rng.random(n) < 0.8)
    return c - w, c + w


def _inside(points: Array, lo: Array, hi: Array) -> Array:
    ok = np.isnan(points) | ((points >= lo) & (points <= hi))
    return np.asarray(ok)


@pytest.mark.parametrize("fn, ref", IV_UNARY, ids=[f[0].__name__ for f in IV_UNARY])
def test_interval_functions_hold_every_sampled_value(fn: Any, ref: Any) -> None:
    rng = np.random.default_rng(5)
    for scale in (0.3, 3.0, 40.0):
        lo, hi = _intervals(rng, 400, scale)
        out_lo, out_hi = fn((lo, hi))
        t = rng.random((64, 1))
        pts = np.clip(lo * (1 - t) + hi * t, lo, hi)
        with np.errstate(all="ignore"):
            vals = ref(np.concatenate([pts, lo[None], hi[None]]))
        assert _inside(vals, out_lo, out_hi).all()


@pytest.mark.parametrize("fn, ref", IV_BINARY, ids=[f[0].__name__ for f in IV_BINARY])
def test_interval_operators_hold_every_sampled_value(fn: Any, ref: Any) -> None:
    rng = np.random.default_rng(6)
    for scale in (0.5, 4.0):
        a, b = _intervals(rng, 300, scale), _intervals(rng, 300, scale)
        if fn is iv.power:  # integer exponents, and real ones of positive bases
            b = (np.round(b[0]), np.round(b[0]))
            a2 = (np.abs(a[0]) + 0.1, np.abs(a[0]) + np.abs(a[1]) + 0.1)
            e2 = _intervals(rng, 300, 1.0)
            cases = [(a, b), (a2, e2)]
        else:
            cases = [(a, b)]
        for x, y in cases:
            out_lo, out_hi = fn(x, y)
            t, s = rng.random((48, 1)), rng.random((48, 1))
            px = np.clip(x[0] * (1 - t) + x[1] * t, x[0], x[1])
            py = np.clip(y[0] * (1 - s) + y[1] * s, y[0], y[1])
            with np.errstate(all="ignore"):
                vals = ref(px, py)
            assert _inside(vals, out_lo, out_hi).all()


def test_interval_division_by_an_interval_holding_zero_is_the_whole_line() -> None:
    lo, hi = iv.div((np.array([1.0]), np.array([2.0])), (np.array([-1.0]), np.array([1.0])))
    assert lo[0] == -math.inf and hi[0] == math.inf


def test_interval_sin_reaches_its_peaks() -> None:
    lo, hi = iv.sin((np.array([1.0]), np.array([2.0])))
    assert hi[0] == 1.0 and lo[0] <= math.sin(1.0)
    lo, hi = iv.cos((np.array([3.0]), np.array([3.3])))
    assert lo[0] == -1.0


def test_interval_comparisons_are_three_valued() -> None:
    a = (np.array([0.0, 0.0, 2.0]), np.array([1.0, 3.0, 3.0]))
    b = (np.array([2.0, 2.0, 0.0]), np.array([2.5, 2.5, 1.0]))
    can_t, can_f = iv.compare("<", a, b)
    assert can_t.tolist() == [True, True, False]
    assert can_f.tolist() == [False, True, True]


# --- the language: printer, dump, static errors --------------------------------------------------


def test_print_parse_round_trip(tmp_path: Path) -> None:
    from rulec.syntax.parser import parse
    from rulec.syntax.printer import print_ruleset

    tree, diags = parse(UNICYCLE, "u.rules")
    assert not diags and tree is not None
    text = print_ruleset(tree)
    assert "input turn in -5 deg/s .. 5 deg/s" in text
    assert "turn in -w .. w" in text and "v = v0" in text
    again, _ = parse(text, "u.rules")
    assert again is not None and again.decls == tree.decls


def test_dump_shows_bounds_and_domains(unicycle: tuple[Model, Any]) -> None:
    from rulec.dump import dump_model

    text = dump_model(unicycle[0])
    assert "input   turn in -5 deg/s .. 5 deg/s" in text
    assert "  Hold initial (set-valued): turn in -w .. w; v in 8 .. 12" in text
    assert "  Straight: turn = 0; v = v0" in text


def test_the_nominal_law_is_the_midpoint(unicycle: tuple[Model, Any]) -> None:
    model, _ = unicycle
    hold = model.modes["Hold"]
    assert set(hold.bounds) == {"turn", "v"} and hold.set_valued
    assert ex.unparse(hold.decoder["v"]) == "(8 + 12) / 2"


def _edit(old: str, new: str) -> str:
    assert old in UNICYCLE
    return UNICYCLE.replace(old, new, 1)


LAW_ERRORS = {
    "bounds out of order": (
        _edit("turn in -w .. w", "turn in w .. -w"),
        ("input-domain", 16, 29),
        "mode `Hold` bounds `turn` by 0.0523599 .. -0.0523599: the lower bound exceeds the "
        "upper bound",
        "write the smaller bound first",
    ),
    "domain out of order": (
        _edit("input v in 0 .. 20", "input v in 20 .. 0"),
        ("input-domain", 8, 12),
        "input `v` has the domain 20 .. 0: its lower bound exceeds its upper bound",
        "write the smaller bound first",
    ),
    "bound outside the domain": (
        _edit("v in 8 .. 12", "v in 8 .. 25"),
        ("input-domain", 16, 48),
        "mode `Hold` bounds `v` by `25`, outside its domain 0 .. 20",
        None,
    ),
    "fixed value outside the domain": (
        _edit("mode Straight { turn = 0", "mode Straight { turn = 1"),
        ("input-domain", 18, 24),
        "mode `Straight` sets `turn` to `1`, outside its domain -0.0872665 .. 0.0872665",
        None,
    ),
    "interval on a finite domain": (
        _edit("input v in 0 .. 20", "input v in {8, 10, 12}"),
        ("input-domain", 16, 38),
        "mode `Hold` bounds `v` by an interval, but `v` has the finite domain {8, 10, 12}",
        "declare `input v in LO .. HI`, or give `v` one value here",
    ),
    "pose reads a bounded input": (
        _edit("pose x, y heading psi", "pose x, y heading psi + turn * 1 s"),
        ("type", 9, 25),
        "the pose's heading reads input `turn`, which mode `Hold` bounds by an interval: the pose "
        "must be known from the state",
        "make the pose read a state that `turn` drives instead (`der STATE = ... turn ...`)",
    ),
    "altitude reads a bounded input": (
        _edit("pose x, y heading psi", "pose x, y heading psi altitude 1 m + v * 1 m"),
        ("type", 9, 38),
        "the pose's altitude reads input `v`, which mode `Hold` bounds by an interval: the pose "
        "must be known from the state",
        "make the pose read a state that `v` drives instead (`der STATE = ... v ...`)",
    ),
    "bound of another dimension": (
        _edit("turn in -w .. w", "turn in -w .. 3 m"),
        ("dimension", 16, 35),
        "mode `Hold` bounds input `turn` by a length, but the input is an angular rate",
        "`input turn in -5 deg/s .. 5 deg/s`",
    ),
    "domain reads the state": (
        _edit("input v in 0 .. 20", "input v in 0 .. x"),
        ("not-constant", 8, 17),
        None,
        None,
    ),
    "bound reads an input": (
        _edit("v in 8 .. 12", "v in 8 .. turn"),
        ("type", 16, 48),
        None,
        None,
    ),
}


@pytest.mark.parametrize("case", sorted(LAW_ERRORS))
def test_law_errors(case: str) -> None:
    from rulec.pipeline import front_end_text

    text, where, message, hint = LAW_ERRORS[case]
    fe = front_end_text(text, "t.rules")
    assert not fe.ok
    first = fe.diagnostics[0]
    assert (first.code, first.span.line, first.span.column) == where, first.message
    if message is not None:
        assert first.message == message
        assert first.hint == hint


def test_state_dependent_bounds_are_checked_by_z3(tmp_path: Path) -> None:
    text = _edit("turn in -w .. w", "turn in -w .. x").replace(
        "mode Free { turn in -5 deg/s .. 5 deg/s  v = v0 }",
        "mode Free { turn = 0  v = clip(x, 0, 30) }",
    )
    path = tmp_path / "z.rules"
    path.write_text(text)
    found = [d for d in rulec.check(path).diagnostics if d.code == "input-domain"]
    messages = sorted(d.message for d in found)
    assert len(messages) == 3, messages
    assert any("lower bound exceeds the upper bound" in m and "(when x = " in m for m in messages)
    assert any(m.startswith("mode `Hold` can bound input `turn` by `x` = ") for m in messages)
    assert any(
        m.startswith("mode `Free` can set input `v` to `clip(x, 0, 30)` = ") for m in messages
    )
    for d in found:  # the witness replays: the value is really outside, or the bounds reversed
        assert d.counterexample is not None and "x" in d.counterexample["state"]


# --- the checker's detectability with sets ------------------------------------------------------


def test_indistinguishable_with_a_set_is_a_real_witness(unicycle: tuple[Model, Any]) -> None:
    """Free's extreme turn flown where the rules choose Hold stays within Hold's boxes (Hold's
    speed range makes them wide): the warning's witness state replays through the monitor."""
    from rulec.checker.detect import check_detectability

    model, core = unicycle
    found = {tuple(d.counterexample["modes"]): d for d in check_detectability(model)}
    assert ("Hold", "Free") in found
    d = found["Hold", "Free"]
    assert "reachable set" in d.message
    assert "kept up, `Free` flown for `Hold` is not flagged within 20 periods" in d.message
    q = np.array([[d.counterexample["state"][s] for s in model.state_names]])
    P = core.param_rows(["default"])
    explained = []
    for turn in (-5.0, 5.0):  # Free flown at a corner: turn at a bound (outside Hold's), v = v0
        u = np.array([[math.radians(turn), 10.0]])
        path = rk4(functools.partial(_closed_loop, core, u, P), q, np.array([1.0 / 20]), 20)
        within, _ = core.verify(np.array([[True, False, False]]), q, P, path[..., :2])
        explained.append(bool(within[0, 0]))
    assert any(explained)


def _closed_loop(core: Any, u: Array, P: Array, q: Array) -> Any:
    return core.dynamics(q, u, P)


def test_far_apart_sets_are_told_apart(tmp_path: Path) -> None:
    from rulec.checker.detect import check_detectability

    text = _edit("v in 8 .. 12", "v in 1 .. 2").replace("accuracy 1.0", "accuracy 0.5")
    model, _ = _compile(tmp_path, text, "apart")
    pairs = {tuple(d.counterexample["modes"]) for d in check_detectability(model)}
    assert ("Hold", "Free") not in pairs and ("Hold", "Straight") not in pairs


# --- the simulator: monitors verify set-valued candidates ----------------------------------------

SIM_RULES = """
ruleset fleet
param v0 = 10
period 1.0
accuracy 2.0
state x, y, psi
input turn in -5 deg/s .. 5 deg/s
input v in 0 .. 20
pose x, y heading psi
dynamics {
  der x = v * cos(psi)
  der y = v * sin(psi)
  der psi = turn
}
region near = disc(radius 60)
mode Hold initial { turn in -3 deg/s .. 3 deg/s  v in 6 .. 14 }
mode Free { turn in -5 deg/s .. 5 deg/s  v = v0 }
mode Fast { turn = 0  v = 18 }
rule Hold -> Free when near
rule Free -> Hold when not near
visibility { sensor range 300 }
"""

SIM_SCENARIO = """
ruleset = "fleet.rules"
duration = 20.0
seed = 5
substeps = 20

[sensing]
noise = 0.2

[communication]
range = 1000.0

[[agent]]
name = "A"
state = { x = 0.0, y = 0.0, psi = 0.0 }

[[agent]]
name = "B"
state = { x = 150.0, y = 20.0, psi = 3.1 }

[[agent]]
name = "C"
state = { x = 40.0, y = -120.0, psi = 1.6 }
"""


def _simulate(tmp_path: Path, extra: str = "") -> Any:
    from rulec.sim.run import simulate_file

    (tmp_path / "fleet.rules").write_text(SIM_RULES)
    path = tmp_path / "fleet.toml"
    path.write_text(SIM_SCENARIO + extra)
    return simulate_file(path)


def _flagged(result: Any) -> dict[str, set[str]]:
    """Target → the observers that called it misbehaving in some period."""
    out: dict[str, set[str]] = {}
    for (obs, tgt), trace in result.monitors.items():
        if "misbehaving" in list(trace.verdicts):
            out.setdefault(tgt, set()).add(obs)
    return out


def test_simulated_cooperative_fleet_is_never_misbehaving(tmp_path: Path) -> None:
    """The agents fly random signals within their laws' bounds (constant extremes among them):
    no monitor ever calls one misbehaving, under noise (σ = 0.2, m = 0.85 < accuracy 2). Verified
    by the midpoint's path alone (the mutant of a monitor without set verification), the
    extremes of Hold's speed are 4 m off after a period, and they are flagged."""
    result = _simulate(tmp_path)
    assert _flagged(result) == {}
    modes = {result.mode_names[m] for m in np.unique(result.modes)}
    assert {"Hold", "Free"} <= modes  # both set-valued laws were flown and verified
    assert sum(len(t.verdicts) for t in result.monitors.values()) > 50


def test_simulated_robot_stuck_outside_the_bounds_is_flagged(tmp_path: Path) -> None:
    stuck = '\n[[agent]]\nname = "D"\nstate = { x = 0.0, y = 200.0, psi = 0.0 }\n'
    stuck += 'behavior = { kind = "stuck", mode = "Fast", from = 0.0 }\n'
    result = _simulate(tmp_path, stuck)
    flagged = _flagged(result)
    assert set(flagged) == {"D"} and flagged["D"] >= {"A", "B"}


def test_an_enclosure_that_cannot_be_closed_is_never_cooperative(tmp_path: Path) -> None:
    """`der x = v / z` from z = 0: the divisor interval holds 0, the boxes are the whole line;
    the candidate is within accuracy (nothing is excluded) but not resolved, so the period is
    `uncertain`, not `cooperative`."""
    text = (
        UNICYCLE.replace("state x, y, psi", "state x, y, psi, z")
        .replace("der x = v * cos(psi)", "der x = v / z")
        .replace("der psi = turn", "der psi = turn\n  der z = 0")
    )
    _, core = _compile(tmp_path, text, "blowup")
    q = np.array([[0.0, 0.0, 0.3, 0.0]])
    P = core.param_rows(["default"])
    measured = np.zeros((1, 21, 2))
    found = core.verify_sets(np.array([0]), q, None, P, measured)
    assert found.within.tolist() == [True] and found.resolved.tolist() == [False]
    within = np.array([[True, False, False]])
    forced = within.copy()
    assert ver.verdict(within, forced, np.array([[False, True, True]]))[0] == ver.UNCERTAIN
    q1 = np.array([[0.0, 0.0, 0.3, 1.0]])  # away from 0 the same law is bounded
    assert core.verify_sets(np.array([0]), q1, None, P, measured).resolved.tolist() == [True]
