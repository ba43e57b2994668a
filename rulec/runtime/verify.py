"""Verification (eq. 9) and the verdict of one period (LANGUAGE.md §4.9–10), vectorised."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "COOPERATIVE",
    "MISBEHAVING",
    "UNCERTAIN",
    "VERDICTS",
    "hausdorff",
    "predict",
    "verdict",
    "verify",
]

COOPERATIVE, UNCERTAIN, MISBEHAVING = 0, 1, 2
VERDICTS = ("cooperative", "uncertain", "misbehaving")


def hausdorff(a: ArrayLike, b: ArrayLike) -> Any:
    """Point samples a (..., N, d) and b (..., M, d) → their Hausdorff distance (...).

    max(max over a of the distance to the nearest b, max over b of the distance to the nearest a).
    """
    pa = np.asarray(a, dtype=np.float64)
    pb = np.asarray(b, dtype=np.float64)
    diff = pa[..., :, None, :] - pb[..., None, :, :]
    d = np.sqrt(np.sum(diff * diff, axis=-1))
    return np.maximum(d.min(axis=-1).max(axis=-1), d.min(axis=-2).max(axis=-1))


def verdict(within: ArrayLike, forced: ArrayLike) -> NDArray[np.int64]:
    """Candidates within accuracy (B, n_modes) and δ's robust choices (B, n_modes) → (B,) codes.

    ``MISBEHAVING`` if no candidate is within accuracy; ``COOPERATIVE`` if one within accuracy is
    δ's choice under every completion of the unknowns; else ``UNCERTAIN``.
    """
    w = np.asarray(within, dtype=bool)
    f = np.asarray(forced, dtype=bool)
    out = np.full(w.shape[:-1], UNCERTAIN, dtype=np.int64)
    out[(w & f).any(axis=-1)] = COOPERATIVE
    out[~w.any(axis=-1)] = MISBEHAVING
    return out


def predict(
    simulate: Callable[..., Any],
    positions: Callable[..., Any],
    M: ArrayLike,
    Q0: ArrayLike,
    P: ArrayLike,
    substeps: int,
) -> NDArray[np.float64]:
    """A monitor's ``simulate`` and ``positions``, candidate modes M (B, NM) from Q0 (B, NS) →
    positions (B, NM, substeps + 1, 2). Only the candidates are integrated, in one batch of all
    candidate pairs; the others are NaN."""
    cand = np.asarray(M, dtype=bool)
    b, k = np.nonzero(cand)
    params = np.asarray(P, dtype=float)
    traj = simulate(k, np.asarray(Q0, dtype=float)[b], params[b], substeps)
    out = np.full((*cand.shape, substeps + 1, 2), np.nan)
    out[b, k] = positions(k[:, None], traj, params[b][:, None, :])
    return out


def verify(
    predict: Callable[..., Any],
    accuracy: Callable[..., Any],
    M: ArrayLike,
    Q0: ArrayLike,
    P: ArrayLike,
    measured_xy: ArrayLike,
    substeps: int | None = None,
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """A monitor's ``predict`` and ``accuracy``, candidates M (B, NM), measured positions
    (B, S + 1, 2) → (within, distance) (B, NM): the Hausdorff distance between predicted and
    measured samples over the period (inf for non-candidates), within = distance ≤ accuracy."""
    measured = np.asarray(measured_xy, dtype=float)
    steps = measured.shape[-2] - 1 if substeps is None else substeps
    cand = np.asarray(M, dtype=bool)
    b, k = np.nonzero(cand)
    predicted = predict(cand, Q0, P, steps)[b, k]
    distance = np.full(cand.shape, np.inf)
    distance[b, k] = hausdorff(predicted, measured[b])
    within: NDArray[np.bool_] = distance <= accuracy(np.asarray(P, dtype=float))[..., None]
    return within, distance
