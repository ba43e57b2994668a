"""Shared fixtures: the shipped rulesets, a small valid ruleset to derive bad ones from, and the
numpy kernels for tests that compare runs bit for bit."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from rulec.runtime import jit

ROOT = Path(__file__).resolve().parent.parent
RULESETS = sorted((ROOT / "rulesets").glob("*.rules"))

BASE = """ruleset base
param v = 10, r = 100
period 1.0
accuracy 2.0
state x, y
input u in {0, 1}
pose x, y heading 0
dynamics {
  der x = v * u
  der y = 0
}
region near = disc(radius r)
event close = near
mode Idle initial { u = 0 }
mode Go { u = 1 }
rule Idle -> Go when close
rule Go -> Idle when not close
"""


@pytest.fixture
def base_source() -> str:
    return BASE


@pytest.fixture
def numpy_kernels(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """The numpy kernels for the test (and the processes it starts). Runs compared bit for bit
    must take one path: the compiled kernels' numbers differ from numpy's in the last bits, and
    under RULEC_KERNELS=auto a process that ran a large batch before takes the compiled path."""
    monkeypatch.setenv("RULEC_KERNELS", "numpy")
    jit.compiled.cache_clear()
    yield
    jit.compiled.cache_clear()
