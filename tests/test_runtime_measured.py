"""Who measures whom on the compiled path (rulec.runtime.measured, the kernels of sensing.pairs
and sensing.around) against the numpy path (RULEC_KERNELS=numpy: the grid's reference slots and
the generated ``core.measurable``): the same pairs in the same order, the same measured agents.

Swarms of planet UAVs on a lattice of whole metres with whole sensor ranges per agent, so that
many agents lie exactly at an observer's range (the kernel leaves those to the reference), in
clusters and spread out, some agents not observing. Mutants these tests kill (each tried by
hand on the kernel): ``<`` for ``<=`` in the range test with no tolerance; the observers of a
target left in the grid's order (not by index); the target's range read instead of the
observer's.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.runtime import jit, sensing

ROOT = Path(__file__).resolve().parent.parent
HAS_NUMBA = importlib.util.find_spec("numba") is not None
pytestmark = pytest.mark.skipif(
    not HAS_NUMBA or jit.choice() == "numpy",
    reason="the compiled path is off (numba absent or RULEC_KERNELS=numpy)",
)
CORE = rulec.load_monitor(ROOT / "rulesets" / "planet.rules").core
RANGE = 4  # planet's column of sensor_range, which its footprint reads


@pytest.fixture(autouse=True)
def _fresh() -> Iterator[None]:
    jit.compiled.cache_clear()
    yield
    jit.compiled.cache_clear()


def on_path(kernels: str, fn: Any, *args: Any) -> Any:
    """fn(*args) with RULEC_KERNELS=kernels."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RULEC_KERNELS", kernels)
        jit.compiled.cache_clear()
        return fn(*args)


@st.composite
def swarms(draw: st.DrawFn) -> tuple[Any, Any, Any]:
    """Poses (N, 3) on a lattice, parameter rows (N, NP) with whole ranges, observers (N,)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(70, 200))
    spread = draw(st.sampled_from([30, 60, 400]))
    pose = np.zeros((n, 3))
    pose[:, :2] = rng.integers(-spread, spread, (n, 2))
    pose[:, 2] = rng.uniform(-4, 4, n)
    P = np.asarray(CORE.param_rows(["default"] * n), dtype=float)
    P[:, RANGE] = rng.choice([3.0, 5.0, 13.0, 25.0, 50.0], n)
    observers = rng.random(n) < draw(st.sampled_from([1.0, 0.7]))
    return pose, P, observers


@settings(max_examples=60, deadline=None)
@given(swarms(), st.booleans())
def test_the_pairs_are_the_reference_ones(swarm: tuple[Any, Any, Any], everyone: bool) -> None:
    pose, P, observers = swarm
    mask = None if everyone else observers
    reach = float(P[:, RANGE].max())
    got = on_path("compiled", sensing.pairs, CORE, pose, P, reach, mask)
    want = on_path("numpy", sensing.pairs, CORE, pose, P, reach, mask)
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
    assert want[0].size > 0


@settings(max_examples=60, deadline=None)
@given(swarms(), st.booleans(), st.sampled_from([4.0, 13.0, 30.5]))
def test_the_agents_around_are_the_reference_ones(
    swarm: tuple[Any, Any, Any], unseen: bool, radius: float
) -> None:
    pose, P, _ = swarm
    reach = float(P[:, RANGE].max())
    obs, tgt = on_path("numpy", sensing.pairs, CORE, pose, P, reach)
    args = (CORE, pose, P, obs, tgt, radius, unseen)
    got = on_path("compiled", sensing.around, *args)
    want = on_path("numpy", sensing.around, *args)
    assert got[3] == want[3]
    for a, b in zip(got[:3] + got[4:], want[:3] + want[4:], strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)


def test_agents_exactly_at_range_are_left_to_the_reference() -> None:
    """On a lattice of 1 m with ranges of 5 m, neighbours at exactly 5 m (3-4-5) are undecided
    by the kernel, and the pairs with them are the reference's."""
    from rulec.runtime import measured
    from rulec.runtime.spatial import reference_slots

    xy = np.stack(np.meshgrid(np.arange(12.0), np.arange(12.0)), -1).reshape(-1, 2)
    pose = np.concatenate([xy, np.zeros((xy.shape[0], 1))], axis=1)
    P = np.asarray(CORE.param_rows(["default"] * xy.shape[0]), dtype=float)
    P[:, RANGE] = 5.0
    slots, mask = reference_slots(xy, 6.0)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RULEC_KERNELS", "compiled")
        jit.compiled.cache_clear()
        _, _, u_obs, u_tgt = measured.pairs(pose, slots, mask, P[:, RANGE], None)
    d = np.hypot(*(xy[u_obs] - xy[u_tgt]).T)
    assert u_obs.size and np.all(d == 5.0)
    got = on_path("compiled", sensing.pairs, CORE, pose, P, 6.0)
    want = on_path("numpy", sensing.pairs, CORE, pose, P, 6.0)
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([3, 4]))
def test_the_measured_poses_are_the_reference_sums(seed: int, columns: int) -> None:
    """measured.positions against pose[other] plus noise[row, slot] (0 for the observer), bit
    for bit, the sign of zero compared (poses and errors of ±0 among them). Mutant killed: the
    observer's own position copied rather than added its zero error (−0 stays −0)."""
    from rulec.runtime import measured

    rng = np.random.default_rng(seed)
    n, b, w = 30, 12, 5
    pose = rng.choice([0.0, -0.0, 1.5, -2.25, 1e300], (n, columns))
    noise = rng.choice([0.0, -0.0, 0.5, -1e-300], (b, w, 2))
    row = np.sort(rng.integers(0, b, 40))
    slot = rng.integers(0, w, 40)
    obs = rng.integers(0, n, b)
    other = np.where(rng.random(40) < 0.4, obs[row], rng.integers(0, n, 40))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RULEC_KERNELS", "compiled")
        jit.compiled.cache_clear()
        got = measured.positions(pose, other, row, slot, obs, noise)
    error = noise.reshape(-1, 2)[row * w + slot]
    error[other == obs[row]] = 0.0
    want = pose[other]
    want[:, :2] += error
    assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
