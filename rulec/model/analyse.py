"""Analyse: AST → Model, with every static error of LANGUAGE.md §3 as a diagnostic.

The passes run in order: ``collect_symbols`` (one namespace, duplicates), ``resolve`` (names → refs,
types, what each context may read), ``order_definitions`` (params, lets and events without cycles),
``evaluate_agents`` (parameter values per agent type), then the structural checks (dynamics,
decoders, initial mode, rules, visibility, tests, input domains, requires). Errors are collected,
never raised; the Model is returned only when there are none.
"""

from __future__ import annotations

import graphlib
import hashlib
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import TypeVar

from rulec import expr as ex
from rulec.diagnostics import Diagnostic, Sink, Span, did_you_mean
from rulec.model import ir, laws
from rulec.model import temporal as tp
from rulec.model.dimensions import Dimensions
from rulec.model.evaluate import Env, constant_parts, evaluate
from rulec.syntax import ast
from rulec.units import ANGLE, LENGTH, TIME, UNITS, Dim, Quantity, describe, fits, join

Kind = str
ALL_KINDS = frozenset({"param", "state", "input", "let", "region", "event", "mode", "constant"})
KIND_WORDS = {
    "param": "a parameter",
    "state": "a state",
    "input": "an input",
    "let": "a `let` quantity",
    "region": "a region",
    "event": "an event",
    "mode": "a mode",
    "constant": "a constant",
}


@dataclass(frozen=True)
class Context:
    """Where an expression stands: what it may read, and what type it must have."""

    what: str  # "a parameter value", "an event", ...
    allowed: frozenset[Kind]
    expect: ir.Type | None  # None: any of real and boolean
    properties: bool = False  # `in MODE` and next(...) allowed

    def reject(self, kind: Kind) -> tuple[str, str]:
        """The code and the reason why ``kind`` may not be read here."""
        if kind in {"state", "input", "let", "region", "event"} and self.allowed <= CONST:
            return "not-constant", "may use only parameters and numbers"
        return "type", f"may read only {_kinds(self.allowed)}"


CONST = frozenset({"param", "constant"})
OWN = CONST | {"state", "let"}
DYNAMIC = OWN | {"input"}
CONDITION = OWN | {"region", "event"}
PROPERTY = frozenset({"region", "event", "constant", "param"})

C_CONST = Context("a constant expression", CONST, "real")
C_REQUIRE = Context("a `require` constraint", CONST, "boolean")
C_LET = Context("a `let` quantity", OWN, None)
C_DYNAMICS = Context("a `der` equation", DYNAMIC, "real")
C_POSE = Context("the pose", DYNAMIC, "real")
C_DECODER = Context("a decoder", OWN, "real")
C_EVENT = Context("an event", CONDITION, "boolean")
C_GUARD = Context("a rule's guard", CONDITION, "boolean")
C_PROPERTY = Context("a property", PROPERTY, "boolean", properties=True)
AGENT = "\x00"  # in a message about agent types: where "for agent `A`" goes


def _kinds(kinds: Iterable[Kind]) -> str:
    order = ["param", "state", "let", "input", "region", "event"]
    words = [KIND_WORDS[k].split(" ", 1)[1].strip("`") + "s" for k in order if k in kinds]
    words = [w.replace("`let` quantitys", "lets").replace("let` quantitys", "lets") for w in words]
    return ", ".join(words[:-1]) + " and " + words[-1] if len(words) > 1 else "".join(words)


@dataclass
class Symbol:
    name: str
    kind: Kind
    span: Span


@dataclass
class Analysis:
    """Mutable working state of one analysis; the Model is built from it at the end."""

    tree: ast.Ruleset
    sink: Sink = field(default_factory=Sink)
    symbols: dict[str, Symbol] = field(default_factory=dict)
    types: dict[str, ir.Type] = field(default_factory=dict)  # lets: inferred type
    singles: dict[str, ast.Decl] = field(default_factory=dict)

    by_agent: dict[tuple[str, Span | None, str | None, int], list[tuple[str, list[str]]]] = field(
        default_factory=dict
    )
    agent_slots: dict[tuple[str, Span | None, str | None, int], int] = field(default_factory=dict)
    agent_counts: dict[tuple[str, Span | None, str | None, str], int] = field(default_factory=dict)
    decls_of: dict[type, list[ast.Decl]] = field(default_factory=dict)
    dims: Dimensions = field(init=False)

    def __post_init__(self) -> None:
        self.dims = Dimensions(lambda msg, span, hint: self.error("dimension", msg, span, hint))

    def error(self, code: str, message: str, span: Span | None, hint: str | None = None) -> None:
        self.sink.error(code, message, span, hint)

    def agent_error(
        self, agent: str, code: str, message: str, span: Span | None, hint: str | None = None
    ) -> None:
        """An error found at one agent type's values; ``AGENT`` in the message marks where the
        types it holds for are named. The n-th error of a code at one place is one finding for
        every agent type, even if its values differ: it is reported once (see ``name_agents``)."""
        nth = self.agent_counts.get((code, span, hint, agent), 0)
        self.agent_counts[(code, span, hint, agent)] = nth + 1
        key = (code, span, hint, nth)
        if key not in self.by_agent:
            self.by_agent[key] = []
            self.agent_slots[key] = len(self.sink.items)
            self.sink.error(code, message, span, hint)
        variants = self.by_agent[key]
        same = next((who for text, who in variants if text == message), None)
        if same is None:
            variants.append((message, [agent]))
        else:
            same.append(agent)

    def name_agents(self, agents: list[str]) -> None:
        """Write into each per-agent error the types it holds for (none when it holds for all);
        the types where its values differ follow as details."""
        for key, variants in self.by_agent.items():
            code, span, hint, _ = key
            who = [a for _, names in variants for a in names]
            first, first_who = variants[0]
            named = len(variants) > 1 or len(who) < len(agents)
            text = first.replace(AGENT, _for_agents(first_who) if named else "")
            details = tuple(
                f"also{_for_agents(names)}: {message.replace(AGENT, '')}"
                for message, names in variants[1:]
            )
            self.sink.items[self.agent_slots[key]] = Diagnostic(
                code, "error", text, span, hint, details=details
            )
        self.by_agent.clear()
        self.agent_slots.clear()
        self.agent_counts.clear()


def _for_agents(who: list[str]) -> str:
    listed = [f"`{w}`" for w in who]
    if len(listed) == 1:
        return f" for agent {listed[0]}"
    return " for agents " + ", ".join(listed[:-1]) + " and " + listed[-1]


def analyse(tree: ast.Ruleset, source: str = "") -> tuple[ir.Model | None, list[Diagnostic]]:
    """AST → Model and diagnostics. The Model is None when any error was found."""
    a = Analysis(tree)
    collect_symbols(a)
    a.dims.declared = frozenset(a.symbols)
    model = build_model(a, hashlib.sha256(source.encode("utf-8")).hexdigest())
    a.name_agents(list(model.agents))
    if a.sink.has_errors:
        return None, a.sink.items
    check_values(a, model)
    a.name_agents(list(model.agents))
    return (None if a.sink.has_errors else model), a.sink.items


