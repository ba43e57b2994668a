"""Key files: a team's roster and its robots' private keys on disk (``rulec keys``,
docs/NETWORK.md "Keys and rosters").

A folder of keys holds ``roster.toml`` (the team's name and each robot id's Ed25519 public key,
64 hex digits) and one private key per robot, ``<id>.key`` (PEM, PKCS#8, unencrypted, mode
0600). A robot carries the roster and its own key only. :func:`write_team` makes a team's keys
and roster; :func:`load_roster` reads a roster into a :class:`~rulec.runtime.keys.Roster`;
:func:`load_keyring` reads robots' keys into a :class:`~rulec.runtime.keys.Keyring`, each checked
against the roster; :func:`check_team` checks a folder. Every problem is a diagnostic naming the
file, line and column and what was expected (:class:`KeyFileError`); no excerpt of a key file is
ever shown. The runtime (:mod:`rulec.runtime.keys`) holds keys in memory and does no file I/O.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import stat
import tempfile
import tomllib
import unicodedata
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from cryptography.exceptions import UnsupportedAlgorithm
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from rulec.diagnostics import Diagnostic, RulecError, Span, did_you_mean
from rulec.runtime.keys import Keyring, Roster
from rulec.sim.reader import Reader, show

__all__ = [
    "FORMAT",
    "ROSTER",
    "SCENARIO_TEAM",
    "KeyFileError",
    "TeamCheck",
    "check_name",
    "check_team",
    "key_path",
    "keys_folder_problem",
    "load_keyring",
    "load_roster",
    "public_hex",
    "write_team",
]

ROSTER = "roster.toml"
"""The roster's file name in a folder of keys."""
FORMAT = 1
"""The roster format this rulec reads and writes."""
SUFFIX = ".key"
SCENARIO_TEAM = "sim"
"""The team a scenario runs as over Zenoh (``rulec.sim.networked.TEAM``): the default team of
``rulec keys SCENARIO.toml``."""
MAX_ROSTER = 4 << 20  # bytes
MAX_KEY = 16 << 10  # bytes; an Ed25519 PKCS#8 PEM is 119
MAX_NAME = 255  # UTF-8 bytes: the longest name a claim carries (rulec.runtime.claims)
MAX_FILE_NAME = 255  # bytes of a file's name on common file systems
_NAME = re.compile(r"[^/*$#?\s]+")  # one chunk of a Zenoh key (rulec.runtime.zenoh_transport)
_BARE = re.compile(r"[A-Za-z0-9_-]+")  # a TOML bare key
_HEX = re.compile(r"[0-9A-Fa-f]*")
TOP_KEYS = {"format", "team", "robots"}
_PEM_BEGIN, _PEM_END = b"-----BEGIN PRIVATE KEY-----", b"-----END PRIVATE KEY-----"


class KeyFileError(RulecError):
    """A roster or key file that cannot be used; carries every diagnostic found."""


@dataclass(frozen=True)
class TeamCheck:
    """What :func:`check_team` found in a folder of keys: the roster's team and robots, the
    robots whose key file is there and matches (``ok``), those without one (``absent``: a robot
    carries its own key only), and the problems (empty: the folder is sound)."""

    folder: Path
    team: str | None
    robots: tuple[str, ...]
    ok: tuple[str, ...] = ()
    absent: tuple[str, ...] = ()
    problems: tuple[Diagnostic, ...] = ()
    sources: dict[str, str] = field(default_factory=dict)  # the roster's text, for excerpts


def check_name(name: object, what: str) -> str | None:
    """Why ``name`` cannot be a team name or robot id (None: it can): one chunk of a Zenoh key
    (no ``/ * $ # ?`` nor white space), no control character, at most 255 UTF-8 bytes."""
    if not isinstance(name, str):
        return f"{what} must be a string, not {show(name)}"
    if not _NAME.fullmatch(name):
        return (
            f"{what} {name!r} is not a name: use letters, digits, '-', '_', '.' "
            "(no '/', '*', '$', '#', '?' or white space)"
        )
    if any(unicodedata.category(c).startswith("C") for c in name):
        return f"{what} {name!r} holds a control or unassigned character"
    if len(name.encode("utf-8")) > MAX_NAME:
        return f"{what} is over {MAX_NAME} bytes of UTF-8"
    return None


