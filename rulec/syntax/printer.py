"""Print: AST → rules text in the canonical layout (``rulec fmt``).

Parsing the printed text gives back the same AST (spans aside): the round trip is a test.
Comments are not kept in the AST, so printing drops them; :mod:`rulec.syntax.fmt` carries them
over from the text.
"""

from __future__ import annotations

from rulec import expr as ex
from rulec.expr import unparse
from rulec.syntax import ast

WIDTH = 100  # a test block longer than this is written over three lines


def _str(text: str) -> str:
    """A string literal of the language: only `\\` and `"` are escaped."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _shape(s: ast.Shape) -> str:
    u = unparse
    if isinstance(s, ast.Sector):
        return f"sector(range {u(s.r0)} .. {u(s.r1)}, bearing {u(s.b0)} .. {u(s.b1)})"
    if isinstance(s, ast.Disc):
        return f"disc(radius {u(s.radius)})"
    return f"box(ahead {u(s.a0)} .. {u(s.a1)}, left {u(s.l0)} .. {u(s.l1)})"


def _block(head: str, items: list[str]) -> str:
    if not items:
        return f"{head} {{ }}"
    return head + " {\n" + "".join(f"  {i}\n" for i in items) + "}"


def print_decl(d: ast.Decl) -> str:
    """One declaration → its canonical text."""
    u = unparse
    match d:
        case ast.ParamItem(name=n, value=v):
            return f"param {n.name} = {u(v)}"
        case ast.Require(expr=e):
            return f"require {u(e)}"
        case ast.Period(expr=e):
            return f"period {u(e)}"
        case ast.Accuracy(expr=e):
            return f"accuracy {u(e)}"
        case ast.StateDecl(names=ns):
            return "state " + ", ".join(n.name for n in ns)
        case ast.InputDecl(name=n, range=(lo, hi)):
            return f"input {n.name} in {u(lo)} .. {u(hi)}"
        case ast.InputDecl(name=n, domain=dom):
            return f"input {n.name}" + (" in {" + ", ".join(u(v) for v in dom) + "}" if dom else "")
        case ast.Pose(x=x, y=y, heading=h, altitude=z):
            return f"pose {u(x)}, {u(y)} heading {u(h)}" + (f" altitude {u(z)}" if z else "")
        case ast.Dynamics(equations=eqs):
            return _block("dynamics", [f"der {e.state.name} = {u(e.expr)}" for e in eqs])
        case ast.Let(name=n, expr=e):
            return f"let {n.name} = {u(e)}"
        case ast.RegionDecl(name=n, shape=s, filters=fs):
            return f"region {n.name} = {_shape(s)}" + "".join(
                f" {f.quantity} {u(f.lo)} .. {u(f.hi)}" for f in fs
            )
        case ast.EventDecl(name=n, expr=e):
            return f"event {n.name} = {u(e)}"
        case ast.ModeDecl(name=n, initial=init, assigns=asg):
            head = f"mode {n.name}" + (" initial" if init else "")
            return _block(head, [_law(a) for a in asg])
        case ast.RuleDecl(source=src, target=t, guard=g):
            return f"rule {src.name if src else '*'} -> {t.name} when {u(g)}"
        case ast.SensorVisibility(range=r, fov=f):
            return "visibility { sensor range " + u(r) + (f" fov {u(f)}" if f else "") + " }"
        case ast.TableVisibility(rows=rows):
            lines = [f"from {r.region.name} sees {', '.join(s.name for s in r.sees)}" for r in rows]
            return _block("visibility table", lines)
        case ast.AgentDecl(name=n, assigns=asg):
            return _block(f"agent {n.name}", [f"{a.name.name} = {u(a.expr)}" for a in asg])
        case ast.TestDecl():
            return _print_test(d)
        case ast.PropertyDecl(name=n, expr=e):
            atomic = isinstance(e, ex.Name | ex.Bool | ex.Num | ex.Call | ex.Next | ex.InMode)
            return f"property {n.name}: always " + (u(e) if atomic else f"({u(e)})")
    raise TypeError(f"cannot print {type(d).__name__}")


def _law(a: ast.Assign | ast.Bound) -> str:
    if isinstance(a, ast.Bound):
        return f"{a.name.name} in {unparse(a.lo)} .. {unparse(a.hi)}"
    return f"{a.name.name} = {unparse(a.expr)}"


def _print_test(t: ast.TestDecl) -> str:
    parts = [f"agent {t.agent.name}"] if t.agent else []
    parts.append(f"mode {t.mode.name}")
    if t.see:
        parts.append("see " + ", ".join(s.name for s in t.see))
    if t.state:
        parts.append("state " + ", ".join(f"{a.name.name} = {unparse(a.expr)}" for a in t.state))
    parts.append(f"expect {t.expect.name}")
    head = f"test {_str(t.description)}"
    line = f"{head} {{ {' '.join(parts)} }}"
    return line if len(line) <= WIDTH else _block(head, [" ".join(parts)])


def print_params(items: list[ast.ParamItem]) -> str:
    """Parameters declared together → `param a = 1, b = 2`."""
    return "param " + ", ".join(f"{p.name.name} = {unparse(p.value)}" for p in items)


def print_header(tree: ast.Ruleset) -> str:
    """The first line: `ruleset NAME "description"`."""
    return f"ruleset {tree.name.name}" + (f" {_str(tree.description)}" if tree.description else "")


def print_ruleset(tree: ast.Ruleset) -> str:
    """AST → the whole file's canonical text."""
    return "\n".join([print_header(tree), *(print_decl(d) for d in tree.decls)]) + "\n"
