"""rulec.runtime.heap: freed memory kept for the next allocations.

Each case runs in a process of its own (the setting is process-wide). The check is behavioural:
after ``keep()``, allocating and freeing the same large arrays again page-faults (almost) never,
where malloc's defaults map and unmap them, and every round faults again (16 times at least, in
2 MB pages).
Mutants killed: ``keep`` returning True without calling ``mallopt`` (the later rounds fault);
``M_MMAP_MAX`` left as it is (a 64 MB block is still mapped afresh); the trim threshold left (the
3 MB block given back at the heap's top)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

ROUNDS = """
import json, resource, sys
import numpy as np
from rulec.runtime import heap
kept = heap.keep() if sys.argv[1] == "keep" else False
faults = []
for _ in range(4):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    big, top = np.ones(8 * 1024 * 1024), np.ones(3 * 1024 * 1024)  # 64 MB and 24 MB, touched
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
    del big, top
print(json.dumps({"kept": kept, "again": heap.kept(), "faults": faults}))
"""


def rounds(mode: str) -> dict[str, object]:
    done = subprocess.run(
        [sys.executable, "-c", ROUNDS, mode],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    out: dict[str, object] = json.loads(done.stdout)
    return out


linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")


@linux
def test_kept_memory_is_reused_without_page_faults() -> None:
    got = rounds("keep")
    assert got["kept"] is True and got["again"] is True
    faults = got["faults"]
    assert isinstance(faults, list)
    assert faults[0] > 10  # the first round touches fresh memory
    assert max(faults[1:]) <= 2, faults  # the later rounds reuse it


@linux
def test_defaults_map_large_blocks_afresh() -> None:
    """The premise of the test above: without keep() the same rounds fault every time."""
    got = rounds("return")
    assert got["kept"] is False and got["again"] is False
    faults = got["faults"]
    assert isinstance(faults, list)
    # 4 kB or 2 MB pages (transparent huge pages): a fresh 64 MB mapping faults 16 times at least
    assert min(faults) >= 16, faults


def test_keep_is_idempotent_and_harmless() -> None:
    from rulec.runtime import heap

    first = heap.keep()
    assert heap.keep() is first is heap.kept()
