"""Liars in simulations (rulec.sim.liars): each strategy sends what it says to each receiver, in
signed claims, unsigned reports and plain eq. (8); the `[resilience]` and `[liars]` tables are
checked at their keys; the liars' transport keeps the in-process fixed point."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rulec.runtime.claims import SignedClaim
from rulec.runtime.keys import simulation_keys
from rulec.runtime.links import pair_links
from rulec.runtime.protocol import Bundle, InProcessTransport, Protocol, run_period
from rulec.runtime.resilient import ResilientProtocol
from rulec.sim.liars import STRATEGIES, Liar, Liars, LiarState

IDS = ("L", "A", "B", "C", "T")
K = 3
# L, A, B and C measure T; L measures A too; everybody hears everybody.
OBS = [0, 1, 2, 3, 0]
TGT = [4, 4, 4, 4, 1]
X = np.array([[1, 0, 0], [0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 0]], dtype=bool)
EXACT = np.array([[1, 1, 0], [1, 1, 1], [1, 1, 1], [0, 0, 0], [1, 1, 1]], dtype=bool)
LINKS = pair_links(IDS, [(a, b) for a in IDS for b in IDS if a < b])
RING, ROSTER = simulation_keys(IDS, seed=1)
NOT_OWN = ("A", "B", "C", "T")  # L's neighbours, sorted: A, C at even positions


def protocol(mode: str) -> Protocol | ResilientProtocol:
    if mode == "off":
        return Protocol(K)
    return ResilientProtocol(K, 1, signed=mode == "signed", keys=RING, roster=ROSTER, resend=False)


def start(p: Protocol | ResilientProtocol, period: int = 7) -> None:
    p.start(period, IDS, OBS, TGT, X, EXACT, IDS, LINKS, len(IDS))


def received(
    strategy: str, mode: str, about: frozenset[str] | None = None, periods: int = 1
) -> tuple[dict[str, list[Bundle]], LiarState, Protocol | ResilientProtocol]:
    """Round 0 of the last of ``periods`` periods (7, 8, …): per receiver, the bundles of L that
    reach it through the liars' transport."""
    p = protocol(mode)
    state = LiarState(Liar("L", strategy, about=about), K, mode, keys=RING)
    got: dict[str, list[Bundle]] = {}
    for k in range(periods):
        start(p, 7 + k)
        transport = Liars(InProcessTransport(LINKS), {"L": state})
        if k < periods - 1:
            run_period(p, transport)
            continue
        delivery = transport.exchange(0, p.outgoing(), p)
        for sent, index, receiver in delivery.parts:
            for b, q in zip(index.tolist(), receiver.tolist(), strict=True):
                if IDS[int(sent.sender[b])] == "L":
                    got.setdefault(IDS[q], []).extend(sent.take([b]).bundles())
    return got, state, p


def rows_about(bundles: list[Bundle], target: str) -> list[tuple[list[bool], list[bool]]]:
    return [
        (b.x[r].tolist(), b.w[r].tolist())
        for b in bundles
        for r, t in enumerate(b.targets)
        if t == target
    ]


def claims_about(bundles: list[Bundle], target: str) -> list[SignedClaim]:
    return [c for b in bundles for c in b.claims if c.claim.target == target]


ALL = [True, True, True]
FLIP = ([False, True, True], ALL)  # ¬x0 with x0 = 1 0 0
HONEST = ([True, False, False], [True, True, False])


@pytest.mark.parametrize("mode", ["off", "unsigned"])
@pytest.mark.parametrize(
    ("strategy", "want"),
    [
        ("flip", {q: [FLIP] for q in NOT_OWN}),
        ("forge", {q: [FLIP] for q in NOT_OWN}),
        ("always-1", {q: [(ALL, ALL)] for q in NOT_OWN}),
        ("always-0", {q: [([False] * 3, ALL)] for q in NOT_OWN}),
        ("false-coverage", {q: [([True, False, False], ALL)] for q in NOT_OWN}),
        ("equivocate", {"A": [FLIP], "B": [HONEST], "C": [FLIP], "T": [HONEST]}),
    ],
)
def test_rows_each_receiver_gets_the_strategys_row(mode: str, strategy: str, want: dict) -> None:
    got, _, _ = received(strategy, mode, frozenset({"T"}))
    assert set(got) == set(NOT_OWN)
    for q in NOT_OWN:
        assert rows_about(got[q], "T") == want[q], q
        # the row about A, not lied about, is L's honest one
        assert rows_about(got[q], "A") == [([False] * 3, ALL)], q


