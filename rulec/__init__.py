"""rulec: compile, check and run cooperation rules for teams of robots.

The public API: :func:`load` (a ruleset file → its Model), :func:`check` (→ a CheckReport),
:func:`compile` (→ a monitor package in a directory), :func:`load_monitor` (→ the imported
monitor package, compiled on demand); :class:`Monitor` (the monitors of one observer or many, fed
by :class:`Measurements` or :class:`Observations`, docs/MONITOR.md) and :func:`monitor` (a ruleset
file → its Monitor).

Each name is imported on first use, so a command that only parses and checks never loads the
runtime it does not run.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from rulec.api import check, load, load_monitor
    from rulec.api import compile_file as compile
    from rulec.monitoring import monitor
    from rulec.runtime.monitor import Agent, Measurements, Monitor, Observations, PeriodVerdicts

_WHERE = {
    "check": ("rulec.api", "check"),
    "load": ("rulec.api", "load"),
    "load_monitor": ("rulec.api", "load_monitor"),
    "compile": ("rulec.api", "compile_file"),
    "monitor": ("rulec.monitoring", "monitor"),
    **{
        name: ("rulec.runtime.monitor", name)
        for name in ("Agent", "Measurements", "Monitor", "Observations", "PeriodVerdicts")
    },
}


def __getattr__(name: str) -> Any:
    """A public name → its object, imported from its module on first use."""
    if name not in _WHERE:
        raise AttributeError(f"module 'rulec' has no attribute {name!r}")
    module, attribute = _WHERE[name]
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value


__all__ = [
    "Agent",
    "Measurements",
    "Monitor",
    "Observations",
    "PeriodVerdicts",
    "__version__",
    "check",
    "compile",
    "load",
    "load_monitor",
    "monitor",
]
