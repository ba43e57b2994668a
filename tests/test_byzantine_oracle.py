"""The reference of the resilient consensus (tests/byzantine_oracle.py) on cases small enough to
work out by hand: a line, a star, a ring with one liar; and its f = 0 runs against eq. (8)
(:func:`rulec.runtime.consensus.logical_consensus`)."""

from __future__ import annotations

import numpy as np
import pytest
from byzantine_oracle import (
    PERIOD,
    STRATEGIES,
    Alarm,
    Case,
    Claim,
    knowledge,
    run_signed,
    run_unsigned,
    signed_bound,
    symmetric,
    unsigned_bound,
)

from rulec.runtime.consensus import logical_consensus

T, F = True, False


def _case(
    n: int, edges: list[tuple[int, int]], target: int, own: dict[int, tuple[str, ...]],
    truth: tuple[bool, ...], f: int, **kw: object,
) -> Case:  # fmt: skip
    """Members ``own`` (member → its view of each sub-event), partial views measuring no 1."""
    x0, exact = {}, {}
    for m, views in own.items():
        x0[m], exact[m] = knowledge(truth, views, (F,) * len(truth))
    return Case(n, target, frozenset(own), symmetric(n, edges), x0, exact, truth, f, **kw)  # type: ignore[arg-type]


def _line(f: int, **kw: object) -> Case:
    """Members 0-1-2-3 on a line, target 4 (linked to nobody); only 0 sees, s = (1, 0)."""
    views = {0: ("whole", "whole"), 1: ("none",) * 2, 2: ("none",) * 2, 3: ("none",) * 2}
    return _case(5, [(0, 1), (1, 2), (2, 3)], 4, views, (T, F), f, **kw)


def test_a_line_without_liars_resolves_one_hop_a_round_as_eq8() -> None:
    case = _line(0)
    for run in (run_signed, run_unsigned):
        out = run(case)
        assert out.accepted == {0: (1, 0), 1: (1, 0), 2: (1, 0), 3: (1, 0)}
        assert [out.resolved_at(r, 0) for r in range(4)] == [0, 1, 2, 3]
        assert out.history[2][3] == (None, None)
        assert out.rounds() == 3
        assert all(a == [] for a in out.alarms.values())
    assert [signed_bound(case, r, 1) for r in range(4)] == [0, 1, 2, 3]
    assert [unsigned_bound(case, r, 1) for r in range(4)] == [0, 1, 2, 3]


def test_a_line_with_f1_and_one_seer_never_resolves() -> None:
    """One signer is never a certificate when f = 1."""
    case = _line(1)
    for run in (run_signed, run_unsigned):
        out = run(case)
        assert out.accepted == {0: (1, 0), 1: (None,) * 2, 2: (None,) * 2, 3: (None,) * 2}
    assert signed_bound(case, 3, 0) == unsigned_bound(case, 3, 0) == float("inf")


def _star(liars: dict[int, str] | None = None, **kw: object) -> Case:
    """Center 0, leaves 1-4, target 5; leaves 1 and 2 see s = (1,) wholly, f = 1."""
    views = {0: ("none",), 1: ("whole",), 2: ("whole",), 3: ("none",), 4: ("none",)}
    edges = [(0, 1), (0, 2), (0, 3), (0, 4)]
    return _case(6, edges, 5, views, (T,), 1, liars=liars or {}, **kw)


def test_a_star_signed_relays_certificates_that_unsigned_cannot() -> None:
    """Signed: the center holds two signers after one round and relays both claims to the
    other leaves. Unsigned: the center accepts (two neighbours agree), but a leaf has one
    neighbour only, never f + 1 = 2."""
    case = _star()
    signed = run_signed(case)
    assert signed.accepted == {0: (1,), 1: (1,), 2: (1,), 3: (1,), 4: (1,)}
    assert [signed.resolved_at(r, 0) for r in range(5)] == [1, 0, 0, 2, 2]
    assert [signed_bound(case, r, 0) for r in range(5)] == [1, 0, 0, 2, 2]
    unsigned = run_unsigned(case)
    assert unsigned.accepted == {0: (1,), 1: (1,), 2: (1,), 3: (None,), 4: (None,)}
    assert [unsigned_bound(case, r, 0) for r in range(5)] == [1, 0, 0, float("inf")] * 1 + [
        float("inf")
    ]