def key_path(folder: str | Path, robot: str) -> Path:
    """The private key file of ``robot`` in a folder of keys."""
    return Path(folder) / f"{robot}{SUFFIX}"


def public_hex(key: Ed25519PublicKey) -> str:
    """A public key → its raw 32 bytes as 64 lowercase hex digits (the roster's form)."""
    return key.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw).hex()


# --- the roster ---------------------------------------------------------------------------------


def roster_text(team: str, keys: dict[str, Ed25519PublicKey]) -> str:
    """A team's public keys → the text of its roster.toml (ids in the order given)."""
    lines = [
        f"# The public keys of the robots of team {team} (written by `rulec keys`).",
        "# Give this file to every robot of the team; it holds no secret.",
        f"format = {FORMAT}",
        f"team = {_toml_string(team)}",
        "",
        "[robots]  # robot id = its Ed25519 public key, 32 bytes as 64 hex digits",
    ]
    lines += [f"{_toml_key(r)} = {_toml_string(public_hex(k))}" for r, k in keys.items()]
    return "\n".join(lines) + "\n"


def _toml_string(text: str) -> str:
    # JSON's escapes are TOML's for a string without control characters (check_name)
    return json.dumps(text, ensure_ascii=False)


def _toml_key(name: str) -> str:
    return name if _BARE.fullmatch(name) else _toml_string(name)


def load_roster(path: str | Path, team: str | None = None) -> Roster:
    """A roster.toml → its :class:`Roster`; with ``team``, the roster must be that team's.
    KeyFileError (every problem, with its line and column) if it cannot be used."""
    roster, _ = _read_roster(Path(path), team)
    return roster


