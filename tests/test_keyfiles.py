"""Keys on disk (rulec.keyfiles, ``rulec keys``): a team written and read back, rosters and key
files that are hostile or wrong each refused with its file, line, column and reason, private keys
written whole, mode 0600, never replaced without --force, and the command's exit status."""

from __future__ import annotations

import json
import os
import re
import stat
import threading
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import pytest
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import ec, ed25519, rsa, x25519
from hypothesis import given, settings
from hypothesis import strategies as st

from rulec import keyfiles
from rulec.cli import main
from rulec.diagnostics import render_all
from rulec.keyfiles import (
    ROSTER,
    KeyFileError,
    check_name,
    check_team,
    key_path,
    load_keyring,
    load_roster,
    public_hex,
    roster_text,
    write_team,
)
from rulec.runtime.claims import Claim, SignedClaim

ROOT = Path(__file__).resolve().parent.parent
T = TypeVar("T")
SCENARIO = ROOT / "scenarios" / "example1_relay.toml"


def claim(signer: str, team: str = "alpha") -> Claim:
    return Claim(team, "run", 3, "T", signer, (True, False), (True, True))


def problems(err: pytest.ExceptionInfo[KeyFileError]) -> str:
    return render_all(err.value.diagnostics, err.value.sources)


# --- a team written and read back --------------------------------------------------------------


def test_a_team_written_is_read_back_and_its_keys_sign_what_its_roster_checks(
    tmp_path: Path,
) -> None:
    ids = ["A1", "a.b", "111", "ünï"]
    roster_file, keys = write_team(tmp_path / "k", "alpha", ids)
    assert roster_file == tmp_path / "k" / ROSTER
    assert keys == {r: tmp_path / "k" / f"{r}.key" for r in ids}
    roster = load_roster(roster_file, team="alpha")
    assert (roster.team, list(roster.keys)) == ("alpha", ids)
    ring = load_keyring(tmp_path / "k", ids)
    assert ring.robots == frozenset(ids)
    for r in ids:
        assert roster.check(ring.sign(claim(r))) is None
    other = load_keyring(tmp_path / "k", ["A1"], roster)  # one robot's key only, as on board
    assert roster.check(other.sign(claim("A1"))) is None
    forged = SignedClaim(claim("a.b"), other.sign(claim("A1")).signature)
    assert roster.check(forged) == "forged"
    hexes = {public_hex(k) for k in roster.keys.values()}
    assert len(hexes) == len(ids)  # a fresh key per robot
    assert all(re.fullmatch(r"[0-9a-f]{64}", h) for h in hexes)
    assert sorted(p.name for p in (tmp_path / "k").iterdir()) == sorted(
        [ROSTER, *(f"{r}.key" for r in ids)]
    )  # no temporary file left


names = st.text(
    st.characters(codec="utf-8", exclude_categories=("Cc", "Cf", "Cs", "Co", "Cn", "Zs")),
    min_size=1,
    max_size=8,
).filter(lambda s: check_name(s, "x") is None)


@settings(max_examples=60, deadline=None)
@given(names, st.lists(names, min_size=1, max_size=6, unique=True))
def test_the_roster_text_is_the_toml_of_its_team_and_keys(team: str, ids: list[str]) -> None:
    """Oracle: tomllib reads the text written back into the very names and keys."""
    pub = {r: ed25519.Ed25519PrivateKey.generate().public_key() for r in ids}
    data = tomllib.loads(roster_text(team, pub))
    assert data == {
        "format": 1,
        "team": team,
        "robots": {r: public_hex(k) for r, k in pub.items()},
    }


def test_a_name_is_one_key_chunk_without_control_characters() -> None:
    for good in ("A1", "robot-7", "a.b", "x_y", "ünï", "3"):
        assert check_name(good, "id") is None
    for bad in ("", "a/b", "a b", "a*", "$x", "a#", "q?", "tab\t", "nul\0", "del\x7f", "x" * 256):
        assert check_name(bad, "id") is not None, bad
    assert check_name(5, "id") == "id must be a string, not int 5"


