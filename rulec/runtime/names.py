"""Name look-ups of generated monitors' scalar layer: names → indices and rows, clear errors."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["check_overrides", "index_of", "row"]


def index_of(name: str, names: Sequence[str], what: str) -> int:
    """The index of ``name`` in ``names``; ValueError naming the choices if it is not there."""
    try:
        return list(names).index(name)
    except ValueError:
        choices = ", ".join(repr(n) for n in names)
        raise ValueError(f"unknown {what} {name!r}; expected one of {choices}") from None


def check_overrides(
    overrides: Mapping[str, float] | None, names: Sequence[str]
) -> dict[str, float]:
    """Parameter overrides as a dict of floats; ValueError for a name that is not a parameter."""
    out: dict[str, float] = {}
    for key, value in (overrides or {}).items():
        index_of(key, names, "parameter")
        out[key] = float(value)
    return out


def row(
    values: Mapping[str, object] | None, names: Sequence[str], what: str, default: object
) -> list[object]:
    """A mapping by name → a list in ``names`` order, ``default`` for names not given."""
    given = dict(values or {})
    for key in given:
        index_of(key, names, what)
    return [given.get(n, default) for n in names]


def as_bool_row(values: Sequence[object]) -> NDArray[np.bool_]:
    """A list of booleans (None counts as False) → a bool array."""
    return np.array([bool(v) for v in values], dtype=bool)
