"""What ``rulec check`` does to start faster leaves the process as it found it: the garbage
collector's state, the ``regex`` module importable, the stages' modules those the check uses."""

from __future__ import annotations

import gc
import subprocess
import sys
from pathlib import Path

import pytest

import rulec.checker
from rulec.cli import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = str(ROOT / "rulesets" / "example1.rules")


@pytest.mark.parametrize("enabled", [True, False])
def test_check_leaves_the_collector_enabled_or_not_as_it_was(
    enabled: bool, capsys: pytest.CaptureFixture[str]
) -> None:
    """Mutants killed: the collector enabled unconditionally at the end, or never again."""
    was = gc.isenabled()
    (gc.enable if enabled else gc.disable)()
    try:
        assert main(["check", "--static-only", EXAMPLE]) == 0
        assert gc.isenabled() is enabled
    finally:
        gc.unfreeze()
        (gc.enable if was else gc.disable)()
    assert "ok: 0 errors" in capsys.readouterr().out


def test_lark_imported_by_check_leaves_regex_importable() -> None:
    """A fresh interpreter: lark loads without ``regex``, which imports normally afterwards.
    Mutant killed: the placeholder for ``regex`` left in ``sys.modules``."""
    pytest.importorskip("regex")
    code = (
        "import sys; from rulec.cli import _import_lark; _import_lark(); import lark.utils; "
        "assert not lark.utils._has_regex; import regex; print(regex.__name__)"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert (run.returncode, run.stdout, run.stderr) == (0, "regex\n", "")


def test_the_stages_loaded_ahead_are_every_checker_module_check_model_imports() -> None:
    """The modules :func:`rulec.checker.load_stages` imports are those ``check_model`` names.
    Mutant killed: a stage dropped from ``STAGES``."""
    source = Path(rulec.checker.__file__).read_text(encoding="utf-8")
    body = source.split("def check_model(", 1)[1].split('"""', 2)[2].split("\n\n")[0]
    named = set()
    for line in body.splitlines():
        line = line.strip()
        if line.startswith("from rulec.checker import "):
            named |= {n.strip() for n in line.removeprefix("from rulec.checker import ").split(",")}
        elif line.startswith("from rulec.checker."):
            named.add(line.split()[1].removeprefix("rulec.checker."))
    assert named == set(rulec.checker.STAGES)
