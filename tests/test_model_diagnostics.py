"""Every static error of LANGUAGE.md §3: the code, the line, the column and the whole message.

Each case is an edit of the small valid ruleset ``BASE``; the test loops over the table.
"""

from __future__ import annotations

import pytest
from conftest import BASE

from rulec.diagnostics import render
from rulec.pipeline import front_end_text


def rep(old: str, new: str) -> str:
    assert old in BASE
    return BASE.replace(old, new, 1)


SOURCES = {
    "bad-value-region": rep("disc(radius r)", "disc(radius 1e400)"),
    "syntax-missing-expr": rep("param v = 10, r = 100", "param v = , r = 100"),
    "syntax-bad-char": rep("period 1.0", "period 1.0 $"),
    "syntax-keyword-as-name": BASE + "param range = 3\n",
    "syntax-no-header": BASE.replace("ruleset base\n", ""),
    "syntax-single-quote": BASE.replace("ruleset base", "ruleset base 'x'"),
    "undefined-name-event": rep("event close = near", "event close = nera"),
    "undefined-name-rule-mode": rep("rule Idle -> Go when close", "rule Idle -> Gone when close"),
    "undefined-name-function": rep("der y = 0", "der y = sinn(x)"),
    "undefined-name-agent-param": BASE + "agent Fast { vv = 20 }\n",
    "undefined-name-test-region": BASE + 'test "t" { mode Idle see nearr expect Go }\n',
    "undefined-name-table": BASE + "visibility table { from near sees far }\n",
    "duplicate-name": BASE + "region close = disc(radius 5)\n",
    "duplicate-name-period": BASE + "period 2.0\n",
    "type-region-number": rep("der y = 0", "der y = near * 2"),
    "type-number-condition": rep("event close = near", "event close = x + 1"),
    "type-mode-as-value": rep("event close = near", "event close = Idle"),
    "type-arity": rep("der y = 0", "der y = atan2(x)"),
    "not-constant": rep("region near = disc(radius r)", "region near = disc(radius x)"),
    "missing-dynamics": rep("  der y = 0\n", ""),
    "missing-dynamics-twice": rep("  der y = 0\n", "  der y = 0\n  der y = 1\n"),
    "unassigned-input": rep("mode Go { u = 1 }", "mode Go { }"),
    "initial-mode-none": rep("mode Idle initial", "mode Idle"),
    "initial-mode-two": rep("mode Go {", "mode Go initial {"),
    "input-domain": rep("mode Go { u = 1 }", "mode Go { u = 2 }"),
    "input-domain-agent": rep("input u in {0, 1}", "param one = 1\ninput u in {0, one}")
    + "agent B { one = 3 }\n",
    "cyclic-definition": rep("param v = 10, r = 100", "param v = r, r = 2 * v"),
    "missing-declaration": rep("accuracy 2.0\n", ""),
    "require-violated": BASE + "require r < v\n",
    "bad-value": rep("period 1.0", "period 1 / 0"),
    "next-outside-property": rep("event close = near", "event close = next(near)"),
    "syntax-keyword-before-a-declaration": BASE + "param range = 3\nevent e2 = near\n",
    "syntax-declaration-keyword-as-name": BASE + "event mode = near\n",
    "syntax-keyword-in-a-name-list": BASE + "state z, test\n",
    "syntax-c-and": rep("event close = near", "event close = near && x > 0"),
    "syntax-c-or": rep("event close = near", "event close = near || x > 0"),
    "syntax-c-not": rep("event close = near", "event close = !near"),
    "syntax-unknown-unit": rep("param v = 10, r = 100", "param v = 10 knots, r = 100"),
    "dimension-sum": rep("param v = 10, r = 100", "param v = 10, r = 5 NM + 3 s"),
    "syntax-integration-unknown": BASE + "integration  euler\n",
    "syntax-integration-number": BASE + "integration 4\n",
    "dimension-bearing": BASE + "region s = sector(range 0 .. r, bearing 0 .. 30 s)\n",
}

