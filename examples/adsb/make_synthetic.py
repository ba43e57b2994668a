"""Write `synthetic_traffic.json.gz`: six made-up aircraft, in `traffic`'s sample format.

The `traffic` package's samples (e.g. `traffic/data/samples/collections/quickstart.json.gz`) are a
pandas DataFrame written as JSON records, gzipped: one object per position with `timestamp`
(milliseconds since 1970), `icao24`, `callsign`, `latitude`, `longitude` (degrees), `altitude`
(ft), `groundspeed` (kt), `track` (degrees from north, clockwise), `vertical_rate` (ft/min),
`onground` and `squawk`. This file has the same layout and made-up aircraft only (no OpenSky data),
one position a second for four minutes, from 2021-10-07T12:00:00Z:

| icao24 | callsign | what it does |
| --- | --- | --- |
| 3a0001 | SYN001 | straight and level, nobody near |
| 3a0002 | SYN002 | turns 90 degrees right at 3 deg/s (a vector), nobody near |
| 3a0003 | SYN003 | converges with SYN004 at 6,000 ft; turns right once within 3 NM |
| 3a0004 | SYN004 | converges with SYN003 at 6,000 ft; turns right once within 3 NM |
| 3a0005 | SYN005 | crosses SYN006's path at 5,000 ft, 2,000 ft below it, and holds |
| 3a0006 | SYN006 | crosses SYN005's path at 7,000 ft, and holds |

As ADS-B receivers do, a position is repeated unchanged with a later timestamp every 15 s (the
stale repeats a reader must drop). Positions come from a flat local frame about ORIGIN (east,
north in metres; 1 degree of latitude = 111,195 m), which is all a test needs.

    python examples/adsb/make_synthetic.py
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "synthetic_traffic.json.gz"
ORIGIN = (48.85, 2.35)  # latitude, longitude [deg]
START_MS = 1_633_608_000_000  # 2021-10-07T12:00:00Z
SECONDS = 240
KT = 1852.0 / 3600.0
FT = 0.3048
NM = 1852.0
M_PER_DEG = 111_195.0
SEP = 3 * NM


def fly(x: float, y: float, track_deg: float, kt: float, turn: np.ndarray) -> np.ndarray:
    """A start, a course and a turn rate per second [deg/s] -> (SECONDS, 3) of x, y, track."""
    out = np.empty((SECONDS, 3))
    for k in range(SECONDS):
        out[k] = x, y, track_deg % 360.0
        rad = np.radians(track_deg)
        x, y = x + kt * KT * np.sin(rad), y + kt * KT * np.cos(rad)
        track_deg += turn[k]
    return out


def pair_turning_right(a: tuple[float, float, float], b: tuple[float, float, float], kt: float):
    """Two aircraft that each turn right at 1.5 deg/s while the other is within 3 NM."""
    pa, pb = np.array(a, dtype=float), np.array(b, dtype=float)
    ta, tb = [], []
    for _ in range(SECONDS):
        ta.append(pa.copy())
        tb.append(pb.copy())
        close = np.hypot(*(pa[:2] - pb[:2])) < SEP
        for p in (pa, pb):
            rad = np.radians(p[2])
            p[0] += kt * KT * np.sin(rad)
            p[1] += kt * KT * np.cos(rad)
            p[2] = (p[2] + (1.5 if close else 0.0)) % 360.0
    return np.array(ta), np.array(tb)


def records(icao: str, call: str, path: np.ndarray, alt_ft: float, kt: float) -> list[dict]:
    out = []
    for k, (x, y, track) in enumerate(path):
        if k % 15 == 14:  # a stale repeat: the previous position, a second later
            x, y = path[k - 1, 0], path[k - 1, 1]
        lat = ORIGIN[0] + y / M_PER_DEG
        lon = ORIGIN[1] + x / (M_PER_DEG * np.cos(np.radians(ORIGIN[0])))
        out.append(
            {
                "altitude": alt_ft,
                "callsign": call,
                "groundspeed": kt,
                "icao24": icao,
                "latitude": round(float(lat), 7),
                "longitude": round(float(lon), 7),
                "onground": False,
                "squawk": "1000",
                "timestamp": START_MS + 1000 * k,
                "track": round(float(track), 4),
                "vertical_rate": 0.0,
            }
        )
    return out


def aircraft() -> list[dict]:
    straight = np.zeros(SECONDS)
    vector = np.where((np.arange(SECONDS) >= 60) & (np.arange(SECONDS) < 90), 3.0, 0.0)
    three, four = pair_turning_right((-12_000.0, 0.0, 90.0), (12_000.0, 1_000.0, 270.0), 250)
    five = fly(-10_000.0, -45_000.0, 90.0, 250, straight)
    six = fly(0.0, -55_000.0, 0.0, 250, straight)
    return [
        *records("3a0001", "SYN001", fly(-30_000.0, 30_000.0, 90.0, 250, straight), 12_000, 250),
        *records("3a0002", "SYN002", fly(30_000.0, 30_000.0, 180.0, 220, vector), 8_000, 220),
        *records("3a0003", "SYN003", three, 6_000, 250),
        *records("3a0004", "SYN004", four, 6_000, 250),
        *records("3a0005", "SYN005", five, 5_000, 250),
        *records("3a0006", "SYN006", six, 7_000, 250),
    ]


def main() -> None:
    rows = sorted(aircraft(), key=lambda r: (r["timestamp"], r["icao24"]))
    text = json.dumps(rows, separators=(",", ":")).encode()
    with OUT.open("wb") as raw, gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0) as f:
        f.write(text)
    print(f"{OUT}: {len(rows)} positions, {OUT.stat().st_size} bytes")


if __name__ == "__main__":
    main()
