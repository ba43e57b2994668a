"""Regions: Model → the lines of ``in_shapes``, ``region_distances``, ``region_max_distances`` and
``region_bounds``.

Each body first computes, once per point, what several regions read: the squared distance and
the bearing for membership; the distance, the bearing and the distance to each distinct straight
side (``ray_distance``) for boundary distances; the distance, the bearing of −o and the distance
to each distinct corner (``corner_distance``) for largest distances. Each region then tests or
combines them (the ``*_polar`` functions of :mod:`rulec.runtime.geometry`): the same numpy
operations on the same values as the per-region functions of the point, so the results are
bit-identical. Four sectors around an agent share one bearing and their four sides and corners.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from rulec import expr as ex
from rulec.codegen.layout import Doc, Group, comment_line, flat, statement
from rulec.codegen.printer import print_expr
from rulec.model import ir

if TYPE_CHECKING:
    from rulec.codegen.generate import Gen

I2 = "        "
BEARING = f"{I2}brg = _geo.bearing(rel) if brg is None else brg"
Column = Callable[[ir.Shape, list[Doc]], Doc]


def shape_text(s: ir.Shape) -> str:
    """A region shape in the rule language."""
    u = ex.unparse
    if isinstance(s, ir.Sector):
        return f"sector(range {u(s.r0)} .. {u(s.r1)}, bearing {u(s.b0)} .. {u(s.b1)})"
    if isinstance(s, ir.Disc):
        return f"disc(radius {u(s.radius)})"
    return f"box(ahead {u(s.a0)} .. {u(s.a1)}, left {u(s.l0)} .. {u(s.l1)})"


def shape_args(s: ir.Shape) -> tuple[str, list[ex.Expr]]:
    """The runtime geometry family of a shape and its bound expressions."""
    if isinstance(s, ir.Sector):
        return "sector", [s.r0, s.r1, s.b0, s.b1]
    if isinstance(s, ir.Disc):
        return "disc", [s.radius]
    return "box", [s.a0, s.a1, s.l0, s.l1]


@dataclass
class Shared:
    """Quantities computed once per point, each assigned at its first use, by its printed text."""

    prefix: str
    names: dict[str, str] = field(default_factory=dict)
    lines: list[str] = field(default_factory=list)

    def name(self, value: Doc) -> str:
        """The variable that holds ``value``."""
        key = flat(value)
        if key not in self.names:
            self.names[key] = f"{self.prefix}_{len(self.names)}"
            self.lines += statement(f"{self.names[key]} = ", value, I2)
        return self.names[key]


def _columns(
    g: Gen, dtype: str, head: list[str], column: Column, shared: Shared | None = None
) -> list[str]:
    """``head``, the shared quantities, then ``out[..., j]`` per region after its comment."""
    regions = list(g.model.regions.values())
    cols: list[str] = []
    for r in regions:
        doc = column(r.shape, [print_expr(b, g.scope) for b in shape_args(r.shape)[1]])
        cols.append(comment_line(I2, f"{r.name} {g.src.marker(r.span)}: {shape_text(r.shape)}"))
        cols += statement(f"out[..., {r.index}] = ", doc, I2)
    out = f"{I2}out = np.empty((*shape, {len(regions)}), dtype={dtype})"
    return [*head, *(shared.lines if shared else []), out, *cols]


def _head(g: Gen, radial: str, angular: str) -> list[str]:
    """What the regions' shapes read: ``radial`` for sectors and discs, ``angular`` for sectors."""
    kinds = {type(r.shape) for r in g.model.regions.values()}
    head = [f"{I2}{radial}"] if kinds & {ir.Sector, ir.Disc} else []
    return head + ([angular] if ir.Sector in kinds else [])


def in_shapes(g: Gen) -> list[str]:
    """``in_shapes``: the squared distance and the bearing once, then each region's test."""

    def column(s: ir.Shape, b: list[Doc]) -> Doc:
        if isinstance(s, ir.Sector):
            return Group("_geo.sector_contains_polar(", ("d2", "brg", *b), ")")
        if isinstance(s, ir.Disc):
            return Group("_geo.disc_contains_polar(", ("d2", *b), ")")
        return Group("_geo.box_contains(", ("rel", *b), ")")

    head = _head(g, "d2 = _geo.squared_norm(rel)", BEARING)
    return _columns(g, "bool", head, column)


def region_distances(g: Gen) -> list[str]:
    """``region_distances``: the distance, the bearing and each distinct side's distance once,
    then each region's."""
    sides = Shared("side")

    def column(s: ir.Shape, b: list[Doc]) -> Doc:
        if isinstance(s, ir.Sector):
            r0, r1, b0, b1 = b
            ray = [Group("_geo.ray_distance(", ("rel", a, r0, r1), ")") for a in (b0, b1)]
            s0, s1 = (sides.name(doc) for doc in ray)
            return Group("_geo.sector_boundary_distance_polar(", ("dist", "brg", *b, s0, s1), ")")
        if isinstance(s, ir.Disc):
            return Group("_geo.disc_boundary_distance_polar(", ("dist", *b), ")")
        return Group("_geo.box_boundary_distance(", ("rel", *b), ")")

    head = _head(g, "dist = _geo.norm(rel)", BEARING)
    return _columns(g, "float", head, column, sides)


def region_max_distances(g: Gen) -> list[str]:
    """``region_max_distances``: the distance, the bearing of −o and each distinct corner's
    distance once, then each region's."""
    corners = Shared("corner")

    def column(s: ir.Shape, b: list[Doc]) -> Doc:
        if isinstance(s, ir.Sector):
            r0, r1, b0, b1 = b
            cs = [
                corners.name(Group("_geo.corner_distance(", ("o", "h", rad, a, inner), ")"))
                for rad, inner in ((r0, "True"), (r1, "False"))
                for a in (b0, b1)
            ]
            return Group("_geo.sector_max_distance_polar(", ("h", "away", r1, b0, b1, *cs), ")")
        if isinstance(s, ir.Disc):
            return Group("_geo.disc_max_distance_polar(", ("h", *b), ")")
        return Group("_geo.box_max_distance(", ("o", *b), ")")

    away = f"{I2}away = _geo.bearing(-np.asarray(o, dtype=float))"
    return _columns(g, "float", _head(g, "h = _geo.norm(o)", away), column, corners)


def region_bounds(g: Gen) -> list[str]:
    """``region_bounds``: each region's bound expressions (as the functions above print them) in
    its row of the table, a disc's radius then zeros (:mod:`rulec.runtime.shapes` reads it)."""
    regions = list(g.model.regions.values())
    lines = [f"{I2}out = np.zeros((*np.shape(P)[:-1], {len(regions)}, 4))"]
    for r in regions:
        lines.append(comment_line(I2, f"{r.name} {g.src.marker(r.span)}: {shape_text(r.shape)}"))
        for k, b in enumerate(shape_args(r.shape)[1]):
            lines += statement(f"out[..., {r.index}, {k}] = ", print_expr(b, g.scope), I2)
    return lines
