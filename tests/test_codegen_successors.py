"""Exactness of the predictor on random rulesets: equal to brute-force enumeration (hypothesis).

Guards repeat sub-events and events (so Kleene logic alone would over-approximate), mix own-state
conditions, share variables between events, and use wildcard rules.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec.codegen.loader import load_monitor
from rulec.model import reference as ref
from rulec.pipeline import load

HEAD = """ruleset random
param r = 10
period 1.0
accuracy 1.0
state x, y
input u in {0, 1}
pose x, y heading 0
dynamics {
  der x = u
  der y = 0
}
region A = disc(radius r)
region B = box(ahead 0 .. r, left 0 .. r)
region C = sector(range 0 .. r, bearing 315 .. 45)
region D = disc(radius 2 * r)
event e1 = A or B
event e2 = B and not C
event e3 = e1 implies (x > 0)
event e4 = (D if y < 1 else not A)
mode M0 initial { u = 0 }
mode M1 { u = 1 }
mode M2 { u = 0 }
"""
LEAVES = ["A", "B", "C", "D", "e1", "e2", "e3", "e4", "x > 0", "y < 1", "true"]


def guard(depth: int) -> st.SearchStrategy[str]:
    leaf = st.sampled_from(LEAVES)
    if depth == 0:
        return leaf
    sub = guard(depth - 1)
    return st.one_of(
        leaf,
        sub.map(lambda g: f"not ({g})"),
        st.tuples(sub, st.sampled_from(["and", "or", "implies"]), sub).map(
            lambda t: f"({t[0]}) {t[1]} ({t[2]})"
        ),
    )


rule = st.tuples(
    st.sampled_from(["M0", "M1", "M2", "*"]), st.sampled_from(["M0", "M1", "M2"]), guard(2)
)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import os

    path = tmp_path_factory.mktemp("random")
    os.environ["RULEC_CACHE"] = str(path / "cache")
    return path


def ruleset(rules: list[tuple[str, str, str]]) -> str:
    lines = [f"rule {s} -> {t} when {g}" for s, t, g in rules if s != t]
    return HEAD + "\n".join(lines) + "\n"


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(rules=st.lists(rule, min_size=1, max_size=5), data=st.data())
def test_successors_equal_brute_force(workdir: Path, rules, data) -> None:  # type: ignore[no-untyped-def]
    path = workdir / "random.rules"
    path.write_text(ruleset(rules))
    model = load(path)
    m = load_monitor(path)
    for _ in range(10):
        s = {r: data.draw(st.sampled_from([True, False, None])) for r in model.regions}
        q = {x: data.draw(st.sampled_from([-1.0, 0.0, 0.5, 2.0, None])) for x in model.state_names}
        modes = data.draw(st.lists(st.sampled_from(model.mode_names), min_size=1, unique=True))
        assert m.successors(modes, s, q) == ref.successors(model, modes, s, q), ruleset(rules)
