"""Fuzzing of the public pipeline: mutated and generated rulesets, mutated scenarios.

Run: ``python bench/fuzz.py [--inputs N] [--seed S] [--start I | --only I ...] [--timeout SECONDS]
[--save DIR] [--no-pictures] [-v]``; exit status 1 if some input ended in an internal error or a
hang.

Every input goes through what a user would run, in this process:

- a ruleset: ``front_end`` (parse, analyse), the diagnostics rendered as ``rulec check`` and
  ``rulec dump`` print them, the DOT graph, the Z3 checks (``check_model`` with short per-query
  timeouts and a time limit of a third of the per-input limit), the report as text and as strict
  JSON. If it has no error (but perhaps a violated property), the checker's conflict and dead-rule
  findings are replayed against the reference interpreter in random situations; the monitor package
  is compiled and imported (``rulec.load_monitor``), its ``test`` blocks run, and its scalar layer
  (``events``, ``step``, ``successors``, ``simulate``) called on random arguments, known and
  unknown, each answer compared with the reference interpreter (``rulec.model.evaluate``; the
  brute-force ``rulec.model.reference.successors``);
- a scenario: ``rulec simulate`` (``rulec.cli.main``) for a few periods into a temporary folder;
  ``verdicts.json`` and ``log.jsonl`` must be strict JSON.

Inputs, in turn two mutated rulesets, a generated one and a scenario: token-level
mutations of the shipped rulesets and those of the tests (tokens deleted, duplicated, swapped,
names exchanged, numbers replaced by edge values such as ``1e999``, ``-0``, ``1e-320`` or a
400-digit integer, stray characters and bytes, nesting and expressions thousands deep, lines
repeated thousands of times); rulesets generated from the grammar (random parameters, states,
inputs, lets, regions, events, modes, rules, visibility, agent types, tests and properties, all
well-formed, with random expressions); the shipped scenarios with mutated values (types,
magnitudes, missing and unknown keys, another ruleset), and scenarios written for generated
rulesets with a sensor, sometimes mutated.

An input ends in one of four ways:

- *diagnostic*: rulec refused it with its own diagnostics (a report with errors, a CLI error
  message and a non-zero exit status);
- *clean*: it went through every stage;
- *internal error*: an exception that is not rulec's diagnostic path (a ``RulecError`` that escapes
  a stage which should return it is one), a non-finite number in a JSON output, or answers that
  contradict each other or the reference interpreter;
- *hang*: it took longer than the per-input limit (``--timeout``, 30 s), enforced in the main
  thread with ``signal.setitimer``; time spent inside Z3, which cannot be interrupted, counts when
  it returns.

Python warnings (numpy's floating-point ones, say) are recorded and counted apart. Input ``i`` of
seed ``s`` depends on ``(s, i)`` only, so ``--only i`` replays one input. The summary line gives
the inputs, clean diagnostics, clean runs, internal errors, hangs and the slowest input;
``--save DIR`` writes each failing input (with the rulesets of a scenario) to ``DIR/i/``.
``--no-pictures`` draws the report's figures without rendering them to PNG (the test suite's run).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import random
import re
import shutil
import signal
import sys
import tempfile
import time
import tomllib
import traceback
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, ClassVar

ROOT = Path(__file__).resolve().parent.parent

# ---------------------------------------------------------------------------------------------
# Inputs


@dataclass(frozen=True)
class Case:
    """One input: its files (name → bytes) and which of them to run."""

    index: int
    kind: str  # "mutated", "generated" or "scenario"
    origin: str  # what it was made from, and how
    files: dict[str, bytes]
    entry: str


def corpus_rules() -> list[Path]:
    """The rulesets mutations start from."""
    return sorted((ROOT / "rulesets").glob("*.rules")) + sorted(
        (ROOT / "tests" / "data").rglob("*.rules")
    )


def corpus_scenarios() -> list[Path]:
    return sorted((ROOT / "scenarios").glob("*.toml"))


EDGE_NUMBERS = [
    "0",
    "-0",
    "0.0",
    "1e308",
    "-1e308",
    "1e-320",
    "1e999",
    "-1e999",
    "1e308 * 10",
    "1e308 + 1e308",
    "(0 - 1e999) + 1e999",
    "nan",
    "inf",
    "NaN",
    "9" * 400,
    "4294967296",
    "9007199254740993",
    "-1",
    "-7",
    "0.5",
    "1e-9",
    "2 ^ 1024",
    "(-8) ^ 0.5",
    "(-1e200) ^ 3",
    "1 / 0",
    "0 / 0",
    "sqrt(-1)",
    "360",
    "720",
    "-90",
]

STRAY = ["(", ")", "{", "}", ",", "..", "->", "=", "==", "*", "^", "-", "not", "and", "if", "else",
         "in", "next", "deg", "true", "range", "bearing", "radius", "ahead", "left", "initial",
         "mode", "rule", "region", "event", "param", "state", "input", "let", "period", "accuracy",
         "visibility", "sensor", "fov", "table", "from", "sees", "agent", "test", "expect",
         "property", "always", "implies", "within", "periods", "until", "eventually", "@", "&&",
         "||", "!", ";", "\"", "#", "\t", "\u00e9",
         "\u202e", "\x1b[31m", "\x00", "\ufeff", "1.", ".5", "1e", "0x10", "NM", "kt", "m/s",
         "knots", "5 NM NM", "1e400 NM"]  # fmt: skip

_TOKEN = re.compile(
    r"""(?P<ws>\s+)|(?P<comment>\#[^\n]*)|(?P<string>"(?:[^"\\\n]|\\.)*")
    |(?P<number>\d+(?:\.\d+)?(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_]\w*)
    |(?P<op>\.\.|->|<=|>=|==|!=|.)""",
    re.VERBOSE | re.DOTALL,
)


def tokens(text: str) -> list[tuple[str, str]]:
    """``text`` as (kind, text) pairs whose concatenation is ``text``."""
    return [(m.lastgroup or "op", m.group()) for m in _TOKEN.finditer(text)]


def mutate_rules(text: str, rng: random.Random) -> tuple[str, list[str]]:
    """1 to 4 token-level mutations of a ruleset; the text and what was done.

    Half of the time only numbers change, so that the text still parses and the later stages run.
    """
    toks = tokens(text)
    done: list[str] = []
    numbers_only = rng.random() < 0.5
    for _ in range(rng.choice([1, 1, 1, 2, 2, 3, 4])):
        solid = [i for i, (k, _) in enumerate(toks) if k not in ("ws", "comment")]
        if not solid:
            break
        op = "number" if numbers_only else rng.choice(
            ["delete", "duplicate", "swap", "number", "number", "number", "name", "insert",
             "line", "line", "bytes", "big"]
        )  # fmt: skip
        i = rng.choice(solid)
        if op == "delete":
            done.append(f"delete {toks[i][1]!r}")
            toks[i] = ("ws", " ")
        elif op == "duplicate":
            done.append(f"duplicate {toks[i][1]!r}")
            toks.insert(i, ("ws", " "))
            toks.insert(i, toks[i + 1])
        elif op == "swap":
            j = rng.choice(solid)
            done.append(f"swap {toks[i][1]!r} and {toks[j][1]!r}")
            toks[i], toks[j] = toks[j], toks[i]
        elif op == "number":
            numbers = [k for k in solid if toks[k][0] == "number"] or solid
            k = rng.choice(numbers)
            new = rng.choice(EDGE_NUMBERS)
            if numbers_only and rng.random() < 0.5 and toks[k][0] == "number":
                old = float(toks[k][1])
                new = f"{rng.choice([0.0, old / 2, old * 2, old + 1, old * 10, -old]):g}"
            done.append(f"{toks[k][1]!r} -> {new!r}")
            toks[k] = ("op", new)
        elif op == "name":
            names = [k for k in solid if toks[k][0] == "name"]
            if not names:
                continue
            k, j = rng.choice(names), rng.choice(names)
            done.append(f"name {toks[k][1]!r} -> {toks[j][1]!r}")
            toks[k] = toks[j]
        elif op == "insert":
            new = rng.choice(STRAY)
            done.append(f"insert {new!r}")
            toks.insert(i, ("op", f" {new} "))
        elif op == "line":
            text = "".join(t for _, t in toks)
            lines = text.split("\n")
            a = rng.randrange(len(lines))
            if rng.random() < 0.5:
                done.append(f"delete line {a + 1}")
                del lines[a]
            else:
                done.append(f"duplicate line {a + 1}")
                lines.insert(a, lines[a])
            toks = tokens("\n".join(lines))
        elif op == "big":  # deep nesting, long expressions, long files: limits and speed
            n = rng.choice([50, 199, 201, 1000, 3000])
            new = rng.choice(
                ["(" * n + "1" + ")" * n, "not " * n + "true", "-" * n + "1", " + ".join(["x"] * n),
                 " and ".join(["true"] * n), "sqrt(" * n + "2" + ")" * n, "1" * n, "1 ^ " * n + "2"]
            )  # fmt: skip
            if rng.random() < 0.3:
                lines = "".join(t for _, t in toks).split("\n")
                a = rng.randrange(len(lines))
                done.append(f"line {a + 1} repeated {n} times")
                toks = tokens("\n".join(lines[:a] + [lines[a]] * n + lines[a:]))
                continue
            done.append(f"{toks[i][1]!r} -> {new[:20]!r}... ({len(new)} characters)")
            toks[i] = ("op", new)
        else:
            new = rng.choice(["\x00", "\r", "\x0c", "\u2028", "\u00a0", "\ud800", "\U0001f600"])
            done.append(f"insert {new!r}")
            toks.insert(i, ("op", new))
    return "".join(t for _, t in toks), done


class Generator:
    """Well-formed random rulesets, declaration by declaration from the grammar."""

    FUNCS: ClassVar[list[tuple[str, int]]] = [
        ("sin", 1), ("cos", 1), ("tan", 1), ("atan2", 2), ("sqrt", 1), ("abs", 1), ("min", 2),
        ("max", 3), ("clip", 3), ("hypot", 2), ("floor", 1), ("round", 1), ("wrap", 1),
    ]  # fmt: skip

    def __init__(self, rng: random.Random, name: str) -> None:
        self.rng = rng
        self.name = name

    def number(self) -> str:
        r = self.rng
        if r.random() < 0.03:
            return r.choice(EDGE_NUMBERS)
        value = r.choice([0, 1, 2, 5, 10, 30, 90, 100, 150, 300, 1000, r.uniform(0, 500)])
        text = f"{value:g}" if isinstance(value, float) else str(value)
        unit = r.random()
        if unit < 0.07:
            return text + " deg"
        if unit < 0.1:  # other units, which may well make a sum of two dimensions
            return text + " " + r.choice(["NM", "ft", "kt", "s", "m/s", "deg/s", "km", "min"])
        return text

    def numeric(self, names: Sequence[str], depth: int = 0) -> str:
        r = self.rng
        if depth > 2 or r.random() < 0.35:
            return r.choice(names) if names and r.random() < 0.6 else self.number()
        pick = r.random()
        if pick < 0.45:
            op = r.choice(["+", "-", "*", "/", "^", "+", "*"])
            return f"({self.numeric(names, depth + 1)} {op} {self.numeric(names, depth + 1)})"
        if pick < 0.55:
            return f"-{self.numeric(names, depth + 1)}"
        if pick < 0.8:
            fn, arity = r.choice(self.FUNCS)
            args = ", ".join(self.numeric(names, depth + 1) for _ in range(arity))
            return f"{fn}({args})"
        return (
            f"({self.numeric(names, depth + 1)} if {self.boolean(names, [], depth + 1)} "
            f"else {self.numeric(names, depth + 1)})"
        )

    def boolean(self, names: Sequence[str], atoms: Sequence[str], depth: int = 0) -> str:
        r = self.rng
        if depth > 2 or r.random() < 0.3:
            if atoms and r.random() < 0.6:
                return r.choice(atoms)
            op = r.choice(["<", "<=", ">", ">=", "==", "!="])
            return f"{self.numeric(names, depth + 1)} {op} {self.numeric(names, depth + 1)}"
        pick = r.random()
        if pick < 0.35:
            a, b = self.boolean(names, atoms, depth + 1), self.boolean(names, atoms, depth + 1)
            return f"({a} {r.choice(['and', 'or', 'implies'])} {b})"
        if pick < 0.5:
            return f"not {self.boolean(names, atoms, depth + 1)}"
        if pick < 0.55:
            return r.choice(["true", "false"])
        return self.boolean(names, atoms, depth + 1)

    def shape(self, params: Sequence[str]) -> str:
        r = self.rng

        def bound() -> str:
            return self.numeric(params, 2) if r.random() < 0.3 else str(r.choice([0, 50, 100]))

        kind = r.choice(["sector", "sector", "disc", "box"])
        if kind == "sector":
            lo = r.choice([0, 0, 50, 100, 200])
            hi = lo + r.choice([50, 100, 300])
            b0 = r.choice([0, 45, 90, 180, 270, 300])
            b1 = b0 + r.choice([30, 90, 180, 360])
            if r.random() < 0.2:
                return f"sector(range {bound()} .. {bound()}, bearing {bound()} .. {bound()})"
            return f"sector(range {lo} .. {hi}, bearing {b0} .. {b1})"
        if kind == "disc":
            return f"disc(radius {r.choice([10, 100, 250]) if r.random() < 0.8 else bound()})"
        a0 = r.choice([-100, 0, 20])
        l0 = r.choice([-50, -10, 0])
        return (
            f"box(ahead {a0} .. {a0 + r.choice([10, 100])}, left {l0} .. "
            f"{l0 + r.choice([20, 60, 100])})"
        )

    def ruleset(self, visible: bool = False) -> str:
        """A ruleset; with ``visible``, always with a sensor (so that it can be simulated)."""
        r = self.rng
        lines = [f'ruleset {self.name} "generated"']
        params = [f"p{i}" for i in range(r.randint(1, 4))]
        lines.append("param " + ", ".join(f"{p} = {self.number()}" for p in params))
        if r.random() < 0.3:
            lines.append(f"require {self.boolean(params, [], 1)}")
        lines.append(f"period {r.choice(['1.0', '0.5', '2', self.number()])}")
        lines.append(f"accuracy {r.choice(['5.0', '1', '0.3', self.number()])}")
        states = ["x", "y"] + (["z"] if r.random() < 0.4 else [])
        lines.append("state " + ", ".join(states))
        domain = sorted({r.choice([0, 1, 2, 5, 10]) for _ in range(r.randint(1, 3))})
        lines.append("input u in {" + ", ".join(map(str, domain)) + "}")
        inputs = ["u"]
        if r.random() < 0.3:
            lines.append("input w")
            inputs.append("w")
        lets: list[str] = []
        for i in range(r.randint(0, 2)):
            lines.append(f"let l{i} = {self.numeric(params + states + lets)}")
            lets.append(f"l{i}")
        heading = "0" if r.random() < 0.5 else self.numeric(params + inputs, 1)
        lines.append(f"pose x, y heading {heading}")
        ders = [
            f"der {s} = {self.numeric(params + states + inputs + lets)}"
            if r.random() < 0.6
            else f"der {s} = {r.choice(params)} * {r.choice(inputs)}"
            for s in states
        ]
        lines.append("dynamics { " + "  ".join(ders) + " }")
        regions = [f"R{i}" for i in range(r.randint(0, 5))]
        lines += [f"region {g} = {self.shape(params)}" for g in regions]
        events: list[str] = []
        for i in range(r.randint(0, 4)):
            lines.append(f"event e{i} = {self.boolean(params + states + lets, regions + events)}")
            events.append(f"e{i}")
        modes = [f"M{i}" for i in range(r.randint(1, 5))]
        for i, m in enumerate(modes):
            body = [f"u = {r.choice(domain)}"]
            if r.random() < 0.2:
                body = [f"u = {r.choice(domain)} if {self.boolean(params + states, [])} else "
                        f"{r.choice(domain)}"]  # fmt: skip
            if "w" in inputs:
                body.append(f"w = {self.numeric(params + states + lets, 1)}")
            lines.append(f"mode {m}{' initial' if i == 0 else ''} {{ {'  '.join(body)} }}")
        atoms = regions + events
        earlier: dict[str, list[str]] = {}
        for _ in range(r.randint(0, 2 * len(modes) + 1)):
            src = "*" if r.random() < 0.05 else r.choice(modes)
            guard = self.boolean(params + states + lets, atoms)
            before = earlier.setdefault(src, [])
            if before and r.random() < 0.8:  # as a careful author writes them: no conflict
                guard = f"({guard}) and not ({' or '.join(before)})"
            before.append(f"({guard})")
            lines.append(f"rule {src} -> {r.choice(modes)} when {guard}")
        vis = 0.0 if visible else r.random()
        if vis < 0.45:
            fov = f" fov {r.choice(['90 deg', '120 deg', '360 deg', self.number()])}"
            lines.append(f"visibility {{ sensor range {r.choice(['500', '200', self.number()])}"
                         f"{fov if r.random() < 0.5 else ''} }}")  # fmt: skip
        elif vis < 0.75 and regions:
            rows = [
                f"from {g} sees {', '.join(r.sample(regions, r.randint(1, len(regions))))}"
                for g in r.sample(regions, r.randint(1, len(regions)))
            ]
            lines.append("visibility table { " + "  ".join(rows) + " }")
        for i in range(r.randint(0, 2)):
            lines.append(f"agent T{i} {{ {r.choice(params)} = {self.number()} }}")
        for i in range(r.randint(0, 2)):
            see = (
                f" see {', '.join(r.sample(regions, r.randint(1, len(regions))))}"
                if regions
                else ""
            )
            state = f" state x = {self.number()}"
            lines.append(
                f'test "t{i}" {{ mode {r.choice(modes)}{see}'
                f"{state if r.random() < 0.5 else ''} expect {r.choice(modes)} }}"
            )
        for i in range(r.randint(0, 2)):
            prop = self.boolean([], atoms + [f"in {m}" for m in modes])
            other = self.boolean([], [*atoms, f"in {r.choice(modes)}"])
            n = r.choice([0, 1, 2, 3, 5, 50, 51])
            pick = r.random()
            if pick < 0.25:
                prop = f"({prop} implies next({other}))"
            elif pick < 0.45:  # bounded response
                prop = f"({prop} implies {r.choice(['', 'eventually '])}within {n} periods {other})"
            elif pick < 0.6:
                prop = f"(({prop}) until ({other}) within {n} {r.choice(['periods', 'period'])})"
            lines.append(f"property q{i}: always {prop}")
        return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return (
            "{" + ", ".join(f"{_toml_string(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
        )
    raise TypeError(type(value))


def to_toml(data: dict[str, Any]) -> str:
    """A TOML document of ``data``: every key at the top level, inline tables and arrays."""
    return "".join(f"{_toml_string(k)} = {_toml_value(v)}\n" for k, v in data.items())


def _toml_string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for c in text:
        if c in '"\\':
            out.append("\\" + c)
        elif ord(c) < 32 or c == "\x7f":
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _paths(data: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Every key path inside nested tables and arrays."""
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        yield (*prefix, k)
        if isinstance(v, dict | list):
            yield from _paths(v, (*prefix, k))


def _strange(rng: random.Random) -> Any:
    return rng.choice(
        [0, -0.0, -1, 1e308, -1e308, 1e-320, math.inf, -math.inf, math.nan, 2**70, -(2**63),
         True, "", "A1", "x", "Cruise", "\x1b[2J", [], [1, 2], {}, {"kind": "stuck"},
         [["A1", "A2"]], {"x": 1.0}, 0.5, 3, 1e-9]
    )  # fmt: skip


def mutate_scenario(
    data: dict[str, Any], rng: random.Random, rulesets: Sequence[str]
) -> tuple[dict[str, Any], list[str]]:
    """1 to 3 mutations of a scenario's values; a short horizon first."""
    done: list[str] = []
    for _ in range(rng.choice([1, 1, 2, 3])):
        paths = list(_paths(data))
        if not paths:
            break
        path = rng.choice(paths)
        parent: Any = data
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        op = rng.random()
        if path == ("duration",):  # a legitimately long run is no hang: only wrong values
            new = rng.choice([0, -1.0, math.nan, math.inf, 1e308, "60", True, 1e-320, [], 1.5])
            parent[key] = new
            done.append(f"duration = {new!r}")
        elif path == ("ruleset",) and op < 0.5:
            new = rng.choice([*rulesets, "", ".", "missing.rules", "/dev/null", "r.toml", 3])
            parent[key] = new
            done.append(f"ruleset = {new!r}")
        elif op < 0.25 and isinstance(parent, dict):
            del parent[key]
            done.append(f"delete {'.'.join(map(str, path))}")
        elif op < 0.35 and isinstance(parent, dict):
            new_key = rng.choice(
                ["extra", "Name", "nosie", "from", "kind", "psi_deg", "mode", "period", "accuracy"]
            )
            parent[new_key] = _strange(rng)
            done.append(f"add {'.'.join(map(str, path[:-1]))}.{new_key}")
        elif op < 0.45 and isinstance(parent, list):
            parent.append(parent[key])
            done.append(f"duplicate {'.'.join(map(str, path))}")
        else:
            new = _strange(rng)
            parent[key] = new
            done.append(f"{'.'.join(map(str, path))} = {new!r}")
    return data, done


def make_case(seed: int, index: int) -> Case:
    """Input ``index`` of run ``seed``: by ``index % 4``, mutated, mutated, generated, scenario."""
    rng = random.Random(f"{seed}:{index}")
    kind = ("mutated", "mutated", "generated", "scenario")[index % 4]
    if kind == "mutated":
        src = rng.choice(corpus_rules())
        text, done = mutate_rules(src.read_text(encoding="utf-8"), rng)
        origin = f"{src.relative_to(ROOT)}: {'; '.join(done)}"
        return Case(index, kind, origin, {"input.rules": _encode(text)}, "input.rules")
    if kind == "generated":
        text = Generator(rng, f"g{index}").ruleset()
        if rng.random() < 0.3:
            text, done = mutate_rules(text, rng)
            return Case(index, kind, "grammar; " + "; ".join(done), {"input.rules": _encode(text)},
                        "input.rules")  # fmt: skip
        return Case(index, kind, "grammar", {"input.rules": text.encode()}, "input.rules")
    if rng.random() < 0.3:
        return generated_scenario(index, rng)
    src = rng.choice(corpus_scenarios())
    data = tomllib.loads(src.read_text(encoding="utf-8"))
    ruleset = (src.parent / data["ruleset"]).resolve()
    files = {"ruleset.rules": ruleset.read_bytes()}
    data["ruleset"] = "ruleset.rules"
    data["duration"] = rng.choice([1.0, 2.0, 3.0])
    if rng.random() < 0.15:  # a generated ruleset, sometimes with a visibility
        files["other.rules"] = Generator(rng, f"g{index}").ruleset().encode()
    if rng.random() < 0.15:
        text, done = mutate_rules(ruleset.read_text(encoding="utf-8"), rng)
        files["mutated.rules"] = _encode(text)
    others = ["ruleset.rules", *sorted(set(files) - {"ruleset.rules"})]
    data, done = mutate_scenario(data, rng, others)
    text = to_toml(data)
    if rng.random() < 0.1:  # the text itself, to reach the TOML errors
        text, more = mutate_rules(text, rng)
        done += more
    files["input.toml"] = _encode(text)
    return Case(index, kind, f"{src.relative_to(ROOT)}: {'; '.join(done)}", files, "input.toml")


def generated_scenario(index: int, rng: random.Random) -> Case:
    """A scenario written for a generated ruleset that passes the front end, sometimes mutated."""
    from rulec.model.evaluate import Env, evaluate
    from rulec.pipeline import front_end_text

    for _ in range(30):
        text = Generator(rng, f"g{index}").ruleset(visible=True)
        fe = front_end_text(text)
        if fe.ok and fe.model is not None:
            break
    model = fe.model
    period = float(evaluate(model.period, Env(model.values()))) if model is not None else 1.0
    types = list(model.agents) if model is not None else ["default"]
    params = [p for p in model.params] if model is not None else []
    modes = list(model.modes) if model is not None else ["M0"]
    agents = []
    for i in range(rng.randint(1, 4)):
        agent: dict[str, Any] = {
            "name": f"A{i}",
            "state": {"x": rng.uniform(-300, 300), "y": rng.uniform(-300, 300)},
        }
        if rng.random() < 0.3:
            agent["type"] = rng.choice(types)
        if params and rng.random() < 0.3:
            agent["params"] = {rng.choice(params): rng.choice([0.0, 1.0, 50.0, 200.0])}
        if rng.random() < 0.4:
            kind = rng.choice(["stuck", "force", "swap", "delay", "bias"])
            agent["behavior"] = {
                "kind": kind,
                "mode": rng.choice(modes),
                "instead": rng.choice(modes),
                "from": 0.0,
                "periods": 1,
                "heading_deg": 20.0,
            }
            keep = {
                "stuck": ("mode", "from"),
                "force": ("mode", "from"),
                "swap": ("mode", "instead"),
                "delay": ("periods",),
                "bias": ("heading_deg", "from"),
            }[kind]
            agent["behavior"] = {
                k: v for k, v in agent["behavior"].items() if k == "kind" or k in keep
            }
        agents.append(agent)
    data: dict[str, Any] = {
        "ruleset": "ruleset.rules",
        "duration": period * rng.choice([1, 2, 3]),
        "seed": rng.randint(0, 99),
        "substeps": rng.choice([1, 4, 20]),
        "sensing": {"noise": rng.choice([0.0, 0.0, 0.01, 0.1])},
        "communication": {"range": rng.choice([100.0, 1e4])},
        "agent": agents,
    }
    done = ["a scenario for a generated ruleset"]
    if rng.random() < 0.4:
        data, more = mutate_scenario(data, rng, ["ruleset.rules"])
        done += more
    files = {"ruleset.rules": text.encode(), "input.toml": to_toml(data).encode()}
    return Case(index, "scenario", "; ".join(done), files, "input.toml")


def _encode(text: str) -> bytes:
    return (
        text.encode("utf-8", "surrogateescape")
        if "\ud800" not in text
        else text.encode("utf-8", "surrogatepass")
    )


# ---------------------------------------------------------------------------------------------
# Running one input


class Hang(BaseException):
    """The per-input time limit ran out (a BaseException, so that no ``except Exception`` in the
    code under test swallows it)."""


class Internal(Exception):
    """A contradiction found by the harness itself (not raised by rulec)."""


@dataclass
class Outcome:
    case: Case
    status: str  # "diagnostic", "clean", "internal", "hang"
    seconds: float
    detail: str = ""
    warnings: list[str] = field(default_factory=list)


def _last_frame(err: BaseException) -> str:
    tb = traceback.extract_tb(err.__traceback__)
    where = f"{Path(tb[-1].filename).name}:{tb[-1].lineno} in {tb[-1].name}" if tb else "?"
    if tb:
        for frame in reversed(tb):
            if "/rulec/" in frame.filename or "rulec_monitor" in frame.filename:
                rel = frame.filename.split("/rulec/")[-1]
                where += f" (rulec/{rel}:{frame.lineno} in {frame.name})"
                break
    return f"{type(err).__name__}: {str(err)[:300]} at {where}"


def _strict_json(payload: Any, what: str) -> None:
    try:
        json.dumps(payload, allow_nan=False)
    except ValueError as err:
        raise Internal(f"{what}: a non-finite number in the JSON output ({err})") from None


def run_rules(path: Path, rng: random.Random, query_ms: int, budget: float) -> str:
    """A ruleset through every stage a user runs, the check within ``budget`` seconds (its own
    time limit, which ends in solver-unknown findings); "diagnostic" or "clean"."""
    from rulec.api import CheckReport
    from rulec.automaton import write_graph
    from rulec.checker import check_model
    from rulec.checker.context import CheckOptions
    from rulec.diagnostics import RulecError, render_all
    from rulec.dump import dump_ast, dump_model
    from rulec.pipeline import front_end

    fe = front_end(path)
    render_all(fe.diagnostics, fe.sources)  # what `rulec dump` and `rulec test` print
    if fe.tree is not None:
        dump_ast(fe.tree)
    diagnostics = list(fe.diagnostics)
    if fe.ok and fe.model is not None:
        dump_model(fe.model)
        write_graph(fe.model, path.with_suffix(".dot"))  # `rulec graph FILE -o FILE.dot`
        options = CheckOptions(
            timeout_ms=query_ms, induction_depth=4, bmc_depth=6, time_limit=budget
        )
        diagnostics += check_model(fe.model, options)
    name = fe.tree.name.name if fe.tree is not None else None
    report = CheckReport(fe.file, name, tuple(diagnostics), fe.sources)
    report.to_text()
    _strict_json(report.to_json(), "rulec check --format json")
    errors = {d.code for d in diagnostics if d.severity == "error"}
    if fe.model is None or errors - {"property-violated"}:
        return "diagnostic"  # a property is about the rules, not about what the monitor computes
    if not any(d.code == "solver-unknown" for d in diagnostics):
        replay_findings(fe.model, diagnostics, rng)
    try:
        exercise_monitor(path, fe.model, rng)
    except RulecError:
        raise Internal("the checker found no error, but the monitor does not compile") from None
    return "diagnostic" if errors else "clean"


def exercise_monitor(path: Path, model: Any, rng: random.Random) -> None:
    """Compile and import the monitor, run its tests, ask its scalar layer random questions.

    Each answer is compared with the reference interpreter (``rulec.model.evaluate`` and, for
    ``successors``, the brute force of ``rulec.model.reference``) on the same arguments.
    """
    import numpy as np

    import rulec
    from rulec.model import evaluate as ev
    from rulec.model import reference
    from rulec.testing.runner import run_tests

    m = rulec.load_monitor(path)
    try:
        for outcome in run_tests(path):
            outcome.report()
        modes, regions = list(m.MODES), list(m.REGIONS)
        states = list(model.state_names)
        agents = list(model.agents)
        values = [0.0, -0.0, 1.0, -1.0, 10.0, 150.0, 1e3, 1e6, 1e300, -1e300, 5e-324, 0.1]
        for _ in range(4):
            agent = rng.choice(agents)
            sub = {g: rng.random() < 0.4 for g in regions}
            q = {s: rng.choice([*values, rng.uniform(-1e3, 1e3)]) for s in states}
            mode = rng.choice(modes)
            call = f"({mode!r}, {sub}, {q}, agent={agent!r})"
            events = m.events(sub, q, agent)
            if events != ev.events(model, sub, q, agent):
                raise Internal(f"events{call} = {events}, the reference interpreter says "
                               f"{ev.events(model, sub, q, agent)}")  # fmt: skip
            nxt, truth = m.step(mode, sub, q, agent), ev.step(model, mode, sub, q, agent)
            if nxt != truth:
                raise Internal(f"step{call} = {nxt!r}, the reference interpreter says {truth!r}")
            known = m.successors(mode, sub, q, agent)
            if known != {nxt}:
                raise Internal(f"step{call} = {nxt!r} but successors = {sorted(known)}")
            partial = {g: (None if rng.random() < 0.4 else v) for g, v in sub.items()}
            unknown_q = {s: (None if rng.random() < 0.4 else v) for s, v in q.items()}
            chosen = rng.sample(modes, rng.randint(1, len(modes)))
            wide = m.successors(chosen, partial, unknown_q, agent)
            if _cheap(model, chosen, partial):
                brute = reference.successors(model, chosen, partial, unknown_q, agent)
                if wide != brute:
                    raise Internal(
                        f"successors({chosen}, {partial}, {unknown_q}, agent={agent!r}) = "
                        f"{sorted(wide)}, the brute force says {sorted(brute)}"
                    )
            samples = np.asarray(m.simulate(mode, q, agent, substeps=4))
            if samples.shape != (5, len(states)):
                raise Internal(f"simulate{call} gave an array of shape {samples.shape}")
            ref = ev.simulate(model, mode, q, agent, substeps=4)
            expected = np.array([[row[s] for s in states] for row in ref], dtype=float)
            if not np.allclose(samples, expected, rtol=1e-9, atol=1e-9, equal_nan=True):
                raise Internal(
                    f"simulate{call} ends at {samples[-1].tolist()}, the reference interpreter "
                    f"at {expected[-1].tolist()}"
                )
    finally:
        for key in [k for k in sys.modules if k.startswith(m.__name__)]:
            del sys.modules[key]


def replay_findings(model: Any, diagnostics: Sequence[Any], rng: random.Random) -> None:
    """What Z3 proved, against the reference interpreter in random situations that can occur.

    The sub-events come from random points placed in the regions' frame (so they respect the
    geometry), the states are moderate. With no ``conflict`` found, no two rules to different
    modes may be enabled together; a rule found dead (with one agent type) may never be enabled.
    """
    from rulec.model import evaluate as ev
    from rulec.model import reference

    dead = (
        {d.span for d in diagnostics if d.code == "dead-rule"} if len(model.agents) == 1 else set()
    )
    for _ in range(20):
        agent = rng.choice(list(model.agents))
        scale = rng.choice([10.0, 100.0, 1000.0])
        points = [(rng.uniform(-scale, scale), rng.uniform(-scale, scale)) for _ in range(3)]
        try:
            sub = reference.subevents(model, (0.0, 0.0, 0.0), points[: rng.randint(0, 3)], agent)
        except ArithmeticError:  # the oracle's squares overflow Python floats (r = 1e308)
            continue
        q = {s: rng.choice([0.0, 1.0, -1.0, rng.uniform(-scale, scale)]) for s in model.state_names}
        for mode in model.modes:
            try:
                enabled = ev.enabled_rules(model, mode, sub, q, agent)
            except (ArithmeticError, ValueError):
                continue  # no claim where the interpreter cannot compute
            rules = [model.rules[i] for i in enabled]
            if len({r.target for r in rules}) > 1:
                names = ", ".join(f"line {r.span.line}" for r in rules)
                raise Internal(
                    f"no conflict found, yet in mode {mode} (agent {agent!r}) the rules at {names} "
                    f"are enabled together with sub-events {sub} and state {q}"
                )
            for r in rules:
                if r.guard_span in dead:
                    raise Internal(
                        f"the rule at line {r.span.line} was found dead, yet it is enabled in mode "
                        f"{mode} with sub-events {sub} and state {q}"
                    )


def _cheap(model: Any, modes: Sequence[str], subevents: dict[str, bool | None]) -> bool:
    """Whether the brute force over the unknowns takes at most a few thousand evaluations."""
    from rulec import expr as ex

    def comparisons(e: Any) -> int:
        return int(isinstance(e, ex.Compare)) + sum(comparisons(c) for c in e.children())

    unknown = sum(v is None for v in subevents.values())
    free = max((sum(comparisons(r.guard) for r in model.rules_from(m)) for m in modes), default=0)
    return bool(len(modes) * 2 ** (unknown + free) <= 4096)


def run_scenario_cli(path: Path, out: Path) -> str:
    """``rulec simulate PATH --out OUT``; "diagnostic" or "clean"."""
    from rulec.cli import main

    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main(["simulate", str(path), "--out", str(out)])
    if status not in (0, 1, 2):
        raise Internal(f"rulec simulate exited with status {status}")
    if "Traceback" in stderr.getvalue() or "Traceback" in stdout.getvalue():
        raise Internal("rulec simulate printed a traceback: " + stderr.getvalue()[-300:])
    for name in ("verdicts.json", "log.jsonl"):
        if not (out / name).is_file():
            continue
        text = (out / name).read_text(encoding="utf-8")
        try:
            for line in [text] if name.endswith(".json") else text.splitlines():
                json.loads(line, parse_constant=_no_constant)
        except ValueError as err:
            raise Internal(f"{name} is not strict JSON: {err}") from None
    if status != 0 and not (stderr.getvalue() + stdout.getvalue()).strip():
        raise Internal(f"rulec simulate exited with status {status} and said nothing")
    return "clean" if status == 0 else "diagnostic"


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} in JSON")


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise Hang in the main thread after ``seconds``."""

    def expire(signum: int, frame: FrameType | None) -> None:
        raise Hang(f"over {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def drawing_only() -> Iterator[None]:
    """Figures drawn but not laid out nor rasterised (the costly part): empty PNGs."""
    import importlib

    from rulec.report import figures

    def draw_only(draw: Callable[[Any], None], width: float, height: float) -> bytes:
        from matplotlib.figure import Figure

        draw(Figure(figsize=(width, height)))
        return b""

    patched = []
    for name in ("monitors", "trajectories", "consensus"):
        module = importlib.import_module(f"rulec.report.{name}")
        if getattr(module, "render", None) is figures.render:
            patched.append(module)
            module.render = draw_only  # type: ignore[attr-defined]
    try:
        yield
    finally:
        for module in patched:
            module.render = figures.render  # type: ignore[attr-defined]


def run_case(case: Case, timeout: float, workdir: Path, query_ms: int = 250) -> Outcome:
    """One input through the pipeline, within ``timeout`` seconds."""
    folder = workdir / f"case{case.index}"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    for name, data in case.files.items():
        (folder / name).write_bytes(data)
    rng = random.Random(case.index)
    start = time.perf_counter()
    status, detail = "internal", ""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with time_limit(timeout):
                if case.entry.endswith(".toml"):
                    status = run_scenario_cli(folder / case.entry, folder / "out")
                else:
                    status = run_rules(folder / case.entry, rng, query_ms, timeout / 3)
        except Hang:
            status, detail = "hang", f"over the limit of {timeout:g} s"
        except Exception as err:  # RulecError too: these stages return it, or the CLI catches it
            status, detail = "internal", _last_frame(err)
    seconds = time.perf_counter() - start
    if seconds > timeout and status != "hang":  # time spent in Z3 is not interruptible
        status, detail = "hang", f"{seconds:.1f} s, over the limit of {timeout:g} s"
    shutil.rmtree(folder, ignore_errors=True)
    notes = sorted({f"{w.category.__name__}: {w.message} ({Path(w.filename).name}:{w.lineno})"
                    for w in caught})  # fmt: skip
    return Outcome(case, status, seconds, detail, notes)


# ---------------------------------------------------------------------------------------------
# A run


@dataclass
class Summary:
    outcomes: list[Outcome]
    seconds: float

    def count(self, status: str) -> int:
        return sum(1 for o in self.outcomes if o.status == status)

    @property
    def failures(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.status in ("internal", "hang")]

    def line(self) -> str:
        slow = max(self.outcomes, key=lambda o: o.seconds, default=None)
        slowest = (
            f"input {slow.case.index} ({slow.case.kind}) {slow.seconds:.2f} s" if slow else "-"
        )
        warned = sum(1 for o in self.outcomes if o.warnings)
        return (
            f"fuzz: {len(self.outcomes)} inputs, {self.count('diagnostic')} clean diagnostics, "
            f"{self.count('clean')} clean runs, {self.count('internal')} internal errors, "
            f"{self.count('hang')} hangs; slowest {slowest}; {warned} with Python warnings; "
            f"{self.seconds:.0f} s"
        )


def run(
    inputs: int,
    seed: int = 0,
    timeout: float = 30.0,
    save: Path | None = None,
    start: int = 0,
    only: Sequence[int] = (),
    progress: Callable[[Outcome], None] | None = None,
    pictures: bool = True,
) -> Summary:
    """Fuzz ``inputs`` inputs of ``seed`` (or the indices ``only``); the summary.

    Without ``pictures``, the report's figures are drawn but not rendered to PNG (ten times
    faster), as in the test suite's run.
    """
    began = time.perf_counter()
    indices = list(only) or list(range(start, start + inputs))
    outcomes = []
    with contextlib.ExitStack() as stack:
        if not pictures:
            stack.enter_context(drawing_only())
        tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix="rulec-fuzz-"))
        work = Path(tmp)
        old_cache = os.environ.get("RULEC_CACHE")
        os.environ["RULEC_CACHE"] = str(work / "cache")
        try:
            for index in indices:
                case = make_case(seed, index)
                outcome = run_case(case, timeout, work / "run")
                outcomes.append(outcome)
                if save is not None and outcome.status in ("internal", "hang"):
                    save_case(outcome, save)
                if progress is not None:
                    progress(outcome)
                shutil.rmtree(work / "cache", ignore_errors=True)
        finally:
            if old_cache is None:
                os.environ.pop("RULEC_CACHE", None)
            else:
                os.environ["RULEC_CACHE"] = old_cache
    return Summary(outcomes, time.perf_counter() - began)


def save_case(outcome: Outcome, folder: Path) -> Path:
    """Write a failing input's files and what happened to ``folder/INDEX/``."""
    target = folder / str(outcome.case.index)
    target.mkdir(parents=True, exist_ok=True)
    for name, data in outcome.case.files.items():
        (target / name).write_bytes(data)
    (target / "outcome.txt").write_text(
        f"{outcome.status}: {outcome.detail}\n{outcome.case.kind}: {outcome.case.origin}\n"
        f"{outcome.seconds:.2f} s\n",
        encoding="utf-8",
    )
    return target


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0] if __doc__ else None)
    p.add_argument("--inputs", type=int, default=300, metavar="N", help="number of inputs (300)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed (0)")
    p.add_argument("--start", type=int, default=0, metavar="I", help="first input index (0)")
    p.add_argument("--only", type=int, nargs="+", default=(), metavar="I", help="just these")
    p.add_argument("--timeout", type=float, default=30.0, metavar="SECONDS",
                   help="per-input limit (30)")  # fmt: skip
    p.add_argument("--save", type=Path, default=None, metavar="DIR", help="write failing inputs")
    p.add_argument("--no-pictures", action="store_true", help="draw figures, skip the PNGs")
    p.add_argument("-v", "--verbose", action="store_true", help="a line per input")
    args = p.parse_args(argv)

    seen: list[Outcome] = []
    began = time.perf_counter()

    def progress(o: Outcome) -> None:
        seen.append(o)
        if not args.verbose and len(seen) % 500 == 0:
            print(Summary(seen, time.perf_counter() - began).line(), file=sys.stderr, flush=True)
        if args.verbose or o.status in ("internal", "hang"):
            print(f"{o.case.index} {o.case.kind} {o.status} {o.seconds:.2f}s {o.detail} "
                  f"[{o.case.origin[:200]}]", flush=True)  # fmt: skip
        for w in o.warnings:
            print(f"{o.case.index} warning: {w}", flush=True)

    summary = run(
        args.inputs,
        args.seed,
        args.timeout,
        args.save,
        args.start,
        args.only,
        progress,
        not args.no_pictures,
    )
    print(summary.line())
    return 1 if summary.failures else 0


if __name__ == "__main__":
    sys.exit(main())
