"""Altitude in the pose, height bands and course filters on regions (LANGUAGE.md §3, §4.6, §9).

The generated monitor's ``in_regions``, ``subevents`` and ``lower`` are compared with an oracle
written here in plain Python (math, no numpy, no rulec geometry), on random and boundary points:
the band's bounds, the course interval's ends and the wrap at ±180°. The checker's facts about
filtered regions are compared with brute force over a grid of heights and courses.
"""

from __future__ import annotations

import hashlib
import math
import tempfile
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.checker import check_model
from rulec.checker.encode import valuations
from rulec.checker.witness import Geometry
from rulec.pipeline import front_end_text
from rulec.syntax.parser import parse
from rulec.syntax.printer import print_ruleset
from rulec.testing import Situation

FILTERS = """ruleset filters
param lo = -300, hi = 300, w = 10
period 1.0
accuracy 1.0
state x, y, z, h
pose x, y heading h altitude z
dynamics {
  der x = 0
  der y = 0
  der z = 0
  der h = 0
}
region band = disc(radius 1000) height lo .. hi
region above = disc(radius 1000) height 0 .. 500
region headon = sector(range 0 .. 2000, bearing 345 .. 15) course 170 .. 190
region wraps = disc(radius 1000) course 350 .. 10
region both = box(ahead -500 .. 500, left -w .. 400) course 60 .. 200 height -100 .. 100
region every = disc(radius 1000) course 0 .. 360
region plain = sector(range 100 .. 900, bearing 300 .. 60)
event e = band
mode A initial { }
visibility { sensor range 5000 }
"""

# The oracle's copy of the regions above: shape, band (lo, hi) or None, course (c0, c1) or None.
SPEC: dict[str, tuple[tuple[Any, ...], tuple[float, float] | None, tuple[float, float] | None]] = {
    "band": (("disc", 1000.0), (-300.0, 300.0), None),
    "above": (("disc", 1000.0), (0.0, 500.0), None),
    "headon": (("sector", 0.0, 2000.0, 345.0, 15.0), None, (170.0, 190.0)),
    "wraps": (("disc", 1000.0), None, (350.0, 10.0)),
    "both": (("box", -500.0, 500.0, -10.0, 400.0), (-100.0, 100.0), (60.0, 200.0)),
    "every": (("disc", 1000.0), None, (0.0, 360.0)),
    "plain": (("sector", 100.0, 900.0, 300.0, 60.0), None, None),
}
TO_DEG = 180.0 / math.pi

_DIR = Path(tempfile.mkdtemp(prefix="rulec-filters-"))


@pytest.fixture(scope="module", autouse=True)
def _cache() -> Iterator[None]:
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RULEC_CACHE", str(_DIR / "cache"))
        yield


def load_monitor(text: str) -> ModuleType:
    path = _DIR / "rulesets" / f"{hashlib.sha256(text.encode()).hexdigest()[:16]}.rules"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return rulec.load_monitor(path)


# --- the oracle -------------------------------------------------------------------------------


def wrapped_in(angle: float, a0: float, a1: float) -> bool:
    """An angle in degrees [0, 360) in the counter-clockwise interval [a0, a1), wrapping."""
    if a1 - a0 >= 360.0:
        return True
    width = math.fmod(a1 - a0, 360.0)
    width = width + 360.0 if width < 0 else width
    off = math.fmod(angle - math.fmod(a0, 360.0), 360.0)
    off = off + 360.0 if off < 0 else off
    return off < width


def degrees360(x: float) -> float:
    d = math.fmod(x * TO_DEG, 360.0)
    d = d + 360.0 if d < 0 else d
    return 0.0 if d >= 360.0 else d


def in_shape(shape: tuple[Any, ...], a: float, left: float) -> bool:
    d2 = a * a + left * left
    if shape[0] == "disc":
        return d2 < shape[1] * shape[1]
    if shape[0] == "box":
        return shape[1] <= a < shape[2] and shape[3] <= left < shape[4]
    _, r0, r1, b0, b1 = shape
    return r0 * r0 <= d2 < r1 * r1 and wrapped_in(degrees360(math.atan2(left, a)), b0, b1)


