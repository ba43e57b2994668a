"""Differential test: one arithmetic for the reference interpreter, the checker and generated code.

Each example draws a ruleset — parameters (some defined from others, one overridden by an agent
type), lets over parameters, states and earlier lets, events, rules, decoders, dynamics and a pose,
all over ``+ - * / ^``, unary minus, conditionals and every built-in function, with literals at the
edges of the float range (``1e308``, ``4.9e-324``), zero divisors and domain edges
(``sqrt`` of a negative, a negative base to a fractional power) — and states drawn from all floats,
infinities and NaN among them. Then:

- the analyser's only errors are ``bad-value`` (a constant that is infinite or NaN), and when it
  accepts the ruleset every constant part is finite for every agent type;
- the checker folds every constant part to the rational of the interpreter's float, and encodes
  every condition without error;
- the generated monitor of ``rulec.load_monitor`` (the scalar layer ``m.events``, ``m.step``,
  ``m.successors``, ``m.simulate``, and the vectorised ``core`` on the whole batch at once) gives
  the interpreter's events, next modes and successor sets, and its decoded inputs, derivatives,
  poses and RK4 samples bit for bit (NaN equal to NaN, the sign of zero compared).

A second test runs every operation on every pair of edge values. The default run takes about
10 s of CPU (60 rulesets). A longer campaign:
``RULEC_DIFFERENTIAL_EXAMPLES=2000 python -m pytest -q tests/test_differential.py`` (about 0.1 s an
example on one core).
"""

from __future__ import annotations

import atexit
import hashlib
import importlib.util
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
import z3
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rulec
from rulec import expr as ex
from rulec.checker.encode import Encoder, valuations
from rulec.codegen import generate, write
from rulec.codegen.loader import fingerprint
from rulec.model import evaluate as ev
from rulec.model import reference as ref
from rulec.model.ir import Model
from rulec.pipeline import front_end_text
from rulec.runtime import jit

EXAMPLES = int(os.environ.get("RULEC_DIFFERENTIAL_EXAMPLES", "60"))
SITUATIONS = 6  # random situations per ruleset

NUMBERS = ["0", "1", "2", "3", "0.5", "0.1", "10", "7", "0.25", "1.5", "pi"]
NUMBERS += ["1e-300", "1e200", "1e308", "4.9e-324"]
PARAM_VALUES = ["0", "1", "-1", "2", "0.5", "-3", "1e200", "-1e-300", "1e308"]
CALLS = {"sin": 1, "cos": 1, "tan": 1, "atan2": 2, "sqrt": 1, "abs": 1, "min": 2, "max": 3}
CALLS |= {"clip": 3, "hypot": 2, "floor": 1, "round": 1, "wrap": 1}
OPS = ["+", "-", "*", "/", "^", "^"]
COMPARE = ["<", "<=", ">", ">=", "==", "!="]
EDGE_STATES = [0.0, -0.0, 1.0, -1.0, 2.0, 0.5, 1e308, -1e308, 5e-324, math.inf, -math.inf, math.nan]


# --- random rulesets ------------------------------------------------------------------------------


@st.composite
def numeric(draw: st.DrawFn, leaves: list[str], depth: int = 3) -> str:
    """A numeric expression over ``leaves`` and literals, as rules text."""
    if depth == 0 or draw(st.integers(0, 3)) == 0:
        if leaves and draw(st.booleans()):
            return draw(st.sampled_from(leaves))
        return draw(st.sampled_from(NUMBERS))
    sub = numeric(leaves, depth - 1)
    kind = draw(st.sampled_from(["op", "op", "op", "neg", "call", "call", "cond"]))
    if kind == "op":
        return f"({draw(sub)} {draw(st.sampled_from(OPS))} {draw(sub)})"
    if kind == "neg":
        return f"(-{draw(sub)})"
    if kind == "call":
        fn = draw(st.sampled_from(sorted(CALLS)))
        return f"{fn}({', '.join(draw(sub) for _ in range(CALLS[fn]))})"
    test = f"{draw(sub)} {draw(st.sampled_from(COMPARE))} {draw(sub)}"
    return f"({draw(sub)} if {test} else {draw(sub)})"


