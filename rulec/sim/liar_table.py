"""The `[resilience]` and `[liars]` tables of a scenario (LANGUAGE.md §6), every value checked at
its key.

    [resilience]
    f = 1                 # liars tolerated besides the target (default 0)
    claims = "signed"     # "signed" (default when f >= 1) | "unsigned" | "off" (plain eq. (8))
    keys = "keys/"        # a folder written by `rulec keys` (default: keys from the seed)

    [liars.A3]
    strategy = "flip"     # rulec.sim.liars.STRATEGIES
    from = 10.0           # seconds; default 0
    until = 60.0          # default: the end of the run
    about = ["A2"]        # default: every target it measures; its own name: about itself
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rulec.diagnostics import Diagnostic, did_you_mean
from rulec.sim.fault_table import _integer, _seconds, _takes
from rulec.sim.liars import MODES, STRATEGIES, Liar, LiarPlan
from rulec.sim.reader import Reader, show

if TYPE_CHECKING:
    from rulec.runtime.keys import Keyring, Roster

__all__ = [
    "RESILIENCE_KEYS",
    "Resilience",
    "read_liars",
    "read_resilience",
    "team_keys",
    "with_claims",
]

RESILIENCE_KEYS = {"f", "claims", "keys"}
LIAR_KEYS = {"strategy", "from", "until", "about"}


@dataclass(frozen=True)
class Resilience:
    """How a run's consensus resists liars: ``f`` liars tolerated besides the target;
    ``claims``: ``signed`` (ResilientProtocol with signed claims), ``unsigned`` (f + 1
    agreeing neighbours) or ``off`` (plain eq. (8)); ``keys``: a folder of ``rulec keys``
    (None: keys made from the scenario's seed, :func:`rulec.runtime.keys.simulation_keys`)."""

    f: int = 0
    claims: str = "off"
    keys: Path | None = None

    def __post_init__(self) -> None:
        if self.claims not in MODES:
            raise ValueError(f"claims is one of {MODES}, not {self.claims!r}")
        if not (isinstance(self.f, int) and self.f >= 0):
            raise ValueError(f"f is a number of liars >= 0, not {self.f!r}")


def read_resilience(r: Reader, raw: Any, names: tuple[str, ...], folder: Path) -> Resilience | None:
    """The raw `resilience` value, the agents' names and the scenario's folder → the settings
    (None if the table is not one); problems go to ``r``."""
    if not isinstance(raw, dict):
        r.error(f"`resilience` must be a table, not {show(raw)}", "resilience")
        return None
    for key in raw:
        if key not in RESILIENCE_KEYS:
            r.error(
                f"`[resilience]`: unknown key `{key}`",
                "resilience",
                key,
                hint=did_you_mean(key, RESILIENCE_KEYS) or _takes(RESILIENCE_KEYS),
            )
    f = raw.get("f", 0)
    if not _integer(f) or not 0 <= f < max(1, len(names)):
        r.error(
            f"`f` must be a number of liars from 0 to {max(0, len(names) - 1)} (the team has "
            f"{len(names)} agents), not {show(f)}",
            "resilience",
            "f",
        )
        f = 0
    claims = raw.get("claims", "signed" if f >= 1 else "off")
    if claims not in MODES:
        r.error(
            f"`claims` must be one of {', '.join(repr(m) for m in MODES)}, not {show(claims)}",
            "resilience",
            "claims",
            hint=did_you_mean(claims, set(MODES)) if isinstance(claims, str) else None,
        )
        claims = "signed" if f >= 1 else "off"
    keys = None
    if "keys" in raw:
        value = raw["keys"]
        if not isinstance(value, str) or not value.strip() or "\0" in value:
            r.error(
                f"`keys` must name a folder written by `rulec keys`, not {show(value)}",
                "resilience",
                "keys",
            )
        else:
            keys = folder / value
            if not keys.is_dir():
                r.error(
                    f"`keys`: {value} ({keys}) is not a folder",
                    "resilience",
                    "keys",
                    hint="write one with `rulec keys`, or leave `keys` out for keys made from "
                    "the scenario's seed",
                )
                keys = None
            elif claims != "signed":
                r.error(
                    f"`keys` go with signed claims; `claims` is {claims!r}",
                    "resilience",
                    "keys",
                    hint='leave `keys` out, or set `claims = "signed"`',
                )
                keys = None
            elif not _team_keys(r, keys, names):
                keys = None
    return Resilience(int(f), str(claims), keys)


def read_liars(
    r: Reader,
    raw: Any,
    names: tuple[str, ...],
    period: float | None,
    duration: float,
    f: int,
) -> tuple[LiarPlan | None, tuple[Diagnostic, ...]]:
    """The raw `liars` value (robot → table), the agents' names, the period (None if in error),
    the duration and the resilience's f → (the plan, warnings); problems go to ``r``."""
    if not isinstance(raw, dict):
        r.error(f"`liars` must be tables `[liars.NAME]`, not {show(raw)}", "liars")
        return None, ()
    known = set(names)
    liars: list[Liar] = []
    warnings: list[Diagnostic] = []
    for robot, entry in raw.items():
        at = f"liars.{robot}"
        if robot not in known:
            r.error(
                f"`[liars.{robot}]`: unknown robot `{robot}`",
                at,
                hint=did_you_mean(robot, known) or "a liar is one of the scenario's agents",
            )
            continue
        if not isinstance(entry, dict):
            r.error(f"`liars.{robot}` must be a table, not {show(entry)}", "liars", robot)
            continue
        liar = _liar(r, robot, entry, at, known)
        if liar is None:
            continue
        liars.append(liar)
        if liar.start >= duration:
            warnings.append(
                Diagnostic(
                    "scenario",
                    "warning",
                    f"this liar starts at {liar.start:g} s, after the run ends "
                    f"({duration:g} s): it changes nothing",
                    r.where(at, "from"),
                    "start it within the run, or lengthen `duration`",
                )
            )
    others = [x for x in liars if x.about != frozenset({x.robot})]  # not the target alone
    if len(others) > f:
        warnings.append(
            Diagnostic(
                "scenario",
                "warning",
                f"{len(others)} liar{'s' if len(others) != 1 else ''} about other robots and "
                f"`f` = {f}: with more liars than f the consensus may accept a lie",
                r.where("liars"),
                "set `[resilience] f` to the number of liars to tolerate them",
            )
        )
    return LiarPlan(tuple(liars), period or 1.0), tuple(warnings)


def _liar(r: Reader, robot: str, entry: Mapping[str, Any], at: str, known: set[str]) -> Liar | None:
    for key in entry:
        if key not in LIAR_KEYS:
            r.error(
                f"`[{at}]`: unknown key `{key}`",
                at,
                key,
                hint=did_you_mean(key, LIAR_KEYS) or _takes(LIAR_KEYS),
            )
    ok = True
    strategy = entry.get("strategy")
    if "strategy" not in entry:
        r.error(
            f"`[{at}]` needs `strategy`, one of {', '.join(STRATEGIES)}",
            at,
        )
        ok = False
    elif strategy not in STRATEGIES:
        r.error(
            f"`strategy` must be one of {', '.join(repr(s) for s in STRATEGIES)}, not "
            f"{show(strategy)}",
            at,
            "strategy",
            hint=did_you_mean(strategy, set(STRATEGIES)) if isinstance(strategy, str) else None,
        )
        ok = False
    start = _seconds(r, entry, "from", at, 0.0)
    end = _seconds(r, entry, "until", at, math.inf) if "until" in entry else math.inf
    if start is not None and end is not None and end <= start:
        r.error(f"`until` ({end:g} s) must come after `from` ({start:g} s)", at, "until")
        ok = False
    about: frozenset[str] | None = None
    if "about" in entry:
        value = entry["about"]
        if not isinstance(value, list) or not value:
            r.error(
                f'`about` must be a non-empty list of agents, such as ["A2"], not {show(value)}',
                at,
                "about",
            )
            ok = False
        else:
            for who in value:
                if not isinstance(who, str):
                    r.error(f"`about`: an agent is named by a string, not {show(who)}", at, "about")
                    ok = False
                elif who not in known:
                    r.error(
                        f"`about`: unknown agent `{who}`",
                        at,
                        "about",
                        hint=did_you_mean(who, known),
                    )
                    ok = False
            if ok:
                about = frozenset(value)
    if not ok or start is None or end is None:
        return None
    return Liar(robot, str(strategy), start, end, about)


def _team_keys(r: Reader, folder: Path, names: tuple[str, ...]) -> bool:
    """Whether a folder holds the roster and every agent's key (problems go to ``r``, each at
    its key file)."""
    from rulec.keyfiles import KeyFileError

    try:
        team_keys(folder, names)
    except KeyFileError as err:
        r.error(
            f"`keys`: the folder {folder} cannot sign for the team (below)",
            "resilience",
            "keys",
            hint="write the team's keys with `rulec keys`",
        )
        r.problems.extend(err.diagnostics)
        return False
    return True


def team_keys(folder: Path, names: tuple[str, ...]) -> tuple[Keyring, Roster]:
    """A folder of ``rulec keys`` → the keyring of the agents ``names`` and the team's roster
    (KeyFileError if a file is missing or wrong)."""
    from rulec.keyfiles import ROSTER, load_keyring, load_roster

    roster = load_roster(folder / ROSTER)
    return load_keyring(folder, names, roster), roster


def with_claims(resilience: Resilience | None, claims: str | None) -> Resilience | None:
    """A scenario's resilience with its kind of claims replaced (``rulec simulate
    --resilience``; None: as the scenario says). ``f`` and ``keys`` stay the scenario's."""
    if claims is None:
        return resilience
    base = resilience or Resilience()
    return Resilience(base.f, claims, base.keys)
