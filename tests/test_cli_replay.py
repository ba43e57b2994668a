"""`rulec replay` end to end: two vessels in an AIS file, one of which turns without the ruleset
allowing it; the verdicts against an independent check of each period (a straight-line
prediction from the file's course and speed, the distances by brute force)."""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pyproj
import pytest

from rulec.cli import main

GEOD = pyproj.Geod(ellps="WGS84")

STRAIGHT = """ruleset straight "Vessels keep their course and speed"
param r = 3000, reach = 5000
period 10.0
accuracy 20.0

state x, y, psi, v
input u in {0}
pose x, y heading psi
dynamics {
  der x = v * cos(psi)
  der y = v * sin(psi)
  der psi = u
  der v = 0
}

region near = disc(radius r)
event close = near
mode Cruise initial { u = 0 }
mode Alert { u = 0 }
rule Cruise -> Alert when close
rule Alert -> Cruise when not close

visibility { sensor range reach }
"""
LAT0, LON0 = 40.65, -74.05
SPEED = 5.0  # m/s
KT = 1852.0 / 3600.0
ACCURACY, PERIOD = 20.0, 10.0
TURN = 150  # B turns from north to east here, reporting its old course at the fix


def legs() -> dict[str, list[tuple[float, float, float, float]]]:
    """Vessel → (t, east, north, course) fixes every 10 s for 300 s, metres from (LAT0, LON0)."""
    a = [(t, SPEED * t, 0.0, 90.0) for t in range(0, 301, 10)]
    b = []
    for t in range(0, 301, 10):
        if t <= TURN:
            b.append((t, 700.0, -700.0 + SPEED * t, 0.0))
        else:
            b.append((t, 700.0 + SPEED * (t - TURN), 50.0, 90.0))
    return {"111111111": a, "222222222": b}


def ais_file(path: Path) -> Path:
    """The two vessels as MarineCadastre AIS (lat/lon from a geodesic from the origin)."""
    lines = ["BaseDateTime,LON,LAT,MMSI,SOG,COG,Heading,VesselName,Status"]
    t0 = datetime(2020, 6, 30, tzinfo=UTC).timestamp()
    for mmsi, fixes in legs().items():
        for t, e, n, course in fixes:
            az, dist = math.degrees(math.atan2(e, n)), math.hypot(e, n)
            lon, lat, _ = GEOD.fwd(LON0, LAT0, az, dist)
            when = datetime.fromtimestamp(t0 + t, UTC).strftime("%Y-%m-%dT%H:%M:%S")
            lines.append(f"{when},{lon:.7f},{lat:.7f},{mmsi},{SPEED / KT:.3f},{course},511,V,0")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def expected(vessel: str, substeps: int) -> list[str]:
    """Per period: misbehaving if the straight-line prediction from the fix's course and speed is
    further than the accuracy from the measured path (the largest distance between the samples of
    one time, the ruleset's default; the brute-force Hausdorff distance between the samples says
    the same), cooperative if it is within a tenth of it; no period lies in between."""
    fixes = np.asarray(legs()[vessel])
    out = []
    for k in range(30):
        s = k * PERIOD + np.linspace(0, PERIOD, substeps + 1)
        measured = np.stack(
            [np.interp(s, fixes[:, 0], fixes[:, 1]), np.interp(s, fixes[:, 0], fixes[:, 2])], 1
        )
        h = math.radians(90.0 - fixes[k, 3])
        predicted = measured[0] + SPEED * (s - s[0])[:, None] * np.array([math.cos(h), math.sin(h)])
        d = np.linalg.norm(measured[:, None] - predicted[None], axis=-1)
        hausdorff = max(d.min(axis=0).max(), d.min(axis=1).max())
        aligned = np.diagonal(d).max()
        assert (aligned > ACCURACY) == (hausdorff > ACCURACY)
        assert aligned > ACCURACY or aligned < ACCURACY / 10
        out.append("misbehaving" if aligned > ACCURACY else "cooperative")
    return out


@pytest.fixture
def inputs(tmp_path: Path) -> tuple[Path, Path]:
    rules = tmp_path / "straight.rules"
    rules.write_text(STRAIGHT, encoding="utf-8")
    return rules, ais_file(tmp_path / "two.csv")


def verdict_rows(out: Path, vessel: str, observer: str) -> list[str]:
    """The verdicts of one pair per period, from log.jsonl."""
    rows = {}
    for line in (out / "log.jsonl").read_text(encoding="utf-8").splitlines():
        rec = json.loads(line)
        for o, t, v in zip(rec["observer"], rec["target"], rec["verdict"], strict=True):
            if o == observer and t == vessel:
                rows[rec["k"]] = v
    return [rows[k] for k in sorted(rows)]


