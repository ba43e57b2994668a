"""Projection: round trip, distances against geodesics (pyproj.Geod), course → heading."""

from __future__ import annotations

import math

import numpy as np
import pyproj
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.tracks.project import Frame, course_to_heading, frame_for, wrap

GEOD = pyproj.Geod(ellps="WGS84")

# frame_for rounds the origin to 1e-6 degrees (PROJ's aeqd is off by 1e-4 for |lat_0| < 1e-8)
CENTRES = st.tuples(st.floats(-70, 70), st.floats(-180, 180)).map(
    lambda c: (round(c[0], 6), round(c[1], 6))
)


def points(lat0: float, lon0: float, azimuths: list[float], dists: list[float]) -> np.ndarray:
    """Points at the given geodesic azimuths and distances from (lat0, lon0) → (n, 2) lon, lat."""
    lon, lat, _ = GEOD.fwd([lon0] * len(dists), [lat0] * len(dists), azimuths, dists)
    return np.stack([np.asarray(lon), np.asarray(lat)], -1)


@settings(max_examples=60, deadline=None)
@given(
    CENTRES,
    st.lists(st.floats(0, 360), min_size=2, max_size=2),
    st.lists(st.floats(0, 100_000), min_size=2, max_size=2),
)
def test_distances_within_100_km_match_geodesics(
    centre: tuple[float, float], az: list[float], dist: list[float]
) -> None:
    frame = Frame(*centre)
    p = points(*centre, az, dist)
    xy = frame.forward(p)
    # from the centre: exact (azimuthal equidistant), but for PROJ's aeqd putting a point within
    # 1e-10 rad of the centre in latitude and in longitude (up to 0.9 mm) on the centre itself
    near = 1e-3
    assert np.allclose(np.hypot(xy[:, 0], xy[:, 1]), dist, rtol=1e-9, atol=near)
    _, _, d = GEOD.inv(p[0, 0], p[0, 1], p[1, 0], p[1, 1])
    assert math.hypot(*(xy[0] - xy[1])) == pytest.approx(d, rel=1e-4, abs=near)
    assert np.allclose(frame.inverse(xy), p, atol=1e-9)


def test_the_axes_point_east_and_north() -> None:
    frame = Frame(40.6, -74.0)
    east, north = frame.forward(points(40.6, -74.0, [90.0, 0.0], [1000.0, 1000.0]))
    assert east == pytest.approx([1000.0, 0.0], abs=1e-6)
    assert north == pytest.approx([0.0, 1000.0], abs=1e-6)


@pytest.mark.parametrize(
    ("course", "heading"),
    [(0, math.pi / 2), (45, math.pi / 4), (90, 0.0), (135, -math.pi / 4), (180, -math.pi / 2),
     (225, -3 * math.pi / 4), (270, math.pi), (315, 3 * math.pi / 4), (360, math.pi / 2)],
)  # fmt: skip
def test_course_to_heading_on_the_four_quadrants(course: float, heading: float) -> None:
    assert course_to_heading(np.array([float(course)]))[0] == pytest.approx(heading, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(CENTRES, st.floats(0, 360), st.floats(0, 80_000), st.floats(0, 360))
def test_grid_heading_follows_a_geodesic_step(
    centre: tuple[float, float], az: float, dist: float, course: float
) -> None:
    """Oracle: a 1 m geodesic step along the course, projected: its direction is the heading."""
    frame = Frame(*centre)
    p = points(*centre, [az], [dist])
    q = points(float(p[0, 1]), float(p[0, 0]), [course], [1.0])
    step = frame.forward(q) - frame.forward(p)
    expected = math.atan2(step[0, 1], step[0, 0])
    got = frame.heading(np.array([course]), p)[0]
    assert abs(wrap(np.array([got - expected]))[0]) < math.radians(0.01)


def test_headings_stay_in_range_and_nan_stays_nan() -> None:
    h = course_to_heading(np.array([-720.0, -90.0, 450.0, np.nan]))
    assert h[:3] == pytest.approx([math.pi / 2, math.pi, 0.0])
    assert math.isnan(h[3])
    w = wrap(np.linspace(-20, 20, 1001))
    assert np.all((w > -math.pi) & (w <= math.pi))


def test_the_frame_is_centred_on_the_data_also_across_the_antimeridian() -> None:
    assert frame_for(np.array([[-74.2, 40.5], [-73.8, 40.9]]), True) == Frame(40.7, -74.0)
    assert frame_for(np.array([[179.0, 0.0], [-179.0, 2.0]]), True) == Frame(1.0, -180.0)
    assert frame_for(np.zeros((0, 2)), False) == Frame()
