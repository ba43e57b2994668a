"""Campaigns with liars (rulec.sim.liar_campaign): its three arms without liars are the campaign's
pipeline, its counts are those of a verdict-by-verdict recount, its liars are drawn as documented,
and a small campaign shows the guarantee: no wrong verdict with the resilient consensus, some with
plain eq. (8) and the same liars."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.cli import main
from rulec.runtime.monitor import PeriodVerdicts
from rulec.runtime.verify import COOPERATIVE, MISBEHAVING, UNCERTAIN
from rulec.sim.campaign import FAST, period_of, scenario_for, simulate_loaded
from rulec.sim.liar_campaign import (
    ARMS,
    LiarSetup,
    _Arm,
    _load,
    draw_liars,
    run_liar_campaign,
    simulate_arms,
    summarise_arm,
)
from rulec.sim.liars import STRATEGIES, Liar

ROOT = Path(__file__).resolve().parent.parent
PLANET = ROOT / "rulesets" / "planet.rules"


def _short(index: int, periods: int, seed: int = 0) -> Any:
    model, package = _load(PLANET.resolve())
    scenario = scenario_for(model, PLANET.resolve(), seed, index)
    duration = min(scenario.duration, periods * period_of(model))
    return scenario.__class__(**{**scenario.__dict__, "duration": duration}), model, package


@pytest.mark.parametrize("index", [0, 5])
def test_without_liars_every_arm_gives_the_campaigns_verdicts(index: int) -> None:
    """No liar, f = 0: the resilient arm (eq. (8) exactly at f = 0), the plain arm and the honest
    arm judge as the campaign's own pipeline (simulate_loaded: one RK4 batch of the candidates
    only, the protocol over the in-process transport; both with the reference integration),
    period by period; and none of them gives
    a verdict the truth contradicts."""
    scenario, model, package = _short(index, 14)
    # The liar campaign's monitors predict by the reference integration (its shared table).
    options = replace(FAST, integration="reference")
    _, _, steps = simulate_loaded(scenario, model, package, options)
    setup = LiarSetup(0, "signed", (), (), "none")
    _, snaps, arms = simulate_arms(scenario, model, package, setup)
    assert len(snaps) == len(steps) == 14
    assert set(arms) == set(ARMS)
    for arm in arms.values():
        for got, want, truth in zip(arm.verdicts, steps, arm.truth, strict=True):
            assert np.array_equal(got.observer, want.observer)
            assert np.array_equal(got.target, want.target)
            assert np.array_equal(got.verdict, want.verdict), arm.name
            assert np.array_equal(got.distances, want.distances), arm.name
            assert np.array_equal(got.resolved, want.resolved), arm.name
            definite = got.verdict != UNCERTAIN
            assert np.array_equal(got.verdict[definite], truth[definite])
        summary = summarise_arm(arm, scenario, setup, None)
        assert summary.wrong == summary.false_alarms == 0


def _verdicts(obs: list[int], tgt: list[int], verdict: list[int]) -> PeriodVerdicts:
    b, z = len(obs), np.zeros((len(obs), 1))
    return PeriodVerdicts(
        np.array(obs, dtype=np.int64),
        np.array(tgt, dtype=np.int64),
        np.array(verdict, dtype=np.int64),
        np.array(verdict, dtype=np.int64),
        z.astype(bool),
        z,
        z.astype(bool),
        z.astype(bool),
        None,
        np.zeros((b, 1, 2)),
        {},
    )


@st.composite
def judged(draw: st.DrawFn) -> tuple[Any, ...]:
    n = draw(st.integers(2, 5))
    periods = draw(st.integers(1, 6))
    liars = draw(st.sets(st.integers(0, n - 1), max_size=n - 1))
    culprit = draw(st.one_of(st.none(), st.integers(0, n - 1)))
    deviation = draw(st.one_of(st.none(), st.integers(0, periods)))
    pairs = [(o, t) for o in range(n) for t in range(n) if o != t]
    rows = []
    for _ in range(periods):
        chosen = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=len(pairs)))
        v = draw(st.lists(st.integers(0, 2), min_size=len(chosen), max_size=len(chosen)))
        truth = draw(st.lists(st.integers(0, 2), min_size=len(chosen), max_size=len(chosen)))
        rows.append((chosen, v, truth))
    return n, liars, culprit, deviation, rows


@settings(max_examples=60, deadline=None)
@given(judged())
def test_an_arms_counts_are_those_of_a_recount_verdict_by_verdict(case: tuple[Any, ...]) -> None:
    n, liars, culprit, deviation, rows = case
    names = tuple(f"A{i + 1}" for i in range(n))

    class Behaviour:
        def __init__(self, bad: bool) -> None:
            self.misbehaving = bad

    class Agent:
        def __init__(self, name: str, bad: bool) -> None:
            self.name, self.behaviour = name, Behaviour(bad)

    class Team:
        def __init__(self) -> None:
            self.names = names
            self.agents = [Agent(a, i == culprit) for i, a in enumerate(names)]

    setup = LiarSetup(1, "signed", tuple(Liar(names[i], "flip") for i in liars), (), "flip")
    arm = _Arm("on", None, True)  # type: ignore[arg-type]
    for chosen, v, truth in rows:
        arm.verdicts.append(_verdicts([o for o, _ in chosen], [t for _, t in chosen], v))
        arm.truth.append(np.array(truth, dtype=np.int64))
    got = summarise_arm(arm, Team(), setup, deviation)  # type: ignore[arg-type]
    want = {"verdicts": 0, "uncertain": 0, "wrong": 0, "framed": 0, "excused": 0, "alarms": 0}
    detection = None
    for k, (chosen, v, truth) in enumerate(rows):
        for (o, t), verdict, true in zip(chosen, v, truth, strict=True):
            if o in liars:
                continue
            want["verdicts"] += 1
            want["uncertain"] += verdict == UNCERTAIN
            if verdict != UNCERTAIN and verdict != true:
                want["wrong"] += 1
                want["framed"] += verdict == MISBEHAVING
                want["excused"] += verdict == COOPERATIVE
            want["alarms"] += verdict == MISBEHAVING and t != culprit
            if (
                detection is None
                and deviation is not None
                and k >= deviation
                and t == culprit
                and verdict == MISBEHAVING
            ):
                detection = k
    assert (got.verdicts, got.uncertain, got.wrong) == (
        want["verdicts"],
        want["uncertain"],
        want["wrong"],
    )
    assert (got.framed, got.excused, got.false_alarms) == (
        want["framed"],
        want["excused"],
        want["alarms"],
    )
    assert got.detection == detection
    assert len(got.wrong_examples) == min(5, want["wrong"])


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 2**16),
    st.integers(0, 500),
    st.one_of(st.none(), st.integers(0, 3), st.sampled_from([(1, 2), (0, 2)])),
    st.one_of(st.none(), st.sampled_from([*STRATEGIES, "mix"])),
)
def test_the_liars_are_drawn_as_documented(
    seed: int, index: int, f: Any, strategy: str | None
) -> None:
    model, _ = _load(PLANET.resolve())
    scenario = scenario_for(model, PLANET.resolve(), seed, index)
    setup = draw_liars(scenario, seed, index, f=f, strategy=strategy)
    again = draw_liars(scenario, seed, index, f=f, strategy=strategy)
    assert setup == again
    names = scenario.names
    if isinstance(f, int):
        assert setup.f == f
    else:
        assert setup.f in ((0, 1, 2) if f is None else f)
    k = len(setup.liars)
    assert (k == 0) == (setup.f == 0) and k <= min(setup.f, len(names))
    assert len(setup.names) == k and setup.names <= set(names)
    culprits = [a.name for a in scenario.agents if a.behaviour.misbehaving]
    for liar, aim in zip(setup.liars, setup.aims, strict=True):
        if strategy not in (None, "mix"):
            assert liar.strategy == strategy
        assert liar.strategy in STRATEGIES
        if aim == "all":
            assert liar.about is None
        elif aim == "excuse":
            assert liar.about == frozenset(culprits[:1]) and culprits[0] != liar.robot
        else:
            assert aim == "frame" and liar.about is not None and len(liar.about) == 1
            assert liar.robot not in liar.about and liar.about <= set(names)
    if strategy is None:
        assert len({x.strategy for x in setup.liars}) <= 1


@pytest.mark.parametrize("claims", ["signed", "unsigned"])
def test_with_at_most_f_liars_no_wrong_verdict_and_some_without_resilience(claims: str) -> None:
    """A small campaign (the first 12 periods of each run, 1 or 2 liars tolerated and lying):
    no verdict of a correct observer contradicts the truth with the resilient consensus; with
    plain eq. (8) the same liars cause wrong verdicts."""
    runs = 10 if claims == "signed" else 6
    result = run_liar_campaign(PLANET, runs, seed=4, jobs=1, f=(1, 2), claims=claims, periods=12)
    assert len(result.runs) == runs
    on = [r.arm("on") for r in result.runs]
    off = [r.arm("off") for r in result.runs]
    honest = [r.arm("honest") for r in result.runs]
    assert all(a is not None and a.wrong == 0 and a.false_alarms == 0 for a in on)
    assert all(a is not None and a.wrong == 0 for a in honest)
    assert sum(a.wrong for a in off if a is not None) > 0
    assert all(1 <= len(r.liars) <= r.f for r in result.runs)
    table = result.table()
    assert "by f and strategy" in table and "cost per period of the consensus" in table


def test_the_campaign_command_with_liars(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "liars"
    args = ["campaign", str(PLANET), "--runs", "1", "--jobs", "1", "--liars", "1"]
    code = main([*args, "--strategy", "always-1", "--seed", "2", "--periods", "20", "-o", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "liar campaign planet: 1 runs" in text and "| 1 | f = 1 | 1.00 |" in text
    for name in ("liar_campaign.json", "liar_campaign.txt", "liar_campaign.png"):
        assert (out / name).stat().st_size > 0
    assert (out / "liar_campaign.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--strategy", "lie"], "--strategy must be one of flip"),
        (["--claims", "maybe"], "--claims must be one of signed, unsigned, off"),
        (["--liars", "two"], "--liars takes a number of robots, not 'two'"),
        (["--f", "-1"], "--f must be from 0 to 64"),
        (["--f", "1;2"], "--f takes a number of liars or several separated by commas"),
        (["--periods", "0"], "--periods must be from 1 to"),
    ],
)
def test_bad_liar_options_are_refused_before_any_run(
    extra: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["campaign", str(PLANET), "--runs", "1", *extra])
    err = capsys.readouterr().err
    assert code == 2 and message in err, err


def test_only_an_equivocator_is_excluded_by_correct_robots() -> None:
    """A liar that signs one lie for everyone is never proven to equivocate by a correct robot
    (its own protocol sees its lies come back, and is not counted); one that tells different
    neighbours different things is, and correct robots exclude it."""
    consistent = run_liar_campaign(
        PLANET, 2, seed=4, jobs=1, liars=1, f=1, strategy="flip", periods=8
    )
    assert all((r.arm("on") or pytest.fail()).alarms == 0 for r in consistent.runs)
    assert all((r.arm("on") or pytest.fail()).excluded == 0 for r in consistent.runs)
    twofaced = run_liar_campaign(
        PLANET, 2, seed=4, jobs=1, liars=1, f=1, strategy="equivocate", periods=8
    )
    arms = [r.arm("on") for r in twofaced.runs]
    assert all(a is not None and a.wrong == 0 for a in arms)
    assert sum(a.excluded for a in arms if a is not None) > 0
    assert sum(a.alarms for a in arms if a is not None) > 0


def test_an_edited_ruleset_is_compiled_again(tmp_path: Path) -> None:
    from rulec.sim import liar_campaign

    source = (ROOT / "rulesets" / "example1.rules").read_text(encoding="utf-8")
    path = tmp_path / "e.rules"
    path.write_text(source, encoding="utf-8")
    first, _ = liar_campaign._load(path)
    path.write_text(source.replace("accuracy ", "accuracy 2 * ", 1), encoding="utf-8")
    second, _ = liar_campaign._load(path)
    assert first is not second and first.accuracy != second.accuracy
