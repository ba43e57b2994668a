"""`rulec init NAME`: from nothing to a first verdict with the commands the docs give, a ruleset
with one of each construct, and a folder that holds anything is never written into."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rulec.cli import main
from rulec.init import RULES, ruleset_name
from rulec.syntax.parser import KEYWORDS

ROOT = Path(__file__).resolve().parent.parent


def _shell(command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """``command`` in sh, ``rulec`` being this tree's code (not an installed copy)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NO_COLOR": "1"}
    env.pop("FORCE_COLOR", None)
    script = f'rulec() {{ "{sys.executable}" -m rulec "$@"; }}\nset -e\n{command}\n'
    return subprocess.run(
        ["sh", "-c", script], cwd=cwd, env=env, capture_output=True, text=True, timeout=240
    )


def test_init_check_test_simulate(tmp_path: Path) -> None:
    run = _shell(
        "rulec init demo && cd demo && rulec fmt --check *.rules && rulec check *.rules && "
        "rulec test *.rules && rulec simulate *.toml",
        tmp_path,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    out = run.stdout
    assert "demo.rules (demo): ok: 0 errors, 0 warnings, 2 notes" in out  # clean: not even warnings
    assert out.count("property-proved") == 2
    assert "4 passed, 0 failed" in out
    assert "expectations met" in out and re.search(r"\nA +- +misbehaving\n", out)
    assert re.search(r"\nB flagged misbehaving from period \d+ \(\d+ s\) by A\n", out)
    assert "Traceback" not in run.stderr and "warning" not in run.stderr
    assert (tmp_path / "demo" / "out" / "report.html").is_file()


def test_the_ruleset_has_one_of_each_construct() -> None:
    lines = [line.split("#")[0].strip() for line in RULES.splitlines()]
    firsts = {line.split()[0] for line in lines if line}
    for word in ("ruleset", "param", "require", "period", "accuracy", "state", "input", "pose"):
        assert word in firsts, word
    for word in ("dynamics", "region", "event", "mode", "rule", "visibility", "agent", "test"):
        assert word in firsts, word
    assert "property" in firsts
    assert re.search(r"param \w+ = [\d.]+ (m/s|m|deg/s)\b", RULES)  # units
    assert re.search(r"\bmode \w+ +initial \{ \w+ = ", RULES)  # a law


def test_init_refuses_a_folder_that_holds_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    full = tmp_path / "full"
    full.mkdir()
    (full / ".hidden").write_text("mine")
    assert main(["init", str(full)]) == 2
    assert "is not empty" in capsys.readouterr().err
    assert [p.name for p in full.iterdir()] == [".hidden"]
    afile = tmp_path / "afile"
    afile.write_text("mine")
    assert main(["init", str(afile)]) == 2 and afile.read_text() == "mine"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["init", str(empty)]) == 0
    assert sorted(p.name for p in empty.iterdir()) == ["empty.rules", "empty.toml"]
    assert main(["init", str(empty)]) == 2  # the second time, it holds the first


@pytest.mark.parametrize(
    ("folder", "name"),
    [("demo", "demo"), ("my-robots", "my_robots"), ("2go", "_2go"), ("mode", "mode_rules"),
     ("class", "class_rules"), ("été", "_t_")],
)  # fmt: skip
def test_the_folder_names_a_ruleset_the_language_accepts(folder: str, name: str) -> None:
    got = ruleset_name(folder)
    assert got == name
    assert re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", got) and got not in KEYWORDS
