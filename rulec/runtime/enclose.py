"""The reachable set over a period: validated first-order integration with intervals, vectorised.

For a mode that bounds inputs by intervals (a set-valued law), the motion over the period is any
solution of q̇ = f(q, u(t)) with u(t) in the bounds at every instant. :func:`enclose` returns a box
per sample time that holds every such solution from every state of the starting box (LANGUAGE.md
§4, *Set-valued laws*):

- the period's step h = T / substeps is cut into ``refine`` sub-steps of length s;
- per sub-step, an *a-priori enclosure* B: a box with X + [0, s]·F(B) ⊆ B, where X is the box at
  the start of the sub-step and F(B) the interval evaluation of the closed loop over B (the law's
  input intervals and the dynamics). By the Picard–Lindelöf argument every solution starting in X
  stays in B for the whole sub-step (it cannot leave B: up to the first exit time its derivative
  lies in F(B), so it lies in X + [0, s]·F(B), strictly inside the test's B). B is first guessed
  from the previous sub-step's derivative box and widened by ``INFLATE`` until the test holds, at
  most ``TRIES`` times; a box for which no B is found becomes the whole line (an honest "unknown");
- then X ← (X + s·F(B)) ∩ B: q(t + s) = q(t) + ∫ f, and the integrand lies in F(B).

All bounds are rounded outward (:mod:`rulec.runtime.interval`). The overestimation is first order:
the width of F over one sub-step's B, that is O(s) per unit of time, plus the wrapping of
dependent states.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rulec.runtime import interval as iv

__all__ = ["INFLATE", "REFINE", "TRIES", "enclose"]

Float = NDArray[np.float64]
Field = Callable[[Float, Float], tuple[Any, Any]]  # box (lo, hi) (..., n) → derivative box
REFINE = 4  # sub-steps per sample step
TRIES = 6  # widenings of the a-priori enclosure before giving up (whole line)
INFLATE = 0.25  # widening of a rejected a-priori enclosure, relative to its width
ABS = 1e-12  # ... plus this much relative to its magnitude, plus the least normal float


@np.errstate(all="ignore")
def _inflate(lo: Float, hi: Float, base: Float) -> tuple[Float, Float]:
    """[lo, hi] widened by INFLATE times the width it adds to ``base`` (the width of X), plus a
    relative ABS: the sub-step's motion is what the a-priori enclosure must make room for."""
    grown = np.maximum((hi - lo) - base, 0.0)
    pad = INFLATE * grown + ABS * (np.abs(lo) + np.abs(hi)) + np.finfo(np.float64).tiny
    return lo - pad, hi + pad


@np.errstate(all="ignore")
def _sweep(lo: Float, hi: Float, s: Float, f_lo: Float, f_hi: Float) -> tuple[Float, Float]:
    """X + [0, s]·F, rounded outward."""
    return iv.add((lo, hi), (np.minimum(0.0, s * f_lo), np.maximum(0.0, s * f_hi)))


def _a_priori(
    field: Field, lo: Float, hi: Float, s: Float, guess: tuple[Float, Float]
) -> tuple[Float, Float, Float, Float]:
    """A box B ⊇ X + [0, s]·F(B), from the derivative box ``guess`` → (B, F(B)); rows where none
    is found within TRIES widenings get the whole line."""
    base = hi - lo
    b_lo, b_hi = _inflate(*_sweep(lo, hi, s, *guess), base)
    for _ in range(TRIES):
        f_lo, f_hi = (np.asarray(v, dtype=np.float64) for v in field(b_lo, b_hi))
        e_lo, e_hi = _sweep(lo, hi, s, f_lo, f_hi)
        held = (e_lo >= b_lo) & (e_hi <= b_hi)  # per state: its sweep within its bounds
        if held.all():
            return b_lo, b_hi, f_lo, f_hi
        # widen only the states whose sweep left B: widening the others too (a speed that the
        # position's derivative reads) widens that sweep as fast as B, and the test never holds
        grow = _inflate(np.minimum(b_lo, e_lo), np.maximum(b_hi, e_hi), base)
        b_lo = np.where(held, b_lo, grow[0])
        b_hi = np.where(held, b_hi, grow[1])
    f_lo, f_hi = (np.asarray(v, dtype=np.float64) for v in field(b_lo, b_hi))
    e_lo, e_hi = _sweep(lo, hi, s, f_lo, f_hi)
    ok = np.all((e_lo >= b_lo) & (e_hi <= b_hi), axis=-1)[..., None]
    if ok.all():
        return b_lo, b_hi, f_lo, f_hi
    b_lo, b_hi = np.where(ok, b_lo, -np.inf), np.where(ok, b_hi, np.inf)
    f_lo, f_hi = (np.asarray(v, dtype=np.float64) for v in field(b_lo, b_hi))
    return b_lo, b_hi, f_lo, f_hi


@np.errstate(all="ignore")
def enclose(
    field: Field,
    q_lo: ArrayLike,
    q_hi: ArrayLike,
    h: ArrayLike,
    substeps: int,
    refine: int | None = None,
) -> tuple[Float, Float]:
    """The closed loop's interval field, a starting box (..., n) and the sample step h (...) →
    boxes (lo, hi) (..., substeps + 1, n) holding every solution at each sample time, with
    ``refine`` sub-steps per sample step (default REFINE)."""
    refine = REFINE if refine is None else refine
    if substeps < 1 or refine < 1:
        raise ValueError(f"substeps and refine must be at least 1, not {substeps}, {refine}")
    lo = np.array(q_lo, dtype=np.float64)
    hi = np.array(np.broadcast_to(np.asarray(q_hi, dtype=np.float64), lo.shape))
    s = (np.asarray(h, dtype=np.float64) / refine)[..., None]
    out_lo = np.empty((*lo.shape[:-1], substeps + 1, lo.shape[-1]))
    out_hi = np.empty_like(out_lo)
    out_lo[..., 0, :], out_hi[..., 0, :] = lo, hi
    guess = tuple(np.asarray(v, dtype=np.float64) for v in field(lo, hi))
    for k in range(substeps):
        for _ in range(refine):
            b_lo, b_hi, f_lo, f_hi = _a_priori(field, lo, hi, s, (guess[0], guess[1]))
            n_lo, n_hi = iv.add((lo, hi), iv.mul((s, s), (f_lo, f_hi)))
            lo, hi = np.maximum(n_lo, b_lo), np.minimum(n_hi, b_hi)
            guess = (f_lo, f_hi)
        out_lo[..., k + 1, :], out_hi[..., k + 1, :] = lo, hi
    return out_lo, out_hi