@pytest.mark.parametrize(
    ("strategy", "want"),
    [
        ("flip", [FLIP]),
        ("always-1", [(ALL, ALL)]),
        ("always-0", [([False] * 3, ALL)]),
        ("false-coverage", [([True, False, False], ALL)]),
    ],
)
def test_signed_claims_are_the_liars_own_signed_lies(strategy: str, want: list) -> None:
    got, _, _ = received(strategy, "signed", frozenset({"T"}))
    for q in NOT_OWN:
        claims = claims_about(got[q], "T")
        assert [(list(c.claim.x), list(c.claim.known)) for c in claims] == want
        assert all(c.claim.signer == "L" and ROSTER.check(c) is None for c in claims)
        assert all(c.claim.period == 7 for c in claims)
        # about A (not lied about) L's honest claim
        assert [list(c.claim.known) for c in claims_about(got[q], "A")] == [ALL]


def test_signed_equivocation_is_two_valid_claims_of_one_slot() -> None:
    got, _, _ = received("equivocate", "signed", frozenset({"T"}))
    content = {q: [(list(c.claim.x), list(c.claim.known)) for c in claims_about(got[q], "T")]
               for q in NOT_OWN}  # fmt: skip
    assert content == {"A": [FLIP], "B": [HONEST], "C": [FLIP], "T": [HONEST]}
    a, b = claims_about(got["A"], "T")[0], claims_about(got["B"], "T")[0]
    assert ROSTER.check(a) is None and ROSTER.check(b) is None
    from rulec.runtime.claims import Evidence

    assert ROSTER.proves(Evidence(a, b))


def test_an_equivocating_liar_is_excluded_and_stays_excluded() -> None:
    p = protocol("signed")
    assert isinstance(p, ResilientProtocol)
    state = LiarState(Liar("L", "equivocate", about=frozenset({"T"})), K, "signed", keys=RING)
    for k in range(2):
        start(p, 7 + k)
        run_period(p, Liars(InProcessTransport(LINKS), {"L": state}))
        for q in ("A", "B", "C"):
            assert "L" in p.excluded[q], (k, q)
        if k == 0:
            assert any(a.kind == "equivocation" and a.signers == ("L",) for a in p.alarms)


def test_forge_signs_in_others_names_with_its_own_key() -> None:
    got, _, _ = received("forge", "signed", frozenset({"T"}))
    for q in NOT_OWN:
        claims = claims_about(got[q], "T")
        by = {c.claim.signer: c for c in claims}
        assert set(by) == {"L", "A", "B", "C"}  # its honest claim and one in each other's name
        assert (list(by["L"].claim.x), list(by["L"].claim.known)) == HONEST
        assert ROSTER.check(by["L"]) is None
        for other in ("A", "B", "C"):
            c = by[other]
            assert (list(c.claim.x), list(c.claim.known)) == FLIP
            assert ROSTER.check(c) == "forged"
            # it is the liar's signature of the forged bytes
            RING.roster("rulec").keys["L"].verify(c.signature, c.claim.message())


def test_forged_claims_are_refused_and_counted() -> None:
    p = protocol("signed")
    start(p)
    state = LiarState(Liar("L", "forge", about=frozenset({"T"})), K, "signed", keys=RING)
    run_period(p, Liars(InProcessTransport(LINKS), {"L": state}))
    assert p.counts.get("forged", 0) >= 3 * 3  # A, B, C each refuse the three forged claims


