"""The result of one simulated run: everything the report, the JSON outputs and the tests read.

Arrays are indexed by period k (t_k = k·T), by agent in scenario order, and by mode in the order of
the ruleset's declarations. A monitor is one (observer, target) pair.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

REPUTATIONS = ("cooperative", "uncertain", "misbehaving", "unobserved")


@dataclass(frozen=True)
class MonitorTrace:
    """What observer ``observer`` concluded about ``target`` in every period.

    ``verdicts[k]`` is one of "cooperative", "uncertain", "misbehaving" or "unobserved";
    ``candidates[k, m]`` whether mode m was predicted; ``distances[k, m]`` the distance (the
    ruleset's, time-aligned or Hausdorff) between the prediction for mode m and the measured path
    (NaN where m was not a candidate);
    ``consensus_decided[k]`` whether the verdict differs from the one the observer would have
    reached on its own measurements alone; ``predicted[k, m]`` the predicted positions of the
    target for mode m over period k, (substeps+1, 2), NaN where not a candidate; ``measured[k]``
    the positions of the target as measured by the observer over period k.

    Where recorded (None otherwise), per period and sub-event (K, NR): ``agreed`` and ``known``,
    the target's sub-events after consensus and where they are known; ``own`` and ``own_exact``,
    the observer's own lower approximation and where it is exact, before consensus; per period
    and mode (K, NM): ``forced``, the modes forced after consensus, and ``resolved``, False
    where a candidate is within accuracy only because its prediction from the measurement's
    uncertainty box could not be resolved. Unobserved periods are all False.
    """

    observer: str
    target: str
    verdicts: tuple[str, ...]
    candidates: NDArray[np.bool_]
    distances: NDArray[np.float64]
    consensus_decided: NDArray[np.bool_]
    predicted: NDArray[np.float64]
    measured: NDArray[np.float64]
    alone: tuple[str, ...] = ()  # the verdicts from the observer's own knowledge only
    agreed: NDArray[np.bool_] | None = None
    known: NDArray[np.bool_] | None = None
    own: NDArray[np.bool_] | None = None
    own_exact: NDArray[np.bool_] | None = None
    forced: NDArray[np.bool_] | None = None
    resolved: NDArray[np.bool_] | None = None

    @property
    def reputation(self) -> tuple[str, int | None]:
        """(reputation, first misbehaving period) as in LANGUAGE.md §4.10."""
        observed = [k for k, v in enumerate(self.verdicts) if v != "unobserved"]
        if not observed:
            return "unobserved", None
        bad = [k for k in observed if self.verdicts[k] == "misbehaving"]
        if bad:
            return "misbehaving", bad[0]
        return self.verdicts[observed[-1]], None


@dataclass(frozen=True)
class ConsensusRecord:
    period: int
    target: str
    rounds: int
    diameter: int
    optimal: int


@dataclass(frozen=True)
class FaultRecord:
    """What a scenario's `[faults]` did in one period: the robots ``down`` (crashed), the
    transport's ``counts`` of bundle copies (``sent``, ``lost``, ``delivered``, ``delayed``:
    delivered rounds late, ``late``: held past the end of the period and dropped), the
    protocol's ``dropped`` copies by reason, and per pair of the period (``observer``, ``target``,
    indices of the run's names, in the verdicts' order) the round of the consensus in which its
    observer decided the target (0: before any exchange)."""

    period: int
    down: tuple[str, ...]
    counts: Mapping[str, int]
    dropped: Mapping[str, int]
    observer: NDArray[np.int64]
    target: NDArray[np.int64]
    decided: NDArray[np.int64]


@dataclass(frozen=True)
class ResilienceRecord:
    """What the consensus did with liars in one period (a scenario's `[resilience]` or
    `[liars]` tables): the kind of ``claims`` (``signed``, ``unsigned``, ``off``) and ``f``, the
    ``liars`` active, their ``lies`` (copies replaced) and ``withheld`` copies (in ``sent``),
    what the protocol ``refused`` (or dropped) by reason, the ``alarms`` raised by robots that
    are not lying in the period (kind, robot, target, sub-event or -1, signers: a liar's own
    monitor sees its lies come back) and whom each robot ``excluded`` so far."""

    period: int
    claims: str
    f: int
    liars: tuple[str, ...]
    sent: Mapping[str, int]
    refused: Mapping[str, int]
    alarms: tuple[tuple[str, str, str, int, tuple[str, ...]], ...]
    excluded: Mapping[str, tuple[str, ...]]


@dataclass(frozen=True)
class RunResult:
    """One run of a scenario.

    ``positions`` are the true positions at every integration sample, (periods·substeps + 1, N, 2);
    ``modes[k, i]`` the mode agent i was in during period k (index into ``mode_names``);
    ``goals[i]`` a goal or waypoint of agent i to draw, if its parameters have one (gx, gy).
    Where recorded (empty or None otherwise): ``region_names``, the ruleset's sub-events in
    order; ``rules_modes[k, i]`` the mode the rules chose for agent i in period k (it differs
    from ``modes`` where the agent misbehaves); ``subevents[k, i, j]`` whether sub-event j of
    agent i truly held at t_k; ``accuracy[i]`` the accuracy agent i's paths are verified to;
    ``warnings``, the scenario's warnings as text.
    """

    scenario_file: str
    ruleset_name: str
    ruleset_file: str
    period: float
    substeps: int
    names: tuple[str, ...]
    types: tuple[str, ...]
    mode_names: tuple[str, ...]
    misbehaving: frozenset[str]
    positions: NDArray[np.float64]
    modes: NDArray[np.int64]
    goals: tuple[tuple[float, float] | None, ...]
    monitors: Mapping[tuple[str, str], MonitorTrace]
    consensus: tuple[ConsensusRecord, ...]
    log: tuple[Mapping[str, Any], ...] = field(default=())
    description: str = ""
    region_names: tuple[str, ...] = ()
    rules_modes: NDArray[np.int64] | None = None
    subevents: NDArray[np.bool_] | None = None
    accuracy: tuple[float, ...] = ()
    warnings: tuple[str, ...] = ()
    faults: tuple[FaultRecord, ...] | None = None  # per period, with a `[faults]` table
    resilience: tuple[ResilienceRecord, ...] | None = None  # per period, with liars' tables

    @property
    def periods(self) -> int:
        return int(self.modes.shape[0])

    def reputation(self, observer: str, target: str) -> tuple[str, int | None]:
        trace = self.monitors.get((observer, target))
        return trace.reputation if trace is not None else ("unobserved", None)

    def verdicts_json(self) -> dict[str, Any]:
        """The contents of verdicts.json (LANGUAGE.md §7)."""
        verdicts = []
        for obs in self.names:
            for tgt in self.names:
                if obs == tgt:
                    continue
                rep, first = self.reputation(obs, tgt)
                item: dict[str, Any] = {"observer": obs, "target": tgt, "reputation": rep}
                if first is not None:
                    item["first_detection_period"] = first
                verdicts.append(item)
        consensus = [
            {
                "period": c.period,
                "target": c.target,
                "rounds": c.rounds,
                "diameter": c.diameter,
                "optimal": c.optimal,
            }
            for c in self.consensus
        ]
        out = {
            "scenario": self.scenario_file,
            "ruleset": self.ruleset_name,
            "periods": self.periods,
            "agents": list(self.names),
            "verdicts": verdicts,
            "consensus": consensus,
        }
        if self.faults is not None:
            out["faults"] = {
                k: sum(f.counts.get(k, 0) for f in self.faults)
                for k in ("sent", "lost", "delivered", "delayed", "late")
            }
        if self.resilience is not None:
            out["resilience"] = resilience_totals(self.resilience)
        return out


def resilience_totals(records: tuple[ResilienceRecord, ...]) -> dict[str, Any]:
    """A run's resilience records → the totals of verdicts.json: the consensus, the liars, the
    copies they replaced and withheld, the refusals by reason, the alarms by kind and by
    (robot, target), and whom each robot excluded at the end."""
    refused: dict[str, int] = {}
    kinds: dict[str, int] = {}
    pairs: dict[tuple[str, str, str], int] = {}
    for rec in records:
        for c, n in rec.refused.items():
            refused[c] = refused.get(c, 0) + n
        for kind, robot, target, _, _ in rec.alarms:
            kinds[kind] = kinds.get(kind, 0) + 1
            pairs[(kind, robot, target)] = pairs.get((kind, robot, target), 0) + 1
    last = records[-1] if records else None
    return {
        "claims": last.claims if last else "off",
        "f": last.f if last else 0,
        "liars": sorted({r for rec in records for r in rec.liars}),
        "lies": sum(rec.sent.get("lies", 0) for rec in records),
        "withheld": sum(rec.sent.get("withheld", 0) for rec in records),
        "refused": dict(sorted(refused.items())),
        "alarms": dict(sorted(kinds.items())),
        "alarms_by": [
            {"kind": k, "robot": r, "target": t, "count": n}
            for (k, r, t), n in sorted(pairs.items())
        ],
        "excluded": {r: list(s) for r, s in (last.excluded.items() if last else ())},
    }