def oracle(region: str, a: float, left: float, course: float, up: float) -> bool:
    """Plain membership: the shape, then up in [lo, hi), then the course in degrees."""
    shape, band, crs = SPEC[region]
    if band is not None and not (band[0] <= up < band[1]):
        return False
    if crs is not None and (math.isnan(course) or not wrapped_in(degrees360(course), *crs)):
        return False
    return in_shape(shape, a, left)


def _passes_filters(region: str, course: float, up: float) -> bool:
    """The occupant's course and height are in the region's filters' intervals."""
    _, band, crs = SPEC[region]
    if band is not None and not (band[0] <= up < band[1]):
        return False
    return crs is None or (not math.isnan(course) and wrapped_in(degrees360(course), *crs))


def body(pose: tuple[float, ...], other: tuple[float, ...]) -> tuple[float, float, float, float]:
    """The oracle's relative point: heading 0 or pi/2 multiples keep cos/sin exact."""
    dx, dy = other[0] - pose[0], other[1] - pose[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return dx * c + dy * s, dy * c - dx * s, other[2] - pose[2], other[3] - pose[3]


# --- strategies -------------------------------------------------------------------------------

UPS = [-300.0, 300.0, 0.0, 500.0, -100.0, 100.0, math.nextafter(300.0, 0), -300.000001]
COURSES_DEG = [170.0, 190.0, 350.0, 10.0, 90.0, 270.0, 0.0, 359.999, 180.0, -180.0, 540.0]

ups = st.one_of(st.sampled_from(UPS), st.floats(-1000, 1000, allow_nan=False))
courses = st.one_of(
    st.sampled_from([c / TO_DEG for c in COURSES_DEG]),
    st.floats(-10.0, 10.0, allow_nan=False),
)
lengths = st.one_of(
    st.sampled_from([0.0, 100.0, -10.0, 400.0, 500.0, -500.0, 1000.0, 999.999]),
    st.floats(-2100, 2100, allow_nan=False),
)


@pytest.fixture(scope="module")
def m() -> ModuleType:
    return load_monitor(FILTERS)


# --- syntax and diagnostics ---------------------------------------------------------------------


def test_the_printer_round_trips_altitude_and_filters() -> None:
    tree, diags = parse(FILTERS, "f.rules")
    assert not diags
    again, diags2 = parse(print_ruleset(tree), "f.rules")
    assert not diags2 and print_ruleset(again) == print_ruleset(tree)
    assert (
        "region both = box(ahead -500 .. 500, left -w .. 400) course 60 .. 200 height -100 .. 100"
        in print_ruleset(tree)
    )


def test_dump_shows_the_altitude_and_the_filters() -> None:
    from rulec.dump import dump_model

    text = dump_model(front_end_text(FILTERS, "f.rules").require_model())
    assert "pose    (x, y) heading h altitude z" in text
    assert "band       disc(radius 1000) height -lo .. hi" not in text
    assert "s0 band       disc(radius 1000) height lo .. hi" in text
    assert "course 60 .. 200 height -100 .. 100" in text


def _errors(text: str) -> list[tuple[str, int, int, str, str | None]]:
    fe = front_end_text(text, "f.rules")
    return [
        (d.code, d.span.line, d.span.column, d.message, d.hint)
        for d in fe.diagnostics
        if d.severity == "error" and d.span is not None
    ]


BAD = [
    (
        FILTERS.replace(" altitude z", ""),
        (
            "missing-declaration",
            13,
            33,
            "region `band` has a `height` band, but the pose has no altitude",
            "declare it in the pose, e.g. `pose x, y heading psi altitude z`",
        ),
    ),
    (
        FILTERS.replace("course 350 .. 10", "course 350 .. 10 course 0 .. 5"),
        (
            "syntax",
            16,
            51,
            "region `wraps` has a second `course` interval",
            "a region has at most one `course` interval; intersect the two by hand",
        ),
    ),
    (
        FILTERS.replace("course 170 .. 190", "course 170 s .. 190"),
        (
            "dimension",
            15,
            67,
            "a `course` bound is an angle, but `170 s` is a time",
            "write it in `deg` or `rad`",
        ),
    ),
    (
        FILTERS.replace("state x, y, z, h", "state x, y, altitude, h"),
        (
            "syntax",
            5,
            13,
            "unexpected `altitude`; expected a name",
            "`altitude` is a reserved word and cannot be used as a name",
        ),
    ),
]


@pytest.mark.parametrize(("text", "want"), BAD, ids=[w[0] + str(w[1]) for _, w in BAD])
def test_bad_filters_are_diagnosed(text: str, want: tuple[Any, ...]) -> None:
    assert want in _errors(text)


def test_bands_and_courses_take_units() -> None:
    from rulec.checker import geometry as cgeo

    text = FILTERS.replace("height lo .. hi", "height -1000 ft .. 1 NM")
    text = text.replace("course 170 .. 190", "course 170 deg .. 3.3161255787892263 rad")
    model = front_end_text(text, "u.rules").require_model()
    band = cgeo.numeric_region(model.regions["band"], model.values())
    assert band.band == (-304.8, 1852.0)
    headon = cgeo.numeric_region(model.regions["headon"], model.values())
    assert headon.course is not None and headon.course[0] == 170.0
    assert abs(headon.course[1] - 20.0) < 1e-9


def test_an_empty_band_is_an_empty_region() -> None:
    fe = front_end_text(FILTERS.replace("height 0 .. 500", "height 500 .. 0"), "f.rules")
    found = [d for d in check_model(fe.require_model()) if d.code == "empty-region"]
    assert [d.message for d in found] == [
        "region `above` contains no point: the height band 500 .. 0 is empty"
    ]


# --- generated regions against the oracle -----------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(lengths, lengths, courses | st.just(math.nan), ups | st.just(math.nan)),
        min_size=1,
        max_size=20,
    )
)
def test_in_regions_agrees_with_the_oracle(m: ModuleType, pts: list[tuple[float, ...]]) -> None:
    rel = np.array(pts, dtype=float)
    got = m.core.in_regions(rel, m.core.param_row())
    for p, row in zip(pts, got, strict=True):
        want = [oracle(r, *p) for r in m.core.REGIONS]
        assert list(row) == want, p