@pytest.mark.parametrize("mode", ["off", "unsigned", "signed"])
def test_drop_sends_nothing(mode: str) -> None:
    got, state, _ = received("drop", mode)
    assert got == {} and state.counts.get("withheld") == len(NOT_OWN)
    got, _, _ = received("drop", mode, frozenset({"T"}))  # about T only: nothing about T
    assert set(got) == set(NOT_OWN)
    for q in NOT_OWN:
        assert rows_about(got[q], "T") == [] and claims_about(got[q], "T") == []
        assert rows_about(got[q], "A") or claims_about(got[q], "A")


@pytest.mark.parametrize("mode", ["off", "unsigned"])
def test_replay_rows_are_the_last_period_rows_sent_as_this_ones(mode: str) -> None:
    got, _, _ = received("replay", mode, frozenset({"T"}))  # no earlier period: honest
    assert {q: rows_about(got[q], "T") for q in NOT_OWN} == {q: [HONEST] for q in NOT_OWN}
    got, _, _ = received("replay", mode, frozenset({"T"}), periods=2)
    # the last row L sent about T in period 7: eq. (8) stops sending once every row is exact
    # (after round 0, its own row); the unsigned protocol sends to the bound, the last one with
    # what A and B reported
    old = HONEST if mode == "off" else ([True, False, False], ALL)
    for q in NOT_OWN:
        assert rows_about(got[q], "T") == [old], q
        assert all(b.period == 8 for b in got[q])


def test_replay_claims_are_of_the_last_period_and_refused() -> None:
    got, _, _ = received("replay", "signed", frozenset({"T"}), periods=2)
    for q in NOT_OWN:
        claims = claims_about(got[q], "T")
        periods = sorted({c.claim.period for c in claims})
        assert periods == [7, 8]
        old = {c.claim.signer for c in claims if c.claim.period == 7}
        assert old == {"L", "A", "B"}  # the claims L held in period 7 (C knows nothing of T)
        assert all(ROSTER.check(c) is None for c in claims)
    p = protocol("signed")
    state = LiarState(Liar("L", "replay", about=frozenset({"T"})), K, "signed", keys=RING)
    for k in range(2):
        start(p, 7 + k)
        run_period(p, Liars(InProcessTransport(LINKS), {"L": state}))
    assert p.counts.get("replayed", 0) >= 3


@pytest.mark.parametrize("mode", ["off", "unsigned", "signed"])
@pytest.mark.parametrize(
    ("strategy", "x"),
    [("always-0", [False] * 3), ("false-coverage", [False] * 3), ("always-1", ALL), ("flip", ALL)],
)
def test_about_itself(mode: str, strategy: str, x: list[bool]) -> None:
    got, _, _ = received(strategy, mode, frozenset({"L"}))
    for q in NOT_OWN:
        if mode == "signed":
            said = [(list(c.claim.x), list(c.claim.known)) for c in claims_about(got[q], "L")]
            assert said == [(x, ALL)]
            assert claims_about(got[q], "T") and all(
                c.claim.known != tuple(ALL) or c.claim.x == (True, False, False)
                for c in claims_about(got[q], "T")
            )
        else:
            assert rows_about(got[q], "L") == [(x, ALL)]
            assert rows_about(got[q], "T") == [HONEST]  # its honest row about T stays


def test_plain_eq_8_believes_a_target_about_itself_the_resilient_one_never() -> None:
    ids = IDS
    # T lies about itself: all sectors occupied; A and B know nothing of T's third sub-event
    for mode in ("off", "signed", "unsigned"):
        p = protocol(mode)
        start(p)
        state = LiarState(Liar("T", "always-1", about=frozenset({"T"})), K, mode, keys=RING)
        run_period(p, Liars(InProcessTransport(LINKS), {"T": state}))
        obs, tgt, x, known, _ = p.rows()
        row = {(ids[int(o)], ids[int(t)]): (x[r].tolist(), known[r].tolist())
               for r, (o, t) in enumerate(zip(obs, tgt, strict=True))}  # fmt: skip
        c_x, _ = row[("C", "T")]
        if mode == "off":
            assert c_x == [True, True, True]  # the false 1s OR-ed in
        else:
            assert c_x[1:] == [False, False]  # never a 1 that nobody but T said


