"""The compiled spread of the uncertainty box's pieces (rulec.runtime.spread) against the numpy
reference (rulec.runtime.verify._spread): the same numbers bit for bit (NaN equal to NaN) on
random grids of paths, smooth ones and ones with the float range's edges.

Mutants this test kills (each tried by hand on the kernel): the quadratic term without its
``/ 2`` (``norm(q1 - q2)``); the EDGE's rest ``a`` without the ``/ 2`` of the odd parts; a NaN
sample ignored by the maximum over the samples (``worst = max(bound, worst)``, Python's
comparison). Leaving a point out of ``seen`` survives: by the triangle inequality the grid's
deviations never exceed the quadratic bound (up to rounding), so ``seen`` rarely decides.
"""

from __future__ import annotations

import importlib.util
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rulec.runtime import jit
from rulec.runtime import verify as ver

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("numba") is None or jit.choice() == "numpy",
    reason="the compiled path is off (numba absent or RULEC_KERNELS=numpy)",
)
EDGES = [0.0, -0.0, 1e308, -1e308, 5e-324, math.inf, -math.inf, math.nan]


def same(got: Any, want: Any) -> bool:
    """Equal bit for bit, a NaN equal to any NaN."""
    g, w = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    both_nan = np.isnan(g) & np.isnan(w)
    return g.shape == w.shape and bool(np.all(both_nan | (g.view(np.int64) == w.view(np.int64))))


@st.composite
def grids(draw: st.DrawFn) -> Any:
    """Grids (A, 3, 3, S, 2): smooth (a random quadratic law around a random centre, as the box
    search sees them) or arbitrary, some coordinates at the float range's edges."""
    a, s = draw(st.integers(1, 8)), draw(st.integers(1, 6))
    if draw(st.booleans()):
        coef = draw(hnp.arrays(np.float64, (a, 6, s, 2), elements=st.floats(-50.0, 50.0)))
        r = draw(st.floats(1e-3, 3.0))
        x = (np.arange(3.0) - 1)[:, None] * r
        y = (np.arange(3.0) - 1)[None, :] * r
        X, Y = (v[None, :, :, None, None] for v in (x + 0 * y, y + 0 * x))
        c = [coef[:, None, None, k] for k in range(6)]
        return c[0] + c[1] * X + c[2] * Y + c[3] * X * X + c[4] * X * Y + c[5] * Y * Y
    coord = st.floats(-1e6, 1e6) | st.sampled_from(EDGES)
    return draw(hnp.arrays(np.float64, (a, 3, 3, s, 2), elements=coord))


@settings(max_examples=400, deadline=None)
@given(grids())
def test_the_compiled_spread_is_the_reference(G: Any) -> None:
    from rulec.runtime.spread import spread

    with np.errstate(all="ignore"):
        want = ver._spread(G)
    assert same(spread(G), want)


def test_a_grid_of_the_wrong_shape_is_refused() -> None:
    from rulec.runtime.spread import spread

    with pytest.raises(ValueError, match=r"expected \(A, 3, 3, S, 2\)"):
        spread(np.zeros((2, 3, 2, 4, 2)))