def test_bounds_of_the_band_and_the_course_wrap() -> None:
    # up = lo is in, up = hi is out (half-open, as the shapes' bounds)
    assert oracle("band", 0, 0, 0, -300.0) and not oracle("band", 0, 0, 0, 300.0)
    core = load_monitor(FILTERS).core
    P = core.param_row()
    band = core.REGIONS.index("band")
    rel = np.array([[0.0, 0.0, 0.0, -300.0], [0.0, 0.0, 0.0, 300.0]])
    assert list(core.in_regions(rel, P)[:, band]) == [True, False]
    # a target heading 179 deg, an occupant heading -179 deg: relative course 2 deg (not 182)
    wrap, headon = core.REGIONS.index("wraps"), core.REGIONS.index("headon")
    target = np.array([0.0, 0.0, math.radians(179.0), 0.0])
    other = np.array([[-100.0 * math.cos(math.radians(179)), 0.0, math.radians(-179.0), 0.0]])
    s = core.subevents(target[None], other[None], np.ones((1, 1), bool), P[None])[0]
    assert s[wrap] and not s[headon]
    # and the other way round: -179 seen from 179 is 358 deg, still inside 350 .. 10
    s = core.subevents(
        np.array([[0.0, 0.0, math.radians(-179.0), 0.0]]),
        np.array([[[50.0, 0.0, math.radians(179.0), 0.0]]]),
        np.ones((1, 1), bool),
        P[None],
    )[0]
    assert s[wrap]


def test_in_regions_needs_the_columns_the_filters_read(m: ModuleType) -> None:
    with pytest.raises(ValueError, match=r"relative points have 2 columns \(ahead, left\), but"):
        m.core.in_regions(np.zeros((3, 2)), m.core.param_row())
    assert m.core.REL_COLUMNS == 4 and m.core.POSE_COLUMNS == 4


poses = st.tuples(
    st.floats(-1500, 1500, allow_nan=False),
    st.floats(-1500, 1500, allow_nan=False),
    st.sampled_from([c / TO_DEG for c in COURSES_DEG]) | st.floats(-4, 4, allow_nan=False),
    ups,
)


