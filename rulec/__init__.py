"""rulec: compile, check and run cooperation rules for teams of robots.

The public API: :func:`load` (a ruleset file → its Model), :func:`check` (→ a CheckReport),
:func:`compile` (→ a monitor package in a directory), :func:`load_monitor` (→ the imported
monitor package, compiled on demand).
"""

__version__ = "0.1.0"

from rulec.api import check, load, load_monitor
from rulec.api import compile_file as compile

__all__ = ["__version__", "check", "compile", "load", "load_monitor"]