# --- writing: whole, private, never over an existing key ----------------------------------------


def test_keys_are_mode_0600_and_the_folder_0700_whatever_the_umask(tmp_path: Path) -> None:
    old = os.umask(0)
    try:
        _, keys = write_team(tmp_path / "k", "t", ["A", "B"])
    finally:
        os.umask(old)
    for p in keys.values():
        assert stat.S_IMODE(p.stat().st_mode) == 0o600
    assert stat.S_IMODE((tmp_path / "k").stat().st_mode) == 0o700
    assert stat.S_IMODE((tmp_path / "k" / ROSTER).stat().st_mode) == 0o644


def test_a_key_is_never_written_over_without_force(tmp_path: Path) -> None:
    write_team(tmp_path / "k", "t", ["A", "B"])
    before = {p.name: p.read_bytes() for p in (tmp_path / "k").iterdir()}
    with pytest.raises(ValueError, match=r"already holds a team's keys.*--force"):
        write_team(tmp_path / "k", "t", ["A", "B"])
    assert {p.name: p.read_bytes() for p in (tmp_path / "k").iterdir()} == before
    write_team(tmp_path / "k", "t", ["A", "B"], force=True)
    after = {p.name: p.read_bytes() for p in (tmp_path / "k").iterdir()}
    assert after.keys() == before.keys() and all(after[n] != before[n] for n in before)
    load_keyring(tmp_path / "k", ["A", "B"])  # the new keys match the new roster


def test_the_file_writer_refuses_an_existing_file_and_leaves_it_whole(tmp_path: Path) -> None:
    target = tmp_path / "A.key"
    target.write_bytes(b"precious")
    with pytest.raises(FileExistsError):
        keyfiles._write_file(target, b"new", 0o600, replace=False)
    assert target.read_bytes() == b"precious"
    assert [p.name for p in tmp_path.iterdir()] == ["A.key"]
    keyfiles._write_file(target, b"new", 0o600, replace=True)
    assert target.read_bytes() == b"new"


def test_a_failure_midway_leaves_no_key_and_no_roster(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = keyfiles._write_file
    calls = []

    def failing(path: Path, data: bytes, mode: int, replace: bool) -> None:
        calls.append(path.name)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        real(path, data, mode, replace)

    monkeypatch.setattr(keyfiles, "_write_file", failing)
    with pytest.raises(OSError, match="No space"):
        write_team(tmp_path / "k", "t", ["A", "B", "C"])
    assert calls == ["A.key", "B.key", "C.key"]
    assert list((tmp_path / "k").iterdir()) == []


@pytest.mark.parametrize(
    ("team", "ids", "says"),
    [
        ("t/x", ["A"], "the team 't/x' is not a name"),
        ("t", [], "at least one robot"),
        ("t", ["A", "A"], "robot id 'A' is given twice"),
        ("t", ["A", "b c"], "a robot id 'b c' is not a name"),
        ("t", ["a1", "B", "A1"], "robot ids 'a1' and 'A1' differ only in case"),
        ("t", ["B", "x" * 252], "is too long for its key file's name"),
    ],
)
def test_bad_names_are_refused_before_anything_is_written(
    tmp_path: Path, team: str, ids: list[str], says: str
) -> None:
    with pytest.raises(ValueError, match=re.escape(says)):
        write_team(tmp_path / "k", team, ids)
    assert not (tmp_path / "k").exists()


def test_a_folder_of_other_files_is_refused(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="did not write"):
        write_team(tmp_path, "t", ["A"], force=True)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="not a folder"):
        write_team(tmp_path / "file", "t", ["A"])


# --- rosters that cannot be used ----------------------------------------------------------------

KEY_A = "11" * 32
KEY_B = "22" * 32


def _roster(tmp_path: Path, text: str) -> str:
    path = tmp_path / "roster.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(KeyFileError) as err:
        load_roster(path, team="alpha")
    return problems(err).replace(str(path), "R")


