"""Verification (eq. 9) and the verdict of one period (LANGUAGE.md §4.9–10), vectorised."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["COOPERATIVE", "MISBEHAVING", "UNCERTAIN", "VERDICTS", "hausdorff", "verdict"]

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
