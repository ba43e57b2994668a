"""A ruleset file → its :class:`rulec.Monitor`, with what the monitors read from the ruleset.

The Monitor itself (:mod:`rulec.runtime.monitor`) needs only the generated package; two facts
about the ruleset make it stronger under noise, and they come from the Model: which states are the
pose's x and y (then a noisy measurement is verified from its uncertainty box), and which own-state
conditions read the position affinely (then they are decided at the box's corners).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rulec import expr as ex
from rulec.model import Model
from rulec.runtime.monitor import Agent, Monitor

__all__ = ["monitor", "monitor_options", "position_states"]


def position_states(model: Model) -> tuple[int, int] | None:
    """Indices of the states that are the pose's x and y, if they are plain states."""
    px, py = model.pose.x, model.pose.y
    if isinstance(px, ex.Ref) and isinstance(py, ex.Ref) and px.kind == py.kind == "state":
        names = model.state_names
        return names.index(px.name), names.index(py.name)
    return None


def monitor_options(model: Model) -> dict[str, Any]:
    """The Model → the keyword arguments ``position_states`` and ``decidable`` of a Monitor."""
    from rulec.sim.knowledge import corner_decidable

    return {"position_states": position_states(model), "decidable": corner_decidable(model)}


def monitor(
    ruleset: str | Path, agents: Mapping[str, Agent | str] | None = None, **options: Any
) -> Monitor:
    """A ruleset file, the agents (id → Agent or agent type) and the Monitor's other options
    (``keep_predictions``, ``record_bounds``, ``timings``) → a Monitor over its generated
    package, compiled on demand. Raises RulecError if the ruleset does not compile."""
    from rulec.api import load, load_monitor

    model = load(ruleset)
    return Monitor(load_monitor(ruleset), agents, **monitor_options(model), **options)
