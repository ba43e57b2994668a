"""The controlled integration of predictions (rulec.runtime.controlled) against the reference
scheme: RK4 with S steps, as the reference interpreter (rulec.model.evaluate.simulate) defines it
and as the generated ``core.simulate_xy`` runs it.

The guarantee: every row either fell back (ε = 0, positions and last states bit for bit the
reference kernel's) or every sample of its positions is within its ε of the reference path.
Mutants, each checked by hand against these tests (the test that kills it in brackets):

- ε := 0, or no rounding allowance (ROUNDING := 0) [the interpreter and kernel tests];
- SAFETY := 1 or 0.5 [the kernel test: planet rows need a ratio of error to ‖A − B‖ up to ~1.5];
- B integrated with the step of A (n steps of H) [the interpreter and kernel tests: ε = 0];
- no fallback (every row kept) [the budget test];
- the fallback from the controlled samples, not the reference [the budget test];
- a Hermite weight off (h10 = u³ − 2u² − u, or h01 with +2u³) [the cubic test];
- the interpolation step k off by one, or u from the next step [the cubic test];
- the slope at the last step point left out (f_n := f_{n-1}) [the kernel tests];
- steps() = ceil(S / 5) (odd n) or None only for S = 1 [the steps test].
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_differential import load_monitor, rulesets, same_bits

import rulec
from rulec import expr as ex
from rulec.model import evaluate as ev
from rulec.model.ir import AgentType, Model
from rulec.monitoring import position_states
from rulec.pipeline import front_end_text, load
from rulec.runtime import controlled, jit

ROOT = Path(__file__).resolve().parent.parent
RULESETS = sorted((ROOT / "rulesets").glob("*.rules"))
SPEED = {"adsb": 300.0, "colregs": 15.0, "planet": 30.0}  # the largest speed drawn (m/s)
EXAMPLES = int(os.environ.get("RULEC_CONTROLLED_EXAMPLES", "10"))  # ~2 s each
TOLERANCE = 1e-9
"""|compiled - numpy| <= TOLERANCE * (1 + |numpy|) (tests/test_integration_compiled.py)."""


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Monitors go to a scratch cache; the numpy kernels (the compiled path: its own test)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RULEC_CACHE", str(tmp_path_factory.mktemp("cache")))
        mp.setenv("RULEC_KERNELS", "numpy")
        jit.compiled.cache_clear()
        yield
    jit.compiled.cache_clear()


def _situation(
    model: Model, core: Any, rng: np.random.Generator, b: int
) -> tuple[Any, Any, Any, list[dict[str, float]]]:
    """b rows: modes, states (positions within 2 km, any heading, speeds up to SPEED), and
    parameter rows of an agent type with every parameter scaled by a factor in [0.5, 2] (the
    parameters defined from others recomputed); with each row's parameter values by name."""
    names = model.state_names
    Q = np.empty((b, len(names)))
    for j, s in enumerate(names):
        if s in ("psi", "theta"):
            Q[:, j] = rng.uniform(-np.pi, np.pi, b)
        elif s == "v":
            Q[:, j] = rng.uniform(0.0, SPEED.get(model.name, 30.0), b)
        else:
            Q[:, j] = rng.uniform(-2e3, 2e3, b)
    agents = list(model.agents)
    rows, values = [], []
    for _ in range(b):
        agent = agents[int(rng.integers(len(agents)))]
        scaled = {k: v * rng.uniform(0.5, 2.0) for k, v in model.agents[agent].overrides.items()}
        base = dict(model.values(agent))
        scaled |= {k: base[k] * rng.uniform(0.5, 2.0) for k in _free_params(model)}
        p = core.param_row(agent, scaled)
        rows.append(p)
        values.append(dict(zip(core.PARAM_NAMES, p.tolist(), strict=True)))
    return rng.integers(0, core.N_MODES, b), Q, np.array(rows), values


def _free_params(model: Model) -> list[str]:
    """The parameters given as literals (not defined from others)."""
    return [
        n for n, p in model.params.items() if not any(r.kind == "param" for r in ex.refs(p.expr))
    ]


