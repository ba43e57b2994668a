"""`rulec fmt`: the canonical layout with the comments kept, idempotent, the model unchanged.

The oracles are independent of the formatter: the model of the formatted text is compared with the
original's field by field (spans and line numbers aside), and the comments are read back with the
fuzz harness's own tokenizer (bench/fuzz.py), not with the formatter's scanner.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import random
import stat
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pytest
from conftest import BASE, RULESETS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_fuzz import fuzz

from rulec.cli import main
from rulec.diagnostics import Span
from rulec.pipeline import front_end_text
from rulec.syntax import fmt, printer
from rulec.syntax.fmt import format_text
from rulec.syntax.parser import parse

ROOT = Path(__file__).resolve().parent.parent
CORPUS = sorted((ROOT / "tests" / "data" / "fuzz").glob("*.rules.txt"))


def _plain(value: Any) -> Any:
    """A model (or any part of one) → nested tuples, without spans, file names or source hashes,
    floats by their repr (so that NaN equals NaN)."""
    if isinstance(value, Span):
        return None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = [f.name for f in dataclasses.fields(value)]
        kept = [n for n in fields if n not in ("file", "source_sha256", "_hash")]
        return (type(value).__name__, *((n, _plain(getattr(value, n))) for n in kept))
    if isinstance(value, Mapping):
        return tuple((k, _plain(v)) for k, v in value.items())
    if isinstance(value, tuple | list):
        return tuple(_plain(v) for v in value)
    if isinstance(value, frozenset | set):
        return frozenset(_plain(v) for v in value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) or math.isnan(value) else str(value)
    return value


def _meaning(text: str) -> tuple[Any, Any]:
    """The model, and the kinds of diagnostics (as a set: the analyser may also say something
    about how a number was written, such as `1 m/s ^ u` for `(1 m/s) ^ u`, which the printer
    spells out)."""
    fe = front_end_text(text, "f.rules")
    return _plain(fe.model), {(d.code, d.severity) for d in fe.diagnostics}


def _comments(text: str) -> list[str]:
    """The comments of ``text`` by the fuzz harness's tokenizer, trailing spaces removed."""
    return [t.rstrip() for kind, t in fuzz.tokens(text) if kind == "comment"]


def _assert_formats(text: str) -> str:
    """Format ``text`` (which parses): the guarantees of `rulec fmt`. Returns the result."""
    done = format_text(text, "f.rules")
    assert done.text is not None, done.diagnostics
    assert format_text(done.text, "f.rules").text == done.text, "not idempotent"
    assert _comments(done.text) == _comments(text)
    assert _meaning(done.text) == _meaning(text)
    return done.text


# --- shipped rulesets and the fuzz corpus ---------------------------------------------------------


