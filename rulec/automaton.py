"""Automaton: Model → the mode automaton as a networkx graph, and its drawings.

``build_automaton`` → a ``MultiDiGraph``: a node per mode (``initial``, ``span``), an edge per
rule and mode it leaves, keyed by the rule's index (``rule``, ``guard``: its text, ``span``,
``wildcard``). ``to_dot`` → Graphviz text, a ``*`` rule drawn once from a ``*`` node;
``write_graph`` → the DOT file always, and SVG or PNG by the output's extension: through Graphviz
``dot`` when it is on PATH, else drawn with matplotlib (Agg backend).
"""

from __future__ import annotations

import math
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx

from rulec.expr import unparse
from rulec.model.ir import Model

IMAGE_FORMATS = ("svg", "png", "pdf")
START, ANY = "(start)", "(any)"  # not identifiers, so no mode has these names


def build_automaton(model: Model) -> nx.MultiDiGraph:
    """Model → modes and rules as a multigraph (see the module docstring)."""
    graph = nx.MultiDiGraph(name=model.name)
    for mode in model.modes.values():
        graph.add_node(mode.name, initial=mode.initial, span=mode.span)
    for rule in model.rules:
        for source in rule.sources:
            graph.add_edge(
                source,
                rule.target,
                key=rule.index,
                rule=rule.index,
                guard=unparse(rule.guard),
                span=rule.span,
                wildcard=rule.wildcard,
            )
    return graph


@dataclass(frozen=True)
class Arrow:
    """One drawn arrow: a rule from one mode, or a ``*`` rule once from ``ANY``."""

    source: str
    target: str
    guard: str
    line: int
    wildcard: bool


def arrows(graph: nx.MultiDiGraph) -> list[Arrow]:
    """The edges to draw, a ``*`` rule once, in rule order."""
    out: dict[tuple[int, str], Arrow] = {}
    for source, target, data in graph.edges(data=True):
        origin = ANY if data["wildcard"] else source
        out.setdefault(
            (data["rule"], origin),
            Arrow(origin, target, data["guard"], data["span"].line, data["wildcard"]),
        )
    return [out[k] for k in sorted(out)]


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'


def to_dot(graph: nx.MultiDiGraph) -> str:
    """The automaton → Graphviz DOT: the initial mode double-circled with an entry arrow."""
    lines = [
        f"digraph {_quote(graph.graph.get('name', 'automaton'))} {{",
        "  rankdir=LR;",
        '  node [shape=ellipse, fontname="Helvetica"];',
        '  edge [fontname="Helvetica", fontsize=10];',
        f'  {_quote(START)} [shape=point, label=""];',
    ]
    drawn = arrows(graph)
    if any(a.wildcard for a in drawn):
        lines.append(f'  {_quote(ANY)} [shape=plaintext, label="*"];')
    for name, data in graph.nodes(data=True):
        extra = ", peripheries=2" if data["initial"] else ""
        lines.append(f"  {_quote(name)} [label={_quote(name)}{extra}];")
        if data["initial"]:
            lines.append(f"  {_quote(START)} -> {_quote(name)};")
    for a in drawn:
        style = ", style=dashed" if a.wildcard else ""
        lines.append(
            f"  {_quote(a.source)} -> {_quote(a.target)} [label={_quote(a.guard)}, "
            f'tooltip="line {a.line}"{style}];'
        )
    return "\n".join([*lines, "}"]) + "\n"


GRAPH_FORMATS = ("dot", *IMAGE_FORMATS)
NO_GRAPHVIZ = (
    "drawn with matplotlib: Graphviz `dot` is not on PATH (install Graphviz for its layout, "
    "or write a .dot file)"
)


def write_graph(model: Model, out: str | Path) -> tuple[list[Path], str]:
    """A Model and an output path (.dot, .svg, .png or .pdf) → the one file written (the format
    its suffix names, nothing beside it), and how it was drawn: DOT text as it is; an image with
    Graphviz `dot` when it is on PATH, else with matplotlib, which the text then says."""
    out = Path(out)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in GRAPH_FORMATS:
        raise ValueError(f"unknown output format `{out.suffix}`: use .dot, .svg, .png or .pdf")
    graph = build_automaton(model)
    dot = to_dot(graph)
    if fmt == "dot":
        out.write_text(dot, encoding="utf-8")
        return [out], "for Graphviz"
    if shutil.which("dot") and _graphviz(dot, out, fmt):
        return [out], "drawn with Graphviz"
    draw(graph, out, fmt)
    return [out], NO_GRAPHVIZ