def _interpreted(model: Model, mode: str, q: dict[str, float], values: dict[str, float]) -> Any:
    """The reference interpreter's samples (S + 1, NS) of one row under parameter ``values``."""
    agent = AgentType("row", {}, values, None)
    row_model = dataclasses.replace(model, agents={**model.agents, "row": agent})
    samples = ev.simulate(row_model, mode, q, "row", 20)
    return np.array([[s[x] for x in model.state_names] for s in samples])


def _check_rows(
    core: Any,
    mode: Any,
    Q: Any,
    P: Any,
    xy: tuple[int, int],
    want: Any,
    finite: bool = False,
    resolved: Any = None,
) -> Any:
    """controlled_by_mode on the rows against the reference positions ``want`` (B, S + 1, 2):
    every row fell back (ε = 0, the reference kernel's bits) or is within its ε; → ε (B,). With
    ``finite``, only the rows whose reference path is finite are compared (a reference path may
    leave a law's domain, e.g. x ^ 0.5 below x = 0, at a stage that A and B never visit: there
    the controlled path is finite and the reference NaN; not covered, LANGUAGE.md). With
    ``resolved`` (B,), only the rows whose reference path moves by at most their ε when its
    step is doubled (a law the reference resolves) are compared."""
    pos, err, ends = controlled.controlled_by_mode(core, mode, Q, P, 20, xy)
    _, ref_pos, ref_ends = core.simulate_xy(mode, Q, P, xy, 20, 0)
    assert pos.shape == ref_pos.shape and err.shape == (len(mode),) and ends.shape == Q.shape
    back = err == 0
    assert same_bits(pos[back], ref_pos[back]) and same_bits(ends[back], ref_ends[back])
    assert np.all(np.isfinite(err)) and np.all(err >= 0)
    with np.errstate(all="ignore"):  # the rows that fell back may hold inf and NaN
        miss = np.sqrt(((pos - want) ** 2).sum(axis=-1)).max(axis=-1)
    kept = ~back & np.isfinite(want).all(axis=(1, 2)) if finite else ~back
    if resolved is not None:  # (B,): how far the reference moves at twice its step
        kept &= resolved <= err
    bad = np.flatnonzero(kept & ~(miss <= err))
    assert bad.size == 0, (bad[:5], miss[bad[:5]], err[bad[:5]])
    return err


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.stem)
def test_within_its_error_of_the_reference_interpreter(path: Path) -> None:
    """60 random rows per shipped ruleset against the reference interpreter's RK4 of S = 20."""
    model, core = load(path), rulec.load_monitor(path).core
    xy = position_states(model)
    assert xy is not None
    mode, Q, P, values = _situation(model, core, np.random.default_rng(17), 60)
    want = np.array(
        [
            _interpreted(
                model, model.mode_names[m], dict(zip(model.state_names, q, strict=True)), v
            )
            for m, q, v in zip(mode.tolist(), Q.tolist(), values, strict=True)
        ]
    )
    err = _check_rows(core, mode, Q, P, xy, want[..., list(xy)])
    assert np.count_nonzero(err) > len(err) // 4  # a clip saturated then not: the reference


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.stem)
def test_within_its_error_of_the_reference_kernel(path: Path) -> None:
    """4,000 random rows per shipped ruleset against ``core.simulate_xy`` (the reference RK4,
    bit for bit the interpreter's: tests/test_differential.py)."""
    model, core = load(path), rulec.load_monitor(path).core
    xy = position_states(model)
    assert xy is not None
    mode, Q, P, _ = _situation(model, core, np.random.default_rng(23), 4000)
    _, want, _ = core.simulate_xy(mode, Q, P, xy, 20, 0)
    err = _check_rows(core, mode, Q, P, xy, want)
    assert np.count_nonzero(err) > len(err) // 4


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.filter_too_much,
    ],
)
@given(text=rulesets(), data=st.data())
def test_random_rulesets_within_their_error(text: str, data: st.DataObject) -> None:
    """Random rulesets (tests/test_differential.py: literals at the float edges; any law, with
    wrap clip min max abs floor round if atan2 tan / ^), 8 rows of states from [-10, 10] and
    every float, against the reference interpreter. A row whose law changes branch is the
    reference's (e.g. u = round(y) from y = -6.47 under der y = u, error 0.44 against ε 0.083
    when it was kept). Mutant killed (by hand, RULEC_CONTROLLED_EXAMPLES=200): the test of an
    ``if`` not recorded; wrap's turns, clip's index or the codes compared at the first stage of
    each step only are not found here in 200 examples (the next test kills them)."""
    fe = front_end_text(text, "diff.rules")
    assume(fe.ok and fe.model is not None)  # refused rulesets: tests/test_differential.py
    assert fe.model is not None
    model, core = fe.model, load_monitor(text).core
    xy = position_states(model)
    assert xy == (0, 1)
    value = st.one_of(st.floats(-10, 10), st.floats(), st.floats(-10, 10))
    agents = [data.draw(st.sampled_from(list(model.agents))) for _ in range(8)]
    states = [{q: data.draw(value) for q in model.state_names} for _ in agents]
    modes = [data.draw(st.integers(0, core.N_MODES - 1)) for _ in agents]
    Q = np.array([[q[x] for x in model.state_names] for q in states])
    P = core.param_rows(agents)
    want = [
        ev.simulate(model, model.mode_names[m], q, a, 20)
        for m, q, a in zip(modes, states, agents, strict=True)
    ]
    ref = np.array([[[s["x"], s["y"]] for s in w] for w in want])
    # Outside the premise: a law the reference's own step does not resolve (its path moves by more
    # than the row's ε when that step is doubled: cos(x ^ 2) at x = 80, where A and B agreed by
    # chance within ε/2 and missed by 0.12 against ε 0.11), LANGUAGE.md "Integration".
    coarse = [
        ev.simulate(model, model.mode_names[m], q, a, 10)
        for m, q, a in zip(modes, states, agents, strict=True)
    ]
    half = np.array([[[s["x"], s["y"]] for s in w] for w in coarse])
    with np.errstate(all="ignore"):
        moved = np.sqrt(((ref[:, ::2] - half) ** 2).sum(axis=-1)).max(axis=-1)
    _check_rows(core, np.array(modes), Q, P, xy, ref, finite=True, resolved=moved)