# --- symbols ------------------------------------------------------------------------------------

SINGLE = {
    ast.Period: "period",
    ast.Accuracy: "accuracy",
    ast.Window: "window",
    ast.Distance: "distance",
    ast.Integration: "integration",
    ast.Pose: "pose",
    ast.Dynamics: "dynamics",
    ast.SensorVisibility: "visibility",
    ast.TableVisibility: "visibility",
}


def _declared_names(decl: ast.Decl) -> list[tuple[ast.Ident, Kind]]:
    match decl:
        case ast.ParamItem(name=n):
            return [(n, "param")]
        case ast.StateDecl(names=ns):
            return [(n, "state") for n in ns]
        case ast.InputDecl(name=n):
            return [(n, "input")]
        case ast.Let(name=n):
            return [(n, "let")]
        case ast.RegionDecl(name=n):
            return [(n, "region")]
        case ast.EventDecl(name=n):
            return [(n, "event")]
        case ast.ModeDecl(name=n):
            return [(n, "mode")]
    return []


def collect_symbols(a: Analysis) -> None:
    """One global namespace for params, states, inputs, lets, regions, events and modes."""
    for decl in a.tree.decls:
        if type(decl) in SINGLE:
            word = SINGLE[type(decl)]
            if word in a.singles:
                first = a.singles[word].span
                a.error(
                    "duplicate-name",
                    f"a second `{word}` declaration",
                    decl.span,
                    f"the first is at line {first.line}; keep one",
                )
            else:
                a.singles[word] = decl
        for ident, kind in _declared_names(decl):
            _declare(a, ident, kind)
    names: dict[str, Span] = {}
    for decl in a.tree.decls:
        if isinstance(decl, ast.AgentDecl | ast.PropertyDecl):
            n = decl.name
            if n.name in names or (isinstance(decl, ast.AgentDecl) and n.name == ir.DEFAULT_AGENT):
                where = names.get(n.name)
                hint = f"the first is at line {where.line}" if where else "`default` is built in"
                a.error("duplicate-name", f"`{n.name}` is declared twice", n.span, hint)
            names[n.name] = n.span


def _declare(a: Analysis, ident: ast.Ident, kind: Kind) -> None:
    if ident.name in a.symbols:
        first = a.symbols[ident.name]
        a.error(
            "duplicate-name",
            f"`{ident.name}` is already declared as {KIND_WORDS[first.kind]}",
            ident.span,
            f"the first declaration is at line {first.span.line}; rename one of them",
        )
    elif ident.name in ex.FUNCTIONS or ident.name in ex.CONSTANTS:
        what = "function" if ident.name in ex.FUNCTIONS else "constant"
        a.error(
            "duplicate-name",
            f"`{ident.name}` is a built-in {what}",
            ident.span,
            "choose another name",
        )
    else:
        a.symbols[ident.name] = Symbol(ident.name, kind, ident.span)


# --- resolution and types -----------------------------------------------------------------------


