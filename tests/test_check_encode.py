"""Tests of rulec.checker.encode: Z3 terms agree with the reference interpreter.

Exact encodings (arithmetic, abs, min, max, clip, floor, round, if-else, comparisons) must give the
interpreter's value at every point; over-approximations (sin, cos, tan, atan2, sqrt, wrap) must
admit the true value, so that "unsat" stays a proof. Valuations: which parameters stay symbolic.
"""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
import z3
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec import expr as ex
from rulec.checker.encode import Encoder, num, to_float, valuations
from rulec.model import evaluate as ev
from rulec.model.ir import Model
from rulec.pipeline import front_end_text

TEMPLATE = """ruleset enc
param psi0 = 0, a = 2, k = 3
{extra}
period 1.0
accuracy 1.0
state x, y
input u in {{0}}
pose x, y heading 0
dynamics {{
  der x = 0
  der y = 0
}}
let v = {expr}
mode M initial {{ u = 0 }}
"""


def model_of(expr: str, extra: str = "") -> Model:
    fe = front_end_text(TEMPLATE.format(expr=expr, extra=extra), "enc.rules")
    assert fe.ok, [d.message for d in fe.diagnostics]
    return fe.require_model()


def value_at(model: Model, x: float, y: float) -> tuple[object, bool]:
    """The encoded `let v` with x and y substituted, simplified; and whether it is approximate."""
    enc = Encoder(model, valuations(model)[0])
    v = ex.Ref(model.lets["v"].span, "let", "v")
    term = z3.substitute(enc.term(v), (enc.state("x"), num(x)), (enc.state("y"), num(y)))
    return z3.simplify(term), enc.approx(v)


leaf = st.sampled_from(["x", "y", "a", "k", "1", "0.5", "2"])
exact = st.recursive(
    leaf,
    lambda sub: st.one_of(
        st.builds(lambda p, q, op: f"({p} {op} {q})", sub, sub, st.sampled_from("+-*")),
        st.builds(lambda p: f"abs({p})", sub),
        st.builds(lambda p: f"floor({p})", sub),
        st.builds(lambda p: f"round({p})", sub),
        st.builds(lambda p, q: f"min({p}, {q})", sub, sub),
        st.builds(lambda p, q: f"max({p}, {q}, 1)", sub, sub),
        st.builds(lambda p, q: f"clip({p}, -1, {q})", sub, sub),
        st.builds(lambda p, q, r: f"({p} if {q} < {r} else {q})", sub, sub, sub),
        st.builds(lambda p: f"-{p}", sub),
        st.builds(lambda p: f"{p} ^ 2", sub),
    ),
    max_leaves=6,
)
halves = st.integers(-12, 12).map(lambda n: n / 2)


@settings(max_examples=150, deadline=None)
@given(exact, halves, halves)
def test_exact_encodings_agree_with_the_interpreter(expr: str, x: float, y: float) -> None:
    model = model_of(expr)
    term, approx = value_at(model, x, y)
    want = float(ev.evaluate(model.lets["v"].expr, ev.Env(model.values(), model, {"x": x, "y": y})))
    assert not approx
    assert Fraction(str(term)) == Fraction(want)


@settings(max_examples=60, deadline=None)
@given(exact, exact, halves, halves)
def test_exact_comparisons_agree_with_the_interpreter(p: str, q: str, x: float, y: float) -> None:
    model = model_of(f"{p} <= {q} and not ({p} == {q} + 1)")
    term, _ = value_at(model, x, y)
    want = ev.evaluate(model.lets["v"].expr, ev.Env(model.values(), model, {"x": x, "y": y}))
    assert z3.is_true(term) == want


APPROXIMATED = [
    ("sin(x)", math.sin),
    ("cos(x)", math.cos),
    ("tan(x)", math.tan),
    ("atan2(x, 1)", lambda t: math.atan2(t, 1)),
    ("wrap(x)", ev.wrap),
    ("sqrt(x * x)", lambda t: abs(t)),
    ("hypot(3 * x, 4 * x)", lambda t: abs(5 * t)),
]


@pytest.mark.parametrize(("expr", "fn"), APPROXIMATED, ids=[e for e, _ in APPROXIMATED])
@given(x=st.sampled_from([-7.0, -3.0, -1.5, -0.5, 0.0, 0.25, 1.0, 2.0, 3.0, 3.5, 9.0]))
@settings(max_examples=20, deadline=None)
def test_over_approximations_admit_the_true_value(expr: str, fn: object, x: float) -> None:
    model = model_of(expr)
    enc = Encoder(model, valuations(model)[0])
    term = enc.term(model.lets["v"].expr)
    solver = z3.Solver()
    true = fn(x)  # type: ignore[operator]
    solver.add(*enc.side, enc.state("x") == num(x), term == num(true))
    assert solver.check() == z3.sat


def test_values_known_at_compile_time_are_folded_exactly() -> None:
    model = model_of("(y - 0) * cos(psi0) - x * sin(psi0)")
    term, approx = value_at(model, 3.0, 5.0)
    assert str(term) == "5" and not approx  # cos(0) = 1 and sin(0) = 0: no fresh values


def test_division_by_a_variable_is_approximate_and_by_a_constant_is_exact() -> None:
    model = model_of("x / 4 + y / (1 + x * x)")
    enc = Encoder(model, valuations(model)[0])
    assert enc.approx(model.lets["v"].expr)
    model = model_of("x / 4")
    enc = Encoder(model, valuations(model)[0])
    assert not enc.approx(model.lets["v"].expr)


def test_parameters_in_a_require_are_symbolic_and_their_dependants_derived() -> None:
    extra = (
        "param b = 2 * a, w = 90\nrequire 0 < a < k\nrequire w > 0\n"
        "region s = sector(range 0 .. b, bearing 0 .. w)\nagent T { k = 5 }\nagent U { psi0 = 1 }"
    )
    model = model_of("x * b + psi0", extra)
    found = {v.agents: (v.symbolic, v.derived) for v in valuations(model)}
    # w is in a require but bounds a bearing, so it keeps its value; k is overridden by T but is
    # symbolic anyway; psi0 differs for U, so U gets its own valuation.
    assert found == {
        ("default", "T"): (frozenset({"a", "k"}), frozenset({"b"})),
        ("U",): (frozenset({"a", "k"}), frozenset({"b"})),
    }


def test_numerals_round_trip() -> None:
    for x in (0.0, -1.5, 0.1, 1e-300, 12345.678, math.pi):
        assert to_float(z3.simplify(num(x))) == x
