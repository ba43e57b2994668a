"""Trajectories plot (the paper's Fig. 11): a run → PNG of every agent's true path.

Each agent has its own colour, its name at the start and an arrow at the end; misbehaving robots
are drawn red and thicker and marked in the legend; goals and waypoints are black points.
"""

from __future__ import annotations

from pathlib import PurePath
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rulec.report.figures import agent_colours, plain, render
from rulec.sim.result import RunResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

SIZE = (8.0, 6.0)
"""Size of the figure in inches."""


def plot_trajectories(result: RunResult) -> bytes:
    """Run → PNG (800 × 600) of the true paths ``result.positions[:, i, :]`` and the goals."""

    def draw(fig: Figure) -> None:
        _draw_trajectories(fig.add_subplot(), result)

    return render(draw, *SIZE)


def _draw_trajectories(ax: Axes, result: RunResult) -> None:
    """Axes, run → the paths, goals, labels and legend drawn on the axes."""
    colours = agent_colours(result)
    for i, name in enumerate(result.names):
        bad = name in result.misbehaving
        _draw_path(ax, result.positions[:, i, :], name, colours[name], bad)
    _draw_goals(ax, result.goals)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(plain(f"True paths: {PurePath(result.scenario_file).name}"))
    ax.grid(True, alpha=0.3)
    if result.names:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")


def _draw_path(ax: Axes, path: NDArray[np.float64], name: str, colour: str, bad: bool) -> None:
    """Axes, an agent's (samples, 2) path → its line, its name at the start, an arrow at the end."""
    width = 3.0 if bad else 1.5
    label = f"{name} (misbehaving)" if bad else name
    ax.plot(path[:, 0], path[:, 1], color=colour, linewidth=width, label=plain(label))
    ax.plot([path[0, 0]], [path[0, 1]], marker="o", markersize=4, color=colour)
    ax.annotate(
        plain(name),
        xy=(path[0, 0], path[0, 1]),
        xytext=(4, 4),
        textcoords="offset points",
        color=colour,
        fontweight="bold" if bad else "normal",
    )
    _draw_end(ax, path, colour, width)


def _draw_end(ax: Axes, path: NDArray[np.float64], colour: str, width: float) -> None:
    """Axes, a path → an arrow along its last move at its end (a square if it never moves)."""
    moves = np.flatnonzero(np.any(path[1:] != path[:-1], axis=1))
    if moves.size == 0:
        ax.plot([path[-1, 0]], [path[-1, 1]], marker="s", markersize=6, color=colour)
        return
    (x0, y0), (x1, y1) = path[moves[-1]], path[moves[-1] + 1]
    arrow = {"arrowstyle": "-|>", "color": colour, "lw": width, "shrinkA": 0, "shrinkB": 0}
    ax.annotate("", xy=(x1, y1), xytext=(x0, y0), arrowprops=arrow)


def _draw_goals(ax: Axes, goals: tuple[tuple[float, float] | None, ...]) -> None:
    """Axes, a goal or None per agent → the goals as black points, one legend entry."""
    points = np.array([g for g in goals if g is not None], dtype=np.float64).reshape(-1, 2)
    if points.size:
        label = "goal / waypoint"
        ax.scatter(points[:, 0], points[:, 1], color="black", s=25, zorder=3, label=label)
