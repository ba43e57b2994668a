"""The compiled lower approximation and visibility (rulec.runtime.shapes, the kernels of
sensing.lower and sensing.visibility) against the numpy reference (sensing.lower_reference and
sensing.visibility_reference, that is the generated ``core.lower`` and ``core.visibility``, which
tests/test_codegen_regions.py checks region by region against the geometry): the same x, exact
and V, bit for bit.

Cases: random rulesets of sectors (from the centre and rings, wrapping, full circles), discs and
boxes, compiled and loaded as a user loads them, and the shipped rulesets (their filtered regions
and fields of view take the reference, checked too). Points lie on the regions' bounds and their
bearings, within 1e-9 of them, and anywhere; targets at the origin facing 0 (the points' body
coordinates are then their world ones, exactly on an edge) and anywhere; observers at, within
1e-9 of and beyond the edge of visibility; margins 0 and larger. A point exactly on an edge
leaves the kernel undecided (the reference decides it): the tests check that it does, so that
the reference's part is exercised.

Mutants these tests kill (each tried by hand on the kernel): the inner arc of a ring left out of
the boundary distance; a sector's sides left out; the quick rejections (beyond the outer arc,
within the inner one) by more than 0 instead of more than m; the far side of the arc
(``h + r1``) left out of the largest distance.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.runtime import jit, sensing

ROOT = Path(__file__).resolve().parent.parent
HAS_NUMBA = importlib.util.find_spec("numba") is not None
pytestmark = pytest.mark.skipif(
    not HAS_NUMBA or jit.choice() == "numpy",
    reason="the compiled path is off (numba absent or RULEC_KERNELS=numpy)",
)
BEARINGS = [0.0, 10.0, 30.0, 45.5, 90.0, 110.0, 180.0, 250.0, 270.0, 330.0, 350.0]


@pytest.fixture(autouse=True)
def _compiled(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Every batch through the kernels, however small."""
    monkeypatch.setenv("RULEC_KERNELS", "compiled")
    jit.compiled.cache_clear()
    yield
    jit.compiled.cache_clear()


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Rulesets and rulec's cache of generated monitors, in a scratch folder."""
    path = tmp_path_factory.mktemp("shapes")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RULEC_CACHE", str(path / "cache"))
        yield path


@st.composite
def shapes(draw: st.DrawFn) -> str:
    """One region's shape in the rule language, bounds from literals and the param r."""
    kind = draw(st.sampled_from(["sector", "sector", "ring", "disc", "box"]))
    if kind == "disc":
        return f"disc(radius {draw(st.sampled_from(['r', '30', '75.25']))})"
    if kind == "box":
        a0, a1 = sorted(
            draw(
                st.lists(st.sampled_from([-40, -5, 0, 12, 60]), min_size=2, max_size=2, unique=True)
            )
        )
        l0, l1 = sorted(
            draw(
                st.lists(st.sampled_from([-30, -3, 0, 7, 45]), min_size=2, max_size=2, unique=True)
            )
        )
        return f"box(ahead {a0} .. {a1}, left {l0} .. {l1})"
    if draw(st.integers(0, 4)) == 0:
        b0, b1 = 0.0, 360.0
    else:
        b0, b1 = draw(st.lists(st.sampled_from(BEARINGS), min_size=2, max_size=2, unique=True))
    r0 = draw(st.sampled_from(["r", "20"])) if kind == "ring" else "0"
    r1 = draw(st.sampled_from(["2 * r", "130"])) if kind == "ring" else draw(
        st.sampled_from(["r", "45", "2 * r"])
    )  # fmt: skip
    return f"sector(range {r0} .. {r1}, bearing {b0:g} .. {b1:g})"


