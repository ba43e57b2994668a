"""The integrators of generated monitors: fixed-step classical Runge–Kutta (RK4).

:func:`rk4` is the reference over any ``deriv``; :func:`rk4_modes` is the kernel the generated
``simulate`` runs: the closed loop of each row's mode on one contiguous array per state, the rows
of one mode together, nothing evaluated for a mode that has no row. :func:`rk4_rows` runs the
generated scalar row kernel (compiled by numba) on the same inputs. All three do the operations of
:func:`rulec.model.evaluate.simulate`, in the same order.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from types import FunctionType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rulec.runtime import jit, vmath
from rulec.runtime.branches import Branches

__all__ = [
    "BLOCK",
    "Field",
    "columns",
    "compiled",
    "lanes",
    "rk4",
    "rk4_lanes",
    "rk4_modes",
    "rk4_rows",
    "rk4_rows_slopes",
    "rk4_slopes",
]

Float = NDArray[np.float64]
Bool = NDArray[np.bool_]
Deriv = Callable[[Float], Float]
Field = Callable[..., Sequence[Any]]
"""A mode's closed loop: states (one array (B,) each), parameters (N_PARAMS, B) and optionally a
list for its branch codes (rulec.runtime.branches) → derivatives."""
BLOCK = 4096  # rows integrated together: the stages' arrays stay in cache (measured)


def rk4(deriv: Deriv, q0: ArrayLike, h: ArrayLike, substeps: int) -> Any:
    """``q0`` (..., n) and step ``h`` (...) → samples (..., substeps + 1, n) of q̇ = deriv(q).

    ``deriv`` is evaluated at every stage (feedback laws are re-evaluated continuously).
    """
    _check(substeps)
    q = np.array(q0, dtype=np.float64)
    step = np.asarray(h, dtype=np.float64)[..., None]
    out = np.empty((*q.shape[:-1], substeps + 1, q.shape[-1]))
    out[..., 0, :] = q
    with np.errstate(all="ignore"):
        for k in range(substeps):
            k1 = deriv(q)
            k2 = deriv(q + step / 2 * k1)
            k3 = deriv(q + step / 2 * k2)
            k4 = deriv(q + step * k3)
            q = q + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out[..., k + 1, :] = q
    return out


def rk4_modes(
    fields: Sequence[Field], mode: ArrayLike, q0: ArrayLike, p: ArrayLike, h: ArrayLike, n: int
) -> Any:
    """Modes (...), states (..., NS), parameters (..., NP), steps (...) → RK4 samples
    (..., n + 1, NS), row r under ``fields[mode[r]]``.

    Each mode's rows are gathered once, then integrated in blocks of at most BLOCK rows with one
    array (B,) per state; the samples are a view (..., n + 1, NS) of an array (n + 1, NS, B).
    """
    m, Q, P, H, shape = _rows(mode, q0, p, h, n, len(fields))
    Qt, Pt = np.ascontiguousarray(Q.T), np.ascontiguousarray(P.T)
    out = np.empty((n + 1, Qt.shape[0], m.size))
    present = np.flatnonzero(np.bincount(m, minlength=len(fields))).tolist()  # np.unique: numpy.ma
    with np.errstate(all="ignore"):
        for k in present:
            rows = np.flatnonzero(m == k) if len(present) > 1 else None
            _integrate(fields[k], Qt, Pt, H, n, out, rows)
    return out.transpose(2, 0, 1).reshape(*shape, n + 1, Qt.shape[0])


def rk4_slopes(
    fields: Sequence[Field],
    mode: NDArray[np.int64],
    q0: Float,
    p: Float,
    h: Float,
    n: int,
    xy: tuple[int, int],
) -> tuple[Float, Float, Bool]:
    """:func:`rk4_modes` of a batch of one axis, with the slopes of the states ``xy`` at its
    step points: the samples (B, n + 1, NS), f(q_k) of ``xy`` (B, n + 1, 2) for k = 0 .. n
    (the k1 of each step, the same numbers, and one more evaluation of the law at the end), and
    the rows (B,) whose law took another branch of a non-smooth operation at some evaluation
    than at the first (rulec.runtime.branches)."""
    m, Q, P, H, _ = _rows(mode, q0, p, h, n, len(fields))
    Qt, Pt = np.ascontiguousarray(Q.T), np.ascontiguousarray(P.T)
    out = np.empty((n + 1, Qt.shape[0], m.size))
    slopes = np.empty((n + 1, 2, m.size))
    kinks = np.zeros(m.size, dtype=np.bool_)
    present = np.flatnonzero(np.bincount(m, minlength=len(fields))).tolist()
    with np.errstate(all="ignore"):
        for k in present:
            rows = np.flatnonzero(m == k) if len(present) > 1 else None
            _integrate(fields[k], Qt, Pt, H, n, out, rows, (slopes, xy, kinks))
    return out.transpose(2, 0, 1), slopes.transpose(2, 0, 1), kinks


def rk4_rows(
    kernel: Callable[..., None],
    n_modes: int,
    mode: ArrayLike,
    q0: ArrayLike,
    p: ArrayLike,
    h: ArrayLike,
    n: int,
    xy: tuple[int, int] | None = None,
    full: int | None = None,
) -> tuple[Any, Any, Any]:
    """Like :func:`rk4_modes`, through a generated row kernel ``kernel(mode (B,), Q0 (B, NS),
    P (B, NP), H (B,), n, out (F, n + 1, NS), xy (2,), pos (B or 0, n + 1, 2), ends (B, NS),
    slopes (B or 0, n + 1, 2))`` (compiled: a stage of one row at a time, every stage's law
    chosen by the row's mode) → the samples, the states ``xy`` of every sample (..., n + 1, 2)
    (None without ``xy``) and the last states (..., NS), written by the kernel as it goes. With
    ``full`` (a batch of one axis), the samples of the first ``full`` rows only (full, n + 1,
    NS)."""
    m, Q, P, H, shape = _rows(mode, q0, p, h, n, n_modes)
    out, pos, ends, xy_a = _outputs("rk4_rows", m.size, Q.shape[1], shape, n, xy, full)
    no_kinks = np.empty((0, 0), np.bool_)  # two axes: the kernel compiled without branch notes
    kernel(m, Q, P, H, n, out, xy_a, pos, ends, np.empty((0, n + 1, 2)), no_kinks)
    return _shaped(out, pos, ends, shape, xy, full)


def _outputs(
    name: str,
    size: int,
    ns: int,
    shape: tuple[int, ...],
    n: int,
    xy: tuple[int, int] | None,
    full: int | None,
) -> tuple[Float, Float, Float, NDArray[np.int64]]:
    """The arrays a row or lanes kernel writes for a batch of ``size`` rows of ``ns`` states:
    the samples (F, n + 1, NS) of the first F rows (all without ``full``), the states ``xy``
    of every sample (size or 0, n + 1, 2), the last states (size, NS), and ``xy`` as an array."""
    if full is not None and len(shape) != 1:
        raise ValueError(f"{name}: full needs a batch of one axis, not {shape}")
    out = np.empty((size if full is None else min(full, size), n + 1, ns))
    pos = np.empty((size if xy is not None else 0, n + 1, 2))
    return out, pos, np.empty((size, ns)), np.array(xy or (0, 0), dtype=np.int64)


def _shaped(
    out: Float,
    pos: Float,
    ends: Float,
    shape: tuple[int, ...],
    xy: tuple[int, int] | None,
    full: int | None,
) -> tuple[Any, Any, Any]:
    """A kernel's outputs in the batch's shape: samples, positions (None without ``xy``), ends."""
    samples = out if full is not None else out.reshape(*shape, *out.shape[1:])
    positions = None if xy is None else pos.reshape(*shape, *pos.shape[1:])
    return samples, positions, ends.reshape(*shape, ends.shape[1])


def rk4_lanes(
    kernel: Callable[..., None],
    rows_kernel: Callable[..., None],
    n_modes: int,
    mode: ArrayLike,
    q0: ArrayLike,
    p: ArrayLike,
    h: ArrayLike,
    n: int,
    xy: tuple[int, int] | None = None,
    full: int | None = None,
) -> tuple[Any, Any, Any]:
    """:func:`rk4_rows` through a generated lanes kernel ``kernel(m, rows (R,), Q0, P, H, n,
    out, xy (2,), pos, ends, bad (B,))`` (compiled: the rows of one mode together, a stage over
    all of them in one vectorised loop): each mode's rows in turn, then the rows it marked bad
    (a function of the law outside its domain, rulec.runtime.vmath) integrated again by
    ``rows_kernel``, the row kernel. The same outputs as :func:`rk4_rows`, with the same values
    but for those of ``sin``, ``cos`` and ``atan2`` (within 2 ulp of the C library's)."""
    m, Q, P, H, shape = _rows(mode, q0, p, h, n, n_modes)
    out, pos, ends, xy_a = _outputs("rk4_lanes", m.size, Q.shape[1], shape, n, xy, full)
    bad = np.zeros(m.size, dtype=np.bool_)
    counts = np.bincount(m, minlength=n_modes)
    order = np.argsort(m, kind="stable") if np.count_nonzero(counts) > 1 else np.arange(m.size)
    start = 0
    for k, count in enumerate(counts.tolist()):
        if count:
            kernel(k, order[start : start + count], Q, P, H, n, out, xy_a, pos, ends, bad)
        start += count
    again = np.flatnonzero(bad)
    if again.size:
        samples, positions, last = rk4_rows(
            rows_kernel, n_modes, m[again], Q[again], P[again], H[again], n, xy
        )
        first = again < out.shape[0]
        out[again[first]] = samples[first]
        if positions is not None:
            pos[again] = positions
        ends[again] = last
    return _shaped(out, pos, ends, shape, xy, full)


def rk4_rows_slopes(
    kernel: Callable[..., None],
    n_modes: int,
    mode: NDArray[np.int64],
    q0: Float,
    p: Float,
    h: Float,
    n: int,
    xy: tuple[int, int],
) -> tuple[Float, Float, Float, Bool]:
    """:func:`rk4_rows` of a batch of one axis with the slopes of the states ``xy``: their values
    (B, n + 1, 2), their derivatives f(q_k) (B, n + 1, 2) at the step points (each step's k1 and
    one more evaluation at the end; the numbers of :func:`rk4_slopes` up to the last bits of the
    C library's functions), the last states (B, NS) and the rows (B,) whose law took another
    branch (the decisions of :func:`rk4_slopes`)."""
    m, Q, P, H, _ = _rows(mode, q0, p, h, n, n_modes)
    pos, slopes = np.empty((m.size, n + 1, 2)), np.empty((m.size, n + 1, 2))
    ends = np.empty((m.size, Q.shape[1]))
    out = np.empty((0, n + 1, Q.shape[1]))
    kinks = np.zeros(m.size, dtype=np.bool_)
    kernel(m, Q, P, H, n, out, np.array(xy, dtype=np.int64), pos, ends, slopes, kinks)
    return pos, slopes, ends, kinks


def columns(samples: Float, xy: tuple[int, int]) -> Float:
    """Samples (..., NS) → a new C-contiguous array (..., 2) of the states ``xy``: two adjacent
    states as one slice (a strided copy, three times faster than the gather of an index list)."""
    ix, iy = xy
    out = np.empty((*samples.shape[:-1], 2))
    if iy == ix + 1:
        np.copyto(out, samples[..., ix : ix + 2], casting="unsafe")
    else:
        np.copyto(out[..., 0], samples[..., ix], casting="unsafe")
        np.copyto(out[..., 1], samples[..., iy], casting="unsafe")
    return out


@cache
def compiled(kernel: Callable[..., None]) -> Callable[..., None]:
    """A generated row kernel compiled by numba (IEEE division), once per process; numba compiles
    it on its first call and caches the machine code beside the generated module.

    A generated module's name carries the fingerprint of its package, so the same ``core.py`` may
    come back under another name (a package regenerated in place where only its other files
    changed, or a checkout of another version). numba's cache then holds the kernel of the old
    name, and loading it fails with an ImportError: the stale entries are removed and the kernel
    compiled again (and cached under the new name)."""
    return _Guarded(kernel)


@cache
def lanes(kernel: Callable[..., None]) -> Callable[..., None]:
    """A generated lanes kernel compiled by numba as :func:`compiled` does, its ``_vm`` (the
    module rulec.runtime.vmath) bound to :func:`rulec.runtime.vmath.compiled`, whose functions
    numba inlines into the kernel's loops. numba's cache knows the kernel's own source only: a
    module generated for another vmath (its ``_VMATH``, a package written by an older rulec) has
    its kernel compiled in each process, never taken from the cache or written to it."""
    return _Guarded(kernel, vector=True)


class _Guarded:
    """A compiled kernel whose first call recovers from a stale numba cache."""

    def __init__(self, kernel: Callable[..., None], vector: bool = False) -> None:
        self.kernel, self.vector = kernel, vector
        self.fn = self._compile()
        self.checked = False

    def _compile(self) -> Callable[..., None]:
        if not (self.vector and jit.compiled()):
            return jit.njit(self.kernel, ieee=True)
        k = self.kernel
        names = {**k.__globals__, "_vm": vmath.compiled()}
        fn = FunctionType(k.__code__, names, k.__name__, k.__defaults__, k.__closure__)
        fn.__qualname__, fn.__doc__ = k.__qualname__, k.__doc__
        return jit.njit(fn, ieee=True, cache=k.__globals__.get("_VMATH") == vmath.key())

    def __call__(self, *args: Any) -> None:
        if self.checked:
            self.fn(*args)
            return
        try:
            self.fn(*args)
        except ImportError:  # the cached kernel names a module that no longer exists
            _drop_cached(self.kernel)
            self.fn = self._compile()
            self.fn(*args)
        self.checked = True

    @property
    def stats(self) -> Any:
        """numba's cache hits and misses of the kernel (``Dispatcher.stats``)."""
        return getattr(self.fn, "stats", None)


def _drop_cached(kernel: Callable[..., None]) -> None:
    """numba's cache files of ``kernel`` (``__pycache__/MODULE.NAME-LINE.pyXY*.nb[ic]`` beside its
    source), removed; files that cannot be removed are left (the kernel is then compiled in each
    process)."""
    source = Path(kernel.__code__.co_filename)
    stem = f"{source.stem}.{kernel.__qualname__}-"
    for f in (source.parent / "__pycache__").glob(f"{stem}*.nb[ic]"):
        with contextlib.suppress(OSError):
            f.unlink()


def _check(substeps: int) -> None:
    if substeps < 1:
        raise ValueError(f"substeps must be at least 1, not {substeps}")


def _rows(
    mode: ArrayLike, q0: ArrayLike, p: ArrayLike, h: ArrayLike, n: int, n_modes: int
) -> tuple[NDArray[np.int64], Float, Float, Float, tuple[int, ...]]:
    """The batch flattened, C-contiguous: modes (B,), states (B, NS), parameters (B, NP), steps
    (B,), and the batch shape; ValueError for a mode that is not one of the ruleset's."""
    _check(n)
    mode_a, Q, P = np.asarray(mode), np.asarray(q0, np.float64), np.asarray(p, np.float64)
    H = np.asarray(h, np.float64)
    shape = np.broadcast_shapes(mode_a.shape, Q.shape[:-1], P.shape[:-1], H.shape)
    size = int(np.prod(shape))
    m = np.require(np.broadcast_to(mode_a, shape).reshape(size), np.int64, ["C", "W"])
    if m.size and (m.min() < 0 or m.max() >= n_modes):
        bad = sorted(set(m[(m < 0) | (m >= n_modes)].tolist()))
        raise ValueError(f"mode {bad[0]} is not a mode index (0 .. {n_modes - 1})")
    ns, n_params = Q.shape[-1], P.shape[-1]
    return m, _flat(Q, shape, ns), _flat(P, shape, n_params), _flat(H, shape), shape


def _flat(a: Float, shape: tuple[int, ...], width: int | None = None) -> Float:
    """``a`` broadcast to ``shape`` (and ``width`` columns), flattened to (size[, width]),
    C-contiguous and writable: a view of ``a`` where it already is, else a copy (so that a
    compiled kernel always sees one type of array, and is compiled once)."""
    tail = () if width is None else (width,)
    full = (*shape, *tail)
    rows = (int(np.prod(shape)), *tail)
    view = a.reshape(rows) if a.shape == full else np.broadcast_to(a, full).reshape(rows)
    out: Float = np.require(view, np.float64, ["C", "W"])
    return out


Slopes = tuple[Float, tuple[int, int], Bool]
"""An array (n + 1, 2, B) for the slopes of two states at the step points, those states, and
the rows (B,) whose law changed branch."""


def _integrate(
    field: Field,
    Q: Float,
    P: Float,
    H: Float,
    n: int,
    out: Float,
    rows: NDArray[np.intp] | None,
    slopes: Slopes | None = None,
) -> None:
    """The rows (all if None) of Q (NS, B) under one field → out[:, :, rows] (n + 1, NS, B),
    and with ``slopes`` the slopes of two states at the step points to slopes[0][:, :, rows] and
    the rows that changed branch to slopes[2][rows]."""
    total = Q.shape[1] if rows is None else rows.size
    for start in range(0, total, BLOCK):
        part = slice(start, min(start + BLOCK, total))
        if rows is None:  # the rows in place: write the samples straight into ``out``
            into = None if slopes is None else (slopes[0][:, :, part], slopes[1], slopes[2][part])
            _rk4_block(field, Q[:, part], P[:, part], H[part], n, out[:, :, part], into)
            continue
        idx = rows[part]
        block = np.empty((n + 1, Q.shape[0], idx.size))
        local = None
        if slopes is not None:
            local = (np.empty((n + 1, 2, idx.size)), slopes[1], np.zeros(idx.size, np.bool_))
        _rk4_block(field, Q[:, idx], P[:, idx], H[idx], n, block, local)
        out[:, :, idx] = block
        if slopes is not None and local is not None:
            slopes[0][:, :, idx] = local[0]
            slopes[2][idx] = local[2]


def _rk4_block(
    field: Field, Q: Float, P: Float, h: Float, n: int, out: Float, slopes: Slopes | None = None
) -> None:
    """RK4 of one field: states (NS, B), parameters (NP, B), steps (B,) → out (n + 1, NS, B);
    with ``slopes`` (an array (n + 1, 2, B), two states, an array (B,)), the k1 of those states
    at each step and their slopes at the last sample (one more evaluation of the field), and
    the rows where a code of some evaluation differs from the first's set in the array (B,)."""
    q = list(Q)
    out[0] = Q
    half, sixth = h / 2, h / 6
    seen = None if slopes is None else Branches(Q.shape[1])

    def f(x: list[Any]) -> Sequence[Any]:
        if seen is None:
            return field(x, P)
        codes: list[Any] = []
        d = field(x, P, codes)
        seen.note(codes)
        return d

    for k in range(n):
        k1 = f(q)
        if slopes is not None:
            slopes[0][k, 0], slopes[0][k, 1] = k1[slopes[1][0]], k1[slopes[1][1]]
        k2 = f([a + half * b for a, b in zip(q, k1, strict=True)])
        k3 = f([a + half * b for a, b in zip(q, k2, strict=True)])
        k4 = f([a + h * b for a, b in zip(q, k3, strict=True)])
        q = [
            a + sixth * (b1 + 2 * b2 + 2 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(q, k1, k2, k3, k4, strict=True)
        ]
        for s, value in enumerate(q):
            out[k + 1, s] = value
    if slopes is not None and seen is not None:
        last = f(q)
        slopes[0][n, 0], slopes[0][n, 1] = last[slopes[1][0]], last[slopes[1][1]]
        slopes[2][:] = seen.changed
