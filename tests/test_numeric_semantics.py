"""The arithmetic of the language (LANGUAGE.md §9, "Arithmetic") and the cases that broke it.

The semantics table is written from the documentation, value by value, and both the reference
interpreter and the generated monitor must give each value bit for bit. ``power`` is checked
against a plain C99 ``pow`` built on :func:`math.pow`. The known-bad table holds rulesets that
once made the checker raise, or let ``rulec check`` pass while the generated monitor failed.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import z3
from hypothesis import given, settings
from hypothesis import strategies as st
from test_differential import monitor, same_bits

from rulec import expr as ex
from rulec.api import check_file
from rulec.checker import check_model
from rulec.checker.encode import fraction_to_float, num, to_float
from rulec.model import evaluate as ev
from rulec.model import reference as ref
from rulec.pipeline import front_end_text
from rulec.runtime import numeric as _num

inf, nan = math.inf, math.nan

HEAD = """ruleset r
param v = 1, z = 0, b = 1e200, n = -4
period 1.0
accuracy 5.0
state x, y
input th
pose x, y heading th
dynamics { der x = v  der y = 0 }
region A = disc(radius 10)
mode M initial { th = 0 }
mode N { th = 0 }
"""  # the lines below start at 12


# --- the documented semantics, value by value -----------------------------------------------------

SEMANTICS = [
    # division
    ("x / y", 1.0, 0.0, inf),
    ("x / y", -1.0, 0.0, -inf),
    ("x / y", 1.0, -0.0, -inf),
    ("x / y", 0.0, 0.0, nan),
    ("x / y", inf, inf, nan),
    ("x / y", 1.0, inf, 0.0),
    # powers
    ("x ^ y", 0.0, -1.0, inf),
    ("x ^ y", -0.0, -1.0, -inf),
    ("x ^ y", 0.0, -2.0, inf),
    ("x ^ y", -8.0, 1 / 3, nan),
    ("x ^ y", -2.0, 3.0, -8.0),
    ("x ^ y", -2.0, 2.0, 4.0),
    ("x ^ y", -1e200, 3.0, -inf),
    ("x ^ y", 1e200, 2.0, inf),
    ("x ^ y", 1e-200, 2.0, 0.0),
    ("x ^ y", nan, 0.0, 1.0),
    ("x ^ y", 1.0, nan, 1.0),
    ("x ^ y", -1.0, inf, 1.0),
    ("x ^ y", -inf, 0.5, inf),
    ("x ^ y", -0.0, 0.5, 0.0),
    ("x ^ y", -4.0, 0.5, nan),
    ("x ^ y", 4.0, 0.5, 2.0),
    ("x ^ y", 3.0, -1.0, 1 / 3),
    ("x ^ y", 1 / 3, 2.0, (1 / 3) * (1 / 3)),
    ("x ^ y", 0.5, -inf, inf),
    # overflow, infinities
    ("x * y", 1e308, 10.0, inf),
    ("x - y", inf, inf, nan),
    ("x + y", -1e308, -1e308, -inf),
    ("x * y", inf, 0.0, nan),
    # functions
    ("sqrt(x)", -1.0, 0.0, nan),
    ("sqrt(x)", -0.0, 0.0, -0.0),
    ("sqrt(x)", inf, 0.0, inf),
    ("sin(x)", inf, 0.0, nan),
    ("cos(x)", -inf, 0.0, nan),
    ("tan(x)", nan, 0.0, nan),
    ("atan2(x, y)", 0.0, -0.0, math.pi),
    ("atan2(x, y)", -0.0, -1.0, -math.pi),
    ("atan2(x, y)", inf, inf, math.pi / 4),
    ("hypot(x, y)", inf, nan, inf),
    ("abs(x)", -0.0, 0.0, 0.0),
    ("floor(x)", -0.5, 0.0, -1.0),
    ("floor(x)", -0.0, 0.0, -0.0),
    ("floor(x)", -inf, 0.0, -inf),
    ("round(x)", 2.5, 0.0, 2.0),
    ("round(x)", 3.5, 0.0, 4.0),
    ("round(x)", -0.4, 0.0, -0.0),
    ("wrap(x)", inf, 0.0, nan),
    ("wrap(x)", -math.pi, 0.0, math.pi),
    ("wrap(x)", 3 * math.pi, 0.0, math.pi),
    ("min(x, y)", nan, 1.0, nan),
    ("min(x, y)", 1.0, nan, 1.0),
    ("max(x, y)", -0.0, 0.0, -0.0),
    ("clip(x, y, 1)", nan, 0.0, nan),
    ("clip(x, y, 1)", 5.0, 0.0, 1.0),
]


@pytest.fixture(scope="module")
def semantics() -> tuple[object, list[str]]:
    inputs = [f"u{k}" for k in range(len(SEMANTICS))]
    laws = "  ".join(f"{u} = {e}" for u, (e, *_) in zip(inputs, SEMANTICS, strict=True))
    text = "\n".join(
        [
            "ruleset semantics",
            "period 1.0",
            "accuracy 1.0",
            "state x, y",
            *(f"input {u}" for u in inputs),
            "pose x, y heading 0",
            "dynamics { der x = 0  der y = 0 }",
            f"mode M initial {{ {laws} }}",
        ]
    )
    fe = front_end_text(text + "\n", "semantics.rules")
    assert fe.ok and fe.model is not None, [d.message for d in fe.diagnostics]
    return fe.model, inputs


@pytest.mark.parametrize(("k", "case"), list(enumerate(SEMANTICS)), ids=lambda c: str(c))
def test_the_documented_value(semantics, k: int, case: tuple[str, float, float, float]) -> None:  # type: ignore[no-untyped-def]
    model, inputs = semantics
    _, x, y, want = case
    assert same_bits(ev.decode(model, "M", {"x": x, "y": y})[inputs[k]], want)
    core = monitor(model).core
    assert same_bits(core.decode(0, np.array([x, y]), core.param_row())[k], want)


def c99_pow(x: float, y: float) -> float:
    """pow of C99 Annex F, from math.pow (which raises where C returns an infinity or NaN)."""
    odd = y.is_integer() and abs(y) < 2**53 and int(y) % 2 == 1
    try:
        return math.pow(x, y)
    except ValueError:  # 0 to a negative power, or a negative base to a non-integer power
        if x == 0:
            return math.copysign(inf, x) if odd else inf
        return nan
    except OverflowError:
        return -inf if x < 0 and odd else inf


def ulps(a: float, b: float) -> int:
    return abs(int(np.float64(a).view(np.int64)) - int(np.float64(b).view(np.int64)))


floats = st.floats(allow_nan=True, allow_infinity=True)
exponents = st.one_of(
    floats,
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 2.0, 0.5, 3.0, -2.0, inf, -inf, nan, 1 / 3]),
    st.integers(-40, 40).map(float),
)


@settings(max_examples=400, deadline=None)
@given(x=st.one_of(floats, st.floats(-10, 10)), y=exponents)
def test_power_is_c99_pow(x: float, y: float) -> None:
    got, want = _num.scalar(_num.power, x, y), c99_pow(x, y)
    if math.isnan(want) or math.isinf(want) or want == 0 or y in (2.0, -1.0, 0.5, 0.0, 1.0):
        assert same_bits(got, want)  # special cases, and the correctly rounded powers
    else:
        assert ulps(got, want) <= 2, (got, want)


@settings(max_examples=60, deadline=None)
@given(
    xs=st.lists(st.one_of(floats, st.floats(-1e3, 1e3)), min_size=1, max_size=40),
    y=exponents,
    fn=st.sampled_from([_num.sin, _num.cos, _num.tan, _num.atan2, _num.hypot, _num.power]),
)
def test_one_value_gets_the_bits_it_gets_in_any_batch(xs: list[float], y: float, fn) -> None:  # type: ignore[no-untyped-def]
    binary = fn in (_num.atan2, _num.hypot, _num.power)
    forward = np.array(xs)
    reversed_view = np.array(xs[::-1])[::-1]
    column = np.stack([forward, forward], axis=-1)[..., 0]
    layouts = [[forward, y], [reversed_view, np.full(len(xs), y)], [column, np.full(len(xs), y)]]
    for arrays in layouts:
        with np.errstate(all="ignore"):
            out = fn(*arrays) if binary else fn(arrays[0])
        for i, x in enumerate(xs):
            one = _num.scalar(fn, x, y) if binary else _num.scalar(fn, x)
            assert same_bits(out[i], one)


# --- known-bad rulesets: a constant that is not finite is an error where it is written ----------

BAD = {
    "literal-infinity": (
        "rule M -> N when x < 1e999",
        (12, 22, "a constant in the guard of rule `M -> N` evaluates to inf: `1e999`"),
    ),
    "sum-overflows": (
        "rule M -> N when x > 1e308 + 1e308",
        (12, 22, "a constant in the guard of rule `M -> N` evaluates to inf: `1e308 + 1e308`"),
    ),
    "odd-power-of-a-negative": (
        "rule M -> N when x > (-1e200)^3",
        (12, 22, "a constant in the guard of rule `M -> N` evaluates to -inf: `(-1e200) ^ 3`"),
    ),
    "let-divides-by-zero": (
        "let k = 1/z\nrule M -> N when x > k",
        (12, 9, "`let k` evaluates to inf: `1 / z`"),
    ),
    "let-of-a-constant-let": (
        "let w = 0\nlet k = 1/w\nrule M -> N when x > k",
        (13, 9, "`let k` evaluates to inf: `1 / w`"),
    ),
    "let-overflows": (
        "let k = b^2\nrule M -> N when x > k",
        (12, 9, "`let k` evaluates to inf: `b ^ 2`"),
    ),
    "let-negative-base-fractional-power": (
        "let k = n^0.5\nrule M -> N when x > k",
        (12, 9, "`let k` evaluates to nan: `n ^ 0.5`"),
    ),
    "decoder": (
        "mode P { th = x * (0/z) }",
        (12, 20, "a constant in `th` of mode `P` evaluates to nan: `0 / z`"),
    ),
    "event": (
        "event e = x < sqrt(n)",
        (12, 15, "a constant in event `e` evaluates to nan: `sqrt(n)`"),
    ),
    "infinite-number-inside-a-finite-constant": (
        "rule M -> N when x < clip(10, v, 1e999)",
        (12, 34, "a number in the guard of rule `M -> N` evaluates to inf: `1e999`"),
    ),
    "infinite-number-in-a-region-bound": (
        "region C = disc(radius min(10, 1e999))",
        (12, 32, "a number in a bound of region `C` evaluates to inf: `1e999`"),
    ),
    "infinite-number-in-a-parameter": (
        "param w = max(1, -1e999)\nrule M -> N when x < w",
        (12, 19, "a number in parameter `w` evaluates to inf: `1e999`"),
    ),
    "finite-constants-pass": (
        "let k = 1/b\nevent e = x < b * 1e100 + k\nrule M -> N when e and x > -1e308",
        None,
    ),
    "only-for-an-agent-type": (
        "let k = 1/v\nrule M -> N when x > k\nagent still { v = 0 }",
        (12, 9, "`let k` evaluates to inf for agent `still`: `1 / v`"),
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_constant_that_is_not_finite_is_an_error_where_it_is_written(case: str) -> None:
    body, expected = BAD[case]
    fe = front_end_text(HEAD + body + "\n", "t.rules")
    errors = [d for d in fe.diagnostics if d.severity == "error"]
    if expected is None:  # the good twin
        assert fe.ok, [d.message for d in errors]
        return
    line, column, message = expected
    assert [(d.code, d.span.line, d.span.column, d.message) for d in errors] == [
        ("bad-value", line, column, message)
    ]
    assert errors[0].hint == "a constant must be a finite number"


def test_check_reports_them_without_a_traceback(tmp_path: Path) -> None:
    for case, (body, expected) in BAD.items():
        path = tmp_path / f"{case}.rules"
        path.write_text(HEAD + body + "\n", encoding="utf-8")
        report = check_file(path)
        assert report.ok == (expected is None), case


# --- the checker: Z3 values past the float range ------------------------------------------------


def test_rationals_round_to_floats_as_ieee_does() -> None:
    top = Fraction(sys.float_info.max)
    half_ulp = Fraction(2) ** 970
    assert fraction_to_float(top) == sys.float_info.max
    assert fraction_to_float(top + half_ulp - 1) == sys.float_info.max
    assert fraction_to_float(top + half_ulp) == inf  # a tie rounds to even: 2^1024
    assert fraction_to_float(-(Fraction(10) ** 400)) == -inf
    assert fraction_to_float(Fraction(1, 3)) == 1 / 3
    assert to_float(z3.RealVal(10**400)) == inf
    assert to_float(z3.RealVal("-1/3")) == -1 / 3
    assert to_float(z3.IntVal(-(10**400))) == -inf


def test_a_non_finite_value_has_no_z3_term() -> None:
    with pytest.raises(ValueError, match="inf is not a real number"):
        num(inf)
    with pytest.raises(ValueError, match="nan is not a real number"):
        num(nan)
    assert num(0.1).as_fraction() == Fraction(0.1)


def test_a_counterexample_past_the_float_range_is_reported_as_infinite() -> None:
    text = HEAD + "mode P { th = 0 }\nrule M -> N when x / 10 > 1e308\nrule M -> P when x > 0\n"
    fe = front_end_text(text, "t.rules")
    assert fe.ok and fe.model is not None
    conflicts = [d for d in check_model(fe.model) if d.code == "conflict"]
    assert len(conflicts) == 1
    assert conflicts[0].counterexample is not None
    assert conflicts[0].counterexample["state"]["x"] == inf  # and both guards hold there
    assert ev.enabled_rules(fe.model, "M", {}, {"x": inf}) == [0, 1]


# --- generated code computes like the interpreter, even on what the analyser refuses -------------


def with_let(text: str, name: str, value: float) -> object:
    """The Model of ``text`` with let ``name`` replaced by a literal (past the analyser)."""
    fe = front_end_text(text, "t.rules")
    assert fe.ok and fe.model is not None, [d.message for d in fe.diagnostics]
    model = fe.model
    lets = dict(model.lets)
    lets[name] = dataclasses.replace(lets[name], expr=ex.Num(lets[name].expr.span, value))
    return dataclasses.replace(model, lets=lets)


CONSTANT_LETS = [
    ("let k = 1 / w", "w", 0.0, inf),
    ("let k = w ^ 2", "w", 1e200, inf),
    ("let k = w ^ 0.5", "w", -4.0, nan),
    ("let k = w ^ -1", "w", -0.0, -inf),
    ("let k = (-w) ^ 3", "w", 1e200, -inf),
]


@pytest.mark.parametrize(("let", "name", "value", "want"), CONSTANT_LETS)
def test_generated_code_on_a_constant_let_is_ieee(
    let: str, name: str, value: float, want: float
) -> None:
    text = HEAD + f"let w = 1\n{let}\nmode P {{ th = k }}\nrule M -> N when x > k\n"
    model = with_let(text, name, value)
    assert same_bits(ev.decode(model, "P", {})["th"], want)  # type: ignore[arg-type]
    m = monitor(model)  # type: ignore[arg-type]
    for x in (-inf, 0.0, 1.0, inf, nan):
        state = {"x": x, "y": 0.0}
        assert m.step("M", {}, state) == ev.step(model, "M", {}, state)  # type: ignore[arg-type]
    samples = m.simulate("P", {"x": 0.0, "y": 0.0})
    assert samples.dtype == np.float64
    assert same_bits(m.core.decode(2, np.zeros(2), m.core.param_row()), [want])


def test_functions_keep_the_shape_of_their_arguments() -> None:
    text = HEAD.replace("param v = 1,", "param w = tan(1) + atan2(1, 2) ^ hypot(3, 4), v = 1,")
    fe = front_end_text(text + "mode P { th = sin(w) }\nrule M -> N when x > cos(w)\n", "t.rules")
    assert fe.ok and fe.model is not None, [d.message for d in fe.diagnostics]
    m = monitor(fe.model)
    assert m.step("M", {}, {"x": 1.0}) == ev.step(fe.model, "M", {}, {"x": 1.0})
    assert same_bits(m.core.param_row()[0], fe.model.values()["w"])
    for fn in (_num.sin, _num.cos, _num.tan):
        assert np.shape(fn(1.0)) == () and np.shape(fn(np.zeros((2, 3)))) == (2, 3)
    for fn in (_num.atan2, _num.hypot, _num.power):
        assert np.shape(fn(1.0, 2.0)) == () and np.shape(fn(np.zeros((2, 1)), np.ones(3))) == (2, 3)


REGIONS = """ruleset regions
period 1.0
accuracy 1.0
state x, y
pose x, y heading 0
dynamics { der x = 0  der y = 0 }
mode M initial { }
region huge = disc(radius 1e200)
region wide = sector(range 1e-3 .. 1e160, bearing 12.5 .. 347.5)
region slice = sector(range 0 .. 10, bearing 89.9 .. 90.1)
"""


@settings(max_examples=150, deadline=None)
@given(
    ahead=st.one_of(st.floats(-1e200, 1e200), st.floats(-20, 20)),
    left=st.one_of(st.floats(-1e200, 1e200), st.floats(-20, 20)),
)
def test_region_membership_of_the_interpreter_is_the_runtime_s(ahead: float, left: float) -> None:
    model, core = regions_monitor()
    inside = core.in_regions(np.array([ahead, left]), core.param_row())
    for k, region in enumerate(model.regions):
        assert bool(inside[k]) == ref.in_region(model, region, ahead, left), region


@functools.cache
def regions_monitor() -> tuple[Any, Any]:
    fe = front_end_text(REGIONS, "regions.rules")
    assert fe.ok and fe.model is not None, [d.message for d in fe.diagnostics]
    return fe.model, monitor(fe.model).core


def test_constants_in_a_long_chain_of_lets_are_found_in_linear_time() -> None:
    chain = [f"let l{i} = l{i - 1} + l{i - 1} * 0.5" for i in range(1, 24)]
    text = HEAD + "let l0 = v\n" + "\n".join(chain) + "\nrule M -> N when x > l23 * (1 / z)\n"
    start = time.perf_counter()
    fe = front_end_text(text, "t.rules")
    assert time.perf_counter() - start < 5.0  # each let read twice: 2^23 walks if not memoised
    message = "a constant in the guard of rule `M -> N` evaluates to inf: `l23 * (1 / z)`"
    found = [(d.code, d.span.line, d.message) for d in fe.diagnostics]
    assert found == [("bad-value", 36, message)]


def test_the_brute_force_successors_follow_a_long_chain_of_lets_in_linear_time() -> None:
    chain = [f"let l{i} = l{i - 1} + l{i - 1} * 0.5" for i in range(1, 24)]
    text = HEAD + "let l0 = x\n" + "\n".join(chain) + "\nrule M -> N when l23 > 1\n"
    fe = front_end_text(text, "t.rules")
    assert fe.ok and fe.model is not None, [d.message for d in fe.diagnostics]
    start = time.perf_counter()
    assert ref.successors(fe.model, ["M"], {}, {"x": None, "y": 0.0}) == {"M", "N"}
    assert ref.successors(fe.model, ["M"], {}, {"x": 0.0, "y": None}) == {"M"}
    assert time.perf_counter() - start < 5.0


NAN_GUARDS = [
    "not (sqrt(x) >= 0)",  # sqrt(-1) is NaN: the guard holds at x < 0
    "not (x / y == x / y)",  # 0 / 0
    "x ^ 0.5 != x ^ 0.5",  # a negative base to a fractional power
    "not (l < 1 or l >= 1)",  # through a let
]


@pytest.mark.parametrize("guard", NAN_GUARDS)
def test_a_guard_that_only_nan_enables_is_not_dead(guard: str) -> None:
    text = HEAD + f"let l = sqrt(x - 1)\nrule M -> N when {guard}\n"
    fe = front_end_text(text, "t.rules")
    assert fe.ok and fe.model is not None, [d.message for d in fe.diagnostics]
    found = check_model(fe.model)
    assert not [d for d in found if d.code == "dead-rule"], [d.message for d in found]
    state = {"x": -1.0, "y": 0.0} if "/" not in guard else {"x": 0.0, "y": 0.0}
    assert ev.enabled_rules(fe.model, "M", {}, state) == [0]


def test_a_counterexample_past_the_float_range_is_strict_json() -> None:
    import json

    text = HEAD + "mode P { th = 0 }\nrule M -> N when x / 10 > 1e308\nrule M -> P when x > 0\n"
    found = check_model(front_end_text(text, "t.rules").require_model())
    d = next(d for d in found if d.code == "conflict")
    out = json.dumps(d.to_json(), allow_nan=False)  # raises on Infinity or NaN
    assert json.loads(out)["counterexample"]["state"]["x"] == "inf"
