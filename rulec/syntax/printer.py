"""Print: AST → rules text in the canonical layout (``rulec fmt``).

Parsing the printed text gives back the same AST (spans aside): the round trip is a test.
Comments are not kept in the AST, so printing drops them; :mod:`rulec.syntax.fmt` carries them
over from the text.
"""

from __future__ import annotations

from rulec import expr as ex
from rulec.expr import _prec, unparse
from rulec.syntax import ast

WIDTH = 100  # a longer test block takes three lines; a longer formula is cut before `and`, `or`...
INDENT = 4  # ... and `implies`, each level of them indented by this much more

Line = tuple[str, ex.Expr | None, str | None]
"""A printed line: its text, and for a line that continues a formula, the operand it starts with
and the operator before that operand."""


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
    return "\n".join(text for text, _, _ in print_decl_lines(d))


def print_decl_lines(d: ast.Decl) -> list[Line]:
    """One declaration → its canonical lines; a formula too long for one line is cut."""
    match d:
        case ast.Require(expr=e):
            return _wrap("require ", e, 0, "")
        case ast.Let(name=n, expr=e):
            return _wrap(f"let {n.name} = ", e, 0, "")
        case ast.EventDecl(name=n, expr=e):
            return _wrap(f"event {n.name} = ", e, 0, "")
        case ast.RuleDecl(source=src, target=t, guard=g):
            return _wrap(f"rule {src.name if src else '*'} -> {t.name} when ", g, 0, "")
        case ast.PropertyDecl(name=n, expr=e) if not _atomic(e):
            return _wrap(f"property {n.name}: always (", e, 0, ")")
    return [(line, None, None) for line in _print_decl(d).split("\n")]


def _atomic(e: ex.Expr) -> bool:
    return isinstance(e, ex.Name | ex.Bool | ex.Num | ex.Call | ex.Next | ex.InMode)


def _chain(e: ex.Expr) -> tuple[str, list[tuple[ex.Expr, int]]] | None:
    """A formula as a chain of one operator (`a and b and c`): the operator, and the operands
    with the precedence each needs not to be parenthesised (as :func:`rulec.expr.unparse` does)."""
    operands: list[tuple[ex.Expr, int]] = []
    if isinstance(e, ex.And | ex.Or):
        kind, left, right = (
            type(e),
            (4 if isinstance(e, ex.And) else 3),
            5 if isinstance(e, ex.And) else 4,
        )
        while isinstance(e, kind):
            operands.insert(0, (e.right, right))
            e = e.left
        return ("and" if kind is ex.And else "or"), [(e, left), *operands]
    if isinstance(e, ex.Implies):
        while isinstance(e, ex.Implies):
            operands.append((e.left, 3))
            e = e.right
        return "implies", [*operands, (e, 2)]
    return None


def _wrap(
    head: str, e: ex.Expr, prec: int, tail: str, column: int = 0, depth: int = 0
) -> list[Line]:
    """``head``, the formula ``e`` (parenthesised if its precedence is below ``prec``) and ``tail``,
    on one line if it fits from ``column`` on, else cut before each operator of its chain."""
    text = unparse(e)
    parens = _prec(e) < prec
    one = head + (f"({text})" if parens else text) + tail
    chain = _chain(e)
    if column + len(one) <= WIDTH or chain is None:
        return [(one, None, None)]
    if parens:
        head, tail = head + "(", ")" + tail
    op, operands = chain
    inner = " " * (INDENT * (depth + 1))
    lines: list[Line] = []
    for i, (x, p) in enumerate(operands):
        end = tail if i == len(operands) - 1 else ""
        if i == 0:
            lines += _wrap(head, x, p, end, column, depth + 1)
            continue
        first, *rest = _wrap(f"{op} ", x, p, end, len(inner), depth + 1)
        lines.append((inner + first[0], x, op))
        lines += rest
    return lines


def _print_decl(d: ast.Decl) -> str:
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
        case ast.Window(value=v):
            return f"window {v}"
        case ast.Distance(name=n):
            return f"distance {n.name}"
        case ast.Integration(name=n):
            return f"integration {n.name}"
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
            return f"property {n.name}: always " + (u(e) if _atomic(e) else f"({u(e)})")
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