GOOD = f'format = 1\nteam = "alpha"\n[robots]\nA1 = "{KEY_A}"\nA2 = "{KEY_B}"\n'


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ('team = "alpha"\n[robots\nA1 = "x"\n', "R:2:8: error[roster]: not valid TOML: "),
        ('team = "alpha"\nrobots = 3 4\n', "R:2:12: error[roster]: not valid TOML: "),
        (
            f'team = "alpha"\n[robots]\nA1 = "{KEY_A}"\nA2 = "{KEY_B}"\nA1 = "{KEY_B}"\n',
            "R:5:1: error[roster]: `A1` is given twice (first at line 3)",
        ),
        (
            f'team = "alpha"\n[robots]\nA1 = "{KEY_A[:-2]}"\n',
            "R:3:1: error[roster]: robot `A1`: the public key must be 64 hex digits (32 bytes), "
            "not 62",
        ),
        (
            f'team = "alpha"\n[robots]\nA1 = "{KEY_A[:10]}g{KEY_A[11:]}"\n',
            "R:3:1: error[roster]: robot `A1`: the public key is not hex: 'g' at its character 11",
        ),
        (
            'team = "alpha"\n[robots]\nA1 = 7\n',
            "R:3:1: error[roster]: robot `A1`: a public key is a string of 64 hex digits, "
            "not int 7",
        ),
        (
            GOOD.replace('"alpha"', '"beta"'),
            "R:2:1: error[roster]: this is the roster of team `beta`, not of team `alpha`",
        ),
        (GOOD.replace("format = 1", "format = 2"), "R:1:1: error[roster]: roster format 2;"),
        (GOOD.replace("team", "teem"), "R:2:1: error[roster]: unknown key `teem` in a roster"),
        (GOOD.replace(KEY_B, KEY_A), "R:5:1: error[roster]: robots `A1` and `A2` have the same"),
        (GOOD.replace("A2 =", '"A 2" ='), "R:5:1: error[roster]: a robot id 'A 2' is not a name"),
        ('team = "alpha"\n', "error[roster]: a roster needs a table `[robots]`"),
        ('team = "alpha"\n[robots]\n', "error[roster]: a roster needs a table `[robots]`"),
        (f'[robots]\nA1 = "{KEY_A}"\n', "error[roster]: a roster needs `team = NAME`"),
        ('team = "a/b"\n', "R:1:1: error[roster]: `team` 'a/b' is not a name"),
    ],
)
def test_a_bad_roster_says_where_and_what(tmp_path: Path, text: str, says: str) -> None:
    got = _roster(tmp_path, text)
    assert says in got, got
    assert "Traceback" not in got


def test_every_problem_of_a_roster_is_reported_at_once(tmp_path: Path) -> None:
    got = _roster(tmp_path, f'teem = 1\nteam = "beta"\n[robots]\nA1 = "00"\nA2 = "{KEY_A}"\n')
    assert [line.split(": error")[0] for line in got.splitlines() if "error[" in line] == [
        "R:1:1",
        "R:2:1",
        "R:4:1",
    ]


def test_a_roster_that_cannot_be_read(tmp_path: Path) -> None:
    with pytest.raises(KeyFileError, match="does not exist"):
        load_roster(tmp_path / "nothing.toml")
    (tmp_path / "bin.toml").write_bytes(b"team = \xff\n")
    with pytest.raises(KeyFileError, match="is not UTF-8 text"):
        load_roster(tmp_path / "bin.toml")
    with pytest.raises(KeyFileError, match="is a folder"):
        load_roster(tmp_path)
    (tmp_path / "open.toml").write_text(GOOD)
    (tmp_path / "open.toml").chmod(0o666)
    with pytest.raises(KeyFileError, match=r"anyone may write it \(mode 0666\)"):
        load_roster(tmp_path / "open.toml")
    (tmp_path / "open.toml").chmod(0o664)  # a group that may write it is the owner's choice
    assert load_roster(tmp_path / "open.toml").team == "alpha"
    (tmp_path / "big.toml").write_text("#" * (4 << 20 | 1))
    with pytest.raises(KeyFileError, match="over 4194304 bytes"):
        load_roster(tmp_path / "big.toml")
    os.mkfifo(tmp_path / "pipe.toml")

    def read_pipe() -> None:
        with pytest.raises(KeyFileError, match="is not a regular file"):
            load_roster(tmp_path / "pipe.toml")

    _unblocked(tmp_path / "pipe.toml", read_pipe)


