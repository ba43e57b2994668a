"""Kernels: Model → the integration kernels of a monitor (template inputs of ``core.py``).

Two printings of one closed loop ``f(q, G(q, mode))`` per mode:

- ``fields``: numpy functions over one contiguous array per state (``Q[j]``, shape (B,)) and the
  parameters transposed (``P[j]``, (B,)), run by :func:`rulec.runtime.integrate.rk4_modes` for the
  rows of that mode only; the operations and their order are those of the batch ``decode`` and
  ``dynamics``, so the samples are the same bits.
- ``row_laws``: the body of the scalar row kernel ``_rows`` (compiled by numba, see
  :mod:`~rulec.codegen.rows`): the row's mode picks its law, then the dynamics.
- ``lane_laws``: the stage of the lanes kernel ``_lanes`` (see :mod:`~rulec.codegen.lanes`): the
  block's mode picks a loop over its rows, each computing that mode's law and the dynamics.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from rulec import expr as ex
from rulec.codegen.lanes import LaneEmitter
from rulec.codegen.layout import Doc, comment_line, statement
from rulec.codegen.names import local
from rulec.codegen.printer import Scope, is_literal, let_doc, literal, needed, print_expr
from rulec.codegen.rows import Emitter
from rulec.model.evaluate import Env, evaluate

if TYPE_CHECKING:
    from rulec.codegen.generate import Gen

I1, I2 = "    ", "        "
ROW_INDENT = " " * 20  # inside ``for j in range(rows):`` of a stage of the row kernel
LANE_INDENT = " " * 16  # inside ``for stage in range(4):`` of the lanes kernel


def field_scope(g: Gen) -> Scope:
    """Names as rows of per-state and per-parameter arrays: ``Q[j]``, ``P[j]``, ``U[j]``; the
    non-smooth operations record their branches to ``K`` (rulec.runtime.branches)."""
    s = g.scope
    return Scope(s.params, s.states, s.inputs, s.regions, batch=False, branches=True)


def row_scope(g: Gen) -> Scope:
    """Names as scalars of the row kernel: ``p[j]``, ``a_j`` (the stage's state), ``u_j``."""
    s = g.scope
    return Scope(s.params, s.states, s.inputs, s.regions, "p", "a", "u", batch=False)


def _value(e: ex.Expr, scope: Scope) -> Doc:
    """A law's value: a literal one as a numpy float (its arithmetic then IEEE, as an array's)."""
    if is_literal(e):
        return f"np.float64({literal(float(evaluate(e, Env({}))))})"
    return print_expr(e, scope)


def _prologue(g: Gen, exprs: list[ex.Expr], scope: Scope, indent: str) -> list[str]:
    lets, events = needed(g.model, exprs)
    out: list[str] = []
    for n in lets:
        out.append(f"{indent}# let {n} {g.src.marker(g.model.lets[n].span)}")
        out += statement(f"{local('let', n)} = ", let_doc(g.model.lets[n].expr, scope), indent)
    for n in events:
        out.append(f"{indent}# event {n} {g.src.marker(g.model.events[n].span)}")
        out += statement(
            f"{local('event', n)} = ", print_expr(g.model.events[n].expr, scope), indent
        )
    return out


def fields(g: Gen) -> list[dict[str, str]]:
    """Per mode: the name, mode, marker and body of its numpy closed loop ``_field_MODE``."""
    scope, m = field_scope(g), g.model
    out = []
    for mode in m.modes.values():
        law = [mode.decoder[n] for n in m.input_names]
        lines = _prologue(g, law, scope, I1)
        lines += _tuple(
            "U",
            [
                (f"{n} {g.src.marker(mode.assign_spans.get(n, mode.span))}", _value(e, scope))
                for n, e in zip(m.input_names, law, strict=True)
            ],
        )
        rates = list(m.dynamics.values())
        lines += _prologue(g, rates, scope, I1)
        lines += _tuple(
            "return ",
            [(f"der {s} {g.src.marker(e.span)}", _value(e, scope)) for s, e in m.dynamics.items()],
        )
        name = f"_field_{mode.name}"
        out.append(
            {
                "name": name,
                "mode": mode.name,
                "marker": g.src.marker(mode.span),
                "body": "\n".join(lines),
            }
        )
    return out


def _tuple(head: str, items: list[tuple[str, Doc]]) -> list[str]:
    """``head (item, ...)`` one item a line, each after its comment (``head`` ``U =`` or
    ``return``)."""
    target = head if head.endswith(" ") else f"{head} = "
    out = [f"{I1}{target}("]
    for note, doc in items:
        out.append(comment_line(I2, note))
        out += statement("", doc, I2, ",")
    return [*out, f"{I1})"]


def field_table(g: Gen) -> str:
    from rulec.codegen.generate import block, tuple_lines

    return block(tuple_lines("_FIELDS", [f"_field_{m}" for m in g.model.modes]))


def row_laws(g: Gen) -> tuple[str, int]:
    """The stage of the row kernel for row ``j`` of the block: the states ``a_j`` read from the
    block, ``u_j`` from the law of mode ``m``, ``d_j`` = f(a, u), then the RK4 sums ``acc`` and
    the next stage's states ``a`` written back (the operations of ``rk4_modes``, in its order);
    and the number of branch-code slots its non-smooth operations use (Emitter.note)."""
    m, scope = g.model, row_scope(g)
    counter, slots = [0], [0]
    lines: list[str] = []
    modes = list(m.modes.values())
    for k, mode in enumerate(modes):
        last = k == len(modes) - 1 and k > 0  # a mode index was checked by rk4_rows
        lines.append(
            f"{ROW_INDENT}else:" if last else f"{ROW_INDENT}{'elif' if k else 'if'} m == {k}:"
        )
        lines.append(comment_line(ROW_INDENT + I1, f"{mode.name} {g.src.marker(mode.span)}"))
        em = Emitter(scope, ROW_INDENT + I1, lines, counter, slots)
        law = [mode.decoder[n] for n in m.input_names]
        _row_prologue(g, em, law)
        for j, (n, e) in enumerate(zip(m.input_names, law, strict=True)):
            lines.append(
                comment_line(em.indent, f"{n} {g.src.marker(mode.assign_spans.get(n, mode.span))}")
            )
            em.assign(f"u_{j}", e)
        if not law:
            lines.append(f"{em.indent}pass")
    em = Emitter(scope, ROW_INDENT, lines, counter, slots)
    _row_prologue(g, em, list(m.dynamics.values()))
    for j, (s, e) in enumerate(m.dynamics.items()):
        lines.append(comment_line(ROW_INDENT, f"der {s} {g.src.marker(e.span)}"))
        em.assign(f"d_{j}", e)
    used = states_read(lines)
    loads = [f"{ROW_INDENT}a_{s} = a[{s}, j]" for s in used]  # the states the laws read
    if slots[0]:  # Emitter.note compares the branch codes with the row's first evaluation's
        loads.append(f"{ROW_INDENT}first_eval = k == 0 and stage == 0")
    return "\n".join(loads + lines + _row_sums(len(m.dynamics))), slots[0]


def _row_sums(n_states: int) -> list[str]:
    """k1 + 2 k2 + 2 k3 + k4 summed into ``acc`` and the next stage's states into ``a``."""
    i, j = ROW_INDENT, ROW_INDENT + I1
    states = range(n_states)
    if not n_states:  # a ruleset without states: nothing to sum
        return []
    return [
        f"{i}if stage == 0:",
        *[f"{j}acc[{s}, j] = d_{s}" for s in states],
        f"{i}elif stage == 3:",
        *[f"{j}acc[{s}, j] = acc[{s}, j] + d_{s}" for s in states],
        f"{i}else:",
        *[f"{j}acc[{s}, j] = acc[{s}, j] + 2 * d_{s}" for s in states],
        *[f"{i}a[{s}, j] = q[{s}, j] + step * d_{s}" for s in states],
    ]


def _row_prologue(g: Gen, em: Emitter, exprs: list[ex.Expr]) -> None:
    lets, events = needed(g.model, exprs)
    for n in lets:
        em.lines.append(f"{em.indent}# let {n} {g.src.marker(g.model.lets[n].span)}")
        em.assign(local("let", n), g.model.lets[n].expr)
    for n in events:
        em.lines.append(f"{em.indent}# event {n} {g.src.marker(g.model.events[n].span)}")
        em.assign(local("event", n), g.model.events[n].expr)


def lane_laws(g: Gen) -> str:
    """The stage of the lanes kernel: for the block's mode ``m``, a loop over its ``n`` rows
    ``j`` reading the states ``a_j`` from ``a``, the law ``u_j`` and the derivatives into ``d``
    (the row kernel's operations, :mod:`~rulec.codegen.lanes`); a row where a function left its
    domain has ``ok[j]`` cleared."""
    m, scope = g.model, row_scope(g)  # parameters as p[i, j]: LaneEmitter
    counter, slots = [0], [0]
    out: list[str] = []
    inner = LANE_INDENT + I2
    for k, mode in enumerate(m.modes.values()):
        lines: list[str] = []
        em = LaneEmitter(scope, inner, lines, counter, slots)
        law = [mode.decoder[n] for n in m.input_names]
        lines.append(comment_line(inner, f"{mode.name} {g.src.marker(mode.span)}"))
        _row_prologue(g, em, law)
        for i, (n, e) in enumerate(zip(m.input_names, law, strict=True)):
            lines.append(
                comment_line(inner, f"{n} {g.src.marker(mode.assign_spans.get(n, mode.span))}")
            )
            em.assign(f"u_{i}", e)
        _row_prologue(g, em, list(m.dynamics.values()))
        for i, (s, e) in enumerate(m.dynamics.items()):
            lines.append(comment_line(inner, f"der {s} {g.src.marker(e.span)}"))
            em.assign(f"d_{i}", e)
        used = states_read(lines)
        checked = "ok_ = ok_" in code("\n".join(lines))
        out.append(f"{LANE_INDENT}{'elif' if k else 'if'} m == {k}:")
        out.append(f"{LANE_INDENT}{I1}for j in range(n):")
        out += [f"{inner}a_{s} = a[{s}, j]" for s in used]
        out += [f"{inner}ok_ = True"] if checked else []
        out += lines
        out += [f"{inner}d[{s}, j] = d_{s}" for s in range(len(m.dynamics))]
        out += [f"{inner}ok[j] = ok[j] & ok_"] if checked else []
        out += [f"{inner}pass"] if not used and not m.dynamics else []
    return "\n".join(out)


def code(text: str) -> str:
    """Generated statements without their comments (which name source files)."""
    return "\n".join(line.split("#")[0] for line in text.splitlines())


def states_read(lines: list[str]) -> list[int]:
    """The states ``a_j`` that generated statements read, by index."""
    return sorted({int(x) for x in re.findall(r"\ba_(\d+)\b", code("\n".join(lines)))})
