"""A reference interpreter of Model expressions, one scalar situation at a time.

This is the semantics of LANGUAGE.md §4 written as plainly as possible. The analyser uses it to
evaluate constants, the checker to fold them and to confirm what Z3 finds, the code generator to
fold literals; the tests use it as the oracle that generated code must agree with. Arithmetic is
that of LANGUAGE.md §9 ("Arithmetic"): IEEE 754 binary64 and never an exception (``1/0`` is
``inf``, ``sqrt(-1)`` and ``(-8)^(1/3)`` are NaN, an overflow is ``±inf``); ``^`` and the
functions whose results are not exact call :mod:`rulec.runtime.numeric` and numpy, as generated
code does, so that both give the same bits.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rulec import expr as ex
from rulec.model.ir import DEFAULT_AGENT, Model
from rulec.runtime import numeric as _num

Value = float | bool


def wrap(angle: float) -> float:
    """Angle → (-pi, pi]; NaN for a non-finite angle."""
    return _num.scalar(_num.wrap, angle)


def _div(a: float, b: float) -> float:
    """IEEE division: ``a / ±0`` is ``±inf`` (the sign of ``a`` times that of the zero), ``0 / 0``
    NaN."""
    if b != 0:
        return a / b
    if a == 0 or math.isnan(a):
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _pow(a: float, b: float) -> float:
    return _num.scalar(_num.power, a, b)


def _numpy(fn: Callable[..., Any]) -> Callable[..., float]:
    """A numpy function of float64 values, one value at a time (the bits of a batch)."""

    def call(*args: float) -> float:
        return _num.scalar(fn, *args)

    return call


# Functions of the language. Where a result is not exact (the transcendental ones), it is numpy's,
# computed by the same loop as in generated code; abs, min, max and clip are exact in any library.
FUNCTIONS: dict[str, Callable[..., float]] = {
    "sin": _numpy(_num.sin),
    "cos": _numpy(_num.cos),
    "tan": _numpy(_num.tan),
    "atan2": _numpy(_num.atan2),
    "sqrt": _numpy(np.sqrt),
    "abs": abs,
    "min": min,
    "max": max,
    "clip": lambda x, lo, hi: min(max(x, lo), hi),
    "hypot": _numpy(_num.hypot),
    "floor": _numpy(np.floor),
    "round": _numpy(np.round),
    "wrap": wrap,
}
COMPARE: dict[str, Callable[[float, float], bool]] = {
    "<": lambda a, b: a < b,
    "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b,
    "==": lambda a, b: a == b,
    "!=": lambda a, b: a != b,
}


@dataclass
class Env:
    """What an expression may read. Lets and events are computed on demand from ``model``."""

    params: Mapping[str, float]
    model: Model | None = None
    state: Mapping[str, float] = field(default_factory=dict)
    inputs: Mapping[str, float] = field(default_factory=dict)
    subevents: Mapping[str, bool] = field(default_factory=dict)
    mode: str | None = None
    cache: dict[tuple[str, str], Value] = field(default_factory=dict)


def evaluate(e: ex.Expr, env: Env) -> Value:
    """The value of a resolved expression in one situation."""
    match e:
        case ex.Num(value=v):
            return v
        case ex.Bool(value=b):
            return b
        case ex.Ref(kind=kind, name=name):
            return _ref(kind, name, env)
        case ex.Call(fn=fn, args=args):
            return FUNCTIONS[fn](*(float(evaluate(a, env)) for a in args))
        case ex.Neg(arg=a):
            return -float(evaluate(a, env))
        case ex.Arith(op=op, left=lhs, right=rhs):
            return _arith(op, float(evaluate(lhs, env)), float(evaluate(rhs, env)))
        case ex.Compare(ops=ops, operands=xs):
            vals = [float(evaluate(x, env)) for x in xs]
            return all(COMPARE[op](a, b) for op, a, b in zip(ops, vals, vals[1:], strict=False))
        case ex.Not(arg=a):
            return not evaluate(a, env)
        case ex.And(left=lhs, right=rhs):
            return bool(evaluate(lhs, env)) and bool(evaluate(rhs, env))
        case ex.Or(left=lhs, right=rhs):
            return bool(evaluate(lhs, env)) or bool(evaluate(rhs, env))
        case ex.Implies(left=lhs, right=rhs):
            return (not evaluate(lhs, env)) or bool(evaluate(rhs, env))
        case ex.Cond(then=t, test=c, orelse=o):
            return evaluate(t, env) if evaluate(c, env) else evaluate(o, env)
        case ex.InMode(mode=m):
            return env.mode == m
    raise TypeError(f"cannot evaluate {type(e).__name__} here")


def _arith(op: str, a: float, b: float) -> float:
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    if op == "/":
        return _div(a, b)
    return _pow(a, b)


def _ref(kind: str, name: str, env: Env) -> Value:
    if kind == "param":
        return env.params[name]
    if kind == "constant":
        return ex.CONSTANTS[name]
    if kind == "state":
        return env.state.get(name, 0.0)
    if kind == "input":
        return env.inputs[name]
    if kind == "region":
        return bool(env.subevents.get(name, False))
    if env.model is None:
        raise KeyError(f"no model to evaluate {kind} `{name}`")
    key = (kind, name)
    if key not in env.cache:
        if kind == "let":
            env.cache[key] = evaluate(env.model.lets[name].expr, env)
        elif kind == "event":
            env.cache[key] = evaluate(env.model.events[name].expr, env)
        else:
            raise KeyError(f"cannot evaluate {kind} `{name}`")
    return env.cache[key]


# --- constants inside expressions -----------------------------------------------------------------


def constant_parts(model: Model, e: ex.Expr) -> Iterator[ex.Expr]:
    """The largest numeric subexpressions of ``e`` that read only numbers, ``pi``, parameters and
    lets over those: what is known before any state is. Bare names are left out (a parameter or
    ``let`` is one where it is declared)."""
    yield from _Parts(model).of(e)


class _Parts:
    """:func:`constant_parts`, with what is known of each ``let`` computed once."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.constant: dict[str, bool] = {}
        self.number: dict[str, bool] = {}

    def of(self, e: ex.Expr) -> Iterator[ex.Expr]:
        if self.is_number(e) and self.is_constant(e):
            if not isinstance(e, ex.Ref):
                yield e
            return
        for child in e.children():
            yield from self.of(child)

    def is_number(self, e: ex.Expr) -> bool:
        match e:
            case ex.Num() | ex.Neg() | ex.Arith() | ex.Call():
                return True
            case ex.Ref(kind="param" | "constant" | "state" | "input"):
                return True
            case ex.Ref(kind="let", name=name):
                if name not in self.number:
                    self.number[name] = False  # a cycle is reported elsewhere
                    self.number[name] = self.is_number(self.model.lets[name].expr)
                return self.number[name]
            case ex.Cond(then=then):
                return self.is_number(then)
        return False

    def is_constant(self, e: ex.Expr) -> bool:
        for node in e.walk():
            if isinstance(node, ex.InMode | ex.Next | ex.Name):
                return False
            if isinstance(node, ex.Ref) and not self.is_known(node):
                return False
        return True

    def is_known(self, ref: ex.Ref) -> bool:
        if ref.kind in ("param", "constant"):
            return True
        return ref.kind == "let" and self.let_is_constant(ref.name)

    def let_is_constant(self, name: str) -> bool:
        if name not in self.constant:
            self.constant[name] = False  # a cycle is reported elsewhere
            self.constant[name] = self.is_constant(self.model.lets[name].expr)
        return self.constant[name]