@st.composite
def condition(draw: st.DrawFn, leaves: list[str], bools: list[str]) -> str:
    """A boolean expression: comparisons (NaN and infinity tests among them) and ``bools``."""
    e = draw(numeric(leaves, 2))
    atoms = [
        f"{e} {draw(st.sampled_from(COMPARE))} {draw(numeric(leaves, 2))}",
        f"{e} != {e}",  # NaN
        f"{e} > 1e308",  # +inf, or nearly
        f"{e} == 0",
    ]
    a = draw(st.sampled_from(atoms))
    if bools and draw(st.booleans()):
        op = draw(st.sampled_from(["and", "or", "implies"]))
        neg = draw(st.sampled_from(["", "not "]))
        return f"({a}) {op} {neg}{draw(st.sampled_from(bools))}"
    return a


@st.composite
def rulesets(draw: st.DrawFn) -> str:
    """Rules text of a small random ruleset with two states, one input and three modes."""
    params = ["p0", "p1", "p2"]
    lines = [
        "ruleset diff",
        f"param p0 = {draw(st.sampled_from(PARAM_VALUES))}",
        f"param p1 = {draw(st.sampled_from(PARAM_VALUES))}",
        f"param p2 = {draw(numeric(['p0', 'p1'], 2))}",
        "period 1.0",
        "accuracy 5.0",
        "state x, y",
        "input u",
        "region A = disc(radius 10)",
        "region B = box(ahead 0 .. 5, left -1 .. 1)",
    ]
    lets: list[str] = []
    for k in range(draw(st.integers(1, 3))):
        reads = params + lets + (["x", "y"] if draw(st.integers(0, 3)) else [])
        lines.append(f"let l{k} = {draw(numeric(reads))}")
        lets.append(f"l{k}")
    own = params + lets + ["x", "y"]
    events: list[str] = []
    for k in range(draw(st.integers(1, 3))):
        lines.append(f"event e{k} = {draw(condition(own, ['A', 'B', *events]))}")
        events.append(f"e{k}")
    modes = ["M0", "M1", "M2"]
    for m in modes:
        initial = " initial" if m == "M0" else ""
        lines.append(f"mode {m}{initial} {{ u = {draw(numeric(own))} }}")
    for _ in range(draw(st.integers(1, 4))):
        src = draw(st.sampled_from([*modes, "*"]))
        dst = draw(st.sampled_from([m for m in modes if m != src]))
        lines.append(f"rule {src} -> {dst} when {draw(condition(own, ['A', 'B', *events]))}")
    lines.append(f"dynamics {{ der x = {draw(numeric([*own, 'u'], 2))}  der y = u }}")
    lines.append(f"pose x, y heading {draw(numeric([*own, 'u'], 2))}")
    lines.append(f"agent fast {{ p0 = {draw(st.sampled_from(PARAM_VALUES))} }}")
    return "\n".join(lines) + "\n"


state_value = st.one_of(
    st.sampled_from(EDGE_STATES), st.floats(), st.floats(-1e3, 1e3), st.floats(-10, 10)
)


# --- helpers --------------------------------------------------------------------------------------

_DIR = Path(tempfile.mkdtemp(prefix="rulec-differential-"))
atexit.register(shutil.rmtree, _DIR, True)


@pytest.fixture(scope="module", autouse=True)
def _cache() -> Iterator[None]:
    """``rulec.load_monitor`` compiles into a scratch cache, not the user's; the monitors run
    their numpy kernels (the reference: tests/test_integration_compiled.py compares the compiled
    ones with it)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RULEC_CACHE", str(_DIR / "cache"))
        mp.setenv("RULEC_KERNELS", "numpy")
        jit.compiled.cache_clear()
        yield
    jit.compiled.cache_clear()


def load_monitor(text: str) -> ModuleType:
    """A ruleset's text → its monitor through ``rulec.load_monitor``, as a user loads one."""
    path = _DIR / "rulesets" / f"{hashlib.sha256(text.encode()).hexdigest()[:16]}.rules"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return rulec.load_monitor(path)


