"""Campaigns on a Dask cluster (rulec.sim.cluster): a real ``distributed.LocalCluster`` on
127.0.0.1, its workers threads of this process talking TCP, gives the runs of a local campaign;
without Dask, ``--scheduler`` says which extra to install."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from rulec.cli import main
from rulec.sim import cluster
from rulec.sim.campaign import CampaignResult, run_campaign
from rulec.sim.generate import Layout

ROOT = Path(__file__).resolve().parent.parent
AISLE = ROOT / "tests" / "data" / "campaign" / "aisle.rules"
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"

distributed = pytest.importorskip("distributed", reason="the extra rulec[dask] is not installed")


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    """The TCP address of a local scheduler with two single-threaded workers."""
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=False,
        host="127.0.0.1",
        protocol="tcp",
        dashboard_address=None,
    ) as local:
        yield local.scheduler_address


def _same_runs(a: CampaignResult, b: CampaignResult) -> None:
    assert (
        a.runs == b.runs
        and a.rows() == b.rows()
        and a.table().split("\n")[1:] == b.table().split("\n")[1:]
    )


def test_a_cluster_campaign_is_the_local_one(scheduler: str) -> None:
    layout = Layout(agents=(2, 3))
    here = run_campaign(AISLE, 4, seed=2, jobs=1, layout=layout)
    there = run_campaign(AISLE, 4, seed=2, layout=layout, scheduler=scheduler)
    assert there.jobs == 2
    _same_runs(here, there)
    preset = run_campaign(EXAMPLE1, 3, seed=4, jobs=1)
    _same_runs(preset, run_campaign(EXAMPLE1, 3, seed=4, scheduler=scheduler))


def test_a_worker_without_the_ruleset_file_compiles_the_plan_s_copy(
    scheduler: str, tmp_path: Path
) -> None:
    """The plan carries the ruleset's text: a worker that cannot read the path (another
    machine) runs the same campaign from it."""
    from rulec.sim import campaign as cp

    plan = cp.Plan(AISLE, 3, layout=Layout(agents=(2, 2)), source=AISLE.read_text("utf-8"))
    gone = replace(plan, ruleset=tmp_path / "elsewhere" / "aisle.rules")
    threads, far = cluster.run_on_cluster(scheduler, gone, [[0, 1], [2]])
    assert threads == 2
    near = [cp.run_one(plan, i) for i in range(3)]
    assert sorted(far, key=lambda r: r.index) == near
    assert cp.ruleset_here(gone).read_text("utf-8") == plan.source


def test_the_command_on_a_cluster(scheduler: str, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["campaign", str(AISLE), "--runs", "3", "--agents", "2", "--seed", "5"]
    assert main([*args, "--jobs", "1"]) == 0
    here = capsys.readouterr().out.split("\n")[1:]
    assert main([*args, "--scheduler", scheduler]) == 0
    assert capsys.readouterr().out.split("\n")[1:] == here


def test_without_dask_the_option_names_the_extra(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    args = ["campaign", str(AISLE), "--runs", "2", "--scheduler", "tcp://127.0.0.1:8786"]
    assert main(args) == 2
    captured = capsys.readouterr()
    assert captured.err == (
        "rulec: error: --scheduler runs the campaign on Dask, which is not installed: "
        "pip install 'rulec[dask]'\n"
    )


def test_a_scheduler_that_does_not_answer(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1.0)
    address = f"tcp://127.0.0.1:{port}"
    assert main(["campaign", str(AISLE), "--runs", "2", "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"rulec: error: cannot reach the Dask scheduler at {address}: ")
    assert err.count("\n") == 1


@pytest.mark.parametrize("address", ["garbage", "tcp://", "tcp://host", "tcp://h:0", "udp://h:1"])
def test_a_malformed_address_is_refused_before_any_client(
    address: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """No connection is tried (and no Client left to be collected) for an address that is not
    [tcp://]HOST:PORT: one line, exit status 2."""

    def no_client(*args: object, **kwargs: object) -> None:
        raise AssertionError("a Client was made")

    monkeypatch.setattr(distributed, "Client", no_client)
    assert main(["campaign", str(AISLE), "--runs", "2", "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert err == (
        "rulec: error: --scheduler must be the address of a Dask scheduler, such as "
        f"tcp://HOST:8786, not {address!r}\n"
    )
    assert cluster.host_port("tcp://127.0.0.1:8786") == ("127.0.0.1", 8786)
    assert cluster.host_port("[::1]:99") == ("::1", 99)


def test_a_run_that_fails_on_a_worker_is_one_line(
    scheduler: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A worker that cannot run a block (here: the plan's ruleset is on no file system it has,
    and the plan carries no text) fails the campaign with a SchedulerError, not a traceback."""
    from rulec.sim import campaign as cp

    plan = cp.Plan(tmp_path / "nowhere.rules", 3, layout=Layout(agents=(2, 2)))
    with pytest.raises(cluster.SchedulerError, match=r"^a run failed on a Dask worker of .*: "):
        cluster.run_on_cluster(scheduler, plan, [[0], [1]])


def test_jobs_and_a_scheduler_do_not_go_together(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["campaign", str(AISLE), "--runs", "2", "--jobs", "2", "--scheduler", "tcp://h:1"]
    assert main(args) == 2
    assert "--jobs and --scheduler do not go together" in capsys.readouterr().err


def test_the_window_and_distance_reach_the_workers(scheduler: str) -> None:
    """The monitors' window and distance travel with the plan: the workers' runs are verified
    over 3 periods by the Hausdorff distance, as the local ones."""
    layout = Layout(agents=(2, 2))
    here = run_campaign(AISLE, 3, 5, 1, layout=layout, window=3, distance="hausdorff")
    there = run_campaign(
        AISLE, 3, 5, layout=layout, scheduler=scheduler, window=3, distance="hausdorff"
    )
    assert {(r.window, r.distance) for r in there.runs} == {(3, "hausdorff")}
    _same_runs(here, there)


def test_the_integration_reaches_the_workers(scheduler: str) -> None:
    """The monitors' integration travels with the plan: the workers' runs predict by the
    controlled integration where asked to (window 1, where the default is the reference), as the
    local ones."""
    layout = Layout(agents=(2, 2))
    plain = run_campaign(AISLE, 2, 5, 1, layout=layout, window=1)
    assert {r.integration for r in plain.runs} == {"reference"}
    here = run_campaign(AISLE, 2, 5, 1, layout=layout, window=1, integration="controlled")
    there = run_campaign(
        AISLE, 2, 5, layout=layout, scheduler=scheduler, window=1, integration="controlled"
    )
    assert {r.integration for r in there.runs} == {"controlled"}
    _same_runs(here, there)
