"""The optional compiled path: numba kernels, with the pure-numpy code as the reference.

rulec's hot loops (integration, verification, the uncertainty-box search) have two
implementations: the numpy one, which is the reference and always present, and a compiled one
through numba (``pip install 'rulec[fast]'``). Both give the same verdicts; the tests compare them.

Which path runs is chosen once per process by ``$RULEC_KERNELS``:

- ``auto`` (default): compiled where numba imports, for batches of :data:`AUTO_ROWS` rows or
  more (below, numba's start-up, a second or more per process, costs more than the kernels
  save), numpy otherwise;
- ``numpy``: the reference path, even where numba is installed;
- ``compiled``: numba for every batch, and an error (:class:`KernelsUnavailable`) where it
  does not import.

:func:`compiled` says whether the compiled path is on, :func:`use` whether a batch takes it;
:func:`njit` compiles a kernel (cached on
disk by numba, next to the module that defines it) or returns it unchanged when the path is off,
so a kernel written for numba also runs, slowly, as plain Python.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import cache
from typing import Any, TypeVar, cast

__all__ = [
    "AUTO_ROWS",
    "CHOICES",
    "KernelsUnavailable",
    "choice",
    "compiled",
    "inlined",
    "njit",
    "use",
]

F = TypeVar("F", bound=Callable[..., Any])
CHOICES = ("auto", "numpy", "compiled")
"""The values of ``$RULEC_KERNELS``."""
AUTO_ROWS = 2048
"""Under ``auto``, the smallest batch (paths, pairs or agents) that takes the compiled path."""


class KernelsUnavailable(RuntimeError):
    """``RULEC_KERNELS=compiled`` where numba does not import (or a bad value of the variable)."""


def choice() -> str:
    """The value of ``$RULEC_KERNELS`` (``auto`` if unset); KernelsUnavailable if it is not one of
    :data:`CHOICES`."""
    value = os.environ.get("RULEC_KERNELS", "auto").strip().lower() or "auto"
    if value not in CHOICES:
        raise KernelsUnavailable(f"RULEC_KERNELS={value!r}: expected one of {', '.join(CHOICES)}")
    return value


@cache
def compiled() -> bool:
    """Whether the compiled kernels run in this process (decided once)."""
    wanted = choice()
    if wanted == "numpy":
        return False
    try:
        import numba  # noqa: F401
    except ImportError as e:
        if wanted == "compiled":
            raise KernelsUnavailable(
                "RULEC_KERNELS=compiled but numba does not import "
                f"({e}); install it with: pip install 'rulec[fast]'"
            ) from e
        return False
    return True


def use(rows: int) -> bool:
    """Whether a batch of ``rows`` rows runs compiled: always with ``RULEC_KERNELS=compiled``,
    never with ``numpy``; with ``auto`` (where numba imports) from :data:`AUTO_ROWS` rows on, and
    every batch after the first that did (numba's start-up is then paid). Both paths give the
    same verdicts on the tests' swarms and rulesets, so a process may mix them; their numbers
    may differ in the last bits (the C library's ``atan2``, ``sin``, ``cos`` against numpy's), so
    a decision exactly at a boundary (a distance at the accuracy, a controlled row's estimate at
    its budget) may go either way, and two runs compared bit for bit must take one path."""
    global _warm
    if not compiled():
        return False
    if _warm or rows >= AUTO_ROWS or choice() == "compiled":
        _warm = True
        return True
    return False


_warm = False  # a batch of this process has taken the compiled path


def njit(fn: F, *, ieee: bool = False, cache: bool = True) -> F:
    """``fn`` compiled by numba in nopython mode (no Python objects inside) where the compiled
    path is on, else ``fn`` itself. The machine code is cached on disk by numba where the
    function comes from a file it can write beside (else it is compiled in each process).
    ``ieee``: float division by zero gives inf or NaN as in numpy (numba's
    ``error_model="numpy"``) instead of raising ZeroDivisionError; ``cache=False``: compiled in
    this process, neither read from numba's cache nor written to it."""
    if not compiled():
        return fn
    import numba

    options: dict[str, Any] = {"nogil": True, "error_model": "numpy" if ieee else "python"}
    if not cache:
        return cast(F, numba.njit(cache=False, **options)(fn))
    try:
        return cast(F, numba.njit(cache=True, **options)(fn))
    except RuntimeError:  # numba finds no place to cache it (code not from a file)
        return cast(F, numba.njit(cache=False, **options)(fn))


def inlined(fn: F) -> F:
    """``fn`` compiled by numba to be inlined where a kernel calls it (``inline="always"``: numba
    copies its code into the caller, so that LLVM may vectorise the caller's loop), with IEEE
    division; numba must import."""
    import numba

    return cast(F, numba.njit(inline="always", error_model="numpy")(fn))
