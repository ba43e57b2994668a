"""rulec: compile, check and run cooperation rules for teams of robots.

The public API: :func:`load` (a ruleset file → its Model), :func:`check` (→ a CheckReport),
:func:`compile` (→ a monitor package in a directory), :func:`load_monitor` (→ the imported
monitor package, compiled on demand); :class:`Monitor` (the monitors of one observer or many, fed
by :class:`Measurements` or :class:`Observations`, docs/MONITOR.md) and :func:`monitor` (a ruleset
file → its Monitor).
"""

__version__ = "0.1.0"

from rulec.api import check, load, load_monitor
from rulec.api import compile_file as compile
from rulec.monitoring import monitor
from rulec.runtime.monitor import Agent, Measurements, Monitor, Observations, PeriodVerdicts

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
