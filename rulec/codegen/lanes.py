"""Lanes: Model expressions → statements for the vectorised kernel ``_lanes`` (numba, nopython).

The lanes kernel integrates rows of one mode together, a stage at a time over all of them, so
that LLVM can run its loop on several rows per instruction. Its statements are those of the row
kernel (:mod:`rulec.codegen.rows`: the same operations in the same order, the same values) with
three differences that keep the loop free of branches and calls:

- a parameter is ``p[i, j]`` (the block's parameters, one row of the array per parameter);
- ``min``/``max``/``clip`` and the fold of ``wrap`` are selects (``a if c else b``), and no branch
  code is noted (the lanes kernel serves the reference scheme, which needs none);
- ``sin``, ``cos`` and ``atan2`` are :mod:`rulec.runtime.vmath`'s (``_vm``), ``wrap`` takes only
  its exact subtraction of 2 pi (angles in (-3 pi, 3 pi)), and ``^`` to the literal 2, -1 or 0.5
  is written out at compile time.

Where an argument is outside such a function's domain (``_vm.trig_ok``, ``_vm.atan2_ok``, an
angle outside (-3 pi, 3 pi) for ``wrap``), the statement clears ``ok_``: the kernel then marks the
row, and the row is integrated again by the row kernel. Every such call is computed, and tested,
whether or not its value is used: in both arms of an ``if``, on both sides of ``and``/``or``.
Calls without a vector version (``tan``, ``hypot``, ``^`` to anything else) are the row kernel's:
correct, but their mode's loop stays scalar.
"""

from __future__ import annotations

from rulec import expr as ex
from rulec.codegen.rows import CALLS, Emitter

VECTOR = {"sin": "_vm.sin", "cos": "_vm.cos", "atan2": "_vm.atan2"}
DOMAIN = {"sin": "_vm.trig_ok", "cos": "_vm.trig_ok", "atan2": "_vm.atan2_ok"}
"""The functions of rulec.runtime.vmath and the tests of their domains."""


class LaneEmitter(Emitter):
    """An :class:`Emitter` of the lanes kernel."""

    def note(self, code: str) -> None:
        """No branch codes in the lanes kernel."""

    def check(self, test: str) -> None:
        """``ok_`` cleared where ``test`` is False."""
        self.lines.append(f"{self.indent}ok_ = ok_ & ({test})")

    def _ref(self, kind: str, name: str) -> str:
        if kind == "param":
            return f"{self.scope.param_array}[{self.scope.params[name]}, j]"
        return super()._ref(kind, name)

    def _call(self, fn: str, args: tuple[ex.Expr, ...]) -> str:
        if fn in VECTOR:
            atoms = [self.atom(a) for a in args]
            self.check(f"{DOMAIN[fn]}({', '.join(atoms)})")
            return self.temp(f"{VECTOR[fn]}({', '.join(atoms)})")
        if fn in ("min", "max", "clip", "wrap"):
            return super()._call(fn, args)
        return self.temp(f"{CALLS[fn]}({', '.join(self.atom(a) for a in args)})")

    def _extreme(self, op: str, values: list[str]) -> str:
        """min (op ``<``) or max (``>``): a later value wins only if strictly smaller/greater."""
        best = self.temp(values[0])
        for v in values[1:]:
            self.lines.append(f"{self.indent}{best} = {v} if {v} {op} {best} else {best}")
        return best

    def _wrap(self, angle: str) -> str:
        """numeric.wrap for z = pi - a in (-2 pi, 4 pi): z or z - 2 pi, exactly; else ``ok_``
        is cleared (a NaN fails the test too)."""
        i = self.indent
        z = self.temp(f"np.pi - {angle}")
        self.check(f"(-2 * np.pi < {z}) & ({z} < 4 * np.pi)")
        self.lines.append(f"{i}{z} = {z} - 2 * np.pi if {z} >= 2 * np.pi else {z}")
        r = self.temp(f"np.pi - {z}")
        self.lines.append(f"{i}{r} = {r} - 2 * np.pi if {r} > np.pi else {r}")
        return r

    def _power(self, base: str, exponent: str) -> str:
        """numeric.power, the special exponent chosen at compile time when it is a literal."""
        try:
            value = float(exponent)
        except ValueError:  # not a literal (or np.inf, np.nan: np.power's)
            return super()._power(base, exponent)
        if value == 2.0:
            return f"({base} * {base})"
        if value == -1.0:
            return f"(1.0 / {base})"
        if value == 0.5:
            return self.temp(f"np.inf if {base} == -np.inf else np.sqrt({base}) + 0.0")
        return self.temp(f"np.power({base}, {exponent})")
