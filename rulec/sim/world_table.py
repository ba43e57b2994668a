"""The `[world]` table of a scenario (LANGUAGE.md §6) → a :class:`WorldPlan`, every value checked
at its key: how the simulated world departs from the ruleset's model.

    [world]
    lag = 0.4                   # s: the actuators follow the law's inputs with this time constant
    speed_noise = 0.2           # σ of a speed error (pose units / s), drawn per agent and period
    heading_noise_deg = 1.0     # σ of a heading error of the motion, drawn per agent and period
    wind = [1.5, -0.5]          # a constant drift (pose units / s)
    shear = 0.001               # the drift along x grows by this much per unit of y (1 / s)
    dropout = 0.1               # probability that an observer misses a target in a period
    seed = 3                    # default: the scenario's seed

    [world.vortex]              # a Rankine vortex, counter-clockwise for speed > 0
    centre = [0.0, 500.0]
    speed = 3.0                 # tangential drift at `radius`
    radius = 200.0

    [[world.blackout]]          # `observer` does not measure `target` during [from, until)
    observer = "A1"             # default: every observer
    target = "A2"               # default: every target
    from = 10.0
    until = 20.0

The plan changes the true motion and what is measured only; the monitors keep the ruleset's
model (:mod:`rulec.sim.perturb` applies it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rulec.diagnostics import did_you_mean
from rulec.sim.fault_table import MAX_SEED, _entries, _integer, _robot, _unknown_keys, _window
from rulec.sim.reader import Reader, finite, show

WORLD_KEYS = {
    "lag",
    "speed_noise",
    "heading_noise",
    "heading_noise_deg",
    "wind",
    "shear",
    "vortex",
    "dropout",
    "blackout",
    "seed",
}
VORTEX_KEYS = {"centre", "center", "speed", "radius"}
BLACKOUT_KEYS = {"observer", "target", "from", "until"}
MAX_DRIFT = 1e6
"""The largest speed a `[world]` value may add (pose units / s), and the largest lag (s)."""


@dataclass(frozen=True)
class Vortex:
    """A Rankine vortex: drift ``speed`` · d / ``radius`` within ``radius`` of the centre and
    ``speed`` · ``radius`` / d beyond it, perpendicular to the direction from the centre,
    counter-clockwise for a positive speed."""

    centre: tuple[float, float]
    speed: float
    radius: float


@dataclass(frozen=True)
class Blackout:
    """``observer`` (None: every one) misses ``target`` (None: every one) in [start, end) s."""

    observer: str | None
    target: str | None
    start: float
    end: float


@dataclass(frozen=True)
class WorldPlan:
    """How the true world departs from the ruleset's model (all zero: it does not)."""

    seed: int
    lag: float = 0.0  # s
    speed_noise: float = 0.0  # σ, pose units / s
    heading_noise: float = 0.0  # σ, radians
    wind: tuple[float, float] = (0.0, 0.0)
    shear: float = 0.0  # 1 / s
    vortex: Vortex | None = None
    dropout: float = 0.0  # probability
    blackouts: tuple[Blackout, ...] = ()

    @property
    def moves(self) -> bool:
        """Whether the plan changes the motion (not only what is measured)."""
        return bool(
            self.lag > 0
            or self.speed_noise > 0
            or self.heading_noise > 0
            or self.wind != (0.0, 0.0)
            or self.shear != 0
            or self.vortex is not None
        )

    @property
    def drops(self) -> bool:
        """Whether the plan takes measurements away."""
        return self.dropout > 0 or bool(self.blackouts)