@settings(max_examples=200, deadline=None)
@given(st.lists(poses, min_size=1, max_size=8), st.sampled_from([0.0, math.pi / 2, math.pi]))
def test_subevents_from_world_poses_agree_with_the_oracle(
    m: ModuleType, others: list[tuple[float, ...]], heading: float
) -> None:
    target = (12.0, -7.0, heading, 40.0)
    got = m.core.subevents(
        np.array([target]),
        np.array([others]),
        np.ones((1, len(others)), bool),
        m.core.param_row()[None],
    )[0]
    rel = [body(target, o) for o in others]
    want = [any(oracle(r, *p) for p in rel) for r in m.core.REGIONS]
    assert list(got) == want


# --- the lower approximation -------------------------------------------------------------------

measured = st.tuples(
    poses,
    st.floats(-1, 1),  # noise, as a fraction of the margin
    st.floats(-1, 1),
    st.booleans(),  # heading measured
    st.booleans(),  # altitude measured
    st.booleans(),  # slot used
)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(measured, min_size=1, max_size=8),
    st.sampled_from([0.0, 0.0, 5.0, 50.0]),
    st.lists(st.booleans(), min_size=7, max_size=7),
)
def test_lower_is_never_a_false_one_and_exact_only_where_it_should(
    m: ModuleType, rows: list[tuple[Any, ...]], margin: float, vis: list[bool]
) -> None:
    target = (0.0, 0.0, 0.0, 10.0)
    true = np.array([r[0] for r in rows], dtype=float)
    seen = true.copy()
    seen[:, 0] += np.array([r[1] for r in rows]) * margin / 2  # |error| < margin
    seen[:, 1] += np.array([r[2] for r in rows]) * margin / 2
    seen[:, 2] = np.where([r[3] for r in rows], seen[:, 2], np.nan)
    seen[:, 3] = np.where([r[4] for r in rows], seen[:, 3], np.nan)
    used = np.array([r[5] for r in rows])
    V = np.array(vis)
    x, exact = m.core.lower(
        np.array([target]), m.core.param_row()[None], V[None], seen[None], used[None], margin
    )
    x, exact = x[0], exact[0]
    for j, r in enumerate(m.core.REGIONS):
        s = any(oracle(r, *body(target, tuple(o))) for o, u in zip(true, used, strict=True) if u)
        assert not x[j] or s, f"false 1 in {r}"
        assert not exact[j] or x[j] == s, f"claimed exact, wrong in {r}"
        # exactness is lost only for a reason: V, a straddler, or an unmeasured occupant
        shape, band, crs = SPEC[r]
        reads = [2] * (crs is not None) + [3] * (band is not None)
        expected = bool(V[j])
        for o, u in zip(seen, used, strict=True):
            rel = body(target, tuple(o))
            known = not any(math.isnan(rel[k]) for k in reads)
            if not u or (known and not _passes_filters(r, rel[2], rel[3])):
                continue  # not measured, or a measured filter excludes it
            dist = m.core.region_distances(np.array(rel[:2]), m.core.param_row())[j]
            if dist < margin or (not known and in_shape(shape, rel[0], rel[1])):
                expected = False
        assert exact[j] == expected, r


def test_lower_is_exact_when_everything_is_measured(m: ModuleType) -> None:
    target = np.array([[0.0, 0.0, 0.0, 0.0]])
    others = np.array([[[200.0, 0.0, math.pi, 50.0], [300.0, 5.0, 0.0, 2000.0]]])
    x, exact = m.core.lower(
        target, m.core.param_row()[None], np.ones((1, 7), bool), others, np.ones((1, 2), bool), 0.0
    )
    assert exact.all()
    s = m.core.subevents(target, others, np.ones((1, 2), bool), m.core.param_row()[None])
    assert (x == s).all()
    # the same agents with their altitudes unknown: the banded regions they are in become unknown
    blind = others.copy()
    blind[..., 3] = np.nan
    x2, exact2 = m.core.lower(
        target, m.core.param_row()[None], np.ones((1, 7), bool), blind, np.ones((1, 2), bool), 0.0
    )
    names = m.core.REGIONS
    assert {names[j] for j in np.flatnonzero(~exact2[0])} == {"band", "above", "both"}
    assert not x2[0, names.index("band")] and x2[0, names.index("headon")]


# --- the checker ---------------------------------------------------------------------------------

