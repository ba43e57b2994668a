"""The integration kernels of generated monitors against independent oracles.

- ``numeric.wrap`` (its fmod replaced by one exact subtraction for angles within two turns)
  against the definition computed one value at a time with ``math.fmod``, bit for bit. Mutants
  killed: the fold at ``z > 2 pi`` instead of ``z >= 2 pi`` (2 pi - pi - ... at exactly one turn),
  and the fast range widened to (-4 pi, 4 pi) (``z + 2 pi`` is then needed below -2 pi).
- ``core.simulate`` (the per-mode kernel, one array per state: rulec.runtime.integrate.rk4_modes)
  against the reference RK4 over the batch closed loop ``core.deriv`` (every mode's law by
  ``np.where``), bit for bit, on mixed modes, several blocks, broadcast batches. Mutants killed: a
  row integrated under another row's mode, a block boundary off by one row.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.runtime import integrate, jit
from rulec.runtime import numeric as num

ROOT = Path(__file__).resolve().parent.parent
RULESETS = sorted((ROOT / "rulesets").glob("*.rules"))


@pytest.fixture(autouse=True)
def _numpy_kernels(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """The numpy kernel (the compiled one: tests/test_integration_compiled.py)."""
    monkeypatch.setenv("RULEC_KERNELS", "numpy")
    jit.compiled.cache_clear()
    yield
    jit.compiled.cache_clear()


def wrap_oracle(a: float) -> float:
    """The definition: pi - fmod(pi - a, 2 pi) into (-pi, pi], NaN if a is not finite."""
    if not math.isfinite(a):
        return math.nan
    r = math.pi - math.fmod(math.pi - a, 2 * math.pi)
    if r <= -math.pi:
        return r + 2 * math.pi
    return r - 2 * math.pi if r > math.pi else r


def _bits(x: float) -> int:
    return int(np.float64(x).view(np.int64))


TURNS = [k * math.pi for k in range(-9, 10)]
NEAR = [math.nextafter(t, d) for t in TURNS for d in (-math.inf, math.inf)] + TURNS


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.one_of(st.floats(), st.floats(-20, 20), st.sampled_from(NEAR)), min_size=1, max_size=40
    )
)
def test_wrap_equals_its_definition(values: list[float]) -> None:
    got = num.wrap(np.array(values))
    for v, g in zip(values, got.tolist(), strict=True):
        want = wrap_oracle(v)
        assert (math.isnan(g) and math.isnan(want)) or _bits(g) == _bits(want), (v, g, want)


def test_wrap_at_the_turns() -> None:
    """Every multiple of pi, its neighbours, in one batch (the fast path) and one at a time."""
    for v in NEAR:
        want = wrap_oracle(v)
        assert _bits(num.wrap(np.array([v]))[0]) == _bits(want), v
        assert _bits(float(num.wrap(v))) == _bits(want), v
    fast = [v for v in NEAR if -3 * math.pi < v <= math.pi]
    got = num.wrap(np.array(fast))
    assert [_bits(g) for g in got.tolist()] == [_bits(wrap_oracle(v)) for v in fast]


def _reference(core, mode, Q0, P, n):  # type: ignore[no-untyped-def]
    """The reference RK4 over the batch closed loop (every mode's law, chosen by np.where)."""
    return integrate.rk4(lambda q: core.deriv(mode, q, P), Q0, core.period(P) / n, n)


def _situation(core, rng: np.random.Generator, b: int):  # type: ignore[no-untyped-def]
    scale = np.array([1e3, 1e3, 4.0, 20.0, 100.0, 5.0][: core.N_STATES])
    Q0 = rng.standard_normal((b, core.N_STATES)) * np.resize(scale, core.N_STATES)
    P = core.PARAMS[rng.integers(0, len(core.AGENT_TYPES), b)]
    return rng.integers(0, core.N_MODES, b), Q0, P


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.stem)
def test_simulate_equals_the_reference_rk4(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    core = rulec.load_monitor(path).core
    rng = np.random.default_rng(7)
    monkeypatch.setattr(integrate, "BLOCK", 37)  # several blocks per mode
    mode, Q0, P = _situation(core, rng, 200)
    got = core.simulate(mode, Q0, P, 5)
    want = _reference(core, mode, Q0, P, 5)
    assert got.shape == want.shape == (200, 6, core.N_STATES)
    assert np.array_equal(got, want, equal_nan=True)
    one = core.simulate(int(mode[3]), Q0[3], P[3], 5)  # one row, no batch axis
    assert np.array_equal(one, want[3], equal_nan=True)
    grid = core.simulate(mode.reshape(20, 10), Q0.reshape(20, 10, -1), P[0], 2)  # (20, 10) batch
    ref = _reference(core, mode.reshape(20, 10), Q0.reshape(20, 10, -1), P[0], 2)
    assert grid.shape == (20, 10, 3, core.N_STATES) and np.array_equal(grid, ref, equal_nan=True)


def test_a_mode_out_of_range_is_refused() -> None:
    core = rulec.load_monitor(ROOT / "rulesets" / "planet.rules").core
    with pytest.raises(ValueError, match=r"mode 3 is not a mode index \(0 .. 2\)"):
        core.simulate(np.array([0, 3]), np.zeros((2, 4)), core.PARAMS[:2])


def test_an_empty_batch_has_no_samples() -> None:
    core = rulec.load_monitor(ROOT / "rulesets" / "planet.rules").core
    out = core.simulate(np.zeros(0, dtype=int), np.zeros((0, 4)), core.PARAMS[:0], 3)
    assert out.shape == (0, 4, 4)


def test_without_numba_simulate_runs_the_numpy_kernel(monkeypatch: pytest.MonkeyPatch) -> None:
    """numba absent (its import fails) under RULEC_KERNELS=auto: the numpy kernel, no warning."""
    import builtins

    real = builtins.__import__

    def no_numba(name: str, *args: object, **kwargs: object) -> object:
        if name == "numba" or name.startswith("numba."):
            raise ImportError("No module named 'numba'")
        return real(name, *args, **kwargs)  # type: ignore[arg-type]

    core = rulec.load_monitor(ROOT / "rulesets" / "planet.rules").core
    mode, Q0, P = _situation(core, np.random.default_rng(1), 50)
    want = core.simulate(mode, Q0, P, 4)  # the numpy kernel (this module's fixture)
    monkeypatch.setattr(builtins, "__import__", no_numba)
    monkeypatch.setenv("RULEC_KERNELS", "auto")
    jit.compiled.cache_clear()
    assert np.array_equal(core.simulate(mode, Q0, P, 4), want, equal_nan=True)
    assert not jit.compiled()
