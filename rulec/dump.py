"""Readable listings of the intermediate results (``rulec dump``)."""

from __future__ import annotations

import dataclasses
from typing import Any

from rulec.expr import Expr, unparse
from rulec.model import ir
from rulec.syntax import ast


def printable(text: str) -> str:
    """Text → the same with every control or invisible format character but newline and tab
    escaped as Python spells it (``\\x1b``, ``\\u202e``), so that printing it cannot move the
    cursor, recolour or clear a terminal. Idempotent."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() or ch in "\n\t" else _escape(ch) for ch in text)


def _escape(ch: str) -> str:
    code = ord(ch)
    if code < 0x100:
        return f"\\x{code:02x}"
    return f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"


def dump_ast(tree: ast.Ruleset) -> str:
    """AST → one line per declaration, in source order."""
    lines = [f"ruleset {tree.name.name}  # {printable(tree.file)}"]
    for d in tree.decls:
        fields = []
        for f in dataclasses.fields(d):
            if f.name in ("span", "source_span"):
                continue
            fields.append(f"{f.name}={_show(getattr(d, f.name))}")
        lines.append(f"{d.span.line:>4}  {type(d).__name__}({', '.join(fields)})")
    return "\n".join(lines)


def _show(v: Any) -> str:
    if isinstance(v, Expr):
        return unparse(v)
    if isinstance(v, ast.Ident):
        return v.name
    if isinstance(v, tuple):
        return "(" + ", ".join(_show(x) for x in v) + ")"
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        inner = ", ".join(
            f"{f.name}={_show(getattr(v, f.name))}"
            for f in dataclasses.fields(v)
            if f.name != "span"
        )
        return f"{type(v).__name__}({inner})"
    return repr(v)


def _shape(s: ir.Shape) -> str:
    if isinstance(s, ir.Sector):
        radii = f"range {unparse(s.r0)} .. {unparse(s.r1)}"
        return f"sector({radii}, bearing {unparse(s.b0)} .. {unparse(s.b1)})"
    if isinstance(s, ir.Disc):
        return f"disc(radius {unparse(s.radius)})"
    return f"box(ahead {unparse(s.a0)} .. {unparse(s.a1)}, left {unparse(s.l0)} .. {unparse(s.l1)})"


def _region(r: ir.Region) -> str:
    filters = "".join(f" {f.quantity} {unparse(f.lo)} .. {unparse(f.hi)}" for f in r.filters)
    return _shape(r.shape) + filters


def dump_model(m: ir.Model) -> str:
    """Model → a readable listing: every part with its resolved expressions and values."""
    out = [
        f"ruleset {m.name}: {printable(m.description)}" if m.description else f"ruleset {m.name}",
        f"  source  {printable(m.file)} (sha256 {m.source_sha256[:16]}...)",
    ]
    out.append("parameters (default" + "".join(f", {a}" for a in list(m.agents)[1:]) + ")")
    for p in m.params.values():
        vals = "  ".join(f"{a.values[p.name]:g}" for a in m.agents.values())
        out.append(f"  {p.name:<14} = {unparse(p.expr):<24} -> {vals}")
    out += [f"  require {unparse(req.expr)}" for req in m.requires]
    out.append(f"period {unparse(m.period)}   accuracy {unparse(m.accuracy)}")
    out.append(f"states  {', '.join(m.state_names)}")
    for i in m.inputs:
        dom = " in {" + ", ".join(unparse(v) for v in i.domain) + "}" if i.domain else ""
        dom += f" in {unparse(i.range[0])} .. {unparse(i.range[1])}" if i.range else ""
        out.append(f"input   {i.name}{dom}")
    altitude = "" if m.pose.altitude is None else f" altitude {unparse(m.pose.altitude)}"
    out.append(
        f"pose    ({unparse(m.pose.x)}, {unparse(m.pose.y)}) heading {unparse(m.pose.heading)}"
        + altitude
    )
    out.append("dynamics")
    out += [f"  der {s} = {unparse(e)}" for s, e in m.dynamics.items()]
    out += [f"let {n.name} = {unparse(n.expr)}" for n in m.lets.values()]
    out.append("regions (sub-events)")
    out += [f"  s{r.index} {r.name:<10} {_region(r)}" for r in m.regions.values()]
    out.append("events (encoder)")
    out += [f"  {n:<12} = {unparse(m.events[n].expr)}" for n in m.event_order]
    out.append("modes (decoder)")
    for mode in m.modes.values():
        mark = " initial" if mode.initial else ""
        laws = "; ".join(
            f"{k} in {unparse(mode.bounds[k][0])} .. {unparse(mode.bounds[k][1])}"
            if k in mode.bounds
            else f"{k} = {unparse(v)}"
            for k, v in mode.decoder.items()
        )
        mark += " (set-valued)" if mode.set_valued else ""
        out.append(f"  {mode.name}{mark}: {laws}")
    out.append("rules (automaton)")
    for r in m.rules:
        src = "*" if r.wildcard else r.sources[0]
        out.append(f"  r{r.index} line {r.span.line}: {src} -> {r.target} when {unparse(r.guard)}")
    if isinstance(m.visibility, ir.SensorVisibility):
        fov = f" fov {unparse(m.visibility.fov)}" if m.visibility.fov is not None else ""
        out.append(f"visibility sensor range {unparse(m.visibility.range)}{fov}")
    elif isinstance(m.visibility, ir.TableVisibility):
        out.append("visibility table")
        out += [f"  from {k} sees {', '.join(sorted(v))}" for k, v in m.visibility.rows.items()]
    for t in m.tests:
        see = f" see {', '.join(sorted(t.see))}" if t.see else ""
        name = printable(t.description)
        out.append(f'test "{name}": agent {t.agent} mode {t.mode}{see} expect {t.expect}')
    out += [f"property {p.name}: always {unparse(p.expr)}" for p in m.properties]
    return "\n".join(out)