PAIR = """ruleset pair
period 1.0
accuracy 1.0
state x, y, z
pose x, y heading 0 altitude z
dynamics {
  der x = 0
  der y = 0
  der z = 0
}
region a = disc(radius RA)AF
region b = disc(radius RB)BF
event e = a or b
mode M initial { }
visibility { sensor range 100 }
"""

band_bounds = st.integers(-4, 4)
filters_of = st.tuples(
    st.none() | st.tuples(band_bounds, band_bounds),
    st.none()
    | st.tuples(st.sampled_from([0, 90, 180, 270, 350]), st.sampled_from([0, 10, 90, 180, 360])),
)


def _text(f: tuple[Any, Any]) -> str:
    band, crs = f
    out = "" if band is None else f" height {band[0]} .. {band[1]}"
    return out + ("" if crs is None else f" course {crs[0]} .. {crs[1]}")


def _brute_within(ra: int, fa: tuple[Any, Any], rb: int, fb: tuple[Any, Any]) -> bool | None:
    """a ⊆ b by a grid of heights and courses (None: a is empty)."""

    def in_f(f: tuple[Any, Any], up: float, c: float) -> bool:
        band, crs = f
        return (band is None or band[0] <= up < band[1]) and (crs is None or wrapped_in(c, *crs))

    ups_grid = [k / 2 for k in range(-12, 13)]
    courses_grid = [k / 2 for k in range(720)]
    a_pts = [(up, c) for up in ups_grid for c in courses_grid if in_f(fa, up, c)]
    if not a_pts or ra <= 0:
        return None
    if ra > rb:
        return False
    return all(in_f(fb, up, c) for up, c in a_pts)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([5, 10]), filters_of, st.sampled_from([5, 10]), filters_of)
def test_checker_containment_of_filtered_regions_is_brute_force(
    ra: int, fa: tuple[Any, Any], rb: int, fb: tuple[Any, Any]
) -> None:
    text = PAIR.replace("RA", str(ra)).replace("RB", str(rb))
    text = text.replace("AF", _text(fa)).replace("BF", _text(fb))
    model = front_end_text(text, "p.rules").require_model()
    g = Geometry(model, valuations(model)[0], 2000)
    want = _brute_within(ra, fa, rb, fb)
    if want is None:
        assert g.always_empty("a")
        return
    assert not g.always_empty("a")
    assert g.within("a", "b") == want


def test_same_shape_disjoint_bands_is_no_fact_either_way() -> None:
    text = PAIR.replace("RA", "10").replace("RB", "10")
    text = text.replace("AF", " height -300 .. 300").replace("BF", " height 300 .. 1000")
    model = front_end_text(text, "p.rules").require_model()
    g = Geometry(model, valuations(model)[0], 2000)
    assert g.initial_facts(["a", "b"]) == []
    # each alone, and both together, are realised by witness points
    values = model.values()
    pa, pb = g.witness("a", ["b"], values), g.witness("b", ["a"], values)
    assert isinstance(pa, tuple) and -300 <= pa[3] < 300 and isinstance(pb, tuple)
    assert 300 <= pb[3] < 1000


RULES = (
    PAIR.replace("RA", "10").replace("RB", "10")
    + """region any = disc(radius 10)
mode L { }
mode H { }
rule M -> L when a
rule M -> H when b
rule L -> M when a and not any
rule H -> M when a and b
"""
)


def test_checker_conflict_and_dead_rules_with_bands() -> None:
    text = RULES.replace("AF", " height -300 .. 300").replace("BF", " height 300 .. 1000")
    found = check_model(front_end_text(text, "r.rules").require_model())
    by_code = {(d.code, d.span.line if d.span else 0) for d in found}
    # a and b occupied together (two aircraft, one in each band): the two rules conflict
    assert ("conflict", 20) in by_code
    # a lies inside `any` (same shape, band or not): `a and not any` is dead
    assert ("dead-rule", 21) in by_code
    # a and b together is possible: that rule is live
    assert ("dead-rule", 22) not in by_code
    assert not any(d.code == "internal-error" for d in found)
    (conflict,) = [d for d in found if d.code == "conflict"]
    assert conflict.counterexample is not None
    points = conflict.counterexample["witnesses"]
    assert -300 <= points["a"]["height"] < 300 <= points["b"]["height"] < 1000
    assert set(points["a"]) == {"ahead", "left", "height"}  # no course column: nothing filters it