@dataclass
class Resolver:
    """Resolves one expression in one context, reporting every problem in it."""

    a: Analysis
    ctx: Context
    deps: set[tuple[Kind, str]] = field(default_factory=set)

    def __call__(self, e: ex.Expr) -> tuple[ex.Expr, ir.Type | None]:
        resolved, typ = self.visit(e)
        if typ is not None and self.ctx.expect is not None and typ != self.ctx.expect:
            self.mismatch(e, self.ctx.expect, typ)
        return resolved, typ

    def mismatch(self, e: ex.Expr, want: ir.Type, got: ir.Type, what: str | None = None) -> None:
        text = ex.unparse(e)
        text = text if len(text) <= 40 else text[:37] + "..."
        if want == "boolean":
            msg = f"expected a condition (boolean) in {what or self.ctx.what}, found a number"
            hint = "compare it, e.g. `x > 0`"
        else:
            found = "a condition" if got == "boolean" else f"a {got}"
            if isinstance(e, ex.Name) and self.a.symbols.get(e.id, None):
                sym = self.a.symbols[e.id]
                if sym.kind == "region":
                    found = "a region (its sub-event is a boolean)"
            msg = f"expected a number in {what or self.ctx.what}, found {found}: `{text}`"
            hint = None
        self.a.error("type", msg, e.span, hint)

    def expect(self, e: ex.Expr, want: ir.Type, what: str) -> ex.Expr:
        resolved, typ = self.visit(e)
        if typ is not None and typ != want:
            self.mismatch(e, want, typ, what)
        return resolved

    def visit(self, e: ex.Expr) -> tuple[ex.Expr, ir.Type | None]:
        match e:
            case ex.Num():
                return e, "real"
            case ex.Bool():
                return e, "boolean"
            case ex.Name(id=name):
                return self.name(e, name)
            case ex.Call(fn=fn, args=args):
                return self.call(e, fn, args)
            case ex.Neg(arg=x):
                return ex.Neg(e.span, self.expect(x, "real", "arithmetic")), "real"
            case ex.Arith(op=op, left=lhs, right=rhs):
                left = self.expect(lhs, "real", "arithmetic")
                return ex.Arith(e.span, op, left, self.expect(rhs, "real", "arithmetic")), "real"
            case ex.Compare(ops=ops, operands=xs):
                return self.compare(e, ops, xs), "boolean"
            case ex.Not(arg=x):
                return ex.Not(e.span, self.expect(x, "boolean", "`not`")), "boolean"
            case ex.And(left=lhs, right=rhs) | ex.Or(left=lhs, right=rhs):
                word = "`and`" if isinstance(e, ex.And) else "`or`"
                left, right = self.expect(lhs, "boolean", word), self.expect(rhs, "boolean", word)
                node = (
                    ex.And(e.span, left, right)
                    if isinstance(e, ex.And)
                    else ex.Or(e.span, left, right)
                )
                return node, "boolean"
            case ex.Within(bound=b, arg=x, eventually=ev):
                self.temporal(e, "within")
                arg = self.expect(x, "boolean", "`within`")
                n, within = self.bound(b, "within"), ex.Within(e.span, b, arg, ev)
                return (within if n is None else tp.within(e.span, n, arg, within)), "boolean"
            case ex.Until(hold=h, goal=g, bound=b):
                self.temporal(e, "until")
                hold, goal = (self.expect(x, "boolean", "`until`") for x in (h, g))
                n, until = self.bound(b, "until"), ex.Until(e.span, hold, goal, b)
                return (until if n is None else tp.until(e.span, n, hold, goal, until)), "boolean"
            case ex.Implies(left=lhs, right=rhs):
                left, right = (self.expect(x, "boolean", "`implies`") for x in (lhs, rhs))
                return ex.Implies(e.span, left, right), "boolean"
            case ex.Cond(then=t, test=c, orelse=o):
                return self.cond(e, t, c, o)
            case ex.InMode():
                return self.in_mode(e), "boolean"
            case ex.Next(arg=x):
                if not self.ctx.properties:
                    self.a.error(
                        "type",
                        f"`next` is allowed only in properties, not in {self.ctx.what}",
                        e.span,
                    )
                return ex.Next(e.span, self.expect(x, "boolean", "`next`")), "boolean"
        raise TypeError(type(e).__name__)

    def temporal(self, e: ex.Expr, word: str) -> None:
        if not self.ctx.properties:
            self.a.error(
                "type", f"`{word}` is allowed only in properties, not in {self.ctx.what}", e.span
            )

    def bound(self, b: ex.Expr, word: str) -> int | None:
        """The number of periods of a bounded operator, or None after reporting why not."""
        param = isinstance(b, ex.Name) and _kind(self.a, b.id) == "param"
        problem = tp.bound_problem(b, word, param)
        if problem is not None:
            self.a.error("bad-value", problem[0], b.span, problem[1])
            return None
        assert isinstance(b, ex.Num)
        return int(b.value)

    def name(self, e: ex.Expr, name: str) -> tuple[ex.Expr, ir.Type | None]:
        if name in ex.CONSTANTS:
            return ex.Ref(e.span, "constant", name), "real"
        sym = self.a.symbols.get(name)
        if sym is None:
            candidates = [s.name for s in self.a.symbols.values() if s.kind in self.ctx.allowed]
            hint = did_you_mean(name, [*candidates, *ex.CONSTANTS])
            if name in ex.FUNCTIONS:
                hint = f"`{name}` is a function: call it as `{name}(...)`"
            elif name in UNITS:
                hint = f"`{name}` is a unit: write it after a number, e.g. `1 {name}`"
            self.a.error("undefined-name", f"undefined name `{name}`", e.span, hint)
            return e, None
        if sym.kind == "mode":
            hint = f"write `in {name}`" if self.ctx.properties else None
            self.a.error(
                "type",
                f"`{name}` is a mode, not a value; {self.ctx.what} "
                f"may read only {_kinds(self.ctx.allowed)}",
                e.span,
                hint,
            )
            return e, None
        if sym.kind not in self.ctx.allowed:
            code, why = self.ctx.reject(sym.kind)
            self.a.error(
                code, f"`{name}` is {KIND_WORDS[sym.kind]}, but {self.ctx.what} {why}", e.span
            )
            return e, None
        self.deps.add((sym.kind, name))
        typ: ir.Type | None = "real"
        if sym.kind in ("region", "event"):
            typ = "boolean"
        elif sym.kind == "let":
            typ = self.a.types.get(name)
        return ex.Ref(e.span, sym.kind, name), typ  # type: ignore[arg-type]

    def call(self, e: ex.Expr, fn: str, args: tuple[ex.Expr, ...]) -> tuple[ex.Expr, ir.Type]:
        resolved = tuple(self.expect(x, "real", f"the arguments of `{fn}`") for x in args)
        arity = ex.FUNCTIONS.get(fn)
        if arity is None:
            hint = did_you_mean(fn, ex.FUNCTIONS)
            if fn in self.a.symbols:
                hint = f"`{fn}` is {KIND_WORDS[self.a.symbols[fn].kind]}, not a function"
            self.a.error("undefined-name", f"unknown function `{fn}`", e.span, hint)
            return e, "real"
        lo, hi = (arity, arity) if isinstance(arity, int) else arity
        if not lo <= len(args) <= hi:
            want = str(lo) if lo == hi else f"{lo} to {hi}"
            self.a.error(
                "type",
                f"`{fn}` takes {want} argument{'s' if hi > 1 else ''}, not {len(args)}",
                e.span,
            )
        return ex.Call(e.span, fn, resolved), "real"

    def compare(
        self, e: ex.Expr, ops: tuple[ex.CompareOp, ...], xs: tuple[ex.Expr, ...]
    ) -> ex.Expr:
        operands = [self.expect(x, "real", "a comparison") for x in xs]
        pairs: list[ex.Expr] = [
            ex.Compare(e.span, (op,), (operands[i], operands[i + 1])) for i, op in enumerate(ops)
        ]
        out = pairs[0]
        for p in pairs[1:]:
            out = ex.And(e.span, out, p)
        return out

    def cond(
        self, e: ex.Expr, t: ex.Expr, c: ex.Expr, o: ex.Expr
    ) -> tuple[ex.Expr, ir.Type | None]:
        test = self.expect(c, "boolean", "the condition of `if`")
        then, t_type = self.visit(t)
        orelse, o_type = self.visit(o)
        if t_type and o_type and t_type != o_type:
            self.a.error(
                "type",
                f"the two branches of `if ... else` have different types ({t_type} and {o_type})",
                e.span,
            )
        return ex.Cond(e.span, then, test, orelse), t_type or o_type

    def in_mode(self, e: ex.InMode) -> ex.Expr:
        if not self.ctx.properties:
            self.a.error(
                "type", f"`in MODE` is allowed only in properties, not in {self.ctx.what}", e.span
            )
            return e
        sym = self.a.symbols.get(e.mode)
        if sym is None or sym.kind != "mode":
            modes = [s.name for s in self.a.symbols.values() if s.kind == "mode"]
            self.a.error(
                "undefined-name",
                f"unknown mode `{e.mode}`",
                e.mode_span,
                did_you_mean(e.mode, modes),
            )
        return e


# --- building the parts of the Model ------------------------------------------------------------


T = TypeVar("T")


def _of(a: Analysis, cls: type[T]) -> list[T]:
    """The declarations of one kind, in source order (listed once per analysis)."""
    if cls not in a.decls_of:
        a.decls_of[cls] = [d for d in a.tree.decls if isinstance(d, cls)]
    return a.decls_of[cls]  # type: ignore[return-value]


def build_model(a: Analysis, sha256: str) -> ir.Model:
    """Resolve every declaration into the Model (meaningful only if no error was reported)."""
    params, param_deps = _build_params(a)
    lets = _build_lets(a)
    states = tuple(ir.State(n.name, n.span) for d in _of(a, ast.StateDecl) for n in d.names)
    inputs = tuple(_build_input(a, d) for d in _of(a, ast.InputDecl))
    regions = _build_regions(a)
    events, event_order = _build_events(a)
    check_inlined_depth(a, lets, events)
    modes = _build_modes(a, inputs)
    return ir.Model(
        name=a.tree.name.name,
        description=a.tree.description,
        file=a.tree.file,
        source_sha256=sha256,
        params=params,
        agents=_build_agents(a, params, param_deps),
        requires=tuple(
            ir.Require(_resolve(a, d.expr, C_REQUIRE), d.span) for d in _of(a, ast.Require)
        ),
        period=_single_const(a, "period", ast.Period),
        accuracy=_single_const(a, "accuracy", ast.Accuracy),
        window=_window(a),
        distance=_distance(a),
        integration=_integration(a),
        states=states,
        inputs=inputs,
        pose=_build_pose(a),
        dynamics=_build_dynamics(a, states),
        lets=lets,
        regions=regions,
        events=events,
        event_order=event_order,
        modes=modes,
        initial_mode=_initial_mode(a, modes),
        rules=_build_rules(a, modes),
        visibility=_build_visibility(a, regions),
        tests=_build_tests(a),
        properties=tuple(_build_property(a, d) for d in _of(a, ast.PropertyDecl)),
    )


