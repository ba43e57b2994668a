"""Regions: region shapes at every agent type's values → ``empty-region`` findings.

Emptiness has a closed form (:func:`rulec.checker.geometry.empty_reason`): a range with no distance,
a bearing interval of zero width, a box side of no length. An empty region's sub-event is always
false, which is never what a rule means.
"""

from __future__ import annotations

from rulec.checker import geometry as geo
from rulec.checker import report
from rulec.diagnostics import Diagnostic
from rulec.model.ir import Model, Region


def check_empty_regions(model: Model) -> list[Diagnostic]:
    """The Model → an empty-region error per region empty for some agent type."""
    out = []
    for region in model.regions.values():
        reasons = {
            a.name: geo.empty_reason(geo.numeric_shape(region.shape, a.values))
            for a in model.agents.values()
        }
        bad = [a for a, why in reasons.items() if why is not None]
        if bad:
            out.append(empty_region(model, region, bad, str(reasons[bad[0]])))
    return out


def empty_region(model: Model, region: Region, agents: list[str], why: str) -> Diagnostic:
    """The finding: which bound is empty, for which agent types."""
    who = (
        ""
        if len(agents) == len(model.agents)
        else f" for agent type{'s' * (len(agents) > 1)} {report.names(agents)}"
    )
    return Diagnostic(
        "empty-region",
        "error",
        f"region `{region.name}` contains no point{who}: {why}",
        region.span,
        "its sub-event would always be false; give the shape bounds with the lower one first "
        "(e.g. `range 0 .. 300`, `bearing 315 .. 45`)",
    )
