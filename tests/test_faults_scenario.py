"""The `[faults]` table of a scenario: what it reads, and every bad value refused at its key with
what was expected."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rulec.cli import main
from rulec.diagnostics import render_all
from rulec.runtime.faults import Crash, FaultPlan, Partition
from rulec.sim.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parent.parent

BASE = """ruleset = "../rulesets/example1.rules"
duration = 10.0
seed = 1

[sensing]
noise = 0.5

[communication]
range = 5000.0

[[agent]]
name = "A1"
state = { x = 0.0, y = 0.0 }

[[agent]]
name = "A2"
state = { x = 900.0, y = 0.0 }
params = { psi0_deg = 180 }

[[agent]]
name = "A3"
state = { x = 0.0, y = 900.0 }
"""
FAULTS = """
[faults]
loss = 0.2
delay = [0, 2]
seed = 5

[[faults.partition]]
groups = [["A1", "A2"], ["A3"]]
from = 2.0
until = 6.0

[[faults.crash]]
robot = "A3"
at = 3.0
restart = 7.0
"""
LINE = BASE.count("\n") + 1  # of the blank line before `[faults]`


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenarios" / "faults.toml"
    path.parent.mkdir(exist_ok=True)
    if not (tmp_path / "rulesets").exists():
        (tmp_path / "rulesets").symlink_to(ROOT / "rulesets")
    path.write_text(text)
    return path


def test_the_table_is_read_into_a_plan(tmp_path: Path) -> None:
    scenario, _ = load_scenario(_write(tmp_path, BASE + FAULTS))
    assert scenario.faults == FaultPlan(
        seed=5,
        loss=0.2,
        delay=(0, 2),
        partitions=(Partition((frozenset({"A1", "A2"}), frozenset({"A3"})), 2.0, 6.0),),
        crashes=(Crash("A3", 3.0, 7.0),),
        period=1.0,
    )
    assert scenario.warnings == ()


def test_defaults_fixed_delay_and_no_table(tmp_path: Path) -> None:
    text = BASE + '\n[faults]\ndelay = 1\n[[faults.crash]]\nrobot = "A1"\nat = 4\n'
    scenario, _ = load_scenario(_write(tmp_path, text))
    assert scenario.faults == FaultPlan(
        seed=1, delay=(1, 1), crashes=(Crash("A1", 4.0, math.inf),), period=1.0
    )
    assert load_scenario(_write(tmp_path, BASE))[0].faults is None
    empty = load_scenario(_write(tmp_path, BASE + "[faults]\n"))[0].faults
    assert empty is not None and empty.faultless


def test_a_window_after_the_run_is_a_warning(tmp_path: Path) -> None:
    text = BASE + '\n[faults]\n[[faults.crash]]\nrobot = "A1"\nat = 40\n'
    scenario, _ = load_scenario(_write(tmp_path, text))
    (w,) = scenario.warnings
    assert w.severity == "warning" and "after the run ends (10 s)" in w.message
    assert w.span is not None and w.span.line == LINE + 4


def _bad(old: str, new: str) -> str:
    assert old in FAULTS
    return BASE + FAULTS.replace(old, new)


# text, line, start of the first message (the lines count from the blank line before [faults])
BAD = {
    "unknown key": (_bad("seed = 5", "sead = 5"), 5, "`[faults]`: unknown key `sead`"),
    "loss type": (_bad("loss = 0.2", 'loss = "some"'), 3, "`loss` must be a number, not str"),
    "loss range": (_bad("loss = 0.2", "loss = 1.5"), 3,
                   "`loss` must be a probability from 0 to 1, not 1.5"),
    "loss nan": (_bad("loss = 0.2", "loss = nan"), 3, "`loss` must be finite, not nan"),
    "delay negative": (_bad("delay = [0, 2]", "delay = -1"), 4, "`delay` must be rounds from 0"),
    "delay order": (_bad("delay = [0, 2]", "delay = [2, 1]"), 4, "`delay` must be rounds from 0"),
    "delay float": (_bad("delay = [0, 2]", "delay = 1.5"), 4, "`delay` must be rounds from 0"),
    "delay huge": (_bad("delay = [0, 2]", "delay = [0, 5000]"), 4,
                   "`delay` must be rounds from 0 to 1000"),
    "seed": (_bad("seed = 5", "seed = -5"), 5, "`seed` must be a non-negative integer, not int"),
    "seed bool": (_bad("seed = 5", "seed = true"), 5, "`seed` must be a non-negative integer"),
    "partition robot": (_bad('["A1", "A2"], ["A3"]', '["A1", "A2"], ["A4"]'), 8,
                        "`groups`: unknown robot `A4`"),
    "partition twice": (_bad('["A1", "A2"], ["A3"]', '["A1", "A2"], ["A2"]'), 8,
                        "`groups`: robot `A2` is in two groups"),
    "partition repeated": (_bad('["A1", "A2"], ["A3"]', '["A1", "A1"], ["A3"]'), 8,
                           "`groups`: robot `A1` is twice in one group"),
    "partition one group": (_bad('["A1", "A2"], ["A3"]', '["A1", "A2"]'), 8,
                            "`groups` must be two or more non-empty lists"),
    "partition empty group": (_bad('["A1", "A2"], ["A3"]', '["A1"], []'), 8,
                              "`groups` must be two or more non-empty lists"),
    "partition name type": (_bad('["A1", "A2"], ["A3"]', '["A1", 2], ["A3"]'), 8,
                            "`groups`: a robot is named by a string, not int 2"),
    "partition key": (_bad("until = 6.0", "untill = 6.0"), 10,
                      "`[[faults.partition]]`: unknown key `untill`"),
    "partition order": (_bad("until = 6.0", "until = 1.0"), 10,
                        "`until` (1 s) must come after `from` (2 s)"),
    "partition from": (_bad("from = 2.0", "from = -2.0"), 9, "`from` must be zero or positive"),
    "partition not tables": (_bad('[[faults.partition]]\ngroups = [["A1", "A2"], ["A3"]]\n'
                                  "from = 2.0\nuntil = 6.0\n", ""
                                  ).replace("seed = 5", "seed = 5\npartition = 3"), 6,
                             "`partition` must be tables `[[faults.partition]]`, not int 3"),
    "crash robot": (_bad('robot = "A3"', 'robot = "A33"'), 13, "`robot`: unknown robot `A33`"),
    "crash no robot": (_bad('robot = "A3"\n', ""), 12, "`[[faults.crash]]` needs `robot`"),
    "crash no at": (_bad("at = 3.0\n", ""), 12, "`[[faults.crash]]` needs `at`"),
    "crash restart": (_bad("restart = 7.0", "restart = 3.0"), 15,
                      "`restart` (3 s) must come after `at` (3 s)"),
    "crash at type": (_bad("at = 3.0", 'at = "soon"'), 14,
                      "`at` must be a finite number of seconds, not str 'soon'"),
    "crash key": (_bad("restart = 7.0", "restrat = 7.0"), 15,
                  "`[[faults.crash]]`: unknown key `restrat`"),
    "not a table": (BASE.replace("seed = 1", "seed = 1\nfaults = 3"), 4,
                    "`faults` must be a table, not int 3"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_faults_are_refused_at_their_key(case: str, tmp_path: Path) -> None:
    text, line, message = BAD[case]
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    first = err.value.diagnostics[0]
    shown = render_all(err.value.diagnostics, err.value.sources)
    assert first.message.startswith(message), shown
    expected = line if case == "not a table" else LINE + line - 1
    assert first.span is not None and first.span.line == expected, shown
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 1
    assert not (tmp_path / "out").exists()


def test_did_you_mean_names_the_close_robot_and_key(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario(_write(tmp_path, _bad('robot = "A3"', 'robot = "A03"')))
    assert err.value.diagnostics[0].hint == "did you mean `A3`?"
    with pytest.raises(ScenarioError) as err:
        load_scenario(_write(tmp_path, _bad("loss = 0.2", "los = 0.2")))
    assert err.value.diagnostics[0].hint == "did you mean `loss`?"
