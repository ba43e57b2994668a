"""Highlighting: the Pygments lexer and the VS Code (TextMate) grammar against the parser's lexer.

The oracle is the parser itself: its reserved words are read from the loaded grammar's terminals,
and on every ruleset that lark can tokenise the highlighters must cut the text into the same
tokens, of the same kind, as lark does. The TextMate grammar is run by a small engine of its
matching rule (at each position the leftmost match of the patterns, the first pattern on a tie,
line by line), with Python's `re`; every regex of the grammar is in the common subset of `re` and
Oniguruma (no possessive quantifiers, no `\\h`, no `\\G`), which the test checks too.
"""

from __future__ import annotations

import importlib
import json
import random
import re
import tomllib
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import lark
import pytest
from conftest import RULESETS
from hypothesis import given, settings
from hypothesis import strategies as st
from pygments.token import Error, Keyword, Name, Number, Operator, Punctuation, String, Token
from test_fuzz import fuzz

import rulec
from rulec.syntax import highlight, vscode
from rulec.syntax.highlight import RulecLexer
from rulec.syntax.parser import KEYWORDS, _parser
from rulec.units import UNITS

ROOT = Path(__file__).resolve().parent.parent
VSCODE = ROOT / "editors" / "vscode"
FILES = [
    *RULESETS,
    *sorted((ROOT / "tests" / "data" / "fuzz").glob("*.rules.txt")),
    *sorted((ROOT / "tests" / "data").rglob("*.rules")),
]
GRAMMAR = json.loads((VSCODE / "syntaxes" / "rulec.tmLanguage.json").read_text(encoding="utf-8"))
KEYWORD_SCOPES = ("keyword.control.", "storage.type.declaration.", "constant.language.")


def _reserved() -> set[str]:
    """The words the parser reserves: the grammar's string terminals that look like names."""
    return {
        t.pattern.value
        for t in _parser().terminals
        if isinstance(t.pattern, lark.lexer.PatternStr) and t.pattern.value.isidentifier()
    }


# --- one source of truth --------------------------------------------------------------------------


def test_the_keyword_list_is_the_grammars() -> None:
    assert _reserved() == set(KEYWORDS)


def test_the_units_are_the_grammars() -> None:
    quantity = next(t for t in _parser().terminals if t.name == "QUANTITY").pattern.value
    units = re.search(r"\[ (?:\t|\\t)\]\*\((.*?)\)\(\?!", quantity)
    assert units is not None
    assert {u.replace("\\/", "/") for u in units.group(1).split("|")} == set(UNITS)


def test_the_committed_extension_is_the_written_one() -> None:
    for name, text in vscode.files().items():
        committed = (VSCODE / name).read_text(encoding="utf-8")
        assert committed == text, f"run `python -m rulec.syntax.vscode editors/vscode` ({name})"


def test_the_package_holds_the_extension(tmp_path: Path) -> None:
    out = tmp_path / "rulec.vsix"
    assert vscode.main([str(tmp_path / "ext"), "--vsix", str(out)]) == 0
    with zipfile.ZipFile(out) as z:
        assert z.testzip() is None
        names = set(z.namelist())
        assert names == {"extension.vsixmanifest", "[Content_Types].xml"} | {
            f"extension/{n}" for n in vscode.files()
        }
        for name, text in vscode.files().items():
            assert z.read(f"extension/{name}").decode() == text
            assert (tmp_path / "ext" / name).read_text(encoding="utf-8") == text
        manifest = ElementTree.fromstring(z.read("extension.vsixmanifest"))
        types = ElementTree.fromstring(z.read("[Content_Types].xml"))
    ns = {"v": "http://schemas.microsoft.com/developer/vsx-schema/2011"}
    identity = manifest.find("v:Metadata/v:Identity", ns)
    package = json.loads((VSCODE / "package.json").read_text(encoding="utf-8"))
    assert identity is not None and identity.attrib["Id"] == package["name"]
    assert identity.attrib["Version"] == package["version"] == rulec.__version__
    assert identity.attrib["Publisher"] == package["publisher"]
    asset = manifest.find("v:Assets/v:Asset", ns)
    assert asset is not None and asset.attrib["Path"] == "extension/package.json"
    assert {t.attrib["Extension"] for t in types} == {".json", ".vsixmanifest"}
    again = tmp_path / "again.vsix"
    vscode.write_vsix(again)
    assert again.read_bytes() == out.read_bytes()