@st.composite
def rulesets(draw: st.DrawFn) -> str:
    """A ruleset's text: 1 to 5 random regions, an all-round sensor."""
    regions = draw(st.lists(shapes(), min_size=1, max_size=5))
    lines = [
        "ruleset shapes",
        f"param r = {draw(st.sampled_from(['50', '64.5']))}, s = 400",
        "period 1.0",
        "accuracy 5.0",
        "state x, y, h",
        "input u",
        "pose x, y heading h",
        "dynamics {",
        "  der x = u",
        "  der y = 0",
        "  der h = 0",
        "}",
        *(f"region R{k} = {s}" for k, s in enumerate(regions)),
        f"event e = {' or '.join(f'R{k}' for k in range(len(regions)))}",
        "mode M0 initial { u = 1 }",
        "mode M1 { u = 2 }",
        "rule M0 -> M1 when e",
        "visibility { sensor range s }",
    ]
    return "\n".join(lines) + "\n"


def load(folder: Path, text: str) -> Any:
    """A ruleset's text → its generated core, through ``rulec.load_monitor``."""
    path = folder / f"{hashlib.sha256(text.encode()).hexdigest()[:16]}.rules"
    path.write_text(text, encoding="utf-8")
    return rulec.load_monitor(path).core


def edges(core: Any, P: Any) -> list[float]:
    """The regions' bounds, their negatives, and the points at their radii along their bearings'
    axes (body coordinates on, near and off the edges)."""
    q = np.asarray(core.region_bounds(P[:1]))[0]
    vals = {0.0, *map(float, q.ravel())}
    for r0, r1, b0, b1 in q:
        for rad in (r0, r1):
            for b in (b0, b1):
                vals |= {rad * math.cos(math.radians(b)), rad * math.sin(math.radians(b))}
    base = sorted(vals | {-v for v in vals})
    return base + [v + k * 1e-9 * max(1.0, abs(v)) for v in base for k in (-1, 1)]


def situation(core: Any, data: st.DataObject, n_pairs: int = 40) -> dict[str, Any]:
    """Targets (B,) with their poses, the measured points of each pair, margins."""
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1), label="seed"))
    P = np.asarray(core.param_rows(["default"] * 3), dtype=float)
    grid = edges(core, P)
    tgt = rng.integers(0, 3, n_pairs)
    tpose = np.zeros((n_pairs, 3))
    moved = rng.random(n_pairs) < 0.5  # the others at the origin, facing 0
    tpose[moved] = rng.uniform([-300, -300, -7], [300, 300, 7], (int(moved.sum()), 3))
    row = np.sort(rng.integers(0, n_pairs, 6 * n_pairs))
    on = rng.random(row.size) < 0.6
    xy = rng.uniform(-250, 250, (row.size, 3)) + tpose[row]
    xy[on, :2] = rng.choice(grid, (int(on.sum()), 2))
    xy[on, :2] += np.where(moved[row[on], None], tpose[row[on], :2], 0.0)
    m = rng.choice([0.0, 1e-9, 2.1213, 4.24, 30.0], row.size)
    return {"P": P, "tgt": tgt, "tpose": tpose, "row": row, "xy": xy, "m": m, "grid": grid}


def lower_both(core: Any, s: dict[str, Any]) -> tuple[Any, Any]:
    """(compiled, reference) of sensing.lower on a situation."""
    P, tgt, tpose, row, xy, m = (s[k] for k in ("P", "tgt", "tpose", "row", "xy", "m"))
    V = np.random.default_rng(1).random((tgt.size, len(core.REGIONS))) < 0.8
    got = sensing.lower(core, tpose, P[tgt], V, row, xy, m, (P, tgt))
    want = sensing.lower_reference(core, tpose, P[tgt], V, row, xy, m)
    return got, want


