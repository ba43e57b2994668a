"""Witness: region facts and witness points, on a Z3 solver of their own (pure geometry).

``initial_facts`` → the facts derived up front between the regions the rules read: an empty region
is never occupied (``s_A → false``), and A ⊆ B gives ``s_A → s_B`` (disjointness gives nothing: two
agents may occupy two disjoint regions). ``witness`` → for one occupied region and the regions that
must stay empty, a point in the first and in none of the others, or the subset of the others that
covers it (a new fact ``s_A → s_B1 ∨ … ∨ s_Bn``), or None when Z3 cannot tell.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import z3

from rulec import expr as ex
from rulec.checker import geometry as geo
from rulec.checker.encode import Encoder, Term, Valuation, num, region_exprs, to_float
from rulec.model.ir import Model


@dataclass(frozen=True)
class Cover:
    """A fact: every point of ``region`` lies in one of ``by`` (``by`` empty: the region is empty).

    ``always`` says it holds for every parameter value the requires allow; otherwise it holds at
    the values checked, and is used in its parametric form (a witness point per step)."""

    region: str
    by: tuple[str, ...]
    always: bool = True


class Geometry:
    """Region shapes of one valuation, a solver for geometric questions, and their answers."""

    def __init__(self, model: Model, valuation: Valuation, timeout_ms: int) -> None:
        self.model, self.valuation = model, valuation
        self.solver = z3.Solver()
        self.solver.set("timeout", timeout_ms)
        self.enc = Encoder(model, valuation, tag="#geometry")
        self.point: geo.Point4Terms = (
            z3.Real("w:ahead"),
            z3.Real("w:left"),
            z3.Real("w:course"),
            z3.Real("w:up"),
        )
        self.numeric = self.shapes_at(valuation.values)
        self.margin = 1e-6 * geo.scale([r.shape for r in self.numeric.values()])
        self.free = _free_values(list(self.numeric.values()))
        self._cache: dict[tuple[object, ...], geo.Point4 | Cover | None] = {}

    def symbolic(self, region: str) -> bool:
        """Whether the region's shape depends on parameters that Z3 leaves free."""
        exprs = region_exprs(self.model.regions[region])
        return not all(self.valuation.is_known(r.name) for e in exprs for r in ex.refs(e, "param"))

    def shapes_at(self, params: Mapping[str, float]) -> dict[str, geo.NumRegion]:
        """Parameter values → the numeric shape and filters of every region."""
        return {n: geo.numeric_region(r, params) for n, r in self.model.regions.items()}

    def member(self, region: str, point: geo.Point4Terms, margin: float = 0.0) -> Term:
        """Z3: the point lies in the region (margin as in :func:`geometry.member`)."""
        a, left, course, up = point
        return geo.member(self.enc, self.model.regions[region], a, left, margin, course, up)

    def requires(self) -> list[Term]:
        return [self.enc.term(r.expr) for r in self.model.requires] + self.enc.side

    # --- facts ---

    def initial_facts(self, regions: Iterable[str]) -> list[Cover]:
        """Regions the rules read → emptiness and pairwise containment facts."""
        names = sorted(regions, key=lambda n: self.model.regions[n].index)
        facts = [Cover(n, ()) for n in names if self.always_empty(n)]
        empty = {f.region for f in facts}
        live = [n for n in names if n not in empty]
        facts += [Cover(a, (b,)) for a in live for b in live if a != b and self.within(a, b)]
        return facts

    def always_empty(self, region: str) -> bool:
        """The region contains no point for any parameter value checked."""
        if not self.symbolic(region):
            return geo.region_empty_reason(self.numeric[region]) is not None
        if geo.region_empty_reason(self.numeric[region]) is None:
            return False
        return self._unsat([self.member(region, self.point)], with_requires=True)

    def within(self, a: str, b: str) -> bool:
        """Proved: region a ⊆ region b for every parameter value checked."""
        s, t = self.numeric[a], self.numeric[b]
        closed = geo.region_contained(s, t)
        if closed is False or (closed is None and self._refuted(s, t)):
            return False
        if closed and not (self.symbolic(a) or self.symbolic(b)):
            return True
        inside = [self.member(a, self.point), z3.Not(self.member(b, self.point))]
        return self._unsat(inside, with_requires=True)

    def _refuted(self, s: geo.NumRegion, t: geo.NumRegion) -> bool:
        return any(
            geo.region_robustly(s, p, True) and geo.region_robustly(t, p, False)
            for p in geo.region_samples(s, self.free)
        )

    def covers_always(self, region: str, by: Sequence[str]) -> bool:
        """Proved: ``by`` covers ``region`` for every parameter value the requires allow."""
        outside = [z3.Not(self.member(b, self.point)) for b in by]
        return self._unsat([self.member(region, self.point), *outside], with_requires=True)

    def _unsat(self, terms: list[Term], with_requires: bool) -> bool:
        self.solver.push()
        try:
            self.solver.add(*terms, *(self.requires() if with_requires else []), *self.enc.side)
            self.solver.add(geo.domain(self.point))
            return bool(self.solver.check() == z3.unsat)
        finally:
            self.solver.pop()

    # --- witnesses ---

    def witness(
        self, region: str, empty: Sequence[str], params: Mapping[str, float]
    ) -> geo.Point4 | Cover | None:
        """A point of ``region`` in none of ``empty`` at these parameter values; or the subset of
        ``empty`` covering the region there; or None if Z3 cannot tell."""
        key = (region, frozenset(empty), tuple(sorted(params.items())))
        if key not in self._cache:
            self._cache[key] = self._numeric_witness(region, empty, params) or self._z3_witness(
                region, empty, params
            )
        return self._cache[key]

    def _numeric_witness(
        self, region: str, empty: Sequence[str], params: Mapping[str, float]
    ) -> geo.Point4 | None:
        shapes = self.numeric if params == self.valuation.values else self.shapes_at(params)
        for p in geo.region_samples(shapes[region], self.free):
            if geo.region_robustly(shapes[region], p, True) and not any(
                not geo.region_robustly(shapes[k], p, False) for k in empty
            ):
                return p
        return None

    def _z3_witness(
        self, region: str, empty: Sequence[str], params: Mapping[str, float]
    ) -> geo.Point4 | Cover | None:
        fixed = [z3.Real(f"p:{n}") == num(params[n]) for n in self.valuation.symbolic]
        fixed.append(geo.domain(self.point))
        robust = [self.member(region, self.point, self.margin)]
        robust += [z3.Not(self.member(k, self.point, -self.margin)) for k in empty]
        point = self._point([*fixed, *robust])
        if point is not None:
            return point
        return self._exact_witness(region, empty, fixed)

    def _point(self, terms: list[Term]) -> geo.Point4 | None:
        self.solver.push()
        try:
            self.solver.add(*terms, *self.enc.side)
            if self.solver.check() != z3.sat:
                return None
            m = self.solver.model()
            return _read_point(m, self.point)
        finally:
            self.solver.pop()

    def _exact_witness(
        self, region: str, empty: Sequence[str], fixed: list[Term]
    ) -> geo.Point4 | Cover | None:
        marks = {z3.Bool(f"w:empty:{k}"): k for k in empty}
        self.solver.push()
        try:
            self.solver.add(*fixed, self.member(region, self.point), *self.enc.side)
            self.solver.add(
                *(z3.Implies(t, z3.Not(self.member(k, self.point))) for t, k in marks.items())
            )
            result = self.solver.check(*marks)
            if result == z3.sat:
                m = self.solver.model()
                return _read_point(m, self.point)
            if result == z3.unsat:
                core = {str(t) for t in self.solver.unsat_core()}
                return Cover(region, tuple(k for t, k in marks.items() if str(t) in core), False)
            return None
        finally:
            self.solver.pop()


def _read_point(m: z3.ModelRef, point: tuple[Term, ...]) -> geo.Point4:
    a, left, course, up = (to_float(m.eval(v, model_completion=True)) for v in point)
    return a, left, course, up


def _free_values(
    regions: Sequence[geo.NumRegion],
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The courses and heights a sample tries where its region has no filter: 0, and past every
    band and course interval of the ruleset's regions (to keep out of them)."""
    bounds = [b for r in regions if r.band is not None for b in r.band if math.isfinite(b)]
    ups = (
        (0.0,)
        if not bounds
        else (0.0, min(bounds) - 1 - abs(min(bounds)), max(bounds) + 1 + abs(max(bounds)))
    )
    courses = (0.0,) if all(r.course is None for r in regions) else (0.0, 180.0, 90.0, 270.0)
    return courses, ups
