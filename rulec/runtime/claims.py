"""Signed claims: what an observer says it knows of a target, bound to it by an Ed25519 signature.

The resilient consensus (:mod:`rulec.runtime.resilient`, LANGUAGE.md §4.7) floods claims instead
of OR-ed bits. A :class:`Claim` is one observer's own knowledge of one target's κ sub-events in
one period: ``x`` (the sub-events it measured occupied; never a false 1) and ``known`` (where ``x``
is exact: the regions it sees wholly, and every measured 1). The signer signs the claim's
canonical bytes (:meth:`Claim.message`) with its private key (``rulec.runtime.keys.Keyring``);
relays forward the :class:`SignedClaim` unchanged and cannot forge one, since a receiver checks it
against the team's public keys (``rulec.runtime.keys.Roster``). Two different claims signed by one
signer for the same target and period are :class:`Evidence` of equivocation: anyone can check it,
and the signer is excluded. This module only encodes and decodes; signing and checking are in
:mod:`rulec.runtime.keys`.

Canonical bytes of a claim (all integers little-endian)::

    b"rulec-claim" (11 bytes) · version (1 byte, 1) · period (u32) · κ (u16)
    · team · session · target · signer   (each a length byte, then UTF-8; session may be empty)
    · x · known                          (2κ bits, most significant bit first, zero padding)

A signed claim on the wire is those bytes, then a length byte (64, or 0 for an unsigned claim) and
the signature.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SIGNATURE",
    "Claim",
    "ClaimError",
    "Evidence",
    "SignedClaim",
    "same_slot",
]

TAG = b"rulec-claim"
VERSION = 1
SIGNATURE = 64  # bytes of an Ed25519 signature
MAX_NAME = 255
MAX_PERIOD = 0xFFFFFFFF
MAX_KAPPA = 0xFFFF
_HEAD = struct.Struct("<BIH")  # version, period, κ


class ClaimError(ValueError):
    """Bytes that are not a claim of this version (malformed, truncated, other version)."""


@dataclass(frozen=True)
class Claim:
    """Observer ``signer``'s own knowledge of ``target``'s sub-events in ``period`` of the run
    ``session`` of ``team``: ``x`` (κ,) measured 1s, ``known`` (κ,) where x is exact."""

    team: str
    session: str
    period: int
    target: str
    signer: str
    x: tuple[bool, ...]
    known: tuple[bool, ...]

    def __post_init__(self) -> None:
        x = tuple(bool(b) for b in self.x)
        known = tuple(bool(b) for b in self.known)
        if len(x) != len(known) or len(x) > MAX_KAPPA:
            raise ValueError(f"a claim needs x and known of one length <= {MAX_KAPPA}")
        if any(a and not k for a, k in zip(x, known, strict=True)):
            raise ValueError("a claim's measured 1s are known: x implies known")
        for what in ("team", "target", "signer"):
            _check_name(getattr(self, what), what, empty=False)
        _check_name(self.session, "session", empty=True)
        if not (isinstance(self.period, int) and 0 <= self.period <= MAX_PERIOD):
            raise ValueError(f"a claim's period is 0 … {MAX_PERIOD}, not {self.period!r}")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "known", known)

    @property
    def kappa(self) -> int:
        return len(self.x)

    def value(self, subevent: int) -> bool | None:
        """The claimed value of a sub-event, None where the claim says nothing of it."""
        return self.x[subevent] if self.known[subevent] else None

    def message(self) -> bytes:
        """The canonical bytes that are signed (module docstring). A claim does not change, so
        they are computed once: a roster's memory and every relay of a copy ask for them."""
        done: bytes | None = self.__dict__.get("_message")
        if done is not None:
            return done
        head = TAG + _HEAD.pack(VERSION, self.period, self.kappa)
        names = b"".join(
            _name_bytes(n) for n in (self.team, self.session, self.target, self.signer)
        )
        bits = np.packbits(np.array(self.x + self.known, dtype=bool)).tobytes()
        out = head + names + bits
        object.__setattr__(self, "_message", out)
        return out

    @classmethod
    def parse(cls, data: bytes, at: int = 0) -> tuple[Claim, int]:
        """Canonical bytes at offset ``at`` → (the claim, the offset after it); ClaimError if
        they are not one."""
        raw = bytes(data)
        end = at + len(TAG) + _HEAD.size
        if raw[at : at + len(TAG)] != TAG or len(raw) < end:
            raise ClaimError("not a rulec claim (it does not begin with 'rulec-claim')")
        version, period, kappa = _HEAD.unpack_from(raw, at + len(TAG))
        if version != VERSION:
            raise ClaimError(f"claim version {version}; this runtime reads version {VERSION}")
        at = end
        names: list[str] = []
        for what in ("team", "session", "target", "signer"):
            if at >= len(raw):
                raise ClaimError(f"truncated before its {what}")
            n = raw[at]
            chunk = raw[at + 1 : at + 1 + n]
            if len(chunk) != n or (n == 0 and what != "session"):
                raise ClaimError(f"truncated or empty {what}")
            try:
                names.append(chunk.decode("utf-8"))
            except UnicodeDecodeError as e:
                raise ClaimError(f"its {what} is not UTF-8: {e.reason}") from None
            at += 1 + n
        nbytes = (2 * kappa + 7) // 8
        body = raw[at : at + nbytes]
        if len(body) != nbytes:
            raise ClaimError(f"truncated in its bits ({len(body)} of {nbytes} bytes)")
        bits = np.unpackbits(np.frombuffer(body, dtype=np.uint8)).astype(bool)
        if bits[2 * kappa :].any():
            raise ClaimError("padding bits are not zero")
        x = tuple(bool(b) for b in bits[:kappa])
        known = tuple(bool(b) for b in bits[kappa : 2 * kappa])
        try:
            claim = cls(names[0], names[1], int(period), names[2], names[3], x, known)
        except ValueError as e:
            raise ClaimError(str(e)) from None
        return claim, at + nbytes


