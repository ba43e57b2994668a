"""Bounded response properties: `within N periods`, `until … within N periods`.

The analyser writes them out with `or`, `and` and `next`; a property test compares that expansion
with the operators' definitions evaluated directly on random runs. `rulec check` must prove the
true ones and print a run for the false ones, and printing must give back what was written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from conftest import BASE
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rulec import expr as ex
from rulec.checker import check_model
from rulec.cli import main
from rulec.diagnostics import Diagnostic, Span
from rulec.dump import dump_model
from rulec.model import temporal
from rulec.pipeline import front_end_text
from rulec.syntax.parser import parse
from rulec.syntax.printer import print_ruleset

ROOT = Path(__file__).resolve().parent.parent
NOWHERE = Span("<test>", 1, 1, 1, 2)
ATOMS = ("p", "q", "r")
FREE = """ruleset free
period 1.0
accuracy 1.0
pose 0, 0 heading 0
region A = disc(radius 1)
region B = disc(radius 2)
region C = disc(radius 3)
event p = A
event q = B
event r = C
mode M initial { }
"""

# --- the expansion against the definitions ------------------------------------------------------


def formulas() -> st.SearchStrategy[ex.Expr]:
    """Property expressions over p, q, r with every operator, bounds 0 … 3."""
    atom = st.sampled_from(ATOMS).map(lambda n: ex.Name(NOWHERE, n))
    bound = st.integers(0, 3).map(lambda n: ex.Num(NOWHERE, float(n), str(n)))

    def grow(sub: st.SearchStrategy[ex.Expr]) -> st.SearchStrategy[ex.Expr]:
        return st.one_of(
            sub.map(lambda a: ex.Not(NOWHERE, a)),
            sub.map(lambda a: ex.Next(NOWHERE, a)),
            st.tuples(sub, sub).map(lambda t: ex.And(NOWHERE, *t)),
            st.tuples(sub, sub).map(lambda t: ex.Or(NOWHERE, *t)),
            st.tuples(sub, sub).map(lambda t: ex.Implies(NOWHERE, *t)),
            st.tuples(bound, sub, st.booleans()).map(lambda t: ex.Within(NOWHERE, *t)),
            st.tuples(sub, sub, bound).map(lambda t: ex.Until(NOWHERE, *t)),
        )

    return st.recursive(atom, grow, max_leaves=6)


def reference(e: ex.Expr, run: list[dict[str, bool]], k: int) -> bool:
    """The meaning of a written property at step k, straight from the definitions."""
    match e:
        case ex.Name(id=n):
            return run[k][n]
        case ex.Not(arg=a):
            return not reference(a, run, k)
        case ex.Next(arg=a):
            return reference(a, run, k + 1)
        case ex.And(left=a, right=b):
            return reference(a, run, k) and reference(b, run, k)
        case ex.Or(left=a, right=b):
            return reference(a, run, k) or reference(b, run, k)
        case ex.Implies(left=a, right=b):
            return not reference(a, run, k) or reference(b, run, k)
        case ex.Within(bound=n, arg=a):
            return any(reference(a, run, k + j) for j in range(int(n.value) + 1))
        case ex.Until(hold=h, goal=g, bound=n):
            return any(
                reference(g, run, k + j) and all(reference(h, run, k + i) for i in range(j))
                for j in range(int(n.value) + 1)
            )
    raise TypeError(type(e).__name__)


def expanded(e: ex.Expr, run: list[dict[str, bool]], k: int) -> bool:
    """A Model expression at step k, reading only `or`, `and`, `not`, `implies` and `next`."""
    if isinstance(e, ex.Within | ex.Until):
        raise AssertionError("the Model must hold the expansion, not the operator")
    match e:
        case ex.Ref(kind="event", name=n):
            return run[k][n]
        case ex.Bool(value=v):
            return v
        case ex.Not(arg=a):
            return not expanded(a, run, k)
        case ex.Next(arg=a):
            return expanded(a, run, k + 1)
        case ex.And(left=a, right=b):
            return expanded(a, run, k) and expanded(b, run, k)
        case ex.Or(left=a, right=b):
            return expanded(a, run, k) or expanded(b, run, k)
        case ex.Implies(left=a, right=b):
            return not expanded(a, run, k) or expanded(b, run, k)
    raise TypeError(type(e).__name__)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=formulas(), data=st.data())
def test_the_expansion_means_what_the_operators_say(formula: ex.Expr, data: Any) -> None:
    text = ex.unparse(formula)
    fe = front_end_text(FREE + f"property x: always {text}\n", "free.rules")
    model = fe.require_model()
    prop = model.properties[0].expr
    assert ex.unparse(prop) == text  # printing gives back what was written
    steps = temporal.lookahead(prop) + 1
    atoms = st.fixed_dictionaries({n: st.booleans() for n in ATOMS})
    run = data.draw(st.lists(atoms, min_size=steps, max_size=steps))
    assert expanded(prop, run, 0) == reference(formula, run, 0)


def test_within_zero_is_now_and_each_period_is_one_next() -> None:
    def model_expr(prop: str) -> ex.Expr:
        model = front_end_text(FREE + f"property x: always {prop}\n").require_model()
        return model.properties[0].expr

    assert temporal.lookahead(model_expr("within 0 periods p")) == 0
    assert temporal.lookahead(model_expr("within 4 periods p")) == 4
    assert temporal.lookahead(model_expr("p until q within 4 periods")) == 4
    assert temporal.lookahead(model_expr("next(within 2 periods next(p))")) == 4
    run = [{"p": False, "q": False, "r": False}, {"p": True, "q": False, "r": False}]
    assert not expanded(model_expr("within 0 periods p"), run, 0)
    assert expanded(model_expr("within 1 period p"), run, 0)


def test_printing_keeps_the_written_form() -> None:
    props = [
        "always (q implies within 3 periods (p or r))",
        "always (eventually within 1 period p)",
        "always (not q until p and r within 2 periods)",
        "always ((within 2 periods p) or r)",
        "always (p until (within 2 periods q) within 1 period implies r)",
    ]
    src = FREE + "".join(f"property x{i}: {p}\n" for i, p in enumerate(props))
    tree, diags = parse(src, "free.rules")
    assert tree is not None and not diags
    printed = print_ruleset(tree)
    again, _ = parse(printed, "free.rules")
    assert again is not None and again.decls == tree.decls
    assert "property x0: always (q implies within 3 periods p or r)" in printed
    assert "property x1: always (eventually within 1 period p)" in printed
    assert "property x2: always (not q until p and r within 2 periods)" in printed
    assert "property x3: always ((within 2 periods p) or r)" in printed
    dumped = dump_model(front_end_text(src).require_model())
    assert "property x0: always q implies within 3 periods p or r" in dumped
    assert "property x4: always (p until (within 2 periods q) within 1 period) implies r" in dumped


# --- proofs and runs through the checker --------------------------------------------------------

CHAIN = 7
HEADER = """ruleset chain
param r = 10
period 1.0
accuracy 1.0
state x
input u in {0, 1}
pose x, 0 heading 0
dynamics {
  der x = u
}
region near = disc(radius r)
event go = near
"""


def chain(prop: str) -> str:
    """M0 → M1 → … → M6, one step per period while `go` holds."""
    modes = [f"mode M{i}{' initial' if i == 0 else ''} {{ u = 0 }}" for i in range(CHAIN)]
    rules = [f"rule M{i} -> M{i + 1} when go" for i in range(CHAIN - 1)]
    return HEADER + "\n".join([*modes, *rules, f"property p: always {prop}"]) + "\n"


def verdict(text: str) -> Diagnostic:
    model = front_end_text(text, "chain.rules").require_model()
    found = [d for d in check_model(model) if d.code.startswith(("property", "solver"))]
    assert len(found) == 1, found
    return found[0]


@pytest.mark.parametrize(
    ("prop", "enough"),
    [
        # from M1, three periods of `go` reach M4; a period without `go` discharges it
        ("(in M1 implies within {n} periods (in M4 or not go))", 3),
        ("(in M1 and go implies go until (in M3 or not go) within {n} periods)", 2),
        ("(in M2 implies within {n} periods in M2)", 0),
    ],
)
def test_a_bound_just_large_enough_is_proved_one_less_is_violated(prop: str, enough: int) -> None:
    d = verdict(chain(prop.format(n=enough)))
    assert (d.code, d.severity) == ("property-proved", "info"), d.message
    assert d.message.startswith("property `p` holds: proved by k-induction")
    if enough == 0:
        return
    d = verdict(chain(prop.format(n=enough - 1)))
    assert d.code == "property-violated"
    steps = (d.counterexample or {})["steps"]
    at = (d.counterexample or {})["violated_at"]
    assert len(steps) == at + enough  # the run reaches as far as the property looks
    assert all(s["events"]["go"] for s in steps[at + 1 :])  # `go` held all along: no escape


EXAMPLE1 = (ROOT / "rulesets" / "example1.rules").read_text(encoding="utf-8")
BACK = "property back: always (clear implies within 3 periods (in Cruise or near))\n"


def test_example1_need_not_be_back_in_cruise_within_3_periods(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # `Right -> Cruise` also needs `on_track`, which the abstraction leaves free at every step.
    path = tmp_path / "e.rules"
    path.write_text(EXAMPLE1 + BACK)
    assert main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    head = f"{path}:{EXAMPLE1.count(chr(10)) + 1}:1: error[property-violated]: "
    assert head + "property `back` is violated at step " in out
    table = out.split("property `back` is violated")[1].split("hint:")[0]
    rows = [line.split() for line in table.splitlines() if line.strip()[:1].isdigit()]
    assert rows[-1][1] == "Right" and any(r[-1] == "violated" for r in rows)
    assert all(r[1] != "Cruise" for r in rows[-3:])


def test_without_the_track_condition_the_response_is_proved(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    old = "rule Right -> Cruise when on_track and not near"
    assert old in EXAMPLE1
    path = tmp_path / "e.rules"
    until = "property leave: always (in Right implies in Right until (in Cruise or in Left) "
    path.write_text(
        EXAMPLE1.replace(old, "rule Right -> Cruise when not near")
        + BACK
        + until
        + "within 1 period)\n"
    )
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "info[property-proved]: property `back` holds: proved by k-induction" in out
    assert "info[property-proved]: property `leave` holds: proved by k-induction" in out


# --- diagnostics --------------------------------------------------------------------------------

BAD = {
    "parameter bound": (
        "property p: always (close implies within r periods close)",
        ("bad-value", 18, 42),
        "the bound of `within` must be a whole number such as `3`, not the parameter `r`",
        "agent types may give a parameter different values, but a property has one bound",
    ),
    "fractional bound": (
        "property p: always (close until near within 2.5 periods)",
        ("bad-value", 18, 45),
        "the bound of `until` must be a whole number of periods, not `2.5`",
        None,
    ),
    "bound over the cap": (
        "property p: always (close implies within 51 periods close)",
        ("bad-value", 18, 42),
        "`within 51 periods` looks 51 periods ahead; at most 50 are allowed",
        "the checker unrolls the automaton that many periods at every step",
    ),
    "look-ahead over the cap": (
        "property p: always (close implies within 30 periods next(within 30 periods close))",
        ("bad-value", 18, 10),
        "property `p` looks 61 periods ahead (the bounds of its `within`, `until` and `next` add "
        "up); at most 50 are allowed",
        "split it into several properties",
    ),
    "expansion over the cap": (
        "property p: always (" + "within 8 periods " * 5 + "close)",
        ("bad-value", 18, 10),
        "property `p` has 177145 terms once its bounded operators are written out; at most "
        "20000 are allowed",
        "split it into several properties, or lower the bounds of nested operators",
    ),
    "outside a property": (
        "event e = close until near within 2 periods",
        ("type", 18, 11),
        "`until` is allowed only in properties, not in an event",
        None,
    ),
    "unbounded eventually": (
        "property p: always (eventually close)",
        ("syntax", 18, 32),
        "unexpected `close`; expected `within`",
        "`eventually` and `until` look a bounded number of periods ahead: write "
        "`eventually within N periods Q` or `P until Q within N periods`",
    ),
    "unbounded until": (
        "property p: always (close until near)",
        ("syntax", 18, 37),
        "unexpected `)`; expected `or` or `within`",
        "`eventually` and `until` look a bounded number of periods ahead: write "
        "`eventually within N periods Q` or `P until Q within N periods`",
    ),
    "within inside `and`": (
        "property p: always (close and within 2 periods close)",
        ("syntax", 18, 31),
        "unexpected `within`; expected an expression",
        "`within` takes all that follows as its operand, so it may stand only where `implies` "
        "could; put it in parentheses here, e.g. `p and (within ...)`",
    ),
    "a new keyword as a name": (
        "event until = near",
        ("syntax", 18, 7),
        "unexpected `until`; expected a name",
        "`until` is a reserved word and cannot be used as a name",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bounded_operator_diagnostics(case: str) -> None:
    line, where, message, hint = BAD[case]
    fe = front_end_text(BASE + line + "\n", "t.rules")
    assert not fe.ok
    first = fe.diagnostics[0]
    assert first.span is not None
    assert (first.code, first.span.line, first.span.column) == where
    assert (first.message, first.hint, first.severity) == (message, hint, "error")


def test_within_one_period_does_not_cut_the_declaration() -> None:
    # after a syntax error each declaration is parsed alone: `period` here is not a declaration
    src = BASE + "property p: always close implies within 1 period close\nevent z = (near\n"
    diags = front_end_text(src, "t.rules").diagnostics
    assert [(d.code, d.span.line if d.span else 0) for d in diags] == [("syntax", 19)]
