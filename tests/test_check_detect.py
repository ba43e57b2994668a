"""Tests of the detectability and cost findings: ``indistinguishable`` and ``costly-prediction``.

Witnesses of ``indistinguishable`` are replayed by the reference interpreter with the ruleset's
distance (time-aligned by default, or Hausdorff) written here; on constant-velocity rulesets the
finding must fire exactly for the pairs whose sampled paths (computed here in closed form) stay
within the accuracy, with either distance. The case count of
``costly-prediction`` is compared with the case splits the generated predictor actually runs.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from rulec.checker import check_model, cost, detect
from rulec.checker.context import CheckOptions
from rulec.codegen.loader import load_monitor
from rulec.diagnostics import Diagnostic
from rulec.model import evaluate as ev
from rulec.model.ir import Model
from rulec.pipeline import load
from rulec.runtime import kleene
from rulec.sim.run import simulate_file

ROOT = Path(__file__).resolve().parent.parent
PLANET = ROOT / "rulesets" / "planet.rules"
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"
DATA = ROOT / "tests" / "data" / "check"
SETTINGS = settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RULEC_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def pairs(found: Sequence[Diagnostic]) -> set[tuple[str, str]]:
    assert all(d.code == "indistinguishable" and d.counterexample for d in found)
    return {tuple(d.counterexample["modes"]) for d in found if d.counterexample}  # type: ignore[misc]


def variant(tmp_path: Path, source: Path, old: str, new: str) -> Model:
    text = source.read_text()
    assert old in text
    path = tmp_path / source.name
    path.write_text(text.replace(old, new))
    return load(path)


# --- the reference: paths by the interpreter, distances by hand ---------------------------------


def path(model: Model, mode: str, state: dict[str, float], agent: str) -> list[dict[str, float]]:
    return ev.simulate(model, mode, state, agent)


def xy(
    model: Model, mode: str, samples: list[dict[str, float]], agent: str
) -> list[tuple[float, float]]:
    return [ev.pose(model, mode, q, agent)[:2] for q in samples]


def hausdorff(a: Sequence[tuple[float, float]], b: Sequence[tuple[float, float]]) -> float:
    def one_way(p: Sequence[tuple[float, float]], q: Sequence[tuple[float, float]]) -> float:
        return max(min(math.dist(u, v) for v in q) for u in p)

    return max(one_way(a, b), one_way(b, a))


def aligned(a: Sequence[tuple[float, float]], b: Sequence[tuple[float, float]]) -> float:
    return max(math.dist(u, v) for u, v in zip(a, b, strict=True))


REFERENCE = {"aligned": aligned, "hausdorff": hausdorff}  # by the name a ruleset declares


def laws_differ(model: Model, a: str, b: str, samples: list[dict[str, float]], agent: str) -> bool:
    return all(ev.decode(model, a, q, agent) != ev.decode(model, b, q, agent) for q in samples[:-1])


# --- indistinguishable --------------------------------------------------------------------------


def test_planet_goal_and_fast_cannot_be_told_apart() -> None:
    model = load(PLANET)
    found = detect.check_detectability(model)
    assert ("Goal", "Fast") in pairs(found)
    d = next(d for d in found if d.counterexample and d.counterexample["modes"] == ["Goal", "Fast"])
    assert d.severity == "warning" and d.span is not None
    assert d.span.line == model.modes["Fast"].span.line
    assert [r.span.line for r in d.related] == [model.modes["Goal"].span.line]
    assert d.message.startswith(
        "modes `Goal` and `Fast` cannot be told apart within one period: from one state their "
        "paths come within "
    )
    assert "(accuracy 6)" in d.message and "for agent type" not in d.message
    assert "`Fast` flown for `Goal` is not flagged within 20 periods" in d.message


def test_every_witness_is_real_by_the_reference_interpreter() -> None:
    model = load(PLANET)
    found = detect.check_detectability(model)
    assert found
    for d in found:
        cx: dict[str, Any] = dict(d.counterexample or {})
        (a, b), agent, state = cx["modes"], cx["agent"], cx["state"]
        pa, pb = path(model, a, state, agent), path(model, b, state, agent)
        assert model.distance == "aligned"  # the default
        sep = aligned(xy(model, a, pa, agent), xy(model, b, pb, agent))
        assert sep == pytest.approx(cx["separation"], abs=1e-6)
        assert sep <= cx["accuracy"] == ev.evaluate(model.accuracy, ev.Env(model.values(agent)))
        assert laws_differ(model, a, b, pa, agent) and laws_differ(model, a, b, pb, agent)
        assert cx["params"] == dict(model.values(agent))


@pytest.mark.parametrize(
    "settings_",
    ["", "\ndistance hausdorff", "\nwindow 5\ndistance aligned"],
    ids=["window1", "window1-hausdorff", "window5"],
)
def test_the_details_say_which_window_follows_a_kept_up_deviation(
    tmp_path: Path, settings_: str
) -> None:
    model = variant(tmp_path, PLANET, "accuracy 6.0", "accuracy 6.0" + settings_)
    found = detect.check_detectability(model)
    d = next(d for d in found if d.counterexample and d.counterexample["modes"] == ["Goal", "Fast"])
    (line,) = [x for x in d.details if x.startswith("kept up, a deviation")]
    assert "by period 2 for `Fast` flown for `Goal`" in line
    if "window 5" in settings_:
        assert line.endswith(
            "; with `window 5` the monitors verify 5 periods together from the state measured at "
            "the window's start, so they flag it by period 2 wherever what they know of the "
            "sub-events leaves the rules no other sequence of modes"
        )
    elif "hausdorff" in settings_:
        assert line.endswith(
            "`window 2` with `distance aligned` (LANGUAGE.md §4.9) would follow it over 2 "
            "periods from one measured state and flag it by period 2"
        )
    else:  # the default distance is already the aligned one
        assert line.endswith(
            "accuracy; `window 2` (LANGUAGE.md §4.9) would follow it over 2 periods from one "
            "measured state and flag it by period 2"
        )
    assert "verify several periods together (`window N`)" in (d.hint or "")
    # The claim, by the reference interpreter: from the witness, both laws kept up for 2
    # periods part by more than the accuracy at some sample (the time-aligned distance).
    cx: dict[str, Any] = dict(d.counterexample or {})
    agent, state = cx["agent"], cx["state"]
    paths = []
    for mode in ("Goal", "Fast"):
        q, xys = dict(state), []
        for _ in range(2):
            samples = path(model, mode, q, agent)
            xys += xy(model, mode, samples, agent)[len(xys) > 0 :]
            q = samples[-1]
        paths.append(xys)
    assert max(math.dist(u, v) for u, v in zip(*paths, strict=True)) > cx["accuracy"]


def test_example1_is_quiet() -> None:
    assert detect.check_detectability(load(EXAMPLE1)) == []


SIN15 = math.sin(math.radians(15))


@pytest.mark.parametrize(
    ("old", "new", "closest"),
    [
        ("period 1.0", "period 0.4", 16 * SIN15),
        ("accuracy 5.0", "accuracy 11", 40 * SIN15),
        ("period 1.0", "period 0.4\ndistance hausdorff", 4.0),
        ("accuracy 5.0", "accuracy 11\ndistance hausdorff", 10.0),
    ],
    ids=["short-period", "loose-accuracy", "short-period-hausdorff", "loose-accuracy-hausdorff"],
)
def test_example1_with_a_short_period_or_a_loose_accuracy(
    tmp_path: Path, old: str, new: str, closest: float
) -> None:
    found = detect.check_detectability(variant(tmp_path, EXAMPLE1, old, new))
    assert pairs(found) == {("Cruise", "Left"), ("Cruise", "Right"), ("Left", "Right")}
    # a 30-degree turn at 20 m/s: the sampled end points part by 2 v T sin 15 deg at the same
    # time, and by v T sin 30 deg from the other path as a set (Hausdorff)
    for d in found:
        assert d.counterexample is not None
        assert d.counterexample["separation"] == pytest.approx(closest, abs=0.01)


def test_planet_at_half_a_second_and_30_cm_is_caught(tmp_path: Path) -> None:
    model = variant(tmp_path, PLANET, "period 2.0", "period 0.5")
    model = variant(tmp_path, Path(model.file), "accuracy 6.0", "accuracy 0.3")
    found = detect.check_detectability(model)
    assert ("Goal", "Fast") in pairs(found)
    d = next(d for d in found if d.counterexample and d.counterexample["modes"] == ["Goal", "Fast"])
    assert d.message.endswith("(for agent type `Skywalker`)")


PAIR = """ruleset = "planet.rules"
duration = 40.0
seed = 1
[sensing]
noise = 0.0
[communication]
range = 3000.0
[[agent]]
name = "A1"
state = { x = 0.0, y = 350.0, psi = 0.0, v = 18.0 }
params = { gx = 9000.0, gy = 350.0 }
[[agent]]
name = "A2"
state = { x = 0.0, y = 0.0, psi = 0.0, v = 18.0 }
params = { gx = 9000.0, gy = 0.0 }
behavior = { kind = "swap", mode = "Goal", instead = "Fast" }
"""


@pytest.mark.parametrize("distance", ["aligned", "hausdorff"])
@pytest.mark.parametrize(("accuracy", "caught"), [("6.0", False), ("3.0", True)])
def test_simulate_does_what_the_finding_says(
    tmp_path: Path, accuracy: str, caught: bool, distance: str
) -> None:
    """A2 flies Fast wherever the rules choose Goal, A1 beside it sees all its regions (A2 is in
    A1's ring, so the rules hold Goal): at accuracy 6 the checker says Fast kept up for Goal is not
    flagged, and verifying each period alone (`window 1`, with the distance the search uses, the
    ruleset's) it is not in 20 periods; at 3 the default type has no such finding, and A2 is
    flagged in the first period. The finding is about one period: over a window of 5 periods the
    deviation accumulates, and A2 is flagged (LANGUAGE.md §4.9)."""
    per_period = f"accuracy {accuracy}\nwindow 1\ndistance {distance}"
    model = variant(tmp_path, PLANET, "accuracy 6.0", per_period)
    (tmp_path / "pair.toml").write_text(PAIR)
    found = [
        d
        for d in detect.check_detectability(model)
        if d.counterexample and d.counterexample["modes"] == ["Goal", "Fast"]
    ]
    result = simulate_file(tmp_path / "pair.toml")
    if caught:
        assert all(d.message.endswith("(for agent type `Skywalker`)") for d in found)
        assert result.reputation("A1", "A2") == ("misbehaving", 0)
    else:
        (d,) = found
        assert "`Fast` flown for `Goal` is not flagged within 20 periods" in d.message
        assert result.reputation("A1", "A2") == ("cooperative", None)
        windowed = f"accuracy {accuracy}\nwindow 5\ndistance {distance}"
        variant(tmp_path, PLANET, "accuracy 6.0", windowed)
        status, first = simulate_file(tmp_path / "pair.toml").reputation("A1", "A2")
        assert status == "misbehaving" and first is not None and first <= 4


def test_out_of_time_the_search_is_not_run() -> None:
    found = check_model(load(PLANET), CheckOptions(time_limit=1e-9))
    assert [d.code for d in found if d.code in ("indistinguishable", "costly-prediction")] == []
    (d,) = [d for d in found if d.span is None]
    assert (d.code, d.severity) == ("solver-unknown", "warning")
    assert d.message == (
        "the modes the monitors cannot tell apart were not searched (the time limit of 1e-09 s for "
        "the whole check ran out); nothing is claimed about them"
    )


def test_no_visibility_no_detectability() -> None:
    assert detect.check_detectability(load(DATA / "dead-rule.bad.rules")) == []


def test_the_search_box() -> None:
    model = load(PLANET)
    assert detect.search_box(model, "default") == {
        "x": (-500.0, 500.0),
        "y": (-500.0, 500.0),
        "psi": (-math.pi, math.pi),
        "v": (18.0, 26.0),
    }
    assert detect.search_box(model, "Locomove")["v"] == (20.0, 28.0)


CV_HEAD = """ruleset constant_velocity
param r = 100
period {period}
accuracy {accuracy}
state x, y
input vx
input vy
pose x, y heading 0
dynamics {{
  der x = vx
  der y = vy
}}
region near = disc(radius r)
rule M0 -> M1 when near
rule M1 -> M2 when not near
rule M2 -> M0 when near
visibility {{ sensor range 1000 }}
"""


def sampled(v: tuple[int, int], period: float, n: int = 20) -> list[tuple[float, float]]:
    return [(v[0] * period * i / n, v[1] * period * i / n) for i in range(n + 1)]


@SETTINGS
@example(
    velocities=[(0, 0), (0, 0), (0, 1)], period=0.5, accuracy=1.9999999999999991, distance="aligned"
)
@given(
    velocities=st.lists(st.tuples(st.integers(-4, 4), st.integers(-4, 4)), min_size=3, max_size=3),
    period=st.sampled_from([0.5, 1.0, 2.0]),
    accuracy=st.floats(0.5, 8.0),
    distance=st.sampled_from(["aligned", "hausdorff"]),
)
def test_constant_velocities_fire_exactly_when_the_paths_stay_within_the_accuracy(
    tmp_path_factory: pytest.TempPathFactory,
    velocities: list[tuple[int, int]],
    period: float,
    accuracy: float,
    distance: str,
) -> None:
    modes = "".join(
        f"mode M{i}{' initial' if i == 0 else ''} {{ vx = {vx}  vy = {vy} }}\n"
        for i, (vx, vy) in enumerate(velocities)
    )
    path_ = tmp_path_factory.mktemp("cv") / "cv.rules"
    head = CV_HEAD.format(period=period, accuracy=accuracy)
    path_.write_text(head + f"distance {distance}\n" + modes)
    expected, apart = set(), {}
    for i in range(3):
        for j in range(i + 1, 3):
            if velocities[i] == velocities[j]:
                continue  # the same law: no deviation
            sep = REFERENCE[distance](
                sampled(velocities[i], period), sampled(velocities[j], period)
            )
            assume(abs(sep - accuracy) > 1e-6)
            if sep <= accuracy:
                expected.add((f"M{i}", f"M{j}"))
                dv = math.dist(velocities[i], velocities[j]) * period
                # kept up k periods the paths are k·dv apart, summed in floating point by RK4:
                # an accuracy within rounding of a multiple of dv is left out
                assume(abs(accuracy / dv - round(accuracy / dv)) > 1e-9)
                apart[f"M{i}", f"M{j}"] = math.floor(accuracy / dv) + 1
    found = detect.check_detectability(load(path_))
    assert pairs(found) == expected
    for d in found:
        a, b = d.counterexample["modes"]  # type: ignore[index]
        # the one-period separation never grows: kept up, no monitor flags it
        assert f"`{b}` flown for `{a}` is not flagged within 20 periods" in d.message
        n = apart[a, b]
        text = "\n".join(d.details)
        if n <= detect.PERSIST:
            assert f"by period {n} for `{b}` flown for `{a}`" in text
        else:
            assert "more than the accuracy from the rules' path" not in text


# --- costly-prediction --------------------------------------------------------------------------

COST_HEAD = """ruleset random_cost
param r = 10
period 1.0
accuracy 1.0
state x, y
input u in {0, 1}
pose x, y heading 0
dynamics {
  der x = u
  der y = 0
}
region A = disc(radius r)
region B = box(ahead 0 .. r, left 0 .. r)
region C = sector(range 0 .. r, bearing 315 .. 45)
region D = disc(radius 2 * r)
event e1 = A or B
event e2 = B and not C
event e3 = e1 implies (x > 0)
event e4 = (D if y < 1 else not A)
event e5 = e3 or e2 or (y > 2)
mode M0 initial { u = 0 }
mode M1 { u = 1 }
mode M2 { u = 0 }
"""
LEAVES = ["A", "B", "C", "D", "e1", "e2", "e3", "e4", "e5", "x > 0", "y < 1"]


def guard(depth: int) -> st.SearchStrategy[str]:
    leaf = st.sampled_from(LEAVES)
    if depth == 0:
        return leaf
    sub = guard(depth - 1)
    return st.one_of(
        leaf,
        sub.map(lambda g: f"not ({g})"),
        st.tuples(sub, st.sampled_from(["and", "or"]), sub).map(
            lambda t: f"({t[0]}) {t[1]} ({t[2]})"
        ),
    )


@pytest.fixture
def counted(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts every assignment the generated predictors' case splits enumerate."""
    count = [0]
    real = kleene.cases

    def cases(units: Sequence[kleene.K3]) -> Iterator[tuple[Any, tuple[kleene.K3, ...]]]:
        for case in real(units):
            count[0] += 1
            yield case

    monkeypatch.setattr(kleene, "cases", cases)
    return count


@SETTINGS
@example(rules=[("M0", "M1", "e4"), ("M1", "M2", "e5 and A"), ("M2", "M0", "(e4) or (e4)")])
@given(
    rules=st.lists(
        st.tuples(
            st.sampled_from(["M0", "M1", "M2", "*"]), st.sampled_from(["M0", "M1", "M2"]), guard(2)
        ),
        min_size=1,
        max_size=6,
    )
)
def test_the_count_is_the_case_split_the_generated_predictor_runs(
    tmp_path_factory: pytest.TempPathFactory, counted: list[int], rules: list[tuple[str, str, str]]
) -> None:
    text = COST_HEAD + "".join(f"rule {s} -> {t} when {g}\n" for s, t, g in rules if s != t)
    path_ = tmp_path_factory.mktemp("cost") / "cost.rules"
    path_.write_text(text)
    model = load(path_)
    m = load_monitor(path_)
    nr, nc = len(model.regions), int(m.core.N_CONDITIONS)
    kn = kleene.Knowledge(
        np.zeros((1, nr)), np.zeros((1, nr)), np.zeros((1, nc)), np.zeros((1, nc))
    )
    for k, c in enumerate(cost.mode_costs(model)):
        counted[0] = 0
        m.predictor._FROM[k](kn)
        assert counted[0] == c.cases, (c.mode, text)


def regions_ruleset(n: int) -> str:
    regions = "".join(f"region R{i} = disc(radius {10 * (i + 1)})\n" for i in range(n))
    every = [f"R{i}" for i in range(n)]
    return (
        COST_HEAD.split("region A")[0]
        + regions
        + "mode M0 initial { u = 0 }\nmode M1 { u = 1 }\nmode M2 { u = 0 }\n"
        + f"rule M0 -> M1 when {' and '.join(every)}\n"
        + f"rule M0 -> M2 when {' or '.join(every)}\n"
    )


@pytest.mark.parametrize(("n", "warned"), [(10, False), (11, True)])
def test_more_than_1024_cases_is_costly(tmp_path: Path, n: int, warned: bool) -> None:
    path_ = tmp_path / "many.rules"
    path_.write_text(regions_ruleset(n))
    model = load(path_)
    found = cost.check_cost(model)
    if not warned:
        assert found == []
        return
    (d,) = found
    assert d.code == "costly-prediction" and d.severity == "warning"
    assert d.span == model.modes["M0"].span
    assert d.message == (
        "predicting from mode `M0` enumerates 2048 cases (2^11 for `R0`, `R1`, `R2`, `R3`, `R4`, "
        "`R5`, `R6`, `R7` and 3 more, each read more than once), more than 1024: every monitor "
        "runs them all in every period where a target may be in the mode"
    )
    assert [r.span for r in d.related] == [r.span for r in model.rules_from("M0")]


def test_the_shipped_rulesets_are_cheap() -> None:
    assert [c.cases for c in cost.mode_costs(load(PLANET))] == [2, 0, 4]
    assert [c.cases for c in cost.mode_costs(load(EXAMPLE1))] == [0, 0, 2]