def read_world(
    r: Reader,
    raw: Any,
    names: tuple[str, ...],
    seed: int,
    step: float | None,
) -> WorldPlan | None:
    """The raw `world` value, the agents' names, the scenario's seed and its integration step
    (period / substeps; None if the agents' periods are in error) → the plan; problems go to
    ``r`` (and the plan is then None)."""
    before = len(r.problems)
    if not isinstance(raw, dict):
        r.error(f"`world` must be a table, not {show(raw)}", "world")
        return None
    for key in raw:
        if key not in WORLD_KEYS:
            r.error(
                f"`[world]`: unknown key `{key}`",
                "world",
                key,
                hint=did_you_mean(key, WORLD_KEYS) or _takes(WORLD_KEYS),
            )
    lag = _amount(r, raw, "lag", "seconds", MAX_DRIFT)
    if (why := world_limit("lag", lag, step)) is not None:
        r.error(why, "world", "lag", hint="raise `substeps`, or leave the lag out")
    speed_noise = _amount(r, raw, "speed_noise", "a std-dev", MAX_DRIFT)
    heading_noise = _heading_noise(r, raw)
    wind = _pair(r, raw, "wind", "world")
    shear = _signed(r, raw, "shear", "world")
    vortex = _vortex(r, raw.get("vortex")) if "vortex" in raw else None
    dropout = 0.0
    if "dropout" in raw:
        dropout = r.number(raw, "dropout", 0.0, "world")
        if (why := world_limit("dropout", dropout)) is not None:
            r.error(why, "world", "dropout")
    own_seed = raw.get("seed", seed)
    if not _integer(own_seed) or not 0 <= own_seed <= MAX_SEED:
        r.error(f"`seed` must be a non-negative integer, not {show(own_seed)}", "world", "seed")
    known = set(names)
    blackouts = tuple(
        b
        for i, entry in enumerate(_entries(r, raw, "blackout", "world"))
        if (b := _blackout(r, entry, i, known)) is not None
    )
    if len(r.problems) > before:
        return None
    return WorldPlan(
        int(own_seed),
        lag,
        speed_noise,
        heading_noise,
        wind,
        shear,
        vortex,
        dropout,
        blackouts,
    )


def world_limit(key: str, value: float, step: float | None = None) -> str | None:
    """A `[world]` quantity (``key``: `lag` s, `speed_noise`, `heading_noise` rad,
    `heading_noise_deg`, `dropout`, `shear`, or `wind` for one component of it), its value and
    the integration step (period / substeps; None: unknown) → why the value is refused, or None
    if it is within the limits every plan of the world must keep (the scenario loader's and
    those of a mismatch campaign)."""
    if not finite(value):
        return f"`{key}` must be a finite number, not {value:g}"
    tops = {
        "lag": ("seconds", MAX_DRIFT),
        "speed_noise": ("a std-dev", MAX_DRIFT),
        "heading_noise": ("a std-dev in radians", math.pi),
        "heading_noise_deg": ("a std-dev in degrees", 180.0),
    }
    if key in tops:
        what, top = tops[key]
        if not 0.0 <= value <= top:
            return f"`{key}` must be {what} from 0 to {top:g}, not {value:g}"
    if key == "lag" and value > 0 and step is not None and value < step:
        return (
            f"`lag` must be 0 or at least the integration step ({step:g} s = period / "
            f"substeps), not {value:g}: a shorter lag is too stiff for the RK4"
        )
    if key == "dropout" and not 0.0 <= value <= 1.0:
        return f"`dropout` must be a probability from 0 to 1, not {value:g}"
    if key in ("shear", "wind") and abs(value) > MAX_DRIFT:
        return f"`{key}` must be from {-MAX_DRIFT:g} to {MAX_DRIFT:g}, not {value:g}"
    return None


def _takes(keys: set[str]) -> str:
    return "it takes " + ", ".join(f"`{k}`" for k in sorted(keys))


def _amount(r: Reader, raw: Mapping[str, Any], key: str, what: str, top: float) -> float:
    """A number from 0 to ``top`` at ``key`` (0 if absent)."""
    if key not in raw:
        return 0.0
    value = r.number(raw, key, 0.0, "world")
    if not 0.0 <= value <= top:
        r.error(f"`{key}` must be {what} from 0 to {top:g}, not {value:g}", "world", key)
        return 0.0
    return value