def test_the_extension_declares_the_language_and_its_grammar() -> None:
    package = json.loads((VSCODE / "package.json").read_text(encoding="utf-8"))
    (language,) = package["contributes"]["languages"]
    (grammar,) = package["contributes"]["grammars"]
    assert language["id"] == grammar["language"] == "rulec"
    assert language["extensions"] == [".rules"]
    assert grammar["scopeName"] == GRAMMAR["scopeName"] == "source.rulec"
    assert (VSCODE / grammar["path"]).resolve() == VSCODE / "syntaxes" / "rulec.tmLanguage.json"
    config = json.loads((VSCODE / language["configuration"]).read_text(encoding="utf-8"))
    assert config["comments"] == {"lineComment": "#"}
    assert ["{", "}"] in config["brackets"] and ["(", ")"] in config["brackets"]
    for key in ("increaseIndentPattern", "decreaseIndentPattern"):
        re.compile(config["indentationRules"][key])
    assert re.search(config["indentationRules"]["increaseIndentPattern"], "mode M initial {  # a")
    assert not re.search(config["indentationRules"]["increaseIndentPattern"], "mode M { u = 0 }")


def test_the_lexer_is_registered_with_pygments() -> None:
    """By the entry point of pyproject.toml, which names this class; pygments is a dependency."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    target = project["entry-points"]["pygments.lexers"]["rulec"]
    module, name = target.split(":")
    assert getattr(importlib.import_module(module), name) is RulecLexer
    assert any(d.startswith("pygments") for d in project["dependencies"])
    assert RulecLexer.filenames == ["*.rules"] and "rulec" in RulecLexer.aliases


# --- reserved words -------------------------------------------------------------------------------


@pytest.mark.parametrize("word", sorted(_reserved()))
def test_every_reserved_word_is_a_keyword(word: str) -> None:
    assert _pygments(word) == [(0, len(word), "keyword")]
    (token,) = [t for t in _textmate(word) if t[2]]
    assert token[:2] == (0, len(word)) and token[2].startswith(KEYWORD_SCOPES), token
    # and nothing longer that starts with it
    assert _pygments(word + "_x") == [(0, len(word) + 2, "name")]
    assert [t[2] for t in _textmate(word + "_x")] == ["variable.other.rulec"]


def test_every_regex_is_in_the_common_subset_of_re_and_oniguruma() -> None:
    for name, rule in GRAMMAR["repository"].items():
        pattern = rule["match"]
        re.compile(pattern)
        assert not re.search(r"\\[hHGAzZK]|[*+?}]\+|\(\?[<]?[a-zA-Z]", pattern), name
    assert [p["include"] for p in GRAMMAR["patterns"]][-1] == "#invalid"


# --- the parser's tokens --------------------------------------------------------------------------


def _kind(token_type: Any) -> str:
    if token_type in Keyword.Type:
        return "unit"
    if token_type in Keyword:
        return "keyword"
    if token_type in Name:
        return "name"
    if token_type in Number:
        return "number"
    if token_type in String:
        return "string"
    if token_type in Operator or token_type in Punctuation:
        return "symbol"
    if token_type in Error:
        return "error"
    return "space" if token_type in Token.Text or token_type in Token.Comment else "other"


def _merge_quantities(tokens: list[tuple[int, int, str]]) -> list[tuple[int, int, str]]:
    """A number, the blanks after it and its unit → one token, as the parser's QUANTITY."""
    out: list[tuple[int, int, str]] = []
    for t in tokens:
        if t[2] == "unit" and out and out[-1][2] == "number":
            out[-1] = (out[-1][0], t[1], "quantity")
        else:
            out.append(t)
    return out


def _pygments(text: str) -> list[tuple[int, int, str]]:
    found = [
        (i, i + len(v), _kind(t))
        for i, t, v in RulecLexer().get_tokens_unprocessed(text)
        if _kind(t) != "space"
    ]
    return _merge_quantities(found)


def _textmate(text: str) -> list[tuple[int, int, str]]:
    """The scopes the grammar gives, by the TextMate rule of matching, one line at a time."""
    patterns = [GRAMMAR["repository"][p["include"][1:]] for p in GRAMMAR["patterns"]]
    compiled = [re.compile(p["match"]) for p in patterns]
    out: list[tuple[int, int, str]] = []
    offset = 0
    for line in text.split("\n"):
        pos = 0
        while True:
            best: tuple[int, re.Match[str]] | None = None
            for k, regex in enumerate(compiled):
                m = regex.search(line, pos)
                if m and m.end() > m.start() and (best is None or m.start() < best[1].start()):
                    best = (k, m)
            if best is None:
                break
            k, m = best
            rule = patterns[k]
            if "captures" in rule:
                for group, capture in rule["captures"].items():
                    if m.group(int(group)):
                        start, end = m.span(int(group))
                        out.append((offset + start, offset + end, capture["name"]))
            else:
                out.append((offset + m.start(), offset + m.end(), rule["name"]))
            pos = m.end()
        offset += len(line) + 1
    return out