EXPECTED = {
    "bad-value-region": (
        "bad-value",
        12,
        27,
        "a bound of region `near` evaluates to inf: `1e400`",
        "a constant must be a finite number",
    ),
    "syntax-missing-expr": ("syntax", 2, 11, "unexpected `,`; expected an expression", None),
    "syntax-bad-char": ("syntax", 3, 12, "unexpected character `$`", None),
    "syntax-keyword-as-name": (
        "syntax",
        18,
        7,
        "unexpected `range`; expected a name",
        "`range` is a reserved word and cannot be used as a name",
    ),
    "syntax-no-header": ("syntax", 1, 1, "expected `ruleset NAME` at the start of the file", None),
    "syntax-single-quote": (
        "syntax",
        1,
        14,
        "unexpected character `'`",
        "strings are written in double quotes",
    ),
    "undefined-name-event": (
        "undefined-name",
        13,
        15,
        "undefined name `nera`",
        "did you mean `near`?",
    ),
    "undefined-name-rule-mode": (
        "undefined-name",
        16,
        14,
        "rule names unknown mode `Gone`",
        "did you mean `Go`?",
    ),
    "undefined-name-function": (
        "undefined-name",
        10,
        11,
        "unknown function `sinn`",
        "did you mean `sin`?",
    ),
    "undefined-name-agent-param": (
        "undefined-name",
        18,
        14,
        "agent `Fast` overrides unknown parameter `vv`",
        "did you mean `v`?",
    ),
    "undefined-name-test-region": (
        "undefined-name",
        18,
        26,
        "test sees unknown region `nearr`",
        "did you mean `near`?",
    ),
    "undefined-name-table": (
        "undefined-name",
        18,
        35,
        "the visibility table names unknown region `far`",
        None,
    ),
    "duplicate-name": (
        "duplicate-name",
        18,
        8,
        "`close` is already declared as an event",
        "the first declaration is at line 13; rename one of them",
    ),
    "duplicate-name-period": (
        "duplicate-name",
        18,
        1,
        "a second `period` declaration",
        "the first is at line 3; keep one",
    ),
    "type-region-number": (
        "type",
        10,
        11,
        "`near` is a region, but a `der` equation may read only parameters, states, lets and "
        "inputs",
        None,
    ),
    "type-number-condition": (
        "type",
        13,
        15,
        "expected a condition (boolean) in an event, found a number",
        "compare it, e.g. `x > 0`",
    ),
    "type-mode-as-value": (
        "type",
        13,
        15,
        "`Idle` is a mode, not a value; an event may read only parameters, states, lets, regions "
        "and events",
        None,
    ),
    "type-arity": ("type", 10, 11, "`atan2` takes 2 arguments, not 1", None),
    "not-constant": (
        "not-constant",
        12,
        27,
        "`x` is a state, but a constant expression may use only parameters and numbers",
        None,
    ),
    "missing-dynamics": (
        "missing-dynamics",
        5,
        10,
        "state `y` has no `der y = ...` equation in the `dynamics` block",
        None,
    ),
    "missing-dynamics-twice": (
        "missing-dynamics",
        11,
        7,
        "state `y` has a second `der` equation",
        "the first is at line 10; keep one",
    ),
    "unassigned-input": (
        "unassigned-input",
        15,
        6,
        "mode `Go` does not assign input `u`",
        "add `u = ...` to its block",
    ),
    "initial-mode-none": (
        "initial-mode",
        14,
        6,
        "no mode is marked `initial`",
        "write `mode Idle initial { ... }`",
    ),
    "initial-mode-two": (
        "initial-mode",
        15,
        6,
        "mode `Go` is a second initial mode (the first is `Idle`)",
        "exactly one mode is initial",
    ),
    "input-domain": (
        "input-domain",
        15,
        15,
        "mode `Go` sets `u` to `2`, outside its domain {0, 1}",
        None,
    ),
    "input-domain-agent": (
        "input-domain",
        16,
        15,
        "mode `Go` sets `u` to `1`, outside its domain {0, 3} for agent `B`",
        None,
    ),
    "cyclic-definition": (
        "cyclic-definition",
        2,
        7,
        "parameter `v` is defined in terms of itself: `v` → `r` → `v`",
        "break the cycle",
    ),
    "missing-declaration": (
        "missing-declaration",
        1,
        9,
        "the ruleset has no `accuracy`",
        "add e.g. `accuracy 1.0`",
    ),
    "require-violated": (
        "require-violated",
        18,
        1,
        "`require r < v` does not hold (r = 100, v = 10)",
        None,
    ),
    "bad-value": (
        "bad-value",
        3,
        8,
        "`period` evaluates to inf: `1 / 0`",
        "a constant must be a finite number",
    ),
    "next-outside-property": (
        "type",
        13,
        15,
        "`next` is allowed only in properties, not in an event",
        None,
    ),
    "syntax-keyword-before-a-declaration": (
        "syntax",
        18,
        7,
        "unexpected `range`; expected a name",
        "`range` is a reserved word and cannot be used as a name",
    ),
    "syntax-declaration-keyword-as-name": (
        "syntax",
        18,
        7,
        "unexpected `mode`; expected a name",
        "`mode` is a reserved word and cannot be used as a name",
    ),
    "syntax-keyword-in-a-name-list": (
        "syntax",
        18,
        10,
        "unexpected `test`; expected a name",
        "`test` is a reserved word and cannot be used as a name",
    ),
    "syntax-c-and": ("syntax", 13, 20, "unexpected `&&`", "write `and` instead of `&&`"),
    "syntax-c-or": ("syntax", 13, 20, "unexpected `||`", "write `or` instead of `||`"),
    "syntax-c-not": ("syntax", 13, 15, "unexpected `!`", "write `not` instead of `!`"),
    "syntax-unknown-unit": (
        "syntax",
        2,
        14,
        "unknown unit `knots`; did you mean `kt`?",
        "the units are `m`, `km`, `NM`, `ft`, `s`, `min`, `h`, `deg`, `rad`, `m/s`, `km/h`, `kt`, "
        "`ft/min`, `deg/s`, `rad/s`; for a product write `10 * knots`",
    ),
    "dimension-sum": (
        "dimension",
        2,
        19,
        "`5 NM + 3 s` adds a length to a time",
        "both sides of `+` need one dimension",
    ),
    "syntax-integration-unknown": (
        "syntax",
        18,
        14,
        "unknown integration `euler`; expected `controlled` or `reference`",
        "`controlled` predicts with fewer RK4 steps and an error estimate, `reference` with the "
        "RK4 of the simulated world (LANGUAGE.md §4, item 4)",
    ),
    "syntax-integration-number": ("syntax", 18, 13, "unexpected `4`; expected a name", None),
    "dimension-bearing": (
        "dimension",
        18,
        46,
        "a `bearing` bound is an angle, but `30 s` is a time",
        "write it in `deg` or `rad`",
    ),
}


