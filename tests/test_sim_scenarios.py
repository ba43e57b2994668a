"""Every shipped scenario is judged as it says; runs are reproducible; bad scenarios are refused
with the file, line and column of the problem."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rulec.cli import main
from rulec.diagnostics import render_all
from rulec.sim.expect import check_expectations
from rulec.sim.run import simulate
from rulec.sim.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenario_is_judged_as_it_says(path: Path) -> None:
    scenario, model = load_scenario(path)
    assert scenario.expect, "every shipped scenario states what it must show"
    result = simulate(scenario, model)
    assert check_expectations(scenario.expect, result) == []
    cooperative = {a.name for a in scenario.agents if not a.behaviour.misbehaving}
    for (obs, tgt), trace in result.monitors.items():
        if tgt in cooperative:
            assert trace.reputation[0] != "misbehaving", f"{obs} falsely flags {tgt}"


def test_the_paper_experiment() -> None:
    scenario, model = load_scenario(ROOT / "scenarios" / "planet_a2_fast.toml")
    result = simulate(scenario, model)
    flagged = {k for k, t in result.monitors.items() if t.reputation[0] == "misbehaving"}
    assert flagged == {("A1", "A2"), ("A3", "A2"), ("A4", "A2")}
    assert result.types == ("default", "Locomove", "Skywalker", "default")


def test_runs_are_reproducible_from_the_seed(tmp_path: Path) -> None:
    path = ROOT / "scenarios" / "example1_stuck.toml"
    for name in ("a", "b"):
        assert main(["simulate", str(path), "--out", str(tmp_path / name)]) == 0
    for f in ("verdicts.json", "log.jsonl", "report.html", "trajectories.png", "monitors.png"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_verdicts_json_follows_the_contract(tmp_path: Path) -> None:
    assert main(["simulate", str(SCENARIOS[0]), "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "verdicts.json").read_text())
    assert list(data) == ["scenario", "ruleset", "periods", "agents", "verdicts", "consensus"]
    reps = {"cooperative", "uncertain", "misbehaving", "unobserved"}
    for v in data["verdicts"]:
        assert {"observer", "target", "reputation"} <= v.keys() and v["reputation"] in reps
    for c in data["consensus"]:
        assert {"period", "target", "rounds", "diameter"} <= c.keys()
        assert 0 <= c["rounds"] <= c["diameter"]


@pytest.mark.parametrize("name", ["planet_a2_fast", "example1_relay"])
def test_consensus_rounds_stay_within_the_diameter(name: str) -> None:
    scenario, model = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    result = simulate(scenario, model)
    assert result.consensus
    for c in result.consensus:
        assert 0 <= c.rounds <= c.diameter
        assert c.optimal <= c.diameter
    if name == "example1_relay":  # the sub-event that convicts H crosses two hops
        first = [c for c in result.consensus if c.target == "H" and c.period == 0]
        assert [(c.rounds, c.optimal, c.diameter) for c in first] == [(2, 2, 3)]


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
"""

