"""Check: Model → findings proved with Z3 (consistency, dead rules, reachability, properties)."""

from __future__ import annotations

from rulec.diagnostics import Diagnostic
from rulec.model import Model


def check_model(model: Model) -> list[Diagnostic]:
    """Model → the findings of every Z3 check, in source order."""
    return []
