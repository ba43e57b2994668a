"""Every input gets an answer: hostile scenarios, rulesets and output folders are refused with a
message naming the file and what was expected, never a traceback; what rulec prints cannot drive
the terminal; rulec writes only into folders that it wrote."""

from __future__ import annotations

import copy
import math
import subprocess
import sys
import tomllib
import unicodedata
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rulec.sim.campaign
from rulec.cli import main
from rulec.dump import printable
from rulec.report.folders import MARKER
from rulec.sim.scenario import MAX_COORDINATE, ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parent.parent
STUCK = ROOT / "scenarios" / "example1_stuck.toml"
EXAMPLE1 = (ROOT / "rulesets" / "example1.rules").read_text(encoding="utf-8")

NO_REGIONS = """ruleset noreg
period 1
accuracy 1
state x, y
dynamics { der x = 1  der y = 0 }
pose x, y heading 0
visibility { sensor range 100 }
mode M initial {}
"""

TWO_AGENTS = """ruleset = "r.rules"
duration = 6.0
[sensing]
noise = 0.0
[communication]
range = 5000.0
[[agent]]
name = "A1"
state = { x = 0.0, y = 0.0 }
params = P1
[[agent]]
name = "A2"
state = { x = 900.0, y = 0.0 }
params = P2
"""


NEAR = TWO_AGENTS.replace("params = P1\n", "").replace("params = P2\n", "").replace("900.0", "50.0")


def _scenario(tmp_path: Path, rules: str, text: str) -> Path:
    (tmp_path / "r.rules").write_text(rules, encoding="utf-8")
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    """A scenario of two periods (fast to simulate and to report)."""
    rules, text = tmp_path / "tiny" / "r.rules", NEAR.replace("duration = 6.0", "duration = 2.0")
    rules.parent.mkdir()
    rules.write_text(NO_REGIONS)
    (rules.parent / "tiny.toml").write_text(text)
    return rules.parent / "tiny.toml"


@pytest.fixture
def fast_plots(monkeypatch: pytest.MonkeyPatch) -> None:
    """The report without drawing its figures (the folders are what these tests are about)."""
    import rulec.report

    for name in ("plot_trajectories", "plot_monitors", "plot_consensus"):
        monkeypatch.setattr(rulec.report, name, lambda *args: b"\x89PNG figure")


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    status = main(args)
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    return status, out.out + out.err