STIFF = """ruleset stiff
param k = 40
period 1.0
accuracy 1.0
state x, y
input u
pose x, y heading 0
dynamics { der x = u  der y = -k * y }
mode M initial { u = -k * x }
agent slow { k = 0.5 }
"""


def test_rows_past_the_budget_are_the_reference_rows() -> None:
    """der = -k q with k = 40: RK4 with H = T / 4 (k H = 10) is unstable, ε is far past
    BUDGET · accuracy, and those rows are the reference kernel's bit for bit with ε = 0; the rows
    of k = 0.5 in the same batch are controlled (ε > 0) and within ε of the reference."""
    core = load_monitor(STIFF).core
    rng = np.random.default_rng(5)
    P = core.param_rows(["default", "slow"] * 50)
    Q = rng.uniform(-10.0, 10.0, (100, 2))
    mode = np.zeros(100, dtype=np.int64)
    pos, err, ends = controlled.controlled_by_mode(core, mode, Q, P, 20, (0, 1))
    _, ref_pos, ref_ends = core.simulate_xy(mode, Q, P, (0, 1), 20, 0)
    stiff = np.arange(100) % 2 == 0
    assert np.all(err[stiff] == 0) and np.all(err[~stiff] > 0)
    assert same_bits(pos[stiff], ref_pos[stiff]) and same_bits(ends[stiff], ref_ends[stiff])
    miss = np.sqrt(((pos - ref_pos) ** 2).sum(axis=-1)).max(axis=-1)
    assert np.all(miss[~stiff] <= err[~stiff])
    assert np.all(err[~stiff] <= controlled.BUDGET * 1.0)


def test_steps() -> None:
    """n: the smallest even number ≥ S / 5; None where n ≥ S (S = 1, 2), for S = 1 .. 200."""
    assert controlled.steps(20) == 4 and controlled.steps(10) == 2 and controlled.steps(21) == 6
    assert controlled.steps(1) is None and controlled.steps(2) is None
    assert controlled.steps(3) == 2 and controlled.steps(100) == 20
    for s in range(1, 201):
        n = min(m for m in range(2, 2 * s + 2, 2) if 5 * m >= s)
        assert controlled.steps(s) == (None if n >= s else n), s
    with pytest.raises(ValueError, match="substeps must be at least 1, not 0"):
        controlled.steps(0)