def _build_property(a: Analysis, d: ast.PropertyDecl) -> ir.Property:
    """A property, its bounded operators written out; refused if it looks too far ahead."""
    e = _resolve(a, d.expr, C_PROPERTY)
    if (ahead := tp.lookahead(e)) > tp.MAX_LOOKAHEAD:
        a.error(
            "bad-value",
            f"property `{d.name.name}` looks {ahead} periods ahead (the bounds of its `within`, "
            f"`until` and `next` add up); at most {tp.MAX_LOOKAHEAD} are allowed",
            d.name.span,
            "split it into several properties",
        )
    elif (size := tp.expanded_size(e)) > tp.MAX_EXPANDED:
        a.error(
            "bad-value",
            f"property `{d.name.name}` has {size} terms once its bounded operators are written "
            f"out; at most {tp.MAX_EXPANDED} are allowed",
            d.name.span,
            "split it into several properties, or lower the bounds of nested operators",
        )
    return ir.Property(d.name.name, e, d.span)


def _resolve(
    a: Analysis,
    e: ex.Expr,
    ctx: Context,
    deps: set[tuple[Kind, str]] | None = None,
    slot: tuple[Dim, str] | None = None,
) -> ex.Expr:
    """Resolve one expression in its context and check its dimensions (against the slot's, if it
    stands in one: `period` is a time)."""
    return _resolve_q(a, e, ctx, deps, slot)[0]


def _resolve_q(
    a: Analysis,
    e: ex.Expr,
    ctx: Context,
    deps: set[tuple[Kind, str]] | None = None,
    slot: tuple[Dim, str] | None = None,
    check: bool = True,
) -> tuple[ex.Expr, Quantity]:
    """`_resolve`, and the expression's dimension (None if unchecked)."""
    r = Resolver(a, ctx)
    out, _ = r(e)
    if deps is not None:
        deps |= r.deps
    if not check:
        return out, None
    return out, (a.dims.require(out, *slot) if slot else a.dims.of(out))


def _topological(
    a: Analysis, kind: str, items: Mapping[str, tuple[Span, set[str]]]
) -> list[str] | None:
    """Order definitions so each comes after what it reads; report a cycle as an error."""
    sorter = graphlib.TopologicalSorter({n: deps & items.keys() for n, (_, deps) in items.items()})
    try:
        return list(sorter.static_order())
    except graphlib.CycleError as err:
        cycle = err.args[1]
        first = cycle[0]
        path = " → ".join(f"`{n}`" for n in cycle)
        a.error(
            "cyclic-definition",
            f"{kind} `{first}` is defined in terms of itself: {path}",
            items[first][0],
            "break the cycle",
        )
        return None


def _build_params(a: Analysis) -> tuple[dict[str, ir.Param], dict[str, set[str]]]:
    raw: dict[str, ir.Param] = {}
    deps: dict[str, set[str]] = {}
    for d in _of(a, ast.ParamItem):
        if a.symbols.get(d.name.name, Symbol("", "", d.span)).span != d.name.span:
            continue  # a duplicate, already reported
        found: set[tuple[Kind, str]] = set()
        resolved, _ = _resolve_q(a, d.value, C_CONST, found, check=False)
        raw[d.name.name] = ir.Param(d.name.name, resolved, d.span)
        deps[d.name.name] = {n for k, n in found if k == "param"}
    order = _topological(a, "parameter", {n: (raw[n].span, deps[n]) for n in raw}) or list(raw)
    for n in order:  # each after the parameters it reads
        _know(a, n, a.dims.of(raw[n].expr), f"param {n} = {ex.unparse(raw[n].expr)}")
    return {n: raw[n] for n in order}, deps


def _build_lets(a: Analysis) -> dict[str, ir.Let]:
    decls = {d.name.name: d for d in _of(a, ast.Let)}
    deps = {n: {s for s in _names_in(d.expr) if _kind(a, s) == "let"} for n, d in decls.items()}
    order = _topological(a, "`let`", {n: (decls[n].span, deps[n]) for n in decls}) or list(decls)
    lets: dict[str, ir.Let] = {}
    for n in order:
        r = Resolver(a, C_LET)
        e, typ = r(decls[n].expr)
        a.types[n] = typ or "real"
        lets[n] = ir.Let(n, e, decls[n].span)
        _know(a, n, a.dims.of(e), f"let {n} = {ex.unparse(e)}")
    return lets


def _know(a: Analysis, name: str, q: Quantity, origin: str) -> None:
    """Record the dimension of a parameter, `let` or input, and where it comes from."""
    a.dims.known[name] = q
    a.dims.origin[name] = origin if len(origin) <= 60 else origin[:57] + "..."


def _names_in(e: ex.Expr) -> set[str]:
    return {n.id for n in e.walk() if isinstance(n, ex.Name)}


def _kind(a: Analysis, name: str) -> Kind | None:
    sym = a.symbols.get(name)
    return sym.kind if sym else None


def _build_input(a: Analysis, d: ast.InputDecl) -> ir.Input:
    """An input, and its dimension: that of the values of its domain (finite, or the bounds of an
    interval), which must fit each other."""
    written = list(d.domain or ()) + list(d.range or ())
    values = [_resolve_q(a, v, C_CONST) for v in written]
    q: Quantity = None
    for e, qv in values:
        if not fits(q, qv):
            msg = f"the values of input `{d.name.name}` are {describe(q)} and {describe(qv)}"
            a.error("dimension", msg, e.span, "the values of one input need one dimension")
        q = join(q, qv)
    shown = ", ".join(ex.unparse(e) for e, _ in values)
    if d.range is not None:
        lo, hi = (e for e, _ in values)
        _know(a, d.name.name, q, f"input {d.name.name} in {ex.unparse(lo)} .. {ex.unparse(hi)}")
        return ir.Input(d.name.name, None, d.span, (lo, hi))
    _know(a, d.name.name, q, f"input {d.name.name} in {{{shown}}}")
    domain = tuple(e for e, _ in values) if d.domain else None
    return ir.Input(d.name.name, domain, d.span)