def test_a_star_whose_center_lies_cannot_fool_a_leaf() -> None:
    """The center flips (claims 0) and relays nothing it has not to: a leaf never sees two
    signers of 0, and sees leaf 1 and 2's claims only if the center relays them (it does)."""
    case = _star({0: "flip"})
    out = run_signed(case)
    assert out.accepted == {1: (1,), 2: (1,), 3: (1,), 4: (1,)}
    dropped = run_signed(_star({0: "drop"}))
    assert dropped.accepted == {1: (1,), 2: (1,), 3: (None,), 4: (None,)}
    assert signed_bound(_star({0: "drop"}), 3, 0) == float("inf")


def test_a_leaf_that_equivocates_is_excluded_by_the_center_and_then_by_everyone() -> None:
    """Leaf 3 sends ¬s to one neighbour and s to another: it has one neighbour, so it
    equivocates only with a second leaf as a neighbour of it; here leaves 3 and 4 are linked."""
    views = {0: ("none",), 1: ("whole",), 2: ("whole",), 3: ("none",), 4: ("none",)}
    edges = [(0, 1), (0, 2), (0, 3), (0, 4), (3, 4)]
    case = _case(6, edges, 5, views, (T,), 1, liars={3: "equivocate"})
    out = run_signed(case)
    # 3's neighbours sorted: 0 gets ¬s (index 0), 4 gets s (index 1); 0 relays ¬s to 4 in
    # round 1, 4 relays s to 0 in round 1: both hold two claims of 3 after round 1
    assert out.excluded == {0: frozenset({3}), 1: frozenset({3}), 2: frozenset({3}),
                            4: frozenset({3})}  # fmt: skip
    assert Alarm("equivocation", 0, 5, None, frozenset({3})) in out.alarms[0]
    assert out.accepted == {0: (1,), 1: (1,), 2: (1,), 4: (1,)}


def _ring(strategy: str, f: int = 1, **kw: object) -> Case:
    """Ring 0-1-…-5-0, target 6; 0, 1 and 2 see s = (0, 1) wholly; liar 4."""
    views = {m: ("whole", "whole") if m <= 2 else ("none", "none") for m in range(6)}
    edges = [(i, (i + 1) % 6) for i in range(6)]
    return _case(7, edges, 6, views, (F, T), f, liars={4: strategy}, **kw)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_a_ring_with_one_liar_accepts_only_the_truth(strategy: str) -> None:
    """Members 3 and 5 (next to the liar) hear 0, 1, 2's claims around the correct side: 5
    gets 0's at round 1, 1's at round 2 (via 0); 3 gets 2's at round 1 and 1's at round 2.
    The bound is an upper one: a liar that happens to claim the truth on a sub-event (always-0
    on s_0 = 0) makes a certificate one round earlier."""
    case = _ring(strategy)
    out = run_signed(case)
    assert out.accepted == {m: (0, 1) for m in (0, 1, 2, 3, 5)}
    assert signed_bound(case, 3, 0) == signed_bound(case, 5, 0) == 2
    for r in (3, 5):
        for sub in (0, 1):
            t = out.resolved_at(r, sub)
            assert t is not None and t <= signed_bound(case, r, sub)
            honest = strategy in ("flip", "drop", "replay", "forge", "equivocate")
            assert t == 2 or not honest or (strategy == "equivocate" and t == 1)
    if strategy != "forge":
        # unsigned: 3 has neighbours 2 (knows) and 4 (liar): f + 1 = 2 agree only where the
        # liar happens to tell the truth
        plain = run_unsigned(case)
        for r in (3, 5):
            lucky = {"always-0": (0, None), "always-1": (None, 1), "false-coverage": (0, None)}
            assert plain.accepted[r] == lucky.get(strategy, (None, None))
        assert plain.accepted[0] == plain.accepted[1] == plain.accepted[2] == (0, 1)


def test_refusals_are_counted_by_reason() -> None:
    forged = run_signed(_ring("forge", rounds=1))
    # round 0: the liar sends to 3 and 5 a forged claim of each other member (5 of them), one
    # unsigned, one of an unknown signer and a false proof against member 0
    assert forged.counts == {"forged": 10, "unsigned": 2, "unknown signer": 2, "false proof": 2}
    assert all(not ex for ex in forged.excluded.values())
    replayed = run_signed(_ring("replay", rounds=2))
    assert replayed.counts == {"replayed": 2 * 2 * 6}


