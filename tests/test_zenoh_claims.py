"""``rulec node --keys``: a node that runs the resilient consensus over Zenoh accepts a sub-event
that f + 1 signers of its roster claim, refuses and counts a forged claim, one of an unknown
signer, an unsigned one and one of another run (session), drops a repeated or older period's
observations, ignores the fault and liar plans of a frame unless started by a simulated world,
and will not start with keys that cannot be used or without the run's session.

The node is a process on tcp/127.0.0.1; the test plays its neighbour O1 (and the world), putting
its observations and O1's bundles on their keys; every process is waited for or killed."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey  # noqa: E402
from test_zenoh_node import _hello_from  # noqa: E402

from rulec.cli import main  # noqa: E402
from rulec.keyfiles import load_keyring, write_team  # noqa: E402
from rulec.runtime.claims import Claim, SignedClaim  # noqa: E402
from rulec.runtime.faults import FaultPlan  # noqa: E402
from rulec.runtime.frames import observations_frame, read_verdicts  # noqa: E402
from rulec.runtime.protocol import Bundle  # noqa: E402
from rulec.runtime.zenoh_transport import Endpoints, Inbox, key, open_session  # noqa: E402
from rulec.sim.liars import Liar, LiarPlan, plan_json  # noqa: E402
from rulec.sim.networked import free_ports, roster  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "example1_relay.toml"
RULESET = str(ROOT / "rulesets" / "example1.rules")
TEAM = ("H", "K", "O1", "O2", "O3")
SESSION = "run-2"


def _world() -> tuple[Any, dict[str, Any], int, int]:
    """The relay scenario's first period as the world sends it, the roster of agents, κ, and a
    sub-event of H that O2 does not know itself (O2 cannot see S1FL: it learns it from O1)."""
    from rulec.api import load_monitor
    from rulec.monitoring import monitor_options
    from rulec.runtime.monitor import Monitor
    from rulec.sim.monitors import monitors_for
    from rulec.sim.scenario import load_scenario
    from rulec.sim.world import World

    scenario, model = load_scenario(SCENARIO)
    core = load_monitor(scenario.ruleset)
    world = World(scenario, model, core)
    monitors = monitors_for(world, core, False, False)
    snap = world.step(0)
    obs, noise = monitors.observe(
        snap, snap.positions[:, 0], np.random.default_rng(scenario.seed), scenario.substeps
    )
    obs = replace(obs, path=snap.positions[np.asarray(obs.target)] + noise)
    agents = roster(scenario, core.core)
    mon = Monitor(core, None, **monitor_options(model))
    for name, a in agents.items():
        mon.add(name, a.type, a.params, a.mode)
    kn = mon.sense(obs)
    o2, h = obs.ids.index("O2"), obs.ids.index("H")
    (row,) = np.flatnonzero((np.asarray(obs.observer) == o2) & (np.asarray(obs.target) == h))
    unknown = np.flatnonzero(~(kn.x[row] | kn.exact[row]))
    assert unknown.size, "O2 knows every sub-event of H itself: no test"
    return obs, agents, int(kn.x.shape[1]), int(unknown[0])


def _claim(
    signer: str, period: int, kappa: int, sub: int, value: bool = True, session: str = SESSION
) -> Claim:
    known = tuple(i == sub for i in range(kappa))
    x = tuple(value and k for k in known)
    return Claim("t", session, period, "H", signer, x, known)


def _bundle(period: int, kappa: int, claims: tuple[SignedClaim, ...]) -> bytes:
    empty = np.zeros((0, kappa), dtype=bool)
    b = Bundle("t", "O1", period, 0, (), empty, empty, np.zeros(0, dtype=bool), True, claims)
    return b.encode()


def test_a_node_with_keys_accepts_signed_claims_and_counts_the_refused(tmp_path: Path) -> None:
    obs, agents, kappa, sub = _world()
    write_team(tmp_path / "keys", "t", list(TEAM))
    ring = load_keyring(tmp_path / "keys", ["O1", "K"])
    stranger = Ed25519PrivateKey.generate()

    def periods(k: int) -> tuple[SignedClaim, ...]:
        o1, k_claim = ring.sign(_claim("O1", k, kappa, sub)), _claim("K", k, kappa, sub)
        if k == 0:  # two valid signers (f + 1 with f = 1), and four claims to refuse
            z = _claim("Z", k, kappa, sub)
            unknown = SignedClaim(z, stranger.sign(z.message()))
            unsigned = SignedClaim(_claim("O3", k, kappa, sub))
            forged = SignedClaim(k_claim, ring.sign(_claim("O1", k, kappa, sub, False)).signature)
            earlier = ring.sign(_claim("O1", k, kappa, sub, False, "run-1"))  # another run's
            return (unsigned, o1, forged, unknown, earlier, ring.sign(k_claim))
        if k == 1:  # one valid signer: not enough, whatever a claim forged in K's name says
            return (o1, SignedClaim(k_claim, o1.signature))
        if k == 2:  # K signs two different claims: proof that it lies; it is excluded
            other = replace(k_claim, known=(True,) * kappa, x=k_claim.x)
            return (o1, ring.sign(k_claim), ring.sign(other))
        return (o1, ring.sign(k_claim))  # K stays excluded for the rest of the run

    ports = free_ports(2)
    command = [
        sys.executable, "-m", "rulec", "node", RULESET, "--id", "O2", "--team", "t",
        "--listen", f"tcp/127.0.0.1:{ports[1]}", "--connect", f"tcp/127.0.0.1:{ports[0]}",
        "--keys", str(tmp_path / "keys"), "--session", SESSION, "--f", "1", "--max-rounds", "1",
        "--round-timeout", "20", "--log", str(tmp_path / "O2.jsonl"),
    ]  # fmt: skip
    # period 3's frame carries plans that would make O2 a silent liar and lose every copy it
    # receives: a node not started by a simulated world ignores them
    lies = plan_json(LiarPlan((Liar("O2", "drop"),)))
    loss = FaultPlan(loss=1.0)
    with open_session(Endpoints((f"tcp/127.0.0.1:{ports[0]}",))) as s:
        proc = subprocess.Popen(
            command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        verdicts = Inbox(s, key("t", "verdicts", "O2"))
        try:
            _hello_from(s, "O2")
            for k in range(4):
                plans = (loss, lies) if k == 3 else (None, None)
                frame = observations_frame("O2", replace(obs, k=k), ["O1"], agents, *plans)
                if k in (1, 3):  # again period 0's frame, and then the older period 1's
                    again = observations_frame("O2", replace(obs, k=k - 1 - k // 2), ["O1"])
                    s.put(key("t", "observations", "O2"), again)
                s.put(key("t", "observations", "O2"), frame)
                s.put(
                    key("t", "consensus", k, "O1", "O2"),
                    _bundle(k, kappa, periods(k)),
                )
                got = verdicts.get(60.0)  # the period is over: the next one may start
                assert got is not None and read_verdicts(got[1]).verdicts.k == k
            s.put(key("t", "control"), json.dumps({"end": True}))
            err = proc.communicate(timeout=60)[1].decode()
        finally:
            verdicts.close()
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    lines = [json.loads(x) for x in (tmp_path / "O2.jsonl").read_text().splitlines()]
    *records, last = lines
    stale = {"robot": "O2", "dropped": "stale observations"}
    assert last == {
        "robot": "O2",
        "stopped": "end of the run",
        "counts": {"plans ignored": 1, "stale observations": 2},
    }
    assert records[1] == {**stale, "k": 0, "last": 0}
    assert records[4] == {**stale, "k": 1, "last": 2}
    records = [r for r in records if "dropped" not in r]
    assert [r["k"] for r in records] == [0, 1, 2, 3]
    rounds = [r["rounds"]["H"] for r in records]
    counts = [r["counts"] for r in records]
    # period 0: O1 and K sign S1FL = 1 → accepted in round 0 (H's row changed: rounds 1)
    assert rounds[0] == 1
    refused = {r: counts[0].get(r, 0) for r in ("forged", "unknown signer", "unsigned", "replayed")}
    assert refused == {"forged": 1, "unknown signer": 1, "unsigned": 1, "replayed": 1}
    # period 1: only O1 is a valid signer; the claim forged in K's name does not count
    assert rounds[1] == 0 and counts[1].get("forged") == 1
    assert "unsigned" not in counts[1] and "unknown signer" not in counts[1]
    # periods 2 and 3: K equivocated; excluded, its claims count no more
    assert rounds[2] == 0 and counts[2].get("alarm: equivocation") == 1
    assert rounds[3] == 0 and counts[3].get("excluded signer") == 1
    # period 3: the plans were ignored; O2 told no lie, and received O1's bundle
    assert counts[3].get("plans ignored") == 1
    assert all("plans ignored" not in c for c in counts[:3])
    assert not any(c.startswith("transport: withheld") for c in counts[3])


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--f", "1"], "--f 1: liars are tolerated with signed claims"),
        (["--f", "-1"], "expected a whole number of liars"),
        (["--claims", "signed"], "--claims signed needs --keys DIR"),
        (["--claims", "unsigned", "--keys", "."], "--claims unsigned uses no keys"),
        (["--session", "s1"], "--session goes with --keys: only signed claims carry it"),
        (["--claims", "unsigned", "--session", "s1"], "--session goes with --keys"),
        (["--keys", "."], "--keys needs --session NAME: a name unique to the run"),
        (["--keys", ".", "--session", ""], "claims of another run with the same session"),
        (["--keys", ".", "--session", "x" * 256], "at most 255 bytes"),
        (["--keys", "nowhere"], "--keys nowhere: no such folder"),
        (["--claims", "maybe"], "invalid choice"),
    ],
)
def test_bad_consensus_options_say_what_and_exit_2(
    args: list[str], says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = main(["node", RULESET, "--id", "A", *args])
    except SystemExit as e:
        code = int(e.code or 0)
    err = capsys.readouterr().err
    assert code == 2 and says in err and "Traceback" not in err, err


def test_a_node_will_not_start_with_keys_it_cannot_use(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    keys = tmp_path / "keys"
    write_team(keys, "t", ["A", "B"])
    cases = [
        (
            ["--id", "A", "--team", "u"],
            "roster.toml:4:1: error[roster]: this is the roster of team `t`",
        ),
        (["--id", "C", "--team", "t"], "C.key:1:1: error[key]: robot `C` is not in the roster"),
    ]
    for args, says in cases:
        assert main(["node", RULESET, *args, "--keys", str(keys), "--session", "s"]) == 1
        err = capsys.readouterr().err
        assert says in err and "Traceback" not in err, err
    good = ["node", RULESET, "--id", "A", "--team", "t", "--session", "s"]
    (keys / "A.key").chmod(0o644)
    assert main([*good, "--keys", str(keys)]) == 1
    assert "can be read by others" in capsys.readouterr().err
    (keys / "A.key").unlink()
    assert main([*good, "--keys", str(keys)]) == 1
    assert "no private key for robot `A`" in capsys.readouterr().err