def test_outside_its_window_a_liar_is_honest() -> None:
    for mode in ("off", "signed"):
        p = protocol(mode)
        start(p, period=3)
        honest = p.outgoing()
        liar = Liar("L", "always-1", start=10.0, end=20.0)
        state = LiarState(liar, K, mode, keys=RING, period_s=2.0)
        d = Liars(InProcessTransport(LINKS), {"L": state}).exchange(0, honest, p)
        assert all(sent is honest for sent, _, _ in d.parts)
        assert not liar.active(4, 2.0) and liar.active(5, 2.0) and not liar.active(10, 2.0)


def test_lies_do_not_depend_on_the_round() -> None:
    """The fixed-point shortcut: a liar's lie to a receiver is the same in every round of a
    period whose honest bundle does not change."""
    for mode in ("off", "unsigned", "signed"):
        for strategy in STRATEGIES:
            state = LiarState(Liar("L", strategy, about=frozenset({"T", "L"})), K, mode, keys=RING)
            p = protocol(mode)
            start(p)
            b = p.outgoing().take([0]).bundles()[0]
            state.rewrite(b, "A", p)
            later = Bundle(b.team, b.sender, b.period, 5, b.targets, b.x, b.w, b.final, b.done,
                           b.claims, b.evidence)  # fmt: skip
            for q in NOT_OWN:
                one, two = state.lie(b, q), state.lie(later, q)
                assert (one is None) == (two is None)
                if one is not None and two is not None:
                    assert one.targets == two.targets and one.claims == two.claims
                    assert np.array_equal(one.x, two.x) and np.array_equal(one.w, two.w)


def test_liars_need_what_they_lie_with() -> None:
    with pytest.raises(ValueError, match="strategy"):
        Liar("L", "whisper")
    with pytest.raises(ValueError, match="window"):
        Liar("L", "flip", start=5.0, end=5.0)
    with pytest.raises(ValueError, match="own key"):
        LiarState(Liar("Z", "flip"), K, "signed", keys=RING)
    assert Liar("L", "flip").end == math.inf


# --- the tables ------------------------------------------------------------------------------

HEAD = """ruleset = "{ruleset}"
duration = 8.0
[communication]
range = 3000.0
[[agent]]
name = "A1"
state = {{ x = 0.0, y = 0.0, psi = 0.0, v = 18.0 }}
[[agent]]
name = "A2"
state = {{ x = 300.0, y = 400.0, psi = 0.0, v = 18.0 }}
[[agent]]
name = "A3"
state = {{ x = 300.0, y = -400.0, psi = 0.0, v = 18.0 }}
"""
PLANET = Path(__file__).resolve().parent.parent / "rulesets" / "planet.rules"


def load(tmp_path: Path, tables: str) -> object:
    """A scenario with these tables after its agents (keys outside a table: before them)."""
    from rulec.sim.scenario import load_scenario

    path = tmp_path / "s.toml"
    head = HEAD.format(ruleset=PLANET.as_posix())
    text = head + tables if tables.startswith("[") else tables + head
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def line_of(tables: str, offset: int) -> int:
    """The line in the file of line ``offset`` (0: the first) of the tables."""
    return offset + 1 + (HEAD.count("\n") if tables.startswith("[") else 0)