def _read_roster(path: Path, team: str | None) -> tuple[Roster, str]:
    file = str(path)
    text = _read_text(path, MAX_ROSTER, "roster")
    r = Reader(file, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise KeyFileError([_toml_problem(file, text, err)], {file: text}) from None
    for k in data:
        if k not in TOP_KEYS:
            _error(
                r,
                f"unknown key `{k}` in a roster",
                k,
                hint=did_you_mean(k, TOP_KEYS) or "a roster holds `format`, `team` and `[robots]`",
            )
    version = data.get("format", FORMAT)
    if version != FORMAT or isinstance(version, bool):
        _error(
            r,
            f"roster format {version!r}; this rulec reads format {FORMAT}",
            "format",
            hint=f"`format = {FORMAT}`, or write the roster again with `rulec keys`",
        )
    name = data.get("team")
    why = check_name(name, "`team`") if name is not None else "a roster needs `team = NAME`"
    if why:
        _error(r, why, "team")
    elif team is not None and name != team:
        _error(
            r,
            f"this is the roster of team `{name}`, not of team `{team}`",
            "team",
            hint="use the roster of the robot's team, or give its team",
        )
    robots = data.get("robots")
    keys: dict[str, Ed25519PublicKey] = {}
    if not isinstance(robots, dict) or not robots:
        what = "missing" if robots is None else show(robots)
        _error(
            r,
            f"a roster needs a table `[robots]` of robot id = public key, not {what}",
            "robots",
            hint='[robots]\nA1 = "<64 hex digits>"',
        )
        robots = {}
    owner: dict[bytes, str] = {}
    for robot, value in robots.items():
        at = _robot_span(r, robot)
        why = check_name(robot, "a robot id")
        if why:
            r.problems.append(Diagnostic("roster", "error", why, at))
            continue
        raw = _public_bytes(value)
        if isinstance(raw, str):
            r.problems.append(
                Diagnostic("roster", "error", f"robot `{robot}`: {raw}", at, _KEY_HINT)
            )
            continue
        if raw in owner:
            r.problems.append(
                Diagnostic(
                    "roster",
                    "error",
                    f"robots `{owner[raw]}` and `{robot}` have the same public key: either "
                    "could sign in the other's name",
                    at,
                    "give each robot its own key (`rulec keys` makes them)",
                )
            )
            continue
        owner[raw] = robot
        keys[robot] = Ed25519PublicKey.from_public_bytes(raw)
    if r.problems:
        raise KeyFileError(r.problems, {file: text})
    assert isinstance(name, str)
    return Roster(name, keys), text


def _error(r: Reader, message: str, *keys: str, hint: str | None = None) -> None:
    r.problems.append(Diagnostic("roster", "error", message, r.where(*keys), hint))


_KEY_HINT = "a public key is 32 bytes as 64 hex digits, as `rulec keys` writes it"


def _public_bytes(value: object) -> bytes | str:
    """A roster's value → the 32 raw bytes of a public key, or what is wrong with it."""
    if not isinstance(value, str):
        return f"a public key is a string of 64 hex digits, not {show(value)}"
    bad = _HEX.match(value)
    end = bad.end() if bad else 0
    if end < len(value):
        return f"the public key is not hex: {value[end]!r} at its character {end + 1}"
    if len(value) != 64:
        return f"the public key must be 64 hex digits (32 bytes), not {len(value)}"
    return bytes.fromhex(value)


def _robot_span(r: Reader, robot: str) -> Span:
    """Where the key ``robot`` of ``[robots]`` is written (bare or quoted; best effort)."""
    head = re.search(r"(?m)^\s*\[\s*robots\s*\]", r.text)
    start = head.end() if head else 0
    for form in (re.escape(robot), re.escape(_toml_string(robot)), re.escape(repr(robot))):
        m = re.compile(rf"(?m)^[ \t]*({form})[ \t]*=").search(r.text, start)
        if m:
            line = r.text.count("\n", 0, m.start(1)) + 1
            col = m.start(1) - (r.text.rfind("\n", 0, m.start(1)) + 1) + 1
            return Span(r.file, line, col, line, col + 1)
    return r.where("robots")


def _toml_problem(file: str, text: str, err: tomllib.TOMLDecodeError) -> Diagnostic:
    """tomllib's error → a diagnostic at its line and column (a key given twice named, with
    the line of its first occurrence)."""
    m = re.search(r"\(at line (\d+), column (\d+)\)", str(err))
    line, col = (int(m.group(1)), int(m.group(2))) if m else (1, 1)
    msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(err))
    lines = text.splitlines()
    if msg.startswith("Cannot overwrite a value") and 0 < line <= len(lines):
        name = lines[line - 1].split("=", 1)[0].strip()
        first = next(
            (
                i + 1
                for i, t in enumerate(lines[: line - 1])
                if "=" in t and t.split("=", 1)[0].strip() == name
            ),
            None,
        )
        col = lines[line - 1].find(name) + 1 or 1
        where = f" (first at line {first})" if first else ""
        msg = f"`{name.strip(chr(34))}` is given twice{where}: each robot once, with one key"
        return Diagnostic("roster", "error", msg, Span(file, line, col, line, col + 1))
    return Diagnostic(
        "roster", "error", f"not valid TOML: {msg}", Span(file, line, col, line, col + 1)
    )


# --- private keys ------------------------------------------------------------------------------


def load_keyring(folder: str | Path, ids: Iterable[str], roster: Roster | None = None) -> Keyring:
    """The private keys ``<id>.key`` of ``ids`` in ``folder`` → a :class:`Keyring`, each key
    checked against ``roster`` (default: the folder's roster.toml). KeyFileError for a missing,
    unprotected, unreadable or foreign key, or one that does not match the roster."""
    folder = Path(folder)
    if roster is None:
        roster = load_roster(folder / ROSTER)
    keys: dict[str, Ed25519PrivateKey] = {}
    problems: list[Diagnostic] = []
    for robot in ids:
        got = _private_key(key_path(folder, robot), robot, roster, folder / ROSTER)
        if isinstance(got, Diagnostic):
            problems.append(got)
        else:
            keys[robot] = got
    if problems:
        raise KeyFileError(problems)
    return Keyring(keys)