def _build_regions(a: Analysis) -> dict[str, ir.Region]:
    out: dict[str, ir.Region] = {}
    for d in _of(a, ast.RegionDecl):
        s = d.shape
        shape: ir.Shape

        def ends(lo: ex.Expr, hi: ex.Expr, word: str, want: Dim) -> tuple[ex.Expr, ex.Expr]:
            slot = (want, f"a `{word}` bound")
            (e0, q0), (e1, q1) = (_resolve_q(a, e, C_CONST, slot=slot) for e in (lo, hi))
            return (_bearing(e0, q0), _bearing(e1, q1)) if want is ANGLE else (e0, e1)

        if isinstance(s, ast.Sector):
            shape = ir.Sector(
                *ends(s.r0, s.r1, "range", LENGTH), *ends(s.b0, s.b1, "bearing", ANGLE)
            )
        elif isinstance(s, ast.Disc):
            shape = ir.Disc(_resolve(a, s.radius, C_CONST, slot=(LENGTH, "a `radius`")))
        else:
            shape = ir.Box(*ends(s.a0, s.a1, "ahead", LENGTH), *ends(s.l0, s.l1, "left", LENGTH))
        filters = _build_filters(a, d, ends)
        if d.name.name not in out:
            out[d.name.name] = ir.Region(d.name.name, len(out), shape, d.span, filters)
    return out


def _bearing(resolved: ex.Expr, q: Quantity) -> ex.Expr:
    """A sector's bearing, in degrees as the checker and monitors read it. Written without a unit it
    is degrees as written (`30`); with one it is an angle in radians (`30 deg`, a parameter `w = 30
    deg`), converted: a number to the degrees written (`30`), anything else to `w * 180 / pi`. A
    bearing that reads `pi` converts by hand (`w * 180 / pi`, before units) and is as written."""
    e = resolved
    if q is None or any(isinstance(n, ex.Ref) and n.name == "pi" for n in resolved.walk()):
        return resolved
    sign, number = 1.0, resolved
    while isinstance(number, ex.Neg):
        sign, number = -sign, number.arg
    if isinstance(number, ex.Num) and number.unit == "deg":
        written = number.text.removesuffix(" deg")
        return ex.Num(e.span, sign * float(written), ("-" if sign < 0 else "") + written)
    degrees = ex.Arith(e.span, "*", resolved, ex.Num(e.span, 180.0, "180"))
    return ex.Arith(e.span, "/", degrees, ex.Ref(e.span, "constant", "pi"))


Ends = Callable[[ex.Expr, ex.Expr, str, Dim], tuple[ex.Expr, ex.Expr]]


def _build_filters(a: Analysis, d: ast.RegionDecl, ends: Ends) -> tuple[ir.Filter, ...]:
    """A region's occupant filters: at most one of each quantity; a band needs an altitude. A
    course interval is an angle read as a bearing interval is, a band a length."""
    out: list[ir.Filter] = []
    for f in d.filters:
        lo, hi = ends(f.lo, f.hi, f.quantity, ANGLE if f.quantity == "course" else LENGTH)
        if f.quantity == "height" and not _has_altitude(a):
            a.error(
                "missing-declaration",
                f"region `{d.name.name}` has a `height` band, but the pose has no altitude",
                f.span,
                "declare it in the pose, e.g. `pose x, y heading psi altitude z`",
            )
        if any(g.quantity == f.quantity for g in out):
            a.error(
                "syntax",
                f"region `{d.name.name}` has a second `{f.quantity}` interval",
                f.span,
                f"a region has at most one `{f.quantity}` interval; intersect the two by hand",
            )
            continue
        out.append(ir.Filter(f.quantity, lo, hi, f.span))
    return tuple(out)


def _has_altitude(a: Analysis) -> bool:
    pose = a.singles.get("pose")
    return isinstance(pose, ast.Pose) and pose.altitude is not None


def _build_events(a: Analysis) -> tuple[dict[str, ir.Event], tuple[str, ...]]:
    decls = {d.name.name: d for d in _of(a, ast.EventDecl)}
    deps = {n: {s for s in _names_in(d.expr) if _kind(a, s) == "event"} for n, d in decls.items()}
    order = _topological(a, "event", {n: (decls[n].span, deps[n]) for n in decls}) or list(decls)
    events = {n: ir.Event(n, _resolve(a, decls[n].expr, C_EVENT), decls[n].span) for n in order}
    return events, tuple(decls)


MAX_INLINED_DEPTH = 160


def _depth(e: ex.Expr, known: Mapping[tuple[str, str], int]) -> int:
    """Nesting depth of an expression with the lets and events it reads written out in place."""
    deepest, stack = 0, [(e, 1)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, ex.Ref):
            d += known.get((node.kind, node.name), 0)
        deepest = max(deepest, d)
        stack.extend((c, d + 1) for c in node.children())
    return deepest


def check_inlined_depth(
    a: Analysis, lets: Mapping[str, ir.Let], events: Mapping[str, ir.Event]
) -> None:
    """Refuse definitions that, written out, nest deeper than later stages can follow."""
    known: dict[tuple[str, str], int] = {}
    for kind, items in (("let", lets), ("event", events)):
        for name, item in items.items():  # dependency order
            known[(kind, name)] = _depth(item.expr, known)
            if known[(kind, name)] > MAX_INLINED_DEPTH:
                a.error(
                    "bad-value",
                    f"{kind} `{name}` nests {known[(kind, name)]} levels deep "
                    f"once the definitions it reads are written out (at most "
                    f"{MAX_INLINED_DEPTH})",
                    item.span,
                    "flatten the chain of definitions",
                )
                return


SLOTS: dict[str, tuple[Dim, str]] = {
    "period": (TIME, "the `period`"),
    "accuracy": (LENGTH, "the `accuracy`"),
}


def _single_const(a: Analysis, word: str, cls: type[ast.Period | ast.Accuracy]) -> ex.Expr:
    decl = a.singles.get(word)
    if isinstance(decl, cls):
        return _resolve(a, decl.expr, C_CONST, slot=SLOTS[word])
    a.error(
        "missing-declaration",
        f"the ruleset has no `{word}`",
        a.tree.name.span,
        f"add e.g. `{word} 1.0`",
    )
    return ex.Num(a.tree.span, 1.0)


def _window(a: Analysis) -> int:
    """`window N` → N, a whole number 1 … ir.MAX_WINDOW (default ir.DEFAULT_WINDOW)."""
    decl = a.singles.get("window")
    if not isinstance(decl, ast.Window):
        return ir.DEFAULT_WINDOW
    try:
        value = float(decl.value)
    except ValueError:
        value = math.nan
    if not (value.is_integer() and 1 <= value <= ir.MAX_WINDOW):
        a.error(
            "syntax",
            f"the window is {decl.value}; it is a whole number of periods, 1 … {ir.MAX_WINDOW}",
            decl.span,
            "e.g. `window 5`; `window 1` verifies each period alone",
        )
        return ir.DEFAULT_WINDOW
    return int(value)


def _distance(a: Analysis) -> str:
    """`distance NAME` → NAME, one of ir.DISTANCES (default ir.DEFAULT_DISTANCE)."""
    hint = (
        "`aligned` compares positions at the same sample times, `hausdorff` the sets of "
        "samples (eq. 9 of the paper)"
    )
    return _named(a, "distance", ast.Distance, ir.DISTANCES, ir.DEFAULT_DISTANCE, hint)