def visibility_both(core: Any, s: dict[str, Any], data: st.DataObject) -> tuple[Any, Any]:
    """(compiled, reference) of sensing.visibility, observers near the edge of visibility."""
    P, tgt, tpose = s["P"], s["tgt"], s["tpose"]
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1), label="observers"))
    own = rng.integers(0, 3, tgt.size)
    far = np.asarray(core.region_max_distances(np.zeros((1, 2)), P[:1]))[0]
    R = np.asarray(core.footprint(P[:1])[0])[0]
    # the observer at distance R - reach - m from the target, give or take a little
    m = rng.choice([0.0, 2.1213, 4.24], tgt.size)
    d = (
        R
        - rng.choice(far, tgt.size)
        - m
        + rng.choice([0.0, 1e-9, -1e-9, 3.0, -3.0, 120.0], tgt.size)
    )
    angle = rng.uniform(0, 2 * np.pi, tgt.size)
    opose = tpose.copy()
    opose[:, 0] += d * np.cos(angle)
    opose[:, 1] += d * np.sin(angle)
    which = np.flatnonzero(rng.random(tgt.size) < 0.9)
    got = sensing.visibility(core, tpose, opose, P, tgt, own, m, which)
    want = sensing.visibility_reference(core, tpose, opose, P, tgt, own, m, which)
    return got, want


@settings(max_examples=25, deadline=None)
@given(text=rulesets(), data=st.data())
def test_random_regions_give_the_reference_lower_approximation(
    folder: Path, text: str, data: st.DataObject
) -> None:
    core = load(folder, text)
    for _ in range(3):
        (x, exact), (want_x, want_exact) = lower_both(core, situation(core, data))
        assert np.array_equal(x, want_x) and np.array_equal(exact, want_exact)


@settings(max_examples=25, deadline=None)
@given(text=rulesets(), data=st.data())
def test_random_regions_give_the_reference_visibility(
    folder: Path, text: str, data: st.DataObject
) -> None:
    core = load(folder, text)
    for _ in range(3):
        got, want = visibility_both(core, situation(core, data), data)
        assert got.shape == want.shape and np.array_equal(got, want)


SHIPPED = [*sorted((ROOT / "rulesets").glob("*.rules")), ROOT / "tests" / "data" / "hostile.rules"]


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_the_shipped_rulesets_give_the_reference(path: Path, data: st.DataObject) -> None:
    core = rulec.load_monitor(path).core
    s = situation(core, data)
    if core.POSE_COLUMNS == 4:  # altitudes: the targets' and the measured agents'
        s["tpose"] = np.concatenate([s["tpose"], np.zeros((s["tpose"].shape[0], 1))], axis=1)
        s["xy"] = np.concatenate([s["xy"], np.zeros((s["xy"].shape[0], 1))], axis=1)
    (x, exact), (want_x, want_exact) = lower_both(core, s)
    assert np.array_equal(x, want_x) and np.array_equal(exact, want_exact)
    if core.VISIBILITY == "sensor":
        got, want = visibility_both(core, s, data)
        assert np.array_equal(got, want)


def test_points_on_an_edge_are_left_to_the_reference() -> None:
    """Exactly on the outer arc, on a side, or at a margin's distance from the boundary: the
    kernel decides none of them; a point well inside, it decides."""
    from rulec.runtime import shapes

    kinds = np.array([shapes.SECTOR], dtype=np.int64)
    bounds = np.array([[[0.0, 300.0, 330.0, 30.0]]])
    regions = shapes.Tables(kinds, bounds, shapes.directions(bounds), np.ones(1, dtype=bool))
    xy = np.array([[300.0, 0.0], [100.0, 100.0 * math.tan(math.radians(30.0))], [296.0, 0.0],
                   [150.0, 0.0]])  # fmt: skip
    x, near = np.zeros((1, 1), dtype=bool), np.zeros((1, 1), dtype=bool)
    undecided = shapes.lower_entries(np.zeros((1, 3)), xy, np.zeros(4, dtype=np.int64),
                                     np.zeros(1, dtype=np.int64), regions,
                                     np.array([0.0, 0.0, 4.0, 4.0]), x, near)  # fmt: skip
    assert undecided.tolist() == [True, True, True, False]
    assert x.tolist() == [[True]] and near.tolist() == [[False]]


