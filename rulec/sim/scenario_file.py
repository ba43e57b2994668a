"""Scenario → the TOML text of a scenario file (LANGUAGE.md §6) that
:func:`rulec.sim.scenario.load_scenario` reads back as the same Scenario: a campaign's run
written out, to simulate and report on its own (``rulec simulate``).

    scenario_text(scenario, folder) → str   the ruleset named relative to ``folder``

Numbers are written with ``repr`` (they read back bit for bit); a behaviour's heading in
degrees (``heading_deg``), so that it reads back within rounding of the radians. A fault plan
is written as its loss and seed (the only faults a campaign draws).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path

from rulec.sim.scenario import AgentSpec, Behaviour, Scenario


def scenario_text(scenario: Scenario, folder: Path) -> str:
    """A Scenario and the folder its file will be in → the file's text."""
    rel = Path(os.path.relpath(scenario.ruleset, folder)).as_posix()
    lines = [
        f"ruleset = {_string(rel)}",
        f"duration = {_number(scenario.duration)}",
        f"seed = {scenario.seed}",
        f"substeps = {scenario.substeps}",
        f"description = {_string(scenario.description)}",
        "",
        "[sensing]",
        f"noise = {_number(scenario.noise)}",
    ]
    if scenario.comm_range is not None:
        lines += ["", "[communication]", f"range = {_number(scenario.comm_range)}"]
    elif scenario.links:
        pairs = ", ".join(f"[{_string(a)}, {_string(b)}]" for a, b in scenario.links)
        lines += ["", "[communication]", f"links = [{pairs}]"]
    if scenario.faults is not None:
        f = scenario.faults
        lines += ["", "[faults]", f"loss = {_number(f.loss)}", f"seed = {f.seed}"]
    for a in scenario.agents:
        lines += ["", *_agent(a)]
    return "\n".join(lines) + "\n"


def _agent(a: AgentSpec) -> list[str]:
    """One agent → its ``[[agent]]`` table."""
    lines = ["[[agent]]", f"name = {_string(a.name)}", f"type = {_string(a.type)}"]
    lines.append(f"state = {_table(a.state)}")
    if a.params:
        lines.append(f"params = {_table(a.params)}")
    if a.mode is not None:
        lines.append(f"mode = {_string(a.mode)}")
    lines.append(f"behavior = {_behaviour(a.behaviour)}")
    return lines


def _behaviour(b: Behaviour) -> str:
    """A behaviour → its inline table, with the keys its kind takes."""
    keys: dict[str, str] = {"kind": _string(b.kind)}
    if b.kind in ("stuck", "force", "swap"):
        keys["mode"] = _string(b.mode or "")
    if b.kind in ("stuck", "force", "bias"):
        keys["from"] = _number(b.start)
    if b.kind == "swap":
        keys["instead"] = _string(b.instead or "")
    if b.kind == "delay":
        keys["periods"] = str(b.periods)
    if b.kind == "bias":
        keys["heading_deg"] = _number(math.degrees(b.heading))
    return "{ " + ", ".join(f"{k} = {v}" for k, v in keys.items()) + " }"


def _table(values: Mapping[str, float]) -> str:
    """Names and numbers → an inline TOML table."""
    return "{ " + ", ".join(f"{k} = {_number(v)}" for k, v in values.items()) + " }"


def _number(value: float) -> str:
    """A finite number as TOML reads it back exactly."""
    return repr(float(value))


def _string(text: str) -> str:
    """A TOML basic string (JSON's escapes are TOML's)."""
    return json.dumps(text, ensure_ascii=False)