def _integration(a: Analysis) -> str:
    """`integration NAME` → NAME, one of ir.INTEGRATIONS (default ir.DEFAULT_INTEGRATION)."""
    hint = (
        "`controlled` predicts with fewer RK4 steps and an error estimate, `reference` "
        "with the RK4 of the simulated world (LANGUAGE.md §4, item 4)"
    )
    return _named(a, "integration", ast.Integration, ir.INTEGRATIONS, ir.DEFAULT_INTEGRATION, hint)


def _named(
    a: Analysis,
    key: str,
    kind: type[ast.Distance] | type[ast.Integration],
    names: tuple[str, ...],
    default: str,
    hint: str,
) -> str:
    """A declaration `KEY NAME` → NAME if it is one of ``names``, else a syntax error at the name
    (with ``hint``) and ``default``; ``default`` where the ruleset does not declare it."""
    decl = a.singles.get(key)
    if not isinstance(decl, kind):
        return default
    name: str = decl.name.name
    if name not in names:
        expected = " or ".join(f"`{d}`" for d in names)
        a.error("syntax", f"unknown {key} `{name}`; expected {expected}", decl.name.span, hint)
        return default
    return name


def _build_pose(a: Analysis) -> ir.Pose:
    decl = a.singles.get("pose")
    if not isinstance(decl, ast.Pose):
        a.error(
            "missing-declaration",
            "the ruleset has no `pose`",
            a.tree.name.span,
            "add e.g. `pose x, y heading psi`: regions are drawn in this frame",
        )
        zero = ex.Num(a.tree.span, 0.0)
        return ir.Pose(zero, zero, zero, a.tree.span)
    x, y = (
        _resolve(a, e, C_POSE, slot=(LENGTH, "a position of the pose")) for e in (decl.x, decl.y)
    )
    h = _resolve(a, decl.heading, C_POSE, slot=(ANGLE, "the heading of the pose"))
    z = None
    if decl.altitude is not None:
        z = _resolve(a, decl.altitude, C_POSE, slot=(LENGTH, "the altitude of the pose"))
    return ir.Pose(x, y, h, decl.span, z)


def _build_dynamics(a: Analysis, states: tuple[ir.State, ...]) -> dict[str, ex.Expr]:
    decl = a.singles.get("dynamics")
    equations = list(decl.equations) if isinstance(decl, ast.Dynamics) else []
    seen: dict[str, ast.Der] = {}
    for eq in equations:
        name = eq.state.name
        if _kind(a, name) != "state":
            what = f" (it is {KIND_WORDS[k]})" if (k := _kind(a, name)) else ""
            states_ = [s.name for s in states]
            a.error(
                "undefined-name",
                f"`der {name}`: `{name}` is not a state{what}",
                eq.state.span,
                did_you_mean(name, states_),
            )
        elif name in seen:
            a.error(
                "missing-dynamics",
                f"state `{name}` has a second `der` equation",
                eq.state.span,
                f"the first is at line {seen[name].span.line}; keep one",
            )
        else:
            seen[name] = eq
    for s in states:
        if s.name not in seen:
            where = "in the `dynamics` block" if decl else "(the ruleset has no `dynamics` block)"
            a.error(
                "missing-dynamics",
                f"state `{s.name}` has no `der {s.name} = ...` equation {where}",
                s.span,
            )
    return {s.name: _resolve(a, seen[s.name].expr, C_DYNAMICS) for s in states if s.name in seen}


def _build_modes(a: Analysis, inputs: tuple[ir.Input, ...]) -> dict[str, ir.Mode]:
    modes: dict[str, ir.Mode] = {}
    input_names = [i.name for i in inputs]
    for d in _of(a, ast.ModeDecl):
        decoder: dict[str, ex.Expr] = {}
        spans: dict[str, Span] = {}
        bounds: dict[str, tuple[ex.Expr, ex.Expr]] = {}
        for asg in d.assigns:
            n = asg.name.name
            if _kind(a, n) != "input":
                what = f"; it is {KIND_WORDS[k]}" if (k := _kind(a, n)) else ""
                a.error(
                    "undefined-name",
                    f"mode `{d.name.name}` assigns `{n}`, which is not an input{what}",
                    asg.name.span,
                    did_you_mean(n, input_names),
                )
            elif n in decoder:
                a.error(
                    "duplicate-name", f"mode `{d.name.name}` assigns `{n}` twice", asg.name.span
                )
            elif isinstance(asg, ast.Bound):
                lo, hi = (_decoder_value(a, d.name.name, n, e, "bounds") for e in (asg.lo, asg.hi))
                bounds[n] = (lo, hi)
                decoder[n] = laws.midpoint(lo, hi, asg.span)
                spans[n] = asg.span
            else:
                decoder[n] = _decoder_value(a, d.name.name, n, asg.expr)
                spans[n] = asg.span
        for i in inputs:
            if i.name not in decoder:
                a.error(
                    "unassigned-input",
                    f"mode `{d.name.name}` does not assign input `{i.name}`",
                    d.name.span,
                    f"add `{i.name} = ...` to its block",
                )
        if d.name.name not in modes:
            modes[d.name.name] = ir.Mode(
                d.name.name,
                d.initial,
                ir.frozen_map({i.name: decoder[i.name] for i in inputs if i.name in decoder}),
                d.span,
                ir.frozen_map(spans),
                ir.frozen_map({i.name: bounds[i.name] for i in inputs if i.name in bounds}),
            )
    return modes


def _decoder_value(a: Analysis, mode: str, name: str, e: ex.Expr, verb: str = "sets") -> ex.Expr:
    """A mode's value of an input (or a bound of it), which must fit the dimension of the input's
    domain."""
    resolved, q = _resolve_q(a, e, C_DECODER)
    want = a.dims.known.get(name)
    if not fits(q, want):
        a.error(
            "dimension",
            f"mode `{mode}` {verb} input `{name}` {'by' if verb == 'bounds' else 'to'} "
            f"{describe(q)}, but the input is "
            f"{describe(want)}",
            e.span,
            f"`{a.dims.origin[name]}`",
        )
    return resolved


def _initial_mode(a: Analysis, modes: Mapping[str, ir.Mode]) -> str:
    initial = [m for m in modes.values() if m.initial]
    if len(initial) == 1:
        return initial[0].name
    names = {d.name.name: d.name.span for d in _of(a, ast.ModeDecl)}
    if not modes:
        a.error(
            "initial-mode",
            "the ruleset declares no mode",
            a.tree.name.span,
            "add e.g. `mode Idle initial { ... }`",
        )
    elif not initial:
        first = next(iter(modes.values()))
        a.error(
            "initial-mode",
            "no mode is marked `initial`",
            names[first.name],
            f"write `mode {first.name} initial {{ ... }}`",
        )
    else:
        for m in initial[1:]:
            a.error(
                "initial-mode",
                f"mode `{m.name}` is a second initial mode (the first is `{initial[0].name}`)",
                names[m.name],
                "exactly one mode is initial",
            )
    return ""