def _unblocked(fifo: Path, call: Callable[[], T]) -> T:
    """``call()``, which reads the pipe ``fifo``; fails if it blocked on opening it (a reader
    blocked on the pipe is let go after 5 s, so that the test ends)."""
    returned, unblocked = threading.Event(), []

    def writer() -> None:
        if not returned.wait(5.0):
            unblocked.append(True)
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))

    helper = threading.Thread(target=writer)
    helper.start()
    try:
        out = call()
    finally:
        returned.set()
        helper.join()
    assert not unblocked, "it blocked on opening a pipe"
    return out


# --- key files that cannot be used --------------------------------------------------------------


def _pem(key: Any, fmt: Any = serialization.PrivateFormat.PKCS8, enc: Any = None) -> bytes:
    encoding = serialization.Encoding.PEM
    return bytes(key.private_bytes(encoding, fmt, enc or serialization.NoEncryption()))


@pytest.fixture
def team(tmp_path: Path) -> Path:
    write_team(tmp_path / "k", "alpha", ["A1", "A2"])
    return tmp_path / "k"


def _key_problem(team: Path, data: bytes | None, mode: int = 0o600) -> str:
    path = key_path(team, "A1")
    if data is not None:
        path.write_bytes(data)
        path.chmod(mode)
    with pytest.raises(KeyFileError) as err:
        load_keyring(team, ["A1"])
    text = problems(err)
    assert text.startswith(f"{path}:1:1: error[key]: "), text
    return text


def test_hostile_key_files_are_refused_with_their_reason(team: Path, tmp_path: Path) -> None:
    good = key_path(team, "A1").read_bytes()
    ed = ed25519.Ed25519PrivateKey.generate()
    cases = {
        good[: len(good) // 2]: "is not a usable private key: it is truncated (no END line)",
        good[:40] + b"#" + good[41:]: "its key data does not decode",
        b"hello": "it has no `-----BEGIN PRIVATE KEY-----` line",
        b"": "it has no `-----BEGIN PRIVATE KEY-----` line",
        _pem(rsa.generate_private_key(65537, 1024)): "is an RSA key; rulec signs with Ed25519",
        _pem(x25519.X25519PrivateKey.generate()): "is an X25519 key (for key exchange",
        _pem(ec.generate_private_key(ec.SECP256R1())): "is an elliptic-curve (ECDSA) key",
        _pem(ed, enc=serialization.BestAvailableEncryption(b"pw")): "is an encrypted private key",
        _pem(ed, serialization.PrivateFormat.OpenSSH): "is an OpenSSH private key",
        _pem(ed): "this key does not match robot `A1`'s public key",
    }
    for data, says in cases.items():
        got = _key_problem(team, data)
        assert says in got, (says, got)
        assert "Traceback" not in got
        for line in data.splitlines()[1:-1]:  # nothing of a key file is ever shown
            assert line.decode("ascii", "replace") not in got


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o644, 0o601, 0o660])
def test_a_key_others_can_read_is_refused(team: Path, mode: int) -> None:
    data = key_path(team, "A1").read_bytes()
    got = _key_problem(team, data, mode)
    assert f"can be read by others (mode 0{mode:o})" in got
    assert f"chmod 600 {key_path(team, 'A1')}" in got
    key_path(team, "A1").chmod(0o400)  # read-only for its owner is fine
    load_keyring(team, ["A1"])


