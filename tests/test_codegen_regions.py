"""Generated region functions, which compute the squared distance, the distance, the bearing and
the sides' and corners' distances once per point for all regions, against the geometry functions
applied region by region to bounds the interpreter evaluates: the same bits.

Mutant these tests kill: sharing the quantities by the first argument after the point alone
(``Shared.name`` keyed on it): a sector side by its bearing without its radii, so that example1's
outer sectors S2* read the sides of the inner S1*, and one corner for all corners.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.model import evaluate as ev
from rulec.model import ir
from rulec.pipeline import load
from rulec.runtime import geometry as g

ROOT = Path(__file__).resolve().parent.parent
PATHS = [*sorted((ROOT / "rulesets").glob("*.rules")), ROOT / "tests" / "data" / "hostile.rules"]
CASES = [(load(p), rulec.load_monitor(p).core) for p in PATHS]
IDS = [p.stem for p in PATHS]
FIELDS = {
    ir.Sector: ("sector", ("r0", "r1", "b0", "b1")),
    ir.Disc: ("disc", ("radius",)),
    ir.Box: ("box", ("a0", "a1", "l0", "l1")),
}


def per_region(model: ir.Model, agent: str, family: str, points: Any) -> Any:
    """Each region's geometry function on its own, bounds from the interpreter → (n, NR)."""
    env = ev.Env(model.values(agent))
    cols = []
    for r in model.regions.values():
        kind, names = FIELDS[type(r.shape)]
        bounds = [float(ev.evaluate(getattr(r.shape, n), env)) for n in names]
        with np.errstate(all="ignore"):  # IEEE semantics, as the generated code
            cols.append(getattr(g, f"{kind}_{family}")(points, *bounds))
    return np.stack(cols, axis=-1)


def points(model: ir.Model, agent: str) -> st.SearchStrategy[list[tuple[float, float]]]:
    """Points on, near and off the regions' bounds (radii along the bounds' bearings too)."""
    env = ev.Env(model.values(agent))
    vals = {0.0}
    for r in model.regions.values():
        vals |= {float(ev.evaluate(e, env)) for e in r.shape.__dict__.values()}
    edges = sorted(vals | {-v for v in vals})
    near = st.builds(
        lambda v, k: v + k * 1e-9 * max(1.0, abs(v)), st.sampled_from(edges), st.integers(-2, 2)
    )
    coord = st.one_of(st.sampled_from(edges), near, st.floats(-3000, 3000, allow_nan=False))
    polar = st.builds(
        lambda d, b: (d * np.cos(np.radians(b)), d * np.sin(np.radians(b))),
        st.one_of(st.sampled_from(edges), near),
        st.sampled_from(edges),
    )
    return st.lists(st.one_of(st.tuples(coord, coord), polar), min_size=1, max_size=40)


def same_bits(got: Any, want: Any) -> bool:
    a, b = np.asarray(got), np.asarray(want)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize(("model", "core"), CASES, ids=IDS)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_shared_quantities_give_the_bits_of_each_region_alone(model, core, data) -> None:  # type: ignore[no-untyped-def]
    agent = data.draw(st.sampled_from(list(model.agents)))
    rel = np.array(data.draw(points(model, agent)), dtype=float)
    P = core.param_row(agent)[None]
    assert same_bits(core.in_shapes(rel, P), per_region(model, agent, "contains", rel))
    assert same_bits(
        core.region_distances(rel, P), per_region(model, agent, "boundary_distance", rel)
    )
    assert same_bits(
        core.region_max_distances(rel, P), per_region(model, agent, "max_distance", rel)
    )
    brg = g.bearing(rel)
    assert same_bits(core.in_shapes(rel, P, brg), core.in_shapes(rel, P))
    assert same_bits(core.region_distances(rel, P, brg), core.region_distances(rel, P))


@pytest.mark.parametrize(("model", "core"), CASES, ids=IDS)
def test_non_finite_points_give_the_bits_of_each_region_alone(model, core) -> None:  # type: ignore[no-untyped-def]
    special = [0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, np.nan]
    rel = np.array([(a, b) for a in special for b in special])
    agent = next(iter(model.agents))
    P = core.param_row(agent)[None]
    for fn, family in (
        (core.in_shapes, "contains"),
        (core.region_distances, "boundary_distance"),
        (core.region_max_distances, "max_distance"),
    ):
        assert same_bits(fn(rel, P), per_region(model, agent, family, rel)), family


PLANET = ROOT / "rulesets" / "planet.rules"
ALL_ROUND = "visibility { sensor range sensor_range }"


@pytest.fixture(scope="module")
def sensors(tmp_path_factory: pytest.TempPathFactory) -> list[Any]:
    """planet's monitor with its all-round sensor and with a 120-degree field of view."""
    text = PLANET.read_text()
    assert ALL_ROUND in text
    path = tmp_path_factory.mktemp("fov") / "planet.rules"
    path.write_text(text.replace(ALL_ROUND, "visibility { sensor range sensor_range fov 120 deg }"))
    return [rulec.load_monitor(PLANET).core, rulec.load_monitor(path).core]


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_measurable_points_are_in_range_and_in_view(sensors, data) -> None:  # type: ignore[no-untyped-def]
    """Against math.hypot and math.atan2 point by point (an all-round sensor computes no bearing).
    Mutant killed: the all-round shortcut taken for a sensor with a field of view."""
    xy = st.floats(-1500, 1500, allow_nan=False)
    own = (data.draw(xy), data.draw(xy), data.draw(st.floats(-7, 7)))
    pts = data.draw(st.lists(st.tuples(xy, xy), min_size=1, max_size=20))
    for core, fov in zip(sensors, (2 * math.pi, math.radians(120)), strict=True):
        agent = data.draw(st.sampled_from(list(core.AGENT_TYPES)))
        P = core.param_row(agent)
        R = float(core.footprint(P)[0])
        got = core.measurable(np.array(own), P, np.array(own), P, np.array(pts))
        want = []
        for x, y in pts:
            dx, dy = x - own[0], y - own[1]
            off = abs(math.remainder(math.atan2(dy, dx) - own[2], 2 * math.pi))
            want.append(math.hypot(dx, dy) <= R and (fov >= 2 * math.pi or off <= fov / 2))
        assert got.tolist() == want