@pytest.mark.parametrize("substeps", [1, 2])
def test_where_steps_is_none_every_row_is_the_reference(substeps: int) -> None:
    """S = 1, 2 (steps None): the reference kernel's rows bit for bit, ε = 0; an empty batch has
    empty results of the right shapes (mutant killed: the controlled scheme with n = S)."""
    core = rulec.load_monitor(ROOT / "rulesets" / "planet.rules").core
    model = load(ROOT / "rulesets" / "planet.rules")
    mode, Q, P, _ = _situation(model, core, np.random.default_rng(3), 50)
    pos, err, ends = controlled.controlled_by_mode(core, mode, Q, P, substeps, (0, 1))
    _, ref_pos, ref_ends = core.simulate_xy(mode, Q, P, (0, 1), substeps, 0)
    assert same_bits(pos, ref_pos) and same_bits(ends, ref_ends) and np.all(err == 0)
    empty = controlled.controlled_by_mode(core, mode[:0], Q[:0], P[:0], 20, (0, 1))
    assert [a.shape for a in empty] == [(0, 21, 2), (0,), (0, 4)]


@pytest.mark.parametrize(("substeps", "m"), [(20, 4), (20, 2), (21, 6), (7, 2), (5, 5)])
def test_the_interpolant_of_a_cubic_is_the_cubic(substeps: int, m: int) -> None:
    """Step points and slopes of cubics c(t) → hermite(...) at t_i = i T / S is c(t_i) (the
    interpolant reproduces cubics), at step points bit for bit."""
    rng = np.random.default_rng(substeps * 10 + m)
    coef = rng.normal(size=(3, 2, 4))  # 3 rows, x and y, a + b t + c t² + d t³
    T = np.array([1.0, 2.0, 0.5])
    tk = T[:, None] * np.arange(m + 1) / m

    def c(t: Any) -> Any:
        return sum(coef[:, None, :, j] * t[..., None] ** j for j in range(4))

    def dc(t: Any) -> Any:
        return sum(j * coef[:, None, :, j] * t[..., None] ** (j - 1) for j in range(1, 4))

    wt = controlled.weights(substeps, m)
    got = controlled.hermite(c(tk), dc(tk), T / m, wt)
    ti = T[:, None] * np.arange(substeps + 1) / substeps
    assert np.allclose(got, c(ti), rtol=0, atol=1e-12)
    points = np.flatnonzero(wt.exact)
    assert same_bits(got[:, points], c(tk)[:, wt.step[points]])
    assert np.array_equal(wt.exact, np.arange(substeps + 1) * m % substeps == 0)


# --- the compiled path ------------------------------------------------------------------------

needs_numba = pytest.mark.skipif(
    importlib.util.find_spec("numba") is None, reason="numba is not installed"
)


def _kernels(monkeypatch: pytest.MonkeyPatch, value: str) -> None:
    monkeypatch.setenv("RULEC_KERNELS", value)
    jit.compiled.cache_clear()


@needs_numba
@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.stem)
def test_both_paths_agree(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """2,000 random rows per shipped ruleset: the numpy and the compiled path fall back on the
    same rows, and their positions, ε and last states agree within TOLERANCE (the compiled RK4's
    atan2 hypot tan ^ are the C library's: a last bit may differ, tests/test_integration_compiled
    .py; here they rarely do, in a last state's heading; the interpolation and ε are the same
    operations: the next test). Mutants killed: the compiled slopes written at stage 1 instead of
    0, or without the extra evaluation (the last slope of the step before); B's step H in the
    compiled path."""
    model, core = load(path), rulec.load_monitor(path).core
    xy = position_states(model)
    assert xy is not None
    mode, Q, P, _ = _situation(model, core, np.random.default_rng(29), 2000)
    _kernels(monkeypatch, "numpy")
    want = controlled.controlled_by_mode(core, mode, Q, P, 20, xy)
    _kernels(monkeypatch, "compiled")
    got = controlled.controlled_by_mode(core, mode, Q, P, 20, xy)
    assert np.array_equal(got[1] == 0, want[1] == 0)
    for g, w in zip(got, want, strict=True):
        assert np.all(np.abs(g - w) <= TOLERANCE * (1 + np.abs(w)))
    assert np.count_nonzero(got[1]) > 1000


@needs_numba
def test_the_compiled_interpolation_is_the_numpy_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """Random step points and slopes (NaN, infinities and signed zeros among them) → the compiled
    interpolate_and_estimate gives hermite's positions and estimate's ε bit for bit. Mutants
    killed: a maximum that drops a NaN (``e > d`` alone), a sum in another order
    (w3 · (H · f) as (w3 · H) · f), the exact samples interpolated."""
    _kernels(monkeypatch, "compiled")
    from rulec.runtime.interpolate import interpolate_and_estimate

    rng = np.random.default_rng(31)
    B = 400
    special = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e308, 5e-324])

    def solution(m: int) -> Any:
        y = rng.normal(0, 1e3, (B, m + 1, 2))
        f = rng.normal(0, 30, (B, m + 1, 2))
        for a in (y, f):
            hit = rng.random(a.shape) < 0.01
            a[hit] = rng.choice(special, hit.sum())
        return y, f

    (ya, fa), (yb, fb) = solution(4), solution(2)
    H = rng.uniform(0.1, 10, B)
    wa, wb = controlled.weights(20, 4), controlled.weights(20, 2)
    pos, err = np.empty((B, 21, 2)), np.empty(B)
    interpolate_and_estimate(
        ya, fa, H, wa.step, wa.exact, wa.w, yb, fb, 2 * H, wb.step, wb.exact, wb.w, pos, err
    )
    a = controlled.hermite(ya, fa, H, wa)
    b = controlled.hermite(yb, fb, 2 * H, wb)
    assert same_bits(pos, a) and same_bits(err, controlled.estimate(a, b))
    assert np.isnan(err).sum() > 10 and np.isfinite(err).sum() > 100


