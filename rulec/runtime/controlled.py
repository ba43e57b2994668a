"""Controlled integration of predictions: modes (B,), states (B, NS), parameters (B, NP) → the
positions (B, S + 1, 2) of each row's path over one period, an error estimate per row (B,) and
the last states (B, NS), with about a third of the reference's evaluations of the law.

The reference scheme is RK4 with S = substeps steps of T / S (LANGUAGE.md, "Integration"). Here a
row is integrated twice from its start, by the same RK4 code: solution A with n steps of
H = T / n (:func:`steps`) and solution B with n / 2 steps of 2H. Each solution's positions at the
S + 1 sample times come from the cubic Hermite interpolant of its step points and of the slopes
of the position states there (the k1 of each step and one more evaluation at the end). The
prediction is A; its error estimate is ε = SAFETY · max_i ‖A(t_i) − B(t_i)‖ (plus an allowance
for rounding, :data:`ROUNDING`). A row whose ε is not finite or exceeds BUDGET · accuracy falls
back to the reference scheme (ε = 0).

If the error of a step size h behaves as C·h^p with p ≥ 1, ‖A − B‖ ≥ err(B) − err(A) =
(2^p − 1)·err(A) ≥ err(A): ε bounds A's error against the exact path with a margin of SAFETY. It
is an estimate resting on that premise, which a law that changes branch within the period (a
kink of clip, a jump of wrap or round) breaks. That part of the premise is checked per row: every
evaluation of the law, at each RK4 stage of A and of B, records the branch each non-smooth
operation took (:mod:`rulec.runtime.branches`: wrap's turns, the argument min/max/clip kept,
abs's sign, floor/round's integer, an ``if``'s test, atan2's cut, tan's poles, the side of a
division's or a power's pole), and a row whose codes differ at some evaluation from those of its
first (q0, the same for A and B) falls back to the reference scheme. The check does not cover a
branch entered and left between two evaluations, a smooth law that varies too fast for the step
(it is still only estimated, by the budget), nor a law continuous with an unbounded derivative
(sqrt near 0). tests/test_runtime_controlled.py checks the estimate against the reference
interpreter on random rulesets with any law.

Both kernel paths (rulec.runtime.jit) give the same interpolation and ε from the same solutions:
the weights are computed once per (S, steps) in Python, and the numpy and compiled kernels do the
same floating-point operations in the same order.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import integrate as _int
from rulec.runtime import jit

__all__ = ["BUDGET", "SAFETY", "Weights", "controlled_by_mode", "hermite", "steps", "weights"]

Float = NDArray[np.float64]
Int = NDArray[np.int64]
Bool = NDArray[np.bool_]
SAFETY = 2.0
"""ε = SAFETY · max_i ‖A(t_i) − B(t_i)‖."""
BUDGET = 1 / 20
"""A row whose ε exceeds BUDGET · accuracy falls back to the reference scheme."""
ROUNDING = 2.0**-40
"""ε also covers ROUNDING · max_i max(|x_i|, |y_i|) of A: the rounding of the two schemes, which
the difference of A and B does not see where the path is a cubic (a straight line: 4,096 units
in the last place of the largest coordinate, 7 nm at 8 km)."""


def steps(substeps: int) -> int | None:
    """The steps n of solution A for ``substeps`` samples: the smallest even number ≥ S / 5
    (S = 20 → 4); None where n ≥ S (the reference scheme is used)."""
    if substeps < 1:
        raise ValueError(f"substeps must be at least 1, not {substeps}")
    n = 2 * -(-substeps // 10)
    return None if n >= substeps else n


@dataclass(frozen=True)
class Weights:
    """Where the S + 1 sample times t_i = i T / S fall on a solution of m steps: the step k (S + 1,)
    holding t_i, whether t_i is its step point t_k (then the sample is y_k itself), and the cubic
    Hermite weights (S + 1, 4) of y_k, H f_k, y_{k+1}, H f_{k+1} at u = (t_i − t_k) / H."""

    step: Int
    exact: NDArray[np.bool_]
    w: Float


@cache
def weights(substeps: int, m: int) -> Weights:
    """The :class:`Weights` of S = ``substeps`` samples on m steps (read-only arrays)."""
    i = np.arange(substeps + 1)
    k = i * m // substeps  # t_i = (k + u) H with 0 <= u < 1 (k = m at t_S)
    u = (i * m - k * substeps) / substeps
    u2, u3 = u * u, u * u * u
    w = np.stack([2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2], axis=1)
    out = Weights(k.astype(np.int64), u == 0, np.ascontiguousarray(w))
    for a in (out.step, out.exact, out.w):
        a.flags.writeable = False
    return out


def hermite(y: Float, f: Float, H: Float, wt: Weights) -> Float:
    """Step points y (B, m + 1, 2), slopes f (B, m + 1, 2), steps H (B,) → positions
    (B, S + 1, 2): at t_i, y_k if it is a step point, else
    ((w0 · y_k + w1 · (H · f_k)) + w2 · y_{k+1}) + w3 · (H · f_{k+1}), in that order."""
    k = wt.step
    nxt = np.minimum(k + 1, y.shape[1] - 1)
    w = wt.w[None, :, :, None]
    h = H[:, None, None]
    with np.errstate(all="ignore"):
        p = w[:, :, 0] * y[:, k] + w[:, :, 1] * (h * f[:, k])
        p = p + w[:, :, 2] * y[:, nxt]
        p = p + w[:, :, 3] * (h * f[:, nxt])
    p[:, wt.exact] = y[:, k[wt.exact]]
    return p


def estimate(a: Float, b: Float) -> Float:
    """Positions a, b (B, S + 1, 2) → ε = SAFETY · max_i ‖a_i − b_i‖ + ROUNDING · max_i
    max(|a_i,x|, |a_i,y|) (B,), NaN where a coordinate is NaN."""
    with np.errstate(all="ignore"):
        dx = a[:, :, 0] - b[:, :, 0]
        dy = a[:, :, 1] - b[:, :, 1]
        d = np.sqrt(dx * dx + dy * dy).max(axis=1, initial=-np.inf)
        scale = np.abs(a).max(axis=(1, 2), initial=-np.inf)
        out: Float = SAFETY * d + ROUNDING * scale
    return out


def controlled_by_mode(
    core: Any, mode: Int, Q0: Float, P: Float, substeps: int, xy: tuple[int, int]
) -> tuple[Float, Float, Float]:
    """Modes (B,), states (B, NS), parameters (B, NP) → positions (B, S + 1, 2) of the states
    ``xy``, errors ε (B,) and the last states (B, NS), each row under its mode's law by the
    controlled scheme; a row past its budget (or with ε not finite), a row whose law changed
    branch (a non-smooth operation, rulec.runtime.branches) at some stage of A or B, and every
    row where
    :func:`steps` is None by the reference (``core.simulate_xy``, ε = 0)."""
    mode = np.ascontiguousarray(mode, dtype=np.int64)
    Q0, P = np.asarray(Q0, dtype=np.float64), np.asarray(P, dtype=np.float64)
    n = steps(substeps)
    if n is None or mode.size == 0:
        _, positions, ends = core.simulate_xy(mode, Q0, P, xy, substeps, 0)
        return _f(positions), np.zeros(mode.size), _f(ends)
    H = np.asarray(core.period(P), dtype=np.float64) / n
    solve = _compiled_solutions if jit.use(mode.size) else _solutions
    positions, errors, ends, kinked = solve(core, mode, Q0, P, H, n, substeps, xy)
    with np.errstate(all="ignore"):
        limit = BUDGET * np.asarray(core.accuracy(P), dtype=np.float64)
        bad = np.flatnonzero(kinked | ~(np.isfinite(errors) & (errors <= limit)))
    if bad.size:
        _, positions[bad], ends[bad] = core.simulate_xy(mode[bad], Q0[bad], P[bad], xy, substeps, 0)
        errors[bad] = 0.0
    return positions, errors, ends


def _solutions(
    core: Any, mode: Int, Q0: Float, P: Float, H: Float, n: int, substeps: int, xy: tuple[int, int]
) -> tuple[Float, Float, Float, Bool]:
    """Solutions A (n steps of H) and B (n / 2 steps of 2H) → A's positions (B, S + 1, 2), ε (B,),
    A's last states (B, NS) and the rows (B,) whose law changed branch in A or in B (each
    against its first evaluation, at q0 for both: the same codes), by the numpy kernels."""
    samples_a, slopes_a, kinks_a = _int.rk4_slopes(core._FIELDS, mode, Q0, P, H, n, xy)
    samples_b, slopes_b, kinks_b = _int.rk4_slopes(core._FIELDS, mode, Q0, P, 2 * H, n // 2, xy)
    a = hermite(_int.columns(samples_a, xy), slopes_a, H, weights(substeps, n))
    b = hermite(_int.columns(samples_b, xy), slopes_b, 2 * H, weights(substeps, n // 2))
    return a, estimate(a, b), np.ascontiguousarray(samples_a[:, -1]), kinks_a | kinks_b


def _compiled_solutions(
    core: Any, mode: Int, Q0: Float, P: Float, H: Float, n: int, substeps: int, xy: tuple[int, int]
) -> tuple[Float, Float, Float, Bool]:
    """:func:`_solutions` by the compiled kernels: both solutions from the generated row kernel
    (its slopes output), the interpolation and ε from the compiled kernel of
    :mod:`rulec.runtime.interpolate`."""
    kernel, nm = _int.compiled(core._rows), core.N_MODES
    ya, fa, ends, kinks_a = _int.rk4_rows_slopes(kernel, nm, mode, Q0, P, H, n, xy)
    H2 = 2 * H
    yb, fb, _, kinks_b = _int.rk4_rows_slopes(kernel, nm, mode, Q0, P, H2, n // 2, xy)
    wa, wb = weights(substeps, n), weights(substeps, n // 2)
    positions, errors = np.empty((mode.size, substeps + 1, 2)), np.empty(mode.size)
    from rulec.runtime.interpolate import interpolate_and_estimate

    interpolate_and_estimate(
        ya, fa, H, wa.step, wa.exact, wa.w, yb, fb, H2, wb.step, wb.exact, wb.w, positions, errors
    )
    return positions, errors, ends, kinks_a | kinks_b


def _f(a: Any) -> Float:
    return np.ascontiguousarray(a, dtype=np.float64)
