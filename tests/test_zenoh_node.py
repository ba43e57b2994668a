"""``rulec node``, one robot's monitor as a process: bad options, clean stops, a team replaying
track files as ``rulec replay`` judges them, and a node that dies named by the simulator.

Node processes talk over Zenoh on tcp/127.0.0.1 only (peer mode, no multicast scouting); every
process started here is waited for or killed, every session closed.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

zenoh = pytest.importorskip("zenoh")

from rulec.cli import main  # noqa: E402
from rulec.runtime.zenoh_transport import Endpoints, Inbox, key, open_session  # noqa: E402
from rulec.sim.networked import (  # noqa: E402
    NetworkOptions,
    NetworkRunError,
    Nodes,
    _wait_ready,
    free_ports,
)

ROOT = Path(__file__).resolve().parents[1]
RULESET = str(ROOT / "rulesets" / "example1.rules")


def test_a_node_that_dies_is_named_with_its_error_output(tmp_path: Path) -> None:
    fail = [sys.executable, "-c", "import sys; sys.stderr.write('boom: no ruleset'); sys.exit(3)"]
    wait = [sys.executable, "-c", "import time; time.sleep(30)"]
    port = free_ports(1)[0]
    with open_session(Endpoints((f"tcp/127.0.0.1:{port}",))) as s:
        hellos = Inbox(s, key("sim", "hello", "*"))
        try:
            t0 = time.monotonic()
            with (
                pytest.raises(NetworkRunError, match=r"node B exited with status 3(.|\n)*boom"),
                Nodes({"A": wait, "B": fail}, tmp_path) as nodes,
            ):
                _wait_ready(s, hellos, nodes, ["A", "B"], NetworkOptions(start=20.0))
            assert time.monotonic() - t0 < 15  # the sleeping node was stopped, not waited for
            assert all(p.poll() is not None for p in nodes.procs.values())
        finally:
            hellos.close()


# --- rulec node --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["missing.rules", "--id", "A"], "no such ruleset file"),
        ([RULESET, "--id", "a/b"], "key chunk"),
        ([RULESET, "--id", "A", "--team", "t*"], "key chunk"),
        ([RULESET, "--id", "A", "--listen", "nonsense"], "locator"),
        ([RULESET, "--id", "A", "--listen", "tcp/127.0.0.1:99999"], "invalid port"),
        ([RULESET, "--id", "A", "--type", "default"], "go with --tracks"),
        ([RULESET, "--id", "A", "--tracks", "missing.csv"], "no such file"),
        ([RULESET, "--id", "A", "--zenoh-config", "missing.json5"], "no such file"),
        ([RULESET, "--id", "A", "--round-timeout", "0"], "positive number"),
        ([RULESET], "--id"),
    ],
)
def test_bad_node_options_say_what_and_exit_2(
    args: list[str], says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = main(["node", *args])
    except SystemExit as e:  # argparse's own errors
        code = int(e.code or 0)
    err = capsys.readouterr().err
    assert code == 2
    assert says in err and "Traceback" not in err


def _node(port: int, robot: str, tmp: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "rulec", "node", RULESET, "--id", robot, "--team", "t",
         "--listen", f"tcp/127.0.0.1:{port}", "--log", str(tmp / f"{robot}.jsonl")],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip


def _hello_from(session: Any, robot: str, timeout: float = 60.0) -> None:
    got = threading.Event()
    sub = session.declare_subscriber(key("t", "hello", robot), lambda s: got.set())
    try:
        assert got.wait(timeout), f"no hello from {robot}"
    finally:
        sub.undeclare()


def test_a_node_stops_cleanly_at_the_end_message_and_at_sigterm(tmp_path: Path) -> None:
    ports = free_ports(3)
    procs = {"A": _node(ports[1], "A", tmp_path), "B": _node(ports[2], "B", tmp_path)}
    eps = tuple(f"tcp/127.0.0.1:{p}" for p in ports[1:])
    errs: dict[str, str] = {}
    try:
        with open_session(Endpoints((f"tcp/127.0.0.1:{ports[0]}",), eps)) as s:
            for robot in procs:
                _hello_from(s, robot)
            procs["A"].send_signal(signal.SIGTERM)
            s.put(key("t", "control"), json.dumps({"end": True}))
            for r, p in procs.items():
                errs[r] = p.communicate(timeout=30)[1].decode()
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.communicate()
    codes = {r: p.returncode for r, p in procs.items()}
    assert codes == {"A": 0, "B": 0}
    assert "stopped by SIGTERM" in errs["A"], errs
    assert "end" in errs["B"] and "Traceback" not in errs["B"], errs
    last = json.loads((tmp_path / "B.jsonl").read_text().splitlines()[-1])
    assert last == {"robot": "B", "stopped": "end of the run"}


def test_two_nodes_replaying_tracks_judge_as_rulec_replay(tmp_path: Path) -> None:
    """Two vessels of an AIS file, each a node replaying it (its own pairs, its neighbours by
    range, the consensus over Zenoh): their verdicts are those of `rulec replay` in process."""
    from test_cli_replay import STRAIGHT, ais_file

    rules = tmp_path / "straight.rules"
    rules.write_text(STRAIGHT, encoding="utf-8")
    track = ais_file(tmp_path / "two.csv")
    assert main(["replay", str(rules), str(track), "--out", str(tmp_path / "replay")]) == 0
    want: dict[tuple[str, str, int], str] = {}
    for line in (tmp_path / "replay" / "log.jsonl").read_text(encoding="utf-8").splitlines():
        rec = json.loads(line)
        for o, t, v in zip(rec["observer"], rec["target"], rec["verdict"], strict=True):
            want[(o, t, rec["k"])] = v
    ids = ("111111111", "222222222")
    ports = free_ports(2)
    procs = {}
    for me, other, port in zip(ids, ids[::-1], ports, strict=True):
        command = [
            sys.executable, "-m", "rulec", "node", str(rules), "--id", me, "--team", "ais",
            "--tracks", str(track), "--peers", other, "--start-timeout", "60",
            "--listen", f"tcp/127.0.0.1:{port}", "--connect", f"tcp/127.0.0.1:{ports[0]}",
            "--log", str(tmp_path / f"{me}.jsonl"),
        ]  # fmt: skip
        procs[me] = subprocess.Popen(
            command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
    try:
        errs = {me: p.communicate(timeout=120)[1].decode() for me, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.communicate()
    assert all(p.returncode == 0 for p in procs.values()), errs
    got: dict[tuple[str, str, int], str] = {}
    for me in ids:
        lines = (tmp_path / f"{me}.jsonl").read_text(encoding="utf-8").splitlines()
        assert json.loads(lines[-1]) == {"robot": me, "stopped": "source ended"}
        for line in lines[:-1]:
            rec = json.loads(line)
            for v in rec["verdicts"]:
                got[(me, v["target"], rec["k"])] = v["verdict"]
    assert got == want
    assert sorted(want.values()).count("misbehaving") == 1


@pytest.mark.usefixtures("numpy_kernels")
def test_a_faulty_network_over_zenoh_gives_the_in_process_verdicts() -> None:
    """The lossy PLANET scenario (loss, delays, a partition, a crash) for its first 60 s: each
    node applies the plan to the copies it receives, and the run is the in-process one, its
    fault records included (on the numpy kernels, in this process and in the nodes')."""
    from dataclasses import replace

    from test_zenoh_simulate import assert_same_run

    from rulec.sim.networked import simulate_networked
    from rulec.sim.run import simulate
    from rulec.sim.scenario import load_scenario

    scenario, model = load_scenario(ROOT / "scenarios" / "planet_a2_fast_lossy.toml")
    scenario = replace(scenario, duration=60.0)
    here = simulate(scenario, model)
    there = simulate_networked(scenario, model)
    assert_same_run(here, there)
    assert here.faults is not None and there.faults is not None
    assert here.verdicts_json()["faults"] == there.verdicts_json()["faults"]
    assert here.verdicts_json()["faults"]["lost"] > 0
    assert any(f.down for f in here.faults)
