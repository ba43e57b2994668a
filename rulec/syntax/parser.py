"""Parse: rules text → AST (:class:`rulec.syntax.ast.Ruleset`) and syntax diagnostics.

The grammar is ``grammars/rulec.lark`` (LALR(1)). After a syntax error the parser resynchronises at
the next line that starts with a declaration keyword, so one run reports every broken declaration.
Input that is not text, too large or too deeply nested is refused with a diagnostic, never an
exception.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, replace
from functools import cache
from importlib import resources
from typing import Any

import lark
from lark import Lark, Token, Transformer, Tree, v_args

from rulec import expr as ex
from rulec.diagnostics import Diagnostic, Span
from rulec.syntax import ast
from rulec.syntax.tables import lalr_parser
from rulec.units import UNITS, suggest

MAX_BYTES = 1024 * 1024  # about 30 s to parse on a busy 2-core machine (bench/bench_parse.py)
MAX_DEPTH = 200
DECL_KEYWORDS = [
    "param",
    "require",
    "period",
    "accuracy",
    "window",
    "distance",
    "integration",
    "state",
    "input",
    "pose",
    "dynamics",
    "let",
    "region",
    "event",
    "mode",
    "rule",
    "visibility",
    "agent",
    "test",
    "property",
]
KEYWORDS = frozenset(
    [
        "ruleset",
        "param",
        "state",
        "input",
        "dynamics",
        "der",
        "pose",
        "heading",
        "altitude",
        "let",
        "region",
        "sector",
        "disc",
        "box",
        "range",
        "bearing",
        "radius",
        "ahead",
        "left",
        "height",
        "course",
        "event",
        "mode",
        "initial",
        "rule",
        "when",
        "visibility",
        "sensor",
        "fov",
        "table",
        "from",
        "sees",
        "agent",
        "test",
        "expect",
        "see",
        "property",
        "always",
        "next",
        "within",
        "periods",
        "until",
        "eventually",
        "implies",
        "and",
        "or",
        "not",
        "if",
        "else",
        "in",
        "true",
        "false",
        "deg",
        "require",
        "period",
        "accuracy",
        "window",
        "distance",
        "integration",
    ]
)

EXPRESSION_START = frozenset(
    {"NAME", "NUMBER", "QUANTITY", "LPAR", "MINUS", "TRUE", "FALSE", "_IN", "NEXT", "NOT"}
    | {"WITHIN", "EVENTUALLY"}
)
TOKEN_NAMES = {
    "NAME": "a name",
    "NUMBER": "a number",
    "QUANTITY": "a number with a unit",
    "STRING": "a string",
    "COMPOP": "a comparison",
    "LPAR": "`(`",
    "RPAR": "`)`",
    "LBRACE": "`{`",
    "RBRACE": "`}`",
    "COMMA": "`,`",
    "EQUAL": "`=`",
    "COLON": "`:`",
    "PLUS": "`+`",
    "MINUS": "`-`",
    "STAR": "`*`",
    "SLASH": "`/`",
    "CIRCUMFLEX": "`^`",
    "__ANON_0": "`->`",
    "__ANON_1": "`..`",
    "_IN": "`in`",
    "INITIAL": "`initial`",
    "EVENTUALLY": "`eventually`",
    "$END": "the end of the file",
}


BUILD_OPTIONS: dict[str, Any] = {
    "parser": "lalr",
    "lexer": "basic",
    "start": ["start", "decls", "header"],
    "maybe_placeholders": True,
}


@cache
def _parser() -> Lark:
    """The parser of grammars/rulec.lark, its tables from the cache (:mod:`rulec.syntax.tables`)."""
    text = resources.files("rulec").joinpath("grammars/rulec.lark").read_text(encoding="utf-8")
    return lalr_parser(text, BUILD_OPTIONS, {"propagate_positions": True, "tree_class": _Tree})


class _TooDeep(Exception):
    """Raised while parsing by the first node nested deeper than MAX_DEPTH."""

    def __init__(self, node: Tree[Token]) -> None:
        super().__init__()
        self.node = node


class _Tree(Tree[Token]):
    """A parse tree node that knows its height, so that a tree too deep stops the parse at once:
    a flat chain like `a or a or ...` nests one level per operator, and parsing 200,000 terms
    only to refuse them would take a minute."""

    def __init__(self, data: str, children: list[Any], meta: Any = None) -> None:
        self.data, self.children, self._meta = data, children, meta  # Tree.__init__, inlined
        below = 0
        if not data.startswith("__"):  # lark's helpers for `x*` grow by one child at each step;
            for c in children:  # they are inlined into their rule, which counts the children
                if type(c) is _Tree and c.height > below:
                    below = c.height
        self.height: int = below + 1
        if self.height > MAX_DEPTH:
            raise _TooDeep(self)


@dataclass(frozen=True)
class _Offset:
    """Where a declaration parsed on its own starts in the file: lines before it, and columns
    before it on its first line."""

    lines: int = 0
    columns: int = 0

    def at(self, line: int, column: int) -> tuple[int, int]:
        return line + self.lines, column + (self.columns if line == 1 else 0)

    def span(self, s: Span) -> Span:
        line, column = self.at(s.line, s.column)
        end_line, end_column = self.at(s.end_line, s.end_column)
        return Span(s.file, line, column, end_line, end_column)

    def diagnostic(self, d: Diagnostic) -> Diagnostic:
        return d if d.span is None else replace(d, span=self.span(d.span))


def _describe(term: str) -> str:
    if term in TOKEN_NAMES:
        return TOKEN_NAMES[term]
    try:
        pattern = _parser().get_terminal(term).pattern
    except KeyError:
        return term
    if isinstance(pattern, lark.lexer.PatternStr):
        return f"`{pattern.value}`"
    return term.lower()


def _expected(names: set[str] | frozenset[str]) -> str:
    if {"NAME", "NUMBER", "LPAR"} <= set(names):
        rest = sorted(
            _describe(n) for n in names if n not in EXPRESSION_START and not n.startswith("__ANON")
        )
        return " or ".join(["an expression", *rest][:3])
    words = sorted({_describe(n) for n in names})
    if len(words) > 8:
        return "a declaration" if "`param`" in words else ", ".join(words[:8]) + ", ..."
    return " or ".join(words) if len(words) <= 2 else ", ".join(words[:-1]) + " or " + words[-1]


def _token_text(tok: Token) -> str:
    if tok.type == "$END":
        return "end of the file"
    text = str(tok)
    return f"`{text[:40]}`" if text else f"`{tok.type}`"


def _point(file: str, line: int, column: int, width: int = 1) -> Span:
    return Span(file, line, column, line, column + max(1, width))


def _syntax_diagnostic(
    err: lark.exceptions.UnexpectedInput, file: str, text: str, following: Token | None = None
) -> Diagnostic:
    """A lark error → a diagnostic; ``following`` is the token after the text, if it was cut."""
    if isinstance(err, lark.exceptions.UnexpectedToken):
        tok, cut = err.token, err.token.type == "$END" and following is not None
        if cut:
            tok = following
        if tok.type == "$END":
            lines = text.splitlines() or [""]
            span = _point(file, len(lines), len(lines[-1]) + 1)
        else:
            span = _point(file, tok.line or 1, tok.column or 1, len(str(tok)))
        if (unit := _unknown_unit(tok, text, file)) is not None:
            return unit
        expected = _expected(err.expected)
        hint = None
        if not cut and tok.type in ("WITHIN", "EVENTUALLY"):
            hint = (
                f"`{tok}` takes all that follows as its operand, so it may stand only where "
                f"`implies` could; put it in parentheses here, e.g. `p and ({tok} ...)`"
            )
        elif not cut and "NAME" in err.expected and str(tok) in KEYWORDS:
            hint = f"`{tok}` is a reserved word and cannot be used as a name"
        elif "WITHIN" in err.expected and "NAME" not in err.expected:
            hint = (
                "`eventually` and `until` look a bounded number of periods ahead: write "
                "`eventually within N periods Q` or `P until Q within N periods`"
            )
        message = f"unexpected {_token_text(tok)}; expected {expected}"
        return Diagnostic("syntax", "error", message, span, hint)
    if isinstance(err, lark.exceptions.UnexpectedCharacters):
        pos = err.pos_in_stream or 0
        ch = text[pos] if pos < len(text) else ""
        shown = repr(ch)[1:-1] if not ch.isprintable() or ch == "'" else ch
        for op, word in C_OPERATORS.items():
            if text.startswith(op, pos):
                span = _point(file, err.line, err.column, len(op))
                hint = f"write `{word}` instead of `{op}`"
                return Diagnostic("syntax", "error", f"unexpected `{op}`", span, hint)
        span = _point(file, err.line, err.column)
        hint = {"'": "strings are written in double quotes", "°": "write degrees as `30 deg`"}.get(
            ch
        )
        return Diagnostic("syntax", "error", f"unexpected character `{shown}`", span, hint)
    lines = text.splitlines() or [""]
    span = _point(file, len(lines), len(lines[-1]) + 1)
    return Diagnostic("syntax", "error", "unexpected end of the file", span)


C_OPERATORS = {"&&": "and", "||": "or", "&": "and", "|": "or", "!": "not"}
_NUMBER = r"[0-9]+(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?"
_QUANTITY = re.compile(rf"({_NUMBER})[ \t]*(\S+)")
_NUMBER_BEFORE = re.compile(rf"(?<![A-Za-z0-9_.]){_NUMBER}[ \t]*$")
_QUANTITY_BEFORE = re.compile(rf"(?<![A-Za-z0-9_.])({_NUMBER})[ \t]*(\S+)[ \t]+$")


def _unknown_unit(tok: Token, text: str, file: str) -> Diagnostic | None:
    """A name right after a number (`30 degrees`, `5 knots`) or after a number and its unit (`5 NM
    NM`) → a diagnostic naming the units, and the one it most likely means."""
    if tok.type != "NAME" or tok.start_pos is None:
        return None
    line_start = text.rfind("\n", 0, tok.start_pos) + 1
    span = _point(file, tok.line or 1, tok.column or 1, len(str(tok)))
    before = _QUANTITY_BEFORE.search(text, line_start, tok.start_pos)
    if before is not None and before.group(2) in UNITS:
        quantity = f"{before.group(1)} {before.group(2)}"
        message = f"a second unit `{tok}` after `{quantity}`; a number takes one unit"
        hint = f"write `{quantity}`; for a product, `{quantity} * ...` with a second quantity"
        return Diagnostic("syntax", "error", message, span, hint)
    number = _NUMBER_BEFORE.search(text, line_start, tok.start_pos)
    if number is None:
        return None
    guess = suggest(str(tok))
    message = f"unknown unit `{tok}`" + (f"; did you mean `{guess}`?" if guess else "")
    known = ", ".join(f"`{u}`" for u in UNITS)
    hint = f"the units are {known}; for a product write `{number.group().strip()} * {tok}`"
    return Diagnostic("syntax", "error", message, span, hint)


def _depth_problem(text: str, file: str) -> Diagnostic | None:
    """Reject nesting deeper than MAX_DEPTH before the parser builds a tree that deep."""
    depth = 0
    line, col = 1, 0
    for ch in text:
        col += 1
        if ch == "\n":
            line, col = line + 1, 0
        elif ch in "({":
            depth += 1
            if depth > MAX_DEPTH:
                msg = f"nesting deeper than {MAX_DEPTH} levels of parentheses or braces"
                return Diagnostic("syntax", "error", msg, _point(file, line, col))
        elif ch in ")}":
            depth = max(0, depth - 1)
    return None


def _too_deep_at(tree: Tree[Token]) -> Tree[Token] | None:
    """The first node nested deeper than MAX_DEPTH (found without recursion), or None."""
    stack: list[tuple[Tree[Token], int]] = [(tree, 1)]
    while stack:
        node, d = stack.pop()
        if d > MAX_DEPTH:
            return node
        stack.extend((c, d + 1) for c in node.children if isinstance(c, Tree))
    return None


def decode(data: bytes, file: str) -> tuple[str | None, Diagnostic | None]:
    """Source bytes → text, or a diagnostic saying where the bytes stop being UTF-8 text."""
    if (big := _size_problem(len(data), file)) is not None:
        return None, big
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        before = data[: e.start].decode("utf-8", "replace")
        line = before.count("\n") + 1
        col = len(before) - (before.rfind("\n") + 1) + 1
        msg = f"file is not UTF-8 text (byte 0x{data[e.start]:02x})"
        return None, Diagnostic("syntax", "error", msg, _point(file, line, col))
    if text.startswith("\ufeff"):
        text = text[1:]
    return text, None


def _size_problem(size: int, file: str) -> Diagnostic | None:
    if size <= MAX_BYTES:
        return None
    msg = f"file is {size} bytes; rulesets are limited to {MAX_BYTES} bytes"
    return Diagnostic("syntax", "error", msg, _point(file, 1, 1))


def parse(text: str, file: str = "<string>") -> tuple[ast.Ruleset | None, list[Diagnostic]]:
    """Rules text → AST and syntax diagnostics. The AST is None if the header could not be read."""
    if len(text) * 4 > MAX_BYTES and (big := _size_problem(len(text.encode()), file)):
        return None, [big]
    if (problem := _depth_problem(text, file)) is not None:
        return None, [problem]
    try:
        tree = _parser().parse(text, start="start")
    except _TooDeep as deep:
        return None, [_too_deep(file, deep.node)]
    except lark.exceptions.UnexpectedInput:
        return _parse_chunks(text, file)
    if (deep_at := _too_deep_at(tree)) is not None:
        return None, [_too_deep(file, deep_at)]
    return _Build(file).transform(tree), []


def _too_deep(file: str, node: Tree[Token]) -> Diagnostic:
    """The diagnostic for a node nested too deep, at its first token; a long chain of one operator
    (which nests one level per operator) is told how to group its terms."""
    first: Any = node
    while isinstance(first, Tree):
        first = next((c for c in first.children if c is not None), None)
    line, col = (first.line or 1, first.column or 1) if isinstance(first, Token) else (1, 1)
    msg = f"expression nested deeper than {MAX_DEPTH} levels"
    hint = "split it into `let` or `event` definitions"
    chain = node
    while isinstance(chain, Tree) and chain.children and isinstance(chain.children[0], Tree):
        if chain.children[0].data != node.data:
            break
        chain = chain.children[0]
    if chain is not node and node.data in CHAINS:
        op = CHAINS[node.data]
        msg += f": a chain of `{op}` nests one level per `{op}`"
        hint = f"group the terms in parentheses, e.g. `(a {op} b {op} c) {op} (d {op} e {op} f)`"
    return Diagnostic("syntax", "error", msg, _point(file, line, col), hint)


CHAINS = {"or_": "or", "and_": "and", "add": "+", "sub": "-", "mul": "*", "div": "/"}


def _parse_chunks(text: str, file: str) -> tuple[ast.Ruleset | None, list[Diagnostic]]:
    """Parse each top-level declaration on its own, so every broken one is reported."""
    diagnostics: list[Diagnostic] = []
    decls: list[ast.Decl] = []
    header: ast.Ruleset | None = None
    pieces = _split_declarations(text)
    for index, (line, col, chunk) in enumerate(pieces):
        start = "header" if index == 0 else "decls"
        if index == 0 and not chunk.strip(" \t\r\n"):
            continue
        offset = _Offset(line - 1, col - 1)  # each piece is parsed alone, its spans moved back
        try:
            tree = _parser().parse(chunk, start=start)
        except _TooDeep as deep:
            diagnostics.append(offset.diagnostic(_too_deep(file, deep.node)))
            continue
        except lark.exceptions.UnexpectedInput as err:
            if len(diagnostics) < 50:
                following = None
                if index + 1 < len(pieces):
                    nline, ncol, nchunk = pieces[index + 1]
                    word = nchunk.split(None, 1)[0]
                    ncol = ncol - col + 1 if nline == line else ncol
                    following = Token(word.upper(), word, line=nline - line + 1, column=ncol)
                found = _syntax_diagnostic(err, file, chunk, following)
                diagnostics.append(offset.diagnostic(found))
            continue
        if (deep_at := _too_deep_at(tree)) is not None:
            diagnostics.append(offset.diagnostic(_too_deep(file, deep_at)))
            continue
        built = _Build(file, offset).transform(tree)
        if isinstance(built, ast.Ruleset):
            header = built
        else:
            decls.extend(built)
    if header is None:
        header = _recover_header(text, file)
    if header is None:
        if not any(d.span and d.span.line <= 1 for d in diagnostics) or not diagnostics:
            msg = "expected `ruleset NAME` at the start of the file"
            diagnostics.insert(0, Diagnostic("syntax", "error", msg, _point(file, 1, 1)))
        return None, diagnostics
    return ast.Ruleset(
        header.span, header.name, header.description, tuple(decls), file
    ), diagnostics


_SCAN = re.compile(r'"(?:[^"\\\n]|\\.)*"?|#[^\n]*|[A-Za-z_][A-Za-z0-9_]*|\n|[(){},]|[0-9.]+')
_INSIDE_BLOCKS = frozenset({"mode", "state", "agent"})


def _split_declarations(text: str) -> list[tuple[int, int, str]]:
    """Cut the text before every declaration keyword at nesting depth 0 (or at the start of a line).

    Returns (line, column, text) pieces; the first piece is whatever precedes the first declaration.
    """
    cuts = [0]
    words: list[str] = []
    last = ""  # the token before this one
    parens = braces = 0
    line_start, at_line_start = 0, True
    for m in _SCAN.finditer(text):
        tok = m.group()
        if tok == "\n":
            line_start, at_line_start = m.end(), True
            continue
        first_on_line = at_line_start and not text[line_start : m.start()].strip()
        at_line_start = False
        if tok == "(":
            parens += 1
        elif tok == ")":
            parens = max(0, parens - 1)
        elif tok == "{":
            braces += 1
        elif tok == "}":
            braces = max(0, braces - 1)
        elif (
            tok in DECL_KEYWORDS
            and (
                parens == braces == 0
                or (first_on_line and (braces == 0 or tok not in _INSIDE_BLOCKS))
            )
            and not (tok == "period" and "within" in words[-2:])  # `within 1 period`
            and not (not first_on_line and (last == "," or last in _NAMING))  # `event mode = …`
        ):
            parens = braces = 0
            cuts.append(m.start())
        if tok[0].isalpha() or tok[0] == "_":
            words.append(tok)
        last = tok
    cuts.append(len(text))
    pieces = []
    line, counted, line_start = 1, 0, 0  # counted: the text before `counted` is counted
    for a, b in itertools.pairwise(cuts):
        line += text.count("\n", counted, a)
        line_start = max(line_start, text.rfind("\n", counted, a) + 1)
        counted = a
        pieces.append((line, a - line_start + 1, text[a:b]))
    return pieces


_NAMING = frozenset(
    {"ruleset", "param", "state", "input", "let", "region", "event", "mode", "agent"}
)


def _recover_header(text: str, file: str) -> ast.Ruleset | None:
    m = re.match(r"((?:\s*#[^\n]*\n)*\s*)ruleset[ \t]+([A-Za-z_][A-Za-z0-9_]*)", text)
    if m is None:
        return None
    before = text[: m.start(2)]
    line = before.count("\n") + 1
    col = len(before) - (before.rfind("\n") + 1) + 1
    span = _point(file, line, col, len(m.group(2)))
    return ast.Ruleset(span, ast.Ident(m.group(2), span), "", (), file)


def _unquote(tok: Token) -> str:
    body = str(tok)[1:-1]
    return re.sub(r"\\(.)", r"\1", body)


@v_args(meta=True, inline=True)
class _Build(Transformer[Token, Any]):
    """lark tree → AST nodes. Each method is named after a grammar rule or alias."""

    def __init__(self, file: str, offset: _Offset | None = None) -> None:
        super().__init__()
        self.file = file
        self.offset = offset or _Offset()

    def _span(self, meta: Any) -> Span:
        if getattr(meta, "empty", True):
            return self.offset.span(Span(self.file, 1, 1, 1, 2))
        span = Span(self.file, meta.line, meta.column, meta.end_line, meta.end_column)
        return self.offset.span(span)

    def _tok(self, tok: Token) -> Span:
        text = str(tok)
        end_line = (tok.line or 1) + text.count("\n")
        end_col = (
            (tok.column or 1) + len(text) if "\n" not in text else len(text.rsplit("\n")[-1]) + 1
        )
        return self.offset.span(Span(self.file, tok.line or 1, tok.column or 1, end_line, end_col))

    def _id(self, tok: Token) -> ast.Ident:
        return ast.Ident(str(tok), self._tok(tok))

    # --- structure -------------------------------------------------------------------------------
    def start(self, meta: Any, header: ast.Ruleset, *decls: Any) -> ast.Ruleset:
        return ast.Ruleset(header.span, header.name, header.description, _flatten(decls), self.file)

    def decls(self, meta: Any, *decls: Any) -> tuple[ast.Decl, ...]:
        return _flatten(decls)

    def header(self, meta: Any, ruleset: ast.Ruleset) -> ast.Ruleset:
        return ruleset

    def ruleset_decl(self, meta: Any, name: Token, desc: Token | None) -> ast.Ruleset:
        text = _unquote(desc) if desc is not None else ""
        return ast.Ruleset(self._tok(name), self._id(name), text, (), self.file)

    def param_decl(self, meta: Any, *items: ast.ParamItem) -> tuple[ast.ParamItem, ...]:
        return items

    def param_item(self, meta: Any, name: Token, value: ex.Expr) -> ast.ParamItem:
        return ast.ParamItem(self._span(meta), self._id(name), value)

    def require_decl(self, meta: Any, e: ex.Expr) -> ast.Require:
        return ast.Require(self._span(meta), e)

    def period_decl(self, meta: Any, e: ex.Expr) -> ast.Period:
        return ast.Period(self._span(meta), e)

    def accuracy_decl(self, meta: Any, e: ex.Expr) -> ast.Accuracy:
        return ast.Accuracy(self._span(meta), e)

    def window_decl(self, meta: Any, value: Token) -> ast.Window:
        return ast.Window(self._span(meta), str(value))

    def distance_decl(self, meta: Any, name: Token) -> ast.Distance:
        return ast.Distance(self._span(meta), self._id(name))

    def integration_decl(self, meta: Any, name: Token) -> ast.Integration:
        return ast.Integration(self._span(meta), self._id(name))

    def state_decl(self, meta: Any, *names: Token) -> ast.StateDecl:
        return ast.StateDecl(self._span(meta), tuple(self._id(n) for n in names))

    def input_decl(self, meta: Any, name: Token, *domain: ex.Expr | None) -> ast.InputDecl:
        values = tuple(d for d in domain if d is not None)
        return ast.InputDecl(self._span(meta), self._id(name), values if values else None)

    def input_range(self, meta: Any, name: Token, lo: ex.Expr, hi: ex.Expr) -> ast.InputDecl:
        return ast.InputDecl(self._span(meta), self._id(name), None, (lo, hi))

    def pose_decl(
        self, meta: Any, x: ex.Expr, y: ex.Expr, h: ex.Expr, z: ex.Expr | None
    ) -> ast.Pose:
        return ast.Pose(self._span(meta), x, y, h, z)

    def dynamics_decl(self, meta: Any, *eqs: ast.Der) -> ast.Dynamics:
        return ast.Dynamics(self._span(meta), eqs)

    def der_item(self, meta: Any, name: Token, e: ex.Expr) -> ast.Der:
        return ast.Der(self._span(meta), self._id(name), e)

    def let_decl(self, meta: Any, name: Token, e: ex.Expr) -> ast.Let:
        return ast.Let(self._span(meta), self._id(name), e)

    def region_decl(
        self, meta: Any, name: Token, shape: ast.Shape, *filters: ast.OccupantFilter
    ) -> ast.RegionDecl:
        return ast.RegionDecl(self._span(meta), self._id(name), shape, filters)

    def height_filter(self, meta: Any, lo: ex.Expr, hi: ex.Expr) -> ast.OccupantFilter:
        return ast.OccupantFilter(self._span(meta), "height", lo, hi)

    def course_filter(self, meta: Any, lo: ex.Expr, hi: ex.Expr) -> ast.OccupantFilter:
        return ast.OccupantFilter(self._span(meta), "course", lo, hi)

    def sector(self, meta: Any, r0: ex.Expr, r1: ex.Expr, b0: ex.Expr, b1: ex.Expr) -> ast.Sector:
        return ast.Sector(self._span(meta), r0, r1, b0, b1)

    def disc(self, meta: Any, r: ex.Expr) -> ast.Disc:
        return ast.Disc(self._span(meta), r)

    def box(self, meta: Any, a0: ex.Expr, a1: ex.Expr, l0: ex.Expr, l1: ex.Expr) -> ast.Box:
        return ast.Box(self._span(meta), a0, a1, l0, l1)

    def event_decl(self, meta: Any, name: Token, e: ex.Expr) -> ast.EventDecl:
        return ast.EventDecl(self._span(meta), self._id(name), e)

    def mode_decl(
        self, meta: Any, name: Token, initial: Token | None, *assigns: ast.Assign | ast.Bound
    ) -> Any:
        return ast.ModeDecl(self._span(meta), self._id(name), initial is not None, assigns)

    def assign(self, meta: Any, name: Token, e: ex.Expr) -> ast.Assign:
        return ast.Assign(self._span(meta), self._id(name), e)

    def interval_law(self, meta: Any, name: Token, lo: ex.Expr, hi: ex.Expr) -> ast.Bound:
        return ast.Bound(self._span(meta), self._id(name), lo, hi)

    def wildcard(self, meta: Any) -> Span:
        return self._span(meta)

    def rule_decl(self, meta: Any, src: Token | Span, target: Token, guard: ex.Expr) -> Any:
        if isinstance(src, Token):
            source, source_span = self._id(src), self._tok(src)
        else:
            source, source_span = None, src
        return ast.RuleDecl(
            self._span(meta), source, source_span, target=self._id(target), guard=guard
        )

    def visibility_sensor(self, meta: Any, rng: ex.Expr, fov: ex.Expr | None) -> Any:
        return ast.SensorVisibility(self._span(meta), rng, fov)

    def visibility_table(self, meta: Any, *rows: ast.TableRow) -> ast.TableVisibility:
        return ast.TableVisibility(self._span(meta), rows)

    def table_row(self, meta: Any, region: Token, *sees: Token) -> ast.TableRow:
        return ast.TableRow(self._span(meta), self._id(region), tuple(self._id(s) for s in sees))

    def agent_decl(self, meta: Any, name: Token, *assigns: ast.Assign) -> ast.AgentDecl:
        return ast.AgentDecl(self._span(meta), self._id(name), assigns)

    def test_decl(self, meta: Any, desc: Token, *parts: Any) -> ast.TestDecl:
        found: dict[str, Any] = {"agent": None, "see": (), "state": ()}
        for kind, value in parts:
            found[kind] = value
        return ast.TestDecl(
            self._span(meta),
            _unquote(desc),
            found["agent"],
            found["mode"],
            found["see"],
            found["state"],
            found["expect"],
        )

    def test_agent(self, meta: Any, name: Token) -> tuple[str, ast.Ident]:
        return "agent", self._id(name)

    def test_mode(self, meta: Any, name: Token) -> tuple[str, ast.Ident]:
        return "mode", self._id(name)

    def test_see(self, meta: Any, *names: Token) -> tuple[str, tuple[ast.Ident, ...]]:
        return "see", tuple(self._id(n) for n in names)

    def test_state(self, meta: Any, *assigns: ast.Assign) -> tuple[str, tuple[ast.Assign, ...]]:
        return "state", assigns

    def test_expect(self, meta: Any, name: Token) -> tuple[str, ast.Ident]:
        return "expect", self._id(name)

    def property_decl(self, meta: Any, name: Token, e: ex.Expr) -> ast.PropertyDecl:
        return ast.PropertyDecl(self._span(meta), self._id(name), e)

    # --- expressions -----------------------------------------------------------------------------
    def number(self, meta: Any, tok: Token) -> ex.Num:
        return ex.Num(self._span(meta), float(tok), str(tok))

    def number_deg(self, meta: Any, tok: Token) -> ex.Num:
        return ex.Num(self._span(meta), UNITS["deg"].convert(float(tok)), f"{tok} deg", "deg")

    def quantity(self, meta: Any, tok: Token) -> ex.Num:
        number, unit = _QUANTITY.fullmatch(str(tok)).groups()  # type: ignore[union-attr]
        value = UNITS[unit].convert(float(number))
        return ex.Num(self._span(meta), value, f"{number} {unit}", unit)

    def true(self, meta: Any) -> ex.Bool:
        return ex.Bool(self._span(meta), True)

    def false(self, meta: Any) -> ex.Bool:
        return ex.Bool(self._span(meta), False)

    def name(self, meta: Any, tok: Token) -> ex.Name:
        return ex.Name(self._tok(tok), str(tok))

    def call(self, meta: Any, fn: Token, *args: ex.Expr | None) -> ex.Call:
        return ex.Call(self._span(meta), str(fn), tuple(a for a in args if a is not None))

    def in_mode(self, meta: Any, mode: Token) -> ex.InMode:
        return ex.InMode(self._span(meta), str(mode), self._tok(mode))

    def next_(self, meta: Any, e: ex.Expr) -> ex.Next:
        return ex.Next(self._span(meta), e)

    def bound(self, meta: Any, tok: Token) -> ex.Expr:
        if tok.type == "NUMBER":
            return ex.Num(self._tok(tok), float(tok), str(tok))
        return ex.Name(self._tok(tok), str(tok))

    def within(self, meta: Any, eventually: Token | None, n: ex.Expr, e: ex.Expr) -> ex.Within:
        return ex.Within(self._span(meta), n, e, eventually is not None)

    def until(self, meta: Any, hold: ex.Expr, goal: ex.Expr, n: ex.Expr) -> ex.Until:
        return ex.Until(self._span(meta), hold, goal, n)

    def cond(self, meta: Any, then: ex.Expr, test: ex.Expr, orelse: ex.Expr) -> ex.Cond:
        return ex.Cond(self._span(meta), then, test, orelse)

    def implies(self, meta: Any, a: ex.Expr, b: ex.Expr) -> ex.Implies:
        return ex.Implies(self._span(meta), a, b)

    def or_(self, meta: Any, a: ex.Expr, b: ex.Expr) -> ex.Or:
        return ex.Or(self._span(meta), a, b)

    def and_(self, meta: Any, a: ex.Expr, b: ex.Expr) -> ex.And:
        return ex.And(self._span(meta), a, b)

    def not_(self, meta: Any, a: ex.Expr) -> ex.Not:
        return ex.Not(self._span(meta), a)

    def compare(self, meta: Any, *parts: Any) -> ex.Compare:
        operands = tuple(parts[0::2])
        ops = tuple(str(p) for p in parts[1::2])
        return ex.Compare(self._span(meta), ops, operands)  # type: ignore[arg-type]

    def _arith(self, meta: Any, op: ex.ArithOp, a: ex.Expr, b: ex.Expr) -> ex.Arith:
        return ex.Arith(self._span(meta), op, a, b)

    def add(self, meta: Any, a: ex.Expr, b: ex.Expr) -> ex.Arith:
        return self._arith(meta, "+", a, b)

    def sub(self, meta: Any, a: ex.Expr, b: ex.Expr) -> ex.Arith:
        return self._arith(meta, "-", a, b)

    def mul(self, meta: Any, a: ex.Expr, b: ex.Expr) -> ex.Arith:
        return self._arith(meta, "*", a, b)

    def div(self, meta: Any, a: ex.Expr, b: ex.Expr) -> ex.Arith:
        return self._arith(meta, "/", a, b)

    def pow(self, meta: Any, a: ex.Expr, b: ex.Expr) -> ex.Arith:
        return self._arith(meta, "^", a, b)

    def neg(self, meta: Any, a: ex.Expr) -> ex.Neg:
        return ex.Neg(self._span(meta), a)


def _flatten(items: Any) -> tuple[ast.Decl, ...]:
    out: list[ast.Decl] = []
    for item in items:
        if isinstance(item, tuple):
            out.extend(item)
        else:
            out.append(item)
    return tuple(out)
