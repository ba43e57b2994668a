"""Reading track files: the two known formats, the column mapping, units, bad rows and columns."""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rulec.tracks.formats import FormatError, parse_pairs
from rulec.tracks.read import TrackError, read_tracks

KT = 1852.0 / 3600.0
FT = 0.3048

AIS_HEADER = "BaseDateTime,LON,LAT,MMSI,SOG,COG,Heading,VesselName,Status\n"


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_ais_is_detected_and_its_codes_are_not_available(tmp_path: Path) -> None:
    f = write(
        tmp_path / "ais.csv",
        AIS_HEADER
        + "2020-06-30T00:00:00,-74.02433,40.54291,366999618,19.0,-61.8,349.0,CG SHRIKE,0\n"
        "2020-06-30T00:00:10,-74.02500,40.54400,366999618,102.3,-49.6,511.0,CG SHRIKE,0\n"
        "2020-06-30T00:00:20,-74.02600,40.54500,366999618,10.0,90.0,511.0,CG SHRIKE,0\n",
    )
    fixes, report, layouts = read_tracks([f])
    assert layouts[0].name == "ais"
    assert fixes.geographic
    assert list(fixes.ids) == ["366999618"] * 3
    assert fixes.t[1] - fixes.t[0] == 10.0
    assert fixes.t[0] == 1593475200.0  # 2020-06-30T00:00:00 UTC
    # MarineCadastre's signed course: -61.8 is 347.8 (= -61.8 + 409.6); -49.6 is 360, n/a
    assert fixes.course[0] == pytest.approx(347.8)
    assert math.isnan(fixes.course[1]) and fixes.course[2] == 90.0
    assert fixes.speed[0] == pytest.approx(19.0 * KT) and math.isnan(fixes.speed[1])
    assert np.allclose(fixes.pos[0], [-74.02433, 40.54291])
    assert report.unavailable["speed"] == 1 and report.unavailable["course"] == 1
    assert not report.problems


def test_bad_rows_are_reported_by_file_row_and_column_and_counted(tmp_path: Path) -> None:
    f = write(
        tmp_path / "bad.csv",
        AIS_HEADER + "2020-06-30T00:00:00,-74.0,40.5,1,1.0,10.0,511,A,0\n"
        "yesterday,-74.0,40.5,1,1.0,10.0,511,A,0\n"  # line 3: time
        "2020-06-30T00:00:02,-74.0,north,1,1.0,10.0,511,A,0\n"  # line 4: LAT
        "2020-06-30T00:00:03,-74.0,95.0,1,1.0,10.0,511,A,0\n"  # line 5: LAT out of range
        "2020-06-30T00:00:04,-74.0,40.5,,1.0,10.0,511,A,0\n"  # line 6: no MMSI
        "2020-06-30T00:00:05,-74.0,40.5,1,fast,10.0,511,A,0\n"  # line 7: SOG, kept
        "2020-06-30T00:00:06,,40.5,1,1.0,10.0,511,A,0\n",  # line 8: LON empty
    )
    fixes, report, _ = read_tracks([f])
    assert len(fixes) == 2 and list(fixes.row) == [2, 7]
    assert [str(p) for p in report.problems] == [
        f"{f}:3:1: warning[bad-row]: BaseDateTime is not a time: 'yesterday'; row dropped",
        f"{f}:4:3: warning[bad-row]: LAT is not a number: 'north'; row dropped",
        f"{f}:5:3: warning[bad-row]: LAT is out of range: '95.0'; row dropped",
        f"{f}:7:5: warning[bad-row]: SOG is not a number: 'fast'; taken as not available",
        f"{f}:6:4: warning[bad-row]: MMSI is empty: ''; row dropped",
    ]
    assert +report.dropped == {
        "t not readable": 1,
        "lat not readable": 1,
        "lat out of range": 1,
        "lon empty": 1,
        "id empty": 1,
    }
    assert report.unavailable["speed not readable"] == 1
    assert math.isnan(fixes.speed[1])


@pytest.mark.parametrize(
    ("text", "columns", "message"),
    [
        ("when,lat,lon\n1,2,3\n", {}, "no time column; found when, lat, lon; name it with "
         "--columns t=NAME"),
        ("t,a,b\n1,2,3\n", {}, "no position columns (lat and lon, or x and y); found t, a, b; name "
         "them with --columns lat=NAME,lon=NAME or --columns x=NAME,y=NAME"),
        ("t,x,y\n1,2,3\n", {"speed": "v"}, "column 'v' (speed) is not in the file; found t, x, y"),
        ("", {}, "empty file; expected a header line with the column names"),
    ],
)  # fmt: skip
def test_a_file_without_its_columns_says_which_and_what_was_found(
    tmp_path: Path, text: str, columns: dict[str, str], message: str
) -> None:
    f = write(tmp_path / "f.csv", text)
    with pytest.raises(TrackError) as err:
        read_tracks([f], columns)
    assert str(err.value) == f"{f}: {message}"


@pytest.mark.parametrize(
    ("option", "text", "message"),
    [
        ("--columns", "speed", "--columns: expected QUANTITY=NAME, got 'speed'"),
        ("--columns", "velocity=v", "--columns: unknown quantity 'velocity'; use one of id, t, "
         "lat, lon, x, y, course, speed, alt"),
    ],
)  # fmt: skip
def test_bad_pairs(option: str, text: str, message: str) -> None:
    with pytest.raises(FormatError) as err:
        parse_pairs(text, option)
    assert str(err.value) == message


