"""Recorded tracks as input: files of position reports → vehicles' paths on a ruleset's grid.

The stages, each a module, data flowing one way (docs/REPLAY.md):

    files ─read─▶ Fixes ─clean─▶ Segments ─project─▶ Tracks ─resample─▶ Samples (per period block)

- :mod:`~rulec.tracks.formats`: the column mapping and units of a file (AIS, ``traffic``, generic);
- :mod:`~rulec.tracks.read`: files → Fixes in SI units, bad rows reported by file, row, column;
- :mod:`~rulec.tracks.clean`: selection, repeated and stale reports, cuts at gaps;
- :mod:`~rulec.tracks.project`: latitude/longitude → a local metric frame, course → heading;
- :mod:`~rulec.tracks.resample`: positions at t_k + j·T/S, heading, speed, altitude at t_k.

:func:`load` runs the first four and keeps every intermediate (:class:`Loaded`).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from rulec.tracks.clean import Segments, clean
from rulec.tracks.formats import FormatError, Layout
from rulec.tracks.project import Frame, Tracks, project
from rulec.tracks.read import Fixes, ReadReport, RowProblem, TrackError, read_tracks
from rulec.tracks.resample import Grid, Samples, grid_for, resample

__all__ = [
    "Fixes",
    "FormatError",
    "Frame",
    "Grid",
    "Layout",
    "Loaded",
    "ReadReport",
    "RowProblem",
    "Samples",
    "Segments",
    "TrackError",
    "Tracks",
    "grid_for",
    "load",
    "resample",
]


@dataclass(frozen=True)
class Loaded:
    """Every intermediate of :func:`load`."""

    layouts: tuple[Layout, ...]
    fixes: Fixes
    read: ReadReport
    segments: Segments
    tracks: Tracks
    max_gap: float


def load(
    files: Sequence[str | Path],
    columns: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
    max_gap: float | None = None,
    ids: Collection[str] | None = None,
    start: float | None = None,
    end: float | None = None,
) -> Loaded:
    """Track files → read, cleaned and projected (``max_gap`` default: the largest of the files'
    formats' defaults, see docs/REPLAY.md). Raises TrackError for a file that cannot be read."""
    fixes, report, layouts = read_tracks(files, columns, units)
    gap = max_gap if max_gap is not None else max(layout.max_gap for layout in layouts)
    segments = clean(fixes, gap, ids, start, end)
    return Loaded(tuple(layouts), fixes, report, segments, project(segments), gap)
