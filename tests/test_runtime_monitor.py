"""The public Monitor (rulec.runtime.monitor): its documented example, bad input, ids that come
and go, a station, and the Monitor against a direct computation written apart from it."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rulec
from rulec.runtime.monitor import Measurements, Monitor, Observations

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"
PLANET = ROOT / "rulesets" / "planet.rules"


def test_the_documented_example_prints_what_the_docs_say() -> None:
    text = (ROOT / "docs" / "MONITOR.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text, re.S)
    printed = re.search(r"prints\n\n```text\n(.*?)```", text, re.S)
    assert code is not None and printed is not None
    run = subprocess.run(
        [sys.executable, "-c", code.group(1)], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert run.stdout == printed.group(1)


def test_the_runtime_imports_only_numpy_the_standard_library_and_itself() -> None:
    allowed = set(sys.stdlib_module_names) | {"numpy", "__future__"}
    for path in sorted((ROOT / "rulec" / "runtime").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                ok = name.split(".")[0] in allowed or name.startswith("rulec.runtime")
                assert ok or name == "rulec.runtime", (path.name, name)


# --- a small two-aircraft situation ---------------------------------------------------------------


def two_aircraft(**kw: Any) -> Measurements:
    S = 20
    t = np.linspace(0.0, 1.0, S + 1)
    east = np.stack([20.0 * t, np.zeros(S + 1)], axis=1)
    fields: dict[str, Any] = {
        "k": 0,
        "t": 0.0,
        "ids": ["A1", "A2"],
        "pose": [[0.0, 0.0, 0.0], [500.0, 20.0, np.pi]],
        "state": {"x": [0.0, 500.0], "y": [0.0, 20.0]},
        "path": np.stack([east, [500.0, 20.0] - east]),
        "sigma": 0.5,
    }
    fields.update(kw)
    return Measurements(**fields)


@pytest.fixture
def mon() -> Monitor:
    m = rulec.monitor(EXAMPLE1)
    m.add("A1", "default", mode="Cruise")
    m.add("A2", "default", {"psi0": np.pi}, mode="Cruise")
    m.add_station("tower")
    return m


BAD_MEASUREMENTS = [
    ({"pose": [[0.0, 0.0, 0.0]]}, "Measurements.pose has shape (1, 3); expected (2, 3)"),
    ({"path": np.zeros((2, 1, 2))}, "Measurements.path has shape (2, 1, 2); expected (2, S + 1"),
    (
        {"pose": [[0.0, np.nan, 0.0], [500.0, 20.0, np.pi]]},
        "Measurements.pose: the values of 'A1' are not all finite (NaN or infinite)",
    ),
    ({"sigma": [0.5, -1.0]}, "Measurements.sigma of 'A2' is -1; a standard deviation is ≥ 0"),
    ({"sigma": [0.5, np.inf]}, "Measurements.sigma: the values of 'A2' are not all finite"),
    ({"ids": ["A1", "A1"]}, "Measurements.ids: id 'A1' appears twice"),
    ({"ids": ["A1", ""]}, "Measurements.ids: an id is a non-empty string, not ''"),
    ({"k": -1}, "the period number k is a whole number ≥ 0, not -1"),
    ({"t": float("nan")}, "Measurements.t is nan; it must be finite"),
    ({"state": np.zeros((2, 3))}, "Measurements.state has 3 columns; the ruleset has 2 states"),
    ({"state": {"x": [0.0, 1.0]}}, "Measurements.state: missing 'y'; the ruleset's states are"),
    ({"state": {"x": [0.0, 1.0], "y": [0, 1], "z": [0, 0]}}, "unknown state 'z'"),
    ({"state": {"x": [0.0, 1.0], "y": [0.0, np.nan]}}, "Measurements.state: the values of 'A2'"),
    ({"ids": ["A1", "B7"]}, "unknown id 'B7': register each agent with Monitor.add"),
    ({"ids": ["A1", "tower"]}, "'tower' is a station, not an agent to measure"),
]


@pytest.mark.parametrize(("change", "message"), BAD_MEASUREMENTS)
def test_bad_measurements_are_refused_with_a_clear_message(
    mon: Monitor, change: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValueError) as err:
        mon.period(two_aircraft(**change), links=[("A1", "A2")])
    assert message in str(err.value)
    assert mon.judged == 0 and mon.keys.size == 0  # nothing remembered from a refused period


BAD_REGISTRATIONS = [
    (("A3", "Glider"), "unknown agent type 'Glider'; expected one of 'default'"),
    (("A3", "default", {"speed": 1.0}), "unknown parameter 'speed'"),
    (("A3", "default", None, "Hover"), "unknown mode 'Hover'; expected one of 'Cruise'"),
    (("A1",), "id 'A1' is already registered"),
    (("",), "an id is a non-empty string"),
]


@pytest.mark.parametrize(("args", "message"), BAD_REGISTRATIONS)
def test_bad_registrations_are_refused(mon: Monitor, args: tuple[Any, ...], message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        mon.add(*args)


def test_bad_calls_are_refused(mon: Monitor) -> None:
    meas = two_aircraft()
    with pytest.raises(ValueError, match="observer 'A9' is not among the measured ids"):
        mon.observe(meas, observers=["A9"])
    with pytest.raises(ValueError, match="unknown station 'A1'; register it with add_station"):
        mon.observe(meas, station="A1")
    with pytest.raises(ValueError, match=re.escape("adjacency has shape (3, 3); expected (2, 2)")):
        mon.period(meas, links=np.zeros((3, 3), dtype=bool))
    cand = mon.candidates(mon.agree(mon.sense(mon.observe(meas))))
    with pytest.raises(ValueError, match="judge: measured paths have shape"):
        mon.judge(cand, measured=np.zeros((2, 5, 2)))
    with pytest.raises(ValueError, match="judge: paths have shape"):
        mon.judge(cand, paths=np.zeros((1, 21, 2)))
    obs = mon.observe(meas)
    with pytest.raises(ValueError, match="'A1' → 'A2' appears twice"):
        Observations(**{**_fields(obs), "observer": [0, 0], "target": [1, 1]})
    with pytest.raises(ValueError, match="'A1' observes itself"):
        Observations(**{**_fields(obs), "observer": [0, 1], "target": [0, 0]})
    with pytest.raises(ValueError, match=re.escape("target: an index is outside 0 … 1")):
        Observations(**{**_fields(obs), "target": [1, 2]})


def _fields(obs: Observations) -> dict[str, Any]:
    from dataclasses import fields

    return {f.name: getattr(obs, f.name) for f in fields(obs)}
