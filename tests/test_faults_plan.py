"""FaultPlan: the fate of every bundle against a pure-Python oracle of the documented hash (its
integers wrap with masks, not numpy), the vectorised form against the scalar one, and the
statistics of loss and delay."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.runtime.faults import LOST, Crash, FaultPlan, Partition

M = (1 << 64) - 1
IDS = ("A1", "A2", "A3", "B", "Ω-7")


def _mix(z: int) -> int:
    z = (z + 0x9E3779B97F4A7C15) & M
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M
    return z ^ (z >> 31)


def _key(robot: str) -> int:
    d = hashlib.blake2b(b"rulec.faults:" + robot.encode(), digest_size=8).digest()
    return int.from_bytes(d, "little")


def _in(start: float, end: float, k: int, period: float) -> bool:
    return start - 1e-9 <= k * period < end - 1e-9


def oracle(plan: FaultPlan, k: int, r: int, s: str, q: str) -> int | None:
    """The fate as the module docstring defines it, step by step."""
    for c in plan.crashes:
        if c.robot in (s, q) and _in(c.start, c.end, k, plan.period):
            return None
    for p in plan.partitions:
        if _in(p.start, p.end, k, plan.period):
            gs = [i for i, g in enumerate(p.groups) if s in g]
            gq = [i for i, g in enumerate(p.groups) if q in g]
            if gs and gq and gs != gq:
                return None
    h = _mix(plan.seed)
    for part in (k, r, _key(s), _key(q)):
        h = _mix(h ^ part)
    if plan.loss > 0 and (h >> 11) * 2.0**-53 < plan.loss:
        return None
    lo, hi = plan.delay
    return lo if lo == hi else lo + _mix(h ^ 1) % (hi - lo + 1)


windows = st.tuples(st.floats(0, 20), st.floats(0.5, 30)).map(lambda w: (w[0], w[0] + w[1]))


@st.composite
def plans(draw: st.DrawFn) -> FaultPlan:
    lo = draw(st.integers(0, 3))
    parts = []
    for _ in range(draw(st.integers(0, 2))):
        robots = list(draw(st.permutations(IDS)))[: draw(st.integers(2, len(IDS)))]
        cut = draw(st.integers(1, len(robots) - 1))
        start, end = draw(windows)
        parts.append(Partition((frozenset(robots[:cut]), frozenset(robots[cut:])), start, end))
    crashes = []
    for _ in range(draw(st.integers(0, 2))):
        start, end = draw(windows)
        end = draw(st.sampled_from((end, math.inf)))
        crashes.append(Crash(draw(st.sampled_from(IDS)), start, end))
    return FaultPlan(
        seed=draw(st.integers(0, 2**64 - 1)),
        loss=draw(st.sampled_from((0.0, 0.1, 0.5, 1.0))),
        delay=(lo, lo + draw(st.integers(0, 3))),
        partitions=tuple(parts),
        crashes=tuple(crashes),
        period=draw(st.sampled_from((0.5, 1.0, 2.0))),
    )


@settings(max_examples=150, deadline=None)
@given(plans(), st.integers(0, 40), st.integers(0, 6))
def test_fate_is_the_documented_function(plan: FaultPlan, k: int, r: int) -> None:
    """Every (sender, receiver) of a period and round: the scalar fate, the vectorised one and
    the pure-Python oracle agree."""
    s, q = np.meshgrid(np.arange(len(IDS)), np.arange(len(IDS)), indexing="ij")
    batch = plan.fates(IDS, k, r, s, q)
    assert batch.shape == s.shape
    for i, a in enumerate(IDS):
        for j, b in enumerate(IDS):
            want = oracle(plan, k, r, a, b)
            assert plan.fate(k, r, a, b) == want
            assert batch[i, j] == (LOST if want is None else want)


@settings(max_examples=60, deadline=None)
@given(plans(), st.integers(0, 40))
def test_down_is_the_crash_windows(plan: FaultPlan, k: int) -> None:
    mask = plan.down_mask(IDS, k)
    for i, a in enumerate(IDS):
        want = any(c.robot == a and _in(c.start, c.end, k, plan.period) for c in plan.crashes)
        assert plan.down(a, k) == mask[i] == want
        assert plan.restarts(a, k) == (k > 0 and plan.down(a, k - 1) and not want)


def test_rounds_broadcast_and_the_shape_is_kept() -> None:
    plan = FaultPlan(seed=9, loss=0.3, delay=(0, 4))
    rounds = np.arange(12).reshape(3, 4)
    out = plan.fates(IDS, 2, rounds, 0, 1)
    assert out.shape == (3, 4)
    for r in range(12):
        want = oracle(plan, 2, r, "A1", "A2")
        assert out.ravel()[r] == (LOST if want is None else want)
    assert plan.fates(IDS, 2, 3, 0, 1).shape == ()


@pytest.mark.parametrize("loss", [0.05, 0.2, 0.3, 0.7])
def test_loss_and_delay_have_their_distribution(loss: float) -> None:
    """Over 30,000 distinct bundles (300 periods × 4 rounds × 25 sender-receiver pairs) the share
    lost is within 5 standard deviations of ``loss``, and each delay in [1, 3] is drawn about
    equally often."""
    plan = FaultPlan(seed=4, loss=loss, delay=(1, 3))
    s, q = (a.ravel() for a in np.meshgrid(np.arange(5), np.arange(5), indexing="ij"))
    rounds = np.arange(4)[:, None]
    out = np.concatenate([plan.fates(IDS, k, rounds, s, q).ravel() for k in range(300)])
    n = out.size
    assert n == 30_000
    share = float(np.mean(out == LOST))
    assert abs(share - loss) < 5 * math.sqrt(loss * (1 - loss) / n)
    kept = out[out != LOST]
    assert set(np.unique(kept).tolist()) == {1, 2, 3}
    assert np.bincount(kept)[1:].min() > 0.9 * kept.size / 3


def test_a_partition_cuts_only_between_its_groups_and_only_in_its_window() -> None:
    plan = FaultPlan(partitions=(Partition((frozenset({"A1"}), frozenset({"A2", "A3"})), 4, 8),))
    assert plan.fate(3, 0, "A1", "A2") == 0
    assert plan.fate(4, 0, "A1", "A2") is None and plan.fate(7, 5, "A3", "A1") is None
    assert plan.fate(4, 0, "A2", "A3") == 0  # same group
    assert plan.fate(4, 0, "A1", "B") == 0  # B is in no group: its links stay
    assert plan.fate(8, 0, "A1", "A2") == 0


def test_a_crashed_robot_sends_and_receives_nothing() -> None:
    plan = FaultPlan(crashes=(Crash("A2", 2.0, 4.0),), period=0.5)
    assert [plan.down("A2", k) for k in range(10)] == [False] * 4 + [True] * 4 + [False] * 2
    assert plan.fate(4, 0, "A2", "A1") is None and plan.fate(4, 1, "A1", "A2") is None
    assert plan.fate(3, 0, "A2", "A1") == 0 and plan.fate(8, 0, "A1", "A2") == 0
    assert plan.restarts("A2", 8) and not plan.restarts("A2", 7)


def test_the_fate_does_not_depend_on_the_order_or_set_of_ids() -> None:
    plan = FaultPlan(seed=77, loss=0.4, delay=(0, 2))
    a = plan.fates(IDS, 5, 1, [0, 1, 2], [1, 2, 0])
    b = plan.fates(tuple(reversed(IDS)), 5, 1, [4, 3, 2], [3, 2, 4])
    assert a.tolist() == b.tolist()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"loss": 1.5}, "loss must be a probability"),
        ({"delay": (2, 1)}, "delay must be rounds"),
        ({"seed": -1}, "seed must be an integer"),
        ({"period": 0.0}, "period must be positive"),
    ],
)
def test_bad_plans_are_refused(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        FaultPlan(**kwargs)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="in two groups"):
        Partition((frozenset({"A"}), frozenset({"A", "B"})))
    with pytest.raises(ValueError, match="needs 0 <= start < end"):
        Crash("A", 3.0, 3.0)
