"""Units on literals and the dimension check (LANGUAGE.md §2, *Units and dimensions*).

The conversions are checked against a table written here independently of ``rulec/units.py``; the
dimension rules each by a table of expressions and the whole message; and a property test evaluates
random expressions with random units against the same expressions with the SI numbers written in
by hand, and adds random quantities of different dimensions, which must be refused.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest
from conftest import BASE
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec import expr as ex
from rulec.diagnostics import render
from rulec.dump import dump_model
from rulec.model import ir
from rulec.pipeline import front_end_text
from rulec.syntax.parser import parse
from rulec.syntax.printer import print_ruleset
from rulec.units import UNITS

# --- the conversions, against a table written out by hand ---------------------------------------

PI = 3.141592653589793
SI = {  # unit → (value in metres, seconds, radians of one unit; its length, time, angle exponents)
    "m": (1.0, (1, 0, 0)),
    "km": (1000.0, (1, 0, 0)),
    "NM": (1852.0, (1, 0, 0)),
    "ft": (0.3048, (1, 0, 0)),
    "s": (1.0, (0, 1, 0)),
    "min": (60.0, (0, 1, 0)),
    "h": (3600.0, (0, 1, 0)),
    "deg": (PI / 180, (0, 0, 1)),
    "rad": (1.0, (0, 0, 1)),
    "m/s": (1.0, (1, -1, 0)),
    "km/h": (1 / 3.6, (1, -1, 0)),
    "kt": (0.5144444444444445, (1, -1, 0)),
    "ft/min": (0.00508, (1, -1, 0)),
    "deg/s": (0.017453292519943295, (0, -1, 1)),
    "rad/s": (1.0, (0, -1, 1)),
}
WRITTEN = {  # a literal → its value in SI, worked out by hand
    "5 NM": 9260.0,
    "1000 ft": 304.8,
    "-1000 ft": -304.8,
    "250 kt": 128.61111111111111,
    "3 deg/s": 0.05235987755982988,
    "30 deg": 0.5235987755982988,
    "1 min": 60.0,
    "1.5 h": 5400.0,
    "2 km": 2000.0,
    "36 km/h": 10.0,
    "600 ft/min": 3.048,
    "2 rad": 2.0,
    "0.1 rad/s": 0.1,
    "7 m/s": 7.0,
    "1e3 m": 1000.0,
    "0.1 NM": 185.2,
    "5NM": 9260.0,
    "5\tNM": 9260.0,
    "30deg": 0.5235987755982988,
}


def _param(text: str, extra: str = "") -> float:
    fe = front_end_text(f"{BASE}param p = {text}\n{extra}", "t.rules")
    assert fe.ok, [d.message for d in fe.diagnostics]
    assert fe.model is not None
    return fe.model.agents["default"].values["p"]


@pytest.mark.parametrize("text", sorted(WRITTEN))
def test_a_literal_with_a_unit_is_converted_to_si(text: str) -> None:
    assert math.isclose(_param(text), WRITTEN[text], rel_tol=1e-15)


@pytest.mark.parametrize("unit", sorted(SI))
def test_every_unit_of_the_table_is_lexed_with_its_factor(unit: str) -> None:
    assert math.isclose(_param(f"2 {unit}"), 2 * SI[unit][0], rel_tol=1e-15)


def test_the_table_and_the_units_of_the_language_are_the_same() -> None:
    assert set(UNITS) == set(SI)
    for name, (_, (length, time, angle)) in SI.items():
        dim = UNITS[name].dim
        assert (dim.length, dim.time, dim.angle) == (length, time, angle)


def test_deg_keeps_the_value_it_always_had() -> None:
    assert _param("30 deg") == 30 * 3.141592653589793 / 180.0
    assert _param("30\ndeg") == _param("30 deg")  # as before units: a `deg` on the next line
    fe = front_end_text(BASE + "param deg = 3\n", "t.rules")
    assert [d.hint for d in fe.diagnostics] == [
        "`deg` is a reserved word and cannot be used as a name"
    ]


def test_a_unit_binds_to_its_number_only() -> None:
    assert _param("2 * 3 NM") == 2 * 5556.0
    assert _param("-1 NM + 2 NM") == 1852.0
    assert _param("(2 NM) ^ 2 / 1 m") == 3704.0**2
    assert _param("5 m/s / 2 s") == 2.5  # `m/s` is one unit; `/ 2 s` divides by a time
    assert _param("1 NM / 1 h") == pytest.approx(1852 / 3600)


def test_a_compound_unit_is_read_as_one_where_a_name_is_its_denominator() -> None:
    """Only `deg/s` had a meaning before units (`30 deg` divided by `s`), so only it is refused."""
    src = BASE + "param s = 2, h = 3, w = 5 m/s + 2 km/h, z = 30 deg / s\n"
    assert _dimension_errors(src) == []
    assert _dimension_errors(BASE + "param s = 2, z = 30 deg/s\n") == [
        "`30 deg/s` is read as 30 degrees per second, but the ruleset also declares `s`"
    ]


def test_units_are_not_reserved_names() -> None:
    """`m`, `s`, `h`, `min` stay names: a unit is only what follows a number."""
    src = BASE.replace("state x, y", "state x, y, h").replace("der y = 0", "der y = 0\n  der h = 1")
    src = src.replace("input u in {0, 1}", "input u in {0, 1}\ninput m in {0, 2}")
    src = src.replace("mode Idle initial { u = 0 }", "mode Idle initial { u = 0 m = 2 }")
    src = src.replace("mode Go { u = 1 }", "mode Go { u = 1 m = 0 }")
    src += "param s = 3\nevent e = h > 2 * s and min(h, s) < 1 h\n"
    fe = front_end_text(src, "t.rules")
    assert fe.ok, [d.message for d in fe.diagnostics]
    assert fe.model is not None
    idle = fe.model.modes["Idle"].decoder
    assert (idle["u"], idle["m"]) == (
        ex.Num(_SPAN, 0.0),
        ex.Num(_SPAN, 2.0),
    )  # `0 m = 2`: as before


_SPAN = parse("ruleset t\n")[0].span  # type: ignore[union-attr]


# --- units wherever numbers go --------------------------------------------------------------------

EVERYWHERE = """ruleset ships
param v = 12 kt, r_safe = 0.5 NM, turn = 3 deg/s, w = 30 deg
require r_safe < 1 NM
period 10 s
accuracy 0.1 NM
state x, y, psi
input omega in {-3 deg/s, 0, 3 deg/s}
pose x, y heading psi
dynamics {
  der x = v * cos(psi)
  der y = v * sin(psi)
  der psi = omega
}
let far = hypot(x, y) > 20 NM
region bow = sector(range 0 .. 2 NM, bearing -30 deg .. w)
region near = disc(radius r_safe)
region front = box(ahead -100 ft .. 1000 ft, left 0 .. 0.2 km)
event close = near or bow and not far
mode Keep initial { omega = 0 }
mode Turn { omega = turn if x < 1 NM else 3 deg/s }
rule Keep -> Turn when close
rule Turn -> Keep when not close
visibility { sensor range 6 NM fov 120 deg }
agent Fast { v = 30 kt }
test "turns" { mode Keep see near state x = 1 NM, psi = 90 deg expect Turn }
property safe: always (close implies within 2 periods r_safe < 1 NM)
"""


def _model(text: str) -> ir.Model:
    fe = front_end_text(text, "t.rules")
    assert fe.ok, [d.message for d in fe.diagnostics]
    assert fe.model is not None
    return fe.model


def _value(e: ex.Expr, m: ir.Model) -> float:
    from rulec.model.evaluate import Env, evaluate

    return float(evaluate(e, Env(m.agents["default"].values, m)))


def test_units_in_every_declaration_are_converted() -> None:
    m = _model(EVERYWHERE)
    assert _value(m.period, m) == 10.0
    assert _value(m.accuracy, m) == pytest.approx(185.2)
    assert m.agents["Fast"].values["v"] == pytest.approx(30 * 1852 / 3600)
    sector, disc, box = (m.regions[n].shape for n in ("bow", "near", "front"))
    assert isinstance(sector, ir.Sector) and isinstance(disc, ir.Disc) and isinstance(box, ir.Box)
    assert _value(sector.r1, m) == 3704.0
    assert (_value(sector.b0, m), _value(sector.b1, m)) == (-30.0, pytest.approx(30.0))
    assert _value(disc.radius, m) == 926.0
    assert [_value(e, m) for e in (box.a0, box.a1, box.l1)] == pytest.approx([-30.48, 304.8, 200])
    assert [_value(e, m) for e in m.inputs[0].domain or ()] == pytest.approx([-PI / 60, 0, PI / 60])
    vis = m.visibility
    assert isinstance(vis, ir.SensorVisibility) and vis.fov is not None
    assert (_value(vis.range, m), _value(vis.fov, m)) == (11112.0, pytest.approx(2 * PI / 3))
    assert _value(m.tests[0].state["x"], m) == 1852.0


def test_a_ruleset_with_units_runs_its_tests_and_checks(tmp_path: Path) -> None:
    from rulec.api import check_file
    from rulec.testing.runner import run_tests

    path = tmp_path / "ships.rules"
    path.write_text(EVERYWHERE, encoding="utf-8")
    report = check_file(path)
    errors = [d for d in report.diagnostics if d.severity == "error"]
    assert not errors, [d.message for d in errors]
    outcomes = run_tests(path)
    assert outcomes and all(o.passed for o in outcomes), outcomes


def test_a_bearing_with_a_unit_is_converted_to_degrees() -> None:
    """Bearings are degrees as written; an angle with a unit is radians, converted back."""
    m = _model(BASE + "param w = 30 deg\nregion s = sector(range 0 .. r, bearing -w .. 45 deg)\n")
    shape = m.regions["s"].shape
    assert isinstance(shape, ir.Sector)
    assert ex.unparse(shape.b0) == "-w * 180 / pi" and _value(shape.b0, m) == pytest.approx(-30)
    assert ex.unparse(shape.b1) == "45" and _value(shape.b1, m) == 45.0  # exactly the degrees
    plain = _model(BASE + "region s = sector(range 0 .. r, bearing 10 .. 45)\n").regions["s"]
    assert isinstance(plain.shape, ir.Sector) and _value(plain.shape.b1, m) == 45.0
    src = BASE + "region s = sector(range 0 .. r, bearing atan2(1, 1) .. 2 * sin(1) + 1 ft / 1 m)\n"
    unitless = _model(src).regions["s"].shape
    assert isinstance(
        unitless, ir.Sector
    )  # no unit, so degrees as written; a ratio of lengths: radians
    assert ex.unparse(unitless.b0) == "atan2(1, 1)"
    assert ex.unparse(unitless.b1) == "(2 * sin(1) + 1 ft / 1 m) * 180 / pi"


def test_a_bearing_converted_by_hand_keeps_its_meaning() -> None:
    """Before units, `w * 180 / pi` was how a bearing read an angle in radians: it still is."""
    src = BASE + "param w = 30 deg\nregion s = sector(range 0 .. r, bearing 0 .. w * 180 / pi)\n"
    shape = _model(src).regions["s"].shape
    assert isinstance(shape, ir.Sector)
    assert ex.unparse(shape.b1) == "w * 180 / pi"


def test_the_printer_shows_units_as_written_and_round_trips() -> None:
    tree, diags = parse(EVERYWHERE, "t.rules")
    assert tree is not None and not diags
    printed = print_ruleset(tree)
    for written in ("12 kt", "0.5 NM", "3 deg/s", "-30 deg", "-100 ft", "0.2 km", "10 s"):
        assert written in printed
    again, diags = parse(printed, "t.rules")
    assert again is not None and not diags
    assert again.decls == tree.decls
    texts = [n.text for d in tree.decls for n in _nums(d)]
    assert texts == [n.text for d in again.decls for n in _nums(d)]


def _nums(node: Any) -> list[ex.Num]:
    out: list[ex.Num] = []
    for value in getattr(node, "__dataclass_fields__", {}):
        v = getattr(node, value)
        for x in v if isinstance(v, tuple) else (v,):
            if isinstance(x, ex.Expr):
                out += [n for n in x.walk() if isinstance(n, ex.Num)]
            elif hasattr(x, "__dataclass_fields__") and not isinstance(x, ex.Expr):
                out += _nums(x)
    return out


def test_dump_shows_units_as_written_and_bearings_in_degrees() -> None:
    text = dump_model(_model(EVERYWHERE))
    assert "period 10 s   accuracy 0.1 NM" in text
    assert re.search(r"v\s+= 12 kt\s+-> 6.17333\s+15.4333", text)
    assert "sector(range 0 .. 2 NM, bearing -30 .. w * 180 / pi)" in text


# --- the dimension rules, each with its message ---------------------------------------------------

# (a parameter's expression, the message of its dimension error, or None if it has none)
RULES: list[tuple[str, str | None]] = [
    ("5 NM + 3 s", "`5 NM + 3 s` adds a length to a time"),
    ("5 NM - 3 s", "`5 NM - 3 s` subtracts a time from a length"),
    ("5 NM + 3", None),  # a bare number fits every dimension
    ("3 + 5 NM - 1 ft", None),
    ("5 NM * 3 s", None),
    ("5 NM / 1 h + 3 kt", None),
    ("5 NM / 1 h + 3 m", "`5 NM / 1 h + 3 m` adds a speed to a length"),
    ("1 km / 1 s / 1 s + 2 m", "`1 km / 1 s / 1 s + 2 m` adds an acceleration to a length"),
    ("1 m * 1 m + 1 s", "`1 m * 1 m + 1 s` adds an area to a time"),
    ("1 m * 1 m * 1 m + 1 s", "`1 m * 1 m * 1 m + 1 s` adds a quantity in m^3 to a time"),
    ("1 / (1 s) + 1 m", "`1 / 1 s + 1 m` adds a rate (per second) to a length"),
    ("3 deg + 2 s", "`3 deg + 2 s` adds an angle to a time"),
    ("3 deg/s + 2 kt", "`3 deg/s + 2 kt` adds an angular rate to a speed"),
    ("3 deg + 0.1", None),
    ("3 deg + 5 NM / 1 km", None),  # radians are dimensionless
    ("250 kt / (3 deg/s) + 1 NM", None),  # a turn radius is a length
    ("1 NM * 30 deg - 1 m", None),  # an arc is a length
    ("(1 NM / 1 m) + 1 s", "`1 NM / 1 m + 1 s` adds a dimensionless number to a time"),
    ("min(1 NM, 2 s)", "the arguments of `min` are a length and a time"),
    ("max(1 NM, 2, 3 ft)", None),
    ("clip(1 NM, 0, 2 h)", "the arguments of `clip` are a length and a time"),
    ("hypot(3 m, 4 s)", "the arguments of `hypot` are a length and a time"),
    ("hypot(3 m, 4 ft) + 1 s", "`hypot(3 m, 4 ft) + 1 s` adds a length to a time"),
    ("atan2(1 m, 1 s)", "the arguments of `atan2` are a length and a time"),
    ("atan2(1 m, 2 NM) + 1 s", "`atan2(1 m, 2 NM) + 1 s` adds an angle to a time"),
    ("sin(5 NM)", "`sin` takes an angle, but `5 NM` is a length"),
    ("cos(3 s)", "`cos` takes an angle, but `3 s` is a time"),
    ("tan(1 kt)", "`tan` takes an angle, but `1 kt` is a speed"),
    ("wrap(1 m)", "`wrap` takes an angle, but `1 m` is a length"),
    ("sin(30 deg) + cos(2) + wrap(3 rad) + tan(1 NM / 1 m)", None),
    ("sin(30 deg) + 1 s", "`sin(30 deg) + 1 s` adds a dimensionless number to a time"),
    ("wrap(30 deg) + 1 s", "`wrap(30 deg) + 1 s` adds an angle to a time"),
    ("sqrt(4 m * 4 m) + 1 m", None),
    ("sqrt(4 m) + 1 m", "`sqrt(4 m) + 1 m` adds a quantity in m^(1/2) to a length"),
    ("abs(-1 NM) + floor(2 m) + round(3 ft)", None),
    ("abs(1 NM) + 1 s", "`abs(1 NM) + 1 s` adds a length to a time"),
    ("(2 m) ^ 2 + 1 m", "`(2 m) ^ 2 + 1 m` adds an area to a length"),
    ("(2 m) ^ 2 + 1 m * 1 m", None),
    ("(2 m) ^ -1 + 1 s", "`(2 m) ^ -1 + 1 s` adds a quantity in 1/m to a time"),
    ("(4 m) ^ 0.5 * (4 m) ^ 0.5 + 1 m", None),
    ("2 m ^ 2", "`2 m ^ 2` raises the quantity `2 m` to a power, not its unit"),
    ("(2 m) ^ v", "`(2 m) ^ v` raises a length to a power that is not a number written out"),
    ("2 ^ (1 s)", "the power in `2 ^ 1 s` is a time; a power is a plain number"),
    ("(30 deg) ^ v + 1", None),
    (
        "1 NM if v > 1 else 2 s",
        "the two branches of `1 NM if v > 1 else 2 s` are a length and a time",
    ),
    ("1 NM if v > 1 else 2 ft", None),
    ("1 NM if v > 1 s else 2 ft", None),  # `v = 10` is unitless
    ("1 NM if 1 ft > 1 s else 2 ft", "`1 ft > 1 s` compares a length with a time"),
]


def _dimension_errors(src: str) -> list[str]:
    fe = front_end_text(src, "t.rules")
    assert not [d for d in fe.diagnostics if d.code not in ("dimension",)], [
        (d.code, d.message) for d in fe.diagnostics
    ]
    return [d.message for d in fe.diagnostics]


@pytest.mark.parametrize(("text", "message"), RULES, ids=[t for t, _ in RULES])
def test_dimension_rule(text: str, message: str | None) -> None:
    found = _dimension_errors(f"{BASE}param p = {text}\n")
    assert found == ([] if message is None else [message])


def test_comparisons_are_checked() -> None:
    assert _dimension_errors(BASE + "require 1 NM < 3 s\n") == [
        "`1 NM < 3 s` compares a length with a time"
    ]
    chain = BASE + "require 0 < 1 NM < 3 s\n"
    assert _dimension_errors(chain) == ["`1 NM < 3 s` compares a length with a time"]
    assert _dimension_errors(BASE + "event far = x > 1 NM and y < 2 s\n") == []  # states: unitless


def _first(src: str) -> tuple[str, int, int, str, str | None]:
    fe = front_end_text(src, "t.rules")
    assert fe.diagnostics, "expected a diagnostic"
    d = fe.diagnostics[0]
    assert d.span is not None
    return d.code, d.span.line, d.span.column, d.message, d.hint


def rep(old: str, new: str) -> str:
    assert old in BASE
    return BASE.replace(old, new, 1)


UNITS_HINT = "`m`, `km`, `NM`, `ft`, `s`, `min`, `h`, `deg`, `rad`, `m/s`, `km/h`, `kt`, `ft/min`, "
UNITS_HINT += "`deg/s`, `rad/s`"
# Every diagnostic of units and dimensions: (source, code, line, column, message, hint)
ERRORS = {
    "slot-period": (
        rep("period 1.0", "period 5 NM"),
        (
            "dimension",
            3,
            8,
            "the `period` is a time, but `5 NM` is a length",
            "write it in `s`, `min` or `h`",
        ),
    ),
    "slot-accuracy": (
        rep("accuracy 2.0", "accuracy 1 s"),
        (
            "dimension",
            4,
            10,
            "the `accuracy` is a length, but `1 s` is a time",
            "write it in `m`, `km`, `NM` or `ft`",
        ),
    ),
    "slot-radius": (
        rep("disc(radius r)", "disc(radius 3 kt)"),
        (
            "dimension",
            12,
            27,
            "a `radius` is a length, but `3 kt` is a speed",
            "write it in `m`, `km`, `NM` or `ft`",
        ),
    ),
    "slot-range": (
        BASE + "region s = sector(range 0 .. 2 h, bearing 0 .. 90)\n",
        (
            "dimension",
            18,
            30,
            "a `range` bound is a length, but `2 h` is a time",
            "write it in `m`, `km`, `NM` or `ft`",
        ),
    ),
    "slot-bearing": (
        BASE + "region s = sector(range 0 .. r, bearing 0 .. 1 NM)\n",
        (
            "dimension",
            18,
            46,
            "a `bearing` bound is an angle, but `1 NM` is a length",
            "write it in `deg` or `rad`",
        ),
    ),
    "slot-box": (
        BASE + "region s = box(ahead 0 .. 1 NM, left -1 s .. 1 s)\n",
        (
            "dimension",
            18,
            38,
            "a `left` bound is a length, but `-1 s` is a time",
            "write it in `m`, `km`, `NM` or `ft`",
        ),
    ),
    "slot-range-ends": (
        BASE + "region s = box(ahead 1 .. 1 NM, left -1 ft .. 1 s)\n",
        (
            "dimension",
            18,
            47,
            "a `left` bound is a length, but `1 s` is a time",
            "write it in `m`, `km`, `NM` or `ft`",
        ),
    ),
    "slot-sensor-range": (
        BASE + "visibility { sensor range 5 s }\n",
        (
            "dimension",
            18,
            27,
            "the sensor range is a length, but `5 s` is a time",
            "write it in `m`, `km`, `NM` or `ft`",
        ),
    ),
    "slot-fov": (
        BASE + "visibility { sensor range 5 NM fov 1 NM }\n",
        (
            "dimension",
            18,
            36,
            "the field of view is an angle, but `1 NM` is a length",
            "write it in `deg` or `rad`",
        ),
    ),
    "slot-heading": (
        rep("heading 0", "heading 3 m"),
        (
            "dimension",
            7,
            19,
            "the heading of the pose is an angle, but `3 m` is a length",
            "write it in `deg` or `rad`",
        ),
    ),
    "slot-pose": (
        rep("pose x, y", "pose x + 1 s, y"),
        (
            "dimension",
            7,
            6,
            "a position of the pose is a length, but `x + 1 s` is a time",
            "write it in `m`, `km`, `NM` or `ft`",
        ),
    ),
    "param-origin": (
        rep("param v = 10, r = 100", "param v = 10 kt, r = v + 1 NM"),
        (
            "dimension",
            2,
            22,
            "`v + 1 NM` adds a speed to a length",
            "`v` is a speed (`param v = 10 kt`)",
        ),
    ),
    "param-order": (
        rep("param v = 10, r = 100", "param r = v + 1 NM, v = 10 kt"),
        (
            "dimension",
            2,
            11,
            "`v + 1 NM` adds a speed to a length",
            "`v` is a speed (`param v = 10 kt`)",
        ),
    ),
    "slot-from-param": (
        rep("param v = 10, r = 100", "param v = 10, r = 100 s"),
        (
            "dimension",
            12,
            27,
            "a `radius` is a length, but `r` is a time",
            "`r` is a time (`param r = 100 s`)",
        ),
    ),
    "let": (
        BASE + "let d = x * 1 NM\nevent far = d > 3 s\n",
        (
            "dimension",
            19,
            13,
            "`d > 3 s` compares a length with a time",
            "`d` is a length (`let d = x * 1 NM`)",
        ),
    ),
    "input-values": (
        rep("input u in {0, 1}", "input u in {0 m, 1 s}"),
        (
            "dimension",
            6,
            18,
            "the values of input `u` are a length and a time",
            "the values of one input need one dimension",
        ),
    ),
    "decoder": (
        rep("input u in {0, 1}", "input u in {0 kt, 1 kt}").replace("{ u = 1 }", "{ u = 1 NM }"),
        (
            "dimension",
            15,
            15,
            "mode `Go` sets input `u` to a length, but the input is a speed",
            "`input u in {0 kt, 1 kt}`",
        ),
    ),
    "agent": (
        rep("param v = 10, r = 100", "param v = 10 kt, r = 100") + "agent Slow { v = 3 m }\n",
        (
            "dimension",
            18,
            18,
            "agent `Slow` sets `v` to a length, but its default is a speed",
            "`param v = 10 kt`",
        ),
    ),
    "guard": (
        rep("rule Idle -> Go when close", "rule Idle -> Go when close and 1 NM > 3 kt"),
        (
            "dimension",
            16,
            32,
            "`1 NM > 3 kt` compares a length with a speed",
            "both sides of a comparison need one dimension",
        ),
    ),
    "deg-per-s-and-a-name-s": (
        rep("param v = 10, r = 100", "param v = 10, r = 100, s = 2, w = 30 deg/s"),
        (
            "dimension",
            2,
            35,
            "`30 deg/s` is read as 30 degrees per second, but the ruleset also declares `s`",
            "for 30 deg divided by `s` write `30 deg / s`, with spaces; or rename `s`",
        ),
    ),
    "unknown-unit": (
        rep("param v = 10, r = 100", "param v = 10 knots, r = 100"),
        (
            "syntax",
            2,
            14,
            "unknown unit `knots`; did you mean `kt`?",
            f"the units are {UNITS_HINT}; for a product write `10 * knots`",
        ),
    ),
    "unknown-unit-no-guess": (
        rep("param v = 10, r = 100", "param v = 10 furlongs, r = 100"),
        (
            "syntax",
            2,
            14,
            "unknown unit `furlongs`",
            f"the units are {UNITS_HINT}; for a product write `10 * furlongs`",
        ),
    ),
    "unit-case": (
        rep("param v = 10, r = 100", "param v = 10 nm, r = 100"),
        (
            "syntax",
            2,
            14,
            "unknown unit `nm`; did you mean `NM`?",
            f"the units are {UNITS_HINT}; for a product write `10 * nm`",
        ),
    ),
    "two-units": (
        rep("param v = 10, r = 100", "param v = 5 NM NM, r = 100"),
        (
            "syntax",
            2,
            16,
            "a second unit `NM` after `5 NM`; a number takes one unit",
            "write `5 NM`; for a product, `5 NM * ...` with a second quantity",
        ),
    ),
    "a-unit-alone": (
        rep("param v = 10, r = 100", "param v = NM, r = 100"),
        (
            "undefined-name",
            2,
            11,
            "undefined name `NM`",
            "`NM` is a unit: write it after a number, e.g. `1 NM`",
        ),
    ),
    "a-unit-too-large": (
        rep("disc(radius r)", "disc(radius 1e400 NM)"),
        (
            "bad-value",
            12,
            27,
            "a bound of region `near` evaluates to inf: `1e400 NM`",
            "a constant must be a finite number",
        ),
    ),
    "a-unit-in-a-bound": (
        BASE + "property p: always (close implies within 3 s periods close)\n",
        ("syntax", 18, 42, "unexpected `3 s`; expected a name or a number", None),
    ),
}


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_units_error(case: str) -> None:
    src, expected = ERRORS[case]
    assert _first(src) == expected


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_units_error_renders_with_a_caret(case: str) -> None:
    src, _ = ERRORS[case]
    fe = front_end_text(src, "t.rules")
    text = render(fe.diagnostics[0], fe.sources)
    assert re.match(r"t\.rules:\d+:\d+: error\[[a-z-]+\]: ", text)
    assert "^" in text


# --- property: random expressions with random units = the same with SI numbers by hand -----------

Dims = tuple[int, int, int]
LEAVES: dict[Dims, list[str]] = {}
for _name, (_, _dims) in SI.items():
    LEAVES.setdefault(_dims, []).append(_name)


def _mul(a: Dims, b: Dims) -> Dims:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _div(a: Dims, b: Dims) -> Dims:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


BASIC: list[Dims] = sorted(LEAVES)


@st.composite
def _leaf(draw: Any, dims: Dims) -> tuple[str, str]:
    unit = draw(st.sampled_from(LEAVES[dims]))
    number = draw(st.sampled_from(["1", "2.5", "0.75", "12", "3e2", "1e-2", "360"]))
    return f"{number} {unit}", repr(float(number) * SI[unit][0])


@st.composite
def _product_of_leaves(draw: Any, dims: Dims) -> tuple[str, str]:
    """A dimension no unit has (`m^2`, `1/s`, a number) as a product of numbers with units."""
    text, si = "1", "1.0"
    for axis, base in enumerate([(1, 0, 0), (0, 1, 0), (0, 0, 1)]):
        for _ in range(abs(dims[axis])):
            leaf, leaf_si = draw(_leaf(base))
            op = "*" if dims[axis] > 0 else "/"
            text, si = f"({text} {op} {leaf})", f"({si} {op} {leaf_si})"
    return text, si


@st.composite
def quantities(draw: Any, dims: Dims, depth: int = 3) -> tuple[str, str]:
    """An expression of dimension ``dims``: (with units, with SI numbers written by hand)."""
    if depth <= 0 and dims not in LEAVES:
        return draw(_product_of_leaves(dims))
    kinds = ["leaf"] if depth <= 0 else ["leaf", "add", "mul", "div", "neg", "fn", "sqrt", "if"]
    if dims not in LEAVES:
        kinds.remove("leaf")
    kind = draw(st.sampled_from(kinds))
    if kind == "leaf":
        return draw(_leaf(dims))
    if kind == "add":
        (a, a_si), (b, b_si) = draw(quantities(dims, depth - 1)), draw(quantities(dims, depth - 1))
        op = draw(st.sampled_from(["+", "-"]))
        return f"({a} {op} {b})", f"({a_si} {op} {b_si})"
    if kind == "neg":
        a, a_si = draw(quantities(dims, depth - 1))
        return f"(-{a})", f"(-{a_si})"
    if kind == "fn":
        fn = draw(st.sampled_from(["abs", "min", "max"]))
        (a, a_si), (b, b_si) = draw(quantities(dims, depth - 1)), draw(quantities(dims, depth - 1))
        if fn == "abs":
            return f"abs({a})", f"abs({a_si})"
        return f"{fn}({a}, {b})", f"{fn}({a_si}, {b_si})"
    if kind == "sqrt":
        a, a_si = draw(quantities(_mul(dims, dims), depth - 1))
        return f"sqrt(abs({a}))", f"sqrt(abs({a_si}))"
    if kind == "if":
        (a, a_si), (b, b_si) = draw(quantities(dims, depth - 1)), draw(quantities(dims, depth - 1))
        return f"({a} if {a} < {b} else {b})", f"({a_si} if {a_si} < {b_si} else {b_si})"
    other = draw(st.sampled_from(BASIC))
    if kind == "mul":
        (a, a_si), (b, b_si) = (
            draw(quantities(other, depth - 1)),
            draw(quantities(_div(dims, other), depth - 1)),
        )
        return f"({a} * {b})", f"({a_si} * {b_si})"
    (a, a_si), (b, b_si) = (
        draw(quantities(_mul(dims, other), depth - 1)),
        draw(quantities(other, depth - 1)),
    )
    return f"({a} / {b})", f"({a_si} / {b_si})"


def _outcome(text: str) -> float | str:
    """The parameter's value, or what it evaluates to when that is not a finite number (a
    zero divisor drawn by chance: `1 deg / (1 deg - 1 deg)`)."""
    fe = front_end_text(f"{BASE}param p = {text}\n", "t.rules")
    if not fe.ok:
        found = [re.search(r"evaluates to (\S+):", d.message) for d in fe.diagnostics]
        assert all(found), (text, [d.message for d in fe.diagnostics])
        return " ".join(m.group(1) for m in found if m)
    assert fe.model is not None
    return fe.model.agents["default"].values["p"]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(BASIC).flatmap(lambda d: quantities(d)))
def test_an_expression_with_units_is_the_expression_in_si(pair: tuple[str, str]) -> None:
    with_units, in_si = pair
    got, want = _outcome(with_units), _outcome(in_si)
    if isinstance(got, str) or isinstance(want, str):
        assert got == want, (with_units, in_si)
        return
    same_nan = math.isnan(got) and math.isnan(want)
    assert same_nan or got == want or math.isclose(got, want, rel_tol=1e-9), (with_units, in_si)


def _fits(a: Dims, b: Dims) -> bool:
    return a[:2] == b[:2]  # radians are dimensionless


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from([(a, b) for a in BASIC for b in BASIC]).flatmap(
        lambda ab: st.tuples(st.just(ab), quantities(ab[0], 2), quantities(ab[1], 2))
    ),
    st.sampled_from(["+", "-", "<", "=="]),
)
def test_a_sum_of_two_dimensions_is_refused(case: Any, op: str) -> None:
    (da, db), (a, _), (b, _) = case
    src = (
        f"{BASE}require ({a}) {op} ({b})\n"
        if op in "<=="
        else f"{BASE}param p = ({a}) {op} ({b})\n"
    )
    fe = front_end_text(src, "t.rules")
    dims = [d for d in fe.diagnostics if d.code == "dimension"]
    if _fits(da, db):
        assert not dims, (a, b, [d.message for d in dims])
    else:
        assert dims, (a, op, b)
        assert dims[-1].span is not None and dims[-1].span.line == 18


def test_fractional_dimensions_print_as_fractions() -> None:
    from rulec.units import LENGTH, describe

    assert describe(LENGTH ** Fraction(1, 2)) == "a quantity in m^(1/2)"


def test_the_two_ends_of_a_range_need_one_dimension() -> None:
    """`Dimensions.ends`, for a range whose slot takes any dimension (a law's `a .. b`)."""
    from rulec.model.dimensions import Dimensions

    found: list[tuple[str, str | None]] = []
    dims = Dimensions(lambda msg, span, hint: found.append((msg, hint)))
    lo, hi, bare = (ex.Num(_SPAN, 1.0, t, u) for t, u in (("1 NM", "NM"), ("2 s", "s"), ("3", "")))
    for a, b in ((lo, lo), (lo, bare), (bare, hi)):
        dims.ends(a, dims.of(a), b, dims.of(b), "`turn`")
    assert found == []
    dims.ends(lo, dims.of(lo), hi, dims.of(hi), "`turn`")
    assert found == [
        (
            "the `turn` range `1 NM .. 2 s` runs from a length to a time",
            "both ends of a range need one dimension",
        )
    ]