def test_a_ruleset_without_regions_simulates(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _scenario(tmp_path, NO_REGIONS, NEAR)
    status, out = _cli(["simulate", str(path), "--out", str(tmp_path / "out")], capsys)
    assert status == 0, out
    assert (
        "\nobserver \\ target  A1           A2\nA1                 -            cooperative\n"
        in out
    )
    assert (tmp_path / "out" / "verdicts.json").is_file()


# --- agent params that override the period and the accuracy ---------------------------------------

TIMED = EXAMPLE1.replace("period 1.0", "param T = 1.0, eps = 5.0, far = 10 * d2\nperiod T").replace(
    "accuracy 5.0", "accuracy eps"
)
LINE_A1, LINE_A2 = 10, 14  # the `params` of the agents of TWO_AGENTS

PARAMS = {
    "zero period": ("T = 0.0", "T = 0.0", LINE_A1,
                    "agent `A1`: its params make `period` 0 (`period T`, line 8 of the ruleset); "
                    "it must be positive and finite"),
    "negative accuracy": ("psi0 = 0.0", "eps = -1.0", LINE_A2,
                          "agent `A2`: its params make `accuracy` -1 (`accuracy eps`, line 9 of "
                          "the ruleset); it must be positive and finite"),
    "zero accuracy": ("psi0 = 0.0", "eps = 0.0", LINE_A2,
                      "agent `A2`: its params make `accuracy` 0"),
    "huge period": ("T = 1e308", "T = 1e308", 2,
                    "`duration` 6 s is shorter than one period (1e+308 s)"),
    "tiny period": ("T = 1e-9", "T = 1e-9", 2,
                    "`duration` 6 s is 6e+09 periods of 1e-09 s; at most 10000 are simulated"),
    "two periods": ("psi0 = 0.0", "T = 2.0", LINE_A2,
                    "agent `A2`: its period is 2 s, agent `A1`'s 1 s; all agents must share one "
                    "period"),
    "infinite derived value": ("psi0 = 0.0", "d2 = 1e308", LINE_A2,
                               "agent `A2`: its params make `far` inf; every parameter must be "
                               "finite"),
    "require": ("psi0 = 0.0", "d1 = 700.0", LINE_A2,
                "agent `A2`: its params break `require 0 < d1 and d1 < d2` (d1 = 700, d2 = 600, "
                "line 6 of the ruleset)"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(PARAMS))
def test_overridden_period_and_accuracy_follow_the_rulesets_rules(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p1, p2, line, message = PARAMS[case]
    text = TWO_AGENTS.replace("P1", f"{{ {p1} }}").replace("P2", f"{{ {p2}, psi0_deg = 180 }}")
    path = _scenario(tmp_path, TIMED, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    first = err.value.diagnostics[0]
    assert first.message.startswith(message), first.message
    assert first.span is not None and first.span.line == line
    status, out = _cli(["simulate", str(path), "--out", str(tmp_path / "out")], capsys)
    assert status == 1 and message in out
    assert not (tmp_path / "out").exists()


def test_overridden_period_that_is_valid_is_used(tmp_path: Path) -> None:
    text = TWO_AGENTS.replace("P1", "{ T = 0.5 }").replace("P2", "{ T = 0.5, psi0_deg = 180 }")
    from rulec.sim.run import simulate

    scenario, model = load_scenario(_scenario(tmp_path, TIMED, text))
    result = simulate(scenario, model)
    assert (result.period, result.periods) == (0.5, 12)


def test_a_run_that_leaves_the_finite_numbers_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = TWO_AGENTS.replace("P1", "{ v = 1e308 }").replace("P2", "{ psi0_deg = 180 }")
    path = _scenario(tmp_path, EXAMPLE1, text)
    status, out = _cli(["simulate", str(path), "--out", str(tmp_path / "out")], capsys)
    assert status == 1
    assert (
        "s.toml:7:1: error[scenario]: agent `A1` leaves the simulated world in period 0: its "
        "position is 1.8e+308 from the origin; positions are simulated up to 1e+12 from the origin"
    ) in out
    assert not (tmp_path / "out").exists()
    far = TWO_AGENTS.replace("x = 900.0", f"x = {2 * MAX_COORDINATE:.0f}.0")
    path = _scenario(tmp_path, EXAMPLE1, far.replace("P1", "{}").replace("P2", "{}"))
    status, out = _cli(["simulate", str(path), "--out", str(tmp_path / "out")], capsys)
    assert status == 1 and "agent `A2` leaves the simulated world at the start" in out


# --- the ruleset a scenario names ----------------------------------------------------------------

SECRET = "root:x:0:0:secret-word:/root:/bin/bash\nsecond line\n"


@pytest.mark.parametrize(
    ("target", "why"),
    [
        ("secret.txt", "is not a ruleset: it does not start with `ruleset NAME`"),
        ("binary.bin", "is not a ruleset: it is not UTF-8 text"),
        ("folder", "is a folder"),
        ("missing.rules", "does not exist"),
        ("other.toml", "is not a ruleset: it does not start with `ruleset NAME`"),
    ],
)
def test_a_file_that_is_not_a_ruleset_is_named_never_shown(
    target: str, why: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "secret.txt").write_text(SECRET)
    (tmp_path / "binary.bin").write_bytes(b"secret-word\xff\xfe\x00")
    (tmp_path / "folder").mkdir()
    (tmp_path / "other.toml").write_text('# secret-word\nruleset = "x"\n')
    path = tmp_path / "s.toml"
    path.write_text(f'ruleset = "{target}"\nduration = 5.0\n[[agent]]\nname = "A"\n')
    status, out = _cli(["simulate", str(path), "--out", str(tmp_path / "out")], capsys)
    assert status == 1
    resolved = (tmp_path / target).resolve()
    assert f"s.toml:1:1: error[scenario]: `ruleset`: {target} ({resolved}) {why}" in out
    assert "secret-word" not in out and "second line" not in out
    if target == "secret.txt":
        status, out = _cli(["campaign", str(tmp_path / target), "--runs", "1"], capsys)
        assert status == 2 and "secret-word" not in out
        assert out == f"rulec: error: {tmp_path / target}: {why}\n"


def test_a_ruleset_path_with_a_nul_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('ruleset = "a\\u0000b"\nduration = 5.0\n[[agent]]\nname = "A"\n')
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.diagnostics[0].message == (
        "`ruleset` must name the ruleset file, relative to the scenario"
    )


# --- output folders ------------------------------------------------------------------------------


@pytest.mark.usefixtures("fast_plots")
def test_simulate_writes_only_into_folders_that_rulec_wrote(
    tiny: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    status, out = _cli(["simulate", str(tiny), "--out", str(mine)], capsys)
    assert status == 2
    assert out == (
        f"rulec: error: {mine}: holds files that rulec did not write (no {MARKER}); choose an "
        "empty or new folder\n"
    )
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    status, out = _cli(["simulate", str(tiny), "--out", str(mine / "notes.txt" / "sub")], capsys)
    assert status == 2 and f"{mine / 'notes.txt'} is not a folder" in out
    ours = tmp_path / "ours"
    for _ in range(2):  # a folder rulec wrote is rewritten
        status, out = _cli(["simulate", str(tiny), "--out", str(ours)], capsys)
        assert status == 0, out
    assert (ours / MARKER).is_file() and (ours / "report.html").is_file()


@pytest.mark.usefixtures("fast_plots")
def test_several_scenarios_mark_the_folder_and_each_subfolder(
    tiny: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = tiny.with_name("other.toml")
    other.write_text(tiny.read_text())
    out = tmp_path / "out"
    status, text = _cli(["simulate", str(tiny), str(other), "--out", str(out)], capsys)
    assert status == 0, text
    assert {p.name for p in out.iterdir()} == {MARKER, "tiny", "other"}
    assert (out / "tiny" / MARKER).is_file() and (out / "other" / "report.html").is_file()
    (out / "tiny" / MARKER).unlink()  # now a folder rulec did not write
    status, text = _cli(["simulate", str(tiny), str(other), "--out", str(out)], capsys)
    assert status == 2 and f"{out / 'tiny'}: holds files that rulec did not" in text
    assert not (out / "tiny" / MARKER).exists()


@pytest.mark.parametrize("command", ["simulate", "campaign", "compile"])
def test_an_empty_output_name_is_refused(
    command: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    rules = str(ROOT / "rulesets" / "example1.rules")
    args = {
        "simulate": ["simulate", str(STUCK), "--out", ""],
        "campaign": ["campaign", rules, "--runs", "1", "--out", ""],
        "compile": ["compile", rules, "-o", ""],
    }[command]
    status, out = _cli(args, capsys)
    assert status == 2 and "the output folder name '' is empty" in out
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["file", "foreign folder"])
def test_campaign_checks_its_output_before_any_run(
    kind: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def no_work(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the campaign ran before its output was checked")

    monkeypatch.setattr(rulec.sim.campaign, "run_campaign", no_work)
    target = tmp_path / "target"
    if kind == "file":
        target.write_text("keep")
    else:
        target.mkdir()
        (target / "keep.txt").write_text("keep")
    rules = str(ROOT / "rulesets" / "example1.rules")
    status, out = _cli(["campaign", rules, "--runs", "3", "--out", str(target)], capsys)
    assert status == 2 and out.startswith(f"rulec: error: {target}: ")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--runs", "1000001"], "--runs must be from 1 to 100000, not 1000001"),
        (["--jobs", "100000"], "--jobs must be from 1 to 256, not 100000"),
        (["--noise-max", "inf"], "--noise-max must be from 0 to 1e+12, not inf"),
        (["--noise-max", "nan"], "--noise-max must be from 0 to 1e+12, not nan"),
        (["--seed", "-1"], "--seed must be zero or positive, not -1"),
    ],
)
def test_campaign_arguments_out_of_range(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    status, out = _cli(["campaign", str(ROOT / "rulesets" / "example1.rules"), *args], capsys)
    assert (status, out) == (2, f"rulec: error: {message}\n")


# --- control characters on output ----------------------------------------------------------------

ESC_RULES = (
    'ruleset esc "desc \x1b[31mRED\x1b[0m"\nperiod 1\naccuracy 1\npose 0, 0 heading 0\n'
    "region r = disc(radius 5)\nmode M initial {}\nmode N {}\nrule M -> N when r\n"
    'test "clear \x1b[2J screen" { mode M see r expect N }\n'
    'test "right-to-left \u202e here" { mode M see r expect M }\n'
)


@pytest.mark.parametrize("command", ["dump", "test"])
def test_control_characters_are_escaped_on_output(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "esc.rules"
    path.write_text(ESC_RULES, encoding="utf-8")
    _, out = _cli([command, str(path)], capsys)
    assert "\x1b" not in out and "\u202e" not in out
    assert "clear \\x1b[2J screen" in out and "right-to-left \\u202e here" in out
    if command == "dump":
        assert "ruleset esc: desc \\x1b[31mRED\\x1b[0m" in out
    else:
        assert f'{path}:10: test "right-to-left \\u202e here": expected M, got N' in out


def test_control_characters_in_scenario_keys_are_escaped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = STUCK.read_text().replace('ruleset = "../', f'"\\u001b[2J" = 1\nruleset = "{ROOT}/')
    path = tmp_path / "s.toml"
    path.write_text(text)
    status, out = _cli(["simulate", str(path), "--out", str(tmp_path / "out")], capsys)
    assert status == 1 and "\x1b" not in out and "unknown key `\\x1b[2J`" in out


@given(st.text())
def test_printable_leaves_nothing_a_terminal_would_act_on(text: str) -> None:
    out = printable(text)
    for ch in out:  # the oracle: Unicode categories, not str.isprintable
        category = unicodedata.category(ch)
        assert ch in "\n\t " or category[0] not in "CZ", (ch, category)
    assert printable(out) == out
    if all(ch in "\n\t" or ch.isprintable() for ch in text):
        assert out == text


# --- a quick fuzz of the shipped scenarios -------------------------------------------------------

SHIPPED = sorted((ROOT / "scenarios").glob("*.toml"))
STRANGE = [0, -1, 1e308, -1e308, 1e-320, math.inf, math.nan, 2**70, True, "", "Cruise", "\x1b[2J",
           [], [1, 2], {}, {"kind": "stuck"}, [["A1", "A2"]], {"x": 1.0}, [[]]]  # fmt: skip


def _paths(data: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    items = data.items() if isinstance(data, dict) else enumerate(data)
    out = []
    for k, v in items:
        out.append((*prefix, k))
        if isinstance(v, dict | list):
            out += _paths(v, (*prefix, k))
    return out


def _toml(value: Any) -> str:
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml(k)} = {_toml(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}"
                             for c in value) + '"'  # fmt: skip
    return repr(value)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_mutated_scenarios_load_or_are_refused(data: st.DataObject, tmp_path: Path) -> None:
    source = data.draw(st.sampled_from(SHIPPED))
    scenario = tomllib.loads(source.read_text())
    scenario["ruleset"] = str((source.parent / scenario["ruleset"]).resolve())
    mutated = copy.deepcopy(scenario)
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(_paths(mutated)))
        parent = mutated
        for key in path[:-1]:
            parent = parent[key]
        if isinstance(parent, dict) and data.draw(st.booleans()):
            del parent[path[-1]]
        else:
            parent[path[-1]] = copy.deepcopy(data.draw(st.sampled_from(STRANGE)))
    file = tmp_path / "m.toml"
    file.write_text("\n".join(f"{_toml(k)} = {_toml(v)}" for k, v in mutated.items()))
    try:
        loaded, _ = load_scenario(file)
    except ScenarioError as err:
        assert err.diagnostics and all(d.span and d.span.file == str(file) for d in err.diagnostics)
        return
    assert loaded.duration > 0 and 0 <= loaded.noise <= MAX_COORDINATE
    assert all(
        math.isfinite(v) for a in loaded.agents for v in (*a.state.values(), *a.params.values())
    )


def test_the_command_line_never_prints_a_traceback(tmp_path: Path) -> None:
    """The installed command, in a subprocess, on a scenario whose behaviour is a list."""
    path = tmp_path / "s.toml"
    text = STUCK.read_text().replace('kind = "stuck"', 'kind = ["stuck"]')
    path.write_text(text.replace('ruleset = "../', f'ruleset = "{ROOT}/'))
    run = subprocess.run(
        [sys.executable, "-m", "rulec.cli", "simulate", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 1 and "Traceback" not in run.stderr
    assert "agent `A2`: behaviour `kind` must be a string, not list ['stuck']" in run.stdout


def test_a_waypoint_far_outside_the_world_is_not_drawn(tmp_path: Path) -> None:
    from rulec.report import plot_trajectories
    from rulec.sim.run import simulate

    text = (ROOT / "scenarios" / "planet_a2_fast.toml").read_text()
    text = text.replace('ruleset = "../', f'ruleset = "{ROOT}/').replace("gy = 40.0", "gy = 1e308")
    path = tmp_path / "far.toml"
    path.write_text(text.replace("duration = 120.0", "duration = 4.0"))
    scenario, model = load_scenario(path)
    result = simulate(scenario, model)
    assert result.goals[0] is None and result.goals[1] == (3000.0, 0.0)
    assert plot_trajectories(result).startswith(b"\x89PNG")  # no overflow while drawing


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
@pytest.mark.parametrize("command", ["simulate", "check", "dump", "test"])
def test_a_device_is_not_read(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    status, out = _cli([command, "/dev/zero"], capsys)
    assert status == 2 and "rulec: error: /dev/zero: is not a regular file\n" in out


def test_an_oversized_scenario_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import rulec.sim.scenario

    monkeypatch.setattr(rulec.sim.scenario, "MAX_SCENARIO_BYTES", 100)
    path = tmp_path / "big.toml"
    path.write_text("# " + "x" * 200 + "\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.diagnostics[0].message == f"cannot read {path}: it is over 100 bytes"