def test_replay_two_vessels(
    inputs: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rules, track = inputs
    out = tmp_path / "out"
    assert main(["replay", str(rules), str(track), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == [
        ".rulec-output", "log.jsonl", "map.png", "report.html", "verdicts.json",
    ]  # fmt: skip
    assert (out / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    v = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    assert v["periods"] == 30 and v["period"] == PERIOD and v["formats"] == ["ais"]
    assert v["origin"]["lat"] == pytest.approx(LAT0 + 0.001, abs=0.01)
    assert v["states"] == {"x": "x", "y": "y", "psi": "heading", "v": "speed"}
    assert v["start_utc"] == "2020-06-30T00:00:00Z"
    # each vessel observes the other: their verdicts against the independent check
    assert verdict_rows(out, "222222222", "111111111") == expected("222222222", 20)
    assert verdict_rows(out, "111111111", "222222222") == expected("111111111", 20)
    assert expected("222222222", 20).count("misbehaving") == 1
    b = v["vehicles"]["222222222"]
    assert (b["cooperative"], b["uncertain"], b["misbehaving"]) == (29, 0, 1)
    assert b["misbehaving_periods"] == [TURN // 10] and b["measured"] == 30
    assert b["first_misbehaving_utc"] == "2020-06-30T00:02:30Z"
    a = v["vehicles"]["111111111"]
    assert (a["cooperative"], a["misbehaving"]) == (30, 0)
    pairs = {(p["observer"], p["target"]): p for p in v["pairs"]}
    assert pairs[("111111111", "222222222")]["misbehaving"] == 1
    assert (
        "misbehaving: 222222222: 1 of 30 periods judged, first at 2020-06-30T00:02:30Z (period 15)"
        in text
    )
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "data:image/png;base64," in html and "222222222" in html


def test_replay_with_a_station(inputs: tuple[Path, Path], tmp_path: Path) -> None:
    rules, track = inputs
    out = tmp_path / "st"
    assert main(["replay", str(rules), str(track), "--out", str(out), "--station"]) == 0
    v = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    assert v["observers"] == "station" and v["comm_range"] is None
    assert verdict_rows(out, "222222222", "station") == expected("222222222", 20)
    assert {(p["observer"], p["target"]) for p in v["pairs"]} == {
        ("station", "111111111"), ("station", "222222222"),
    }  # fmt: skip


def test_window_and_ids(inputs: tuple[Path, Path], tmp_path: Path) -> None:
    rules, track = inputs
    out = tmp_path / "w"
    args = ["--start", "2020-06-30T00:01:00", "--end", "2020-06-30T00:03:00", "--station"]
    assert (
        main(["replay", str(rules), str(track), "--out", str(out), "--ids", "222222222", *args])
        == 0
    )
    v = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    assert list(v["vehicles"]) == ["222222222"] and v["periods"] == 12
    assert v["vehicles"]["222222222"]["misbehaving_periods"] == [TURN // 10 - 6]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--type", "boat"], "rulec: error: --type: the ruleset has no agent type 'boat'; its "
         "types are default"),
        (["--state", "w=speed"], "rulec: error: --state: the ruleset has no state 'w'; its states "
         "are x, y, psi, v"),
        (["--columns", "speed=knots"], "rulec: error: {track}: column 'knots' (speed) is not in "
         "the file; found BaseDateTime, LON, LAT, MMSI, SOG, COG, Heading, VesselName, Status"),
        (["--start", "noon"], "rulec: error: --start: 'noon' is neither ISO 8601 "
         "(2020-06-30T00:10:00) nor epoch seconds"),
    ],
)  # fmt: skip
def test_bad_options_say_what_is_wrong(
    inputs: tuple[Path, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    message: str,
) -> None:
    rules, track = inputs
    assert main(["replay", str(rules), str(track), "--out", str(tmp_path / "o"), *extra]) == 2
    assert capsys.readouterr().err.strip() == message.format(track=track)
    assert not (tmp_path / "o").exists()


def test_states_the_tracks_cannot_fill_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rules = tmp_path / "w.rules"
    rules.write_text(STRAIGHT.replace("state x, y, psi, v", "state x, y, psi, v, w").replace(
        "der v = 0", "der v = 0\n  der w = 0"), encoding="utf-8")  # fmt: skip
    track = ais_file(tmp_path / "two.csv")
    assert main(["replay", str(rules), str(track), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == (
        "rulec: error: the tracks cannot fill the ruleset's state w: a track gives x, y, heading, "
        "speed, alt; map each with --state w=QUANTITY"
    )


def test_bad_rows_are_printed_and_the_rest_replayed(
    inputs: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rules, track = inputs
    lines = track.read_text(encoding="utf-8").splitlines()
    lines.insert(3, "2020-06-30T00:00:25,-74.05,forty,111111111,9.7,90,511,V,0")  # line 4
    track.write_text("\n".join(lines) + "\n", encoding="utf-8")
    out = tmp_path / "b"
    assert main(["replay", str(rules), str(track), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"{track}:4:3: warning[bad-row]: LAT is not a number: 'forty'; row dropped" in err
    v = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    assert v["dropped"] == {"lat not readable": 1}
    assert v["vehicles"]["222222222"]["misbehaving"] == 1
