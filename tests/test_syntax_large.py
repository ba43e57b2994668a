"""The parser on large and broken input: depth refused while parsing, one size cap, exact places.

Flat chains (`a or a or ...`) nest one level per operator; the parser stops as soon as the tree is
too deep instead of building all of it, and must refuse exactly what a check of the finished tree
refuses. After a syntax error every declaration is parsed alone; the places it reports must still
point at the text they name.
"""

from __future__ import annotations

import re
from importlib import resources

import pytest
from conftest import BASE, RULESETS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lark import Lark

from rulec.pipeline import front_end_text
from rulec.syntax import parser
from rulec.syntax.parser import MAX_BYTES, MAX_DEPTH, decode, parse

EXAMPLE1 = next(p for p in RULESETS if p.name == "example1.rules").read_text(encoding="utf-8")
OPS = {"or": "near", "and": "near", "+": "1", "*": "1", "-": "1", "/": "1"}


def chain(op: str, terms: int) -> str:
    lhs = "event e2" if op in ("or", "and") else "param p2"
    return BASE + f"{lhs} = " + f" {op} ".join([OPS[op]] * terms) + "\n"


@pytest.mark.parametrize("op", sorted(OPS))
def test_a_long_flat_chain_is_refused_at_its_start_with_a_way_out(op: str) -> None:
    tree, diags = parse(chain(op, 20_000), "t.rules")
    assert tree is None
    assert [(d.code, d.span.line, d.span.column) for d in diags if d.span] == [("syntax", 18, 12)]
    assert diags[0].message == (
        f"expression nested deeper than {MAX_DEPTH} levels: a chain of `{op}` nests one level "
        f"per `{op}`"
    )
    assert (
        diags[0].hint
        == f"group the terms in parentheses, e.g. `(a {op} b {op} c) {op} (d {op} e {op} f)`"
    )


def _unguarded() -> Lark:
    """The same grammar without the guard: the tree is built whole, then measured."""
    text = resources.files("rulec").joinpath("grammars/rulec.lark").read_text(encoding="utf-8")
    return Lark(
        text,
        parser="lalr",
        lexer="basic",
        start=["start", "decls", "header"],
        propagate_positions=True,
        maybe_placeholders=True,
    )


@pytest.mark.parametrize("op", ["or", "+"])
def test_the_guard_refuses_exactly_the_trees_that_are_too_deep(op: str) -> None:
    whole = _unguarded()
    for terms in range(MAX_DEPTH - 8, MAX_DEPTH + 3):
        text = chain(op, terms)
        too_deep = parser._too_deep_at(whole.parse(text, start="start")) is not None
        tree, diags = parse(text, "t.rules")
        assert (tree is None) == too_deep, terms
        assert [d.code for d in diags] == (["syntax"] if too_deep else []), terms


def test_parenthesised_groups_of_a_long_chain_parse() -> None:
    group = "(" + " or ".join(["near"] * 40) + ")"
    text = BASE + "event e2 = " + " or ".join([group] * 40) + "\n"  # 1,600 terms
    tree, diags = parse(text, "t.rules")
    assert tree is not None and diags == []


def test_text_and_bytes_share_one_size_cap() -> None:
    text = BASE + "#" * (MAX_BYTES - len(BASE.encode()) - 1) + "\n"
    assert len(text.encode()) == MAX_BYTES
    assert decode(text.encode(), "t.rules")[1] is None
    assert parse(text, "t.rules")[1] == []
    over = text + "é"  # one character, two bytes
    size = len(over.encode())
    _, from_bytes = decode(over.encode(), "t.rules")
    tree, from_text = parse(over, "t.rules")
    assert tree is None and from_bytes is not None
    assert from_text == [from_bytes]
    assert from_bytes.message == f"file is {size} bytes; rulesets are limited to {MAX_BYTES} bytes"


def test_a_declaration_cut_in_the_middle_of_a_line_keeps_its_columns() -> None:
    src = BASE + "param a = 1 event e2 = near + )\nregion q = disc(radius 1 +)\n"
    diags = front_end_text(src, "t.rules").diagnostics
    assert [(d.span.line, d.span.column, d.message) for d in diags if d.span] == [
        (18, 31, "unexpected `)`; expected an expression"),
        (19, 27, "unexpected `)`; expected an expression"),
    ]


# --- every place named in a syntax diagnostic is the text it names ------------------------------

NAMED = re.compile(r"^unexpected `(.+?)`|^unexpected character `(.)`|^unknown unit `(.+?)`")


def _tokens(text: str) -> list[str]:
    return text.replace("\n", " \n ").split(" ")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    source=st.sampled_from([EXAMPLE1, BASE]),
    edits=st.lists(
        st.tuples(
            st.sampled_from(["delete", "duplicate", "swap", "junk"]),
            st.floats(0, 1),
            st.floats(0, 1),
            st.sampled_from(["&&", "(", ")", "}", "{", "3 m", ",", "=", "||", "!"]),
        ),
        min_size=1,
        max_size=4,
    ),
)
def test_syntax_diagnostics_point_at_the_text_they_name(
    source: str, edits: list[tuple[str, float, float, str]]
) -> None:
    toks = _tokens(source)
    for kind, where, other, junk in edits:
        i, j = int(where * (len(toks) - 1)), int(other * (len(toks) - 1))
        if kind == "delete":
            del toks[i]
        elif kind == "duplicate":
            toks.insert(i, toks[i])
        elif kind == "swap":
            toks[i], toks[j] = toks[j], toks[i]
        else:
            toks.insert(i, junk)
    text = " ".join(toks).replace(" \n ", "\n")
    lines = text.splitlines()
    for d in front_end_text(text, "m.rules").diagnostics:
        m = NAMED.match(d.message)
        if d.code != "syntax" or m is None or d.span is None:
            continue
        named = next(g for g in m.groups() if g is not None)
        if named == "end of the file":
            continue
        at = lines[d.span.line - 1][d.span.column - 1 :]
        assert at.startswith(named[:40]), (d.message, d.span, lines[d.span.line - 1])