def _graphviz(dot: str, out: Path, fmt: str) -> bool:
    try:
        done = subprocess.run(
            ["dot", f"-T{fmt}", "-o", str(out)],
            input=dot.encode(),
            capture_output=True,
            timeout=60,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


# --- drawing with matplotlib --------------------------------------------------------------------


def layout(graph: nx.MultiDiGraph) -> dict[str, tuple[float, float]]:
    """Modes on a circle, the initial one on the left; ``*`` in the middle."""
    names = list(graph.nodes)
    first = next((i for i, n in enumerate(names) if graph.nodes[n]["initial"]), 0)
    names = names[first:] + names[:first]
    pos = {
        n: (-math.cos(2 * math.pi * i / len(names)), math.sin(2 * math.pi * i / len(names)))
        for i, n in enumerate(names)
    }
    if len(names) == 1:
        pos[names[0]] = (0.0, 0.0)
    pos[ANY] = (0.0, 0.0) if len(names) > 1 else (0.0, 0.8)
    return pos


def draw(graph: nx.MultiDiGraph, out: Path, fmt: str) -> None:
    """Draw the automaton with matplotlib into an SVG, PNG or PDF file."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    pos = layout(graph)
    fig, ax = plt.subplots(figsize=(8, 8))
    ax.set_axis_off()
    ax.set_aspect("equal")
    ax.set_xlim(-1.6, 1.6)
    ax.set_ylim(-1.6, 1.6)
    drawn = arrows(graph)
    for k, a in enumerate(drawn):
        twins = [b for b in drawn[:k] if {b.source, b.target} == {a.source, a.target}]
        _draw_arrow(ax, pos, a, 0.15 + 0.18 * len(twins))
    for name, data in graph.nodes(data=True):
        _draw_mode(ax, pos[name], name, data["initial"])
    if any(a.wildcard for a in drawn):
        ax.text(*pos[ANY], "*", ha="center", va="center", fontsize=18)
    ax.set_title(f"{graph.graph.get('name', '')}: modes and rules")
    fig.savefig(out, format=fmt, bbox_inches="tight", metadata=_metadata(fmt))
    plt.close(fig)


def _metadata(fmt: str) -> dict[str, Any]:
    return {"Date": None} if fmt == "svg" else {"CreationDate": None} if fmt == "pdf" else {}


def _draw_mode(ax: Any, at: tuple[float, float], name: str, initial: bool) -> None:
    from matplotlib.patches import Circle, FancyArrowPatch

    ax.add_patch(Circle(at, 0.16, facecolor="white", edgecolor="black", lw=1.5, zorder=3))
    if initial:
        ax.add_patch(Circle(at, 0.13, fill=False, edgecolor="black", lw=1.0, zorder=4))
        start = (at[0] - 0.45, at[1])
        ax.add_patch(
            FancyArrowPatch(
                start, (at[0] - 0.16, at[1]), arrowstyle="-|>", mutation_scale=14, zorder=3
            )
        )
    ax.text(*at, name, ha="center", va="center", fontsize=9, zorder=5)


def _draw_arrow(ax: Any, pos: dict[str, tuple[float, float]], a: Arrow, rad: float) -> None:
    from matplotlib.patches import FancyArrowPatch

    (x1, y1), (x2, y2) = pos[a.source], pos[a.target]
    style = "--" if a.wildcard else "-"
    if a.source == a.target:
        ax.add_patch(
            FancyArrowPatch(
                (x1 - 0.08, y1 + 0.14),
                (x1 + 0.08, y1 + 0.14),
                connectionstyle="arc3,rad=-1.8",
                arrowstyle="-|>",
                mutation_scale=12,
                linestyle=style,
                zorder=2,
            )
        )
        ax.text(x1, y1 + 0.42, a.guard, ha="center", fontsize=7, zorder=6)
        return
    ax.add_patch(
        FancyArrowPatch(
            (x1, y1),
            (x2, y2),
            connectionstyle=f"arc3,rad={rad}",
            arrowstyle="-|>",
            mutation_scale=12,
            shrinkA=18,
            shrinkB=18,
            linestyle=style,
            zorder=2,
        )
    )
    mx, my = (x1 + x2) / 2 + rad * (y2 - y1) / 2, (y1 + y2) / 2 - rad * (x2 - x1) / 2
    ax.text(
        mx,
        my,
        a.guard,
        ha="center",
        va="center",
        fontsize=7,
        zorder=6,
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
    )