def _key_problem(path: Path, message: str, hint: str | None = None) -> Diagnostic:
    return Diagnostic("key", "error", message, Span(str(path), 1, 1, 1, 2), hint)


def _private_key(
    path: Path, robot: str, roster: Roster, roster_path: Path
) -> Ed25519PrivateKey | Diagnostic:
    """A robot's key file → its key, or the problem (never an excerpt of the file)."""
    if robot not in roster.keys:
        known = ", ".join(sorted(roster.keys)[:10])
        return _key_problem(
            path,
            f"robot `{robot}` is not in the roster {roster_path} of team `{roster.team}` "
            f"(its robots: {known})",
            did_you_mean(robot, roster.keys),
        )
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)  # non-blocking: a FIFO in its place cannot hang the node
    except OSError as err:
        what = "does not exist" if isinstance(err, FileNotFoundError) else err.strerror
        return _key_problem(
            path, f"no private key for robot `{robot}`: {path} {what}", "`rulec keys` makes them"
        )
    try:  # checked and read through one descriptor
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            return _key_problem(path, f"the key of robot `{robot}` is not a regular file")
        if os.name == "posix" and info.st_mode & 0o077:
            return _key_problem(
                path,
                f"the private key of robot `{robot}` can be read by others (mode "
                f"{stat.S_IMODE(info.st_mode):04o}): it is refused",
                f"a private key is for its owner alone: chmod 600 {path}",
            )
        data = b""
        while len(data) <= MAX_KEY and (chunk := os.read(fd, MAX_KEY + 1 - len(data))):
            data += chunk
    except OSError as err:
        return _key_problem(path, f"cannot read the key of robot `{robot}`: {err.strerror}")
    finally:
        os.close(fd)
    if len(data) > MAX_KEY:
        return _key_problem(path, f"is not a private key: it is over {MAX_KEY} bytes")
    key = _parse_key(path, data)
    if isinstance(key, Diagnostic):
        return key
    if public_hex(key.public_key()) != public_hex(roster.keys[robot]):
        return _key_problem(
            path,
            f"this key does not match robot `{robot}`'s public key in {roster_path}: it is "
            "refused (a key of another team, or of an older roster?)",
            "use the key written with this roster, or write the team's keys again",
        )
    return key


def _parse_key(path: Path, data: bytes) -> Ed25519PrivateKey | Diagnostic:
    """PEM bytes → an Ed25519 private key, or why they are not one."""
    expected = "a PEM private key (PKCS#8) from `-----BEGIN PRIVATE KEY-----` to its END line"
    if b"OPENSSH PRIVATE KEY" in data:
        return _key_problem(
            path,
            "is an OpenSSH private key; rulec reads PKCS#8 PEM keys",
            f"convert it with `ssh-keygen -p -m PKCS8 -f {path}`, or use `rulec keys`",
        )
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except TypeError:
        return _key_problem(
            path,
            "is an encrypted private key; rulec reads unencrypted keys, protected by the "
            "file's permissions (mode 0600)",
        )
    except UnsupportedAlgorithm:
        return _key_problem(path, "is a private key of an algorithm this OpenSSL cannot read")
    except ValueError:
        if _PEM_BEGIN not in data and b"PRIVATE KEY-----" not in data:
            why = "it has no `-----BEGIN PRIVATE KEY-----` line"
        elif _PEM_END not in data and b"END" not in data:
            why = "it is truncated (no END line)"
        else:
            why = "its key data does not decode (damaged or truncated)"
        return _key_problem(path, f"is not a usable private key: {why}; expected {expected}")
    if not isinstance(key, Ed25519PrivateKey):
        kind = _kind(key)
        return _key_problem(
            path,
            f"is {kind}; rulec signs with Ed25519 keys",
            "`rulec keys` makes Ed25519 keys (or `openssl genpkey -algorithm ed25519`)",
        )
    return key