@dataclass(frozen=True)
class SignedClaim:
    """A claim and its signer's signature over :meth:`Claim.message` (b"": unsigned)."""

    claim: Claim
    signature: bytes = b""

    def __post_init__(self) -> None:
        if len(self.signature) not in (0, SIGNATURE):
            raise ValueError(
                f"a signature is {SIGNATURE} bytes (or none), not {len(self.signature)}"
            )
        object.__setattr__(self, "signature", bytes(self.signature))

    def encode(self) -> bytes:
        """The claim's canonical bytes, a length byte and the signature."""
        return self.claim.message() + bytes([len(self.signature)]) + self.signature

    @classmethod
    def parse(cls, data: bytes, at: int = 0) -> tuple[SignedClaim, int]:
        """Bytes at offset ``at`` → (the signed claim, the offset after it)."""
        claim, at = Claim.parse(data, at)
        raw = bytes(data)
        if at >= len(raw) or raw[at] not in (0, SIGNATURE):
            raise ClaimError(f"a signature is {SIGNATURE} bytes (or none)")
        n = raw[at]
        sig = raw[at + 1 : at + 1 + n]
        if len(sig) != n:
            raise ClaimError("truncated in its signature")
        return cls(claim, sig), at + 1 + n

    @classmethod
    def decode(cls, data: bytes) -> SignedClaim:
        """Exactly one signed claim's bytes → it."""
        signed, at = cls.parse(data)
        if at != len(data):
            raise ClaimError(f"{len(data) - at} bytes after the claim")
        return signed


@dataclass(frozen=True)
class Evidence:
    """Two different claims of one signer for one target, period, session and team, both
    signed: proof that the signer equivocated (:meth:`rulec.runtime.keys.Roster.proves`)."""

    first: SignedClaim
    second: SignedClaim

    @property
    def signer(self) -> str:
        return self.first.claim.signer

    def encode(self) -> bytes:
        return self.first.encode() + self.second.encode()

    @classmethod
    def parse(cls, data: bytes, at: int = 0) -> tuple[Evidence, int]:
        first, at = SignedClaim.parse(data, at)
        second, at = SignedClaim.parse(data, at)
        return cls(first, second), at


def same_slot(a: Claim, b: Claim) -> bool:
    """Whether two claims are about one target and period of one run, by one signer."""
    return (a.team, a.session, a.period, a.target, a.signer) == (
        b.team,
        b.session,
        b.period,
        b.target,
        b.signer,
    )


def _check_name(name: object, what: str, *, empty: bool) -> None:
    ok = isinstance(name, str) and (empty or name) and len(name.encode("utf-8")) <= MAX_NAME
    if not ok:
        raise ValueError(f"a claim's {what} is a name of at most {MAX_NAME} bytes: {name!r}")


def _name_bytes(name: str) -> bytes:
    b = name.encode("utf-8")
    return bytes([len(b)]) + b
