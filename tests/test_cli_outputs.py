"""What the commands print: JSON Lines in the shapes docs/CLI.md gives, JUnit XML, colour on a
terminal only, progress bars on a terminal only, the verdict table's columns, and the exit status
of every command."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any
from xml.etree import ElementTree as ET

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec import automaton, style
from rulec.cli import main
from rulec.progress import Progress
from rulec.sim.run import summarise

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"
RULES = """ruleset mini "two modes"
param r = 50 m, v = 5 m/s
require 0 m < r
period 1 s
accuracy 1 m
state x, y
input u in {0, 1}
pose x, y heading 0
dynamics { der x = v * u  der y = 0 }
region near = disc(radius r)
event close = near
mode Idle initial { u = 0 }
mode Go { u = 1 }
rule Idle -> Go when close
rule Go -> Idle when not close
visibility { sensor range 1000 m }
test "someone near: go" { mode Idle see near expect Go }
test "a wrong expectation" { mode Idle see near expect Idle }
"""
SCENARIO = """ruleset = "mini.rules"
duration = 4.0
[[agent]]
name = "A"
state = { x = 0.0, y = 0.0 }
[[agent]]
name = "B"
state = { x = 20.0, y = 0.0 }
"""


@pytest.fixture
def files(tmp_path: Path) -> SimpleNamespace:
    rules = tmp_path / "mini.rules"
    rules.write_text(RULES)
    good = tmp_path / "good.rules"
    good.write_text(
        RULES.replace('test "a wrong expectation" { mode Idle see near expect Idle }', "")
    )
    broken = tmp_path / "broken.rules"
    broken.write_text(RULES.replace("mode Go { u = 1 }", "mode Go { u = w }"))
    none = tmp_path / "none.toml"
    none.write_text(SCENARIO)
    met = tmp_path / "met.toml"
    met.write_text(SCENARIO + "[expect]\nverdict_seen = [['A', 'B', 'cooperative']]\n")
    unmet = tmp_path / "unmet.toml"
    unmet.write_text(SCENARIO + "[expect]\nmisbehaving = { B = ['A'] }\n")
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENARIO.replace("duration = 4.0", "duration = -1.0"))
    return SimpleNamespace(
        rules=rules, good=good, broken=broken, none=none, met=met, unmet=unmet, bad=bad,
        missing=tmp_path / "missing.rules", tmp=tmp_path,
    )  # fmt: skip


# --- JSON: the shapes of docs/CLI.md ----------------------------------------------------------


def _documented() -> dict[str, list[dict[str, Any]]]:
    """The JSON examples of docs/CLI.md, by the command named in the paragraph before each."""
    text = (ROOT / "docs" / "CLI.md").read_text(encoding="utf-8")
    shapes: dict[str, list[dict[str, Any]]] = {}
    for m in re.finditer(r"```json\n(.*?)```", text, re.S):
        command = re.findall(r"`rulec (\w+) --format json`", text[: m.start()])[-1]
        shapes.setdefault(command, []).append(json.loads(m.group(1)))
    return shapes


def _fits(value: Any, shape: Any, where: str = "") -> None:
    """``value`` has the keys of ``shape`` (optional ones: see OPTIONAL), recursively, and values
    of the same JSON type."""
    if isinstance(shape, dict):
        assert isinstance(value, dict), where
        extra = set(value) - set(shape)
        missing = set(shape) - set(value) - OPTIONAL
        assert not extra and not missing, (where, extra, missing)
        for k in value.keys() & shape.keys():
            _fits(value[k], shape[k], f"{where}.{k}")
    elif isinstance(shape, list):
        assert isinstance(value, list), where
        for item in value:
            if shape:
                _fits(item, shape[0], f"{where}[]")
    elif isinstance(shape, bool):
        assert isinstance(value, bool), where
    elif isinstance(shape, int | float):
        assert isinstance(value, int | float) and not isinstance(value, bool), where
    elif isinstance(shape, str):
        assert isinstance(value, str | None), where  # the ruleset name is null when unparsed


OPTIONAL = {"first_detection_period", "counterexample", "hint", "end_line", "end_column"}
OPTIONAL |= {"details", "related"}
ERROR_SHAPE = {"ok": False, "error": "", "findings": []}


def _lines(capsys: pytest.CaptureFixture[str]) -> list[dict[str, Any]]:
    out = capsys.readouterr().out
    assert out.endswith("\n")
    return [json.loads(line) for line in out.splitlines()]


def test_the_docs_give_a_shape_for_each_command() -> None:
    assert set(_documented()) == {"check", "test", "simulate", "replay", "keys"}


def test_check_json_is_one_object_per_file(
    files: SimpleNamespace, capsys: pytest.CaptureFixture[str]
) -> None:
    (shape,) = _documented()["check"]
    args = [str(files.rules), str(files.missing), str(files.broken)]
    assert main(["check", *args, "--format", "json"]) == 2
    a, b, c = _lines(capsys)
    _fits(a, shape)
    _fits(c, shape)
    assert (a["file"], a["ok"], a["z3"]) == (str(files.rules), True, "done")
    assert b == {"file": str(files.missing), **ERROR_SHAPE, "error": "cannot be read"}
    assert (c["ok"], c["z3"]) == (False, "not-run") and c["findings"][0]["severity"] == "error"
    assert main(["check", str(files.rules), "--static-only", "--format", "json"]) == 0
    (d,) = _lines(capsys)
    assert d["z3"] == "skipped" and d["findings"] == []


def test_test_json_is_one_object_per_ruleset(
    files: SimpleNamespace, capsys: pytest.CaptureFixture[str]
) -> None:
    (shape,) = _documented()["test"]
    assert main(["test", str(files.rules), str(files.broken), "--format", "json"]) == 1
    a, b = _lines(capsys)
    _fits(a, shape)
    _fits(b, shape)
    assert (a["ok"], a["passed"], a["failed"], len(a["tests"])) == (False, 1, 1, 2)
    assert [t["passed"] for t in a["tests"]] == [True, False] and a["tests"][1]["got"] == "Go"
    assert (b["ok"], b["tests"], b["findings"][0]["code"]) == (False, [], "undefined-name")


def test_simulate_json_is_one_object_per_scenario(
    files: SimpleNamespace, capsys: pytest.CaptureFixture[str]
) -> None:
    (shape,) = _documented()["simulate"]
    scenarios = [str(f) for f in (files.none, files.unmet, files.bad)]
    assert main(["simulate", *scenarios, "-o", str(files.tmp / "o"), "--format", "json"]) == 1
    none, unmet, bad = _lines(capsys)
    for obj in (none, unmet):
        _fits(obj, shape)
    assert none["expectations"] == {"stated": False, "met": True, "problems": []} and none["ok"]
    assert unmet["expectations"] == {"stated": True, "met": False, "problems": ["A did not flag B"]}
    assert not unmet["ok"]
    assert {v["reputation"] for v in none["verdicts"]} == {"cooperative"}
    assert none["agents"] == ["A", "B"] and none["periods"] == 4
    assert set(bad) == {"scenario", "ok", "findings"} and bad["ok"] is False
    assert "`duration` must be positive" in bad["findings"][0]["message"]


def test_replay_json_is_one_object(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from test_cli_replay import STRAIGHT, ais_file

    (shape,) = _documented()["replay"]
    rules = tmp_path / "s.rules"
    rules.write_text(STRAIGHT)
    track = ais_file(tmp_path / "two.csv")
    args = ["replay", str(rules), str(track), "-o", str(tmp_path / "o"), "--format", "json"]
    assert main(args) == 0
    (obj,) = _lines(capsys)
    _fits(obj, shape)
    assert obj["vehicles"] == 2 and obj["misbehaving"] == ["222222222"]
    verdicts = json.loads((tmp_path / "o" / "verdicts.json").read_text())
    judged = {k: sum(v[k] for v in verdicts["vehicles"].values()) for k in obj["judged"]}
    assert obj["judged"] == judged
    assert main([*args[:3], "-o", str(tmp_path / "p"), "--format", "json", "--start", "x"]) == 2
    (failed,) = _lines(capsys)
    assert failed["ok"] is False and failed["error"].startswith("--start:")


# --- JUnit XML -------------------------------------------------------------------------------


def test_junit_xml_has_the_elements_ci_systems_read(
    files: SimpleNamespace, capsys: pytest.CaptureFixture[str]
) -> None:
    xml = files.tmp / "junit.xml"
    rulesets = [files.rules, files.good, files.broken]
    assert main(["test", *map(str, rulesets), "--junit", str(xml)]) == 1
    root = ET.parse(xml).getroot()
    assert root.tag == "testsuites"
    suites = root.findall("testsuite")
    assert [s.get("file") for s in suites] == [str(f) for f in rulesets]
    for suite, path in zip(suites, rulesets, strict=True):
        blocks = re.findall(r'^test "([^"]*)"', path.read_text(), re.M)  # the oracle
        cases = suite.findall("testcase")
        compiles = path != files.broken
        assert [c.get("name") for c in cases] == (blocks if compiles else ["compile"])
        assert suite.get("tests") == str(len(cases))
        failures = [c for c in cases if c.find("failure") is not None]
        errors = [c for c in cases if c.find("error") is not None]
        assert suite.get("failures") == str(len(failures))
        assert suite.get("errors") == str(len(errors)) == ("0" if compiles else "1")
        for c in cases:
            assert c.get("classname") and float(c.get("time", "x")) >= 0
        for c in failures:
            failure = c.find("failure")
            assert failure is not None and failure.get("message") == "expected Idle, got Go"
    assert root.get("tests") == "4" and root.get("failures") == "1" and root.get("errors") == "1"
    assert "1 passed" not in capsys.readouterr().err


def test_junit_escapes_control_characters(tmp_path: Path) -> None:
    rules = tmp_path / "r.rules"
    rules.write_text(RULES.replace("a wrong expectation", "bell\\x07"), encoding="utf-8")
    raw = RULES.replace("a wrong expectation", "bell\x07")
    rules.write_text(raw, encoding="utf-8")
    xml = tmp_path / "j.xml"
    main(["test", str(rules), "--junit", str(xml)])
    names = [c.get("name") for c in ET.parse(xml).getroot().iter("testcase")]
    assert names[-1] == "bell\\x07"


def test_junit_refuses_a_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["test", str(EXAMPLE1), "--junit", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err


# --- colour ----------------------------------------------------------------------------------


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(
    ("env", "tty", "wanted"),
    [({}, True, True), ({}, False, False), ({"NO_COLOR": "1"}, True, False),
     ({"NO_COLOR": ""}, True, True), ({"FORCE_COLOR": "1"}, False, True),
     ({"FORCE_COLOR": "0"}, False, False), ({"FORCE_COLOR": "false"}, True, True),
     ({"FORCE_COLOR": "1", "NO_COLOR": "1"}, False, False), ({"TERM": "dumb"}, True, False)],
)  # fmt: skip
def test_colour_follows_the_conventions(env: dict[str, str], tty: bool, wanted: bool) -> None:
    stream = _Tty() if tty else io.StringIO()
    assert style.colour_wanted(stream, env) is wanted


def _pty_run(args: list[str], env: dict[str, str]) -> str:
    """``python -m rulec ARGS`` with its standard output on a pseudo-terminal; what it printed."""
    import pty

    leader, follower = pty.openpty()
    full = {**os.environ, "PYTHONPATH": str(ROOT), "TERM": "xterm", **env}
    for k in ("NO_COLOR", "FORCE_COLOR"):
        if k not in env:
            full.pop(k, None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "rulec", *args], stdout=follower, stderr=follower, env=full
    )
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 65536)
        except OSError:  # the other end closed
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=120)
    os.close(leader)
    return b"".join(chunks).decode()


def test_colour_on_a_terminal_and_not_when_piped_or_refused(files: SimpleNamespace) -> None:
    args = ["check", "--static-only", str(files.broken)]
    assert "\x1b[1;31merror[undefined-name]\x1b[0m" in _pty_run(args, {})
    assert "\x1b[" not in _pty_run(args, {"NO_COLOR": "1"})
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("NO_COLOR", None)
    env.pop("FORCE_COLOR", None)
    piped = subprocess.run(
        [sys.executable, "-m", "rulec", *args], capture_output=True, text=True, env=env
    )
    assert piped.returncode == 1 and "error[undefined-name]" in piped.stdout
    assert "\x1b" not in piped.stdout + piped.stderr
    forced = subprocess.run(
        [sys.executable, "-m", "rulec", *args],
        capture_output=True,
        text=True,
        env={**env, "FORCE_COLOR": "1"},
    )
    assert "\x1b[1;31merror[undefined-name]\x1b[0m" in forced.stdout


def test_colouring_keeps_every_character_and_colours_verdicts() -> None:
    text = (
        "observer \\ target  A              B\n"
        "A                  -              misbehaving@12\n"
        "B                  uncertain      cooperative\n"
        "expectations met\n"
    )
    painted = style.verdicts(text)
    assert re.sub(r"\x1b\[[\d;]*m", "", painted) == text
    assert "\x1b[1;31mmisbehaving@12\x1b[0m" in painted
    assert "\x1b[33muncertain\x1b[0m" in painted and "\x1b[32mexpectations met\x1b[0m" in painted
    assert style.verdicts("no expectations") == "\x1b[33mno expectations\x1b[0m"
    diag = "f.rules:3:1: warning[dead-rule]: rule x\nf.rules (f): FAILED: 1 error, 0 warnings"
    out = style.diagnostics(diag)
    assert re.sub(r"\x1b\[[\d;]*m", "", out) == diag
    assert "\x1b[1;33mwarning[dead-rule]\x1b[0m" in out and "\x1b[1;31mFAILED\x1b[0m" in out


def test_json_is_never_coloured(
    files: SimpleNamespace, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("FORCE_COLOR", "1")
    monkeypatch.delenv("NO_COLOR", raising=False)
    main(["check", "--static-only", str(files.broken), "--format", "json"])
    assert "\x1b" not in capsys.readouterr().out


# --- progress --------------------------------------------------------------------------------


def test_progress_draws_on_a_terminal_only() -> None:
    tty, pipe = _Tty(), io.StringIO()
    for stream in (tty, pipe):
        bar = Progress(3, stream, "run ")
        for _ in range(3):
            bar.advance()
    assert pipe.getvalue() == ""
    assert tty.getvalue().startswith("\rrun [") and tty.getvalue().endswith("\n")
    assert "3/3" in tty.getvalue().rsplit("\r", 1)[-1]


def test_progress_waits_for_its_delay() -> None:
    quick = _Tty()
    bar = Progress(5, quick, delay=60.0)
    for _ in range(5):
        bar.advance()
    assert quick.getvalue() == "" and not bar.shown
    slow = _Tty()
    bar = Progress(5, slow, delay=0.0)
    bar.advance()
    assert "1/5" in slow.getvalue() and bar.shown


def test_simulate_shows_a_bar_for_a_long_run(
    files: SimpleNamespace, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import rulec.progress

    drawn: list[Progress] = []

    class Recorded(Progress):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **{**kwargs, "stream": _Tty(), "delay": 0.0})
            drawn.append(self)

    monkeypatch.setattr(rulec.progress, "Progress", Recorded)
    assert main(["simulate", str(files.none), "-o", str(files.tmp / "o")]) == 0
    (bar,) = drawn
    assert bar.done == bar.total == 4 and "4/4" in bar.stream.getvalue()  # type: ignore[attr-defined]
    assert "\r" not in capsys.readouterr().err  # the real stderr is not a terminal


# --- the verdict table -----------------------------------------------------------------------

NAMES = st.text("AZaz09_.-", min_size=1, max_size=12)
REPUTATIONS = st.sampled_from(["cooperative", "uncertain", "misbehaving", "unobserved"])


@settings(max_examples=150, deadline=None)
@given(
    st.lists(NAMES, min_size=1, max_size=6, unique=True),
    st.lists(st.tuples(REPUTATIONS, st.integers(0, 10_000)), min_size=36, max_size=36),
)
def test_the_table_header_is_aligned_with_its_columns(
    names: list[str], cells: list[tuple[str, int]]
) -> None:
    def reputation(o: str, t: str) -> tuple[str, int | None]:
        rep, k = cells[names.index(o) * 6 + names.index(t)]
        return rep, (k if rep == "misbehaving" else None)

    result = SimpleNamespace(
        names=tuple(names), reputation=reputation, scenario_file="s.toml", periods=3, period=1.0,
        misbehaving=frozenset(), faults=None, resilience=None,
    )  # fmt: skip
    text = summarise(result, [], Path("o"), expected=False)  # type: ignore[arg-type]
    lines = text.splitlines()
    table = lines[1 : 2 + len(names)]

    def starts(line: str) -> list[int]:  # cells are separated by two spaces or more
        return [m.start() for m in re.finditer(r"(?:^|(?<=  ))\S+(?: \S+)*", line)]

    header = starts(table[0])
    assert len(header) == 1 + len(names)
    for row in table[1:]:
        assert starts(row) == header, text
    assert lines[-2] == "no expectations"


# --- exit status, per command ----------------------------------------------------------------


def test_exit_status_of_each_command(
    files: SimpleNamespace, capsys: pytest.CaptureFixture[str]
) -> None:
    o = files.tmp
    formatted = o / "formatted.rules"
    formatted.write_text(RULES)
    assert main(["fmt", str(formatted)]) == 0  # now in the canonical layout
    unparsable = o / "unparsable.rules"
    unparsable.write_text("ruleset\n")
    r, good, broken, missing = (
        str(files.rules),
        str(files.good),
        str(files.broken),
        str(files.missing),
    )
    cases = {
        "check": ([good], [broken], [missing]),
        "dump": ([good], [broken], [missing]),
        "compile": ([good, "-o", str(o / "p1")], [broken, "-o", str(o / "p2")],
                    [good, "-o", str(files.rules)]),
        "test": ([good], [r], [missing]),
        "graph": ([good, "-o", str(o / "g.dot")], [broken, "-o", str(o / "g2.dot")],
                  [good, "-o", str(o / "g.txt")]),
        "simulate": ([str(files.met), "-o", str(o / "s1")], [str(files.unmet), "-o", str(o / "s2")],
                     [str(files.met), "-o", str(files.rules)]),
        "campaign": ([str(EXAMPLE1), "--runs", "1", "--jobs", "1"], [broken, "--runs", "1"],
                     [str(EXAMPLE1), "--runs", "0"]),
        "init": ([str(o / "new")], None, [str(o)]),
        "fmt": ([str(formatted)], [str(unparsable)], [missing]),
        "node": (None, None, [missing, "--id", "A"]),
        "keys": (["t", "--robots", "A", "-o", str(o / "k1")], [str(files.bad), "-o", str(o / "k2")],
                 ["t", "--robots", "A", "-o", str(files.rules)]),
    }  # fmt: skip
    for command, (ok, errors, usage) in cases.items():
        if ok is not None:
            assert main([command, *ok]) == 0, command
        if errors is not None:
            assert main([command, *errors]) == 1, command
        assert main([command, *usage]) == 2, command
        with pytest.raises(SystemExit) as exit_:
            main([command, "--no-such-option"])
        assert exit_.value.code == 2
    capsys.readouterr()


def test_static_only_says_z3_was_skipped(
    files: SimpleNamespace, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["check", "--static-only", str(files.good)]) == 0
    assert "(static checks only: the Z3 checks were skipped)" in capsys.readouterr().out
    assert main(["check", str(files.broken)]) == 1
    assert "(the Z3 checks did not run: fix the errors first)" in capsys.readouterr().out


def test_graph_writes_only_the_file_asked_for(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(automaton.shutil, "which", lambda name: None)
    for suffix in ("dot", "svg", "pdf", "png"):
        folder = tmp_path / suffix
        folder.mkdir()
        out = folder / f"g.{suffix}"
        assert main(["graph", str(EXAMPLE1), "-o", str(out)]) == 0
        assert list(folder.iterdir()) == [out]
        said = capsys.readouterr().out
        assert ("Graphviz `dot` is not on PATH" in said) is (suffix != "dot")


def test_simulate_json_of_a_run_in_other_processes_is_the_same(
    files: SimpleNamespace, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """`--transport zenoh` runs elsewhere and returns only the summary: its JSON is read back
    from the scenario and verdicts.json, and must be the object of a run in this process."""
    import rulec.cli_node
    from rulec.sim.run import run_scenario

    args = ["simulate", str(files.unmet), "--format", "json"]
    assert main([*args, "-o", str(files.tmp / "here")]) == 1
    (here,) = _lines(capsys)

    def elsewhere(file: str, out: Path, warn: Any = None) -> tuple[str, list[str]]:
        return run_scenario(file, out, warn)

    monkeypatch.setattr(rulec.cli_node, "simulate_runner", lambda a: (elsewhere, ()))
    assert main([*args, "-o", str(files.tmp / "there")]) == 1
    (there,) = _lines(capsys)
    assert there == {**here, "out": str(files.tmp / "there"), "report": there["report"]}
    assert there["report"] == str(files.tmp / "there" / "report.html")
