"""The check's time limit: what it could not finish is solver-unknown, never a proof, never "ok"
silently (CheckOptions.time_limit, `rulec check --timeout`)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

import rulec
from rulec.checker import check_model
from rulec.checker.context import CheckOptions
from rulec.checker.rules import rule_pairs
from rulec.cli import main
from rulec.diagnostics import Diagnostic
from rulec.model import Model
from rulec.pipeline import front_end_text

PROOFS = {"property-proved", "dead-rule", "unreachable-mode", "redundant", "conflict"}


def ruleset(modes: int = 6, visibility: str = "visibility { sensor range 250 fov 120 deg }") -> str:
    """A ruleset that needs many queries: a chain of modes, two rules out of each, a property,
    and a region (B) that only a search of the sensor's headings shows to be unmonitorable."""
    lines = [
        "ruleset many",
        "param d = 100",
        "period 1.0",
        "accuracy 2.0",
        "state x, y",
        "input u in {0, 1}",
        "pose x, y heading 0",
        "dynamics {",
        "  der x = u",
        "  der y = 0",
        "}",
        "region A = sector(range 0 .. d, bearing 0 .. 90)",
        "region B = sector(range d .. 2 * d, bearing 45 .. 200)",
        "region C = box(ahead 0 .. 50, left -20 .. 20)",
        "event near = A or C",
        "event far = B and not A",
        "event fast = x > 10",
        visibility,
    ]
    names = [f"M{i}" for i in range(modes)]
    lines += [
        f"mode {m}{' initial' if i == 0 else ''} {{ u = {i % 2} }}" for i, m in enumerate(names)
    ]
    for i, m in enumerate(names):
        lines.append(f"rule {m} -> {names[(i + 1) % modes]} when near and not fast")
        lines.append(f"rule {m} -> {names[(i + 2) % modes]} when far and fast")
    lines.append(f"property p: always (near implies not in {names[-1]})")
    return "\n".join(lines) + "\n"


def model_of(text: str) -> Model:
    return front_end_text(text, "many.rules").require_model()


def timed(model: Model, options: CheckOptions) -> tuple[list[Diagnostic], float]:
    start = time.perf_counter()
    found = check_model(model, options)
    return found, time.perf_counter() - start


def test_without_a_limit_the_ruleset_is_decided() -> None:
    found, spent = timed(model_of(ruleset()), CheckOptions(time_limit=None))
    codes = {d.code for d in found}
    print(f"whole check: {spent:.2f} s, {len(found)} findings")
    assert "property-proved" in codes or "property-violated" in codes
    assert "solver-unknown" not in codes
    assert [d.span.line for d in found if d.code == "unmonitorable"] == [13]


def test_a_spent_budget_leaves_every_check_unknown_and_proves_nothing() -> None:
    model = model_of(ruleset())
    found, spent = timed(model, CheckOptions(time_limit=1e-9))
    print(f"check with a spent budget: {spent:.3f} s")
    assert not PROOFS & {d.code for d in found}
    unknown = [d for d in found if d.code == "solver-unknown"]
    assert unknown and all("time limit" in d.message for d in unknown)
    assert all(d.hint is not None and "--timeout" in d.hint for d in unknown)
    places = {d.span for d in unknown}
    first = model.rules[0].span  # the first rule left names the checks of its kind after it
    left = [d.message for d in unknown if d.span == first]
    assert any(f"{len(model.rules) - 1} more checks of its kind" in m for m in left), left
    assert all(p.span in places for p in model.properties)
    assert model.regions["B"].span in places  # its footprint needs a search


def test_a_tiny_budget_on_many_queries_ends_in_solver_unknown() -> None:
    model = model_of(ruleset(modes=12))
    found, spent = timed(model, CheckOptions(time_limit=0.05))
    print(f"check with a 0.05 s budget: {spent:.2f} s")
    codes = [d.code for d in found]
    assert "property-proved" not in codes
    unknown = [d for d in found if d.code == "solver-unknown"]
    assert unknown and all("time limit" in d.message for d in unknown)
    assert any(d.span == model.properties[0].span for d in unknown)


def test_the_api_and_the_command_take_the_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "many.rules"
    path.write_text(ruleset(visibility="visibility { sensor range 500 }"))
    report = rulec.check(path, options=CheckOptions(time_limit=1e-9))
    assert report.ok  # solver-unknown is a warning
    assert any(d.code == "solver-unknown" for d in report.diagnostics)
    assert main(["check", "--timeout", "1e-9", str(path)]) == 0
    out = capsys.readouterr().out
    assert "warning[solver-unknown]" in out and "time limit of 1e-09 s" in out
    assert "property-proved" not in out


@pytest.mark.parametrize("value", ["0", "-3", "nan", "inf", "soon"])
def test_a_bad_timeout_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    path = tmp_path / "many.rules"
    path.write_text(ruleset())
    with pytest.raises(SystemExit) as stop:
        main(["check", "--timeout", value, str(path)])
    assert stop.value.code == 2
    assert "expected a positive number of seconds" in capsys.readouterr().err


def test_a_bad_time_limit_is_refused() -> None:
    with pytest.raises(ValueError, match="positive"):
        CheckOptions(time_limit=0)


def test_a_query_never_outlasts_the_deadline() -> None:
    assert CheckOptions(time_limit=None).started().query_ms() == 2000
    assert CheckOptions(time_limit=100).started().query_ms() == 2000
    near = CheckOptions(time_limit=0.5).started()
    assert 1 <= near.query_ms() <= 502
    assert not near.out_of_time()


def copies(rule: str, n: int) -> str:
    """Example 1 with one of its rules written n times (n - 1 of them redundant)."""
    text = (Path(__file__).parent.parent / "rulesets" / "example1.rules").read_text()
    assert text.count(rule + "\n") == 1
    return text.replace(rule + "\n", (rule + "\n") * n)


def test_thousands_of_rules_end_at_the_deadline_with_few_unknowns() -> None:
    """3,000 copies of one rule: about 4.5 million pairs, all left to the time limit."""
    model = model_of(copies("rule Cruise -> Left when near", 3000))
    found, spent = timed(model, CheckOptions(time_limit=0.5))
    print(f"3,000 rules, 0.5 s budget: {spent:.2f} s, {len(found)} findings")
    codes = [d.code for d in found]
    assert "property-proved" not in codes and "unreachable-mode" not in codes
    unknown = [d for d in found if d.code == "solver-unknown"]
    assert unknown and all("time limit" in d.message for d in unknown)
    assert len(unknown) <= 8, [d.message for d in unknown]  # one per kind of check, not per rule
    assert any(d.span == model.properties[0].span for d in unknown)
    assert len(found) < len(model.rules)  # what was decided in time, and a few unknowns


def test_pairs_of_rules_are_each_checked_once() -> None:
    """The pairs of rules, one at a time, against every pair of the rules written."""
    extra = "rule * -> Cruise when clear\nrule * -> Left when near\nrule Left -> Cruise when near\n"
    model = model_of(copies("rule Cruise -> Left when near", 3) + extra)
    expected = []
    for i, first in enumerate(model.rules):
        for second in model.rules[i + 1 :]:
            modes = [m for m in model.modes if m in first.sources and m in second.sources]
            if modes:
                expected.append((first.index, second.index, modes))
    got = [(a.index, b.index, modes) for a, b, modes in rule_pairs(model)]
    assert sorted(got) == sorted(expected)
    assert len(got) == len(expected) > 10