def _mode_ref(a: Analysis, ident: ast.Ident, modes: Mapping[str, ir.Mode], role: str) -> bool:
    if ident.name in modes:
        return True
    k = _kind(a, ident.name)
    what = f" (`{ident.name}` is {KIND_WORDS[k]})" if k else ""
    a.error(
        "undefined-name",
        f"{role} names unknown mode `{ident.name}`{what}",
        ident.span,
        did_you_mean(ident.name, modes),
    )
    return False


def _build_rules(a: Analysis, modes: Mapping[str, ir.Mode]) -> tuple[ir.Rule, ...]:
    rules: list[ir.Rule] = []
    for d in _of(a, ast.RuleDecl):
        ok = _mode_ref(a, d.target, modes, "rule")
        if d.source is not None:
            ok = _mode_ref(a, d.source, modes, "rule") and ok
        guard = _resolve(a, d.guard, C_GUARD)
        if not ok:
            continue
        sources = (d.source.name,) if d.source else tuple(m for m in modes if m != d.target.name)
        rules.append(
            ir.Rule(
                len(rules), sources, d.source is None, d.target.name, guard, d.span, d.guard.span
            )
        )
    return tuple(rules)


def _build_visibility(a: Analysis, regions: Mapping[str, ir.Region]) -> ir.Visibility | None:
    decl = a.singles.get("visibility")
    if isinstance(decl, ast.SensorVisibility):
        fov = None
        if decl.fov is not None:
            fov = _resolve(a, decl.fov, C_CONST, slot=(ANGLE, "the field of view"))
        sensor = _resolve(a, decl.range, C_CONST, slot=(LENGTH, "the sensor range"))
        return ir.SensorVisibility(sensor, fov, decl.span)
    if not isinstance(decl, ast.TableVisibility):
        return None
    rows: dict[str, frozenset[str]] = {}
    for row in decl.rows:
        names = [row.region, *row.sees]
        for ident in names:
            if ident.name not in regions:
                a.error(
                    "undefined-name",
                    f"the visibility table names unknown region `{ident.name}`",
                    ident.span,
                    did_you_mean(ident.name, regions),
                )
        if row.region.name in rows:
            a.error(
                "duplicate-name",
                f"a second row `from {row.region.name}` in the visibility table",
                row.region.span,
            )
        rows[row.region.name] = frozenset(s.name for s in row.sees)
    return ir.TableVisibility(ir.frozen_map(rows), decl.span)


def _build_tests(a: Analysis) -> tuple[ir.Test, ...]:
    names = _TestNames(
        [x.name.name for x in _of(a, ast.AgentDecl)],
        {x.name.name for x in _of(a, ast.ModeDecl)},
        {x.name.name for x in _of(a, ast.RegionDecl)},
        {n.name for x in _of(a, ast.StateDecl) for n in x.names},
    )
    return tuple(_build_test(a, d, names) for d in _of(a, ast.TestDecl))


@dataclass(frozen=True)
class _TestNames:
    """What a test may name, listed once for all tests."""

    agents: list[str]
    modes: set[str]
    regions: set[str]
    states: set[str]


def _build_test(a: Analysis, d: ast.TestDecl, names: _TestNames) -> ir.Test:
    agents, modes, regions, states = names.agents, names.modes, names.regions, names.states
    agent = ir.DEFAULT_AGENT
    if d.agent is not None:
        agent = d.agent.name
        if agent not in agents and agent != ir.DEFAULT_AGENT:
            a.error(
                "undefined-name",
                f"test names unknown agent type `{agent}`",
                d.agent.span,
                did_you_mean(agent, agents),
            )
    for ident in (d.mode, d.expect):
        if ident.name not in modes:
            a.error(
                "undefined-name",
                f"test names unknown mode `{ident.name}`",
                ident.span,
                did_you_mean(ident.name, modes),
            )
    for ident in d.see:
        if ident.name not in regions:
            a.error(
                "undefined-name",
                f"test sees unknown region `{ident.name}`",
                ident.span,
                did_you_mean(ident.name, regions),
            )
    state: dict[str, ex.Expr] = {}
    for asg in d.state:
        if asg.name.name not in states:
            a.error(
                "undefined-name",
                f"test sets unknown state `{asg.name.name}`",
                asg.name.span,
                did_you_mean(asg.name.name, states),
            )
        state[asg.name.name] = _resolve(a, asg.expr, C_CONST)
    return ir.Test(
        d.description,
        agent,
        d.mode.name,
        frozenset(i.name for i in d.see),
        ir.frozen_map(state),
        d.expect.name,
        d.span,
    )


# --- agent types and values ---------------------------------------------------------------------


def _build_agents(
    a: Analysis, params: Mapping[str, ir.Param], deps: Mapping[str, set[str]]
) -> dict[str, ir.AgentType]:
    agents = {ir.DEFAULT_AGENT: _agent_values(a, ir.DEFAULT_AGENT, params, {}, deps, None)}
    for d in _of(a, ast.AgentDecl):
        overrides: dict[str, ex.Expr] = {}
        for asg in d.assigns:
            if asg.name.name not in params:
                a.error(
                    "undefined-name",
                    f"agent `{d.name.name}` overrides unknown parameter `{asg.name.name}`",
                    asg.name.span,
                    did_you_mean(asg.name.name, params),
                )
                continue
            if asg.name.name in overrides:
                a.error(
                    "duplicate-name",
                    f"agent `{d.name.name}` overrides `{asg.name.name}` twice",
                    asg.name.span,
                )
            overrides[asg.name.name] = _override(a, d.name.name, asg.name.name, asg.expr)
        if d.name.name not in agents:
            agents[d.name.name] = _agent_values(a, d.name.name, params, overrides, deps, d.span)
    return agents


def _override(a: Analysis, agent: str, name: str, e: ex.Expr) -> ex.Expr:
    """An agent type's value of a parameter, which must fit the dimension of its default."""
    resolved, q = _resolve_q(a, e, C_CONST)
    default = a.dims.known.get(name)
    if not fits(q, default):
        a.error(
            "dimension",
            f"agent `{agent}` sets `{name}` to {describe(q)}, but its default is "
            f"{describe(default)}",
            e.span,
            f"`{a.dims.origin[name]}`",
        )
    return resolved


