"""Behaviours: an agent's `behavior` table of a scenario (LANGUAGE.md §6) → :class:`Behaviour`,
every key checked for its type and range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rulec.diagnostics import did_you_mean
from rulec.sim.reader import Reader, finite, show

BEHAVIOURS: dict[str, dict[str, type | tuple[type, ...]]] = {
    "cooperative": {},
    "stuck": {"mode": str, "from": (int, float)},
    "force": {"mode": str, "from": (int, float)},
    "swap": {"mode": str, "instead": str},
    "delay": {"periods": int},
    "bias": {"heading_deg": (int, float), "from": (int, float)},
}
OPTIONAL = {"from": 0.0}


@dataclass(frozen=True)
class Behaviour:
    kind: str = "cooperative"
    mode: str | None = None
    start: float = 0.0  # `from`, seconds
    instead: str | None = None
    periods: int = 0
    heading: float = 0.0  # radians

    @property
    def misbehaving(self) -> bool:
        return self.kind != "cooperative"


def read_behaviour(
    r: Reader, raw: Any, modes: tuple[str, ...], name: str, at: tuple[str, ...], max_periods: int
) -> Behaviour:
    """An agent's `behavior` table, the ruleset's modes, the longest run in periods → Behaviour;
    every key checked for its type and range (a problem is reported, and the value left out).
    ``at`` locates the agent's table in the text, its last item the key of the behaviour."""
    where = at
    hint = "one of " + ", ".join(f'"{k}"' for k in BEHAVIOURS)
    if not isinstance(raw, dict):
        r.error(
            f"agent `{name}`: `behavior` must be a table such as "
            f'{{ kind = "stuck", mode = "{modes[0]}" }}, not {show(raw)}',
            *where,
        )
        return Behaviour()
    kind = raw.get("kind")
    if kind is None or not isinstance(kind, str):
        r.error(f"agent `{name}`: behaviour `kind` must be a string, not {show(kind)}",
                *where, "kind", hint=hint)  # fmt: skip
        return Behaviour()
    if kind not in BEHAVIOURS:
        r.error(f"agent `{name}`: unknown behaviour {show(kind)}", *where, hint=hint)
        return Behaviour()
    ok = _behaviour_keys(r, raw, kind, name, where, max_periods)
    for key in ("mode", "instead"):
        if ok.get(key) is not None and raw[key] not in modes:
            r.error(
                f"agent `{name}`: unknown mode `{raw[key]}`",
                *where,
                key,
                hint=did_you_mean(raw[key], modes),
            )
    return Behaviour(
        kind,
        ok.get("mode"),
        float(ok.get("from", OPTIONAL["from"])),
        ok.get("instead"),
        int(ok.get("periods", 0)),
        math.radians(float(ok.get("heading_deg", 0.0))),
    )


def _behaviour_keys(
    r: Reader,
    raw: Mapping[str, Any],
    kind: str,
    name: str,
    where: tuple[str, ...],
    max_periods: int,
) -> dict[str, Any]:
    """The keys of a behaviour of ``kind`` → those of the right type and range."""
    spec = BEHAVIOURS[kind]
    for key in raw:
        if key != "kind" and key not in spec:
            r.error(
                f"agent `{name}`: behaviour `{kind}` takes no `{key}`",
                *where,
                key,
                hint=("it takes " + ", ".join(f"`{k}`" for k in spec)) if spec else None,
            )
    ok: dict[str, Any] = {}
    for key, typ in spec.items():
        value = raw.get(key)
        if key not in raw:
            if key not in OPTIONAL:
                r.error(f"agent `{name}`: behaviour `{kind}` needs `{key}`", *where)
        elif not isinstance(value, typ) or isinstance(value, bool):
            r.error(
                f"agent `{name}`: behaviour `{kind}`: `{key}` has the wrong type ({show(value)})",
                *where,
                key,
            )
        elif (why := _behaviour_range(key, value, max_periods)) is not None:
            r.error(f"agent `{name}`: behaviour `{kind}`: `{key}` {why}", *where, key)
        else:
            ok[key] = value
    return ok


def _behaviour_range(key: str, value: Any, max_periods: int) -> str | None:
    """Why a behaviour value of the right type is out of range, or None."""
    if isinstance(value, int | float) and not finite(value):
        return f"must be finite, not {value}" if isinstance(value, float) else "is too large"
    if key == "from" and value < 0:
        return f"must be zero or positive (seconds from the start), not {value:g}"
    if key == "periods" and not 1 <= value <= max_periods:
        return f"must be from 1 to {max_periods}, not {value}"
    return None
