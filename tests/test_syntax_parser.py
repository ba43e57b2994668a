"""The parser: shipped rulesets, hostile input, fuzzing, and the print → parse round trip."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import BASE, RULESETS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec.diagnostics import render_all
from rulec.pipeline import front_end, front_end_text
from rulec.syntax.parser import MAX_BYTES, decode, parse
from rulec.syntax.printer import print_ruleset


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.name)
def test_shipped_ruleset_is_clean(path: Path) -> None:
    fe = front_end(path)
    assert fe.ok, render_all(fe.diagnostics, fe.sources)
    assert fe.diagnostics == ()


def _section5_example(doc: Path) -> str:
    text = doc.read_text(encoding="utf-8")
    return text.split("## 5. Example")[1].split("```")[1].removeprefix("\n")


def test_example1_is_exactly_the_reference_example() -> None:
    repo = Path(__file__).resolve().parent.parent
    shipped = (repo / "rulesets" / "example1.rules").read_text(encoding="utf-8")
    assert shipped == _section5_example(repo / "docs" / "LANGUAGE.md")


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.name)
def test_print_parse_round_trip(path: Path) -> None:
    tree, diags = parse(path.read_text(encoding="utf-8"), str(path))
    assert tree is not None and not diags
    printed = print_ruleset(tree)
    again, diags = parse(printed, str(path))
    assert not diags, render_all(diags, {str(path): printed})
    assert again == tree
    assert print_ruleset(again) == printed


def test_example1_model_matches_the_paper() -> None:
    m = front_end(Path(__file__).resolve().parent.parent / "rulesets" / "example1.rules").model
    assert m is not None
    assert m.mode_names == ("Cruise", "Left", "Right")
    assert m.initial_mode == "Cruise"
    assert len(m.regions) == 8
    assert [(r.sources, r.target) for r in m.rules] == [
        (("Cruise",), "Left"),
        (("Left",), "Right"),
        (("Right",), "Cruise"),
        (("Right",), "Left"),
    ]
    assert m.values()["dtheta"] == pytest.approx(0.5235987755982988)


HOSTILE = {
    "empty": "",
    "blank": " \n\t\n",
    "only a comment": "# nothing here\n",
    "nul bytes": "\x00\x00ruleset",
    "unterminated string": 'ruleset x "never closed\nparam a = 1\n',
    "deep parentheses": "ruleset x\nparam a = " + "(" * 5000 + "1" + ")" * 5000 + "\n",
    "deep braces": "ruleset x\n" + "{" * 5000,
    "long chain": "ruleset x\nparam a = " + " + ".join(["1"] * 3000) + "\n",
    "long not chain": "ruleset x\nevent e = " + "not " * 3000 + "true\n",
    "huge line": "ruleset x\nparam a = " + "9" * 200_000 + "\n",
    "many errors": "ruleset x\n" + "param = \n" * 500,
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_text_gives_diagnostics_not_exceptions(name: str) -> None:
    fe = front_end_text(HOSTILE[name], "h.rules")
    assert not fe.ok
    assert all(d.span is not None and d.span.line >= 1 for d in fe.diagnostics)
    render_all(fe.diagnostics, fe.sources)


def test_binary_and_oversized_files_are_refused_with_a_position() -> None:
    text, diag = decode(b"ruleset x\nparam a = 1\n\xff\xfe", "b.rules")
    assert text is None and diag is not None
    assert (diag.span.line, diag.span.column) == (3, 1) if diag.span else False
    assert "not UTF-8" in diag.message
    text, diag = decode(b" " * (MAX_BYTES + 1), "big.rules")
    assert text is None and diag is not None and "limited" in diag.message


def test_unreadable_path_is_an_io_diagnostic(tmp_path: Path) -> None:
    fe = front_end(tmp_path / "missing.rules")
    assert not fe.ok
    assert [d.code for d in fe.diagnostics] == ["io"]


def _tokens(text: str) -> list[str]:
    return text.replace("\n", " \n ").split(" ")


MUTATIONS = st.sampled_from(["delete", "duplicate", "swap", "bytes", "truncate"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    source=st.sampled_from([p.read_text(encoding="utf-8") for p in RULESETS] + [BASE]),
    kind=MUTATIONS,
    where=st.floats(0, 1),
    other=st.floats(0, 1),
    junk=st.binary(min_size=1, max_size=8),
)
def test_mutated_rulesets_never_raise(
    source: str, kind: str, where: float, other: float, junk: bytes
) -> None:
    toks = _tokens(source)
    i, j = int(where * (len(toks) - 1)), int(other * (len(toks) - 1))
    if kind == "delete":
        del toks[i]
    elif kind == "duplicate":
        toks.insert(i, toks[i])
    elif kind == "swap":
        toks[i], toks[j] = toks[j], toks[i]
    elif kind == "truncate":
        toks = toks[:i]
    mutated = " ".join(toks).replace(" \n ", "\n").encode("utf-8")
    if kind == "bytes":
        cut = int(where * len(mutated))
        mutated = mutated[:cut] + junk + mutated[cut:]
    text, problem = decode(mutated, "m.rules")
    if text is None:
        assert problem is not None and problem.span is not None
        return
    fe = front_end_text(text, "m.rules")
    for d in fe.diagnostics:
        assert d.code and d.message and d.span is not None
        assert 1 <= d.span.line <= max(1, text.count("\n") + 1)
    render_all(fe.diagnostics, fe.sources)
