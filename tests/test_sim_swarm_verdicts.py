"""The swarm of bench/bench_scale.py keeps its verdicts through every speed-up of the monitors.

A small swarm (rulec.sim.campaign.swarm, as the benchmark builds it) runs a few periods through
:func:`rulec.sim.monitors.step_together`; the digest of the discrete results of each period —
the pairs, the verdicts (after consensus and alone), the candidates, the own and the agreed
knowledge, the forced modes, the resolved flags and the consensus rounds — must be the one the
pipeline gave before the sensing, lower approximation and consensus were optimised (recorded
from the numpy path at commit 9a03195). The distance, the window and the integration are pinned
(hausdorff, 1, reference), so that the figure does not depend on the ruleset's defaults (the
controlled integration's verdicts: tests/test_controlled_monitors.py); the distances are left out
(a float that another integration may round differently without changing a verdict).

A change of the monitors' semantics that alters these digests is deliberate; then the figures are
recorded again with ``python tests/test_sim_swarm_verdicts.py``. Mutants killed: the consensus
without its ¬V gate (x ∨ OR of the neighbours everywhere), a lower approximation that forgets
the observer itself among the measured agents, and pairs not sorted by target.
"""

from __future__ import annotations

import dataclasses
import hashlib
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rulec.api import load_monitor
from rulec.pipeline import load
from rulec.sim.campaign import swarm
from rulec.sim.comm import RangeLinks
from rulec.sim.monitors import PeriodVerdicts, monitors_for, step_together
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
PLANET = ROOT / "rulesets" / "planet.rules"
FIELDS = (
    "observer",
    "target",
    "verdict",
    "alone",
    "candidates",
    "agreed",
    "known",
    "own",
    "own_exact",
    "forced",
    "resolved",
)
# (swarm size, seed) → the digest of each period 0, 1, 2 (sha256, first 16 hex digits)
REFERENCE: dict[tuple[int, int], tuple[str, ...]] = {
    (150, 0): ("4aecbfbf5a522d97", "03de33b444a85a20", "0509989c2993439d"),
    (400, 7): ("3b9e3826603da498", "3a4332c4292600e2", "f19aee605d033831"),
}


def digest(v: PeriodVerdicts) -> str:
    """The discrete results of a period → the first 16 hex digits of their sha256."""
    h = hashlib.sha256()
    for name in FIELDS:
        a = np.ascontiguousarray(getattr(v, name))
        h.update(name.encode() + str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    rounds = np.array([(t, *r) for t, r in sorted(v.rounds.items())], dtype=np.int64)
    h.update(b"rounds" + rounds.tobytes())
    return h.hexdigest()[:16]


def run(
    n: int, seed: int, periods: int = 3, core: Any = None
) -> tuple[list[str], list[PeriodVerdicts]]:
    """A swarm of n → the digests and the verdicts of its first periods; ``core``: the monitors'
    generated core, if not the package's (the world's stays the package's)."""
    model, monitor = load(PLANET), load_monitor(PLANET)
    sc = swarm(PLANET, model, n, seed)
    world = World(sc, model, monitor)
    mons = monitors_for(
        world, monitor, False, False, window=1, distance="hausdorff", integration="reference"
    )
    if core is not None:
        mons.monitor.core = core(monitor.core)
    rng = np.random.default_rng(sc.seed)
    out: list[PeriodVerdicts] = []
    for k in range(periods):
        _, v = step_together(world, mons, k, lambda xy: RangeLinks(xy, 1500.0), rng)
        out.append(v)
    return [digest(v) for v in out], out


@pytest.mark.parametrize(("n", "seed"), [(150, 0), (400, 7)])
def test_the_swarm_gives_the_verdicts_of_before(n: int, seed: int) -> None:
    got, verdicts = run(n, seed)
    # the figures are about a swarm that consults and judges: pairs, consensus, some alarms
    assert all(v.observer.size > 3 * n for v in verdicts)
    assert any(np.any(v.agreed != v.own) for v in verdicts)
    assert tuple(got) == REFERENCE[(n, seed)]


def _record() -> Any:
    for key in ((150, 0), (400, 7)):
        print(key, tuple(run(*key)[0]))


if __name__ == "__main__":
    _record()


def test_small_blocks_give_the_same_verdicts(monkeypatch: pytest.MonkeyPatch) -> None:
    """The lower approximation, the visibility and the consensus evaluated in blocks of a few
    entries, pairs and rows (many blocks, a target's rows never split) give the digests of the
    whole batch. Mutant killed: a block boundary inside a target's rows (its consensus cut)."""
    from rulec.runtime import monitor, sensing

    monkeypatch.setattr(sensing, "BLOCK", 97)
    monkeypatch.setattr(monitor, "BLOCK", 13)
    got, _ = run(150, 0)
    assert tuple(got) == REFERENCE[(150, 0)]


def test_blocks_of_the_box_search_and_of_the_measured_paths_change_no_number(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The uncertainty-box search over blocks of a few candidates and the measured paths gathered
    a few pairs at a time give every array of every period's verdicts — distances, measured paths
    and resolved flags included — bit for bit as one batch of each does. Mutants killed: a block
    of measured paths offset by one pair (``noise[lo + 1 : ...]``), and ``verify_box`` handing a
    block the first block's measured paths."""
    from rulec.runtime import verify
    from rulec.sim import monitors

    _, whole = run(150, 0)
    assert max(v.observer.size for v in whole) <= monitors.GATHER  # one batch by default
    monkeypatch.setattr(verify, "BOX_BLOCK", 3)
    monkeypatch.setattr(monitors, "GATHER", 7)
    _, blocked = run(150, 0)
    assert_identical(whole, blocked)


def test_a_core_without_simulate_xy_gives_the_same_numbers() -> None:
    """A package generated before the row kernel wrote the positions with the samples (a core
    without ``simulate_xy``): the box search integrates every state, then takes the positions,
    and every array of every period's verdicts is the one the positions written by the kernel
    give, bit for bit. Mutant killed: the box search calling ``simulate_xy`` whatever the core."""
    _, written = run(150, 0)

    def older(core: Any) -> Any:
        return types.SimpleNamespace(**{k: v for k, v in vars(core).items() if k != "simulate_xy"})

    _, taken = run(150, 0, core=older)
    assert_identical(written, taken)


def assert_identical(a: list[PeriodVerdicts], b: list[PeriodVerdicts]) -> None:
    """Every field of every period's verdicts equal, the arrays bit for bit."""
    for u, v in zip(a, b, strict=True):
        for f in dataclasses.fields(u):
            x, y = getattr(u, f.name), getattr(v, f.name)
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and x.shape == y.shape, f.name
                assert x.tobytes() == y.tobytes(), f.name
            else:
                assert x == y, f.name
