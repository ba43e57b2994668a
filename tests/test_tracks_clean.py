"""Cleaning: stale and repeated reports dropped, tracks cut at gaps, selection; against a
row-by-row reference."""

from __future__ import annotations

from collections import Counter

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.tracks.clean import clean
from rulec.tracks.read import Fixes


def fixes(rows: list[tuple[str, float, float, float, float]]) -> Fixes:
    """(id, t, x, y, speed) rows → Fixes in metres."""
    n = len(rows)
    return Fixes(
        False,
        np.asarray([r[0] for r in rows], dtype=np.str_),
        np.asarray([r[1] for r in rows], dtype=float),
        np.asarray([[r[2], r[3]] for r in rows], dtype=float).reshape(n, 2),
        np.full(n, np.nan),
        np.asarray([r[4] for r in rows], dtype=float),
        np.full(n, np.nan),
        np.zeros(n, dtype=np.int64),
        np.arange(2, n + 2, dtype=np.int64),
        ("f.csv",),
    )


NAN = float("nan")


def test_a_repeated_position_is_stale_not_a_stop() -> None:
    rows = [
        ("a", 0, 0, 0, NAN),
        ("a", 1, 0, 0, NAN),  # ADS-B repeats the last position: stale
        ("a", 2, 0, 0, NAN),  # stale
        ("a", 3, 30, 0, NAN),
        ("a", 4, 30, 0, 0.0),  # a reported speed of zero: a real stop, kept
    ]
    seg = clean(fixes(rows), max_gap=10)
    assert list(seg.fixes.t) == [0, 3, 4]
    assert seg.dropped["stale (position repeated)"] == 2


def test_same_time_keeps_the_first_and_tracks_are_sorted() -> None:
    rows = [("b", 5, 1, 1, NAN), ("a", 2, 0, 0, NAN), ("a", 1, 5, 5, NAN), ("a", 1, 6, 6, NAN)]
    seg = clean(fixes(rows), max_gap=10)
    assert seg.names == ("a",)  # b is a lone fix
    assert list(seg.fixes.t) == [1, 2] and seg.fixes.pos[0].tolist() == [5, 5]
    assert seg.dropped["same time as an earlier fix"] == 1
    assert seg.dropped["lone fix (no other within --max-gap)"] == 1


def test_a_gap_cuts_a_track() -> None:
    rows = [("a", t, t, 0, NAN) for t in (0, 1, 2, 20, 21, 50)]
    seg = clean(fixes(rows), max_gap=5)
    assert list(seg.fixes.t) == [0, 1, 2, 20, 21]  # 50 is alone after a gap
    assert list(seg.segment) == [0, 0, 0, 1, 1] and seg.gaps == 1 and seg.count == 2


def test_selection_by_id_and_window() -> None:
    rows = [("a", t, t, 0, NAN) for t in range(0, 100, 10)] + [
        ("b", 0, 0, 0, NAN),
        ("b", 1, 1, 1, NAN),
    ]
    seg = clean(fixes(rows), max_gap=10, ids={"a"}, start=30, end=60)
    assert list(seg.fixes.t) == [20, 30, 40, 50, 60, 70]  # the window widened by max_gap
    assert seg.dropped["not in --ids"] == 2 and seg.dropped["outside --start/--end"] == 4


def reference(rows: list[tuple[str, float, float, float, float]], gap: float) -> list[list[float]]:
    """The docstring's rules, row by row: the kept times of each segment."""
    out: list[list[float]] = []
    for vid in sorted({r[0] for r in rows}):
        mine = sorted((r for r in rows if r[0] == vid), key=lambda r: r[1])  # stable
        timely: list[tuple[str, float, float, float, float]] = []
        for r in mine:
            if not timely or r[1] != timely[-1][1]:
                timely.append(r)
        kept: list[tuple[str, float, float, float, float]] = []
        for r in timely:
            if not kept or (r[2], r[3]) != (kept[-1][2], kept[-1][3]) or r[4] == 0.0:
                kept.append(r)
        segments: list[list[float]] = []
        for r in kept:
            if segments and r[1] - segments[-1][-1] <= gap:
                segments[-1].append(r[1])
            else:
                segments.append([r[1]])
        out += [s for s in segments if len(s) > 1]
    return out


ROW = st.tuples(
    st.sampled_from(["a", "b", "c"]),
    st.integers(0, 30).map(float),
    st.integers(0, 2).map(float),
    st.integers(0, 1).map(float),
    st.sampled_from([NAN, 0.0, 1.0]),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(ROW, max_size=40), st.sampled_from([1.0, 3.0, 10.0]))
def test_clean_matches_a_row_by_row_reference(
    rows: list[tuple[str, float, float, float, float]], gap: float
) -> None:
    seg = clean(fixes(rows), gap)
    got = [list(seg.fixes.t[seg.segment == s]) for s in range(seg.count)]
    assert got == reference(rows, gap)
    assert sum(seg.dropped.values()) + len(seg.fixes) == len(rows)
    assert Counter(seg.vehicle.tolist()) == Counter(seg.names.index(i) for i in seg.fixes.ids)
