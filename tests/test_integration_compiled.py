"""The compiled integration kernels (numba) against oracles of the same functions, and against
the numpy kernel.

A generated monitor has two compiled kernels. The row kernel ``_rows`` computes what the numpy
kernel computes, in the same order, except that ``tan atan2 hypot`` and ``^`` are the C library's
(numpy's vector loops round some results differently in the last bit; sin, cos, sqrt and fmod
agree). The lanes kernel ``_lanes`` (what ``simulate`` runs compiled) computes what ``_rows``
computes, except that ``sin cos atan2`` are rulec.runtime.vmath's, and a row where one of them, or
``wrap``, left its domain is the row kernel's. So:

- on every operation of the language at every pair of edge values, and on random rulesets (the
  strategy of tests/test_differential.py) with states at the float edges, the row kernel's samples
  equal those of the reference interpreter whose ``tan atan2 hypot ^`` are the C library's (through
  ctypes), and the lanes kernel's those of the interpreter whose ``sin cos atan2`` are also
  vmath's, in plain Python, row by row the C library's where the row left vmath's domain; bit for
  bit (mutants killed: a stage step h/2 where it is h, by the random rulesets; wrap's fold above pi
  at another bound, min keeping the later of equal values (-0 and 0), by the edges; in the lanes
  kernel, the domain test of sin or of wrap dropped, wrap's bound raised, the select of max
  reversed, sqrt for ^ 0.5 without its -inf and -0 cases, 1 / (x + 0) for ^ -1, by the edges with
  each operation the law of a mode of its own);
- on the shipped rulesets its samples are the numpy kernel's within TOLERANCE (relative, per
  sample, one period), and the verdicts of core.verify and of a swarm are identical.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import importlib.util
import math
import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_differential import EDGES, OPERATIONS, load_monitor, rulesets, same_bits, state_value

import rulec
from rulec import expr as ex
from rulec.codegen.printer import is_literal
from rulec.model import evaluate as ev
from rulec.pipeline import front_end_text
from rulec.runtime import integrate, jit, vmath

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("numba") is None, reason="numba is not installed"
)
ROOT = Path(__file__).resolve().parent.parent
RULESETS = sorted((ROOT / "rulesets").glob("*.rules"))
EXAMPLES = int(os.environ.get("RULEC_COMPILED_EXAMPLES", "8"))  # ~3 s of numba compile each
TOLERANCE = 1e-9
"""|compiled - numpy| <= TOLERANCE * (1 + |numpy|) for every sample of one period."""


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Monitors (and numba's machine code beside them) go to a scratch cache, not the user's."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RULEC_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture
def kernels(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[str], None]]:
    """kernels("numpy" | "compiled") switches the path for what follows."""

    def use(value: str) -> None:
        monkeypatch.setenv("RULEC_KERNELS", value)
        jit.compiled.cache_clear()

    yield use
    jit.compiled.cache_clear()


# --- the oracle: the reference interpreter with the C library's functions ---------------------

_LIBM = ctypes.CDLL(ctypes.util.find_library("m"))
for _name in ("tan", "atan2", "hypot", "pow"):
    getattr(_LIBM, _name).restype = ctypes.c_double
    getattr(_LIBM, _name).argtypes = [ctypes.c_double] * (1 if _name == "tan" else 2)


def _c_power(a: float, b: float) -> float:
    """numeric.power's special exponents, else the C library's pow."""
    if b == 2.0:
        return a * a
    if b == -1.0:
        return math.copysign(math.inf, a) if a == 0 else 1.0 / a
    if b == 0.5:
        return math.inf if a == -math.inf else (math.sqrt(a) if a >= 0 else math.nan) + 0.0
    return float(_LIBM.pow(a, b))


@pytest.fixture
def c_library(monkeypatch: pytest.MonkeyPatch) -> None:
    """The interpreter's tan, atan2, hypot and ^ computed by the C library."""
    monkeypatch.setitem(ev.FUNCTIONS, "tan", lambda x: float(_LIBM.tan(x)))
    monkeypatch.setitem(ev.FUNCTIONS, "atan2", lambda y, x: float(_LIBM.atan2(y, x)))
    monkeypatch.setitem(ev.FUNCTIONS, "hypot", lambda x, y: float(_LIBM.hypot(x, y)))
    monkeypatch.setattr(ev, "_pow", _c_power)


Simulate = Callable[..., Any]
"""A compiled kernel's samples: (core, modes (B,), Q0 (B, NS), P (B, NP), substeps) → (B, n + 1,
NS)."""


