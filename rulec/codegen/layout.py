"""A small layout engine for printed Python: documents that fit in a line or break in brackets.

A document is a ``str`` (never broken), a :class:`Group` (bracketed items: flat ``open a, b close``
or one item per line), or a :class:`Cat` (a prefix glued to a document). :func:`statement` lays a
document out after a target within the line length, so generated code passes ``ruff check``.
"""

from __future__ import annotations

from dataclasses import dataclass

WIDTH = 100
INDENT = "    "


@dataclass(frozen=True)
class Group:
    """Items between brackets. Broken, each item is on its own line followed by ``sep`` stripped.

    ``flat_open``/``flat_close`` are used when the group fits on one line (a binary operation
    needs no parentheses there unless precedence asks for them).
    """

    open: str
    items: tuple[Doc, ...]
    close: str
    sep: str = ", "
    flat_open: str | None = None
    flat_close: str | None = None
    trailing: bool = True  # a trailing separator after the last item when broken


@dataclass(frozen=True)
class Cat:
    """``prefix`` followed by ``doc`` on the same line."""

    prefix: str
    doc: Doc


Doc = str | Group | Cat


def flat(doc: Doc) -> str:
    """The one-line text of a document."""
    if isinstance(doc, str):
        return doc
    if isinstance(doc, Cat):
        return doc.prefix + flat(doc.doc)
    op = doc.open if doc.flat_open is None else doc.flat_open
    cl = doc.close if doc.flat_close is None else doc.flat_close
    return op + doc.sep.join(flat(i) for i in doc.items) + cl


def lines(doc: Doc, indent: str, col: int, trail: int = 0) -> list[str]:
    """Lay out ``doc`` starting at column ``col`` of a line indented by ``indent``.

    The first returned string continues the current line; the others are whole lines. ``trail``
    characters will follow the document on its last line.
    """
    text = flat(doc)
    if col + len(text) + trail <= WIDTH or isinstance(doc, str):
        return [text]
    if isinstance(doc, Cat):
        rest = lines(doc.doc, indent, col + len(doc.prefix), trail)
        return [doc.prefix + rest[0], *rest[1:]]
    inner = indent + INDENT
    sep = doc.sep.rstrip()
    out = [doc.open]
    for k, item in enumerate(doc.items):
        end = sep if (doc.trailing or k < len(doc.items) - 1) else ""
        item_lines = lines(item, inner, len(inner), len(end))
        item_lines[-1] += end
        out.append(inner + item_lines[0])
        out += item_lines[1:]
    out.append(indent + doc.close)
    return out


def statement(head: str, doc: Doc, indent: str, tail: str = "") -> list[str]:
    """``head`` + ``doc`` + ``tail`` as indented lines, ``doc`` broken if it does not fit."""
    body = lines(doc, indent, len(indent) + len(head), len(tail))
    body[0] = indent + head + body[0]
    body[-1] += tail
    return body


def comment_line(indent: str, note: str) -> str:
    """``# note`` at ``indent``, shortened with ``...`` to fit the line length."""
    line = f"{indent}# {note}"
    return line if len(line) <= WIDTH else line[: WIDTH - 3] + "..."
