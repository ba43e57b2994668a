"""A deliberately altered copy of the AIS extract: one vessel turns to port instead of giving way.

    python examples/ais/alter_track.py OUT.csv [--mmsi ID] [--at TIME] [--turn DEG_PER_S]
                                       [--seconds S]

From the report of vessel ``--mmsi`` at or just after ``--at`` on, her reports are replaced by
where she would be had she turned to port at ``--turn`` degrees a second for ``--seconds`` seconds
and then held her course, at the speed over ground of that report; her reports more than
``--after`` seconds past the end of the turn are left out (her recorded track would jump back).
The report times, her other columns and every other vessel stay as they were; COG follows the
turn.
Positions are moved on a local flat frame about the vessel (1 degree of latitude = 111,195 m),
plenty for the few hundred metres of the manoeuvre.

The default is the crossing of the fireboat FDNY M6A (MMSI 367531730, 29 kt south-west off
Governors Island) with the patrol boat NYPD 315 on her starboard bow, 180 m off at 00:04:19
(COLREGs Rule 15: M6A keeps out of the way, avoiding crossing ahead of her); the copy has her turn
to port at 6 degrees a second for 30 seconds instead, across NYPD 315's course.
"""

from __future__ import annotations

import argparse
import csv
import sys
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
EXTRACT = HERE / "nyharbor_2020-06-30_extract.csv"
M_PER_DEG = 111_195.0
KT = 1852.0 / 3600.0


def epoch(stamp: str) -> float:
    return datetime.fromisoformat(stamp).replace(tzinfo=UTC).timestamp()


def course_deg(row: dict[str, str]) -> float:
    """COG as the extract stores it (a negative value is the course minus 409.6, README.md)."""
    cog = float(row["COG"])
    return cog + 409.6 if cog < 0 else cog


def alter(
    rows: list[dict[str, str]], mmsi: str, at: str, turn: float, seconds: float, after: float
) -> list[dict[str, str]]:
    """Rows of the extract -> the altered rows (the turned reports replaced, the later left out)."""
    own = [r for r in rows if r["MMSI"] == mmsi and r["BaseDateTime"] >= at]
    if not own:
        raise SystemExit(f"no report of vessel {mmsi} at or after {at}")
    first = own[0]
    t0, lat0, lon0 = epoch(first["BaseDateTime"]), float(first["LAT"]), float(first["LON"])
    late = {id(r) for r in own if epoch(r["BaseDateTime"]) - t0 > seconds + after}
    own = [r for r in own if id(r) not in late]
    speed, course = float(first["SOG"]) * KT, course_deg(first)
    for r in own:
        dt = epoch(r["BaseDateTime"]) - t0
        x, y, c = _turned(speed, course, turn, min(dt, seconds))
        if dt > seconds:  # then straight on
            rad = np.radians(c)
            x += speed * (dt - seconds) * np.sin(rad)
            y += speed * (dt - seconds) * np.cos(rad)
        r["LAT"] = f"{lat0 + y / M_PER_DEG:.5f}"
        r["LON"] = f"{lon0 + x / (M_PER_DEG * np.cos(np.radians(lat0))):.5f}"
        r["COG"] = f"{c % 360.0:.1f}"
    return [r for r in rows if id(r) not in late]


def _turned(speed: float, course: float, turn: float, dt: float) -> tuple[float, float, float]:
    """East, north [m] and course [deg] after dt seconds of a port turn at ``turn`` deg/s from
    course ``course``, at ``speed`` m/s (an arc of radius speed / turn)."""
    w = np.radians(turn)
    c0, c1 = np.radians(course), np.radians(course - turn * dt)
    x = speed / w * (np.cos(c1) - np.cos(c0))
    y = speed / w * (np.sin(c0) - np.sin(c1))
    return float(x), float(y), course - turn * dt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--mmsi", default="367531730")
    ap.add_argument("--at", default="2020-06-30T00:04:00")
    ap.add_argument("--turn", type=float, default=6.0, help="degrees a second, to port")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--after", type=float, default=120.0, help="seconds kept after the turn")
    args = ap.parse_args(argv)
    with EXTRACT.open(newline="") as f:
        reader = csv.DictReader(f)
        fields = list(reader.fieldnames or [])
        rows = list(reader)
    altered = alter(
        [dict(r) for r in rows], args.mmsi, args.at, args.turn, args.seconds, args.after
    )
    with args.out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
        writer.writeheader()
        writer.writerows(altered)
    print(f"{args.out}: vessel {args.mmsi} turned to port from {args.at}, {len(altered)} rows")
    return 0


if __name__ == "__main__":
    sys.exit(main())