def test_a_pipe_or_a_huge_file_in_a_keys_place_is_refused_without_hanging(team: Path) -> None:
    path = key_path(team, "A1")
    path.unlink()
    os.mkfifo(path, 0o600)
    got = _unblocked(path, lambda: _key_problem(team, None))
    assert "is not a regular file" in got
    path.unlink()
    assert "is over 16384 bytes" in _key_problem(team, b"-" * (16 << 10 | 1))


@settings(max_examples=15, deadline=None)
@given(names, st.lists(names, min_size=1, max_size=4, unique_by=str.casefold))
def test_any_team_of_names_is_written_and_read_back(team: str, ids: list[str]) -> None:
    """Oracle: the public keys of the private keys read back are the roster's, robot by robot,
    and each robot's key signs what the roster checks."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        write_team(Path(tmp) / "k", team, ids)
        roster = load_roster(Path(tmp) / "k" / ROSTER, team)
        ring = load_keyring(Path(tmp) / "k", ids)
        assert list(roster.keys) == ids
        for r in ids:
            signed = ring.sign(claim(r, team))
            assert roster.check(signed) is None
            assert all(roster.check(SignedClaim(claim(o, team), signed.signature)) == "forged"
                       for o in ids if o != r)  # fmt: skip


def test_a_missing_key_a_folder_and_a_robot_not_in_the_roster(team: Path) -> None:
    key_path(team, "A1").unlink()
    assert "no private key for robot `A1`" in _key_problem(team, None)
    key_path(team, "A1").mkdir()
    assert "is not a regular file" in _key_problem(team, None)
    with pytest.raises(KeyFileError, match=r"robot `B9` is not in the roster .* team `alpha`"):
        load_keyring(team, ["B9"])


def test_a_key_of_another_team_does_not_match(team: Path, tmp_path: Path) -> None:
    write_team(tmp_path / "other", "alpha", ["A1"])
    key_path(team, "A1").write_bytes(key_path(tmp_path / "other", "A1").read_bytes())
    assert "does not match" in _key_problem(team, None)


def test_checking_a_folder_finds_each_key_good_bad_stray_or_absent(team: Path) -> None:
    result = check_team(team)
    assert (result.team, result.ok, result.absent, result.problems) == (
        "alpha",
        ("A1", "A2"),
        (),
        (),
    )
    key_path(team, "A2").unlink()
    key_path(team, "Z9").write_bytes(key_path(team, "A1").read_bytes())
    key_path(team, "Z9").chmod(0o600)
    result = check_team(team)
    assert (result.ok, result.absent) == (("A1",), ("A2",))
    (problem,) = result.problems
    assert problem.span is not None and problem.span.file == str(key_path(team, "Z9"))
    assert "robot `Z9` is not in the roster" in problem.message
    assert check_team(team, "beta").problems[0].message.endswith("not of team `beta`")


def test_the_scenario_team_is_the_networked_one() -> None:
    pytest.importorskip("zenoh")
    from rulec.sim.networked import TEAM

    assert keyfiles.SCENARIO_TEAM == TEAM


# --- rulec keys ---------------------------------------------------------------------------------


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main(["keys", *args])
    except SystemExit as e:
        code = int(e.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_rulec_keys_makes_checks_and_refuses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    k = str(tmp_path / "k")
    code, out, _ = _run(["alpha", "--robots", "A1, A2,A3", "-o", k], capsys)
    assert code == 0 and f"wrote {k}/roster.toml (team alpha, 3 robots)" in out
    assert list(load_roster(Path(k) / ROSTER, "alpha").keys) == ["A1", "A2", "A3"]
    code, _, err = _run(["alpha", "--robots", "A1", "-o", k], capsys)
    assert code == 2 and "already holds a team's keys" in err
    assert list(load_roster(Path(k) / ROSTER).keys) == ["A1", "A2", "A3"]  # untouched
    code, out, _ = _run(["--check", k], capsys)
    assert code == 0 and out.endswith("private keys that match: A1, A2, A3: ok\n")
    key_path(k, "A2").chmod(0o644)
    code, out, _ = _run(["--check", k], capsys)
    assert code == 1 and "can be read by others" in out and out.endswith(": FAILED\n")
    code, _, _ = _run(["beta", "--robots", "B1", "-o", k, "--force"], capsys)
    assert code == 0 and load_roster(Path(k) / ROSTER).team == "beta"
    code, out, _ = _run(["--check", k, "--team", "alpha"], capsys)
    assert code == 1 and "not of team `alpha`" in out


def test_rulec_keys_takes_a_scenarios_agents(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from rulec.sim.scenario import load_scenario

    names = list(load_scenario(SCENARIO)[0].names)
    code, out, _ = _run([str(SCENARIO), "-o", str(tmp_path / "k"), "--format", "json"], capsys)
    assert code == 0
    obj = json.loads(out)
    assert obj == {
        "team": "sim",
        "ok": True,
        "roster": str(tmp_path / "k" / ROSTER),
        "robots": [{"id": n, "key": str(tmp_path / "k" / f"{n}.key")} for n in names],
    }
    code, _, _ = _run([str(SCENARIO), "--team", "t2", "-o", str(tmp_path / "j")], capsys)
    assert code == 0 and load_roster(tmp_path / "j" / ROSTER, "t2").robots == frozenset(names)
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENARIO.read_text().replace("duration", "durtion"), encoding="utf-8")
    code, out, _ = _run([str(bad), "-o", str(tmp_path / "b")], capsys)
    assert code == 1 and "durtion" in out and not (tmp_path / "b").exists()


@pytest.mark.parametrize(
    ("args", "says"),
    [
        ([], "name the team"),
        (["alpha"], "--robots ID,... names the robots"),
        (["alpha", "--robots", "A,A"], "given twice"),
        (["alpha", "--robots", "a/b"], "is not a name"),
        (["a*", "--robots", "A"], "the team 'a*' is not a name"),
        (["alpha", "--robots", ","], "at least one robot"),
        (["alpha", "--robots", "A", "--team", "x"], "--team goes with a scenario"),
        ([str(SCENARIO), "--robots", "A"], "a scenario gives the robots"),
        (["missing.toml"], "no such file"),
        (["--check", "DIR", "--robots", "A"], "--check takes a folder and --team only"),
        (["--check", "DIR", "alpha"], "--check takes a folder and --team only, not TEAM"),
        (["--check", "nowhere"], "no such folder"),
        (["--check", "."], "no roster.toml in this folder"),
        (["alpha", "--robots", "A", "-o", ""], "is empty"),
        (["alpha", "--robots", "A", "--format", "xml"], "invalid choice"),
    ],
)
def test_rulec_keys_usage_errors_exit_2(
    args: list[str], says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    code, _, err = _run(args, capsys)
    assert code == 2 and says in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_rulec_keys_json_shapes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from test_cli_outputs import _documented, _fits

    make, check = _documented()["keys"]
    code, out, _ = _run(["t", "--robots", "A,B", "-o", str(tmp_path / "k"), "--format", "json"],
                        capsys)  # fmt: skip
    assert code == 0
    _fits(json.loads(out), make)
    key_path(tmp_path / "k", "B").unlink()
    code, out, _ = _run(["--check", str(tmp_path / "k"), "--format", "json"], capsys)
    obj = json.loads(out)
    _fits(obj, check)
    assert code == 0 and (obj["ok"], obj["keys"], obj["absent"]) == (True, ["A"], ["B"])
    (tmp_path / "k" / ROSTER).write_text("team = [\n")
    code, out, _ = _run(["--check", str(tmp_path / "k"), "--format", "json"], capsys)
    obj = json.loads(out)
    _fits(obj, check)
    assert code == 1 and obj["ok"] is False and obj["findings"][0]["line"] == 1
