"""Generated code against the reference interpreter (evaluate, reference) on random inputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.model import evaluate as ev
from rulec.model import reference as ref
from rulec.pipeline import load

ROOT = Path(__file__).resolve().parent.parent
PATHS = [*sorted((ROOT / "rulesets").glob("*.rules")), ROOT / "tests" / "data" / "hostile.rules"]
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"
CASES = [(load(p), rulec.load_monitor(p)) for p in PATHS]
IDS = [p.stem for p in PATHS]
# Regions placed from (ahead, left) alone: rulesets whose regions filter their occupants by course
# or height need the others' poses; tests/test_filters.py checks those against its own oracle.
PLANE = [
    (c, i)
    for c, i in zip(CASES, IDS, strict=True)
    if not c[0].filters("course") and not c[0].filters("height")
]
PLANE_CASES, PLANE_IDS = [c for c, _ in PLANE], [i for _, i in PLANE]
coord = st.floats(-2000, 2000, allow_nan=False)


def situation(data: st.DataObject, model: object, three: bool = False) -> tuple[dict, dict, str]:
    m = model
    values = st.sampled_from([True, False, None]) if three else st.booleans()
    s = {r: data.draw(values) for r in m.regions}  # type: ignore[attr-defined]
    q = {x: data.draw(coord) for x in m.state_names}  # type: ignore[attr-defined]
    agent = data.draw(st.sampled_from(list(m.agents)))  # type: ignore[attr-defined]
    return s, q, agent


@pytest.mark.parametrize(("model", "m"), CASES, ids=IDS)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_encoder_and_delta_agree_with_the_interpreter(model, m, data) -> None:  # type: ignore[no-untyped-def]
    s, q, agent = situation(data, model)
    assert m.events(s, q, agent) == ev.events(model, s, q, agent)
    mode = data.draw(st.sampled_from(model.mode_names))
    assert m.step(mode, s, q, agent) == ev.step(model, mode, s, q, agent)


@pytest.mark.parametrize(("model", "m"), CASES, ids=IDS)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_successors_are_exactly_the_brute_force_set(model, m, data) -> None:  # type: ignore[no-untyped-def]
    s, q, agent = situation(data, model, three=True)
    hidden = data.draw(st.lists(st.sampled_from(model.state_names), unique=True))
    q = {k: (None if k in hidden else v) for k, v in q.items()}
    modes = data.draw(st.lists(st.sampled_from(model.mode_names), min_size=1, unique=True))
    assert m.successors(modes, s, q, agent) == ref.successors(model, modes, s, q, agent)


@pytest.mark.parametrize(("model", "m"), CASES, ids=IDS)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_rk4_agrees_with_the_interpreter(model, m, data) -> None:  # type: ignore[no-untyped-def]
    _, q, agent = situation(data, model)
    mode = data.draw(st.sampled_from(model.mode_names))
    want = [[row[x] for x in model.state_names] for row in ev.simulate(model, mode, q, agent)]
    np.testing.assert_allclose(m.simulate(mode, q, agent), want, rtol=1e-12, atol=1e-9)


def boundary_values(model: object, agent: str) -> list[float]:
    env = ev.Env(model.values(agent))  # type: ignore[attr-defined]
    vals = {0.0}
    for r in model.regions.values():  # type: ignore[attr-defined]
        for e in r.shape.__dict__.values():
            v = float(ev.evaluate(e, env))
            vals |= {v, -v}
    return sorted(vals)


@pytest.mark.parametrize(("model", "m"), PLANE_CASES, ids=PLANE_IDS)
@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_region_membership_on_and_near_boundaries(model, m, data) -> None:  # type: ignore[no-untyped-def]
    agent = data.draw(st.sampled_from(list(model.agents)))
    edge = st.sampled_from(boundary_values(model, agent))
    near = st.builds(lambda v, k: v + k * 1e-9 * max(1.0, abs(v)), edge, st.integers(-2, 2))
    a, lf = data.draw(st.one_of(edge, near, coord)), data.draw(st.one_of(edge, near, coord))
    got = m.core.in_regions(np.array([a, lf]), m.core.param_row(agent))
    want = [ref.in_region(model, r, a, lf, agent) for r in model.regions]
    assert got.tolist() == want


@pytest.mark.parametrize(("model", "m"), PLANE_CASES, ids=PLANE_IDS)
@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_subevents_from_poses_agree(model, m, data) -> None:  # type: ignore[no-untyped-def]
    agent = data.draw(st.sampled_from(list(model.agents)))
    pose = (data.draw(coord), data.draw(coord), data.draw(st.floats(-7, 7)))
    others = data.draw(st.lists(st.tuples(coord, coord), max_size=5))
    xy = np.array(others, dtype=float).reshape(1, -1, 2)
    got = m.core.subevents(
        np.array([pose]), xy, np.ones(xy.shape[:2], bool), m.core.param_row(agent)[None]
    )[0]
    assert dict(zip(model.regions, got.tolist(), strict=True)) == ref.subevents(
        model, pose, others, agent
    )


def test_a_chain_reading_one_event_twice_is_split_not_over_approximated() -> None:
    model, m = CASES[PATHS.index(EXAMPLE1)]
    # Right: r2 "on_track and not near" -> Cruise, r3 "near" -> Left. With near unknown, Kleene
    # alone would also claim "no rule enabled" (stay in Right); the case split on near does not.
    got = m.successors("Right", {"S1FL": None}, {"x": 0.0, "y": -1.0})
    assert (
        got
        == {"Cruise", "Left"}
        == ref.successors(model, ["Right"], {"S1FL": None}, {"x": 0.0, "y": -1.0})
    )


def test_batched_calls_equal_scalar_calls() -> None:
    model, m = CASES[PATHS.index(EXAMPLE1)]
    rng = np.random.default_rng(3)
    S = rng.random((50, len(model.regions))) < 0.2
    Q = rng.uniform(-400, 400, (50, 2))
    P = m.core.param_rows(["default"] * 50)
    C = m.core.encode(S, Q, P)
    modes = rng.integers(0, 3, 50)
    nxt = m.core.step(modes, S, Q, P)
    for b in range(50):
        s = dict(zip(model.regions, S[b].tolist(), strict=True))
        q = dict(zip(model.state_names, Q[b].tolist(), strict=True))
        assert C[b].tolist() == list(ev.events(model, s, q).values())
        assert model.mode_names[nxt[b]] == ev.step(model, model.mode_names[modes[b]], s, q)
    assert math.isfinite(float(m.core.period(P)[0]))