def test_f_liars_claiming_one_way_and_a_correct_certificate_the_other_are_a_conflict() -> None:
    """With f = 1 but two liars (more than f, outside the guarantee): the receiver sees two
    signers each way and keeps the sub-event unknown with an alarm. Built by hand: 0 knows
    nothing, neighbours 1, 2 correct (s = 1), 3 and 4 claim 0. The Case refuses two liars with
    f = 1, so the liars are modelled as correct members whose own knowledge is false."""
    views = {0: ("none",), 1: ("whole",), 2: ("whole",), 3: ("whole",), 4: ("whole",)}
    case = _case(6, [(0, k) for k in range(1, 5)], 5, views, (T,), 1)
    lying = Case(case.n, case.target, case.members, case.adjacency,
                 {**case.x0, 3: (F,), 4: (F,)}, case.exact, case.truth, 1)  # fmt: skip
    out = run_signed(lying)
    assert out.accepted[0] == (None,)
    assert out.alarms[0] == [Alarm("conflict", 0, 5, 0, frozenset({1, 2, 3, 4}))]
    plain = run_unsigned(lying)
    assert plain.accepted[0] == (None,)
    assert [a.kind for a in plain.alarms[0]] == ["conflict"]


def test_a_certificate_against_the_own_value_keeps_the_own_value_and_alarms() -> None:
    views = {0: ("whole",), 1: ("whole",), 2: ("whole",)}
    case = _case(4, [(0, 1), (0, 2)], 3, views, (T,), 1)
    lying = Case(case.n, case.target, case.members, case.adjacency,
                 {**case.x0, 1: (F,), 2: (F,)}, case.exact, case.truth, 1)  # fmt: skip
    out = run_signed(lying)
    assert out.accepted[0] == (1,)
    assert out.alarms[0] == [Alarm("contradiction", 0, 3, 0, frozenset({1, 2}))]


def test_loss_delays_and_resending_recovers() -> None:
    """The line, f = 0: losing 0 → 1 in round 0 delays everything one round when robots
    re-send their store, and loses the claim for good when they send only what is new."""
    lost = frozenset({(0, 0, 1)})
    again = run_signed(_line(0, lost=lost, resend=True))
    assert [again.resolved_at(r, 0) for r in range(4)] == [0, 2, 3, 4]
    once = run_signed(_line(0, lost=lost))
    assert once.accepted[3] == (None, None)


def test_the_target_lying_about_itself_is_never_counted() -> None:
    views = {0: ("none",), 1: ("none",)}
    case = _case(3, [(0, 1), (0, 2), (1, 2)], 2, views, (F,), 0, target_lies=True)
    assert run_signed(case).accepted == {0: (None,), 1: (None,)}
    assert run_unsigned(case).accepted == {0: (None,), 1: (None,)}


def test_claims_are_plain_tuples_with_their_signer() -> None:
    c = Claim("team", "s1", PERIOD, 6, 4, (T,), (T,))
    assert c.content() == ((T,), (T,)) and c.sig == "valid"


def test_f0_equals_eq8_with_coverage_on_a_grid() -> None:
    """A 3×3 grid of members, target 9; a mix of whole, partial (measured 1s) and no views."""
    rng = np.random.default_rng(7)
    kappa = 4
    truth = tuple(bool(b) for b in rng.random(kappa) < 0.5)
    edges = [(r * 3 + c, r * 3 + c + 1) for r in range(3) for c in range(2)]
    edges += [(r * 3 + c, (r + 1) * 3 + c) for r in range(2) for c in range(3)]
    x0, exact = {}, {}
    for m in range(9):
        views = tuple(str(rng.choice(["whole", "partial", "none", "none"])) for _ in range(kappa))
        x0[m], exact[m] = knowledge(truth, views, tuple(bool(b) for b in rng.random(kappa) < 0.5))
    case = Case(10, 9, frozenset(range(9)), symmetric(10, edges), x0, exact, truth, 0)
    a = np.zeros((9, 9), dtype=bool)
    for i, j in edges:
        a[i, j] = a[j, i] = True
    ref = logical_consensus([x0[m] for m in range(9)], [exact[m] for m in range(9)], a)
    for run in (run_signed, run_unsigned):
        out = run(case)
        for m in range(9):
            got = out.accepted[m]
            assert tuple(v == 1 for v in got) == tuple(ref.x[m])
            assert tuple(v is not None for v in got) == tuple(ref.known[m])
        assert out.rounds() == int(ref.rounds)