@pytest.mark.parametrize(
    ("tables", "line", "col", "words"),
    [
        ("[resilience]\nf = -1\n", 1, 1, "`f` must be a number of liars from 0 to 2"),
        ("[resilience]\nf = 3\n", 1, 1, "`f` must be a number of liars"),
        ("[resilience]\nf = true\n", 1, 1, "`f` must be"),
        ('[resilience]\nclaims = "sgned"\n', 1, 1, "`claims` must be one of"),
        ('[resilience]\nkey = "k"\n', 1, 1, "unknown key `key`"),
        ('[resilience]\nkeys = "nowhere/"\n', 1, 1, "is not a folder"),
        ("[resilience]\nkeys = 3\n", 1, 1, "`keys` must name a folder"),
        ('[resilience]\nf = 1\nclaims = "unsigned"\nkeys = "."\n', 3, 1, "go with signed claims"),
        ("resilience = 3\n", 0, 1, "`resilience` must be a table"),
        ('[liars.A9]\nstrategy = "flip"\n', 0, 1, "unknown robot `A9`"),
        ("[liars.A1]\nfrom = 1.0\n", 0, 1, "needs `strategy`"),
        ('[liars.A1]\nstrategy = "flips"\n', 1, 1, "`strategy` must be one of"),
        ("[liars.A1]\nstrategy = 3\n", 1, 1, "`strategy` must be one of"),
        ('[liars.A1]\nstrategy = "flip"\nfrom = -1.0\n', 2, 1, "`from` must be zero or positive"),
        ('[liars.A1]\nstrategy = "flip"\nuntil = "x"\n', 2, 1, "`until` must be a finite"),
        ('[liars.A1]\nstrategy = "flip"\nfrom = 4.0\nuntil = 2.0\n', 3, 1, "must come after"),
        ('[liars.A1]\nstrategy = "flip"\nabout = "A2"\n', 2, 1, "`about` must be a non-empty"),
        ('[liars.A1]\nstrategy = "flip"\nabout = []\n', 2, 1, "`about` must be a non-empty"),
        ('[liars.A1]\nstrategy = "flip"\nabout = ["A7"]\n', 2, 1, "unknown agent `A7`"),
        ('[liars.A1]\nstrategy = "flip"\nabout = [2]\n', 2, 1, "named by a string"),
        ('[liars.A1]\nstrategy = "flip"\nwhen = 2\n', 2, 1, "unknown key `when`"),
        ("[liars]\nA1 = 3\n", 1, 1, "`liars.A1` must be a table"),
        ("liars = 3\n", 0, 1, "`liars` must be tables"),
    ],
)
def test_bad_tables_are_refused_at_their_keys(
    tmp_path: Path, tables: str, line: int, col: int, words: str
) -> None:
    from rulec.sim.scenario import ScenarioError

    with pytest.raises(ScenarioError) as err:
        load(tmp_path, tables)
    found = [d for d in err.value.diagnostics if words in d.message]
    assert found, [d.message for d in err.value.diagnostics]
    span = found[0].span
    assert span is not None and span.file.endswith("s.toml")
    assert (span.line, span.column) == (line_of(tables, line), col), found[0].message


def test_good_tables_and_their_defaults(tmp_path: Path) -> None:
    s = load(tmp_path, '[resilience]\nf = 1\n[liars.A2]\nstrategy = "flip"\nfrom = 2.0\n'
                       'until = 6.0\nabout = ["A1", "A2"]\n')  # fmt: skip
    scenario = s[0]  # type: ignore[index]
    assert scenario.resilience.f == 1 and scenario.resilience.claims == "signed"
    assert scenario.liars.liars == (Liar("A2", "flip", 2.0, 6.0, frozenset({"A1", "A2"})),)
    assert not scenario.warnings
    s = load(tmp_path, '[liars.A2]\nstrategy = "drop"\n[liars.A3]\nstrategy = "flip"\n'
                       'about = ["A3"]\n')  # fmt: skip
    scenario = s[0]  # type: ignore[index]
    assert scenario.resilience is None
    # one liar about others (A3 only about itself) and f = 0: a warning
    assert [w.message for w in scenario.warnings] == [
        "1 liar about other robots and `f` = 0: with more liars than f the consensus may "
        "accept a lie"
    ]
    s = load(tmp_path, '[resilience]\nf = 0\n[liars.A2]\nstrategy = "drop"\nfrom = 9.0\n')
    assert any("after the run ends" in w.message for w in s[0].warnings)  # type: ignore[index]
    assert load(tmp_path, "[resilience]\n")[0].resilience.claims == "off"  # type: ignore[index]


