"""The fuzz harness (bench/fuzz.py): a fixed-seed run of a few hundred inputs, and the harness.

The run is split by kind of input, so that a crash in one stage does not hide the others; a failure
names each failing input and how to replay it (``python bench/fuzz.py --only I``).
"""

from __future__ import annotations

import importlib.util
import math
import random
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parent.parent


def _load_fuzz() -> Any:
    spec = importlib.util.spec_from_file_location("rulec_bench_fuzz", ROOT / "bench" / "fuzz.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


fuzz = _load_fuzz()

SEED = 0
INPUTS = 200  # 100 mutated, 50 generated, 50 scenarios: about 20 s in all
KINDS = {"mutated": (0, 1), "generated": (2,), "scenario": (3,)}


@pytest.mark.parametrize("kind", list(KINDS))
def test_fixed_seed_run_has_no_internal_error_and_no_hang(kind: str) -> None:
    indices = [i for i in range(INPUTS) if i % 4 in KINDS[kind]]
    summary = fuzz.run(0, SEED, timeout=30.0, only=indices, pictures=False)
    assert len(summary.outcomes) == len(indices)
    failures = [
        f"input {o.case.index} ({o.case.origin}): {o.status}: {o.detail} "
        f"[replay: python bench/fuzz.py --seed {SEED} --only {o.case.index}]"
        for o in summary.failures
    ]
    assert not failures, f"{summary.line()}\n" + "\n".join(failures)
    assert summary.count("clean") > 0  # some inputs reach the last stage


CORPUS = ROOT / "tests" / "data" / "fuzz"


def _corpus() -> dict[str, bytes]:
    """The saved inputs (rulesets stored as ``NAME.rules.txt``, so that pytest does not collect
    them), by the name the scenarios use."""
    return {p.name.removesuffix(".txt"): p.read_bytes() for p in CORPUS.iterdir() if p.is_file()}


@pytest.mark.parametrize("entry", sorted(n for n in _corpus() if n != "base.rules"), ids=str)
def test_saved_input_gets_an_answer(
    entry: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Inputs that once crashed, hung or printed a warning: now a diagnostic or a clean run."""
    monkeypatch.setenv("RULEC_CACHE", str(tmp_path / "cache"))
    case = fuzz.Case(0, "saved", entry, _corpus(), entry)
    outcome = fuzz.run_case(case, 10.0, tmp_path)
    assert outcome.status in ("diagnostic", "clean"), outcome.detail
    assert not outcome.warnings


def test_inputs_depend_on_seed_and_index_only() -> None:
    a, b = fuzz.make_case(3, 17), fuzz.make_case(3, 17)
    assert (a.origin, a.files) == (b.origin, b.files)
    others = {fuzz.make_case(s, 17).files[fuzz.make_case(s, 17).entry] for s in range(4, 12)}
    assert len(others) > 1


@pytest.mark.parametrize("path", fuzz.corpus_rules(), ids=lambda p: p.name)
def test_tokens_rebuild_the_text(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    toks = fuzz.tokens(text)
    assert "".join(t for _, t in toks) == text
    assert sum(1 for k, _ in toks if k == "name" and _ == "ruleset") >= 1


def test_generated_rulesets_parse() -> None:
    """The generator writes only what the grammar accepts (edge numbers may still be refused)."""
    from rulec.pipeline import front_end_text

    codes: set[str] = set()
    for seed in range(60):
        text = fuzz.Generator(random.Random(seed), f"g{seed}").ruleset()
        fe = front_end_text(text)
        assert not any(d.code == "syntax" for d in fe.diagnostics), (text, fe.diagnostics)
        codes |= {d.code for d in fe.diagnostics}
    assert "syntax" not in codes


_scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True),
    st.text(max_size=12),
)
_values = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=8,
)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_same, a, b))
    return type(a) is type(b) and a == b


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.text(max_size=8), _values, max_size=5))
def test_toml_writer_round_trips_through_tomllib(data: dict[str, Any]) -> None:
    assert _same(tomllib.loads(fuzz.to_toml(data)), data)


def _case(text: str, tmp: str = "input.rules") -> Any:
    return fuzz.Case(0, "mutated", "by hand", {tmp: text.encode()}, tmp)


def test_outcomes_are_classified(
    tmp_path: Path, base_source: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("RULEC_CACHE", str(tmp_path / "cache"))
    assert fuzz.run_case(_case(base_source), 30.0, tmp_path).status == "clean"
    assert fuzz.run_case(_case(base_source + "rule Idle ->"), 30.0, tmp_path).status == "diagnostic"

    import rulec.checker

    def broken(*args: object, **kwargs: object) -> object:
        raise KeyError("boom")

    monkeypatch.setattr(rulec.checker, "check_model", broken)
    crash = fuzz.run_case(_case(base_source), 30.0, tmp_path)
    assert crash.status == "internal" and "KeyError" in crash.detail and "boom" in crash.detail

    def spin(*args: object, **kwargs: object) -> object:
        while True:
            time.sleep(0.01)

    monkeypatch.setattr(rulec.checker, "check_model", spin)
    began = time.perf_counter()
    hang = fuzz.run_case(_case(base_source), 0.3, tmp_path)
    assert hang.status == "hang" and time.perf_counter() - began < 10


def test_a_monitor_that_contradicts_itself_is_an_internal_error(
    tmp_path: Path, base_source: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``step`` must be one of the exact ``successors``: make it lie, and the harness says so."""
    monkeypatch.setenv("RULEC_CACHE", str(tmp_path / "cache"))
    import rulec

    real = rulec.load_monitor

    def lying(path: Any) -> Any:
        m = real(path)
        monkeypatch.setattr(m, "step", lambda *args, **kwargs: "Nowhere")
        return m

    monkeypatch.setattr(rulec, "load_monitor", lying)
    outcome = fuzz.run_case(_case(base_source), 30.0, tmp_path)
    assert outcome.status == "internal" and "Nowhere" in outcome.detail


def test_failing_inputs_are_saved(tmp_path: Path) -> None:
    case = fuzz.Case(
        5, "scenario", "by hand", {"a.toml": b"x = 1", "r.rules": b"ruleset r"}, "a.toml"
    )
    folder = fuzz.save_case(fuzz.Outcome(case, "internal", 1.5, "ValueError: no"), tmp_path)
    assert (folder / "a.toml").read_bytes() == b"x = 1" and (folder / "r.rules").is_file()
    assert "ValueError: no" in (folder / "outcome.txt").read_text(encoding="utf-8")


def test_findings_are_replayed_against_the_interpreter() -> None:
    """A conflict the checker did not report, or a live rule it called dead, is caught; the
    checker's true findings pass."""
    from rulec.checker import check_model
    from rulec.diagnostics import Diagnostic
    from rulec.pipeline import load

    data = ROOT / "tests" / "data" / "check"
    conflicting = load(data / "conflict.bad.rules")
    with pytest.raises(fuzz.Internal, match="no conflict found"):
        fuzz.replay_findings(conflicting, [], random.Random(0))

    dead = load(data / "dead-rule.bad.rules")
    findings = check_model(dead)
    assert any(d.code == "dead-rule" for d in findings)
    fuzz.replay_findings(dead, findings, random.Random(0))  # really dead: nothing raised
    alive = next(r for r in dead.rules if r.target == "Stop")
    wrong = [Diagnostic("dead-rule", "warning", "claimed dead", alive.guard_span)]
    with pytest.raises(fuzz.Internal, match="found dead"):
        fuzz.replay_findings(dead, wrong, random.Random(0))
