"""Monitors plot (the paper's Fig. 12): a run → PNG with one column per monitor shown.

Top panel: the target's measured path against the predicted path of every candidate mode, zoomed
on the periods that matter (:func:`focus`: the first flagged ones, else the worst fitting one, one
period either side), so that a deviation of a few metres shows. Bottom panel, over time: the
distance (the ruleset's, LANGUAGE.md §4.9) of every candidate and of the best one, the accuracy
line if known, the verdict of every period as a coloured band, and the zoomed periods framed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rulec.report.figures import VERDICT_COLOURS, mode_colour, plain, render
from rulec.sim.result import MonitorTrace, RunResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

COLUMN = (4.0, 6.5)
"""Size in inches of one monitor's column (paths above, distances below)."""
PER_ROW = 4
"""Monitors side by side before the figure wraps to another row of columns."""
FALLBACK = 4
"""Monitors shown when none watches a misbehaving robot: the most observed ones."""
FOCUS = 4
"""Periods the top panel of a monitor shows at most."""


def select_monitors(result: RunResult) -> list[MonitorTrace]:
    """Run → the monitors to show, in scenario order of (target, observer).

    Those whose target misbehaves; if there are none, the FALLBACK monitors with the most observed
    periods (ties in scenario order).
    """
    order = {name: i for i, name in enumerate(result.names)}
    traces = sorted(result.monitors.values(), key=lambda t: (order[t.target], order[t.observer]))
    watching_bad = [t for t in traces if t.target in result.misbehaving]
    if watching_bad:
        return watching_bad
    return sorted(traces, key=observed_periods, reverse=True)[:FALLBACK]


def observed_periods(trace: MonitorTrace) -> int:
    """Monitor → the number of periods in which its observer measured the target."""
    return sum(v != "unobserved" for v in trace.verdicts)


def best_distances(trace: MonitorTrace) -> NDArray[np.float64]:
    """Monitor → per period, the smallest distance over the candidates (NaN if none)."""
    best: NDArray[np.float64] = np.fmin.reduce(trace.distances, axis=1, initial=np.nan)
    return best


def monitors_size(count: int) -> tuple[float, float]:
    """Number of monitors shown → the size of the figure in inches."""
    columns, rows = _grid(count)
    return COLUMN[0] * columns, COLUMN[1] * rows


def plot_monitors(result: RunResult, accuracy: float | None = None) -> bytes:
    """Run and the ruleset's accuracy (None: no line) → PNG of the monitors of select_monitors."""
    traces = select_monitors(result)

    def draw(fig: Figure) -> None:
        if traces:
            _draw_grid(fig, traces, result, accuracy)
        else:
            fig.text(0.5, 0.5, "no monitor to show", ha="center", va="center")

    return render(draw, *monitors_size(len(traces)))