def _row_kernel(core: Any, mode: Any, Q0: Any, P: Any, n: int) -> Any:
    kernel = integrate.compiled(core._rows)
    return integrate.rk4_rows(kernel, core.N_MODES, mode, Q0, P, core.period(P) / n, n)[0]


def _lanes_kernel(core: Any, mode: Any, Q0: Any, P: Any, n: int) -> Any:
    return core.simulate(mode, Q0, P, n)


KERNELS = {"rows": _row_kernel, "lanes": _lanes_kernel}


@pytest.fixture(params=sorted(KERNELS))
def compiled_kernel(
    request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch, c_library: None
) -> tuple[Simulate, Simulate]:
    """A compiled kernel and its oracle: ``ev.simulate`` with the C library's functions, and for
    the lanes kernel with vmath's ``sin cos atan2`` where no call of the row's left their domain
    (nor ``wrap`` its range), in either arm of an ``if`` or side of ``and``/``or``."""
    if request.param == "rows":
        return _row_kernel, ev.simulate
    libm = dict(ev.FUNCTIONS)
    left, running = [False], [False]  # a call left vmath's domain; a kernel's call is evaluated

    def vector(name: str, ok: Callable[..., bool]) -> Callable[..., float]:
        fn = getattr(vmath, name)

        def call(*args: float) -> float:
            if not running[0]:
                return libm[name](*args)
            if not ok(*args):
                left[0] = True
                return libm[name](*args)
            return float(fn(*args))

        return call

    def wrap(a: float) -> float:
        z = math.pi - a
        if running[0] and not -2 * math.pi < z < 4 * math.pi:
            left[0] = True
        return libm["wrap"](a)

    lanes = {
        "sin": vector("sin", vmath.trig_ok),
        "cos": vector("cos", vmath.trig_ok),
        "atan2": vector("atan2", vmath.atan2_ok),
        "wrap": wrap,
    }
    lazy = ev.evaluate

    def eager(e: Any, env: Any) -> Any:
        """ev.evaluate, every arm of an ``if`` and both sides of ``and``/``or`` computed too: the
        kernel computes them all, so a function of an arm not taken may leave its domain. What
        the generator computes (parameters, the period, literal sub-expressions: no state in
        the environment, or an expression of literals) takes the C library's functions, as it
        did when the monitor was generated."""
        parts: tuple[Any, ...] = ()
        if isinstance(e, ex.Cond):
            parts = (e.test, e.then, e.orelse)
        elif isinstance(e, ex.And | ex.Or | ex.Implies):
            parts = (e.left, e.right)
        before, running[0] = running[0], bool(env.state) and not is_literal(e)
        try:
            for part in parts:
                lazy(part, env)
            return lazy(e, env)
        finally:
            running[0] = before

    def oracle(*args: Any, **kwargs: Any) -> Any:
        left[0] = False
        with monkeypatch.context() as mp:
            for name, fn in lanes.items():
                mp.setitem(ev.FUNCTIONS, name, fn)
            mp.setattr(ev, "evaluate", eager)
            out = ev.simulate(*args, **kwargs)
        return ev.simulate(*args, **kwargs) if left[0] else out

    return _lanes_kernel, oracle


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.function_scoped_fixture,
    ],
)
@given(text=rulesets(), data=st.data())
def test_compiled_equals_the_interpreter_of_the_c_library(
    text: str,
    data: st.DataObject,
    kernels: Callable[[str], None],
    compiled_kernel: tuple[Simulate, Simulate],
) -> None:
    run, oracle = compiled_kernel
    fe = front_end_text(text, "diff.rules")
    if not fe.ok or fe.model is None:
        return  # refused rulesets: tests/test_differential.py
    model = fe.model
    kernels("compiled")
    core = load_monitor(text).core
    agents = [data.draw(st.sampled_from(list(model.agents))) for _ in range(4)]
    states = [{q: data.draw(state_value) for q in model.state_names} for _ in agents]
    modes = [data.draw(st.sampled_from(model.mode_names)) for _ in agents]
    Q = np.array([[q[x] for x in model.state_names] for q in states])
    k = np.array([model.mode_names.index(m) for m in modes])
    got = run(core, k, Q, core.param_rows(agents), 3)
    for i, (agent, q, mode) in enumerate(zip(agents, states, modes, strict=True)):
        want = oracle(model, mode, q, agent, 3)
        assert same_bits(got[i], [[row[x] for x in model.state_names] for row in want]), (i, mode)