def _kind(key: object) -> str:
    """What to call a private key that is not an Ed25519 one."""
    import warnings

    from cryptography.hazmat.primitives.asymmetric import ec, ed448, rsa, x448, x25519

    with warnings.catch_warnings():  # DSA is deprecated in cryptography ≥ 51: naming it warns
        warnings.simplefilter("ignore")
        from cryptography.hazmat.primitives.asymmetric import dsa

        dsa_key: type = dsa.DSAPrivateKey
    kinds: list[tuple[type, str]] = [
        (rsa.RSAPrivateKey, "an RSA key"),
        (ec.EllipticCurvePrivateKey, "an elliptic-curve (ECDSA) key"),
        (dsa_key, "a DSA key"),
        (ed448.Ed448PrivateKey, "an Ed448 key"),
        (x25519.X25519PrivateKey, "an X25519 key (for key exchange, not for signing)"),
        (x448.X448PrivateKey, "an X448 key (for key exchange, not for signing)"),
    ]
    return next((name for cls, name in kinds if isinstance(key, cls)), "not an Ed25519 key")


def _pem(key: Ed25519PrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


# --- writing a team ----------------------------------------------------------------------------


def keys_folder_problem(folder: Path, force: bool = False) -> str | None:
    """Why ``rulec keys`` may not write a team into ``folder`` (None: it may): it must be new,
    empty, or a folder of keys (it holds a roster.toml), and that only with ``force``."""
    if folder.exists() and not folder.is_dir():
        return "exists and is not a folder"
    if folder.is_dir():
        try:
            held = any(folder.iterdir())
        except OSError as err:
            return f"cannot be listed: {err.strerror}"
        if (folder / ROSTER).exists():
            if not force:
                return (
                    f"already holds a team's keys ({ROSTER}); --force replaces them, and the "
                    "robots' present keys stop working"
                )
        elif held:
            return (
                f"holds files that `rulec keys` did not write (no {ROSTER}); choose an empty "
                "or new folder"
            )
        existing = folder
    else:
        existing = next((p for p in folder.absolute().parents if p.exists()), Path("/"))
        if not existing.is_dir():
            return f"cannot be created: {existing} is not a folder"
    if not os.access(existing, os.W_OK | os.X_OK):
        return f"cannot be written: {existing} is not writable"
    return None


def write_team(
    folder: str | Path, team: str, ids: Sequence[str], *, force: bool = False
) -> tuple[Path, dict[str, Path]]:
    """New Ed25519 key pairs for robots ``ids`` of ``team`` → ``folder``/``<id>.key`` (mode
    0600) and ``folder``/roster.toml; returns (the roster's path, each robot's key path).

    Every file is written whole or not at all (a temporary file in the folder, then linked or
    renamed into place). An existing key or roster is never replaced unless ``force``; a
    problem with the names or the folder is a ValueError before anything is written; if
    writing fails midway, the keys written so far are removed."""
    why = check_name(team, "the team")
    if why:
        raise ValueError(why)
    if not ids:
        raise ValueError("a team needs at least one robot")
    seen: dict[str, str] = {}
    for robot in ids:
        why = check_name(robot, "a robot id")
        if why:
            raise ValueError(why)
        if len(key_path(".", robot).name.encode("utf-8")) > MAX_FILE_NAME:
            raise ValueError(f"robot id {robot!r} is too long for its key file's name")
        first = seen.get(robot.casefold())
        if first == robot:
            raise ValueError(f"robot id {robot!r} is given twice")
        if first is not None:
            raise ValueError(
                f"robot ids {first!r} and {robot!r} differ only in case: their key files "
                "would be one file on a file system that ignores case"
            )
        seen[robot.casefold()] = robot
    out = Path(folder)
    problem = keys_folder_problem(out, force)
    if problem:
        raise ValueError(f"{out}: {problem}")
    out.mkdir(mode=0o700, parents=True, exist_ok=True)
    paths = {r: key_path(out, r) for r in ids}
    if not force:
        for p in [out / ROSTER, *paths.values()]:
            if p.exists():
                raise ValueError(f"{p} exists; --force replaces it")
    keys = {r: Ed25519PrivateKey.generate() for r in ids}
    written: list[Path] = []
    try:
        for r in ids:
            _write_file(paths[r], _pem(keys[r]), 0o600, force)
            written.append(paths[r])
        text = roster_text(team, {r: k.public_key() for r, k in keys.items()})
        _write_file(out / ROSTER, text.encode("utf-8"), 0o644, force)
    except BaseException:
        for p in written:
            with contextlib.suppress(OSError):
                p.unlink()
        raise
    _sync_folder(out)
    return out / ROSTER, paths


def _write_file(path: Path, data: bytes, mode: int, replace: bool) -> None:
    """``data`` → ``path`` whole or not at all, with ``mode``; FileExistsError if it exists
    and not ``replace``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".rulec-", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            if hasattr(os, "fchmod"):  # mkstemp made it 0600: nobody else could open it
                os.fchmod(f.fileno(), mode)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if replace:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)  # FileExistsError rather than replacing a file
            except FileExistsError:
                raise
            except OSError:  # a file system without hard links
                if path.exists():
                    raise FileExistsError(errno.EEXIST, "File exists", str(path)) from None
                os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def _sync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


# --- checking a folder -------------------------------------------------------------------------


def check_team(folder: str | Path, team: str | None = None) -> TeamCheck:
    """A folder of keys → what is sound in it: the roster reads (of ``team`` if given), and
    every ``*.key`` beside it is an unprotected-by-nobody Ed25519 key of a robot of the roster
    that matches its public key. Robots without a key file are listed, not a problem."""
    out = Path(folder)
    try:
        roster, text = _read_roster(out / ROSTER, team)
    except KeyFileError as err:
        return TeamCheck(out, None, (), problems=err.diagnostics, sources=err.sources)
    robots = tuple(roster.keys)
    files = sorted(p for p in out.iterdir() if p.name.endswith(SUFFIX))
    problems: list[Diagnostic] = []
    ok: list[str] = []
    for p in files:
        robot = p.name[: -len(SUFFIX)]
        got = _private_key(p, robot, roster, out / ROSTER)
        if isinstance(got, Diagnostic):
            problems.append(got)
        else:
            ok.append(robot)
    held = {p.name[: -len(SUFFIX)] for p in files}
    absent = tuple(r for r in robots if r not in held)
    return TeamCheck(
        out, roster.team, robots, tuple(ok), absent, tuple(problems), {str(out / ROSTER): text}
    )


def _read_text(path: Path, limit: int, what: str) -> str:
    """A roster's text: a regular file (opened without blocking), that not everyone may
    write, of at most ``limit`` bytes of UTF-8; KeyFileError otherwise."""
    file = str(path)

    def refuse(why: str, hint: str | None = None) -> KeyFileError:
        message = f"cannot read the {what} {file}: {why}"
        return KeyFileError([Diagnostic(what, "error", message, Span(file, 1, 1, 1, 2), hint)])

    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as err:
        why = "does not exist" if isinstance(err, FileNotFoundError) else err.strerror
        raise refuse(why or type(err).__name__) from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise refuse("is a folder")
        if not stat.S_ISREG(info.st_mode):
            raise refuse("is not a regular file")
        if os.name == "posix" and info.st_mode & 0o002:
            raise refuse(
                f"anyone may write it (mode {stat.S_IMODE(info.st_mode):04o}), and so add a key "
                "to the team",
                f"chmod o-w {path}",
            )
        data = b""
        while len(data) <= limit and (chunk := os.read(fd, limit + 1 - len(data))):
            data += chunk
    except OSError as err:
        raise refuse(err.strerror or type(err).__name__) from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise refuse(f"it is over {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise refuse("is not UTF-8 text") from None
