"""The compiled neighbour search (rulec.runtime.cells, the kernel of spatial.neighbour_slots)
against the numpy reference (spatial.reference_slots) and against brute force.

Oracle: every pair of agents, in plain numpy (``dx * dx + dy * dy <= r²`` for each pair, no
grid). Positions are drawn on a lattice of whole metres with whole radii, so that many pairs lie
exactly at the radius (the comparison's edge), in clusters (many agents to a cell), with repeated
positions, and spread widely (empty cells, a sparse grid). Mutants these tests kill (each tried by
hand on the kernel): the agent itself kept among its neighbours; ``<`` for ``<=``; the row spans
cut to two cells (cy, cy + 1); the slots written in another order (by distance).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rulec.runtime import jit, spatial

HAS_NUMBA = importlib.util.find_spec("numba") is not None
needs_compiled = pytest.mark.skipif(
    not HAS_NUMBA or jit.choice() == "numpy",
    reason="the compiled path is off (numba absent or RULEC_KERNELS=numpy)",
)


@pytest.fixture(autouse=True)
def _fresh(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    if HAS_NUMBA and jit.choice() != "numpy":  # every batch through the kernel, however small
        monkeypatch.setenv("RULEC_KERNELS", "compiled")
    jit.compiled.cache_clear()
    yield
    jit.compiled.cache_clear()


@st.composite
def crowds(draw: st.DrawFn) -> tuple[Any, float]:
    """Positions (N, 2) of more than spatial.SMALL agents, and a radius."""
    n = draw(st.integers(spatial.SMALL + 1, 260))
    spread = draw(st.sampled_from([3, 20, 200, 5000]))
    xy = draw(hnp.arrays(np.int64, (n, 2), elements=st.integers(-spread, spread)))
    radius = float(draw(st.integers(1, 30)))
    return xy.astype(np.float64), radius


def brute(xy: Any, radius: float) -> list[list[int]]:
    """Each agent's neighbours, by index, from every pair."""
    d = xy[None, :, :] - xy[:, None, :]
    near = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] <= radius * radius
    np.fill_diagonal(near, False)
    return [np.flatnonzero(row).tolist() for row in near]


def rows(slots: Any, mask: Any) -> list[list[int]]:
    return [s[m].tolist() for s, m in zip(slots, mask, strict=True)]


@settings(max_examples=150, deadline=None)
@given(crowds())
def test_the_reference_finds_every_neighbour_and_no_other(case: tuple[Any, float]) -> None:
    xy, radius = case
    got = rows(*spatial.reference_slots(xy, radius))
    assert [sorted(r) for r in got] == brute(xy, radius)


@needs_compiled
@settings(max_examples=150, deadline=None)
@given(crowds())
def test_the_kernel_gives_the_reference_slots_in_their_order(case: tuple[Any, float]) -> None:
    xy, radius = case
    assert jit.compiled()
    slots, mask = spatial.neighbour_slots(xy, radius)  # through the kernel
    want_slots, want_mask = spatial.reference_slots(xy, radius)
    assert slots.shape == want_slots.shape and slots.dtype == want_slots.dtype
    assert np.array_equal(mask, want_mask)
    assert np.array_equal(slots[mask], want_slots[want_mask])
    assert np.all(slots[~mask] >= 0) and np.all(slots < max(len(xy), 1))  # valid indices


@needs_compiled
def test_the_kernel_on_a_swarm_of_a_thousand() -> None:
    rng = np.random.default_rng(3)
    cells = rng.permutation(32 * 32)[:1000]
    xy = np.stack([(cells % 32 + rng.uniform(0.1, 0.9, 1000)) * 500.0,
                   (cells // 32 + rng.uniform(0.1, 0.9, 1000)) * 500.0], axis=1)  # fmt: skip
    for radius in (502.1, 900.0, 1500.0):
        slots, mask = spatial.neighbour_slots(xy, radius)
        want_slots, want_mask = spatial.reference_slots(xy, radius)
        assert np.array_equal(mask, want_mask) and mask.sum() > len(xy)
        assert np.array_equal(slots[mask], want_slots[want_mask])
