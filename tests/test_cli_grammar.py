"""One grammar for every command: -V/--version, -o/--out wherever a command writes, the exit
status of each command (0 fine, 1 the input has errors, 2 usage or I/O)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

import rulec
from rulec.cli import _parser, main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE1 = str(ROOT / "rulesets" / "example1.rules")
WRITERS = {"compile", "graph", "simulate", "campaign", "replay", "node", "keys"}


def _commands() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


@pytest.mark.parametrize("flag", ["-V", "--version"])
def test_version(flag: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([flag])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"rulec {rulec.__version__}"


def test_every_command_that_writes_takes_o_and_out() -> None:
    commands = _commands()
    writing = {
        name
        for name, p in commands.items()
        if any(a.dest in ("out", "log") for a in p._actions if a.option_strings)
    }
    assert writing >= WRITERS
    for name in writing:
        (out,) = (a for a in commands[name]._actions if a.dest in ("out", "log"))
        assert out.option_strings[:2] == ["-o", "--out"], name


@pytest.mark.parametrize("spelling", ["-o", "--out", "--output"])
def test_compile_and_graph_keep_their_old_spelling(spelling: str, tmp_path: Path) -> None:
    assert main(["compile", EXAMPLE1, spelling, str(tmp_path / "pkg")]) == 0
    assert (tmp_path / "pkg" / "__init__.py").is_file()
    assert main(["graph", EXAMPLE1, spelling, str(tmp_path / "g.dot")]) == 0
    assert (tmp_path / "g.dot").read_text().startswith("digraph")


def test_the_zenoh_transport_without_zenoh_says_how_to_get_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "zenoh", None)  # as if eclipse-zenoh were not installed
    for name in ("rulec.runtime.zenoh_transport", "rulec.sim.networked"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    scenario = str(Path(__file__).resolve().parent.parent / "scenarios" / "example1_relay.toml")
    code = main(["simulate", "--transport", "zenoh", scenario, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert "pip install 'rulec[zenoh]'" in err and "Traceback" not in err