def test_every_operation_at_the_float_edges_compiled(
    kernels: Callable[[str], None], compiled_kernel: tuple[Simulate, Simulate]
) -> None:
    """One RK4 step of der o_k = u_k from o_k = -0 (x and y fixed: their der is -0): o_k(T) is a
    function of u_k's bits alone, the sign of a zero among them."""
    outs = [f"o{k}" for k in range(len(OPERATIONS))]
    laws = "  ".join(f"u{k} = {op}" for k, op in enumerate(OPERATIONS))
    text = "\n".join(
        [
            "ruleset edges",
            "period 1.0",
            "accuracy 1.0",
            f"state x, y, {', '.join(outs)}",
            *(f"input u{k}" for k in range(len(OPERATIONS))),
            "pose x, y heading 0",
            "dynamics { der x = -0  der y = -0  "
            + "  ".join(f"der {o} = u{k}" for k, o in enumerate(outs))
            + " }",
            f"mode M initial {{ {laws} }}",
        ]
    )
    fe = front_end_text(text + "\n", "edges.rules")
    assert fe.ok and fe.model is not None, [d.message for d in fe.diagnostics]
    kernels("compiled")
    core = load_monitor(text + "\n").core
    pairs = [(a, b) for a in EDGES for b in EDGES]
    Q = np.full((len(pairs), 2 + len(outs)), -0.0)
    Q[:, :2] = pairs
    run, oracle = compiled_kernel
    got = run(core, np.zeros(len(pairs), dtype=np.int64), Q, core.param_row(), 1)[:, -1]
    for row, (a, b) in enumerate(pairs):
        start = {"x": a, "y": b, **dict.fromkeys(outs, -0.0)}
        want = oracle(fe.model, "M", start, substeps=1)[-1]
        for k, op in enumerate(OPERATIONS):
            assert same_bits(got[row, 2 + k], want[f"o{k}"]), (op, a, b, got[row, 2 + k])


LANE_EDGES = [*EDGES, 7.0, -10.0, 4e5, -9e5, -1.3175474520837605]
"""EDGES, with angles outside wrap's range, sines' arguments either side of the lanes kernel's
domain bound (rulec.runtime.vmath.TRIG_LIMIT), and an argument whose cos in vmath and in the C
library differ in the last bit."""
ALONE = [*OPERATIONS, "x ^ 2", "x ^ 0.5", "x ^ -1", "x ^ 3", "sin(x) if x < 10 else cos(y)"]
"""OPERATIONS, with the powers whose special exponent the lanes kernel chooses when compiled, and
an ``if`` whose arm not taken may leave vmath's domain (the row is then the row kernel's)."""


def test_each_operation_alone_at_the_float_edges_compiled(
    kernels: Callable[[str], None], compiled_kernel: tuple[Simulate, Simulate]
) -> None:
    """As above, with each operation the law of a mode of its own, so that a row computes one
    operation: the lanes kernel takes a row back to the row kernel for that operation's
    arguments alone (a wrap of -10 where nothing else leaves vmath's domain, a max of -0 and 0
    where no atan2 of two zeros is computed)."""
    modes = [
        f"mode M{k}{' initial' if k == 0 else ''} {{ u = {op} }}" for k, op in enumerate(ALONE)
    ]
    text = "\n".join(
        [
            "ruleset alone",
            "period 1.0",
            "accuracy 1.0",
            "state x, y, o",
            "input u",
            "pose x, y heading 0",
            "dynamics { der x = -0  der y = -0  der o = u }",
            *modes,
        ]
    )
    fe = front_end_text(text + "\n", "alone.rules")
    assert fe.ok and fe.model is not None, [d.message for d in fe.diagnostics]
    kernels("compiled")
    core = load_monitor(text + "\n").core
    pairs = [(a, b) for a in LANE_EDGES for b in LANE_EDGES]
    mode = np.repeat(np.arange(len(ALONE)), len(pairs))
    Q = np.full((mode.size, 3), -0.0)
    Q[:, :2] = np.tile(np.array(pairs), (len(ALONE), 1))
    run, oracle = compiled_kernel
    got = run(core, mode, Q, core.param_row(), 1)[:, -1, 2]
    for row, (k, (a, b)) in enumerate(zip(mode.tolist(), Q[:, :2].tolist(), strict=True)):
        want = oracle(fe.model, f"M{k}", {"x": a, "y": b, "o": -0.0}, substeps=1)[-1]["o"]
        assert same_bits(got[row], want), (ALONE[k], a, b, got[row], want)


# --- against the numpy kernel ---------------------------------------------------------------


