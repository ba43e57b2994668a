"""Figure plumbing shared by the report's plots: a drawing function → deterministic PNG bytes.

Every plot is drawn on a fixed-size figure with its own Agg canvas (no pyplot, so no global
backend switch and no figure registry to close) under matplotlib's default style (a user's
matplotlibrc cannot change the report), and saved without the "Software" stamp, so that one run
always gives byte-identical PNGs. matplotlib is imported only inside :func:`render`.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from rulec.sim.result import RunResult

DPI = 100
"""Dots per inch of every PNG: a figure of w × h inches is (100·w) × (100·h) pixels."""

VERDICT_COLOURS: Mapping[str, str] = {
    "cooperative": "#2e7d32",
    "uncertain": "#ffb300",
    "misbehaving": "#c62828",
    "unobserved": "#9e9e9e",
}
"""Colour of each verdict and reputation (LANGUAGE.md §4.10), in plots and in the HTML."""

MISBEHAVING_COLOUR = "#d62728"
PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
)
"""Colours of agents and modes: matplotlib's tab10 without its red, kept for misbehaving robots."""


def render(draw: Callable[[Figure], None], width: float, height: float) -> bytes:
    """A drawing function and a size in inches → the PNG of the figure it draws on."""
    import matplotlib.style
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with matplotlib.style.context("default"):
        fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
        FigureCanvasAgg(fig)
        draw(fig)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    return buf.getvalue()


MODE_PALETTE = (
    "#1f77b4",
    "#9467bd",
    "#e377c2",
    "#8c564b",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
    "#ff7f0e",
)
"""Colours of modes: blue, purple, pink, brown, cyan first, so that a mode is not read as a
verdict (green, amber, red) where both are drawn together."""


def mode_colour(index: int) -> str:
    """Index of a mode → its colour in :data:`MODE_PALETTE` (cycling)."""
    return MODE_PALETTE[index % len(MODE_PALETTE)]


def colour(index: int) -> str:
    """Index of an agent or mode → its colour in :data:`PALETTE` (cycling)."""
    return PALETTE[index % len(PALETTE)]


def agent_colours(result: RunResult) -> dict[str, str]:
    """Run → colour of each agent: red for the misbehaving ones, the palette for the others."""
    return {
        name: MISBEHAVING_COLOUR if name in result.misbehaving else colour(i)
        for i, name in enumerate(result.names)
    }


def plain(text: str) -> str:
    """Text from a scenario or ruleset → the same text for matplotlib, '$' not read as mathtext."""
    return text.replace("$", r"\$")
