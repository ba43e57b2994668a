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

from rulec.report.figures import plain, render
from rulec.sim.result import RunResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

WIDTH = 10.0
"""Width of the figure in inches."""
ROW = 1.25
"""Height in inches of one target's panel."""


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


def consensus_size(targets: int) -> tuple[float, float]:
    """Number of targets with records → the size of the figure in inches."""
    return WIDTH, 1.2 + ROW * max(targets, 1)


def plot_consensus(result: RunResult) -> bytes:
    """Run → PNG of one panel per target, over time: the rounds the consensus used per period
    (bars) against the graph's diameter (Theorem 1's bound, a step line) and the optimal bound
    (dots)."""
    series = consensus_series(result)

    def draw(fig: Figure) -> None:
        if not series:
            ax = fig.add_subplot()
            ax.text(0.5, 0.5, "no consensus rounds recorded", ha="center", transform=ax.transAxes)
            ax.set_axis_off()
            return
        axes = fig.subplots(len(series), 1, sharex=True, squeeze=False)[:, 0]
        top = max(int(a[:, 1:].max()) for a in series.values())
        for ax, (target, a) in zip(axes, series.items(), strict=True):
            _draw_target(ax, result, target, a, top)
        axes[-1].set_xlabel("t [s] (period k starts at k·T)")
        fig.suptitle("Consensus rounds per period against the graph diameter and the optimal bound")
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize="small")

    return render(draw, *consensus_size(len(series)))


def _draw_target(ax: Axes, result: RunResult, target: str, a: NDArray[np.int64], top: int) -> None:
    """Axes, run, a target's series (period, rounds, diameter, optimal), the largest value →
    its panel."""
    from matplotlib.ticker import MaxNLocator

    T = result.period
    t = a[:, 0] * T
    ax.bar(t, a[:, 1], width=0.8 * T, align="edge", color="#607d8b", label="rounds used")
    ax.step(
        np.append(t, t[-1] + T),
        np.append(a[:, 2], a[-1, 2]),
        where="post",
        color="black",
        linestyle="--",
        linewidth=1.2,
        label="diameter",
    )
    known = a[:, 3] >= 0
    ax.plot(
        t[known] + 0.4 * T,
        a[known, 3],
        "o",
        color="white",
        markeredgecolor="black",
        markersize=4,
        label="optimal",
    )
    ax.set_ylim(-0.1, top + 0.6)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel(plain(target), rotation=0, ha="right", va="center", fontweight="bold")
    ax.grid(True, axis="x", alpha=0.3)
    ax.set_xlim(0.0, result.periods * T)


def _max_mean(values: NDArray[np.int64]) -> tuple[int, float]:
    """Values over periods → (max, mean)."""
    return int(values.max()), float(values.mean())