def _signed(r: Reader, raw: Mapping[str, Any], key: str, *at: str) -> float:
    """A finite number of magnitude at most MAX_DRIFT at ``key`` (0 if absent)."""
    if key not in raw:
        return 0.0
    value = r.number(raw, key, 0.0, *at)
    if abs(value) > MAX_DRIFT:
        r.error(f"`{key}` must be from {-MAX_DRIFT:g} to {MAX_DRIFT:g}, not {value:g}", *at, key)
        return 0.0
    return value


def _heading_noise(r: Reader, raw: Mapping[str, Any]) -> float:
    """`heading_noise` (radians) or `heading_noise_deg` → radians, from 0 to π."""
    if "heading_noise" in raw and "heading_noise_deg" in raw:
        r.error("give `heading_noise` or `heading_noise_deg`, not both", "world", "heading_noise")
        return 0.0
    if "heading_noise_deg" in raw:
        return math.radians(_amount(r, raw, "heading_noise_deg", "a std-dev in degrees", 180.0))
    return _amount(r, raw, "heading_noise", "a std-dev in radians", math.pi)


def _pair(r: Reader, raw: Mapping[str, Any], key: str, *at: str) -> tuple[float, float]:
    """Two finite numbers [a, b] at ``key`` of magnitude at most MAX_DRIFT ((0, 0) if absent)."""
    if key not in raw:
        return (0.0, 0.0)
    value = raw[key]
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(
            isinstance(v, int | float)
            and not isinstance(v, bool)
            and finite(v)
            and abs(v) <= MAX_DRIFT
            for v in value
        )
    )
    if not ok:
        r.error(
            f"`{key}` must be two numbers [x, y], each from {-MAX_DRIFT:g} to {MAX_DRIFT:g}, "
            f"not {show(value)}",
            *at,
            key,
        )
        return (0.0, 0.0)
    return (float(value[0]), float(value[1]))


def _vortex(r: Reader, raw: Any) -> Vortex | None:
    at = "world.vortex"
    if not isinstance(raw, dict):
        r.error(
            "`vortex` must be a table such as { centre = [0, 0], speed = 3, radius = 200 }, "
            f"not {show(raw)}",
            "world",
            "vortex",
        )
        return None
    for k in raw:
        if k not in VORTEX_KEYS:
            r.error(
                f"`[world.vortex]`: unknown key `{k}`",
                at,
                k,
                hint=did_you_mean(k, VORTEX_KEYS) or _takes(VORTEX_KEYS),
            )
    if "centre" in raw and "center" in raw:
        r.error("give `centre` or `center`, not both", at, "center")
        return None
    key = "center" if "center" in raw else "centre"
    missing = [k for k in (key, "speed", "radius") if k not in raw]
    if missing:
        r.error(
            "`[world.vortex]` needs " + ", ".join(f"`{k}`" for k in missing) + " (the centre "
            "[x, y], the tangential speed at the radius, the radius)",
            at,
        )
        return None
    before = len(r.problems)
    centre = _pair(r, raw, key, at)
    speed = _signed(r, raw, "speed", at)
    radius = r.number(raw, "radius", 1.0, at)
    if before == len(r.problems) and not 0 < radius <= 1e12:
        r.error(f"`radius` must be positive (at most 1e12), not {radius:g}", at, "radius")
    if len(r.problems) > before:
        return None
    return Vortex(centre, speed, radius)


def _blackout(r: Reader, entry: Mapping[str, Any], index: int, known: set[str]) -> Blackout | None:
    at = f"world.blackout#{index}"
    _unknown_keys(r, entry, BLACKOUT_KEYS, at)
    ok = True
    for key in ("observer", "target"):
        if key in entry and not _robot(r, entry[key], known, at, key):
            ok = False
    window = _window(r, entry, at, ("from", "until"), False)
    if not ok or window is None:
        return None
    return Blackout(entry.get("observer"), entry.get("target"), *window)