def _situation(core: Any, rng: np.random.Generator, b: int) -> tuple[Any, Any, Any]:
    scale = np.resize(np.array([2e3, 2e3, 3.0, 15.0]), core.N_STATES)
    Q0 = rng.standard_normal((b, core.N_STATES)) * scale
    Q0[:, 3 % core.N_STATES] = np.abs(Q0[:, 3 % core.N_STATES])
    return (
        rng.integers(0, core.N_MODES, b),
        Q0,
        core.PARAMS[rng.integers(0, len(core.AGENT_TYPES), b)],
    )


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.stem)
def test_compiled_samples_and_verdicts_are_the_numpy_kernels(
    path: Path, kernels: Callable[[str], None]
) -> None:
    core = rulec.load_monitor(path).core
    mode, Q0, P = _situation(core, np.random.default_rng(3), 300)
    kernels("numpy")
    want = core.simulate(mode, Q0, P)
    M = np.ones((300, core.N_MODES), dtype=bool)
    pos = core.predict(M, Q0, P)
    measured = pos[np.arange(300), mode] + np.random.default_rng(4).normal(
        0, core.accuracy(P)[:, None, None] / 2, pos[:, 0].shape
    )
    within_n, dist_n = core.verify(M, Q0, P, measured)
    kernels("compiled")
    got = core.simulate(mode, Q0, P)
    assert np.all(np.abs(got - want) <= TOLERANCE * (1 + np.abs(want)))
    within_c, dist_c = core.verify(M, Q0, P, measured)
    assert np.array_equal(within_c, within_n)
    assert np.allclose(dist_c, dist_n, rtol=TOLERANCE, atol=TOLERANCE)


def test_a_swarm_has_the_same_verdicts_on_both_paths(kernels: Callable[[str], None]) -> None:
    from rulec.pipeline import load
    from rulec.sim.campaign import swarm
    from rulec.sim.comm import RangeLinks
    from rulec.sim.monitors import monitors_for, step_together
    from rulec.sim.world import World

    ruleset = ROOT / "rulesets" / "planet.rules"
    model, monitor = load(ruleset), rulec.load_monitor(ruleset)

    def run(value: str) -> list[Any]:
        kernels(value)
        scenario = swarm(ruleset, model, 60, 5)
        world = World(scenario, model, monitor)
        monitors = monitors_for(world, monitor, False, False)
        rng = np.random.default_rng(11)
        out = []
        for k in range(4):
            snap, v = step_together(world, monitors, k, lambda xy: RangeLinks(xy, 1500.0), rng)
            out.append((snap.positions, v.verdict, v.candidates, v.distances))
        return out

    numpy_run, compiled_run = run("numpy"), run("compiled")
    for (pn, vn, cn, dn), (pc, vc, cc, dc) in zip(numpy_run, compiled_run, strict=True):
        assert np.array_equal(vn, vc) and np.array_equal(cn, cc)
        assert np.allclose(pn, pc, rtol=TOLERANCE, atol=TOLERANCE)
        assert np.allclose(dn, dc, rtol=TOLERANCE, atol=TOLERANCE)


# --- numba's cache beside the generated module ---------------------------------------------

_PROBE = """
import sys
import numpy as np
import rulec
m = rulec.load_monitor(sys.argv[1])
assert "numba" not in sys.modules, "numba imported before the first integration"
q = {s: 1.0 for s in m.core.STATES}
print(repr(m.simulate(m.MODES[0], q)[-1].tolist()))
from rulec.runtime import integrate
stats = integrate.lanes(m.core._lanes).stats
print(sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))
print(m.core.__file__)
"""


