"""The `[faults]` table of a scenario (LANGUAGE.md §6) → a :class:`~rulec.runtime.faults.FaultPlan`,
every value checked at its key.

    [faults]
    loss = 0.2              # probability that a bundle is lost
    delay = [0, 2]          # rounds late: an integer, or [lo, hi] drawn per bundle
    seed = 5                # default: the scenario's seed

    [[faults.partition]]    # links between the groups cut from `from` until `until` (seconds)
    groups = [["A1", "A2"], ["A3", "A4"]]
    from = 10.0
    until = 20.0

    [[faults.crash]]        # A3 down from `at` until `restart` (seconds; no restart: never)
    robot = "A3"
    at = 12.0
    restart = 30.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from rulec.diagnostics import Diagnostic, did_you_mean
from rulec.runtime.faults import MAX_DELAY, Crash, FaultPlan, Partition
from rulec.sim.reader import Reader, finite, show

FAULT_KEYS = {"loss", "delay", "seed", "partition", "crash"}
PARTITION_KEYS = {"groups", "from", "until"}
CRASH_KEYS = {"robot", "at", "restart"}
MAX_SEED = 2**63 - 1


def read_faults(
    r: Reader,
    raw: Any,
    names: tuple[str, ...],
    seed: int,
    period: float | None,
    duration: float,
) -> tuple[FaultPlan | None, tuple[Diagnostic, ...]]:
    """The raw `faults` value, the agents' names, the scenario's seed, its period (None if the
    agents' periods are in error) and duration → (the plan, warnings); problems go to ``r``."""
    if not isinstance(raw, dict):
        r.error(f"`faults` must be a table, not {show(raw)}", "faults")
        return None, ()
    for key in raw:
        if key not in FAULT_KEYS:
            r.error(
                f"`[faults]`: unknown key `{key}`",
                "faults",
                key,
                hint=did_you_mean(key, FAULT_KEYS) or _takes(FAULT_KEYS),
            )
    loss = 0.0
    if "loss" in raw:
        loss = r.number(raw, "loss", 0.0, "faults")
        if not 0.0 <= loss <= 1.0:
            r.error(f"`loss` must be a probability from 0 to 1, not {loss:g}", "faults", "loss")
            loss = 0.0
    delay = _delay(r, raw)
    own_seed = raw.get("seed", seed)
    if not _integer(own_seed) or not 0 <= own_seed <= MAX_SEED:
        r.error(f"`seed` must be a non-negative integer, not {show(own_seed)}", "faults", "seed")
        own_seed = seed
    known = set(names)
    partitions = tuple(
        p
        for i, entry in enumerate(_entries(r, raw, "partition"))
        if (p := _partition(r, entry, i, known)) is not None
    )
    crashes = tuple(
        c
        for i, entry in enumerate(_entries(r, raw, "crash"))
        if (c := _crash(r, entry, i, known)) is not None
    )
    plan = FaultPlan(int(own_seed), loss, delay, partitions, crashes, period or 1.0)
    return plan, _late_windows(r, plan, duration)


def _takes(keys: set[str]) -> str:
    return "it takes " + ", ".join(f"`{k}`" for k in sorted(keys))


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _delay(r: Reader, raw: Mapping[str, Any]) -> tuple[int, int]:
    """`delay`: rounds ≥ 0, or [lo, hi] with lo ≤ hi."""
    if "delay" not in raw:
        return (0, 0)
    value = raw["delay"]
    bounds = [value, value] if _integer(value) else value
    ok = (
        isinstance(bounds, list)
        and len(bounds) == 2
        and all(_integer(b) and 0 <= b <= MAX_DELAY for b in bounds)
        and bounds[0] <= bounds[1]
    )
    if not ok:
        r.error(
            f"`delay` must be rounds from 0 to {MAX_DELAY}, an integer or [lo, hi] with "
            f"lo <= hi, not {show(value)}",
            "faults",
            "delay",
        )
        return (0, 0)
    return (int(bounds[0]), int(bounds[1]))


def _entries(
    r: Reader, raw: Mapping[str, Any], key: str, table: str = "faults"
) -> list[Mapping[str, Any]]:
    """`[[TABLE.KEY]]` → its tables (problems reported)."""
    value = raw.get(key, [])
    if not isinstance(value, list) or not all(isinstance(e, dict) for e in value):
        r.error(
            f"`{key}` must be tables `[[{table}.{key}]]`, not {show(value)}",
            table,
            key,
        )
        return []
    return value


def _window(
    r: Reader, entry: Mapping[str, Any], at: str, keys: tuple[str, str], required: bool
) -> tuple[float, float] | None:
    """The (start, end) keys of a fault's table → the window in seconds, end inf if absent."""
    first, second = keys
    if required and first not in entry:
        r.error(f"`[[{at.split('#')[0]}]]` needs `{first}`, when it starts (seconds)", at)
        return None
    start = _seconds(r, entry, first, at, 0.0)
    end = _seconds(r, entry, second, at, math.inf) if second in entry else math.inf
    if start is None or end is None:
        return None
    if end <= start:
        r.error(f"`{second}` ({end:g} s) must come after `{first}` ({start:g} s)", at, second)
        return None
    return start, end


def _seconds(
    r: Reader, entry: Mapping[str, Any], key: str, at: str, default: float
) -> float | None:
    value = entry.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not finite(value):
        r.error(f"`{key}` must be a finite number of seconds, not {show(value)}", at, key)
        return None
    if value < 0:
        r.error(
            f"`{key}` must be zero or positive (seconds from the start), not {value:g}", at, key
        )
        return None
    return float(value)


def _robot(r: Reader, who: Any, known: set[str], at: str, key: str) -> bool:
    if not isinstance(who, str):
        r.error(f"`{key}`: a robot is named by a string, not {show(who)}", at, key)
        return False
    if who not in known:
        r.error(f"`{key}`: unknown robot `{who}`", at, key, hint=did_you_mean(who, known))
        return False
    return True


def _unknown_keys(r: Reader, entry: Mapping[str, Any], allowed: set[str], at: str) -> None:
    for key in entry:
        if key not in allowed:
            what = at.split("#")[0]
            r.error(
                f"`[[{what}]]`: unknown key `{key}`",
                at,
                key,
                hint=did_you_mean(key, allowed) or _takes(allowed),
            )


def _partition(
    r: Reader, entry: Mapping[str, Any], index: int, known: set[str]
) -> Partition | None:
    at = f"faults.partition#{index}"
    _unknown_keys(r, entry, PARTITION_KEYS, at)
    groups = entry.get("groups")
    if not (
        isinstance(groups, list)
        and len(groups) >= 2
        and all(isinstance(g, list) and g for g in groups)
    ):
        r.error(
            "`groups` must be two or more non-empty lists of robot names, such as "
            f'[["A1", "A2"], ["A3"]], not {show(groups)}',
            at,
            "groups",
        )
        return None
    ok = True
    seen: dict[str, int] = {}
    for g_index, g in enumerate(groups):
        for who in g:
            if not _robot(r, who, known, at, "groups"):
                ok = False
            elif who in seen:
                twice = "twice in one group" if seen[who] == g_index else "in two groups"
                r.error(f"`groups`: robot `{who}` is {twice}", at, "groups")
                ok = False
            else:
                seen[who] = g_index
    window = _window(r, entry, at, ("from", "until"), False)
    if not ok or window is None:
        return None
    return Partition(tuple(frozenset(g) for g in groups), *window)


def _crash(r: Reader, entry: Mapping[str, Any], index: int, known: set[str]) -> Crash | None:
    at = f"faults.crash#{index}"
    _unknown_keys(r, entry, CRASH_KEYS, at)
    if "robot" not in entry:
        r.error("`[[faults.crash]]` needs `robot`, the name of the robot that crashes", at)
        return None
    ok = _robot(r, entry["robot"], known, at, "robot")
    window = _window(r, entry, at, ("at", "restart"), True)
    if not ok or window is None:
        return None
    return Crash(str(entry["robot"]), *window)


def _late_windows(r: Reader, plan: FaultPlan, duration: float) -> tuple[Diagnostic, ...]:
    """Warnings for partitions and crashes that start after the run has ended."""
    out = []
    for kind, windows in (
        ("partition", [p.start for p in plan.partitions]),
        ("crash", [c.start for c in plan.crashes]),
    ):
        key = "from" if kind == "partition" else "at"
        for i, start in enumerate(windows):
            if start >= duration:
                out.append(
                    Diagnostic(
                        "scenario",
                        "warning",
                        f"this {kind} starts at {start:g} s, after the run ends "
                        f"({duration:g} s): it changes nothing",
                        r.where(f"faults.{kind}#{i}", key),
                        "start it within the run, or lengthen `duration`",
                    )
                )
    return tuple(out)
