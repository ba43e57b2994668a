"""Liars in simulated runs: with `[resilience] f = 1` a liar can neither frame a cooperative robot
nor excuse a misbehaving one (the shipped scenarios), while plain eq. (8) is fooled; random liar
plans never make a cooperative robot `misbehaving`; without the tables nothing changes, and with
f = 0 the signed claims give eq. (8)'s verdicts."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec.runtime.faults import FaultPlan
from rulec.sim.expect import check_expectations
from rulec.sim.liar_table import Resilience
from rulec.sim.liars import STRATEGIES, Liar, LiarPlan
from rulec.sim.run import Options, simulate
from rulec.sim.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
FRAMES = SCENARIOS / "planet_liar_frames.toml"
EXCUSES = SCENARIOS / "planet_liar_excuses.toml"
LEAN = Options(keep_predictions=False, record_bounds=False, log=False)


def run(path: Path, claims: str | None = None, **changes: object) -> tuple[Scenario, object]:
    scenario, model = load_scenario(path)
    if claims is not None:
        r = scenario.resilience or Resilience()
        changes["resilience"] = Resilience(r.f, claims, r.keys)
    scenario = dataclasses.replace(scenario, **changes)  # type: ignore[arg-type]
    return scenario, simulate(scenario, model, LEAN)


def reputation(result: object, observer: str, target: str) -> str:
    return result.reputation(observer, target)[0]  # type: ignore[attr-defined]


def test_a_liar_cannot_frame_a_cooperative_robot_with_resilience() -> None:
    scenario, result = run(FRAMES, duration=14.0)
    assert check_expectations(scenario.expect, result) == []  # type: ignore[arg-type]
    assert all(reputation(result, o, "A1") == "cooperative" for o in ("A2", "A3", "A4"))
    # A4 does not see A1's FRONT, nor its flanks and the ring ahead; A2 and A3 (f + 1 correct
    # observers) sign them empty, the liar alone signs them occupied: A4 accepts them empty
    front = result.region_names.index("FRONT")  # type: ignore[attr-defined]
    trace = result.monitors[("A4", "A1")]  # type: ignore[attr-defined]
    lying = slice(5, 7)
    assert not trace.own_exact[lying, front].any()
    assert trace.known[lying].all() and not trace.agreed[lying, front].any()
    # the attack, without resilience: A4, which does not see A1's FRONT, is fooled
    scenario, plain = run(FRAMES, "off", duration=14.0)
    assert reputation(plain, "A4", "A1") == "misbehaving"
    assert plain.monitors[("A4", "A1")].agreed[5, front]  # type: ignore[attr-defined]
    assert check_expectations(scenario.expect, plain)  # type: ignore[arg-type]
    # the liar lied in both runs, from 10 s (period 5)
    for r in (result, plain):
        records = r.resilience  # type: ignore[attr-defined]
        assert [rec.liars for rec in records[:6]] == [()] * 5 + [("A5",)]
        assert all(rec.sent["lies"] > 0 for rec in records[5:])


def test_a_liar_and_the_culprit_cannot_excuse_it_with_resilience() -> None:
    scenario, result = run(EXCUSES, duration=14.0)
    assert check_expectations(scenario.expect, result) == []  # type: ignore[arg-type]
    assert reputation(result, "A4", "A1") == "misbehaving"
    # unsigned reports too: the target is never counted about itself
    scenario, unsigned = run(EXCUSES, "unsigned", duration=14.0)
    assert check_expectations(scenario.expect, unsigned) == []  # type: ignore[arg-type]
    scenario, plain = run(EXCUSES, "off", duration=14.0)
    assert reputation(plain, "A4", "A1") != "misbehaving"  # excused without resilience
    assert reputation(plain, "A2", "A1") == "misbehaving"  # A2 sees A1's regions itself
    assert check_expectations(scenario.expect, plain) == ["A4 did not flag A1"]  # type: ignore[arg-type]
    from rulec.report.html import render_html

    page = render_html(result, dict.fromkeys(("trajectories", "monitors", "consensus"), b""))  # type: ignore[arg-type]
    section = page[page.index("<h2>Liars and alarms</h2>") :].split("</section>")[0]
    assert "signed claims, f = 1" in section
    assert "<tr><td>A1</td><td>2 from period 5 (10 s)</td></tr>" in section
    assert "<tr><td>A5</td><td>2 from period 5 (10 s)</td></tr>" in section


def test_the_cli_reruns_a_scenario_without_resilience(tmp_path: Path) -> None:
    import subprocess
    import sys

    out = tmp_path / "out"
    text = FRAMES.read_text(encoding="utf-8").replace("duration = 30.0", "duration = 12.0")
    short = tmp_path / FRAMES.name
    short.write_text(text.replace("../rulesets/", (ROOT / "rulesets").as_posix() + "/"))
    command = ["simulate", str(short), "--out", str(out), "--resilience", "off"]
    done = subprocess.run(
        [sys.executable, "-m", "rulec", *command],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert done.returncode == 1, done.stderr
    assert "A1 flagged misbehaving from period 5 (10 s) by A4" in done.stdout
    assert "resilience: plain eq. (8), f = 1; liars: A5" in done.stdout
    written = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    assert written["resilience"]["claims"] == "off" and written["resilience"]["liars"] == ["A5"]
    first = json.loads((out / "log.jsonl").read_text(encoding="utf-8").splitlines()[5])
    assert first["resilience"]["liars"] == ["A5"] and first["resilience"]["lies"] > 0


# --- random liar plans -------------------------------------------------------------------------

NAMES = ("A1", "A2", "A3", "A4", "A5")


@st.composite
def plans(draw: st.DrawFn) -> tuple[str, LiarPlan, FaultPlan | None]:
    """One liar besides the targets (f = 1), maybe a robot lying about itself, maybe losses and
    delays."""
    liar = draw(st.sampled_from(NAMES))
    about = draw(st.sets(st.sampled_from(NAMES), min_size=1, max_size=3) | st.none())
    start = draw(st.sampled_from([0.0, 2.0]))
    chosen = [Liar(liar, draw(st.sampled_from(STRATEGIES)), start, about=_frozen(about))]
    itself = draw(st.sampled_from((None, *NAMES)))
    if itself is not None and itself != liar:
        kind = draw(st.sampled_from(("always-0", "always-1", "false-coverage", "flip")))
        chosen.append(Liar(itself, kind, about=frozenset({itself})))
    lossy = draw(st.booleans())  # then the protocol re-sends what it holds in every round
    faults = FaultPlan(draw(st.integers(0, 99)), 0.3, (0, 1), period=2.0) if lossy else None
    return draw(st.sampled_from(("signed", "unsigned"))), LiarPlan(tuple(chosen), 2.0), faults


def _frozen(about: set[str] | None) -> frozenset[str] | None:
    return None if about is None else frozenset(about)


@settings(
    max_examples=10, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(plans())
def test_liars_never_make_a_cooperative_robot_misbehaving(
    case: tuple[str, LiarPlan, FaultPlan | None],
) -> None:
    """The oracle is the scenario itself: every robot flies by the rules, so no correct observer
    may ever judge one `misbehaving`, whatever one liar (and robots about themselves) say."""
    claims, plan, faults = case
    _, result = run(FRAMES, claims, liars=plan, duration=8.0, faults=faults)
    liars = {x.robot for x in plan.liars if x.about != frozenset({x.robot})}
    for (observer, target), trace in result.monitors.items():  # type: ignore[attr-defined]
        if observer in liars:
            continue  # a liar's own monitor is honest, but nothing is asked of it
        assert "misbehaving" not in trace.verdicts, (observer, target, plan)


# --- nothing changes without liars ---------------------------------------------------------------

SHIPPED = sorted(p for p in SCENARIOS.glob("*.toml") if "liar" not in p.name)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_signed_claims_with_f_zero_give_eq_8s_verdicts(path: Path) -> None:
    scenario, model = load_scenario(path)
    short = dataclasses.replace(scenario, duration=min(scenario.duration, 20.0))
    plain = simulate(short, model, LEAN)
    signed = simulate(dataclasses.replace(short, resilience=Resilience(0, "signed")), model, LEAN)
    assert signed.resilience is not None and plain.resilience is None
    for pair, trace in plain.monitors.items():
        assert signed.monitors[pair].verdicts == trace.verdicts, pair
    assert signed.consensus == plain.consensus
    assert all(not rec.alarms and not rec.refused for rec in signed.resilience)


@pytest.mark.parametrize("name", ["planet_a2_fast_lossy.toml", "example1_relay.toml"])
def test_without_the_tables_the_outputs_are_those_of_eq_8(name: str) -> None:
    """With no `[resilience]` nor `[liars]`, verdicts.json and log.jsonl hold nothing of them, and
    equal those of `claims = "off"` without its `resilience` entries (eq. (8)
    through the liars' wiring is eq. (8))."""
    from rulec.report.json_outputs import log_text, verdicts_text

    scenario, model = load_scenario(SCENARIOS / name)
    short = dataclasses.replace(scenario, duration=min(scenario.duration, 16.0))
    texts = []
    for s in (short, dataclasses.replace(short, resilience=Resilience(0, "off"))):
        result = simulate(s, model)
        verdicts = json.loads(verdicts_text(result))
        log = [json.loads(line) for line in log_text(result).splitlines()]
        if s is short:
            assert "resilience" not in verdicts and all("resilience" not in r for r in log)
            from rulec.report.html import render_html

            page = render_html(
                result, dict.fromkeys(("trajectories", "monitors", "consensus"), b"")
            )
            assert "Liars and alarms" not in page
        verdicts.pop("resilience", None)
        for r in log:
            r.pop("resilience", None)
        texts.append((verdicts, log))
    assert texts[0] == texts[1]


def test_an_exclusion_lasts_for_the_run() -> None:
    """A5 equivocates about A1 in period 5 only: the robots that caught it still exclude it in
    the periods after (the run keeps one resilient protocol)."""
    plan = LiarPlan((Liar("A5", "equivocate", 10.0, 12.0, frozenset({"A1"})),), 2.0)
    _, result = run(FRAMES, liars=plan, duration=16.0)
    records = result.resilience  # type: ignore[attr-defined]
    assert [rec.liars for rec in records[4:7]] == [(), ("A5",), ()]
    caught = {r for r, s in records[5].excluded.items() if "A5" in s and r != "A5"}
    assert caught, records[5]
    for rec in records[6:]:
        assert all("A5" in rec.excluded.get(r, ()) for r in caught), rec.period
    assert any(a[0] == "equivocation" for a in records[5].alarms)
