"""Load a monitor: ruleset file → imported generated package, compiled on demand.

The committed package ``ROOT/generated/STEM`` (ROOT the parent of the ruleset's directory) is
imported when its files equal what the compiler produces now; otherwise the package is written to
a cache directory keyed by the hash of the generated files (``$RULEC_CACHE``, default
``~/.cache/rulec``) and imported from there. Packages are imported under a unique module name, so
two versions of one ruleset can coexist in a process.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType

from rulec.codegen import display_path, generate, write
from rulec.model.ir import Model
from rulec.pipeline import load


def cache_dir() -> Path:
    """Where compiled monitors are cached."""
    return Path(os.environ.get("RULEC_CACHE") or Path.home() / ".cache" / "rulec")


def fingerprint(files: dict[str, str]) -> str:
    """A short hash of a generated package's files."""
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    return h.hexdigest()[:16]


def _matches(directory: Path, files: dict[str, str]) -> bool:
    return all(
        (directory / n).is_file() and (directory / n).read_text(encoding="utf-8") == t
        for n, t in files.items()
    )


def _import(directory: Path, module_name: str) -> ModuleType:
    # one module per folder: equal files in two folders (the committed package, a cache) stay apart
    where = hashlib.sha256(str(directory.resolve()).encode()).hexdigest()[:8]
    module_name = f"{module_name}_{where}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(
        module_name, directory / "__init__.py", submodule_search_locations=[str(directory)]
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[module_name]
        raise
    return module


def _write_cached(files: dict[str, str], key: str, stem: str) -> Path:
    target = cache_dir() / f"{stem}-{key}"
    if _matches(target, files):
        return target
    cache_dir().mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{stem}-", dir=cache_dir()))
    write(files, tmp)
    try:
        tmp.rename(target)
    except OSError:  # another process won the race, or a stale directory is in the way
        if not _matches(target, files):
            write(files, target)
    return target


def load_monitor(path: str | Path) -> ModuleType:
    """A ruleset file → its monitor package (committed if up to date, else compiled to cache)."""
    rules = Path(path).resolve()
    root = rules.parent.parent
    committed = root / "generated" / rules.stem
    files = generate(load(path), display_path(rules, root))
    key = fingerprint(files)
    name = f"rulec_monitor_{key}"
    if _matches(committed, files):
        return _import(committed, name)
    return _import(_write_cached(files, key, rules.stem), name)


def load_model_monitor(model: Model) -> ModuleType:
    """A Model → its monitor package, compiled to the cache and imported."""
    files = generate(model, display_path(model.file))
    key = fingerprint(files)
    return _import(_write_cached(files, key, model.name), f"rulec_monitor_{key}")
