"""The generated predictor's successors, looked up by the pattern of each row's inputs.

Input: per row (B,), the modes it may be in ``M`` (B, NM), the knowledge of the sub-events
``S_val``, ``S_known`` (B, NR) and of the own-state conditions ``X_val``, ``X_known`` (B, NX).
Output: ``(possible, forced)`` (B, NM), exactly those of the generated ``predictor.successors``.

That function is computed row by row (every operation of the generated code is elementwise over
the batch axis), and a row's inputs are a few bits: NM + 2·(NR + NX), 15 for the planet ruleset.
A team's rows take few of those patterns, so :class:`Successors` evaluates the predictor once per
pattern, on the pattern's bits, and gathers each row's answer: patterns of up to
:data:`DENSE_BITS` bits from a table indexed by the pattern, wider ones (up to
:data:`MAX_BITS`) from a sorted list of the patterns seen, wider still from the predictor itself.
"""

from __future__ import annotations

import threading
from itertools import pairwise
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["DENSE_BITS", "MAX_BITS", "Successors"]

Bool = NDArray[np.bool_]
Int = NDArray[np.int64]
DENSE_BITS = 16
"""Patterns of up to this many bits are looked up in a table of 2**bits rows."""
BLOCK = 4096
"""Rows whose patterns are computed at once."""
MAX_BITS = 53
"""Patterns of up to this many bits are looked up (their keys are exact in a float64)."""


class Successors:
    """The successors of a generated predictor (``package.predictor``), remembered by pattern;
    ``dense_bits``: the widest pattern looked up in a table rather than a sorted list."""

    def __init__(
        self,
        predictor: Any,
        n_modes: int,
        n_regions: int,
        n_conditions: int,
        dense_bits: int = DENSE_BITS,
    ) -> None:
        self.predictor = predictor
        self.widths = (n_modes, n_regions, n_regions, n_conditions, n_conditions)
        self.bits = sum(self.widths)
        self._dense = self.bits <= dense_bits
        self._weights = np.ldexp(1.0, np.arange(self.bits))  # bit i of a key: 2.0**i
        self._done: Bool = np.zeros(1 << self.bits if self._dense else 0, dtype=bool)
        self._keys: Int = np.zeros(0, dtype=np.int64)
        # (K, 2, NM): per pattern (or per key in _keys), possible and forced
        self._table: Bool = np.zeros((self._done.size, 2, n_modes), dtype=bool)
        # The lookup and the growth of the table in one step (a Monitor may serve threads).
        self._lock = threading.Lock()

    def __call__(
        self, M: Bool, S_val: Bool, S_known: Bool, X_val: Bool, X_known: Bool
    ) -> tuple[Bool, Bool]:
        """Rows (B, ...) as ``predictor.successors`` takes them → (possible, forced) (B, NM)."""
        parts = [np.asarray(a, dtype=bool) for a in (M, S_val, S_known, X_val, X_known)]
        b = parts[0].shape[0]
        shapes_ok = all(p.shape == (b, w) for p, w in zip(parts, self.widths, strict=True))
        if not shapes_ok or self.bits > MAX_BITS:
            return self._direct(*parts)
        keys = self._keys_of(parts)
        with self._lock:
            at = self._dense_rows(keys) if self._dense else self._sorted_rows(keys)
            out = self._table[at]  # after the lookup, which may replace the table
        return out[:, 0], out[:, 1]

    def _keys_of(self, parts: list[Bool]) -> Int:
        """The rows' inputs → their patterns (B,): bit i is column i of the inputs laid side by
        side (a float64 sum of powers of two, exact up to 2**53)."""
        b = parts[0].shape[0]
        keys: Int = np.empty(b, dtype=np.int64)
        for start in range(0, b, BLOCK):  # blocks whose temporaries stay in cache
            rows = slice(start, start + BLOCK)
            total = np.zeros(min(BLOCK, b - start))
            lo = 0
            for p in parts:
                if p.shape[1]:
                    total += p[rows] @ self._weights[lo : lo + p.shape[1]]
                lo += p.shape[1]
            keys[rows] = total
        return keys

    def _direct(self, *parts: Bool) -> tuple[Bool, Bool]:
        """The predictor itself on the rows given."""
        possible, forced = self.predictor.successors(*parts)
        return np.asarray(possible, dtype=bool), np.asarray(forced, dtype=bool)

    def _dense_rows(self, keys: Int) -> Int:
        """Patterns (B,) → their rows in the dense table, filling those not yet evaluated."""
        fresh = keys[~self._done[keys]]
        if fresh.size:
            new = np.unique(fresh)
            self._table[new] = self._evaluate(new)
            self._done[new] = True
        return keys

    def _sorted_rows(self, keys: Int) -> Int:
        """Patterns (B,) → their rows in the sorted list, adding those not yet evaluated."""
        at = np.searchsorted(self._keys, keys)
        seen = self._keys[np.minimum(at, self._keys.size - 1)] == keys if self._keys.size else None
        if seen is not None and seen.all():
            return at
        new = np.unique(keys if seen is None else keys[~seen])
        merged = np.concatenate([self._keys, new])
        order = np.argsort(merged, kind="stable")
        self._keys = merged[order]
        self._table = np.concatenate([self._table, self._evaluate(new)])[order]
        out: Int = np.searchsorted(self._keys, keys)
        return out

    def _evaluate(self, keys: Int) -> Bool:
        """Patterns (K,) → the predictor's (possible, forced) (K, 2, NM) on their bits."""
        row = ((keys[:, None] >> np.arange(self.bits)) & 1).astype(bool)
        edges = np.cumsum((0, *self.widths)).tolist()
        parts = [row[:, lo:hi] for lo, hi in pairwise(edges)]
        possible, forced = self._direct(*parts)
        return np.stack([possible, forced], axis=1)
