"""Parser tables cached on disk (rulec.syntax.tables) against lark's own analysis of the grammar.

The oracle is a parser built by lark from the grammar text in the test, with no cache. On the
shipped rulesets, generated ones and mutated ones (bench/fuzz.py), the cached parser gives the same
tree, token for token and position for position, or the same error at the same place with the same
expected tokens. The other tests kill these mutants of ``rulec/syntax/tables.py``: a key without
the grammar text (``test_an_edited_grammar_...``), a payload read without its digest
(``test_a_damaged_file_...``), the load options dropped (``test_the_tree_class_...``), a write that
raises when the directory cannot be made (``test_a_cache_that_cannot_be_written_...``), and tables
never read back, the parser always built (``test_the_second_parser_is_read_from_the_file``).
"""

from __future__ import annotations

import random
from importlib import resources
from pathlib import Path
from typing import Any

import lark
import pytest
from conftest import BASE, RULESETS
from test_fuzz import fuzz

from rulec.syntax import parser, tables

GRAMMAR = resources.files("rulec").joinpath("grammars/rulec.lark").read_text(encoding="utf-8")
LOAD = {"propagate_positions": True, "tree_class": parser._Tree}
TEXTS = [p.read_text(encoding="utf-8") for p in RULESETS] + [BASE]


def _fresh(grammar: str = GRAMMAR) -> lark.Lark:
    return lark.Lark(grammar, **parser.BUILD_OPTIONS, **LOAD)


def _shape(node: Any) -> Any:
    """A tree → nested tuples of its rules, tokens and positions (what `==` on trees ignores)."""
    if isinstance(node, lark.Token):
        return (node.type, str(node), node.line, node.column, node.end_line, node.end_column)
    if isinstance(node, lark.Tree):
        meta = node.meta
        where = (meta.line, meta.column, meta.end_line, meta.end_column) if not meta.empty else ()
        return (type(node).__name__, node.data, where, tuple(_shape(c) for c in node.children))
    return node


def _outcome(p: lark.Lark, text: str, start: str = "start") -> Any:
    try:
        return _shape(p.parse(text, start=start))
    except lark.exceptions.UnexpectedToken as err:
        return ("token", err.line, err.column, str(err.token), sorted(err.expected))
    except lark.exceptions.UnexpectedCharacters as err:
        return ("character", err.line, err.column, sorted(err.allowed or ()))
    except lark.exceptions.UnexpectedEOF as err:
        return ("end", sorted(err.expected))
    except parser._TooDeep as err:  # the tree class refuses a node nested too deep
        return ("deep", err.node.data, len(err.node.children))


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[lark.Lark, lark.Lark]:
    """(the parser read from a tables file, the oracle)."""
    directory = tmp_path_factory.mktemp("tables")
    tables.lalr_parser(GRAMMAR, parser.BUILD_OPTIONS, LOAD, directory)  # writes the file
    [path] = directory.glob("*.tables")
    cached = tables.read_tables(path, tables.key(GRAMMAR, parser.BUILD_OPTIONS), LOAD)
    assert cached is not None
    return cached, _fresh()


@pytest.mark.parametrize("index", range(len(TEXTS)))
def test_shipped_rulesets_parse_as_the_grammar_says(
    pair: tuple[lark.Lark, lark.Lark], index: int
) -> None:
    cached, oracle = pair
    expected = _outcome(oracle, TEXTS[index])
    assert expected[0] == "_Tree"  # the shipped rulesets parse
    assert _outcome(cached, TEXTS[index]) == expected


def test_generated_and_mutated_rulesets_parse_and_fail_as_the_grammar_says(
    pair: tuple[lark.Lark, lark.Lark],
) -> None:
    cached, oracle = pair
    rng = random.Random(7)
    texts = [fuzz.Generator(random.Random(s), f"g{s}").ruleset() for s in range(25)]
    texts += [fuzz.mutate_rules(rng.choice(TEXTS), rng)[0] for _ in range(150)]
    kinds = set()
    for text in texts:
        expected = _outcome(oracle, text)
        kinds.add(expected[0])
        assert _outcome(cached, text) == expected, text
        for start in ("decls", "header"):
            assert _outcome(cached, text, start) == _outcome(oracle, text, start)
    assert {"_Tree", "token", "character"} <= kinds  # the mutants reach every outcome


def test_the_tree_class_and_positions_are_those_asked_for_at_load(tmp_path: Path) -> None:
    for _ in range(2):  # built, then read from the file
        p = tables.lalr_parser(GRAMMAR, parser.BUILD_OPTIONS, LOAD, tmp_path)
        tree = p.parse(TEXTS[0], start="start")
        assert type(tree) is parser._Tree and tree.meta.line == 1