_TM_KIND = {
    "keyword.other.unit.rulec": "unit",
    "constant.numeric.rulec": "number",
    "string.quoted.double.rulec": "string",
    "invalid.illegal.rulec": "error",
}


def _textmate_kinds(text: str) -> list[tuple[int, int, str]]:
    found = []
    for start, end, scope in _textmate(text):
        if scope.startswith("comment."):
            continue
        if scope.startswith(KEYWORD_SCOPES):
            kind = "keyword"
        elif scope.startswith(("variable.", "support.")):
            kind = "name"
        elif scope.startswith(("keyword.operator.", "punctuation.")):
            kind = "symbol"
        else:
            kind = _TM_KIND[scope]
        found.append((start, end, kind))
    return _merge_quantities(found)


def _lark(text: str) -> list[tuple[int, int, str]] | None:
    """The parser's tokens, by kind; None if lark cannot tokenise the text."""
    kinds = {"NAME": "name", "NUMBER": "number", "QUANTITY": "quantity", "STRING": "string"}
    try:
        tokens = list(_parser().lex(text))
    except lark.exceptions.UnexpectedInput:
        return None
    out = []
    for t in tokens:
        kind = kinds.get(t.type) or ("keyword" if str(t).isidentifier() else "symbol")
        out.append((t.start_pos, t.end_pos, kind))
    return out


def _assert_agrees(text: str) -> None:
    expected = _lark(text)
    assert expected is not None
    assert _pygments(text) == expected
    assert _textmate_kinds(text) == expected
    lexed = "".join(v for _, v in RulecLexer(stripnl=False).get_tokens(text))
    assert lexed == text + ("" if text.endswith("\n") else "\n")


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_shipped_and_corpus_files_lex_as_the_parser_lexes(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert not [v for t, v in RulecLexer().get_tokens(text) if t in Error]
    assert not [t for t in _textmate(text) if t[2] == "invalid.illegal.rulec"]
    if _lark(text) is not None:
        _assert_agrees(text)


def test_generated_rulesets_lex_as_the_parser_lexes() -> None:
    for seed in range(30):
        _assert_agrees(fuzz.Generator(random.Random(seed), f"g{seed}").ruleset())


SOUP = [*fuzz.STRAY, "x", "5", " ", "\n", "# c\n", "m", "=", '"s"', "5 m =", "30 deg ="]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from(SOUP), max_size=30))
def test_any_token_soup_lexes_as_the_parser_lexes(parts: list[str]) -> None:
    text = "".join(parts)
    if _lark(text) is not None:
        _assert_agrees(text)
    else:  # what lark refuses, the highlighters mark
        assert any(k == "error" for *_, k in _pygments(text))
        assert any(k == "error" for *_, k in _textmate_kinds(text))


def test_characters_outside_the_language_are_marked() -> None:
    for bad in ["@", ";", "&&", "'", "\u00e9", "!"]:
        assert "error" in [k for *_, k in _pygments(f"x {bad} y")], bad
        assert "error" in [k for *_, k in _textmate_kinds(f"x {bad} y")], bad


def test_the_table_has_one_kind_per_rule() -> None:
    names = [r.name for r in highlight.RULES]
    assert len(set(names)) == len(names)


@pytest.mark.parametrize(
    "text",
    [
        "agent A { a = 5 m = 2, b = 5 m == 2, c = 5 m\t= 1 }",
        "5 NM NM 5NM 1e5 s 5 ms 5 min 5 m/s/s 1.5e-3 km/h 2 ft/min 3 deg/s 7 h",
        "30 deg = 1 30 deg == 1 deg x deg5 5deg",
        "1..2 x..y a->b -> - > <= >= == != < > = ^ * / + -",
        'test "a \\" b # not a comment" { mode M expect M }  # a comment',
        "in_x inx x_in rule_ _rule initial1 true_ false",
        "cos (x) wrap(x) pi pi2 f(pi) clip ( a , b , c )",
    ],
)
def test_tricky_snippets_lex_as_the_parser_lexes(text: str) -> None:
    _assert_agrees(text)
