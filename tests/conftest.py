"""Shared fixtures: the shipped rulesets and a small valid ruleset to derive bad ones from."""

from __future__ import annotations

from pathlib import Path

import pytest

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
