"""Track sources: the time of each stage (read, clean, project, resample) on a synthetic AIS file.

    python bench/bench_tracks.py [VESSELS] [MINUTES]

Writes VESSELS ships (default 300) reporting every 10 s for MINUTES (default 60) in the
MarineCadastre layout, in a temporary folder, and prints the seconds of each stage and the
resampling rate on a 10 s period with 20 substeps.
"""

from __future__ import annotations

import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from rulec.tracks.clean import clean
from rulec.tracks.project import project
from rulec.tracks.read import read_tracks
from rulec.tracks.resample import grid_for, resample


def write_ais(path: Path, vessels: int, minutes: int) -> int:
    """Random ships around New York harbour → the CSV; returns the number of rows."""
    rng = np.random.default_rng(0)
    t = np.arange(0, minutes * 60, 10.0)
    lat0 = 40.6 + rng.uniform(-0.1, 0.1, vessels)
    lon0 = -74.0 + rng.uniform(-0.1, 0.1, vessels)
    cog = rng.uniform(0, 360, vessels)
    sog = rng.uniform(0, 15, vessels)
    start = datetime(2020, 6, 30, tzinfo=UTC).timestamp()
    lines = ["BaseDateTime,LON,LAT,MMSI,SOG,COG,Heading,VesselName,Status"]
    for i in range(vessels):
        d = sog[i] * 1852 / 3600 * t
        lat = lat0[i] + d * np.cos(np.radians(cog[i])) / 111_000
        lon = lon0[i] + d * np.sin(np.radians(cog[i])) / (111_000 * np.cos(np.radians(lat0[i])))
        for tk, la, lo in zip(t, lat, lon, strict=True):
            when = datetime.fromtimestamp(start + tk, UTC).strftime("%Y-%m-%dT%H:%M:%S")
            lines.append(
                f"{when},{lo:.5f},{la:.5f},{300000000 + i},{sog[i]:.1f},{cog[i]:.1f},511,V,0"
            )
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return len(lines) - 1


def main() -> None:
    vessels = int(sys.argv[1]) if len(sys.argv) > 1 else 300
    minutes = int(sys.argv[2]) if len(sys.argv) > 2 else 60
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "ais.csv"
        rows = write_ais(f, vessels, minutes)
        t0 = time.perf_counter()
        fixes, _, layouts = read_tracks([f])
        t1 = time.perf_counter()
        segments = clean(fixes, layouts[0].max_gap)
        t2 = time.perf_counter()
        tracks = project(segments)
        t3 = time.perf_counter()
        grid = grid_for(tracks, 10.0, 20)
        samples = [
            resample(tracks, grid, k, min(grid.count, k + 128)) for k in range(0, grid.count, 128)
        ]
        t4 = time.perf_counter()
    present = sum(int(s.present.sum()) for s in samples)
    print(f"{rows} fixes of {vessels} vessels over {minutes} min ({grid.count} periods of 10 s)")
    print(f"read     {t1 - t0:7.3f} s  ({rows / (t1 - t0):,.0f} rows/s)")
    print(f"clean    {t2 - t1:7.3f} s")
    print(f"project  {t3 - t2:7.3f} s")
    print(f"resample {t4 - t3:7.3f} s  ({present:,} vessel-periods, 21 samples each)")


if __name__ == "__main__":
    main()
