"""Syntax highlighting of the rule language: a Pygments lexer and a TextMate grammar (VS Code).

Both are built from one table, :data:`RULES`, whose words come from the parser and the unit table:
the reserved words (:data:`rulec.syntax.parser.KEYWORDS`), the declaration keywords, the units
(:data:`rulec.units.UNITS`) and the built-in functions and constants (:mod:`rulec.expr`). The
lexer is registered with Pygments under the name ``rulec`` (``pygmentize -l rulec FILE``, and
``.. code-block:: rulec`` in Sphinx or MkDocs); :mod:`rulec.syntax.vscode` writes the TextMate
grammar into the VS Code extension.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, ClassVar

from pygments.lexer import RegexLexer, bygroups
from pygments.token import (
    Comment,
    Error,
    Keyword,
    Name,
    Number,
    Operator,
    Punctuation,
    String,
    Whitespace,
)

from rulec.expr import CONSTANTS, FUNCTIONS
from rulec.syntax.parser import DECL_KEYWORDS, KEYWORDS
from rulec.units import UNITS

DECLARATIONS = ("ruleset", *DECL_KEYWORDS)
LITERALS = ("true", "false")
WORDS = tuple(sorted(KEYWORDS - set(DECLARATIONS) - set(LITERALS)))


def _alternatives(words: list[str] | tuple[str, ...]) -> str:
    """Words → a regex group matching any of them, longest first (so `m/s` is tried before `m`)."""
    return "(?:" + "|".join(re.escape(w) for w in sorted(words, key=lambda w: (-len(w), w))) + ")"


_NUMBER = r"[0-9]+(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?"
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
# a reserved word starts where a name could: not inside a name, but right after a number, as the
# parser's lexer reads `5not` (a number, then `not`)
_WORD_START = r"(?<![A-Za-z_])"
# a number and its unit, as the grammar's QUANTITY: the unit ends the word and is not a name being
# assigned (`{ a = 5 m = 2 }` is `a = 5` and `m = 2`)
_QUANTITY = rf"({_NUMBER})([ \t]*)({_alternatives(list(UNITS))})(?![A-Za-z0-9_])(?![ \t]*=(?!=))"


@dataclass(frozen=True)
class Rule:
    """One kind of token: its regex (Python's `re` and Oniguruma alike), its Pygments token type
    and its TextMate scope; a regex with groups gives a type and a scope per group."""

    name: str
    regex: str
    token: Any  # a Pygments token type, or a tuple of them
    scope: str | tuple[str, ...]


RULES: tuple[Rule, ...] = (
    Rule("comment", r"#[^\n]*", Comment.Single, "comment.line.number-sign.rulec"),
    Rule("string", r'"(?:[^"\\\n]|\\.)*"', String.Double, "string.quoted.double.rulec"),
    Rule(
        "quantity",
        _QUANTITY,
        (Number, Whitespace, Keyword.Type),
        ("constant.numeric.rulec", "", "keyword.other.unit.rulec"),
    ),
    Rule("number", _NUMBER, Number, "constant.numeric.rulec"),
    Rule(
        "declaration",
        rf"{_WORD_START}{_alternatives(DECLARATIONS)}\b",
        Keyword.Declaration,
        "storage.type.declaration.rulec",
    ),
    Rule(
        "literal",
        rf"{_WORD_START}{_alternatives(LITERALS)}\b",
        Keyword.Constant,
        "constant.language.rulec",
    ),
    Rule("keyword", rf"{_WORD_START}{_alternatives(WORDS)}\b", Keyword, "keyword.control.rulec"),
    Rule(
        "function",
        rf"\b{_alternatives(list(FUNCTIONS))}(?=[ \t]*\()",
        Name.Builtin,
        "support.function.builtin.rulec",
    ),
    Rule(
        "constant", rf"\b{_alternatives(list(CONSTANTS))}\b", Name.Builtin, "support.constant.rulec"
    ),
    Rule("call", rf"{_NAME}(?=[ \t]*\()", Name.Function, "variable.function.rulec"),
    Rule("name", _NAME, Name, "variable.other.rulec"),
    Rule("arrow", r"->", Operator, "keyword.operator.arrow.rulec"),
    Rule("range", r"\.\.", Operator, "keyword.operator.range.rulec"),
    Rule("comparison", r"<=|>=|==|!=|<|>", Operator, "keyword.operator.comparison.rulec"),
    Rule("arithmetic", r"[-+*/^]", Operator, "keyword.operator.arithmetic.rulec"),
    Rule("assignment", r"=", Operator, "keyword.operator.assignment.rulec"),
    Rule("brace", r"[{}]", Punctuation, "punctuation.section.block.rulec"),
    Rule("parenthesis", r"[()]", Punctuation, "punctuation.section.parens.rulec"),
    Rule("separator", r"[,:]", Punctuation, "punctuation.separator.rulec"),
)
# what the language has no token for (`@`, `;`, `&&`, `'`, a string left open)
INVALID = Rule("invalid", r"\S", Error, "invalid.illegal.rulec")


def _pygments_rules() -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = [(r"[ \t\r\f]+", Whitespace), (r"\n", Whitespace)]  # lark's WS
    for r in RULES:
        token = bygroups(*r.token) if type(r.token) is tuple else r.token  # a token type is a tuple
        out.append((r.regex, token))
    return out


class RulecLexer(RegexLexer):  # type: ignore[misc]
    """Pygments lexer of rulec's rule language (``.rules`` files)."""

    name = "rulec"
    aliases: ClassVar[list[str]] = ["rulec", "rules"]
    filenames: ClassVar[list[str]] = ["*.rules"]
    mimetypes: ClassVar[list[str]] = ["text/x-rulec"]
    url = "https://pypi.org/project/rulec/"
    tokens: ClassVar[dict[str, list[Any]]] = {"root": _pygments_rules()}


def textmate_grammar() -> dict[str, Any]:
    """The TextMate grammar (VS Code's ``tmLanguage.json``) of the language."""
    repository: dict[str, Any] = {}
    for r in [*RULES, INVALID]:
        if isinstance(r.scope, tuple):
            captures = {str(i + 1): {"name": s} for i, s in enumerate(r.scope) if s}
            repository[r.name] = {"match": r.regex, "captures": captures}
        else:
            repository[r.name] = {"name": r.scope, "match": r.regex}
    return {
        "$schema": "https://raw.githubusercontent.com/martinring/tmlanguage/master/tmlanguage.json",
        "name": "rulec",
        "scopeName": "source.rulec",
        "fileTypes": ["rules"],
        "comment": "Written by `python -m rulec.syntax.vscode` from rulec's keyword and unit "
        "tables; do not edit by hand.",
        "patterns": [{"include": f"#{r.name}"} for r in [*RULES, INVALID]],
        "repository": repository,
    }
