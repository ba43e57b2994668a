"""Signed claims and their keys: canonical bytes, signatures, rosters, evidence, and bundles that
carry them (rulec.runtime.claims, rulec.runtime.keys, the claims section of a bundle)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec.runtime.claims import Claim, ClaimError, Evidence, SignedClaim
from rulec.runtime.keys import Keyring, simulation_keys
from rulec.runtime.protocol import Bundle, MessageError

RING, ROSTER = simulation_keys(["A1", "A2", "A3"], seed=7, team="t")


def claim(signer: str = "A1", x: tuple[bool, ...] = (True, False, False), **kw: object) -> Claim:
    fields: dict[str, object] = dict(
        team="t", session="run", period=4, target="A2", signer=signer, x=x,
        known=(True, True, False),
    )  # fmt: skip
    fields.update(kw)
    return Claim(**fields)  # type: ignore[arg-type]


bits = st.lists(st.booleans(), min_size=0, max_size=20)


@st.composite
def claims(draw: st.DrawFn) -> Claim:
    known = draw(bits)
    x = tuple(k and draw(st.booleans()) for k in known)
    name = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=1,
                   max_size=6)  # fmt: skip
    return Claim(draw(name), draw(st.text(max_size=4)), draw(st.integers(0, 2**32 - 1)),
                 draw(name), draw(name), x, tuple(known))  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(claims())
def test_a_claim_decodes_to_itself(c: Claim) -> None:
    signed = SignedClaim(c, bytes(64))
    assert SignedClaim.decode(signed.encode()) == signed
    assert SignedClaim.decode(SignedClaim(c).encode()) == SignedClaim(c)


def _canonical(c: Claim) -> bytes:
    """The canonical bytes as the module docstring lays them out, written out again."""
    out = b"rulec-claim" + bytes([1]) + c.period.to_bytes(4, "little")
    out += len(c.x).to_bytes(2, "little")
    for name in (c.team, c.session, c.target, c.signer):
        raw = name.encode("utf-8")
        out += bytes([len(raw)]) + raw
    bits = "".join("1" if b else "0" for b in c.x + c.known)
    bits += "0" * (-len(bits) % 8)
    return out + bytes(int(bits[i : i + 8], 2) for i in range(0, len(bits), 8))


@settings(max_examples=60, deadline=None)
@given(st.lists(claims(), min_size=1, max_size=4), st.data())
def test_a_claims_bytes_are_its_own_however_often_asked(
    cs: list[Claim], data: st.DataObject
) -> None:
    """message() is computed once per claim: each claim keeps its own bytes, asked any number
    of times in any order, and a claim made from another by replace() has its own."""
    order = data.draw(st.lists(st.sampled_from(range(len(cs))), max_size=12))
    for i in order:
        assert cs[i].message() == _canonical(cs[i])
    for c in cs:
        assert c.message() == c.message() == _canonical(c)
        other = replace(c, period=(c.period + 1) % 2**32)
        assert other.message() == _canonical(other) != c.message()
        assert other == replace(c, period=other.period) and hash(other) == hash(replace(other))


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=80))
def test_bytes_are_a_claim_or_refused_with_a_reason(raw: bytes) -> None:
    data = SignedClaim(claim(), bytes(64)).encode()
    for candidate in (raw, data[: len(raw) % len(data)], data[:20] + raw):
        try:
            got = SignedClaim.decode(candidate)
        except ClaimError:
            continue
        assert got.encode() == candidate


def test_a_signature_binds_every_field() -> None:
    signed = RING.sign(claim())
    assert ROSTER.check(signed) is None
    for change in (
        dict(x=(False, False, False)), dict(period=5), dict(target="A3"), dict(session="other"),
        dict(team="u"), dict(known=(True, True, True)),
    ):  # fmt: skip
        assert ROSTER.check(SignedClaim(claim(**change), signed.signature)) == "forged", change


def test_refusals_say_why() -> None:
    assert ROSTER.check(SignedClaim(claim())) == "unsigned"
    other, _ = simulation_keys(["B9"], seed=7, team="t")
    assert ROSTER.check(other.sign(claim(signer="B9"))) == "unknown signer"
    # a key of another seed signs in A1's name: the roster's A1 key refuses it
    impostor, _ = simulation_keys(["A1"], seed=8, team="t")
    assert ROSTER.check(impostor.sign(claim())) == "forged"


def test_the_roster_checks_each_signature_once() -> None:
    _, roster = simulation_keys(["A1"], seed=7, team="t")
    signed = RING.sign(claim())
    for _ in range(5):
        assert roster.check(signed) is None
    assert roster.checked == 1


def test_evidence_proves_only_two_different_signed_claims_of_one_slot() -> None:
    a, b = RING.sign(claim()), RING.sign(claim(x=(False, False, False)))
    assert ROSTER.proves(Evidence(a, b))
    assert not ROSTER.proves(Evidence(a, a))  # the same claim twice
    assert not ROSTER.proves(Evidence(a, RING.sign(claim(period=5))))  # another period
    assert not ROSTER.proves(Evidence(a, RING.sign(claim(signer="A3"))))  # another signer
    assert not ROSTER.proves(Evidence(a, SignedClaim(b.claim, a.signature)))  # b not signed
    proof, end = Evidence.parse(Evidence(a, b).encode())
    assert proof == Evidence(a, b) and end == len(Evidence(a, b).encode())


def test_simulation_keys_are_reproducible_and_distinct() -> None:
    again, _ = simulation_keys(["A1", "A2"], seed=7, team="t")
    assert again.private_bytes("A1") == RING.private_bytes("A1")
    assert RING.private_bytes("A1") != RING.private_bytes("A2")
    assert simulation_keys(["A1"], seed=8)[0].private_bytes("A1") != RING.private_bytes("A1")
    with pytest.raises(ValueError, match="no private key for 'B1'"):
        Keyring({}).sign(claim(signer="B1"))


def test_claims_are_checked_when_made() -> None:
    with pytest.raises(ValueError, match="x implies known"):
        claim(x=(False, False, True))
    with pytest.raises(ValueError, match="one length"):
        claim(x=(True,))
    with pytest.raises(ValueError, match="signer"):
        claim(signer="")


def bundle(**kw: object) -> Bundle:
    return Bundle("t", "A1", 4, 1, ("A2",), np.ones((1, 3), bool), np.zeros((1, 3), bool),
                  np.zeros(1, bool), **kw)  # type: ignore[arg-type]  # fmt: skip


def test_a_bundle_carries_claims_and_proofs() -> None:
    a, b = RING.sign(claim()), RING.sign(claim(x=(False, False, False)))
    for kw in (dict(claims=(a, b)), dict(evidence=(Evidence(a, b),)),
               dict(claims=(a,), evidence=(Evidence(a, b),))):  # fmt: skip
        sent = bundle(**kw)
        got = Bundle.decode(sent.encode())
        assert got.claims == sent.claims and got.evidence == sent.evidence
        assert got.encode() == sent.encode()
    plain = bundle()
    assert Bundle.decode(plain.encode()).claims == () and len(plain.encode()) == 14 + 2 + 3 + 3 + 1


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=40), st.integers(0, 200))
def test_a_damaged_claims_section_is_refused(junk: bytes, cut: int) -> None:
    data = bundle(claims=(RING.sign(claim()),)).encode()
    for raw in (data[: len(data) - 1 - cut % 90], data + junk[:1] if junk else data + b"\0",
                data[:27] + junk):  # fmt: skip
        try:
            got = Bundle.decode(raw)
        except MessageError:
            continue
        assert got.encode() == raw