# --- the semantics of one agent (LANGUAGE.md §4 items 2–4) ----------------------------------------


def events(
    model: Model,
    subevents: Mapping[str, bool],
    state: Mapping[str, float],
    agent: str = DEFAULT_AGENT,
) -> dict[str, bool]:
    """c = φ(s, q): every event's value."""
    env = Env(model.values(agent), model, state=state, subevents=subevents)
    return {name: bool(evaluate(model.events[name].expr, env)) for name in model.event_order}


def enabled_rules(
    model: Model,
    mode: str,
    subevents: Mapping[str, bool],
    state: Mapping[str, float],
    agent: str = DEFAULT_AGENT,
) -> list[int]:
    """Indices of the rules out of ``mode`` whose guard holds."""
    env = Env(model.values(agent), model, state=state, subevents=subevents)
    return [r.index for r in model.rules_from(mode) if evaluate(r.guard, env)]


def step(
    model: Model,
    mode: str,
    subevents: Mapping[str, bool],
    state: Mapping[str, float],
    agent: str = DEFAULT_AGENT,
) -> str:
    """δ(σ, φ(s, q)): the first enabled rule's target, or ``mode`` if none is enabled."""
    fired = enabled_rules(model, mode, subevents, state, agent)
    return model.rules[fired[0]].target if fired else mode


def decode(
    model: Model, mode: str, state: Mapping[str, float], agent: str = DEFAULT_AGENT
) -> dict[str, float]:
    """u = G(q, σ)."""
    env = Env(model.values(agent), model, state=state)
    return {name: float(evaluate(e, env)) for name, e in model.modes[mode].decoder.items()}


def derivative(
    model: Model, mode: str, state: Mapping[str, float], agent: str = DEFAULT_AGENT
) -> dict[str, float]:
    """q̇ = f(q, G(q, σ))."""
    inputs = decode(model, mode, state, agent)
    env = Env(model.values(agent), model, state=state, inputs=inputs)
    return {name: float(evaluate(e, env)) for name, e in model.dynamics.items()}


def simulate(
    model: Model,
    mode: str,
    state: Mapping[str, float],
    agent: str = DEFAULT_AGENT,
    substeps: int = 20,
) -> list[dict[str, float]]:
    """Samples of one period under ``mode``: fixed-step RK4, ``substeps`` steps, all the samples."""
    period = float(evaluate(model.period, Env(model.values(agent))))
    h = period / substeps
    q = {s: float(state.get(s, 0.0)) for s in model.state_names}
    out = [dict(q)]
    for _ in range(substeps):
        k1 = derivative(model, mode, q, agent)
        k2 = derivative(model, mode, {s: q[s] + h / 2 * k1[s] for s in q}, agent)
        k3 = derivative(model, mode, {s: q[s] + h / 2 * k2[s] for s in q}, agent)
        k4 = derivative(model, mode, {s: q[s] + h * k3[s] for s in q}, agent)
        q = {s: q[s] + h / 6 * (k1[s] + 2 * k2[s] + 2 * k3[s] + k4[s]) for s in q}
        out.append(dict(q))
    return out


def pose(
    model: Model,
    mode: str,
    state: Mapping[str, float],
    agent: str = DEFAULT_AGENT,
) -> tuple[float, float, float]:
    """(x, y, heading) of the agent, its inputs those of ``mode``'s decoder."""
    inputs = decode(model, mode, state, agent)
    env = Env(model.values(agent), model, state=state, inputs=inputs)
    p = model.pose
    return float(evaluate(p.x, env)), float(evaluate(p.y, env)), float(evaluate(p.heading, env))