def _agent_values(
    a: Analysis,
    name: str,
    params: Mapping[str, ir.Param],
    overrides: Mapping[str, ex.Expr],
    deps: Mapping[str, set[str]],
    span: Span | None,
) -> ir.AgentType:
    """Evaluate every parameter in dependency order, the agent's overrides in place of defaults."""
    exprs = {n: overrides.get(n, p.expr) for n, p in params.items()}
    graph = {n: {r.name for r in ex.refs(e, "param")} for n, e in exprs.items()}
    try:
        order = list(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError:
        if overrides:
            a.error(
                "cyclic-definition",
                f"the overrides of agent `{name}` make parameters depend on themselves",
                span,
            )
        return ir.AgentType(name, ir.frozen_map(), ir.frozen_map(), span)
    values: dict[str, float] = {}
    for n in order:
        if n not in exprs:
            continue
        values[n] = _const_value(a, exprs[n], values, f"parameter `{n}`", name)
    ordered = {n: values[n] for n in params if n in values}
    over = {n: values[n] for n in overrides if n in values}
    return ir.AgentType(name, ir.frozen_map(over), ir.frozen_map(ordered), span)


def _const_value(
    a: Analysis,
    e: ex.Expr,
    values: Mapping[str, float],
    what: str,
    agent: str,
    model: ir.Model | None = None,
) -> float:
    if any(isinstance(n, ex.Name) for n in e.walk()):
        return math.nan  # unresolved: already reported
    try:
        v = float(evaluate(e, Env(values, model)))
    except (KeyError, TypeError):
        return math.nan
    if not math.isfinite(v):
        a.agent_error(
            agent,
            "bad-value",
            f"{what} evaluates to {v}{AGENT}: `{ex.unparse(e)}`",
            e.span,
            "a constant must be a finite number",
        )
    return v


def check_values(a: Analysis, model: ir.Model) -> None:
    """Checks that need parameter values: requires, period and accuracy, input domains."""
    laws.check_structure(a, model)
    for agent in model.agents.values():
        vals = agent.values
        for req in model.requires:
            if not evaluate(req.expr, Env(vals)):
                shown = ", ".join(
                    f"{r.name} = {vals[r.name]:g}" for r in ex.refs(req.expr, "param")
                )
                a.agent_error(
                    agent.name,
                    "require-violated",
                    f"`require {ex.unparse(req.expr)}` does not hold{AGENT} ({shown})",
                    req.span,
                )
        for word, e in (("period", model.period), ("accuracy", model.accuracy)):
            v = _const_value(a, e, vals, f"`{word}`", agent.name)
            if math.isfinite(v) and v <= 0:
                message = f"`{word}` must be positive, not {v:g}{AGENT}"
                a.agent_error(agent.name, "bad-value", message, e.span)
        _check_input_domains(a, model, agent)
        laws.check_laws(a, model, agent)
        for what, e in _constant_exprs(model):
            _const_value(a, e, vals, what, agent.name, model)


def _constant_exprs(model: ir.Model) -> Iterable[tuple[str, ex.Expr]]:
    """Every constant expression besides parameters, period and accuracy, with what it is; then
    every infinite number written inside a larger expression (`clip(10, p, 1e999)`: Z3 has no
    value for it where `p` is free)."""
    checked: set[int] = set()
    for what, e in _constants(model):
        checked.add(id(e))
        yield what, e
    roots = [(f"parameter `{n}`", p.expr) for n, p in model.params.items()]
    roots += [("`period`", model.period), ("`accuracy`", model.accuracy)]
    roots += [(what.removeprefix("a constant in "), e) for what, e in _constants(model)]
    for where, root in roots + list(_expressions(model)):
        for n in root.walk():
            infinite = isinstance(n, ex.Num) and not math.isfinite(n.value)
            if infinite and n is not root and id(n) not in checked:
                checked.add(id(n))
                yield f"a number in {where}", n


def _constants(model: ir.Model) -> Iterable[tuple[str, ex.Expr]]:
    for r in model.regions.values():
        shape = r.shape
        parts = (
            (shape.radius,)
            if isinstance(shape, ir.Disc)
            else (
                (shape.r0, shape.r1, shape.b0, shape.b1)
                if isinstance(shape, ir.Sector)
                else (shape.a0, shape.a1, shape.l0, shape.l1)
            )
        )
        yield from ((f"a bound of region `{r.name}`", e) for e in parts)
        for f in r.filters:
            yield from ((f"a `{f.quantity}` bound of region `{r.name}`", e) for e in (f.lo, f.hi))
    for i in model.inputs:
        yield from ((f"a value of input `{i.name}`", e) for e in i.domain or ())
        yield from ((f"a bound of input `{i.name}`", e) for e in i.range or ())
    vis = model.visibility
    if isinstance(vis, ir.SensorVisibility):
        yield "the sensor range", vis.range
        if vis.fov is not None:
            yield "the field of view", vis.fov
    for t in model.tests:
        yield from ((f'state `{n}` of test "{t.description}"', e) for n, e in t.state.items())
    for where, whole in _expressions(model):
        for part in constant_parts(model, whole):
            yield (where if part is whole else f"a constant in {where}"), part


def _expressions(model: ir.Model) -> Iterable[tuple[str, ex.Expr]]:
    """Expressions that may read more than parameters, with what they are."""
    yield from (("a `require`", r.expr) for r in model.requires)
    yield from ((f"`let {n}`", v.expr) for n, v in model.lets.items())
    yield from ((f"event `{n}`", v.expr) for n, v in model.events.items())
    for r in model.rules:
        yield f"the guard of rule `{'*' if r.wildcard else r.sources[0]} -> {r.target}`", r.guard
    for m in model.modes.values():
        yield from (
            (f"`{i}` of mode `{m.name}`", e) for i, e in m.decoder.items() if i not in m.bounds
        )
        for i, (lo, hi) in m.bounds.items():
            yield from ((f"a bound of `{i}` in mode `{m.name}`", e) for e in (lo, hi))
    yield from ((f"`der {n}`", e) for n, e in model.dynamics.items())
    pose = model.pose
    yield from (("the pose", e) for e in (pose.x, pose.y, pose.heading, pose.altitude) if e)


def _check_input_domains(a: Analysis, model: ir.Model, agent: ir.AgentType) -> None:
    for inp in model.inputs:
        if inp.domain is None:
            continue
        domain = [float(evaluate(v, Env(agent.values))) for v in inp.domain]
        for mode in model.modes.values():
            if inp.name in mode.bounds:  # an interval on a finite domain: laws.check_structure
                continue
            for leaf in ex.leaves(mode.decoder[inp.name]):
                if any(r.kind not in ("param", "constant") for r in ex.refs(leaf)):
                    continue
                v = float(evaluate(leaf, Env(agent.values)))
                if not any(math.isclose(v, d, rel_tol=1e-9, abs_tol=1e-12) for d in domain):
                    shown = ", ".join(f"{d:g}" for d in domain)
                    text = ex.unparse(leaf)
                    value = "" if text == f"{v:g}" else f" = {v:g}"
                    a.agent_error(
                        agent.name,
                        "input-domain",
                        f"mode `{mode.name}` sets `{inp.name}` to `{text}`"
                        f"{value}, outside its domain {{{shown}}}{AGENT}",
                        leaf.span,
                    )
