"""Resampling on a ruleset's grid: hand-computed interpolation, gaps, headings and speeds, and a
per-vehicle reference (np.interp on each segment) on random tracks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.tracks.clean import clean
from rulec.tracks.project import Frame, Tracks, project
from rulec.tracks.read import Fixes
from rulec.tracks.resample import Grid, grid_for, resample

NAN = math.nan


def tracks(rows: list[tuple[str, float, float, float, float, float]], gap: float = 100.0) -> Tracks:
    """(id, t, x, y, course, speed) rows in metres → Tracks."""
    n = len(rows)
    fixes = Fixes(
        False,
        np.asarray([r[0] for r in rows], dtype=np.str_),
        np.asarray([r[1] for r in rows], dtype=float),
        np.asarray([[r[2], r[3]] for r in rows], dtype=float).reshape(n, 2),
        np.asarray([r[4] for r in rows], dtype=float),
        np.asarray([r[5] for r in rows], dtype=float),
        np.asarray([r[1] * 10 for r in rows], dtype=float),  # altitude: 10 m per second
        np.zeros(n, dtype=np.int64),
        np.arange(n, dtype=np.int64),
        ("f.csv",),
    )
    return project(clean(fixes, gap), Frame())


def test_positions_by_hand() -> None:
    # a: (0,0) at t=0, (10,0) at t=4, (10,8) at t=8; period 2 s, 2 substeps: instants every 1 s
    tr = tracks([("a", 0, 0, 0, NAN, NAN), ("a", 4, 10, 0, NAN, NAN), ("a", 8, 10, 8, NAN, NAN)])
    grid = grid_for(tr, period=2.0, substeps=2)
    assert grid == Grid(0.0, 2.0, 2, 4)
    s = resample(tr, grid, 0, 4)
    assert s.present.tolist() == [[True] * 4]
    assert s.path[0, 1].tolist() == [[5.0, 0.0], [7.5, 0.0], [10.0, 0.0]]  # t = 2, 3, 4
    assert s.path[0, 3].tolist() == [[10.0, 4.0], [10.0, 6.0], [10.0, 8.0]]  # t = 6, 7, 8
    # no course in the file: the path's direction and speed; at t=4 the piece after the fix
    assert s.heading[0].tolist() == pytest.approx([0.0, 0.0, math.pi / 2, math.pi / 2])
    assert s.speed[0].tolist() == pytest.approx([2.5, 2.5, 2.0, 2.0])
    assert s.alt[0].tolist() == pytest.approx([0.0, 20.0, 40.0, 60.0])


def test_a_course_is_interpolated_along_the_shorter_arc() -> None:
    # courses 265 and 285 deg (headings -175 and 175 deg): halfway is 275 deg, heading 175 deg,
    # not 0 deg (east) as a plain average of the headings would give
    tr = tracks([("a", 0, 0, 0, 265.0, 4.0), ("a", 2, -8, 0, 285.0, 6.0)])
    s = resample(tr, Grid(1.0, 1.0, 1, 1), 0, 1)
    assert s.heading[0, 0] == pytest.approx(math.radians(175))
    assert s.speed[0, 0] == pytest.approx(5.0)


def test_no_period_across_a_gap_or_beyond_the_ends() -> None:
    rows = [("a", t, t, 0, NAN, NAN) for t in (0, 1, 2, 3, 10, 11, 12)]
    tr = tracks(rows, gap=5.0)
    s = resample(tr, Grid(-1.0, 1.0, 4, 14), 0, 14)
    # periods [-1,0] .. [12,13]: present within [0,3] and [10,12] only
    assert np.flatnonzero(s.present[0]).tolist() == [1, 2, 3, 11, 12]
    assert np.isnan(s.path[0, 4]).all() and np.isnan(s.heading[0, 4])


def test_a_vehicle_that_stands_without_a_course_has_no_heading() -> None:
    tr = tracks([("a", 0, 5, 5, NAN, 0.0), ("a", 2, 5, 5, NAN, 0.0)])
    s = resample(tr, Grid(0.0, 1.0, 2, 2), 0, 2)
    assert s.present.all() and np.isnan(s.heading).all() and (s.speed == 0).all()


def reference(tr: Tracks, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Per vehicle, per segment, np.interp: the path (N, K, S+1, 2) and presence (N, K)."""
    times = grid.times(0, grid.count)
    n, k = len(tr.names), grid.count
    path = np.full((n, k, grid.substeps + 1, 2), np.nan)
    present = np.zeros((n, k), dtype=bool)
    for v in range(n):
        for seg in np.unique(tr.segment[tr.vehicle == v]):
            sel = tr.segment == seg
            t, xy = tr.t[sel], tr.xy[sel]
            for p in range(k):
                if t[0] <= times[p, 0] and times[p, -1] <= t[-1]:
                    present[v, p] = True
                    path[v, p, :, 0] = np.interp(times[p], t, xy[:, 0])
                    path[v, p, :, 1] = np.interp(times[p], t, xy[:, 1])
    return path, present


ROWS = st.lists(
    st.tuples(
        st.sampled_from(["a", "b", "c"]),
        st.floats(0, 40, allow_nan=False).map(lambda t: round(t, 2)),
        st.floats(-100, 100),
        st.floats(-100, 100),
        st.just(NAN),
        st.just(NAN),
    ),
    max_size=30,
)


@settings(max_examples=200, deadline=None)
@given(ROWS, st.sampled_from([0.5, 1.0, 3.0]), st.sampled_from([1, 4, 20]), st.floats(-2, 5))
def test_resampling_matches_interpolation_per_segment(
    rows: list[tuple[str, float, float, float, float, float]],
    period: float,
    substeps: int,
    start: float,
) -> None:
    tr = tracks(rows, gap=4.0)
    grid = Grid(start, period, substeps, 12)
    path, present = reference(tr, grid)
    s = resample(tr, grid, 0, grid.count)
    assert s.present.tolist() == present.tolist()
    assert np.allclose(s.path, path, equal_nan=True, atol=1e-9)
    # blocks of periods give the same as all at once
    t = resample(tr, grid, 5, 9)
    assert np.array_equal(t.path, s.path[:, 5:9], equal_nan=True)
