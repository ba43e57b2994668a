"""Expectations: a scenario's ``[expect]`` table → what a run must show, checked against a result.

Keys (all optional):

- ``misbehaving = { TARGET = [OBSERVER, ...] }``: exactly these observers end with the reputation
  `misbehaving` for these targets, and no other pair does;
- ``verdict_seen = [[OBSERVER, TARGET, VERDICT], ...]``: in some period the pair had this verdict;
- ``never = [[OBSERVER, TARGET, VERDICT], ...]``: in no period did it;
- ``consensus_decided = [[OBSERVER, TARGET, ALONE, TEAM], ...]``: in some period the observer's
  own knowledge gave ALONE and the team's consensus TEAM;
- ``rounds_seen = [[TARGET, ROUNDS], ...]``: in some period the consensus about TARGET took at
  least ROUNDS rounds (information crossed that many hops).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rulec.sim.result import RunResult


def check_expectations(expect: Mapping[str, Any], result: RunResult) -> list[str]:
    """Expectations and a result → the list of what does not hold (empty: all met)."""
    problems: list[str] = []
    if "misbehaving" in expect:
        problems += _misbehaving(expect["misbehaving"], result)
    for obs, tgt, verdict in expect.get("verdict_seen", []):
        trace = result.monitors.get((obs, tgt))
        if trace is None or verdict not in trace.verdicts:
            problems.append(f"{obs} never judged {tgt} `{verdict}`")
    for obs, tgt, verdict in expect.get("never", []):
        trace = result.monitors.get((obs, tgt))
        if trace is not None and verdict in trace.verdicts:
            k = trace.verdicts.index(verdict)
            problems.append(f"{obs} judged {tgt} `{verdict}` in period {k}")
    for obs, tgt, alone, team in expect.get("consensus_decided", []):
        trace = result.monitors.get((obs, tgt))
        pairs = set(zip(trace.alone, trace.verdicts, strict=True)) if trace else set()
        if (alone, team) not in pairs:
            problems.append(
                f"{obs} on {tgt}: no period was `{alone}` alone and `{team}` with the team"
            )
    for tgt, rounds in expect.get("rounds_seen", []):
        most = max((c.rounds for c in result.consensus if c.target == tgt), default=0)
        if most < rounds:
            problems.append(
                f"the consensus about {tgt} never took {rounds} rounds (at most {most})"
            )
    return problems


def _misbehaving(table: Mapping[str, list[str]], result: RunResult) -> list[str]:
    want = {(o, t) for t, observers in table.items() for o in observers}
    got = {k for k, tr in result.monitors.items() if tr.reputation[0] == "misbehaving"}
    out = [f"{o} did not flag {t}" for o, t in sorted(want - got)]
    out += [
        f"{o} flagged {t} (period {result.monitors[(o, t)].reputation[1]}), which it should not"
        for o, t in sorted(got - want)
    ]
    return out
