"""The process's heap for a loop of periods: freed memory kept for the next period.

A period allocates the same large arrays every time (paths of every candidate, the box search's
grids, the gathers of the verification): tens of megabytes at N = 10,000. glibc's malloc serves a
block of 128 kB or more (the threshold grows with use, up to 32 MB) by a fresh ``mmap`` and gives it
back to the kernel on ``free``, and trims the top of its heap past 128 kB: every period then
touches fresh pages, and the first touch of each page is a page fault, whose cost is that of the
kernel zeroing the page and, in a virtual machine whose host backs guest memory lazily or takes
freed memory back (free page reporting, ballooning), of the host backing it again. Measured on a
2-core virtual machine: the first touch of 64 MB took 12 to 320 ms, a rewrite of the same 64 MB
6 ms; at N = 10,000 a period page-faulted 6,000 to 9,000 times, and its box search took 130 to
690 ms for the same work.

:func:`keep` asks malloc to serve every block from its heap (``M_MMAP_MAX`` = 0) and never to
trim it (``M_TRIM_THRESHOLD`` above any heap), so the memory of one period is reused by the next
one without page faults: after the first periods, when the heap has grown to the period's peak,
a period page-faults a few times, if at all. The price is that the process keeps the memory of
its peak until it exits, which a monitor running period after period would use again anyway.
The command-line runs of periods (``rulec simulate``, ``rulec replay``, ``rulec node``; a
campaign's runs are small teams) call it; a program that drives a :class:`rulec.Monitor` in a
loop may call it too. It changes how much memory is returned, never a result.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

__all__ = ["M_MMAP_MAX", "M_TRIM_THRESHOLD", "keep", "kept"]

M_TRIM_THRESHOLD = -1  # glibc's malloc.h
M_MMAP_MAX = -4
TRIM = 2**31 - 1  # the largest threshold (an int): above any heap these runs grow

_kept = False


def keep() -> bool:
    """Freed memory stays in the process's heap for the next allocations (glibc's ``mallopt``);
    True where it took effect (glibc), False elsewhere (another C library, or no ``mallopt``),
    which changes nothing else. Calling it again does nothing more."""
    global _kept
    if _kept:
        return True
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    trimmed = mallopt(M_TRIM_THRESHOLD, TRIM)
    mapped = mallopt(M_MMAP_MAX, 0)
    _kept = bool(trimmed and mapped)  # mallopt returns 1 on success, 0 on error
    return _kept


def kept() -> bool:
    """Whether :func:`keep` has taken effect in this process."""
    return _kept
