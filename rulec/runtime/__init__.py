"""The runtime library that generated monitors import.

Only numpy and the standard library may be imported here (never the compiler, lark, z3, networkx or
jinja2), so that a generated package runs with `numpy` and `rulec.runtime` alone. Each submodule
is imported on first use.

Modules: ``consensus`` (logical consensus, eq. 8), ``geometry`` (regions in the body frame),
``kleene`` (three-valued knowledge, case splits), ``integrate`` (RK4), ``verify`` (Hausdorff
distance, verdicts, verification against a set), ``numeric`` (the rule language's functions),
``interval`` (its interval arithmetic), ``enclose`` (the reachable set of a set-valued law),
``names`` (scalar look-ups), ``scalar`` (the scalar layer of §8), ``monitor`` (the Monitor:
measurements → verdicts), with ``sensing`` (pairs, lower approximation), ``links`` (who talks to
whom), ``motion`` (paths by mode) and ``spatial`` (neighbours on a grid).
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = [
    "consensus",
    "enclose",
    "geometry",
    "integrate",
    "interval",
    "kleene",
    "links",
    "monitor",
    "motion",
    "names",
    "numeric",
    "scalar",
    "sensing",
    "spatial",
    "verify",
]


def __getattr__(name: str) -> ModuleType:
    """A submodule's name → the submodule, imported on first use (``rulec.runtime.monitor``
    after ``import rulec.runtime``), so that importing one module does not import them all."""
    if name not in __all__:
        raise AttributeError(f"module 'rulec.runtime' has no attribute {name!r}")
    return importlib.import_module(f"rulec.runtime.{name}")
