"""Regions: region shapes at every agent type's values → ``empty-region`` findings.

Emptiness has a closed form (:func:`rulec.checker.geometry.region_empty_reason`): a range with no
distance, a bearing interval of zero width, a box side of no length, a height band or a course
interval of no width. An empty region's sub-event is always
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
            a.name: geo.region_empty_reason(geo.numeric_region(region, a.values))
            for a in model.agents.values()
        }
        bad = [a for a, why in reasons.items() if why is not None]
        if bad:
            why, by_filter = reasons[bad[0]] or ("", False)
            out.append(empty_region(model, region, bad, why, by_filter))
    return out


def empty_region(
    model: Model, region: Region, agents: list[str], why: str, by_filter: bool = False
) -> Diagnostic:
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
        (
            "its sub-event would always be false; give the bounds with the lower one first "
            "(e.g. `height -300 .. 300`, `course 135 .. 225`)"
            if by_filter
            else "its sub-event would always be false; give the shape bounds with the lower one "
            "first (e.g. `range 0 .. 300`, `bearing 315 .. 45`)"
        ),
    )
