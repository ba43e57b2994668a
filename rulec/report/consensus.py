"""Consensus summary: a run's consensus records → per-target figures and a plot over time.

Each record says, for one period and one target, how many rounds the logical consensus used,
the diameter of the communication graph (Theorem 1's bound) and the optimal bound (the rounds the
coverage needed, rulec.runtime.consensus.optimal_rounds).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rulec.report.figures import agent_colours, plain, render
from rulec.sim.result import RunResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.typing import LineStyleType

SIZE = (8.0, 3.5)
"""Size of the figure in inches."""
QUANTITIES: tuple[tuple[str, LineStyleType], ...] = (
    ("rounds", "-"),
    ("diameter", "--"),
    ("optimal", ":"),
)
"""The columns of a target's series after the period, with the line style of each."""


@dataclass(frozen=True)
class ConsensusSummary:
    """One target's consensus over the run: (max, mean) over its periods of each quantity."""

    target: str
    periods: int
    rounds: tuple[int, float]
    diameter: tuple[int, float]
    optimal: tuple[int, float]


def consensus_series(result: RunResult) -> dict[str, NDArray[np.int64]]:
    """Run → per target with records, in scenario order, an array (records, 4) sorted by period
    with columns period, rounds, diameter, optimal."""
    rows: dict[str, list[tuple[int, int, int, int]]] = {name: [] for name in result.names}
    for c in result.consensus:
        rows[c.target].append((c.period, c.rounds, c.diameter, c.optimal))
    return {t: np.array(sorted(r), dtype=np.int64) for t, r in rows.items() if r}


def summarise_consensus(result: RunResult) -> list[ConsensusSummary]:
    """Run → one summary per target with consensus records, in the order of consensus_series."""
    return [
        ConsensusSummary(t, len(a), *(_max_mean(a[:, j]) for j in (1, 2, 3)))
        for t, a in consensus_series(result).items()
    ]


def plot_consensus(result: RunResult) -> bytes:
    """Run → PNG (800 × 350) of rounds, diameter and optimal bound per target over time."""

    def draw(fig: Figure) -> None:
        _draw_consensus(fig.add_subplot(), result)

    return render(draw, *SIZE)


def _draw_consensus(ax: Axes, result: RunResult) -> None:
    """Axes, run → one line per target and quantity, colour per target, style per quantity."""
    from matplotlib.ticker import MaxNLocator

    series = consensus_series(result)
    colours = agent_colours(result)
    for target, a in series.items():
        for j, (_, style) in enumerate(QUANTITIES, start=1):
            ax.plot(a[:, 0] * result.period, a[:, j], style, marker=".", color=colours[target])
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("rounds")
    ax.set_title("Consensus rounds against graph diameter and optimal bound")
    ax.grid(True, alpha=0.3)
    if series:
        _legend(ax, [(plain(t), colours[t], "-") for t in series])
    else:
        ax.text(0.5, 0.5, "no consensus rounds recorded", ha="center", transform=ax.transAxes)


def _legend(ax: Axes, targets: list[tuple[str, str, LineStyleType]]) -> None:
    """Axes, (label, colour, style) per target → a legend of the targets, then of the quantities."""
    from matplotlib.lines import Line2D

    entries = targets + [(quantity, "black", style) for quantity, style in QUANTITIES]
    handles = [Line2D([], [], color=c, linestyle=s, label=text) for text, c, s in entries]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="x-small")


def _max_mean(values: NDArray[np.int64]) -> tuple[int, float]:
    """Values over periods → (max, mean)."""
    return int(values.max()), float(values.mean())