# --- a vertically separated intruder ---------------------------------------------------------

AIRPROX = """ruleset airprox "keep 5 NM apart or 1000 ft above or below (metres)"
param v = 120, turn = 30 deg, psi0 = 0
period 1.0
accuracy 5.0
state x, y, z
input theta in {0, turn}
pose x, y heading psi0 + theta altitude z
dynamics {
  der x = v * cos(psi0 + theta)
  der y = v * sin(psi0 + theta)
  der z = 0
}
region near = disc(radius 9260) height -304.8 .. 304.8
region opposite = sector(range 0 .. 18520, bearing 345 .. 15) course 150 .. 210 height -600 .. 600
mode Cruise initial { theta = 0 }
mode Avoid { theta = turn }
rule Cruise -> Avoid when near or opposite
rule Avoid -> Cruise when not near and not opposite
visibility { sensor range 60000 }
"""


def test_a_vertically_separated_intruder_does_not_trigger_the_rule() -> None:
    m = load_monitor(AIRPROX)
    state = {"x": 0.0, "y": 0.0, "z": 3000.0}
    over = Situation(
        m,
        target_state=state,
        neighbours=[(2000.0, 0.0, 0.0, 3400.0)],
        observer=(0.0, -20000.0, 0.0, 3000.0),
    )
    over.assert_subevents(near=False, opposite=False)
    over.assert_visible(near=True)
    over.assert_successors({"Cruise"}, forced={"Cruise"})
    over.assert_verdict("cooperative")
    over.assert_verdict("misbehaving", actual="Avoid")
    level = Situation(
        m,
        target_state=state,
        neighbours=[(2000.0, 0.0, 0.0, 3200.0)],
        observer=(0.0, -20000.0, 0.0, 3000.0),
    )
    level.assert_subevents(near=True)
    level.assert_successors({"Avoid"}, forced={"Avoid"})
    # head-on, 500 m above: not `near`, but `opposite`, whose band is wider; same place, same
    # height, but on a parallel course: neither
    head_on = Situation(m, target_state=state, neighbours=[(15000.0, 0.0, math.pi, 3500.0)])
    head_on.assert_subevents(near=False, opposite=True)
    parallel = Situation(m, target_state=state, neighbours=[(15000.0, 0.0, 0.1, 3500.0)])
    parallel.assert_subevents(near=False, opposite=False)
    # an intruder whose altitude the observer does not know: the rule's outcome is unknown
    unknown = Situation(
        m,
        target_state=state,
        neighbours=[(2000.0, 0.0, 0.0)],
        observer=(0.0, -20000.0, 0.0, 3000.0),
    )
    unknown.assert_successors({"Cruise", "Avoid"}, forced=set())


SCENARIO = """ruleset = "airprox.rules"
duration = 20.0
seed = 1
[sensing]
noise = 0.5
[communication]
range = 100000.0
[[agent]]
name = "A"
state = {{ x = 0.0, y = 0.0, z = 3000.0 }}
[[agent]]
name = "B"
state = {{ x = 4000.0, y = 0.0, z = {z} }}
params = {{ psi0_deg = 180 }}
[expect]
never = [["A", "B", "misbehaving"], ["B", "A", "misbehaving"]]
"""


@pytest.mark.parametrize(("z", "avoids"), [(3800.0, False), (3100.0, True)])
def test_a_simulated_encounter_reads_the_altitudes(tmp_path: Path, z: float, avoids: bool) -> None:
    from rulec.sim.expect import check_expectations
    from rulec.sim.run import simulate
    from rulec.sim.scenario import load_scenario

    (tmp_path / "airprox.rules").write_text(AIRPROX, encoding="utf-8")
    path = tmp_path / "enc.toml"
    path.write_text(SCENARIO.format(z=z), encoding="utf-8")
    scenario, model = load_scenario(path)
    result = simulate(scenario, model)
    avoid = result.mode_names.index("Avoid")
    assert bool((result.modes == avoid).any()) == avoids
    assert check_expectations(scenario.expect, result) == []
    for trace in result.monitors.values():
        assert trace.reputation[0] == "cooperative"