BAD = {
    "toml": (BASE.replace("duration = 10.0", "duration = = 10"), 2, "not valid TOML"),
    "unknown key": ("speed = 3\n" + BASE, 1, "unknown key `speed`"),
    "agent key": (BASE + "speed = 3\n", 19, "agent `A2`: unknown key `speed`"),
    "agent type": (BASE.replace('name = "A2"', 'name = "A2"\ntype = "Jet"'), 17,
                   "agent `A2`: unknown agent type `Jet`"),
    "state name": (BASE.replace("x = 900.0", "z = 900.0"), 17, "agent `A2`: state: unknown name "
                   "`z`"),
    "behaviour": (BASE + 'behavior = { kind = "sleepy" }\n', 19,
                  "agent `A2`: unknown behaviour str 'sleepy'"),
    "mode": (BASE + 'behavior = { kind = "stuck", mode = "Up", from = 1.0 }\n', 19,
             "agent `A2`: unknown mode `Up`"),
    "missing": (BASE + 'behavior = { kind = "swap", mode = "Left" }\n', 19,
                "agent `A2`: behaviour `swap` needs `instead`"),
    "duration": (BASE.replace("duration = 10.0", "duration = -1.0"), 2,
                 "`duration` must be positive"),
    "link": (BASE.replace("range = 5000.0", 'links = [["A1", "A9"]]'), 9,
             "link names unknown agent `A9`"),
    "sensing key": (BASE.replace("noise = 0.5", "noize = 0.5"), 6,
                    "`[sensing]`: unknown key `noize`"),
    "require": (BASE.replace("params = { psi0_deg = 180 }", "params = { d1 = 700 }"), 18,
                "agent `A2`: its params break `require 0 < d1 and d1 < d2`"),
    "deg twice": (BASE.replace("params = { psi0_deg = 180 }",
                               "params = { psi0_deg = 180, psi0 = 1 }"), 18,
                  "agent `A2`: params: `psi0` is given twice"),
    "expect verdict": (BASE + '[expect]\nnever = [["A1", "A2", "misbehavng"]]\n', 20,
                       "`never`: unknown verdict str 'misbehavng'"),
    "expect agent": (BASE + "[expect]\nmisbehaving = { A7 = [] }\n", 20,
                     "`misbehaving`: unknown agent str 'A7'"),
    "expect key": (BASE + "[expect]\nbogus = 1\n", 20, "`[expect]`: unknown key `bogus`"),
    "too long": (BASE.replace("duration = 10.0", "duration = 1e300"), 2, "`duration` 1e+300 s"),
    # values of the wrong type: a message naming the key and what was expected, never a crash
    "type table": (BASE.replace('name = "A2"', 'name = "A2"\ntype = { a = 1 }'), 17,
                   "agent `A2`: `type` must be the name of an agent type, not dict {'a': 1}"),
    "type list": (BASE.replace('name = "A2"', 'name = "A2"\ntype = ["Jet"]'), 17,
                  "agent `A2`: `type` must be the name of an agent type, not list ['Jet']"),
    "mode table": (BASE + "mode = { a = 1 }\n", 19,
                   "agent `A2`: `mode` must be the name of a mode, not dict {'a': 1}"),
    "kind list": (BASE + 'behavior = { kind = ["stuck"] }\n', 19,
                  "agent `A2`: behaviour `kind` must be a string, not list ['stuck']"),
    "kind table": (BASE + "behavior = { kind = { a = 1 } }\n", 19,
                   "agent `A2`: behaviour `kind` must be a string, not dict {'a': 1}"),
    "behaviour string": (BASE + 'behavior = "stuck"\n', 19,
                         "agent `A2`: `behavior` must be a table such as { kind = \"stuck\""),
    "british spelling": (BASE + 'behaviour = { kind = "stuck", mode = "Up" }\n', 19,
                         "agent `A2`: unknown mode `Up`"),
    "both spellings": (BASE + 'behavior = { kind = "stuck", mode = "Left" }\n'
                       'behaviour = { kind = "cooperative" }\n', 20,
                       "agent `A2`: give `behavior` or `behaviour`, not both"),
    "from negative": (BASE + 'behavior = { kind = "stuck", mode = "Left", from = -1.0 }\n', 19,
                      "agent `A2`: behaviour `stuck`: `from` must be zero or positive"),
    "from infinite": (BASE + 'behavior = { kind = "force", mode = "Left", from = inf }\n', 19,
                      "agent `A2`: behaviour `force`: `from` must be finite, not inf"),
    "delay too long": (BASE + 'behavior = { kind = "delay", periods = 100000000000 }\n', 19,
                       "agent `A2`: behaviour `delay`: `periods` must be from 1 to 10000"),
    "expect name list": (BASE + '[expect]\nverdict_seen = [[["A1"], "A2", "misbehaving"]]\n', 20,
                         "`verdict_seen`: an agent name must be a string, not list ['A1']"),
    "expect verdict list": (BASE + '[expect]\nnever = [["A1", "A2", ["misbehaving"]]]\n', 20,
                            "`never`: unknown verdict list ['misbehaving']"),
    "rounds name list": (BASE + '[expect]\nrounds_seen = [[["A2"], 1]]\n', 20,
                         "`rounds_seen`: an agent name must be a string, not list ['A2']"),
    "rounds negative": (BASE + '[expect]\nrounds_seen = [["A2", -1]]\n', 20,
                        "`rounds_seen`: the number of rounds must be an integer >= 0"),
    "description list": ('description = ["x"]\n' + BASE, 1,
                         "`description` must be a string, not list ['x']"),
    "range negative": (BASE.replace("range = 5000.0", "range = -1.0"), 9,
                       "`range` must be zero or positive, not -1"),
    "noise huge": (BASE.replace("noise = 0.5", "noise = 1e300"), 6,
                   "`noise` must be from 0 to 1e+12, not 1e+300"),
    "shorter than a period": (BASE.replace("duration = 10.0", "duration = 0.5"), 2,
                              "`duration` 0.5 s is shorter than one period (1 s)"),
    "too much work": (BASE.replace("duration = 10.0", "duration = 10000.0\nsubsteps = 1000"), 2,
                      "the run is too large: 10000 periods × 2 observer-target pairs × 3 modes × "
                      "1001 samples = 6.01e+07 predicted samples; at most 5e+07 are simulated"),
    "second agent's name": (BASE.replace('name = "A2"', 'name = "A 2"'), 16,
                            "an agent's `name` must be 1 to 40 letters"),
    "second agent named twice": (BASE.replace('name = "A2"', 'name = "A1"'), 16,
                                 "two agents are named `A1`"),
    "ruleset missing": (BASE.replace("example1.rules", "nope.rules"), 1,
                        "`ruleset`: ../rulesets/nope.rules ("),
    "ruleset empty": (BASE.replace("../rulesets/example1.rules", ""), 1,
                      "`ruleset` must name the ruleset file, relative to the scenario"),
}  # fmt: skip


def test_without_a_communication_table_nobody_talks(tmp_path: Path) -> None:
    path = tmp_path / "scenarios" / "quiet.toml"
    path.parent.mkdir()
    (tmp_path / "rulesets").symlink_to(ROOT / "rulesets")
    path.write_text(BASE.replace("[communication]\nrange = 5000.0\n", ""))
    scenario, _ = load_scenario(path)
    assert scenario.links == () and scenario.comm_range is None


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_is_refused_with_its_position(case: str, tmp_path: Path) -> None:
    text, line, message = BAD[case]
    path = tmp_path / "scenarios" / "bad.toml"
    path.parent.mkdir()
    (tmp_path / "rulesets").symlink_to(ROOT / "rulesets")
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    first = err.value.diagnostics[0]
    assert first.message.startswith(message), render_all(err.value.diagnostics, err.value.sources)
    assert first.span is not None and first.span.line == line
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 1
    assert not (tmp_path / "out").exists()
