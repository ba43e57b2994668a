"""Trajectories plot (the paper's Fig. 11): a run → PNG of every agent's true path.

Each agent has its own colour, its name at the start and an arrow at the end; misbehaving robots
are drawn red and thicker and marked in the legend; goals and waypoints are black points (those
outside the paths' extent as arrows at the edge pointing to them, with their coordinates). The
axes fit the paths. Where an observer flagged a target misbehaving, the target's path over the
flagged periods is overdrawn, and a marker per observer (its colour and shape) sits at the
target's true position at the start of the first period it flagged, with the time. When some
target was flagged, a second panel zooms on the first flagged stretch, every path within it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import PurePath
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rulec.report.figures import DPI, MISBEHAVING_COLOUR, agent_colours, mode_colour, plain, render
from rulec.sim.result import RunResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

SIZE = (8.0, 6.0)
"""Size of the figure in inches without a flag."""
SIZE_FLAGGED = (13.0, 6.0)
"""Size of the figure in inches with the zoom on a flagged stretch."""
MARKERS = ("X", "P", "D", "^", "v", "s", "*", "<", ">", "h")
"""The observers' marker shapes, by scenario order."""
PAD = 0.06
"""Margin around the paths, a fraction of their extent."""
ZOOM = 1
"""The zoom shows the flagged stretch and this many periods before and after it."""


@dataclass(frozen=True)
class Flag:
    """Observer ``observer`` flagged ``target`` misbehaving in ``periods`` (consecutive runs)."""

    observer: str
    target: str
    periods: tuple[int, ...]


def flags(result: RunResult) -> list[Flag]:
    """Run → every (observer, target) pair with misbehaving periods, by target then observer
    in scenario order."""
    out = []
    for target in result.names:
        for observer in result.names:
            trace = result.monitors.get((observer, target))
            if trace is None:
                continue
            bad = tuple(k for k, v in enumerate(trace.verdicts) if v == "misbehaving")
            if bad:
                out.append(Flag(observer, target, bad))
    return out


def plot_trajectories(result: RunResult) -> bytes:
    """Run → PNG (800 × 600, or 1300 × 600 with a zoom) of the true paths and the flags."""
    found = flags(result)

    def draw(fig: Figure) -> None:
        if found:
            whole, zoom = fig.subplots(1, 2, width_ratios=[3, 2])
            _draw_trajectories(whole, result, found, legend=False)
            _draw_zoom(zoom, result, found)
            handles, labels = whole.get_legend_handles_labels()
            fig.legend(handles, labels, loc="outside lower center", ncols=6, fontsize="small")
        else:
            _draw_trajectories(fig.add_subplot(), result, found, legend=True)

    return render(draw, *(SIZE_FLAGGED if found else SIZE))


def extent(result: RunResult) -> tuple[float, float, float, float]:
    """Run → (x0, x1, y0, y1): the finite paths' bounding box with a margin (at least 1 m)."""
    xy = result.positions.reshape(-1, 2)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if xy.size == 0:
        return -1.0, 1.0, -1.0, 1.0
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = np.maximum((hi - lo).max() * PAD, 1.0)
    return float(lo[0] - pad), float(hi[0] + pad), float(lo[1] - pad), float(hi[1] + pad)


def _draw_trajectories(ax: Axes, result: RunResult, found: list[Flag], legend: bool) -> None:
    """Axes, run, flags → the paths, goals, flags, labels and legend drawn on the axes."""
    colours = agent_colours(result)
    for i, name in enumerate(result.names):
        bad = name in result.misbehaving
        _draw_path(ax, result.positions[:, i, :], name, colours[name], bad)
    x0, x1, y0, y1 = extent(result)
    _draw_goals(ax, result.goals, (x0, x1, y0, y1))
    _draw_flags(ax, result, found, colours, label_times=True)
    ax.margins(PAD)  # autoscaled to the paths: goals outside them are arrows, not data
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(plain(f"True paths: {PurePath(result.scenario_file).name}"))
    ax.grid(True, alpha=0.3)
    if legend and result.names:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")


def _draw_zoom(ax: Axes, result: RunResult, found: list[Flag]) -> None:
    """Axes, run, flags → every path near the first flagged stretch, ZOOM periods around it."""
    first = min(found, key=lambda f: f.periods[0])
    target = first.target
    periods = sorted({k for f in found if f.target == target for k in f.periods})
    run = [periods[0]]
    for k in periods[1:]:
        if k != run[-1] + 1:
            break
        run.append(k)
    S, T = result.substeps, result.period
    k0, k1 = max(run[0] - ZOOM, 0), min(run[-1] + 1 + ZOOM, result.periods)
    window = slice(k0 * S, k1 * S + 1)
    i = result.names.index(target)
    core = result.positions[run[0] * S : (run[-1] + 1) * S + 1, i]
    centre = (core.min(axis=0) + core.max(axis=0)) / 2
    half = max(float(np.ptp(result.positions[window, i], axis=0).max()) / 2 * 1.1, 10.0)
    colours = agent_colours(result)
    for j, name in enumerate(result.names):
        path = result.positions[window, j]
        near = np.all(np.abs(path - centre) <= 2 * half, axis=1)
        if not near.any():
            continue
        bad = name in result.misbehaving
        ax.plot(path[:, 0], path[:, 1], color=colours[name], linewidth=3.0 if bad else 1.5)
        ax.plot(path[::S, 0], path[::S, 1], ".", color=colours[name], markersize=4)
        start = path[0]
        ax.annotate(
            plain(f"{name} {k0 * T:g} s"),
            xy=(start[0], start[1]),
            xytext=(3, -10),
            textcoords="offset points",
            color=colours[name],
            fontsize="small",
            clip_on=True,
        )
    _draw_predictions(ax, result, first, run)
    mine = [f for f in found if f.target == target]
    _draw_flags(ax, result, mine, colours, label_times=False)
    ax.legend(loc="upper left", fontsize="x-small")
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    by = ", ".join(f.observer for f in mine)
    title = f"Zoom on {k0 * T:g}–{k1 * T:g} s: {target} flagged at {run[0] * T:g} s by {by}"
    ax.set_title(plain(title), fontsize="medium")
    ax.grid(True, alpha=0.3)


