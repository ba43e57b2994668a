"""Units and dimensions: the unit table of the rule language and the algebra of dimensions.

A number written with a unit (`5 NM`, `250 kt`, `3 deg/s`) is converted by the parser to the
SI-like internal units (metres, seconds, radians) with the factors of :data:`UNITS`. Every numeric
expression has a :class:`Dim` (exponents of length, time and angle) or, if no unit is anywhere in
it, none: a bare number is *unitless* and fits any dimension. LANGUAGE.md §2 is the contract.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction


@dataclass(frozen=True, slots=True)
class Dim:
    """Exponents of length (m), time (s) and angle (rad). The angle is dimensionless, as in SI: two
    dimensions fit each other when their length and time agree (:func:`fits`); it is kept so that
    messages can say "an angle" and a bearing can tell radians from degrees."""

    length: Fraction = Fraction(0)
    time: Fraction = Fraction(0)
    angle: Fraction = Fraction(0)

    def __mul__(self, other: Dim) -> Dim:
        return Dim(self.length + other.length, self.time + other.time, self.angle + other.angle)

    def __truediv__(self, other: Dim) -> Dim:
        return Dim(self.length - other.length, self.time - other.time, self.angle - other.angle)

    def __pow__(self, k: Fraction) -> Dim:
        return Dim(self.length * k, self.time * k, self.angle * k)


LENGTH, TIME, ANGLE, NUMBER = Dim(Fraction(1)), Dim(time=Fraction(1)), Dim(angle=Fraction(1)), Dim()
SPEED, ANGULAR_RATE = LENGTH / TIME, ANGLE / TIME

Quantity = Dim | None  # None: unitless, fits every dimension


@dataclass(frozen=True, slots=True)
class Unit:
    """A unit: the internal value of `x UNIT` is `x * times / per` (so `30 deg` is `30 * pi / 180`,
    the value `deg` always had)."""

    name: str
    times: float
    per: float
    dim: Dim
    meaning: str

    def convert(self, written: float) -> float:
        return written * self.times / self.per


UNITS: dict[str, Unit] = {
    u.name: u
    for u in [
        Unit("m", 1.0, 1.0, LENGTH, "metres"),
        Unit("km", 1000.0, 1.0, LENGTH, "kilometres"),
        Unit("NM", 1852.0, 1.0, LENGTH, "nautical miles, 1852 m"),
        Unit("ft", 0.3048, 1.0, LENGTH, "feet, 0.3048 m"),
        Unit("s", 1.0, 1.0, TIME, "seconds"),
        Unit("min", 60.0, 1.0, TIME, "minutes, 60 s"),
        Unit("h", 3600.0, 1.0, TIME, "hours, 3600 s"),
        Unit("deg", math.pi, 180.0, ANGLE, "degrees, pi/180 rad"),
        Unit("rad", 1.0, 1.0, ANGLE, "radians"),
        Unit("m/s", 1.0, 1.0, SPEED, "metres per second"),
        Unit("km/h", 1000.0, 3600.0, SPEED, "kilometres per hour, 1000/3600 m/s"),
        Unit("kt", 1852.0, 3600.0, SPEED, "knots, 1852/3600 m/s"),
        Unit("ft/min", 0.3048, 60.0, SPEED, "feet per minute, 0.3048/60 m/s"),
        Unit("deg/s", math.pi, 180.0, ANGULAR_RATE, "degrees per second, pi/180 rad/s"),
        Unit("rad/s", 1.0, 1.0, ANGULAR_RATE, "radians per second"),
    ]
}

# Spellings people write for a unit, for "did you mean" (the lower-case forms of the table too).
ALIASES = {
    "knot": "kt",
    "knots": "kt",
    "kts": "kt",
    "kn": "kt",
    "nm": "NM",
    "nmi": "NM",
    "Nm": "NM",
    "mi": "NM",
    "foot": "ft",
    "feet": "ft",
    "meter": "m",
    "meters": "m",
    "metre": "m",
    "metres": "m",
    "sec": "s",
    "secs": "s",
    "second": "s",
    "seconds": "s",
    "minute": "min",
    "minutes": "min",
    "mins": "min",
    "hr": "h",
    "hrs": "h",
    "hour": "h",
    "hours": "h",
    "degree": "deg",
    "degrees": "deg",
    "degs": "deg",
    "radian": "rad",
    "radians": "rad",
    "mps": "m/s",
    "kph": "km/h",
    "kmh": "km/h",
    "fpm": "ft/min",
    "KM": "km",
    "FT": "ft",
    "KT": "kt",
}


def suggest(word: str) -> str | None:
    """The unit a misspelt one most likely means, or None."""
    if word in ALIASES:
        return ALIASES[word]
    lower = {u.lower(): u for u in UNITS}
    if word.lower() in lower:
        return lower[word.lower()]
    import difflib  # here: only a misspelt unit needs it (~1.5 ms of start-up)

    close = difflib.get_close_matches(word, list(UNITS), n=1, cutoff=0.6)
    return close[0] if close else None


def fits(a: Quantity, b: Quantity) -> bool:
    """May two quantities be added, compared or be the two ends of a range? Unitless fits all; the
    angle exponent is not compared (radians are dimensionless)."""
    return a is None or b is None or (a.length == b.length and a.time == b.time)


def join(a: Quantity, b: Quantity) -> Quantity:
    """The dimension of a sum of two quantities that fit: the one with a unit (the left one if both,
    or the one that carries an angle, so that `r * dpsi + 1 NM` stays a length and `30 deg + 0.1`
    stays an angle)."""
    if a is None:
        return b
    if b is None or a.angle != 0:
        return a
    return b


def times(a: Quantity, b: Quantity) -> Quantity:
    if a is None:
        return b
    return a if b is None else a * b


def over(a: Quantity, b: Quantity) -> Quantity:
    if b is None:
        return a
    return (a or NUMBER) / b


_NAMES = {
    (1, 0): "a length",
    (0, 1): "a time",
    (1, -1): "a speed",
    (1, -2): "an acceleration",
    (2, 0): "an area",
    (0, -1): "a rate (per second)",
}


def describe(q: Quantity) -> str:
    """A quantity's dimension in words: "a length", "an angular rate", "a quantity in m^3/s"."""
    if q is None:
        return "a plain number"
    if q.length == 0 and q.time == 0:
        return {0: "a dimensionless number", 1: "an angle"}.get(
            int(q.angle) if q.angle.denominator == 1 else -99, f"a quantity in {si(q)}"
        )
    if q.length == 0 and q.time == -1 and q.angle == 1:
        return "an angular rate"
    key = (q.length, q.time)
    if all(x.denominator == 1 for x in key) and (int(key[0]), int(key[1])) in _NAMES:
        return _NAMES[(int(key[0]), int(key[1]))]
    return f"a quantity in {si(q)}"


def si(q: Dim) -> str:
    """The SI unit of a dimension: `m/s`, `rad/s`, `m^2`, `1/s`."""

    def power(sym: str, k: Fraction) -> str:
        return sym if k == 1 else f"{sym}^{k}" if k.denominator == 1 else f"{sym}^({k})"

    pairs = [("m", q.length), ("s", q.time), ("rad", q.angle)]
    up = [power(s, k) for s, k in pairs if k > 0]
    down = [power(s, -k) for s, k in pairs if k < 0]
    top = "*".join(up) or "1"
    if not down:
        return top
    return f"{top}/{down[0]}" if len(down) == 1 else f"{top}/({'*'.join(down)})"


def slot_names() -> str:
    """The units, for a message: "`m`, `km`, ..."."""
    return ", ".join(f"`{u}`" for u in UNITS)