def monitor(model: Model) -> ModuleType:
    """The generated package of a Model, written to a scratch folder and imported."""
    files = generate(model, "diff.rules")
    key = fingerprint(files)
    name = f"rulec_differential_{key}"
    if name in sys.modules:
        return sys.modules[name]
    target = _DIR / key
    write(files, target)
    spec = importlib.util.spec_from_file_location(
        name, target / "__init__.py", submodule_search_locations=[str(target)]
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def same_bits(got: Any, want: Any) -> bool:
    """Equal floats, NaN equal to NaN, and the same sign of zero."""
    a, b = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    equal = (a == b) | (np.isnan(a) & np.isnan(b))
    return bool(np.all(equal & (np.signbit(a) == np.signbit(b)) | np.isnan(a) & np.isnan(b)))


def checked(model: Model) -> Iterator[ex.Expr]:
    """The expressions the checker encodes: lets, events, guards, decoders."""
    yield from (v.expr for v in model.lets.values())
    yield from (v.expr for v in model.events.values())
    yield from (r.guard for r in model.rules)
    yield from (e for m in model.modes.values() for e in m.decoder.values())


def expressions(model: Model) -> Iterator[ex.Expr]:
    """Every expression of the model that may read more than parameters."""
    yield from checked(model)
    yield from model.dynamics.values()
    yield from (model.pose.x, model.pose.y, model.pose.heading)


# --- the tests ------------------------------------------------------------------------------------

OPERATIONS = ["-x", "sin(x)", "cos(x)", "tan(x)", "sqrt(x)", "abs(x)", "floor(x)", "round(x)"]
OPERATIONS += ["wrap(x)", "x + y", "x - y", "x * y", "x / y", "x ^ y", "atan2(x, y)"]
OPERATIONS += ["hypot(x, y)", "min(x, y)", "max(x, y)", "clip(x, y, 1)", "x if x < y else y"]
EDGES = [*EDGE_STATES, 3.0, -3.0, 1 / 3, -0.5, 1e-300, 1e200]


def test_every_operation_at_the_float_edges() -> None:
    """Each operation of the language on every pair of edge values (infinities, NaN, signed zeros,
    overflow and domain edges): the generated decoder, in a batch and one row at a time, gives
    the interpreter's bits."""
    inputs = [f"u{k}" for k in range(len(OPERATIONS))]
    laws = "  ".join(f"{u} = {op}" for u, op in zip(inputs, OPERATIONS, strict=True))
    text = "\n".join(
        [
            "ruleset edges",
            "period 1.0",
            "accuracy 1.0",
            "state x, y",
            *(f"input {u}" for u in inputs),
            "pose x, y heading 0",
            "dynamics { der x = 0  der y = 0 }",
            f"mode M initial {{ {laws} }}",
        ]
    )
    fe = front_end_text(text + "\n", "edges.rules")
    assert fe.ok and fe.model is not None, [d.message for d in fe.diagnostics]
    model, core = fe.model, monitor(fe.model).core
    pairs = [(a, b) for a in EDGES for b in EDGES]
    Q = np.array(pairs)
    batch = core.decode(np.zeros(len(pairs), dtype=int), Q, core.param_rows(["default"]))
    for row, (a, b) in enumerate(pairs):
        want = ev.decode(model, "M", {"x": a, "y": b})
        one = core.decode(0, Q[row], core.param_row())
        for k, (u, op) in enumerate(zip(inputs, OPERATIONS, strict=True)):
            assert same_bits(batch[row, k], want[u]), (op, a, b, batch[row, k], want[u])
            assert same_bits(one[k], want[u]), (op, a, b, one[k], want[u])


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(text=rulesets(), data=st.data())
def test_interpreter_checker_and_generated_monitor_agree(text: str, data: st.DataObject) -> None:
    fe = front_end_text(text, "diff.rules")
    errors = [d for d in fe.diagnostics if d.severity == "error"]
    assert all(d.code == "bad-value" for d in errors), [d.render() for d in errors]
    if errors:
        return  # a constant is infinite or NaN: tests/test_numeric_semantics.py covers these
    model = fe.model
    assert model is not None
    check_constants_finite(model)
    check_constant_folding(model)
    m = load_monitor(text)
    core = m.core
    agents = [data.draw(st.sampled_from(list(model.agents))) for _ in range(SITUATIONS)]
    states = [{q: data.draw(state_value) for q in model.state_names} for _ in agents]
    subs = [{r: data.draw(st.booleans()) for r in model.regions} for _ in agents]
    modes = [data.draw(st.sampled_from(model.mode_names)) for _ in agents]
    for agent, q, s, mode in zip(agents, states, subs, modes, strict=True):
        assert m.events(s, q, agent) == ev.events(model, s, q, agent)
        assert m.step(mode, s, q, agent) == ev.step(model, mode, s, q, agent)
        check_continuous(model, core, q, agent)
        assert same_bits(
            m.simulate(mode, q, agent, substeps=3),
            [[row[x] for x in model.state_names] for row in ev.simulate(model, mode, q, agent, 3)],
        )
        hidden = {k: (None if data.draw(st.booleans()) else v) for k, v in q.items()}
        unknown = {r: (None if data.draw(st.booleans()) else v) for r, v in s.items()}
        assert m.successors(mode, unknown, hidden, agent) == ref.successors(
            model, [mode], unknown, hidden, agent
        )
    check_batch(model, core, agents, states, subs, modes)


def check_constants_finite(model: Model) -> None:
    """Accepted by the analyser: every constant part is finite for every agent type."""
    for agent in model.agents.values():
        env = ev.Env(agent.values, model)
        for e in expressions(model):
            for part in ev.constant_parts(model, e):
                assert math.isfinite(float(ev.evaluate(part, env))), ex.unparse(part)


def check_constant_folding(model: Model) -> None:
    """The checker encodes every expression, and folds each constant part over parameters alone to
    the exact rational of the interpreter's float."""
    for valuation in valuations(model):
        enc = Encoder(model, valuation)
        env = ev.Env(valuation.values, model)
        for e in checked(model):
            enc.term(e)
            for part in ev.constant_parts(model, e):
                if any(r.kind == "let" for r in ex.refs(part)):
                    continue  # a let is inlined and computed by Z3 over the reals
                value = float(ev.evaluate(part, env))
                term = enc.term(part)
                assert z3.is_rational_value(term), (part, term)
                assert term.as_fraction() == Fraction(value)


def check_continuous(model: Model, core: Any, q: dict[str, float], agent: str) -> None:
    """Decoded inputs, derivatives and the pose of one situation in every mode, bit for bit."""
    Q = np.array([q[x] for x in model.state_names])
    P = core.param_row(agent)
    for k, mode in enumerate(model.mode_names):
        u = ev.decode(model, mode, q, agent)
        assert same_bits(core.decode(k, Q, P), [u[i] for i in model.input_names])
        d = ev.derivative(model, mode, q, agent)
        assert same_bits(core.deriv(k, Q, P), [d[x] for x in model.state_names])
        assert same_bits(core.pose_in_mode(k, Q, P), ev.pose(model, mode, q, agent))


def check_batch(
    model: Model,
    core: Any,
    agents: list[str],
    states: list[dict[str, float]],
    subs: list[dict[str, bool]],
    modes: list[str],
) -> None:
    """The vectorised core on all situations at once equals the interpreter row by row."""
    P = core.param_rows(agents)
    Q = np.array([[q[x] for x in model.state_names] for q in states])
    S = np.array([[s[r] for r in model.regions] for s in subs])
    k = np.array([model.mode_names.index(m) for m in modes])
    c = core.encode(S, Q, P)
    nxt = core.step(k, S, Q, P)
    U = core.decode(k, Q, P)
    for i, (agent, q, s, mode) in enumerate(zip(agents, states, subs, modes, strict=True)):
        want = ev.events(model, s, q, agent)
        assert [bool(v) for v in c[i]] == [want[n] for n in model.event_order]
        assert model.mode_names[int(nxt[i])] == ev.step(model, mode, s, q, agent)
        u = ev.decode(model, mode, q, agent)
        assert same_bits(U[i], [u[n] for n in model.input_names])
