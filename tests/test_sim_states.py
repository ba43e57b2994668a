"""A scenario agent must give every state of the ruleset a start value: a state left out is an
error at the agent, never a silent 0 (docs/LANGUAGE.md §6)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.sim.scenario import ScenarioError, load_scenario

RULES = """ruleset three
period 1
accuracy 1
state x, y, h
dynamics { der x = cos(h)  der y = sin(h)  der h = 0 }
pose x, y heading h
region r = disc(radius 5)
mode M initial {}
mode N {}
rule M -> N when r
rule N -> M when not r
visibility { sensor range 100 }
"""
STATES = ("x", "y", "h")


def _scenario(folder: Path, given_a: dict[str, str], raw_b: str) -> Path:
    (folder / "three.rules").write_text(RULES)
    table = ", ".join(f"{k} = {v}" for k, v in given_a.items())
    path = folder / "s.toml"
    path.write_text(
        'ruleset = "three.rules"\nduration = 3.0\n'
        f'[[agent]]\nname = "A"\nstate = {{ {table} }}\n'
        f'[[agent]]\nname = "B"\n{raw_b}'
    )
    return path


@settings(max_examples=40, deadline=None)
@given(
    st.sets(st.sampled_from(STATES)),
    st.dictionaries(st.sampled_from(STATES), st.booleans()),  # state → given in degrees
)
def test_a_state_left_out_is_an_error(keys: set[str], in_degrees: dict[str, bool]) -> None:
    import tempfile

    given_a = {(f"{k}_deg" if in_degrees.get(k) else k): "1.5" for k in sorted(keys)}
    with tempfile.TemporaryDirectory() as tmp:
        path = _scenario(Path(tmp), given_a, "state = { x = 0.0, y = 9.0, h = 0.0 }\n")
        left_out = [s for s in STATES if s not in keys]  # the oracle
        if not left_out:
            scenario, _ = load_scenario(path)
            assert set(scenario.agents[0].state) == set(STATES)
            return
        with pytest.raises(ScenarioError) as err:
            load_scenario(path)
    (d,) = err.value.diagnostics
    listed = ", ".join(f"`{s}`" for s in left_out)
    assert d.message.startswith(f"agent `A`: no start value for state {listed}; ")
    assert d.span is not None and d.span.line == 5  # at the agent's `state`


def test_an_agent_without_a_state_table_is_told_at_its_name(tmp_path: Path) -> None:
    path = _scenario(tmp_path, {"x": "0", "y": "0", "h": "0"}, "")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    (d,) = err.value.diagnostics
    assert d.message.startswith("agent `B`: no start value for state `x`, `y`, `h`")
    assert d.span is not None and d.span.line == 7  # at its name
    assert d.hint == "give them all, e.g. state = { x = 0, y = 0, h = 0 }"
