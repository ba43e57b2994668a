"""Tests of the sensor-footprint decision (rulec.checker.visibility.sensor_fit) against oracles.

The oracles are written apart from the code under test: dense point sampling of the region (every
0.1 degree on its arcs, and rings and grids inside it) and a plain membership test of the sector
footprint. A "fits" answer must come with a placement that holds every sample; a "no" answer must
never be contradicted by a placement that a grid search finds and the samples confirm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.checker import geometry as geo
from rulec.checker.context import CheckOptions
from rulec.checker.visibility import Fit, enclosing_radius, sensor_fit, smallest_circle

OPTIONS = CheckOptions(time_limit=None)


def dense(s: geo.NumShape, n_arc: int = 3600, n_in: int = 24) -> np.ndarray:
    """Points of the shape's closure: its boundary densely, and its inside on a grid."""
    if isinstance(s, geo.NumBox):
        a = np.linspace(s.a0, s.a1, n_in * 20 + 1)
        left = np.linspace(s.l0, s.l1, n_in * 20 + 1)
        edges = [(x, y) for x in a for y in (s.l0, s.l1)] + [
            (x, y) for y in left for x in (s.a0, s.a1)
        ]
        grid = [(x, y) for x in a[::20] for y in left[::20]]
        return np.array(edges + grid, dtype=float)
    r0 = max(s.r0, 0.0)
    k = max(2, math.ceil(n_arc * s.width / 360))
    theta = np.radians(s.start + s.width * np.arange(k + 1) / k)
    radii = np.concatenate([np.linspace(r0, s.r1, n_in + 1), [s.r1]])
    r, t = np.meshgrid(radii, theta)
    pts = np.stack([(r * np.cos(t)).ravel(), (r * np.sin(t)).ravel()], axis=-1)
    return np.concatenate([pts, np.zeros((1, 2))]) if r0 == 0 else pts


def in_footprint(
    pts: np.ndarray, apex: tuple[float, float], heading: float, radius: float, fov: float | None
) -> np.ndarray:
    """Which points lie in the sector (or disc) footprint, with a relative slack of 1e-7."""
    dx, dy = pts[:, 0] - apex[0], pts[:, 1] - apex[1]
    dist = np.hypot(dx, dy)
    slack = 1e-7 * max(radius, 1.0)
    near = dist <= radius + slack
    if fov is None or fov >= 2 * math.pi:
        return near
    off = np.abs((np.arctan2(dy, dx) - heading + math.pi) % (2 * math.pi) - math.pi)
    return near & ((off <= fov / 2 + 1e-7) | (dist <= slack))


def grid_placement(
    s: geo.NumShape, radius: float, fov: float | None
) -> tuple[tuple[float, float], float] | None:
    """A placement found by brute force: headings every 5 degrees, apexes on a grid around the
    region, checked on coarse samples with a margin and then on the dense ones; None if none."""
    coarse = dense(s, 72, 3)
    cx, cy = coarse.mean(axis=0)
    span = 1.2 * radius
    xs = np.linspace(cx - span, cx + span, 49)
    apexes = np.array([(x, y) for x in xs for y in np.linspace(cy - span, cy + span, 49)])
    d = coarse[None, :, :] - apexes[:, None, :]
    dist = np.hypot(d[..., 0], d[..., 1])
    close = np.all(dist <= radius * 0.97, axis=1)
    bearing = np.arctan2(d[..., 1], d[..., 0])
    fine = dense(s, 1800, 8)
    headings = [0.0] if fov is None or fov >= 2 * math.pi else np.radians(np.arange(0, 360, 5.0))
    for h in headings:
        if fov is None or fov >= 2 * math.pi:
            ok = close
        else:
            off = np.abs((bearing - h + math.pi) % (2 * math.pi) - math.pi)
            ok = close & np.all((off <= fov / 2 - 0.02) | (dist < 1e-9), axis=1)
        for i in np.flatnonzero(ok)[:3]:
            apex = (float(apexes[i][0]), float(apexes[i][1]))
            if np.all(in_footprint(fine, apex, float(h), radius, fov)):
                return apex, float(h)
    return None


sectors = st.builds(
    lambda r0, dr, start, width: geo.NumSector(r0, r0 + dr, start, width),
    st.one_of(st.just(0.0), st.floats(1.0, 200.0)),
    st.floats(5.0, 300.0),
    st.floats(0.0, 359.0),
    st.one_of(st.just(360.0), st.just(180.0), st.floats(2.0, 359.0)),
)
boxes = st.builds(
    lambda a0, da, l0, dl: geo.NumBox(a0, a0 + da, l0, l0 + dl),
    st.floats(-200.0, 200.0),
    st.floats(5.0, 300.0),
    st.floats(-200.0, 200.0),
    st.floats(5.0, 300.0),
)
shapes = st.one_of(sectors, boxes)
fovs = st.one_of(
    st.none(),
    st.sampled_from([math.pi / 2, math.pi, 1.2 * math.pi, 1.9 * math.pi]),
    st.floats(math.radians(5), math.radians(359)),
)


def reach(s: geo.NumShape, fov: float | None, spread: float) -> float:
    """A sensor range between the region's enclosing radius and what a narrow sector needs."""
    need = smallest_circle(s)[1] + math.hypot(*smallest_circle(s)[0])
    half = math.pi / 2 if fov is None else min(fov, math.pi) / 2
    top = need * (1 + 1.5 / math.sin(half))
    return smallest_circle(s)[1] * (top / smallest_circle(s)[1]) ** spread


