"""The command line and the public API on edge cases: degenerate rulesets, output folders, help."""

from __future__ import annotations

from pathlib import Path

import pytest

import rulec
from rulec.cli import main
from rulec.pipeline import front_end_text

ROOT = Path(__file__).resolve().parent.parent

DEGENERATE = {
    "bare": "ruleset bare\nperiod 1\naccuracy 1\npose 0, 0 heading 0\nmode M initial {}\n",
    "no state": "ruleset b2\nperiod 1\naccuracy 1\npose 0, 0 heading 0\n"
    "region r = disc(radius 5)\nmode M initial {}\nmode N {}\nrule M -> N when r\n"
    "rule * -> M when not r\n",
    "input only": "ruleset b3\nparam k = 2\nperiod 1\naccuracy 1\ninput u in {0, k}\nstate x\n"
    "dynamics { der x = u }\npose x, 0 heading 0\nmode M initial { u = k }\n",
    "box and field of view": "ruleset b4\nparam R = 50\nperiod 0.5\naccuracy 1\n"
    "state x, y, h\ndynamics { der x = cos(h)\n der y = sin(h)\n der h = 0 }\n"
    "pose x, y heading h\nregion f = box(ahead 0 .. 10, left -2 .. 2)\n"
    "visibility { sensor range R fov 90 deg }\nmode M initial {}\nmode S {}\n"
    "rule M -> S when f\nrule S -> M when not f\n",
}


@pytest.mark.parametrize("name", sorted(DEGENERATE))
def test_degenerate_rulesets_check_compile_and_run(name: str, tmp_path: Path) -> None:
    path = tmp_path / "r.rules"
    path.write_text(DEGENERATE[name])
    assert rulec.check(path).ok
    m = rulec.load_monitor(path)
    first = m.MODES[0]
    assert m.step(first, {}, {}) in m.MODES
    assert m.simulate(first, {}).shape == (21, len(m.core.STATES))
    unknown = {r: None for r in m.REGIONS}
    assert m.step(first, {}, {}) in m.successors({first}, unknown, {})


def test_check_stays_callable_after_the_checker_is_imported() -> None:
    import rulec.checker

    assert callable(rulec.check)
    assert rulec.check(ROOT / "rulesets" / "example1.rules").ok


def test_long_definition_chains_are_refused_with_a_diagnostic() -> None:
    chain = "".join(f"event e{i} = e{i - 1} or r\n" for i in range(1, 400))
    src = "ruleset x\nperiod 1\naccuracy 1\npose 0, 0 heading 0\nmode M initial {}\n"
    src += "region r = disc(radius 1)\nevent e0 = r\n" + chain
    fe = front_end_text(src, "x.rules")
    assert [d.code for d in fe.diagnostics] == ["bad-value"]
    assert "once the definitions it reads are written out" in fe.diagnostics[0].message


def test_compile_refuses_a_folder_that_holds_other_files(tmp_path: Path) -> None:
    keep = tmp_path / "notes.txt"
    keep.write_text("mine")
    rules = str(ROOT / "rulesets" / "example1.rules")
    assert main(["compile", rules, "-o", str(tmp_path)]) == 2
    assert main(["compile", rules, "-o", str(keep)]) == 2
    assert keep.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == [
        "notes.txt"
    ]
    out = tmp_path / "pkg"
    assert main(["compile", rules, "-o", str(out)]) == 0
    assert main(["compile", rules, "-o", str(out)]) == 0  # recompiling over itself is fine


@pytest.mark.parametrize("command", ["check", "dump", "compile", "test", "graph", "simulate"])
def test_every_command_has_help(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    assert "usage: rulec " + command in capsys.readouterr().out


def test_version_and_usage_errors(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and rulec.__version__ in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_:
        main(["frobnicate"])
    assert exit_.value.code == 2
    assert main(["check", str(ROOT / "no-such.rules")]) == 2


def test_simulate_refuses_a_ruleset_without_visibility(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "r.rules").write_text(DEGENERATE["no state"])
    scenario = tmp_path / "s.toml"
    scenario.write_text('ruleset = "r.rules"\nduration = 5.0\n[[agent]]\nname = "A"\n')
    assert main(["simulate", str(scenario), "--out", str(tmp_path / "out")]) == 1
    assert "has no `visibility`" in capsys.readouterr().out
    assert not (tmp_path / "out").exists()


def test_simulate_writes_one_folder_per_scenario_and_refuses_a_file(tmp_path: Path) -> None:
    from rulec.cli import _output_folders

    assert _output_folders(["a/x.toml", "b/x.toml", "c/y.toml"], tmp_path) == [
        tmp_path / "x-1",
        tmp_path / "x-2",
        tmp_path / "y",
    ]
    target = tmp_path / "file"
    target.write_text("keep")
    scenario = str(ROOT / "scenarios" / "example1_stuck.toml")
    assert main(["simulate", scenario, "--out", str(target)]) == 2
    assert target.read_text() == "keep"
