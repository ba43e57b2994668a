"""Parser tables: grammar text → LALR(1) parser, the analysed tables cached on disk.

Analysing ``grammars/rulec.lark`` (LALR states, lookaheads, the lexer) takes about 0.3 s; loading
the analysed tables takes about 15 ms. The tables are kept in the cache directory of compiled
monitors (``$RULEC_CACHE``, default ``~/.cache/rulec``), in a file named by a key: the sha256 of the
grammar text, the build options, lark's version, Python's version and the file format. A change to
any of them names another file, so tables of another grammar are never read.

A file is one header line (the format, the key, the sha256 of the payload) and the payload: lark's
own serialisation of the parser (``Lark.memo_serialize``: dicts, lists, tuples, strings, numbers),
in :mod:`marshal` form. A file whose header does not name this key, or whose payload does not have
its digest, is ignored and written again. A file is written under a temporary name, then renamed
into place, so a reader never sees half of one. A cache that cannot be read or written is not an
error: the tables are analysed in the process, which is what a read-only installation with a
read-only home does on every run.
"""

from __future__ import annotations

import hashlib
import json
import marshal
import os
import sys
from pathlib import Path
from typing import Any

import lark
from lark import Lark
from lark.grammar import Rule
from lark.lark import _LOAD_ALLOWED_OPTIONS
from lark.lexer import TerminalDef

from rulec import cachefile

FORMAT = "rulec-lalr-1"


def cache_dir() -> Path:
    """The cache directory, that of compiled monitors (:func:`rulec.codegen.loader.cache_dir`)."""
    return Path(os.environ.get("RULEC_CACHE") or Path.home() / ".cache" / "rulec")


def key(grammar: str, build: dict[str, Any]) -> str:
    """The grammar text and the options that shape the tables → the hex sha256 naming them."""
    parts: list[object] = [FORMAT, grammar, sorted(build.items()), lark.__version__]
    parts += [list(sys.version_info[:2]), marshal.version]
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()


def lalr_parser(
    grammar: str, build: dict[str, Any], load: dict[str, Any], directory: Path | None = None
) -> Lark:
    """Grammar text → its parser. ``build``: the options that shape the tables (part of the key,
    JSON values); ``load``: those applied when the tables are loaded (``tree_class``,
    ``propagate_positions``: lark's ``_LOAD_ALLOWED_OPTIONS``). ``directory``: the cache, by default
    :func:`cache_dir`."""
    if unknown := set(load) - _LOAD_ALLOWED_OPTIONS:
        raise ValueError(f"options not applied at load: {sorted(unknown)}")
    table_key = key(grammar, build)
    where = (directory or cache_dir()) / f"lalr-{table_key[:32]}.tables"
    cached = read_tables(where, table_key, load)
    if cached is not None:
        return cached
    parser = Lark(grammar, **build, **load)
    write_tables(where, table_key, parser)
    return parser


def read_tables(path: Path, expected_key: str, load: dict[str, Any]) -> Lark | None:
    """A tables file → the parser it holds, or None if it is absent, unreadable, of another key,
    or not of its digest."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    header, _, payload = data.partition(b"\n")
    digest = hashlib.sha256(payload).hexdigest()
    if header.decode("ascii", "replace").split(" ") != [FORMAT, expected_key, digest]:
        return None
    try:
        tables = marshal.loads(payload)
        loaded: Lark = Lark._load_from_dict(  # type: ignore[no-untyped-call]
            tables["data"], tables["memo"], **load
        )
    except (ValueError, EOFError, TypeError, KeyError):  # a payload of another lark version
        return None
    return loaded


def write_tables(path: Path, table_key: str, parser: Lark) -> None:
    """Store the parser's tables under ``path`` (atomically); a cache that cannot be written is
    left as it is."""
    data, memo = parser.memo_serialize([TerminalDef, Rule])
    data["options"] = {k: v for k, v in data["options"].items() if k not in _LOAD_ALLOWED_OPTIONS}
    try:
        payload = marshal.dumps({"data": data, "memo": memo})
    except ValueError:  # a value of a type marshal does not take (another lark version)
        return
    header = f"{FORMAT} {table_key} {hashlib.sha256(payload).hexdigest()}\n".encode("ascii")
    cachefile.store(path, header + payload, ".lalr-")
