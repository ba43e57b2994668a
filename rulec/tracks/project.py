"""Projection: :class:`~rulec.tracks.clean.Segments` → :class:`Tracks`, positions in a local
metric frame (x east, y north, metres) and headings in the language's convention (radians from
the x axis, counter-clockwise).

Latitude/longitude go through an azimuthal equidistant projection (pyproj, WGS 84) centred on the
middle of the data's bounding box: distances and bearings from the centre are exact, and other
distances are off by less than 1e-4 of their length within 100 km of it (tests/test_tracks_project
.py measures this against geodesics). A course (degrees from true north, clockwise) becomes a grid
heading through the projection's meridian convergence at the fix: heading = π/2 − (course − γ).
Files in x/y metres are used as they are (γ = 0, no pyproj needed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.tracks.clean import Segments
from rulec.tracks.read import TrackError

Float = NDArray[np.float64]
Int = NDArray[np.int64]


@dataclass(frozen=True)
class Frame:
    """The local frame: its origin's latitude and longitude (None for files in metres)."""

    lat0: float | None = None
    lon0: float | None = None

    @property
    def geographic(self) -> bool:
        return self.lat0 is not None

    def _proj(self) -> Any:
        try:
            import pyproj
        except ImportError:
            raise TrackError(
                "latitude/longitude tracks need pyproj to be projected: pip install pyproj"
            ) from None
        return pyproj.Proj(
            f"+proj=aeqd +lat_0={self.lat0!r} +lon_0={self.lon0!r} +datum=WGS84 +units=m +no_defs"
        )

    def forward(self, lonlat: Float) -> Float:
        """(..., 2) longitude, latitude in degrees → (..., 2) x, y in metres."""
        if not self.geographic:
            return lonlat.astype(np.float64, copy=True)
        x, y = self._proj()(lonlat[..., 0], lonlat[..., 1])
        return np.stack([np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)], -1)

    def inverse(self, xy: Float) -> Float:
        """(..., 2) x, y in metres → (..., 2) longitude, latitude in degrees."""
        if not self.geographic:
            return xy.astype(np.float64, copy=True)
        lon, lat = self._proj()(xy[..., 0], xy[..., 1], inverse=True)
        return np.stack([np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)], -1)

    def heading(self, course: Float, lonlat: Float) -> Float:
        """Courses (F,) in degrees from true north at (F, 2) points → grid headings in radians
        from the x axis, counter-clockwise, in (-π, π]; NaN stays NaN."""
        gamma = np.zeros_like(course)
        if self.geographic and len(course):
            factors = self._proj().get_factors(lonlat[:, 0], lonlat[:, 1])
            gamma = np.asarray(factors.meridian_convergence, dtype=np.float64)
        return course_to_heading(course - gamma)


def wrap(angle: Float) -> Float:
    """Angles (radians) → the same angles in (-π, π]."""
    out = np.pi - np.mod(np.pi - angle, 2 * np.pi)
    return np.asarray(out, dtype=np.float64)


def course_to_heading(course: Float) -> Float:
    """Courses in degrees (from north, clockwise) → headings in radians (from east,
    counter-clockwise) in (-π, π], in a frame whose y axis points north."""
    return wrap(np.pi / 2 - np.radians(course))


def frame_for(lonlat: Float, geographic: bool) -> Frame:
    """Positions (F, 2) → the frame centred on the middle of their bounding box (longitudes taken
    around the first one, so that a box across the antimeridian is centred too)."""
    if not geographic:
        return Frame()
    if not len(lonlat):
        raise TrackError("no fixes left to place a map origin on")
    ref = float(lonlat[0, 0])
    lon = np.mod(lonlat[:, 0] - ref + 180.0, 360.0) - 180.0
    lon0 = (float(lon.min() + lon.max()) / 2 + ref + 180.0) % 360.0 - 180.0
    lat0 = float(lonlat[:, 1].min() + lonlat[:, 1].max()) / 2
    return Frame(round(lat0, 6), round(lon0, 6))


@dataclass(frozen=True)
class Tracks:
    """Projected fixes sorted by (vehicle, t): what resampling reads."""

    frame: Frame
    names: tuple[str, ...]  # vehicles
    vehicle: Int  # (F,)
    segment: Int  # (F,)
    t: Float  # (F,) seconds
    xy: Float  # (F, 2) metres
    heading: Float  # (F,) radians, NaN where the file gives no course
    speed: Float  # (F,) m/s, NaN where not given
    alt: Float  # (F,) m, NaN where not given
    file: Int  # (F,) where each fix came from
    row: Int  # (F,)
    files: tuple[str, ...]


def project(segments: Segments, frame: Frame | None = None) -> Tracks:
    """Segments → Tracks in ``frame`` (default: :func:`frame_for` their fixes)."""
    f = segments.fixes
    frame = frame if frame is not None else frame_for(f.pos, f.geographic)
    heading = frame.heading(f.course, f.pos)
    return Tracks(
        frame,
        segments.names,
        segments.vehicle,
        segments.segment,
        f.t,
        frame.forward(f.pos),
        heading,
        f.speed,
        f.alt,
        f.file,
        f.row,
        f.files,
    )
