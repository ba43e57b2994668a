"""Names in generated code: every name taken from a ruleset gets a prefix for its kind.

Ruleset identifiers are ``[A-Za-z_][A-Za-z0-9_]*`` and may be Python keywords or builtins
(``class``, ``len``), or names the generated code uses itself (``np``, ``P``, ``out``). In
generated code each one is printed behind a prefix that no fixed name of the generated code
starts with (fixed local names are upper case or start with ``_``, ``k``, ``o``), and no prefix
is a prefix of another, so mangled names can neither be keywords nor collide. Names as *data*
(``MODES = ('class', ...)``) are printed with :func:`text`, which escapes everything.
"""

from __future__ import annotations

import json

PREFIX = {
    "let": "let_",
    "event": "ev_",
    "region": "s_",
    "condition": "c_",
    "unit": "e_",
    "guard": "g_",
    "none": "none_",  # no rule before this one (in its mode) is enabled
    "mode": "mode_",
}


def local(kind: str, name: str) -> str:
    """The generated-code identifier of a ruleset name of ``kind``."""
    return PREFIX[kind] + name


ESCAPES = {'"': '\\"', "\\": "\\\\", "\n": "\\n", "\r": "\\r", "\t": "\\t"}


def text(value: str) -> str:
    """A string from a ruleset as a double-quoted Python literal: ASCII only, all escaped."""
    out = []
    for ch in value:
        code = ord(ch)
        if ch in ESCAPES:
            out.append(ESCAPES[ch])
        elif 32 <= code < 127:
            out.append(ch)
        elif code < 0x100:
            out.append(f"\\x{code:02x}")
        elif code < 0x10000:
            out.append(f"\\u{code:04x}")
        else:
            out.append(f"\\U{code:08x}")
    return '"' + "".join(out) + '"'


def comment(value: str) -> str:
    """A string from a ruleset made safe to put in a ``#`` comment (one line, ASCII)."""
    return json.dumps(value, ensure_ascii=True)[1:-1]