BRANCHY = """ruleset branchy
period 1.0
accuracy 1000.0
state x, y
input u
pose x, y heading 0
dynamics { der x = 1  der y = u }
mode Window initial { u = 1 if x > 0.45 and x < 0.55 else 0 }
mode Wrap { u = wrap(4 * x) }
mode Clip { u = clip(x, 0.3, 0.7) }
mode Round { u = round(x / 4) }
"""
"""x = x0 + t exactly: each stage of A (H = 1/4) and of B (2H) reads x at x0 + k H / 2."""
BRANCH_CODES = {
    "Window": lambda x: [(x > 0.45) & (x < 0.55)],
    "Wrap": lambda x: [np.ceil((4 * x - np.pi) / (2 * np.pi))],
    "Clip": lambda x: [x > 0.3, x > 0.7],
    "Round": lambda x: [np.round(x / 4)],
}
"""The branches of each mode's law as functions of x (an oracle written apart from the kernels;
wrap(a) jumps where a = pi + 2 pi k)."""


@pytest.mark.parametrize("kernels", ["numpy", "compiled"])
def test_rows_whose_law_changes_branch_are_the_reference_rows(
    kernels: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Rows from x0 in [-1, 2] under laws of x alone: a row falls back (ε = 0) exactly where the
    oracle's branch at some x0 + k H / 2 (k = 0 .. 8, the stages of A; B's are among them)
    differs from that at x0. Mutants killed: wrap's turns, clip's max index, round's value or
    the test of an ``if`` not recorded (rulec.runtime.branches or Emitter.note); the codes
    compared at the first stage of each step only (the Window rows whose x0 + (2k + 1) H / 2
    alone falls in the window); ``kinked`` ignored in controlled_by_mode. Not killed: B's codes
    left out (x of B's stages is among A's here)."""
    if kernels == "compiled" and importlib.util.find_spec("numba") is None:
        pytest.skip("numba is not installed")
    _kernels(monkeypatch, kernels)
    core = load_monitor(BRANCHY).core
    x0 = np.random.default_rng(37).uniform(-1.0, 2.0, 600)
    stages = x0[:, None] + np.arange(9) * 0.125
    for m, name in enumerate(core.MODES):
        codes = BRANCH_CODES[name](stages)
        want = np.any([np.any(c != c[:, :1], axis=1) for c in codes], axis=0)
        Q = np.c_[x0, np.zeros_like(x0)]
        mode = np.full(x0.size, m, dtype=np.int64)
        P = core.param_rows(["default"] * x0.size)
        _, err, _ = controlled.controlled_by_mode(core, mode, Q, P, 20, (0, 1))
        assert np.array_equal(err == 0, want), (name, np.flatnonzero((err == 0) != want)[:5])
        assert 20 < np.count_nonzero(want) < x0.size - 20
