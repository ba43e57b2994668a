"""The compiled verification (rulec.runtime.distances, the kernels of verify.distance_of) against
the numpy reference: the distances bit for bit (NaN equal to NaN) on random paths with the float
range's edges, and the verdicts and box searches of whole swarms identical with
``RULEC_KERNELS=numpy`` and ``compiled`` (their distances to 1e-9 m: the compiled integration's
paths differ from numpy's in the last bits).

Mutants these tests kill (each tried by hand on the kernels): the Hausdorff distance of one
direction only (``_directed(a, c, b, r)`` alone); the early break taken on ``d < worst`` before
``near`` is updated (``near`` left at inf, the break loses the row's minimum); the full search
without its NaN tests (a NaN sample ignored, the kernel then gives a number where numpy gives
NaN); the aligned distance's samples offset by one (``b[r, i - 1]``); rows ignored (row c of b
taken for a[c]).
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rulec.api import load_monitor
from rulec.pipeline import load
from rulec.runtime import jit
from rulec.runtime import verify as ver
from rulec.sim.campaign import swarm
from rulec.sim.comm import RangeLinks
from rulec.sim.monitors import PeriodVerdicts, monitors_for, step_together
from rulec.sim.world import World

HAS_NUMBA = importlib.util.find_spec("numba") is not None
needs_numba = pytest.mark.skipif(not HAS_NUMBA, reason="numba is not installed")
needs_compiled = pytest.mark.skipif(
    not HAS_NUMBA or jit.choice() == "numpy",
    reason="the compiled path is off (numba absent or RULEC_KERNELS=numpy)",
)
ROOT = Path(__file__).resolve().parent.parent
PLANET = ROOT / "rulesets" / "planet.rules"
EDGES = [0.0, -0.0, 1e308, -1e308, 5e-324, math.inf, -math.inf, math.nan]


@pytest.fixture(autouse=True)
def _fresh() -> Iterator[None]:
    jit.compiled.cache_clear()
    yield
    jit.compiled.cache_clear()


def same(got: Any, want: Any) -> bool:
    """Equal bit for bit, a NaN equal to any NaN."""
    g, w = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    both_nan = np.isnan(g) & np.isnan(w)
    return g.shape == w.shape and bool(np.all(both_nan | (g.view(np.int64) == w.view(np.int64))))


@st.composite
def path_pairs(draw: st.DrawFn) -> tuple[Any, Any, Any]:
    """Paths a (C, S, 2), measured paths b (B, S', 2) near them (or anywhere), and rows (C,);
    some coordinates at the float range's edges."""
    c, nb = draw(st.integers(1, 12)), draw(st.integers(1, 6))
    s, s2 = draw(st.integers(1, 9)), draw(st.integers(1, 9))
    coord = st.floats(-1e3, 1e3) | st.sampled_from(EDGES)
    b = draw(hnp.arrays(np.float64, (nb, s2, 2), elements=coord))
    rows = draw(hnp.arrays(np.int64, (c,), elements=st.integers(0, nb - 1)))
    if s == s2 and draw(st.booleans()):  # near the measured paths: the early break matters
        noise = draw(hnp.arrays(np.float64, (c, s, 2), elements=st.floats(-5.0, 5.0)))
        a = b[rows] + noise
    else:
        a = draw(hnp.arrays(np.float64, (c, s, 2), elements=coord))
    return a, b, rows


@needs_compiled
@settings(max_examples=300, deadline=None)
@given(path_pairs())
def test_the_compiled_hausdorff_distance_is_the_reference(case: tuple[Any, Any, Any]) -> None:
    from rulec.runtime.distances import compiled

    a, b, rows = case
    with np.errstate(all="ignore"):
        want = ver.hausdorff_paths(a, b[rows])
        assert same(ver.hausdorff(a, b[rows]), want)
    assert same(compiled("hausdorff")(a, b, rows), want)


@needs_compiled
@settings(max_examples=300, deadline=None)
@given(path_pairs())
def test_the_compiled_aligned_distance_is_the_reference(case: tuple[Any, Any, Any]) -> None:
    from rulec.runtime.distances import compiled

    a, b, rows = case
    if a.shape[1] != b.shape[1]:
        with pytest.raises(ValueError, match="expected one S"):
            compiled("aligned")(a, b, rows)
        return
    with np.errstate(all="ignore"):
        want = ver.aligned_paths(a, b[rows])
    assert same(compiled("aligned")(a, b, rows), want)


@needs_compiled
def test_bad_rows_and_shapes_are_refused_before_the_kernel_runs() -> None:
    from rulec.runtime.distances import compiled

    a, b = np.zeros((3, 4, 2)), np.zeros((2, 4, 2))
    with pytest.raises(ValueError, match=r"rows \(3,\) of 2 measured paths"):
        compiled("hausdorff")(a, b, np.array([0, 1, 2]))
    with pytest.raises(ValueError, match=r"rows \(3,\) of 2 measured paths"):
        compiled("aligned")(a, b)
    with pytest.raises(ValueError, match=r"expected \(C, S, 2\) twice"):
        compiled("hausdorff")(np.zeros((3, 4)), b, np.array([0, 1, 1]))


@pytest.mark.parametrize("kernels", ["numpy", "compiled"])
def test_distance_of_takes_the_rows_of_the_measured_paths(
    kernels: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    if kernels == "compiled" and not HAS_NUMBA:
        pytest.skip("numba is not installed")
    monkeypatch.setenv("RULEC_KERNELS", kernels)
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(7, 5, 2)), rng.normal(size=(4, 5, 2))
    rows = rng.integers(0, 4, 7)
    for name, reference in (("aligned", ver.aligned_paths), ("hausdorff", ver.hausdorff_paths)):
        assert same(ver.distance_of(name)(a, b, rows), reference(a, b[rows]))
        assert same(ver.distance_of(name)(a, b[rows]), reference(a, b[rows]))


# --- whole swarms under both paths ----------------------------------------------------------------


def close(got: Any, want: Any) -> bool:
    """The same infinities and NaN, the numbers within 1e-9 m: the compiled integration kernel
    (the generated ``_rows``) is not bound to the numpy RK4's last bits (its paths differ by
    ~1e-13 m), so whole swarms agree on verdicts exactly and on distances to that tolerance;
    the distance kernels' own bit-identity is tested above, on the same paths."""
    g, w = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    if g.shape != w.shape:
        return False
    return bool(np.all(np.isclose(g, w, rtol=1e-12, atol=1e-9, equal_nan=True)))


def run_swarm(
    mp: pytest.MonkeyPatch, kernels: str, n: int, seed: int, periods: int, **kw: Any
) -> tuple[list[PeriodVerdicts], int]:
    """A planet swarm of n UAVs (σ = 0.5 m, so the uncertainty box is searched) → the verdicts
    of ``periods`` periods with the kernels given, and the candidates whose box was searched."""
    mp.setenv("RULEC_KERNELS", kernels)
    jit.compiled.cache_clear()
    searched = []
    search = ver.verify_box

    def counted(*args: Any, **kwargs: Any) -> ver.BoxVerdict:
        found = search(*args, **kwargs)
        searched.append(found.within.size)
        return found

    mp.setattr(ver, "verify_box", counted)
    model, monitor = load(PLANET), load_monitor(PLANET)
    scenario = swarm(PLANET, model, n, seed)
    world = World(scenario, model, monitor)
    monitors = monitors_for(world, monitor, False, False, **kw)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(periods):
        _, v = step_together(world, monitors, k, lambda xy: RangeLinks(xy, 1500.0), rng)
        out.append(v)
    mp.setattr(ver, "verify_box", search)
    return out, sum(searched)


@needs_numba
@pytest.mark.parametrize(
    ("n", "seed", "kw"),
    [
        (80, 1, {"distance": "hausdorff"}),
        (60, 2, {}),  # the ruleset's distance
        (40, 3, {"window": 3, "distance": "hausdorff"}),
        (40, 4, {"window": 2, "distance": "aligned"}),
    ],
)
def test_a_swarm_has_the_same_verdicts_on_both_paths(
    n: int, seed: int, kw: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    want, searched = run_swarm(monkeypatch, "numpy", n, seed, 4, **kw)
    got, again = run_swarm(monkeypatch, "compiled", n, seed, 4, **kw)
    assert searched == again and searched > 0
    for v, w in zip(got, want, strict=True):
        assert np.array_equal(v.verdict, w.verdict) and np.array_equal(v.alone, w.alone)
        assert close(v.distances, w.distances)
        assert np.array_equal(v.resolved, w.resolved)
        for name in ("window", "single", "hypotheses"):
            assert np.array_equal(getattr(v, name), getattr(w, name)), name
        assert (v.window_distance is None) == (w.window_distance is None)
        if w.window_distance is not None:
            assert close(v.window_distance, w.window_distance)