@settings(max_examples=150, deadline=None)
@given(shapes, fovs, st.floats(0.0, 1.0))
def test_a_fit_holds_every_sample_of_the_region(
    s: geo.NumShape, fov: float | None, spread: float
) -> None:
    radius = reach(s, fov, spread)
    found = sensor_fit(s, radius, fov, OPTIONS)
    if found.status == "fits":
        assert found.placement is not None
        p = found.placement
        outside = ~in_footprint(dense(s), p.apex, p.heading, radius, fov)
        assert not outside.any(), f"{int(outside.sum())} samples outside the footprint"


@settings(max_examples=40, deadline=None)
@given(shapes, fovs, st.floats(0.3, 1.0))
def test_no_fit_is_never_contradicted_by_a_placement_found_by_search(
    s: geo.NumShape, fov: float | None, spread: float
) -> None:
    radius = reach(s, fov, spread)
    found = sensor_fit(s, radius, fov, OPTIONS)
    if found.status == "no":
        assert grid_placement(s, radius, fov) is None


@settings(max_examples=80, deadline=None)
@given(sectors)
def test_the_closed_form_circle_is_the_samples_smallest_one(s: geo.NumSector) -> None:
    (cx, cy), r = smallest_circle(s)
    pts = dense(s, 3600, 4)
    assert np.max(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy)) <= r * (1 + 1e-9)
    sampled = enclosing_radius([(float(x), float(y)) for x, y in dense(s, 1800, 1)])
    assert r <= sampled * (1 + 1e-4)


@settings(max_examples=40, deadline=None)
@given(st.floats(1.0, 1000.0), st.floats(0.0, 359.0), st.floats(1.0, 180.0))
def test_a_sector_fits_a_sensor_of_its_own_shape_exactly(r: float, start: float, w: float) -> None:
    """A wedge of opening w holds a sector of that opening from range 0 only with its apex at the
    sector's corner: the range needed is the sector's radius, exactly."""
    s = geo.NumSector(0.0, r, start, w)
    assert fit(s, r, w).status == "fits"
    assert fit(s, r * (1 - 1e-6), w).status == "no"


def fit(s: geo.NumShape, radius: float, fov_deg: float | None) -> Fit:
    return sensor_fit(s, radius, None if fov_deg is None else math.radians(fov_deg), OPTIONS)


@pytest.mark.parametrize(
    ("shape", "radius", "fov", "want"),
    [
        # a disc needs its apex outside: 2ρ even with a field of view of 350 degrees
        (geo.NumSector(0, 100, 0, 360), 150.0, 350.0, "no"),
        (geo.NumSector(0, 100, 0, 360), 200.0, 350.0, "fits"),
        # a full ring is no easier than its disc
        (geo.NumSector(50, 100, 0, 360), 199.0, 300.0, "no"),
        # a quarter disc of radius 200 needs a range of 141.4 all round
        (geo.NumSector(0, 200, 0, 90), 141.0, None, "no"),
        (geo.NumSector(0, 200, 0, 90), 141.5, None, "fits"),
        # the same with a sector of 90 degrees: the apex at its corner
        (geo.NumSector(0, 200, 30, 90), 200.0, 90.0, "fits"),
        (geo.NumSector(0, 200, 30, 90), 199.0, 90.0, "no"),
        # a ring sector of 270 degrees fits a 300-degree sensor at its centre, and no half-plane
        (geo.NumSector(100, 300, 0, 270), 300.0, 300.0, "fits"),
        (geo.NumSector(100, 300, 0, 270), 300.0, 180.0, "no"),
        # a box under a half-plane sensor: the apex in the middle of a long side, 36.06 from the
        # far corners
        (geo.NumBox(0, 30, 0, 40), 36.1, 180.0, "fits"),
        (geo.NumBox(0, 30, 0, 40), 36.0, 180.0, "no"),
        (geo.NumBox(0, 30, 0, 40), 36.0, 270.0, "no"),
        # no field of view: nothing with an area fits
        (geo.NumBox(0, 30, 0, 40), 1000.0, 0.0, "no"),
        (geo.NumSector(0, 100, 0, 360), 1000.0, -10.0, "no"),
    ],
)
def test_known_fits(shape: geo.NumShape, radius: float, fov: float | None, want: str) -> None:
    assert fit(shape, radius, fov).status == want


@pytest.mark.parametrize(
    ("ring", "apex", "heading", "radius"),
    [
        # open by 2 degrees, it fits a 357-degree sensor from inside its notch
        (geo.NumSector(100, 300, 1, 358), (110.0, 0.0), 180.0, 411.0),
        # 120 degrees wide, it fits a 300-degree sensor from the edge of its hole
        (geo.NumSector(100, 300, 0, 120), (100 * 0.5, 100 * 0.75**0.5), 60.0, 265.0),
    ],
)
def test_a_sensor_wider_than_180_degrees_fits_a_ring_from_inside(
    ring: geo.NumSector, apex: tuple[float, float], heading: float, radius: float
) -> None:
    fov = 357.0 if ring.width > 300 else 300.0
    assert np.all(in_footprint(dense(ring), apex, math.radians(heading), radius, math.radians(fov)))
    found = fit(ring, radius, fov)
    assert found.status == "fits" and found.placement is not None
    assert np.all(
        in_footprint(
            dense(ring), found.placement.apex, found.placement.heading, radius, math.radians(fov)
        )
    )


def test_the_search_stops_at_the_time_limit() -> None:
    quarter = geo.NumSector(0, 200, 0, 90)
    assert sensor_fit(quarter, 150.0, math.radians(120), OPTIONS).status == "no"
    spent = CheckOptions(time_limit=1e-9).started()
    assert spent.out_of_time()
    found = sensor_fit(quarter, 150.0, math.radians(120), spent)
    assert found.status == "unknown" and "time limit" in found.reason
