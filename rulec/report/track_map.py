"""The map of a replay: a :class:`~rulec.replay.ReplayResult` → the PNG of every vehicle's track
in the projected frame (kilometres east and north of the origin, whose latitude and longitude the
title gives), with the periods judged misbehaving (red crosses) and uncertain (amber dots) marked
where the vehicle was at their start. The vehicles judged misbehaving are drawn in colour and
named (with a dozen vehicles or fewer, all are); the others in grey.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rulec.report.figures import VERDICT_COLOURS, colour, plain, render

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from rulec.replay import ReplayResult

MAX_LABELS = 12
"""Vehicles named on the map (the most often misbehaving)."""


def plot_map(result: ReplayResult) -> bytes:
    """Replay → the map's PNG."""

    def draw(fig: Figure) -> None:
        ax = fig.add_subplot()
        _draw(ax, result)

    return render(draw, 9.0, 8.0)


def origin_text(result: ReplayResult) -> str:
    """The frame's origin, e.g. "origin 40.63146° N, 73.94322° W" (or "x/y as given")."""
    frame = result.loaded.tracks.frame
    if frame.lat0 is None or frame.lon0 is None:
        return "x, y as given in the files"
    ns = "N" if frame.lat0 >= 0 else "S"
    ew = "E" if frame.lon0 >= 0 else "W"
    return f"origin {abs(frame.lat0):.5f}° {ns}, {abs(frame.lon0):.5f}° {ew}"


def flagged_vehicles(result: ReplayResult) -> list[int]:
    """Vehicles with a misbehaving period, most periods first."""
    bad = np.count_nonzero(result.verdict == 2, axis=1)
    order = np.argsort(-bad, kind="stable")
    return [int(i) for i in order if bad[i] > 0]


def _draw(ax: Axes, result: ReplayResult) -> None:
    from matplotlib.collections import LineCollection

    tr = result.loaded.tracks
    bad = flagged_vehicles(result)
    style = {v: colour(i) for i, v in enumerate(bad)}
    grey = [v for v in range(len(result.names)) if v not in style]
    ax.add_collection(LineCollection(_lines(tr.xy, tr.segment, tr.vehicle, grey), colors="#757575",
                                     linewidths=0.8, label="tracks"))  # fmt: skip
    for v in bad:
        lines = _lines(tr.xy, tr.segment, tr.vehicle, [v])
        ax.add_collection(LineCollection(lines, colors=style[v], linewidths=1.4))
    _marks(ax, result)
    _starts(ax, result, style)
    for v in bad[:MAX_LABELS]:
        where = result.marks.xy[(result.marks.vehicle == v) & (result.marks.verdict == 2)]
        ax.annotate(plain(result.names[v]), where.mean(axis=0) / 1000, fontsize=8, color=style[v],
                    xytext=(4, 4), textcoords="offset points")  # fmt: skip
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [km]")
    ax.set_ylabel("north [km]")
    ax.set_title(
        plain(f"{result.name}: {len(result.names)} vehicles, {origin_text(result)}"), fontsize=10
    )
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="best", fontsize=8)


def _marks(ax: Axes, result: ReplayResult) -> None:
    m = result.marks
    for code, marker, size, alpha, name in (
        (1, "o", 4, 0.4, "uncertain"),
        (2, "x", 30, 1.0, "misbehaving"),
    ):
        at = m.xy[m.verdict == code] / 1000
        if not len(at):
            continue
        ax.scatter(at[:, 0], at[:, 1], s=size, marker=marker, color=VERDICT_COLOURS[name],
                   alpha=alpha, label=f"{name} ({len(at)} periods)", zorder=2 + code,
                   linewidths=1.2)  # fmt: skip


def _starts(ax: Axes, result: ReplayResult, style: dict[int, str]) -> None:
    """A dot where each track begins; with few vehicles, each one named there (grey ones too)."""
    tr = result.loaded.tracks
    if not len(tr.vehicle):
        return
    first = np.flatnonzero(np.r_[True, np.diff(tr.vehicle) != 0])
    xy = tr.xy[first] / 1000
    ax.scatter(xy[:, 0], xy[:, 1], s=5, color="#616161", zorder=3, label="start of a track")
    if len(first) > MAX_LABELS:
        return
    for i, p in zip(tr.vehicle[first].tolist(), xy, strict=True):
        if i not in style:
            ax.annotate(plain(result.names[i]), p, fontsize=8, color="#424242",
                        xytext=(4, -10), textcoords="offset points")  # fmt: skip


def _lines(xy: NDArray[np.float64], segment: NDArray[np.int64], vehicle: NDArray[np.int64],
           which: list[int]) -> list[NDArray[np.float64]]:  # fmt: skip
    """The polylines (km) of the segments of the vehicles ``which``."""
    keep = np.isin(vehicle, np.asarray(which, dtype=np.int64))
    seg, pts = segment[keep], xy[keep] / 1000
    if not len(seg):
        return []
    cuts = np.flatnonzero(np.diff(seg)) + 1
    return list(np.split(pts, cuts))
