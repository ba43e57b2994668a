"""The monitor package that check runs: Model → the imported generated package, generated only when
the cache holds none for the same ruleset and compiler.

The detectability search runs the ruleset's generated monitor. Generating it (jinja2 and the
templates) costs about 50 ms a run; the package it gives is already in the cache of compiled
monitors (:func:`rulec.codegen.loader.load_model_monitor` writes it there). This module finds it
again from a key of what the generated text depends on: the ruleset's text (its sha256), its path
and the working directory (generated code names its source by a path relative to it), and the
compiler, as the path, size and modification time of every file of the rulec package (sources,
templates, grammar) and of jinja2's.

The key names a small file, ``check-<key>.json`` in the cache, that holds the package's directory
and the sha256 of its files. The package is imported from there only if its files still have that
digest; otherwise (no file, another digest, an unreadable cache) it is generated as before and the
file written again. A cache that cannot be written is not an error: the package is written to a
temporary folder for the run.
"""

from __future__ import annotations

import atexit
import hashlib
import importlib.util
import json
import os
import shutil
import sys
import tempfile
from importlib.machinery import ModuleSpec
from pathlib import Path
from types import ModuleType

from rulec import cachefile
from rulec.model.ir import Model
from rulec.syntax.tables import cache_dir

PACKAGE = Path(__file__).resolve().parent.parent
SUFFIXES = (".py", ".j2", ".lark")


def compiler_stamp(root: Path = PACKAGE) -> str | None:
    """The path, size and modification time of the compiler's files under ``root`` (and of
    jinja2's) → a hash; None if ``root`` holds no Python file (a package read from a zip file:
    nothing to stamp, so nothing is found again)."""
    h = hashlib.sha256()
    files = []
    for folder, subfolders, names in os.walk(root):
        subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
        files += [os.path.join(folder, n) for n in sorted(names) if n.endswith(SUFFIXES)]
    if not any(f.endswith(".py") for f in files):
        return None
    spec = importlib.util.find_spec("jinja2")
    files += [spec.origin] if spec is not None and spec.origin is not None else []
    for f in files:
        st = os.stat(f)
        h.update(f"{f}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def key(model: Model) -> str | None:
    """A Model → the key of its generated package: ruleset text, paths, compiler (None if the
    compiler cannot be stamped)."""
    stamp = compiler_stamp()
    if stamp is None:
        return None
    parts = [model.source_sha256, model.file, os.getcwd(), stamp, sys.version]
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()[:32]


def digest(directory: Path) -> str:
    """A package directory → the sha256 of its files' names and bytes."""
    h = hashlib.sha256()
    for p in sorted(directory.glob("*.py")):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def monitor_package(model: Model) -> ModuleType:
    """A Model → its monitor package, imported from the cache when the key finds it whole, else
    generated (:func:`rulec.codegen.loader.load_model_monitor`) and the key's file written."""
    from rulec.codegen.loader import load_model_monitor

    found_by = key(model)
    index = None if found_by is None else cache_dir() / f"check-{found_by}.json"
    found = None if index is None else _cached(index)
    if found is not None:
        return found
    try:
        module = load_model_monitor(model)
    except OSError:  # a cache that cannot be written: the package in a folder of this run's
        return _temporary(model)
    if index is not None:
        _remember(index, module)
    return module


def _temporary(model: Model) -> ModuleType:
    """A Model → its monitor package written to a temporary folder (removed at exit) and
    imported."""
    from rulec.codegen import display_path, generate, write
    from rulec.codegen.loader import _import, fingerprint

    files = generate(model, display_path(model.file))
    folder = Path(tempfile.mkdtemp(prefix="rulec-check-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    write(files, folder)
    return _import(folder, f"rulec_monitor_{fingerprint(files)}")


def _cached(index: Path) -> ModuleType | None:
    try:
        entry = json.loads(index.read_text(encoding="utf-8"))
        directory, name = Path(entry["directory"]), str(entry["module"])
        if digest(directory) != entry["digest"] or not (directory / "__init__.py").is_file():
            return None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(
        name, directory / "__init__.py", submodule_search_locations=[str(directory)]
    )
    return None if spec is None else _load(spec, name)


def _load(spec: ModuleSpec, name: str) -> ModuleType:
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _remember(index: Path, module: ModuleType) -> None:
    if module.__file__ is None:
        return
    directory = Path(module.__file__).parent
    entry = {"directory": str(directory), "module": module.__name__, "digest": digest(directory)}
    cachefile.store(index, json.dumps(entry).encode("utf-8"), ".check-")
