"""Formats: a file's header and the user's ``--columns`` / ``--units`` → a :class:`Layout`, which
column holds each quantity, in which unit.

Quantities (the keys of ``--columns``): ``id`` (vehicle), ``t`` (time), ``lat``/``lon`` (degrees,
WGS 84) or ``x``/``y`` (a local metric frame, x east, y north), ``course`` (degrees from north,
clockwise), ``speed`` (over ground) and ``alt``. Two known formats are detected by their header
(:data:`PRESETS`): AIS as MarineCadastre publishes it, and the samples of the ``traffic`` library
(ADS-B). Any other file uses the names of the quantities themselves as column names, with what
``--columns`` says.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

QUANTITIES = ("id", "t", "lat", "lon", "x", "y", "course", "speed", "alt")
LENGTHS = {"m": 1.0, "ft": 0.3048, "km": 1000.0, "NM": 1852.0}
SPEEDS = {"m/s": 1.0, "kt": 1852.0 / 3600.0, "km/h": 1000.0 / 3600.0}
TIMES = {"s": 1.0, "ms": 1e-3}
UNITS: dict[str, dict[str, float]] = {
    "x": LENGTHS,
    "y": LENGTHS,
    "alt": LENGTHS,
    "speed": SPEEDS,
    "t": TIMES,
}
"""Per quantity that has a unit: unit name → its value in SI (metres, m/s, seconds)."""
DEFAULT_UNITS = {"x": "m", "y": "m", "alt": "m", "speed": "m/s", "t": "s"}


class FormatError(Exception):
    """A column mapping or unit that cannot be used; the message says what was found and why."""


@dataclass(frozen=True)
class Layout:
    """Which column holds each quantity, the unit of each, and the values that mean "not
    available" (per quantity, in the file's unit), for one file."""

    name: str  # "ais", "traffic" or "csv"
    columns: Mapping[str, str]  # quantity → column name
    units: Mapping[str, str] = field(default_factory=lambda: dict(DEFAULT_UNITS))
    missing: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    signed_cog: bool = False  # AIS: a negative course c is c + 409.6 (see docs/REPLAY.md)
    max_gap: float = 60.0  # default largest time between two fixes of one track [s]

    @property
    def geographic(self) -> bool:
        """True if positions are latitude/longitude, False if x/y metres."""
        return "lat" in self.columns

    def scale(self, quantity: str) -> float:
        """The factor that turns the quantity's unit into SI."""
        return UNITS[quantity][self.units[quantity]]


AIS = Layout(
    "ais",
    {"id": "MMSI", "t": "BaseDateTime", "lat": "LAT", "lon": "LON", "course": "COG",
     "speed": "SOG"},
    {**DEFAULT_UNITS, "speed": "kt"},
    {"speed": (102.3,), "course": (360.0, -49.6)},
    signed_cog=True,
    max_gap=180.0,
)  # fmt: skip
TRAFFIC = Layout(
    "traffic",
    {"id": "icao24", "t": "timestamp", "lat": "latitude", "lon": "longitude", "course": "track",
     "speed": "groundspeed", "alt": "altitude"},
    {**DEFAULT_UNITS, "speed": "kt", "alt": "ft", "t": "ms"},
    max_gap=20.0,
)  # fmt: skip
GENERIC = Layout("csv", {q: q for q in QUANTITIES})
PRESETS = (AIS, TRAFFIC)
"""The formats detected by their header: every column a preset maps must be in the header."""


def detect(header: Sequence[str]) -> Layout:
    """A file's column names → the preset whose columns are all there, else the generic layout
    (its quantities that are not in the header dropped). ``flight_id``, where the traffic sample
    has one, names the vehicle (one aircraft's flights are separate tracks)."""
    names = set(header)
    for preset in PRESETS:
        if set(preset.columns.values()) - {"altitude"} <= names:
            cols = {q: c for q, c in preset.columns.items() if c in names}
            if preset is TRAFFIC and "flight_id" in names:
                cols["id"] = "flight_id"
            return replace(preset, columns=cols)
    return replace(GENERIC, columns={q: q for q in QUANTITIES if q in names})


def parse_pairs(text: str, option: str) -> dict[str, str]:
    """``"a=b,c=d"`` → {"a": "b", "c": "d"}, the keys checked against the quantities."""
    pairs: dict[str, str] = {}
    for item in filter(None, (p.strip() for p in text.split(","))):
        key, eq, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not key:
            raise FormatError(f"{option}: expected QUANTITY=NAME, got {item!r}")
        if key not in QUANTITIES:
            raise FormatError(
                f"{option}: unknown quantity {key!r}; use one of {', '.join(QUANTITIES)}"
            )
        pairs[key] = value
    return pairs


def apply_options(
    layout: Layout, columns: Mapping[str, str], units: Mapping[str, str], header: Sequence[str]
) -> Layout:
    """A detected layout, the ``--columns`` and ``--units`` pairs and the header → the layout to
    read with, checked: units known, required columns named and present."""
    cols = {**layout.columns, **columns}
    cols = {q: c for q, c in cols.items() if c}  # ``course=`` removes a column from the mapping
    if "lat" in columns or "lon" in columns:
        cols = {q: c for q, c in cols.items() if q not in ("x", "y")}
    elif "x" in columns or "y" in columns:
        cols = {q: c for q, c in cols.items() if q not in ("lat", "lon")}
    unit_names = {**layout.units, **units}
    for q, u in units.items():
        if q not in UNITS:
            raise FormatError(f"--units: {q} has no unit (units are for {', '.join(UNITS)})")
        if u not in UNITS[q]:
            raise FormatError(
                f"--units: unknown unit {u!r} for {q}; use one of {', '.join(UNITS[q])}"
            )
    out = replace(layout, columns=cols, units=unit_names)
    _check_columns(out, header)
    return out


def _check_columns(layout: Layout, header: Sequence[str]) -> None:
    """Required quantities mapped, and every mapped column present in the header."""
    found = ", ".join(header) if header else "no columns"
    cols = layout.columns
    if "t" not in cols:
        raise FormatError(f"no time column; found {found}; name it with --columns t=NAME")
    if not ({"lat", "lon"} <= set(cols) or {"x", "y"} <= set(cols)):
        raise FormatError(
            f"no position columns (lat and lon, or x and y); found {found}; name them with "
            "--columns lat=NAME,lon=NAME or --columns x=NAME,y=NAME"
        )
    for q, c in cols.items():
        if c not in header:
            raise FormatError(f"column {c!r} ({q}) is not in the file; found {found}")