@pytest.mark.parametrize("path", RULESETS, ids=lambda p: p.name)
def test_shipped_ruleset_is_in_the_canonical_layout(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert _assert_formats(text) == text, f"run `rulec fmt {path.relative_to(ROOT)}`"


def test_the_check_passes_on_the_shipped_rulesets(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fmt", "--check", *map(str, RULESETS)]) == 0
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.name)
def test_fuzz_corpus_round_trip(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    done = format_text(text, "f.rules")
    if done.text is None:
        assert done.diagnostics and all(d.code == "syntax" for d in done.diagnostics)
    else:
        _assert_formats(text)


def test_fuzz_generators_round_trip() -> None:
    """The mutated and generated rulesets of bench/fuzz.py: every one that parses."""
    parsed = 0
    for index in range(80):
        if index % 4 == 3:
            continue  # scenarios
        case = fuzz.make_case(7, index)
        text = case.files[case.entry].decode("utf-8", "replace")
        done = format_text(text, "f.rules")
        if done.text is None:
            assert all(d.code == "syntax" for d in done.diagnostics), done.diagnostics
            continue
        parsed += 1
        _assert_formats(text)
    assert parsed > 25


_SOURCES = [p.read_text(encoding="utf-8") for p in RULESETS] + [BASE]


@st.composite
def _commented(draw: st.DrawFn) -> str:
    """A ruleset with comments put between random tokens: ending a line, or on lines of their
    own."""
    if draw(st.booleans()):
        text = draw(st.sampled_from(_SOURCES))
    else:
        text = fuzz.Generator(random.Random(draw(st.integers(0, 10**6))), "g").ruleset()
    toks = fuzz.tokens(text)
    where = draw(st.lists(st.integers(0, len(toks)), min_size=1, max_size=12))
    out = []
    for i, (_, tok) in enumerate(toks):
        for k in [w for w in where if w == i]:
            own = draw(st.booleans())
            words = draw(st.sampled_from(["x", "a { b", 'say "hi"', "## twice #", "", " -> =="]))
            out.append(f"\n# c{k} {words}\n" if own else f"  # c{k} {words}\n")
        out.append(tok)
    return "".join(out)


@contextlib.contextmanager
def _width(columns: int) -> Iterator[None]:
    """Print with a narrower page, so that many formulas are cut over several lines."""
    saved = printer.WIDTH
    printer.WIDTH = columns
    try:
        yield
    finally:
        printer.WIDTH = saved


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_commented(), st.sampled_from([100, 30]))
def test_comments_anywhere_are_kept(text: str, width: int) -> None:
    tree, diagnostics = parse(text, "f.rules")
    if tree is not None and not diagnostics:  # a comment may have cut a quantity from its unit
        with _width(width):
            _assert_formats(text)


# --- placement ------------------------------------------------------------------------------------

PLACED = """ruleset p   # the header
# own line before param
param a = 1,   b = 2  # both
param c = 3,  # split
  d = 4
period 1.0


accuracy 2.0
state x
input u in {0, 1}
pose x, 0 heading 0
dynamics { der x = u   # rate
}
region near = disc(radius 5)
event e = near
mode M initial {   # opens

  # before the law
  u = 0  # the law
  # at the end of the block

}  # closes
rule M -> M when e and   # first
  not e   # second
visibility { sensor range 9 }
agent A { a = 1, b = 2 }  # about A
# the end
"""

PLACED_OUT = """ruleset p  # the header
# own line before param
param a = 1, b = 2  # both
param c = 3         # split
param d = 4
period 1.0

accuracy 2.0
state x
input u in {0, 1}
pose x, 0 heading 0
dynamics {
  der x = u  # rate
}
region near = disc(radius 5)
event e = near
mode M initial {  # opens
  # before the law
  u = 0  # the law
  # at the end of the block
}  # closes
# first
rule M -> M when e and not e  # second
visibility { sensor range 9 }
agent A {  # about A
  a = 1
  b = 2
}
# the end
"""


def test_comments_and_blank_lines_are_placed_by_position() -> None:
    assert _assert_formats(PLACED) == PLACED_OUT


LONG = """ruleset w
rule A -> B when (a or b   # first
  or c) and not d and (ee and ff and gg implies hh) and iiiiiiiiiiii and jjjjjjjjjjjj and k  # last
property p: always (next(not clear and not give_way and not stand_on) implies (in Goal implies
  next(in Goal)) and (in Fast implies next(in Fast)) and (in Right implies next(in Right)))
"""

LONG_OUT = """ruleset w
rule A -> B when (a or b or c)  # first
    and not d
    and (ee and ff and gg implies hh)
    and iiiiiiiiiiii
    and jjjjjjjjjjjj
    and k  # last
property p: always (next(not clear and not give_way and not stand_on)
    implies (in Goal implies next(in Goal))
        and (in Fast implies next(in Fast))
        and (in Right implies next(in Right)))
"""


def test_long_formulas_are_cut_before_their_operators() -> None:
    assert _assert_formats(LONG) == LONG_OUT
    with _width(30):
        narrow = _assert_formats(LONG)
    assert "\n    and (ee and ff and gg\n        implies hh)\n    and iiiiiiiiiiii\n" in narrow


def test_long_test_blocks_take_three_lines() -> None:
    long = 'test "' + "x" * 90 + '" { mode M expect M }'
    done = format_text(PLACED + long + "  # t\n", "f.rules")
    assert done.text is not None
    assert done.text.endswith('x" {  # t\n  mode M expect M\n}\n')
    _assert_formats(done.text)


def test_a_file_that_does_not_parse_gets_no_text() -> None:
    done = format_text("ruleset r\nparam a = = 1\n", "bad.rules")
    assert done.text is None
    assert [(d.span.line, d.span.column) for d in done.diagnostics if d.span] == [(2, 11)]


def test_a_result_that_would_change_the_ruleset_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """The last check of format_text: a printer that drops a comment is caught."""
    monkeypatch.setattr(fmt, "_place", lambda lines, found: [])
    done = format_text(PLACED, "f.rules")
    assert done.text is None and done.diagnostics[0].code == "format"


# --- the command ----------------------------------------------------------------------------------


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_check_lists_the_files_that_would_change(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    messy = _write(tmp_path / "messy.rules", PLACED)
    clean = _write(tmp_path / "clean.rules", PLACED_OUT)
    assert main(["fmt", "--check", str(messy), str(clean)]) == 1
    out = capsys.readouterr()
    assert out.out == f"would reformat {messy}\n"
    assert "1 would be reformatted, 1 already formatted" in out.err
    assert messy.read_text(encoding="utf-8") == PLACED


def test_fmt_rewrites_in_place_keeping_mode_and_links(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    real = _write(tmp_path / "real.rules", PLACED)
    real.chmod(0o640)
    link = tmp_path / "link.rules"
    link.symlink_to(real)
    assert main(["fmt", str(link)]) == 0
    assert link.is_symlink() and real.read_text(encoding="utf-8") == PLACED_OUT
    assert stat.S_IMODE(real.stat().st_mode) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.rules", "real.rules"]
    assert "reformatted" in capsys.readouterr().err
    mtime = real.stat().st_mtime_ns
    assert main(["fmt", str(real)]) == 0
    assert real.stat().st_mtime_ns == mtime  # already formatted: not written


def test_a_file_that_does_not_parse_is_left_untouched(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = _write(tmp_path / "bad.rules", "ruleset r\nparam a = = 1\n")
    good = _write(tmp_path / "good.rules", PLACED)
    assert main(["fmt", str(bad), str(good)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}:2:11: error[syntax]" in err
    assert bad.read_text(encoding="utf-8") == "ruleset r\nparam a = = 1\n"
    assert good.read_text(encoding="utf-8") == PLACED_OUT  # the others are formatted


def test_a_failed_write_leaves_the_file_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path / "a.rules", PLACED)

    def broken(src: str, dst: str) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken)
    assert main(["fmt", str(path)]) == 2
    assert "cannot write it: No space left on device" in capsys.readouterr().err
    assert path.read_text(encoding="utf-8") == PLACED
    assert [p.name for p in tmp_path.iterdir()] == ["a.rules"]  # no temporary file left


def test_bad_files_and_standard_input(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["fmt", str(tmp_path / "none.rules"), str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "none.rules: no such file" in err and "is a folder" in err
    latin = tmp_path / "latin.rules"
    latin.write_bytes(b"ruleset r # caf\xe9\n")
    assert main(["fmt", str(latin)]) == 1
    assert "latin.rules:1:16: error[syntax]: file is not UTF-8" in capsys.readouterr().err
    monkeypatch.setattr(sys, "stdin", _Stdin(PLACED.encode()))
    assert main(["fmt", "-"]) == 0
    assert capsys.readouterr().out == PLACED_OUT


class _Stdin:
    def __init__(self, data: bytes) -> None:
        self.buffer = _Bytes(data)


class _Bytes:
    def __init__(self, data: bytes) -> None:
        self.data = data

    def read(self) -> bytes:
        return self.data