def test_the_second_parser_is_read_from_the_file(tmp_path: Path) -> None:
    assert not list(tmp_path.iterdir())
    tables.lalr_parser(GRAMMAR, parser.BUILD_OPTIONS, LOAD, tmp_path)
    [path] = tmp_path.iterdir()
    assert path.name == f"lalr-{tables.key(GRAMMAR, parser.BUILD_OPTIONS)[:32]}.tables"
    header = path.read_bytes().split(b"\n", 1)[0].decode()
    assert header.split(" ")[:2] == [tables.FORMAT, tables.key(GRAMMAR, parser.BUILD_OPTIONS)]
    assert tables.read_tables(path, tables.key(GRAMMAR, parser.BUILD_OPTIONS), LOAD) is not None
    # the tables of an edited grammar, filed under this grammar's key: what is read is the file
    edited = GRAMMAR.replace('"ruleset"', '"rulebook"')
    other = tmp_path / "other"
    tables.lalr_parser(edited, parser.BUILD_OPTIONS, LOAD, other)
    [source] = other.iterdir()
    header, payload = source.read_bytes().split(b"\n", 1)
    key = tables.key(GRAMMAR, parser.BUILD_OPTIONS)
    path.write_bytes(
        header.replace(tables.key(edited, parser.BUILD_OPTIONS).encode(), key.encode())
        + b"\n"
        + payload
    )
    p = tables.lalr_parser(GRAMMAR, parser.BUILD_OPTIONS, LOAD, tmp_path)
    assert _outcome(p, TEXTS[0].replace("ruleset", "rulebook", 1))[0] == "_Tree"


def test_an_edited_grammar_is_not_read_from_the_tables_of_the_old(tmp_path: Path) -> None:
    edited = GRAMMAR.replace('"ruleset"', '"rulebook"')
    assert edited != GRAMMAR
    old_text, new_text = TEXTS[0], TEXTS[0].replace("ruleset", "rulebook", 1)
    tables.lalr_parser(GRAMMAR, parser.BUILD_OPTIONS, LOAD, tmp_path)
    new = tables.lalr_parser(edited, parser.BUILD_OPTIONS, LOAD, tmp_path)
    assert _outcome(new, new_text) == _outcome(_fresh(edited), new_text)
    assert _outcome(new, new_text)[0] == "_Tree" and _outcome(new, old_text)[0] != "_Tree"
    assert len(list(tmp_path.glob("*.tables"))) == 2
    other = {**parser.BUILD_OPTIONS, "maybe_placeholders": False}
    assert tables.key(GRAMMAR, other) != tables.key(GRAMMAR, parser.BUILD_OPTIONS)


def test_a_damaged_file_is_rebuilt_never_read(tmp_path: Path) -> None:
    tables.lalr_parser(GRAMMAR, parser.BUILD_OPTIONS, LOAD, tmp_path)
    [path] = tmp_path.glob("*.tables")
    good = path.read_bytes()
    assert good.count(b"ruleset") >= 1
    key = tables.key(GRAMMAR, parser.BUILD_OPTIONS)
    damaged = [
        good.replace(b"ruleset", b"rulesez"),  # still a payload marshal reads: a wrong keyword
        good[: len(good) // 2],
        good.split(b"\n", 1)[1],
        b"",
        good.replace(key.encode(), b"0" * 64, 1),
    ]
    for data in damaged:
        path.write_bytes(data)
        assert tables.read_tables(path, key, LOAD) is None
        p = tables.lalr_parser(GRAMMAR, parser.BUILD_OPTIONS, LOAD, tmp_path)
        assert _outcome(p, TEXTS[0]) == _outcome(_fresh(), TEXTS[0])
        again = tables.read_tables(path, key, LOAD)  # written again, whole
        assert again is not None and _outcome(again, TEXTS[0]) == _outcome(_fresh(), TEXTS[0])


def test_a_cache_that_cannot_be_written_builds_the_parser(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    p = tables.lalr_parser(GRAMMAR, parser.BUILD_OPTIONS, LOAD, blocker / "cache")
    assert _outcome(p, TEXTS[0]) == _outcome(_fresh(), TEXTS[0])
    assert sorted(tmp_path.iterdir()) == [blocker]


def test_options_that_lark_applies_only_at_build_are_refused_at_load(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="maybe_placeholders"):
        tables.lalr_parser(GRAMMAR, {}, {"maybe_placeholders": True}, tmp_path)