@pytest.mark.parametrize(
    ("units", "message"),
    [
        ({"speed": "mph"}, "--units: unknown unit 'mph' for speed; use one of m/s, kt, km/h"),
        ({"course": "rad"}, "--units: course has no unit (units are for x, y, alt, speed, t)"),
    ],
)
def test_bad_units(tmp_path: Path, units: dict[str, str], message: str) -> None:
    f = write(tmp_path / "f.csv", "t,x,y\n1,2,3\n")
    with pytest.raises(TrackError) as err:
        read_tracks([f], None, units)
    assert str(err.value) == f"{f}: {message}"


def test_a_mapping_units_and_iso_times_with_zones(tmp_path: Path) -> None:
    f = write(
        tmp_path / "gps.csv",
        "name,when,east,north,v,h\n"
        "a,2024-01-01T00:00:00Z,1.5,2,36,100\n"
        "a,2024-01-01T01:00:01+01:00,1.5,2,36,100\n",
    )
    cols = parse_pairs("id=name,t=when,x=east,y=north,speed=v,alt=h", "--columns")
    fixes, _, layouts = read_tracks([f], cols, {"x": "km", "y": "NM", "speed": "km/h", "alt": "ft"})
    assert not fixes.geographic and layouts[0].name == "csv"
    assert np.allclose(fixes.pos[0], [1500.0, 3704.0])
    assert fixes.t[1] - fixes.t[0] == 1.0  # 01:00:01+01:00 is 00:00:01 UTC
    assert fixes.speed[0] == pytest.approx(10.0) and fixes.alt[0] == pytest.approx(100 * FT)


def test_epoch_seconds_and_a_file_without_ids(tmp_path: Path) -> None:
    f = write(tmp_path / "boat7.csv", "t,lat,lon\n1700000000,10,20\n1700000001.5,10,20.001\n")
    fixes, _, _ = read_tracks([f])
    assert list(fixes.ids) == ["boat7", "boat7"] and list(fixes.t) == [1700000000.0, 1700000001.5]


TRAFFIC_ROWS = [
    {"altitude": 13650.0, "callsign": "MSR799", "groundspeed": 325.0, "icao24": "0101de",
     "latitude": 48.4824371338, "longitude": 3.8288057767, "onground": False, "squawk": "1000",
     "timestamp": 1633608773000, "track": 311.1362180242, "vertical_rate": -896.0},
    {"altitude": None, "callsign": "MSR799", "groundspeed": None, "icao24": "0101de",
     "latitude": 48.483317747, "longitude": 3.8272897821, "onground": False, "squawk": "1000",
     "timestamp": 1633608774000, "track": None, "vertical_rate": None},
]  # fmt: skip


@pytest.mark.parametrize("orient", ["records", "columns"])
def test_the_traffic_sample_format(tmp_path: Path, orient: str) -> None:
    if orient == "records":
        data: object = TRAFFIC_ROWS
    else:
        data = {k: {str(i): r[k] for i, r in enumerate(TRAFFIC_ROWS)} for k in TRAFFIC_ROWS[0]}
    f = tmp_path / "quick.json.gz"
    f.write_bytes(gzip.compress(json.dumps(data).encode()))
    fixes, _, layouts = read_tracks([f])
    assert layouts[0].name == "traffic"
    assert list(fixes.t) == [1633608773.0, 1633608774.0]  # epoch milliseconds
    assert fixes.alt[0] == pytest.approx(13650 * FT) and math.isnan(fixes.alt[1])
    assert fixes.speed[0] == pytest.approx(325 * KT) and math.isnan(fixes.course[1])
    assert list(fixes.ids) == ["0101de", "0101de"]


def test_parquet_with_a_typed_timestamp(tmp_path: Path) -> None:
    pa = pytest.importorskip("pyarrow", reason="Parquet needs the optional pyarrow")
    import pyarrow.parquet as pq

    table = pa.table(
        {
            "icao24": ["39b415", "39b415"],
            "flight_id": ["F1", "F1"],
            "timestamp": pa.array(
                [1633608773000000000, 1633608775000000000], pa.timestamp("ns", "UTC")
            ),
            "latitude": [48.0, 48.001],
            "longitude": [3.0, 3.0],
            "altitude": [1000.0, None],
            "groundspeed": [100.0, 100.0],
            "track": [0.0, 0.0],
        }
    )
    f = tmp_path / "t.parquet"
    pq.write_table(table, f)
    fixes, _, layouts = read_tracks([f])
    assert layouts[0].name == "traffic"
    assert list(fixes.t) == [1633608773.0, 1633608775.0]
    assert list(fixes.ids) == ["F1", "F1"]  # flight_id names the track
    assert fixes.alt[0] == pytest.approx(1000 * FT) and math.isnan(fixes.alt[1])


def test_files_are_one_set_of_vehicles_and_must_agree_on_positions(tmp_path: Path) -> None:
    a = write(tmp_path / "a.csv", "id,t,x,y\nv,0,0,0\n")
    b = write(tmp_path / "b.csv", "id,t,x,y\nv,1,1,0\n")
    c = write(tmp_path / "c.csv", "id,t,lat,lon\nv,2,1,0\n")
    fixes, _, _ = read_tracks([a, b])
    assert list(fixes.ids) == ["v", "v"] and list(fixes.file) == [0, 1]
    with pytest.raises(TrackError, match="some files give latitude/longitude and others x/y"):
        read_tracks([a, c])


def test_a_missing_or_broken_file(tmp_path: Path) -> None:
    with pytest.raises(TrackError, match="No such file"):
        read_tracks([tmp_path / "none.csv"])
    f = tmp_path / "x.json"
    f.write_text("[1, 2", encoding="utf-8")
    with pytest.raises(TrackError, match=r"x.json: not a readable table"):
        read_tracks([f])
