"""Keys of a team: Ed25519 private keys by robot id, and the roster of public keys that binds
them to robot ids (LANGUAGE.md §4.7, ``rulec keys``).

A :class:`Keyring` signs claims (:class:`rulec.runtime.claims.Claim`); a :class:`Roster` checks
them: it says why a signed claim is refused (``unsigned``, ``unknown signer``, ``forged``) and
whether :class:`~rulec.runtime.claims.Evidence` proves an equivocation. Ed25519 comes from the
``cryptography`` package (OpenSSL): a signature is deterministic, about 30 µs to make and 100 µs
to check here; a roster checks each distinct (signer, bytes, signature) once and keeps the answer
(up to :data:`CACHE` of them), so a claim relayed by several neighbours costs one check.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from rulec.runtime.claims import Claim, Evidence, SignedClaim, same_slot

__all__ = ["CACHE", "Keyring", "Roster", "simulation_keys"]

CACHE = 1 << 16
"""Verification answers a roster keeps before it starts afresh."""


class Keyring:
    """The private keys a process holds, by robot id (on board: the robot's own one)."""

    def __init__(self, keys: Mapping[str, Ed25519PrivateKey]) -> None:
        self._keys = dict(keys)

    def __contains__(self, robot: object) -> bool:
        return robot in self._keys

    @property
    def robots(self) -> frozenset[str]:
        return frozenset(self._keys)

    def sign(self, claim: Claim) -> SignedClaim:
        """A claim → signed with its signer's key (ValueError if this keyring has none)."""
        key = self._keys.get(claim.signer)
        if key is None:
            raise ValueError(f"no private key for {claim.signer!r} in this keyring")
        return SignedClaim(claim, key.sign(claim.message()))

    def roster(self, team: str) -> Roster:
        """The public keys of the robots of this keyring, as a roster of ``team``."""
        return Roster(team, {r: k.public_key() for r, k in self._keys.items()})

    def private_bytes(self, robot: str) -> bytes:
        """A robot's raw 32-byte private key (for writing it to a key file)."""
        return self._keys[robot].private_bytes(
            serialization.Encoding.Raw,
            serialization.PrivateFormat.Raw,
            serialization.NoEncryption(),
        )


@dataclass
class Roster:
    """A team's public keys bound to robot ids: who may sign, and with which key.

    :meth:`check` says why a signed claim is refused (None: it verifies); each distinct
    (signer, message, signature) is verified once (the answer is kept, up to :data:`CACHE`)."""

    team: str
    keys: Mapping[str, Ed25519PublicKey]
    _seen: dict[tuple[str, bytes, bytes], bool] = field(default_factory=dict, repr=False)
    checked: int = 0
    """Signatures actually verified (not answered from memory)."""

    @property
    def robots(self) -> frozenset[str]:
        return frozenset(self.keys)

    def check(self, signed: SignedClaim) -> str | None:
        """None if the claim is signed by its signer's key of this roster; else the reason it is
        refused: ``unsigned``, ``unknown signer`` or ``forged``."""
        claim = signed.claim
        if not signed.signature:
            return "unsigned"
        key = self.keys.get(claim.signer)
        if key is None:
            return "unknown signer"
        message = claim.message()
        memo = (claim.signer, message, signed.signature)
        ok = self._seen.get(memo)
        if ok is None:
            self.checked += 1
            try:
                key.verify(signed.signature, message)
                ok = True
            except InvalidSignature:
                ok = False
            if len(self._seen) >= CACHE:
                self._seen.clear()
            self._seen[memo] = ok
        return None if ok else "forged"

    def proves(self, evidence: Evidence) -> bool:
        """Whether evidence proves its signer equivocated: two different claims of one slot
        (:func:`same_slot`), both verifying."""
        a, b = evidence.first, evidence.second
        return (
            same_slot(a.claim, b.claim)
            and a.claim != b.claim
            and self.check(a) is None
            and self.check(b) is None
        )


def simulation_keys(ids: Iterable[str], seed: int, team: str = "rulec") -> tuple[Keyring, Roster]:
    """Keys for a simulated team, reproducible from ``seed``: robot ``id``'s private key is the
    32-byte BLAKE2b digest of ``b"rulec.sim-keys:" + seed (8 bytes, little-endian) + id``.
    Anyone who knows the seed knows every key: for simulations only (``rulec keys`` makes real
    ones)."""
    salt = b"rulec.sim-keys:" + int(seed & ((1 << 64) - 1)).to_bytes(8, "little")
    keys = {
        i: Ed25519PrivateKey.from_private_bytes(
            hashlib.blake2b(salt + i.encode("utf-8"), digest_size=32).digest()
        )
        for i in ids
    }
    ring = Keyring(keys)
    return ring, ring.roster(team)