def test_every_case_has_an_expectation() -> None:
    assert SOURCES.keys() == EXPECTED.keys()


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_static_error(case: str) -> None:
    code, line, column, message, hint = EXPECTED[case]
    fe = front_end_text(SOURCES[case], "t.rules")
    assert not fe.ok
    first = fe.diagnostics[0]
    assert (first.code, first.span.line, first.span.column) == (code, line, column)
    assert first.message == message
    assert first.hint == hint
    assert first.severity == "error"


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_rendering_shows_the_line_and_a_caret(case: str) -> None:
    fe = front_end_text(SOURCES[case], "t.rules")
    first = fe.diagnostics[0]
    text = render(first, fe.sources)
    header, source_line, caret = text.splitlines()[:3]
    assert (
        header
        == f"t.rules:{first.span.line}:{first.span.column}: error[{first.code}]: {first.message}"
    )
    assert source_line.endswith(SOURCES[case].splitlines()[first.span.line - 1])
    gutter = source_line.index("| ") + 2
    assert caret.index("^") - gutter == first.span.column - 1


def test_all_errors_of_a_file_in_one_run() -> None:
    src = rep("event close = near", "event close = nera") + "region close2 = disc(radius x)\n"
    src = src.replace("rule Idle -> Go when close", "rule Idle -> Gone when close")
    codes = [d.code for d in front_end_text(src, "t.rules").diagnostics]
    assert codes.count("undefined-name") == 2
    assert "not-constant" in codes


def test_several_syntax_errors_are_all_reported() -> None:
    src = BASE + "param a = 1 +\nevent e = (near\nmode M { u = }\n"
    diags = front_end_text(src, "t.rules").diagnostics
    assert [(d.code, d.span.line) for d in diags] == [
        ("syntax", 19),
        ("syntax", 20),
        ("syntax", 20),
    ]


def test_only_one_error_for_each_mistake() -> None:
    for case in ("syntax-keyword-before-a-declaration", "syntax-declaration-keyword-as-name"):
        assert len(front_end_text(SOURCES[case], "t.rules").diagnostics) == 1, case


def test_a_bearing_converted_back_from_radians_is_accepted() -> None:
    src = BASE + "param w = 30 deg\nregion s = sector(range 0 .. r, bearing 0 .. w * 180 / pi)\n"
    assert front_end_text(src, "t.rules").ok


def test_an_error_of_every_agent_type_is_reported_once() -> None:
    src = rep("mode Go { u = 1 }", "mode Go { u = 2 }") + "agent B { v = 20 }\nagent C { r = 5 }\n"
    diags = front_end_text(src, "t.rules").diagnostics
    assert [(d.code, d.message, d.details) for d in diags] == [
        ("input-domain", "mode `Go` sets `u` to `2`, outside its domain {0, 1}", ())
    ]


def test_an_error_of_some_agent_types_names_them() -> None:
    src = rep("input u in {0, 1}", "param one = 1\ninput u in {0, one}")
    src += "agent B { one = 3 }\nagent C { v = 3 }\nagent D { one = 4 }\n"
    diags = front_end_text(src, "t.rules").diagnostics
    assert [(d.message, d.details) for d in diags] == [
        (
            "mode `Go` sets `u` to `1`, outside its domain {0, 3} for agent `B`",
            ("also for agent `D`: mode `Go` sets `u` to `1`, outside its domain {0, 4}",),
        )
    ]


def test_an_error_whose_values_differ_by_agent_type_is_reported_once() -> None:
    src = rep("param v = 10, r = 100", "param v = 10, r = 100, k = 2")
    src = src.replace("mode Go { u = 1 }", "mode Go { u = k }") + "agent B { k = 3 }\n"
    diags = front_end_text(src, "t.rules").diagnostics
    assert [(d.message, d.details) for d in diags] == [
        (
            "mode `Go` sets `u` to `k` = 2, outside its domain {0, 1} for agent `default`",
            ("also for agent `B`: mode `Go` sets `u` to `k` = 3, outside its domain {0, 1}",),
        )
    ]
