"""Format: rules text → the same ruleset in the canonical layout, its comments kept (``rulec fmt``).

The layout is the printer's (:mod:`rulec.syntax.printer`): one declaration per line, blocks with one
item per line indented by two spaces. What the AST does not hold is carried over from the text:

- comments. A comment that ends a line of code stays at the end of the printed line that holds the
  code before it (after a block written on one line: at the end of the block's first line); a
  comment on a line of its own goes before the printed line that holds (or follows) its place, at
  that line's indentation. A printed line that collects several comments (a declaration written
  over several lines, printed on one) keeps the last at its end if it ended a line of code, and
  puts the others on lines of their own before it. Comments are kept word for word, trailing spaces
  aside, in their order.
- formulas too long for a line are cut before their operators (:func:`printer.print_decl_lines`).
- blank lines: one where the text had one or more between two declarations, comments or block
  items; none right after a `{` or before a `}`.
- the grouping of parameters: `param a = 1, b = 2` stays one line, unless a comment stands between
  the two.

Comments that end consecutive lines are aligned one column past the longest of those lines.
Formatting is idempotent, and :func:`format_text` checks what it returns: the text parses to the
same AST (spans aside) and holds the same comments, or it is refused with an error.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import tempfile
from bisect import bisect_right
from dataclasses import dataclass, field
from pathlib import Path

from rulec.diagnostics import Diagnostic, Span
from rulec.syntax import ast
from rulec.syntax.parser import parse
from rulec.syntax.printer import print_decl_lines, print_header, print_params

# A string or a comment of the language (grammars/rulec.lark: STRING, COMMENT); strings first, so
# that a `#` inside a string is not a comment.
_STRING_OR_COMMENT = re.compile(r'"[^"\\\n]*(?:\\.[^"\\\n]*)*"|#[^\n]*')
_BLANK_LINE = re.compile(r"\n[ \t\r\f\v]*\n")
_WORD = re.compile(r"\S")


@dataclass(frozen=True)
class Comment:
    """A comment of the source: its offset, its text (trailing spaces removed) and, for one that
    ends a line of code, the offset of the last character of that code."""

    start: int
    text: str
    after_code: int | None


def comments(text: str) -> list[Comment]:
    """Every comment of ``text`` (which parses), in order."""
    found = []
    for m in _STRING_OR_COMMENT.finditer(text):
        if m.group().startswith("#"):
            line_start = text.rfind("\n", 0, m.start()) + 1
            code = text[line_start : m.start()].rstrip()
            after = line_start + len(code) - 1 if code else None
            found.append(Comment(m.start(), m.group().rstrip(), after))
    return found


def comment_texts(text: str) -> list[str]:
    """The texts of the comments of ``text``, in order (trailing spaces removed)."""
    return [c.text for c in comments(text)]


def _code_view(text: str, found: list[Comment]) -> str:
    """``text`` with every comment blanked out by spaces (offsets unchanged)."""
    chars = list(text)
    for c in found:
        end = c.start + len(c.text)
        chars[c.start : end] = " " * (end - c.start)
    return "".join(chars)


@dataclass
class _Line:
    """A printed line of code and the place of the source it was printed from."""

    anchor: int  # offset of the source's first character of this line
    indent: int
    text: str
    opens: bool = False  # a block's first line, ending in `{`
    closes: bool = False  # a block's `}`
    continues: bool = False  # the next part of a formula cut over several lines
    header: _Line | None = None  # a `}` of a block written on one line: the block's first line
    end: int = 0  # offset after the source's last character of code of this line
    before: list[Comment] = field(default_factory=list)
    trailing: list[Comment] = field(default_factory=list)


class _Offsets:
    def __init__(self, text: str) -> None:
        self.starts = [0] + [m.end() for m in re.finditer("\n", text)]

    def of(self, line: int, column: int) -> int:
        return self.starts[line - 1] + column - 1

    def start(self, span: Span) -> int:
        return self.of(span.line, span.column)

    def end(self, span: Span) -> int:
        return self.of(span.end_line, span.end_column)


def _item_anchors(d: ast.Decl, code: str, at: _Offsets) -> list[int] | None:
    """Where the items of a declaration printed as a block start in the source, one printed line
    each; None for a declaration printed on one line."""
    match d:
        case ast.Dynamics(equations=items) | ast.ModeDecl(assigns=items):
            return [at.start(i.span) for i in items]
        case ast.AgentDecl(assigns=items):
            return [at.start(i.span) for i in items]
        case ast.TableVisibility(rows=items):
            return [at.start(i.span) for i in items]
        case ast.TestDecl():  # one line of items: from the first word after the description's `{`
            string = _STRING_OR_COMMENT.search(code, at.start(d.span))
            assert string is not None and string.group().startswith('"')
            first = _WORD.search(code, code.index("{", string.end()) + 1)
            assert first is not None
            return [first.start()]
    return None


def _lines(tree: ast.Ruleset, text: str, code: str, found: list[Comment]) -> list[_Line]:
    """The printed lines of ``tree``, each with the offset in ``text`` where its code starts."""
    at = _Offsets(text)
    first = _WORD.search(code)
    assert first is not None
    lines = [_Line(first.start(), 0, print_header(tree))]
    decls = list(tree.decls)
    i = 0
    while i < len(decls):
        d = decls[i]
        if isinstance(d, ast.ParamItem):
            group = [d]
            while (
                i + 1 < len(decls)
                and isinstance(nxt := decls[i + 1], ast.ParamItem)
                and _joined(code, at.end(group[-1].span), at.start(nxt.span), found)
            ):
                group.append(nxt)
                i += 1
            start = at.start(d.span)
            keyword = code.rfind("param", 0, start)  # the item's `param`, unless a `,` is between
            if keyword >= 0 and not code[keyword + len("param") : start].strip():
                start = keyword
            lines.append(_Line(start, 0, print_params(group)))
            i += 1
            continue
        printed_lines = print_decl_lines(d)
        printed = [text for text, _, _ in printed_lines]
        start, end = at.start(d.span), at.end(d.span)
        anchors = _item_anchors(d, code, at)
        if len(printed) == 1:
            lines.append(_Line(start, 0, printed[0]))
        elif anchors is None:  # a formula cut before its operators
            lines.append(_Line(start, 0, printed[0]))
            for text, operand, op in printed_lines[1:]:
                assert operand is not None and op is not None
                before = at.start(operand.span)
                keyword = code.rfind(op, lines[-1].anchor, before)
                anchor = keyword if keyword > lines[-1].anchor else before
                indent = len(text) - len(text.lstrip(" "))
                lines.append(_Line(anchor, indent, text[indent:], continues=True))
        else:
            assert len(printed) == len(anchors) + 2, printed
            assert code[end - 1] == "}", code[start:end]
            header = _Line(start, 0, printed[0], opens=True)
            lines.append(header)
            for anchor, item in zip(anchors, printed[1:-1], strict=True):
                lines.append(_Line(anchor, 2, item.removeprefix("  ")))
            one_line = "\n" not in text[start:end]  # a comment after it is about the whole block
            lines.append(_Line(end - 1, 0, "}", closes=True, header=header if one_line else None))
        i += 1
    for this, following in zip(lines, [*lines[1:], None], strict=True):
        stop = following.anchor if following is not None else len(code)
        this.end = this.anchor + len(code[this.anchor : stop].rstrip())
    return lines


def _joined(code: str, end: int, start: int, found: list[Comment]) -> bool:
    """Whether two parameters are items of one `param` declaration with no comment between them."""
    if code[end:start].strip() != ",":
        return False
    return not any(end <= c.start < start for c in found)


def _place(lines: list[_Line], found: list[Comment]) -> list[Comment]:
    """Attach each comment to a printed line; return those that go after the last line."""
    anchors = [line.anchor for line in lines]
    at_end = []
    for c in found:
        if c.after_code is not None:
            line = lines[bisect_right(anchors, c.after_code) - 1]
            (line.header or line).trailing.append(c)
            continue
        k = bisect_right(anchors, c.start) - 1  # the last line starting before the comment
        if k >= 0 and c.start < lines[k].end:
            lines[k].before.append(c)  # inside a line printed from several
        elif k + 1 < len(lines):
            lines[k + 1].before.append(c)
        else:
            at_end.append(c)
    for line in lines:  # only the line's last comment can stay at its end; the others go before
        attached = sorted(line.before + line.trailing, key=lambda c: c.start)
        last = attached[-1:] if line.trailing and attached[-1] is line.trailing[-1] else []
        line.before, line.trailing = attached[: len(attached) - len(last)], last
    return at_end


@dataclass
class _Out:
    """A line of the result: its text, its trailing comment and the source it comes from."""

    text: str
    comment: str | None
    start: int
    end: int
    opens: bool = False
    closes: bool = False
    continues: bool = False


def _layout(text: str, lines: list[_Line], at_end: list[Comment]) -> str:
    out: list[_Out] = []
    for line in lines:
        indent = " " * line.indent
        own = " " * (line.indent + (2 if line.closes else 0))
        for c in line.before:
            out.append(_Out(own + c.text, None, c.start, c.start + len(c.text)))
        comment = line.trailing[0] if line.trailing else None
        end = max(line.end, comment.start + len(comment.text) if comment else 0)
        out.append(
            _Out(
                indent + line.text,
                comment.text if comment else None,
                line.anchor,
                end,
                line.opens,
                line.closes,
                line.continues,
            )
        )
    out += [_Out(c.text, None, c.start, c.start + len(c.text)) for c in at_end]
    blank = [
        i > 0
        and not out[i - 1].opens
        and not o.closes
        and not o.continues
        and out[i - 1].end <= o.start
        and _BLANK_LINE.search(text, out[i - 1].end, o.start) is not None
        for i, o in enumerate(out)
    ]
    result: list[str] = []
    i = 0
    while i < len(out):
        if out[i].comment is None:
            result += [""] * blank[i] + [out[i].text]
            i += 1
            continue
        j = i + 1  # consecutive lines that end in a comment: their comments align
        while j < len(out) and out[j].comment is not None and not blank[j]:
            j += 1
        column = max(len(o.text) for o in out[i:j]) + 2
        for k in range(i, j):
            result += [""] * blank[k] + [out[k].text.ljust(column) + str(out[k].comment)]
        i = j
    return "\n".join(result) + "\n"


@dataclass(frozen=True)
class Formatted:
    """The result of formatting a text: the text, or why there is none."""

    text: str | None
    diagnostics: tuple[Diagnostic, ...] = ()


def format_text(text: str, file: str = "<string>") -> Formatted:
    """Rules text → its canonical layout, comments kept. Text that does not parse gives its syntax
    diagnostics and no text."""
    tree, diags = parse(text, file)
    errors = tuple(d for d in diags if d.severity == "error")
    if tree is None or errors:
        return Formatted(None, errors or tuple(diags))
    found = comments(text)
    code = _code_view(text, found)
    lines = _lines(tree, text, code, found)
    at_end = _place(lines, found)
    result = _layout(text, lines, at_end)
    again, problems = parse(result, file)
    if again != tree or problems or comment_texts(result) != [c.text for c in found]:
        why = "the result would not parse to the same ruleset with the same comments"
        message = f"cannot format this file ({why}); it is left as it is"
        return Formatted(None, (Diagnostic("format", "error", message, tree.span),))
    if _errors_of(text, file) != _errors_of(result, file):
        # The layout spells out what the analyser reads (`(10 deg) ^ x` for `10 deg ^ x`, which
        # it reports as an error): formatting would silently mend the file.
        why = "the result would not have the same errors"
        message = f"cannot format this file ({why}); it is left as it is"
        return Formatted(None, (Diagnostic("format", "error", message, tree.span),))
    return Formatted(result)


def _errors_of(text: str, file: str) -> set[str]:
    """The kinds of the front end's errors of a text (their messages quote the text as written,
    which the layout may space differently)."""
    from rulec.pipeline import front_end_text

    fe = front_end_text(text, file)
    return {d.code for d in fe.diagnostics if d.severity == "error"}


def write_atomically(path: Path, text: str) -> None:
    """Replace the file at ``path`` (a link: the file it points to) by ``text``, all or nothing: the
    text goes to a temporary file beside it, which then takes its name and its permissions."""
    target = path.resolve()
    mode = stat.S_IMODE(target.stat().st_mode)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(text.encode("utf-8"))
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
