"""Motion of a batch of agents in given modes: the generated RK4 samples and their positions.

Both the simulated world (its true motion) and the monitors (their predictions) integrate through
these two functions, so that one batch can serve both. The generated ``simulate`` integrates each
mode's rows together, one array per state (rulec.runtime.integrate.rk4_modes), so a batch of any
mix of modes is one call. The generated ``positions`` evaluates the law of every mode present in a
batch on the whole batch; a large batch is therefore put through it one mode at a time, in
cache-sized blocks. The numbers are the same either way, every operation being elementwise.
The predictions' controlled integration (fewer steps, an error estimate per row) is
:func:`rulec.runtime.controlled.controlled_by_mode`, re-exported here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime.controlled import controlled_by_mode
from rulec.runtime.integrate import columns

__all__ = [
    "BLOCK",
    "GROUP_MIN",
    "controlled_by_mode",
    "integrate_by_mode",
    "motion_by_mode",
    "positions_by_mode",
]

Array = NDArray[np.float64]
GROUP_MIN = 1024  # from this batch size on, one mode at a time is faster (measured)
BLOCK = 8192  # and blocks of at most this many rows keep the RK4's arrays in cache


def integrate_by_mode(core: Any, mode: NDArray[np.int64], Q0: Array, P: Array, n: int) -> Array:
    """Modes (B,), states (B, NS), params (B, NP) → the generated RK4 samples (B, n + 1, NS),
    each row under its mode's law (one call of the generated kernel)."""
    return np.asarray(core.simulate(mode, Q0, P, n), dtype=float)


def motion_by_mode(
    core: Any,
    mode: NDArray[np.int64],
    Q0: Array,
    P: Array,
    n: int,
    xy: tuple[int, int] | None,
    full: int,
) -> tuple[Array, Array, Array]:
    """:func:`integrate_by_mode` and :func:`positions_by_mode` of its samples, the same numbers,
    the samples of the first ``full`` rows only: samples (full, n + 1, NS), positions
    (B, n + 1, 2) and the last states (B, NS). With ``xy``, one call that writes them all (the
    compiled kernel writes the positions with the samples, and keeps no other row's samples)."""
    if xy is None:
        samples = integrate_by_mode(core, mode, Q0, P, n)
        positions = positions_by_mode(core, mode, samples, P, xy)
        return samples[:full].copy(), positions, samples[:, -1].copy()
    first, positions, ends = core.simulate_xy(mode, Q0, P, xy, n, full)
    return _float(first), _float(positions), _float(ends)


def _float(a: Any) -> Array:
    return np.asarray(a, dtype=float)


def positions_by_mode(
    core: Any, mode: NDArray[np.int64], samples: Array, P: Array, xy: tuple[int, int] | None
) -> Array:
    """Modes (B,), samples (B, S, NS), params (B, NP) → positions (B, S, 2) of the poses.

    ``xy``: the states that are the pose's x and y, if they are: then the positions are those
    states, the values the generated ``positions`` copies, without evaluating the decoder at
    every sample. Otherwise ``core.positions`` under each mode's decoder, grouped by mode (a large
    batch one mode at a time, in blocks).
    """
    if xy is not None:
        return columns(samples, xy)
    return _by_mode(mode, lambda m, i: core.positions(m[:, None], samples[i], P[i][:, None, :]))


def _by_mode(mode: NDArray[np.int64], f: Any) -> Array:
    """f(modes, rows) over the whole batch if it is small, else over blocks of one mode and at
    most BLOCK rows (rows: a full slice or an index array), put back in batch order."""
    if mode.size < GROUP_MIN:
        return np.asarray(f(mode, slice(None)), dtype=float)
    blocks = [
        block
        for m in np.unique(mode).tolist()
        for rows in [np.flatnonzero(mode == m)]
        for block in np.array_split(rows, -(-rows.size // BLOCK))
    ]
    results = [np.asarray(f(mode[g], g), dtype=float) for g in blocks]
    out = np.empty((mode.size, *results[0].shape[1:]))
    for g, r in zip(blocks, results, strict=True):
        out[g] = r
    return out