def _draw_predictions(ax: Axes, result: RunResult, flag: Flag, run: list[int]) -> None:
    """Axes, run, the first flag, its flagged periods → the paths the flagging observer
    predicted for the target's candidate modes in those periods (dashed, the modes' colours)."""
    trace = result.monitors[(flag.observer, flag.target)]
    for m, mode in enumerate(result.mode_names):
        label: str | None = plain(f"{mode} as {flag.observer} predicted it")
        for k in run:
            path = trace.predicted[k, m]
            if np.isnan(path).all():
                continue
            ax.plot(path[:, 0], path[:, 1], "--", color=mode_colour(m), linewidth=1.5, label=label)
            label = None


def _draw_flags(
    ax: Axes, result: RunResult, found: list[Flag], colours: dict[str, str], label_times: bool
) -> None:
    """Axes, run, flags → the flagged stretches overdrawn, one marker per observer at the
    target's position at the start of its first flagged period, stacked above one another."""
    from matplotlib.transforms import offset_copy

    S, T = result.substeps, result.period
    shown: set[str] = set()
    by_target: dict[str, int] = {}
    labelled: set[str] = set()
    for f in found:
        i = result.names.index(f.target)
        for k in f.periods:
            seg = result.positions[k * S : (k + 1) * S + 1, i]
            ax.plot(seg[:, 0], seg[:, 1], color="black", linewidth=5.0, alpha=0.35, zorder=2)
        k = f.periods[0]
        x, y = result.positions[k * S, i]
        n = by_target.get(f.target, 0)
        by_target[f.target] = n + 1
        shift = offset_copy(ax.transData, x=0.0, y=12.0 * (n + 1) * DPI / 72, units="dots")
        o = result.names.index(f.observer)
        label = None if f.observer in shown else plain(f"flagged by {f.observer}")
        shown.add(f.observer)
        ax.plot(
            [x],
            [y],
            marker=MARKERS[o % len(MARKERS)],
            markersize=9,
            color=colours[f.observer],
            markeredgecolor="black",
            linestyle="none",
            transform=shift,
            zorder=5,
            label=label,
        )
        if label_times and f.target not in labelled:
            labelled.add(f.target)
            observers = [g.observer for g in found if g.target == f.target]
            first = min(g.periods[0] for g in found if g.target == f.target)
            by = ", ".join(observers)
            text = f"{f.target} flagged from {first * T:g} s (period {first}) by {by}"
            ax.annotate(
                plain(text),
                xy=(x, y),
                xytext=(10, -22),
                textcoords="offset points",
                color=MISBEHAVING_COLOUR,
                fontsize="small",
                fontweight="bold",
                zorder=6,
            )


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


def _draw_goals(
    ax: Axes,
    goals: tuple[tuple[float, float] | None, ...],
    box: tuple[float, float, float, float],
) -> None:
    """Axes, a goal or None per agent, the view → goals inside as black points (one legend
    entry), goals outside as a short arrow at the edge towards them, with their coordinates."""
    x0, x1, y0, y1 = box
    points = np.array([g for g in goals if g is not None], dtype=np.float64).reshape(-1, 2)
    inside = (
        (points[:, 0] >= x0) & (points[:, 0] <= x1) & (points[:, 1] >= y0) & (points[:, 1] <= y1)
    )
    if inside.any():
        label = "goal / waypoint"
        p = points[inside]
        ax.scatter(p[:, 0], p[:, 1], color="black", s=25, zorder=3, label=label)
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    half = np.array([(x1 - x0) / 2, (y1 - y0) / 2]) * 0.97
    for g in points[~inside]:
        d = g - centre
        scale = float(np.min(half / np.maximum(np.abs(d), 1e-300)))
        edge = centre + d * min(scale, 1.0)
        back = -d / max(float(np.hypot(*d)), 1e-300) * 30.0
        ax.annotate(
            "",
            xy=(edge[0], edge[1]),
            xytext=(back[0], back[1]),
            textcoords="offset points",
            arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.0},
        )
    if (~inside).any():
        far = "; ".join(f"({g[0]:g}, {g[1]:g})" for g in points[~inside])
        ax.text(
            0.5,
            -0.16,
            f"arrows at the edge: goals outside the view, at {far}",
            transform=ax.transAxes,
            ha="center",
            va="top",
            fontsize="x-small",
        )