def _grid(count: int) -> tuple[int, int]:
    """Number of monitors → (columns, rows of columns) of the figure, at least 1 × 1."""
    return min(max(count, 1), PER_ROW), max(-(-count // PER_ROW), 1)


def _draw_grid(
    fig: Figure, traces: Sequence[MonitorTrace], result: RunResult, accuracy: float | None
) -> None:
    """Figure, monitors, run, accuracy → one column of two panels per monitor, spares hidden."""
    columns, rows = _grid(len(traces))
    axes = fig.subplots(2 * rows, columns, squeeze=False, height_ratios=[5, 4] * rows)
    for n in range(rows * columns):
        row, column = divmod(n, columns)
        top, bottom = axes[2 * row, column], axes[2 * row + 1, column]
        if n < len(traces):
            _draw_paths(top, traces[n], result.mode_names, result.period)
            _draw_distances(bottom, traces[n], result.period, accuracy)
        else:
            top.set_visible(False)
            bottom.set_visible(False)


def focus(trace: MonitorTrace) -> tuple[int, int] | None:
    """Monitor → the periods (first, last) its top panel shows: its first run of misbehaving
    periods, else the observed period whose best candidate is farthest, one period either side
    (within the observed ones), FOCUS periods at most; None if it never observed its target."""
    observed = [k for k, v in enumerate(trace.verdicts) if v != "unobserved"]
    if not observed:
        return None
    bad = [k for k in observed if trace.verdicts[k] == "misbehaving"]
    if bad:
        first = last = bad[0]
        while last + 1 in bad:
            last += 1
    else:
        best = best_distances(trace)
        scores = np.where(np.isnan(best[observed]), -np.inf, best[observed])
        first = last = observed[int(np.argmax(scores))]
    lo = first - 1 if first - 1 in observed else first
    hi = last + 1 if last + 1 in observed else last
    return lo, min(hi, lo + FOCUS - 1)


def _draw_paths(ax: Axes, trace: MonitorTrace, mode_names: Sequence[str], period: float) -> None:
    """Axes, monitor → measured path of the target (black, a dot at each period's start) and the
    predicted path of every candidate mode, over the focus periods."""
    span = focus(trace)
    ax.set_title(plain(f"{trace.observer} watching {trace.target}"), fontweight="bold")
    if span is None:
        ax.text(0.5, 0.5, "never observed", ha="center", transform=ax.transAxes)
        return
    lo, hi = span
    shown = slice(lo, hi + 1)
    measured = _polyline(trace.measured[shown])
    ax.plot(measured[:, 0], measured[:, 1], color="black", linewidth=2.0, label="measured")
    starts = trace.measured[shown, 0]
    ax.plot(starts[:, 0], starts[:, 1], "o", color="black", markersize=4)
    for k, (x, y) in zip(range(lo, hi + 1), starts, strict=True):
        if np.isfinite(x) and np.isfinite(y):
            ax.annotate(
                f"{k * period:g} s",
                xy=(x, y),
                xytext=(0, 6),
                textcoords="offset points",
                fontsize="x-small",
                ha="center",
            )
    for m, name in enumerate(mode_names):
        line = _polyline(trace.predicted[shown, m])
        if not np.isnan(line).all():
            ax.plot(
                line[:, 0], line[:, 1], "--", color=mode_colour(m), linewidth=1.5, label=plain(name)
            )
    ax.set_aspect("equal", adjustable="datalim")
    when = f"periods {lo}–{hi} ({lo * period:g}–{(hi + 1) * period:g} s)"
    ax.set_xlabel(f"x [m], {when}")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="x-small")


def _draw_distances(ax: Axes, trace: MonitorTrace, period: float, accuracy: float | None) -> None:
    """Axes, monitor, period T, accuracy → every candidate's distance and the best one over
    time, on bands of the verdicts, the focus periods framed."""
    shown: set[str] = set()
    for start, stop, verdict in _runs(trace.verdicts):
        label = None if verdict in shown else verdict
        shown.add(verdict)
        ax.axvspan(
            start * period,
            stop * period,
            color=VERDICT_COLOURS[verdict],
            alpha=0.25,
            linewidth=0,
            label=label,
        )
    times = (np.arange(len(trace.verdicts)) + 0.5) * period
    for m in range(trace.distances.shape[1]):
        label = "each candidate (its mode's colour)" if m == 0 else None
        ax.plot(times, trace.distances[:, m], ".", color=mode_colour(m), markersize=3, label=label)
    ax.plot(times, best_distances(trace), "-", color="black", linewidth=1.2, label="best candidate")
    if accuracy is not None:
        ax.axhline(accuracy, color="black", linestyle="--", linewidth=1.0, label="accuracy")
    span = focus(trace)
    if span is not None:
        ax.axvspan(
            span[0] * period,
            (span[1] + 1) * period,
            fill=False,
            edgecolor="black",
            linewidth=1.0,
            label="shown above",
        )
    ax.set_xlim(0.0, len(trace.verdicts) * period)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance [m]")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.25), ncols=2, fontsize="x-small")


def _polyline(segments: NDArray[np.float64]) -> NDArray[np.float64]:
    """Paths of every period (periods, samples, 2) → one (points, 2) line, NaN between periods."""
    gap = np.full((segments.shape[0], 1, 2), np.nan)
    return np.concatenate([segments, gap], axis=1).reshape(-1, 2)


def _runs(verdicts: Sequence[str]) -> list[tuple[int, int, str]]:
    """Verdict per period → maximal runs (first period, period after the last, verdict)."""
    runs: list[tuple[int, int, str]] = []
    for k, verdict in enumerate(verdicts):
        if runs and runs[-1][2] == verdict:
            runs[-1] = (runs[-1][0], k + 1, verdict)
        else:
            runs.append((k, k + 1, verdict))
    return runs
