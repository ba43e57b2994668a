"""The monitor package check runs, found again in the cache (rulec.checker.package).

The oracle is the package generated afresh (rulec.codegen.generate, as written by
rulec.codegen.loader): what is imported from the cache has its files byte for byte, and check's
findings are those of a run that generated it. Mutants killed: the package imported without its
digest checked (``test_a_package_edited_in_the_cache_...``), a key without the ruleset's text
(``test_an_edited_ruleset_...``), a compiler stamp without the modification times
(``test_the_compiler_stamp_...``), the key's file never read (``test_the_second_run_...``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from conftest import BASE, ROOT

from rulec.api import check_file
from rulec.checker import package
from rulec.codegen import display_path, generate
from rulec.pipeline import load


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("RULEC_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _ruleset(tmp_path: Path, extra: str = "") -> Path:
    """BASE with a comment of its own, so that its package is not imported yet in this process."""
    path = tmp_path / f"r{uuid.uuid4().hex[:8]}.rules"
    path.write_text(BASE + f"\n# {uuid.uuid4().hex}\n" + extra, encoding="utf-8")
    return path


def _files(module: object) -> dict[str, str]:
    folder = Path(str(getattr(module, "__file__", ""))).parent
    return {p.name: p.read_text(encoding="utf-8") for p in sorted(folder.glob("*.py"))}


def _forget(module: object) -> None:
    """Drop a package and its submodules from sys.modules, as a new process would not have them."""
    name = str(getattr(module, "__name__", ""))
    for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
        del sys.modules[key]


def test_the_second_run_imports_the_package_the_first_generated(
    tmp_path: Path, cache: Path
) -> None:
    model = load(_ruleset(tmp_path))
    first = package.monitor_package(model)
    [index] = cache.glob("check-*.json")
    assert index.name == f"check-{package.key(model)}.json"
    expected = generate(model, display_path(model.file))
    assert _files(first) == expected
    _forget(first)
    again = package._cached(index)  # what a new process finds from the key alone
    assert again is not None and again is not first and _files(again) == expected
    # another ruleset's package filed under this key: what is imported is what the file names
    other = package.monitor_package(load(_ruleset(tmp_path)))
    _forget(other)
    _forget(again)
    package._remember(index, other)
    assert _files(package.monitor_package(model)) == _files(other) != expected


def test_a_package_edited_in_the_cache_is_generated_again(tmp_path: Path, cache: Path) -> None:
    model = load(_ruleset(tmp_path))
    first = package.monitor_package(model)
    folder = Path(str(first.__file__)).parent
    _forget(first)
    with (folder / "scalar.py").open("a", encoding="utf-8") as f:
        f.write("\nEDITED = True\n")
    again = package.monitor_package(model)
    assert not hasattr(again.scalar, "EDITED")
    assert _files(again) == generate(model, display_path(model.file))


def test_an_edited_ruleset_gets_its_own_package(tmp_path: Path, cache: Path) -> None:
    path = _ruleset(tmp_path)
    before = package.monitor_package(load(path))
    assert "r = 100" in BASE
    path.write_text(
        path.read_text(encoding="utf-8").replace("r = 100", "r = 130"), encoding="utf-8"
    )
    model = load(path)
    after = package.monitor_package(model)
    assert after is not before and _files(after) == generate(model, display_path(model.file))
    assert len(list(cache.glob("check-*.json"))) == 2


def test_the_compiler_stamp_follows_every_file_of_the_compiler(tmp_path: Path) -> None:
    (tmp_path / "codegen" / "templates").mkdir(parents=True)
    template = tmp_path / "codegen" / "templates" / "core.py.j2"
    template.write_text("a", encoding="utf-8")
    (tmp_path / "grammar.lark").write_text("b", encoding="utf-8")
    (tmp_path / "generate.py").write_text("c", encoding="utf-8")
    stamps = {package.compiler_stamp(tmp_path)}
    os.utime(template, ns=(1, 1))  # same size, another time
    stamps.add(package.compiler_stamp(tmp_path))
    template.write_text("ab", encoding="utf-8")
    stamps.add(package.compiler_stamp(tmp_path))
    (tmp_path / "new.py").write_text("", encoding="utf-8")
    stamps.add(package.compiler_stamp(tmp_path))
    assert len(stamps) == 4


def test_a_key_file_that_cannot_be_written_is_no_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder", encoding="utf-8")
    package._remember(blocker / "cache" / "check-x.json", package)
    assert sorted(tmp_path.iterdir()) == [blocker]


def test_a_cache_that_cannot_be_written_still_checks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = ROOT / "rulesets" / "example1.rules"
    monkeypatch.setenv("RULEC_CACHE", str(tmp_path / "cache"))
    expected = check_file(path).to_json()
    blocker = tmp_path / "file"
    blocker.write_text("not a folder", encoding="utf-8")
    monkeypatch.setenv("RULEC_CACHE", str(blocker / "cache"))
    model = load(_ruleset(tmp_path))
    made = package.monitor_package(model)  # written to a temporary folder
    assert _files(made) == generate(model, display_path(model.file))
    assert check_file(path).to_json() == expected


@pytest.mark.parametrize("name", ["example1", "planet"])
def test_check_finds_the_same_with_the_package_from_the_cache(name: str, cache: Path) -> None:
    path = ROOT / "rulesets" / f"{name}.rules"
    generated = check_file(path).to_json()  # generates the package, writes the key's file
    assert list(cache.glob("check-*.json"))
    assert check_file(path).to_json() == generated


def test_a_compiler_without_files_to_stamp_is_never_found_again(tmp_path: Path) -> None:
    assert package.compiler_stamp(tmp_path) is None  # nothing under it: no key, always generated
    (tmp_path / "x.py").write_text("", encoding="utf-8")
    assert package.compiler_stamp(tmp_path) is not None


UNNEEDED = ("jinja2", "numba", "networkx", "rulec.runtime.monitor", "rulec.sim")
UNNEEDED += ("rulec.codegen.render",)
"""What `rulec check` has no use for once the cache holds the ruleset's package."""


def test_check_loads_only_what_it_needs(tmp_path: Path) -> None:
    """Two `rulec check` processes on one cache folder: the first generates the package (and
    imports jinja2), the second imports none of UNNEEDED. Kills an eager import of the runtime
    in ``rulec/__init__.py`` or ``rulec/runtime/__init__.py``, of the templates in
    ``rulec/codegen/__init__.py``, and a package never found again."""
    code = (
        "import sys\n"
        "from rulec.cli import main\n"
        f"status = main(['check', {str(ROOT / 'rulesets' / 'example1.rules')!r}])\n"
        f"print(sorted(m for m in {UNNEEDED!r} if m in sys.modules), status)\n"
    )
    env = {**os.environ, "RULEC_CACHE": str(tmp_path / "cache"), "PYTHONPATH": str(ROOT)}
    runs = [
        subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        ).stdout.splitlines()[-1]
        for _ in range(2)
    ]
    assert runs == ["['jinja2', 'rulec.codegen.render'] 0", "[] 0"]