def test_keys_from_a_folder_of_rulec_keys(tmp_path: Path) -> None:
    from rulec.keyfiles import write_team
    from rulec.sim.scenario import ScenarioError

    write_team(tmp_path / "keys", "sim", ["A1", "A2", "A3"])
    s = load(tmp_path, '[resilience]\nf = 1\nkeys = "keys"\n')
    assert s[0].resilience.keys == tmp_path / "keys"  # type: ignore[index]
    (tmp_path / "keys" / "A2.key").unlink()
    with pytest.raises(ScenarioError) as err:
        load(tmp_path, '[resilience]\nf = 1\nkeys = "keys"\n')
    messages = [(d.message, d.span.file if d.span else "") for d in err.value.diagnostics]
    assert any("cannot sign for the team" in m and f.endswith("s.toml") for m, f in messages)
    assert any("A2" in m and f.endswith("A2.key") for m, f in messages)


def test_a_liar_never_sends_a_proof_against_itself() -> None:
    """Its honest protocol sees its lie come back (two claims of its own) and holds the proof,
    which it reports as its own key misused without excluding itself; the liar does not forward
    the proof, so only an equivocation the others see excludes it."""
    p = protocol("signed")
    assert isinstance(p, ResilientProtocol)
    state = LiarState(Liar("L", "flip", about=frozenset({"T"})), K, "signed", keys=RING)
    for k in range(2):
        start(p, 7 + k)
        run_period(p, Liars(InProcessTransport(LINKS), {"L": state}))
    assert not p.excluded["L"]  # a robot never excludes itself
    assert [a.kind for a in p.alarms if a.robot == "L"] == ["own key misused"], p.alarms
    assert all("L" not in p.excluded[q] for q in ("A", "B", "C", "T"))
    assert not [a for a in p.alarms if a.kind == "equivocation"], p.alarms


def test_a_liar_plan_travels_in_an_observations_frame() -> None:
    from rulec.runtime.frames import FrameError, observations_frame, read_observations
    from rulec.runtime.monitor import Observations
    from rulec.sim.liars import LiarPlan, node_liar, plan_json, plan_of

    plan = LiarPlan(
        (Liar("A", "flip", 2.0, 8.0, frozenset({"T", "A"})), Liar("B", "drop")), period=2.0
    )
    assert plan_of(plan_json(plan)) == plan
    with pytest.raises(ValueError, match="not a liar plan"):
        plan_of({"period": 1.0, "liars": [{"robot": "A"}]})
    with pytest.raises(ValueError, match="not a liar plan"):
        plan_of({"period": 1.0, "liars": [{"robot": "A", "strategy": "fib", "from": 0,
                                           "until": None, "about": None}]})  # fmt: skip
    z = np.zeros(1)
    obs = Observations(
        k=0, t=0.0, ids=IDS, observer=np.array([1]), target=np.array([4]),
        pose=np.zeros((1, 3)), state=np.zeros((1, 1)), sigma=z, observer_pose=np.zeros((1, 3)),
        seen_pair=np.zeros(0, dtype=np.int64), seen_pose=np.zeros((0, 3)), seen_sigma=np.zeros(0),
    )  # fmt: skip
    frame = read_observations(observations_frame("A", obs, ["B"], liars=plan_json(plan)))
    assert frame.liars is not None and plan_of(frame.liars) == plan
    assert read_observations(observations_frame("A", obs, ["B"])).liars is None
    # a node of A lies in its own consensus, one of C does not lie
    resilient = ResilientProtocol(K, 1, keys=RING, roster=ROSTER)
    state = node_liar(frame.liars, "A", K, resilient)
    assert state is not None and state.mode == "signed" and state.liar == plan.liars[0]
    assert node_liar(frame.liars, "C", K, resilient) is None
    plain = node_liar(frame.liars, "A", K, None)
    assert plain is not None and plain.mode == "off"
    from rulec.runtime.frames import pack, unpack

    meta, arrays = unpack(observations_frame("A", obs, ["B"]), "observations")
    meta["liars"] = [1, 2]
    with pytest.raises(FrameError, match="liar plan"):
        read_observations(pack(meta, arrays))