def test_a_planet_swarm_senses_the_same_on_both_paths(monkeypatch: pytest.MonkeyPatch) -> None:
    """The Monitor's knowledge (x, exact, V) of a swarm of 200, compiled and numpy."""
    from rulec.pipeline import load as load_model
    from rulec.sim.campaign import swarm
    from rulec.sim.comm import RangeLinks
    from rulec.sim.monitors import monitors_for, step_together
    from rulec.sim.world import World

    ruleset = ROOT / "rulesets" / "planet.rules"
    knowledge = []
    for kernels in ("compiled", "numpy"):
        monkeypatch.setenv("RULEC_KERNELS", kernels)
        jit.compiled.cache_clear()
        model, package = load_model(ruleset), rulec.load_monitor(ruleset)
        world = World(swarm(ruleset, model, 200, 5), model, package)
        monitors = monitors_for(world, package, False, False)
        seen: list[Any] = []

        def sense(obs: Any, own: Any = monitors.monitor.sense, into: list[Any] = seen) -> Any:
            into.append(own(obs))
            return into[-1]

        monkeypatch.setattr(monitors.monitor, "sense", sense)
        rng = np.random.default_rng(5)
        for k in range(2):
            step_together(world, monitors, k, lambda xy: RangeLinks(xy, 1500.0), rng)
        knowledge.append([(kn.x, kn.exact, kn.visible) for kn in seen])
    for got, want in zip(*knowledge, strict=True):
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
        assert got[0].any() and not got[1].all() and got[2].any()


def test_the_tables_are_kept_for_rows_of_the_same_bits_only() -> None:
    """The same rows give the kept tables; rows whose bounds differ (one agent's alert radius,
    or the sign of a zero) give new ones, those of the new rows. Mutant killed: tables kept for
    rows of the same shape whatever their values."""
    from rulec.runtime import shapes

    core = rulec.load_monitor(ROOT / "rulesets" / "planet.rules").core
    P = np.asarray(core.param_rows(["default"] * 5), dtype=float)
    first = shapes.tables(core, P)
    assert first is not None and shapes.tables(core, P.copy()) is first
    column = core.PARAM_NAMES.index("d_alert")
    Q = P.copy()
    for value in (P[0, column] + 1.0, 0.0, -0.0):
        Q[2, column] = value
        again = shapes.tables(core, Q.copy())
        assert again is not None and again is not first
        assert np.array_equal(again.bounds, core.region_bounds(Q))
        first = again


def test_more_regions_than_a_mask_holds_take_the_reference() -> None:
    """A point's regions are bits of an int64: a core of 64 regions or more is left to the
    reference (region 64 would land on region 0's bit, a false 1). Mutant killed: the count not
    checked in ``kinds``."""
    from types import SimpleNamespace

    from rulec.runtime import shapes

    for n, decided in ((shapes.MASK_BITS, True), (shapes.MASK_BITS + 1, False)):
        core = SimpleNamespace(REGION_SHAPES=("disc",) * n, REL_COLUMNS=2)
        assert (shapes.kinds(core) is not None) is decided, n


def test_an_empty_disc_is_left_to_the_reference() -> None:
    """A disc of negative radius (a radius expression below 0 for some agent): the largest
    distance from o is then negative, which the square the kernel compares would hide, so the
    kernel leaves the pair to the reference. Mutant killed: the disc's far side reported decided."""
    from rulec.runtime import shapes

    q = np.zeros((1, 1, 4))
    u = np.zeros((1, 1, 3, 2))
    q[0, 0, 0] = -5.0
    far2, unsure = shapes._farthest(1.0, 0.0, 1.0, 0.0, shapes.DISC, q, u, 0, 0)
    assert unsure and far2 == 16.0
    q[0, 0, 0] = 5.0
    far2, unsure = shapes._farthest(1.0, 0.0, 1.0, 0.0, shapes.DISC, q, u, 0, 0)
    assert not unsure and far2 == 36.0
