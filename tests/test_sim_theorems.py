"""Theorems 1 and 2 of the paper, through the generated monitors, on random graphs and visibilities.

With every column of V non-null and a connected graph, every observer ends the consensus with the
true sub-events in at most diam(G) rounds (the optimal bound exactly, for the coverage), and every
observer's prediction and verdict equal those of a centralised monitor that knows every sub-event.
With null columns, those sub-events stay unknown (unless some observer measured a 1) and no
observer's verdict on a cooperative target is a false `misbehaving`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rulec
from rulec.runtime import consensus as cons
from rulec.runtime import verify as ver

ROOT = Path(__file__).resolve().parent.parent
MONITORS = {name: rulec.load_monitor(ROOT / "rulesets" / f"{name}.rules")
            for name in ("example1", "planet")}  # fmt: skip


@st.composite
def situations(draw: Any, nonnull: bool) -> dict[str, Any]:
    name = draw(st.sampled_from(sorted(MONITORS)))
    core = MONITORS[name].core
    nr, nm = len(core.REGIONS), len(core.MODES)
    n = draw(st.integers(1, 7))
    parent = [draw(st.integers(0, i - 1)) for i in range(1, n)]
    a = np.zeros((n, n), dtype=bool)
    for i, p in enumerate(parent, start=1):
        a[i, p] = a[p, i] = True
    for i, j in draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=6)):
        if i != j:
            a[i, j] = a[j, i] = True
    v = np.array(draw(st.lists(st.lists(st.booleans(), min_size=nr, max_size=nr), min_size=n,
                               max_size=n)), dtype=bool)  # fmt: skip
    if nonnull:
        for j in range(nr):
            if not v[:, j].any():
                v[draw(st.integers(0, n - 1)), j] = True
    s = np.array(draw(st.lists(st.booleans(), min_size=nr, max_size=nr)), dtype=bool)
    keep = np.array(draw(st.lists(st.lists(st.booleans(), min_size=nr, max_size=nr), min_size=n,
                                  max_size=n)), dtype=bool)  # fmt: skip
    x0 = np.where(v, s, s & keep)  # a lower approximation, exact where visible
    mode = draw(st.integers(0, nm - 1))
    agent = draw(st.sampled_from(core.AGENT_TYPES))
    return {"name": name, "a": a, "v": v, "s": s, "x0": x0, "mode": mode, "agent": agent}


def _state(core: Any, agent: str) -> np.ndarray:
    q = np.zeros(len(core.STATES))
    if "v" in core.STATES:
        q[core.STATES.index("v")] = float(core.param_row(agent)[core.PARAM_NAMES.index("v_cruise")])
    return q


def _judge(core: Any, pred: Any, sit: dict[str, Any], S_val: Any, S_known: Any, actual: int) -> Any:
    """Every observer's (possible, forced, verdict) when the target actually enters ``actual``."""
    n = S_val.shape[0]
    P = np.tile(core.param_row(sit["agent"]), (n, 1))
    Q = np.tile(_state(core, sit["agent"]), (n, 1))
    M = np.zeros((n, len(core.MODES)), dtype=bool)
    M[:, sit["mode"]] = True
    X = np.asarray(core.conditions(Q, P), dtype=bool)
    possible, forced = pred.successors(M, S_val, S_known, X, np.ones_like(X))
    measured = core.predict(np.eye(len(core.MODES), dtype=bool)[[actual] * n], Q, P)[:, actual]
    within, _ = core.verify(possible, Q, P, measured)
    return possible, forced, ver.verdict(within, forced)


@settings(max_examples=60, deadline=None)
@given(situations(nonnull=True), st.booleans())
def test_theorems_1_and_2(sit: dict[str, Any], misbehave: bool) -> None:
    mon = MONITORS[sit["name"]]
    core, pred = mon.core, mon.predictor
    res = cons.logical_consensus(sit["x0"], sit["v"], sit["a"])
    n = sit["a"].shape[0]
    assert (np.asarray(res.x) == sit["s"][None, :]).all()  # 1·s_h
    assert np.asarray(res.known).all()
    bound, _ = cons.optimal_rounds(sit["v"], sit["a"])
    assert int(res.rounds) <= bound <= cons.diameter(sit["a"])
    assert int(res.rounds_coverage) == bound
    # The target's true next mode, and a deviation from it when it misbehaves.
    P1 = core.param_row(sit["agent"])[None]
    Q1 = _state(core, sit["agent"])[None]
    chosen = int(core.step(np.array([sit["mode"]]), sit["s"][None], Q1, P1)[0])
    actual = (chosen + 1) % len(core.MODES) if misbehave else chosen
    central = _judge(core, pred, sit, np.tile(sit["s"], (n, 1)), np.ones((n, len(sit["s"])), bool),
                     actual)  # fmt: skip
    team = _judge(core, pred, sit, np.asarray(res.x), np.asarray(res.known), actual)
    for c, t in zip(central, team, strict=True):
        assert (np.asarray(c) == np.asarray(t)).all()
    assert np.asarray(team[0])[:, chosen].all()
    if not misbehave:
        assert (np.asarray(team[2]) == ver.COOPERATIVE).all()
        return
    # The deviation is detected exactly when its path leaves the accuracy of the rules' choice.
    paths = core.predict(np.ones((1, len(core.MODES)), dtype=bool), Q1, P1)[0]
    assert core.DISTANCE == "aligned"  # the default: the largest gap at one sample time
    gap = np.linalg.norm(paths[actual] - paths[chosen], axis=-1).max()
    apart = gap > float(core.accuracy(P1)[0])
    assert (np.asarray(team[2]) == ver.MISBEHAVING).all() == bool(apart)


@settings(max_examples=60, deadline=None)
@given(situations(nonnull=False))
def test_null_columns_stay_unknown_and_raise_no_false_alarm(sit: dict[str, Any]) -> None:
    mon = MONITORS[sit["name"]]
    core, pred = mon.core, mon.predictor
    res = cons.logical_consensus(sit["x0"], sit["v"], sit["a"])
    x, known = np.asarray(res.x), np.asarray(res.known)
    assert (x <= sit["s"][None, :]).all()  # never a false 1
    null = ~sit["v"].any(axis=0)
    assert (known[:, null] == x[:, null]).all()  # unknown unless someone measured a 1
    P1 = core.param_row(sit["agent"])[None]
    Q1 = _state(core, sit["agent"])[None]
    chosen = int(core.step(np.array([sit["mode"]]), sit["s"][None], Q1, P1)[0])
    possible, _, verdict = _judge(core, pred, sit, x, known, chosen)
    assert np.asarray(possible)[:, chosen].all()  # the true mode is always predicted
    assert (np.asarray(verdict) != ver.MISBEHAVING).all()


@pytest.mark.parametrize("name", sorted(MONITORS))
def test_a_mode_with_no_rule_enabled_stays(name: str) -> None:
    core = MONITORS[name].core
    P = core.param_row()[None]
    Q = np.zeros((1, len(core.STATES)))
    S = np.zeros((1, len(core.REGIONS)), dtype=bool)
    for m in range(len(core.MODES)):
        guards = np.asarray(core.guards(S, Q, P))
        out = int(core.step(np.array([m]), S, Q, P)[0])
        enabled = [r for r in range(guards.shape[1]) if guards[0, r] and m in core.RULE_SOURCES[r]]
        assert out == (core.RULE_TARGETS[enabled[0]] if enabled else m)
