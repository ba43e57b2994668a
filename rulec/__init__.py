"""rulec: compile, check and run cooperation rules for teams of robots.

The public API: :func:`load` (a ruleset file → its Model), :func:`check` (→ a CheckReport).
"""

__version__ = "0.1.0"

from rulec.api import check, load

__all__ = ["__version__", "check", "load"]