def _probe(path: Path, cache: Path) -> tuple[str, int, int, Path]:
    env = {**os.environ, "RULEC_CACHE": str(cache), "RULEC_KERNELS": "compiled"}
    run = subprocess.run(
        [sys.executable, "-W", "error", "-c", _PROBE, str(path)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    last, counts, where = run.stdout.strip().splitlines()
    hits, misses = (int(c) for c in counts.split())
    return last, hits, misses, Path(where)


def test_numba_caches_the_kernel_beside_the_cached_monitor_and_an_edit_recompiles(
    tmp_path: Path,
) -> None:
    rules = tmp_path / "rs" / "mine.rules"
    rules.parent.mkdir()
    shutil.copy(ROOT / "rulesets" / "example1.rules", rules)
    cache = tmp_path / "cache"
    first, hits, misses, where = _probe(rules, cache)
    assert (hits, misses) == (0, 1) and where.parent.parent == cache
    assert list((where.parent / "__pycache__").glob("core._lanes-*.nbc"))
    again, hits, misses, _ = _probe(rules, cache)
    assert (again, hits, misses) == (first, 1, 0)  # from numba's cache, not compiled again
    text = rules.read_text(encoding="utf-8")
    assert "period 1.0" in text
    rules.write_text(text.replace("period 1.0", "period 2.0", 1), encoding="utf-8")
    edited, hits, misses, moved = _probe(rules, cache)
    assert (hits, misses) == (0, 1) and moved != where and edited != first


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.stem)
@pytest.mark.parametrize("path_kind", ["numpy", "compiled"])
def test_simulate_xy_is_simulate_with_its_positions_and_last_states(
    path: Path, path_kind: str, kernels: Callable[[str], None]
) -> None:
    """core.simulate_xy against core.simulate on the same path (the oracle: its samples, their
    states xy and their last sample), bit for bit, over 300 rows (blocks of 16 and a partial
    one) with the samples of the first 37 kept (across a block's end), for an adjacent pair of
    states and a reversed one. Mutants of the template killed: the y position written from x,
    the last states taken from the last stage's state instead of the step's result; of
    rk4_rows: the samples of every row kept (``full`` ignored)."""
    core = rulec.load_monitor(path).core
    mode, Q0, P = _situation(core, np.random.default_rng(5), 300)
    kernels(path_kind)
    want = core.simulate(mode, Q0, P, 4)
    for xy in [(0, 1), (1, 0)]:
        samples, positions, ends = core.simulate_xy(mode, Q0, P, xy, 4, 37)
        assert samples.shape == (37, 5, core.N_STATES) and samples.flags.c_contiguous
        assert same_bits(samples, want[:37])
        assert positions.flags.c_contiguous and same_bits(positions, want[..., list(xy)])
        assert ends.flags.c_contiguous and same_bits(ends, want[:, -1])


_RENAMED = """
import sys
import numpy as np
from pathlib import Path
from rulec.codegen.loader import _import
core = _import(Path(sys.argv[1]), sys.argv[2]).core
Q, P = np.zeros((5, core.N_STATES)), core.param_rows(["default"] * 5)
print(repr(core.simulate(np.zeros(5, dtype=np.int64), Q, P).tolist()))
"""


def test_a_kernel_cached_under_another_module_name_is_compiled_again(tmp_path: Path) -> None:
    """The same core.py imported under a new name (its package regenerated in place where only
    other files changed): numba's cache beside it holds the kernel of the old name, whose load
    fails with ModuleNotFoundError; the kernel is compiled again, with the same samples (the
    mutant that keeps the stale entry fails the second run)."""
    package = tmp_path / "pkg"
    shutil.copytree(
        ROOT / "generated" / "example1", package, ignore=shutil.ignore_patterns("__pycache__")
    )
    env = {**os.environ, "RULEC_KERNELS": "compiled"}

    def run(name: str) -> str:
        done = subprocess.run(
            [sys.executable, "-W", "error", "-c", _RENAMED, str(package), name],
            capture_output=True,
            text=True,
            env=env,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout

    first = run("rulec_monitor_first")
    assert list((package / "__pycache__").glob("core._lanes-*.nbi"))
    assert run("rulec_monitor_second") == first
    assert run("rulec_monitor_second") == first  # now cached under the new name


def test_a_package_generated_for_another_vmath_is_never_taken_from_numbas_cache(
    tmp_path: Path,
) -> None:
    """A package whose ``_VMATH`` is not this rulec's vmath (one written by an older rulec and
    never regenerated): numba's cache knows the kernel's source only, not the vmath it inlined,
    so the lanes kernel is compiled in the process and neither read from the cache nor written
    to it; its samples are those of the package as generated now (the mutant that caches it
    anyway leaves a cache entry)."""
    package = tmp_path / "pkg"
    shutil.copytree(
        ROOT / "generated" / "example1", package, ignore=shutil.ignore_patterns("__pycache__")
    )
    core = package / "core.py"
    text = core.read_text(encoding="utf-8")
    assert f'_VMATH = "{vmath.key()}"' in text
    core.write_text(text.replace(vmath.key(), "0" * 16), encoding="utf-8")
    env = {**os.environ, "RULEC_KERNELS": "compiled"}
    done = subprocess.run(
        [sys.executable, "-W", "error", "-c", _RENAMED, str(package), "rulec_monitor_other"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert not list((package / "__pycache__").glob("core._lanes-*.nb[ic]"))
    fresh = tmp_path / "fresh"
    shutil.copytree(
        ROOT / "generated" / "example1", fresh, ignore=shutil.ignore_patterns("__pycache__")
    )
    again = subprocess.run(
        [sys.executable, "-W", "error", "-c", _RENAMED, str(fresh), "rulec_monitor_fresh"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert again.returncode == 0 and again.stdout == done.stdout
