"""Campaigns, the swarm generator and the optimised simulation pipeline.

The pipeline was optimised for speed without changing a single number: the shipped scenarios must
give byte-identical verdicts.json and log.jsonl files to those of the unoptimised simulator
(their digests are below), and every faster path must agree exactly with the reference one.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rulec.api import load_monitor
from rulec.cli import main
from rulec.pipeline import load
from rulec.runtime import jit
from rulec.runtime import verify as ver
from rulec.sim import comm
from rulec.sim.campaign import (
    CampaignResult,
    run_campaign,
    scenario_for,
    simulate_loaded,
    summarise_run,
    swarm,
)
from rulec.sim.monitors import Monitors, monitors_for, step_together
from rulec.sim.run import Options, simulate
from rulec.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
PLANET = ROOT / "rulesets" / "planet.rules"
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"

# sha256 (first 16 hex digits) of verdicts.json without its "scenario" key, and of log.jsonl, as
# written by `rulec simulate scenarios/*.toml`. Optimisations must leave them as they are; a change
# of the monitors' semantics that alters them is deliberate, and then these figures are updated
# from a fresh `rulec simulate scenarios/*.toml --out DIR`. With the defaults, the `aligned`
# distance and the `reference` integration (the log's distances are time-aligned; the verdicts
# are those of `hausdorff`):
REFERENCE = {
    "example1_cooperative": ("30dc91446ddfbd9b", "7e96bd87378de1dc"),
    "example1_stuck": ("d1f74303e2dde9ec", "282b67bdad1ce7d6"),
    "planet_a2_fast": ("d569a3e1e4034b3e", "5c88b87e97a8211d"),
}
# With `--integration reference`: the outputs of before the integration could be chosen, byte for
# byte.
REFERENCE_RK4 = {
    "example1_cooperative": ("30dc91446ddfbd9b", "7e96bd87378de1dc"),
    "example1_stuck": ("d1f74303e2dde9ec", "282b67bdad1ce7d6"),
    "planet_a2_fast": ("d569a3e1e4034b3e", "5c88b87e97a8211d"),
}
# With the rulesets declaring `distance hausdorff` and `integration reference`: the outputs of
# before the distance could be chosen, byte for byte.
REFERENCE_HAUSDORFF = {
    "example1_cooperative": ("30dc91446ddfbd9b", "ba857b34db024a37"),
    "example1_stuck": ("d1f74303e2dde9ec", "b09a6bb77e5394ab"),
    "planet_a2_fast": ("d569a3e1e4034b3e", "242f3d79ce00812c"),
}


def hausdorff_copy(ruleset: Path, folder: Path) -> Path:
    """A copy of a shipped ruleset in ``folder``/rulesets that declares `distance hausdorff` and
    `integration reference` (the monitors of before either could be chosen)."""
    text = ruleset.read_text(encoding="utf-8")
    assert "\ndistance " not in text and "\nintegration " not in text
    (folder / "rulesets").mkdir(parents=True, exist_ok=True)
    copy = folder / "rulesets" / ruleset.name
    settings = "\ndistance hausdorff\nintegration reference\naccuracy "
    copy.write_text(text.replace("\naccuracy ", settings, 1), "utf-8")
    model = load(copy)
    assert (model.distance, model.integration) == ("hausdorff", "reference")
    return copy


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


@pytest.fixture(scope="module")
def planet_campaign() -> tuple[CampaignResult, CampaignResult]:
    """A 12-run planet campaign, in this process and in two workers."""
    return run_campaign(PLANET, 12, seed=3, jobs=1), run_campaign(PLANET, 12, seed=3, jobs=2)


# --- campaigns ------------------------------------------------------------------------------------


def test_campaign_is_independent_of_the_number_of_jobs(
    planet_campaign: tuple[CampaignResult, CampaignResult],
) -> None:
    one, two = planet_campaign
    assert [r.index for r in one.runs] == list(range(12))
    assert one.runs == two.runs
    assert one.rows() == two.rows()


def test_campaign_has_no_false_alarms(
    planet_campaign: tuple[CampaignResult, CampaignResult],
) -> None:
    runs = planet_campaign[0].runs
    assert any(r.behaviour == "none" for r in runs)
    assert [r.false_alarms for r in runs] == [()] * len(runs)
    assert all(r.premature is None for r in runs)


def test_campaign_covers_teams_noise_and_behaviours(
    planet_campaign: tuple[CampaignResult, CampaignResult],
) -> None:
    runs = planet_campaign[0].runs
    assert {r.agents for r in runs} <= {3, 4, 5, 6}
    assert all(0.0 <= r.noise <= 0.6 for r in runs)
    assert len({r.behaviour for r in runs}) >= 4
    assert any(r.detection is not None for r in runs)
    for r in runs:
        if r.detection is not None:
            assert r.manifested and r.latency is not None and r.latency >= 0


def test_example1_campaign_and_its_outputs(tmp_path: Path) -> None:
    result = run_campaign(EXAMPLE1, 6, seed=1, jobs=1)
    assert [r.false_alarms for r in result.runs] == [()] * 6
    assert {r.agents for r in result.runs} <= {2, 3}
    files = result.write(tmp_path)
    assert {f.name for f in files} == {
        "campaign.json",
        "campaign.txt",
        "campaign_detection.png",
        "campaign_noise.png",
    }
    data = json.loads((tmp_path / "campaign.json").read_text())
    assert data["rows"][-1]["behaviour"] == "all" and data["rows"][-1]["runs"] == 6
    assert (tmp_path / "campaign_noise.png").read_bytes()[:4] == b"\x89PNG"
    table = result.table()
    assert all(f"| {row['behaviour']} | {row['runs']} |" in table for row in result.rows())
    assert "| first deviation" in table


def test_campaign_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["campaign", str(EXAMPLE1), "--runs", "2", "--jobs", "1", "--out", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "| all | 2 |" in out and (tmp_path / "campaign.json").is_file()
    assert main(["campaign", str(tmp_path / "missing.rules"), "--runs", "2"]) == 2
    assert main(["campaign", str(EXAMPLE1), "--runs", "0"]) == 2


def test_a_run_summary_matches_the_run_result() -> None:
    """The campaign's own bookkeeping gives the reputations of rulec.sim.run.simulate."""
    model, monitor = load(PLANET), load_monitor(PLANET)
    for index in range(4):
        scenario = scenario_for(model, PLANET, 3, index)
        result = simulate(scenario, model, Options(False, False, False))
        world, snaps, steps = simulate_loaded(scenario, model, monitor)
        summary = summarise_run(index, scenario, world, snaps, steps)
        flagged = {
            (o, t): first
            for (o, t), trace in result.monitors.items()
            for rep, first in [trace.reputation]
            if rep == "misbehaving"
        }
        culprits = result.misbehaving
        assert {(o, t): k for o, t, k in summary.false_alarms} == {
            pair: k for pair, k in flagged.items() if pair[1] not in culprits
        }
        decided = sum(int(tr.consensus_decided.sum()) for tr in result.monitors.values())
        assert sum(summary.decided) == decided


def test_preset_campaigns_are_as_before_the_generic_generator(
    planet_campaign: tuple[CampaignResult, CampaignResult],
) -> None:
    """A digest of the runs (the columns the teams decide) as planet's preset gave them before
    campaigns could draft teams of any ruleset (rulec.sim.generate)."""
    keys = ("index", "seed", "agents", "noise", "behaviour", "description", "periods")
    keys += ("deviation", "deviated", "detection", "false_alarms", "verdicts", "decided")
    rows = [[getattr(r, k) for k in keys] for r in planet_campaign[0].runs]
    assert _digest(json.dumps(rows).encode()) == "44a8c4cd880254c0"  # the aligned distance


def test_preset_campaigns_with_the_hausdorff_distance_are_as_before(tmp_path: Path) -> None:
    """The digest of the test above with planet declaring `distance hausdorff`: the runs of before
    the distance could be chosen (the teams, noise and behaviours are the same; only the
    distance changes the detections and verdicts of the aligned default)."""
    result = run_campaign(hausdorff_copy(PLANET, tmp_path), 12, seed=3, jobs=1)
    keys = ("index", "seed", "agents", "noise", "behaviour", "description", "periods")
    keys += ("deviation", "deviated", "detection", "false_alarms", "verdicts", "decided")
    rows = [[getattr(r, k) for k in keys] for r in result.runs]
    assert _digest(json.dumps(rows).encode()) == "a49a24e0bc0bacb9"


# --- the swarm generator --------------------------------------------------------------------------


@pytest.mark.parametrize("n", [100, 1000])
def test_swarm_density_and_share_of_misbehaving(n: int) -> None:
    model = load(PLANET)
    sc = swarm(PLANET, model, n, seed=2)
    assert len(sc.agents) == n
    assert sum(a.behaviour.misbehaving for a in sc.agents) == n // 100
    xy = np.array([[a.state["x"], a.state["y"]] for a in sc.agents])
    cells = np.floor(xy / 500.0).astype(int)
    assert len({tuple(c) for c in cells}) == n  # one per 500 m × 500 m cell
    cols = math.ceil(math.sqrt(n))
    area = cols * math.ceil(n / cols) * 500.0**2
    assert 0.95 <= n / area * 500.0**2 <= 1.0
    assert cells.min() >= 0 and cells[:, 0].max() < cols


# --- the optimised pipeline gives the same numbers ------------------------------------------------


@pytest.mark.parametrize(
    ("options", "expected"), [([], REFERENCE), (["--integration", "reference"], REFERENCE_RK4)]
)
def test_shipped_scenarios_give_the_reference_outputs(
    tmp_path: Path,
    options: list[str],
    expected: dict[str, tuple[str, str]],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """On the numpy kernels: the compiled path's controlled predictions differ from them in the
    last bits (by up to 2e-14 m on planet_a2_fast; its verdicts do not), and a process that ran
    a large batch before takes the compiled path under RULEC_KERNELS=auto."""
    monkeypatch.setenv("RULEC_KERNELS", "numpy")
    jit.compiled.cache_clear()
    try:
        files = [str(ROOT / "scenarios" / f"{name}.toml") for name in expected]
        assert main(["simulate", *files, "--out", str(tmp_path), *options]) == 0
    finally:
        monkeypatch.undo()
        jit.compiled.cache_clear()
    for name, (verdicts, log) in expected.items():
        data = json.loads((tmp_path / name / "verdicts.json").read_text())
        data.pop("scenario")
        assert _digest(json.dumps(data, sort_keys=True).encode()) == verdicts, name
        assert _digest((tmp_path / name / "log.jsonl").read_bytes()) == log, name


@pytest.mark.usefixtures("numpy_kernels")
def test_with_the_hausdorff_distance_the_outputs_are_as_before(tmp_path: Path) -> None:
    """The shipped scenarios, their rulesets declaring `distance hausdorff` and `integration
    reference`: the outputs of before the distance could be chosen, byte for byte, on the numpy
    kernels."""
    for ruleset in (PLANET, EXAMPLE1):
        hausdorff_copy(ruleset, tmp_path)
    (tmp_path / "scenarios").mkdir()
    files = []
    for name in REFERENCE_HAUSDORFF:
        text = (ROOT / "scenarios" / f"{name}.toml").read_text(encoding="utf-8")
        (tmp_path / "scenarios" / f"{name}.toml").write_text(text, encoding="utf-8")
        files.append(str(tmp_path / "scenarios" / f"{name}.toml"))
    out = tmp_path / "out"
    assert main(["simulate", *files, "--out", str(out)]) == 0
    for name, (verdicts, log) in REFERENCE_HAUSDORFF.items():
        data = json.loads((out / name / "verdicts.json").read_text())
        data.pop("scenario")
        assert _digest(json.dumps(data, sort_keys=True).encode()) == verdicts, name
        assert _digest((out / name / "log.jsonl").read_bytes()) == log, name


@pytest.mark.parametrize(
    "path", sorted((ROOT / "scenarios").glob("*.toml")), ids=lambda p: Path(p).stem
)
def test_campaign_runner_equals_simulate_on_every_scenario(path: Path) -> None:
    """simulate_loaded (one RK4 batch per period, Links) = rulec.sim.run.simulate (World.step,
    Monitors.step on the networkx adjacency), verdict by verdict, alone ones included."""
    from rulec.sim.scenario import load_scenario

    scenario, model = load_scenario(path)
    result = simulate(scenario, model, Options(False, False, False))
    _, _, steps = simulate_loaded(scenario, model, load_monitor(scenario.ruleset))
    for trace in result.monitors.values():
        o, t = scenario.names.index(trace.observer), scenario.names.index(trace.target)
        got = []
        for st in steps:
            rows = np.flatnonzero((st.observer == o) & (st.target == t))
            got.append(ver.VERDICTS[st.verdict[rows[0]]] if rows.size else "unobserved")
        assert tuple(got) == trace.verdicts, (trace.observer, trace.target)


def _pipelines(scenario: Any, model: Any, monitor: Any, keep: bool) -> tuple[Any, ...]:
    def make() -> tuple[World, Monitors]:
        world = World(scenario, model, monitor)
        m = monitors_for(world, monitor, keep, keep)
        return world, m

    return make(), make()


FIELDS = ("verdict", "alone", "candidates", "distances", "agreed", "known", "measured")


@pytest.mark.parametrize("keep", [True, False])
def test_one_batch_pipeline_equals_the_reference_steps(
    keep: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """step_together (one RK4 batch, range links, lazy alone-only paths) = world.step, then
    monitors.step on the networkx adjacency, on a swarm large enough to group by mode.

    Both on one kernel path: under ``auto`` the world's batch alone (300 rows) would take the
    numpy kernels and the joint batch the compiled ones, whose ``atan2`` may differ from numpy's
    in the last bit (tests/test_integration_compiled.py compares the paths)."""
    if jit.compiled():
        monkeypatch.setenv("RULEC_KERNELS", "compiled")
    model, monitor = load(PLANET), load_monitor(PLANET)
    sc = swarm(PLANET, model, 300, seed=4)
    (w1, m1), (w2, m2) = _pipelines(sc, model, monitor, keep)
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    for k in range(3):
        snap1 = w1.step(k)
        g = comm.comm_graph(sc.names, snap1.pose[:, :2], sc.comm_range, sc.links)
        v1 = m1.step(snap1, comm.adjacency(g, sc.names), r1)
        snap2, v2 = step_together(w2, m2, k, lambda xy: comm.RangeLinks(xy, 1500.0), r2)
        assert np.array_equal(snap1.positions, snap2.positions)
        for f in FIELDS:
            assert np.array_equal(getattr(v1, f), getattr(v2, f)), (k, f)
        assert v1.rounds == v2.rounds
        if keep:
            assert v1.predicted is not None and v2.predicted is not None
            assert np.array_equal(v1.predicted, v2.predicted, equal_nan=True)


def test_range_links_equal_the_graph() -> None:
    rng = np.random.default_rng(0)
    for n in (5, 80, 400):
        xy = rng.uniform(0, 40 * n, (n, 2))
        names = [str(i) for i in range(n)]
        dense = comm.adjacency(comm.comm_graph(names, xy, 900.0, None), names)
        d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
        expected = (d < 900.0) & ~np.eye(n, dtype=bool)
        assert np.array_equal(dense, expected)
        assert np.array_equal(comm.range_adjacency(xy, 900.0), expected)
        members = np.stack([rng.permutation(n)[:6] for _ in range(20)])
        members[::3, -2:] = -1
        assert np.array_equal(
            comm.RangeLinks(xy, 900.0).among(members), comm.MatrixLinks(expected).among(members)
        )


def test_hausdorff_equals_the_runtime_one() -> None:
    rng = np.random.default_rng(1)
    a = np.cumsum(rng.normal(0, 2, (300, 21, 2)), axis=1)
    b = a + rng.normal(0, 1, a.shape)
    assert np.array_equal(ver.hausdorff_paths(a, b), ver.hausdorff(a, b))
    assert ver.hausdorff_paths(a[:0], b[:0]).shape == (0,)


def test_an_edited_ruleset_is_compiled_again(tmp_path: Path) -> None:
    """One process, two campaigns, the file edited between them: the second campaign runs the
    edited ruleset (the compiled model, monitor and profile are keyed by the text's digest)."""
    from rulec.sim.generate import Layout

    source = (ROOT / "tests" / "data" / "campaign" / "aisle.rules").read_text("utf-8")
    path = tmp_path / "aisle.rules"
    path.write_text(source, "utf-8")
    layout = Layout(agents=(2, 2))
    before = run_campaign(path, 2, seed=1, jobs=1, layout=layout)
    assert before.accuracy == 0.5
    edited = source.replace("accuracy 0.5", "accuracy 0.8").replace("period 1 s", "period 2 s")
    path.write_text(edited, "utf-8")
    after = run_campaign(path, 2, seed=1, jobs=1, layout=layout)
    assert after.accuracy == 0.8
    other = tmp_path / "other" / "aisle.rules"  # compiled afresh: another path
    other.parent.mkdir()
    other.write_text(edited, "utf-8")
    fresh = run_campaign(other, 2, seed=1, jobs=1, layout=layout)

    def timeless(c: CampaignResult) -> list[Any]:
        return [replace(r, seconds=0.0) for r in c.runs]

    assert timeless(after) == timeless(fresh) != timeless(before)


def test_a_stale_copy_of_the_ruleset_is_rewritten(tmp_path: Path) -> None:
    """A worker that cannot read the plan's path uses the copy in the temporary directory only
    if it holds the plan's text; any other content there is replaced."""
    from rulec.sim import campaign as cp

    text = (ROOT / "tests" / "data" / "campaign" / "aisle.rules").read_text("utf-8")
    text += f"\n# {tmp_path.name}\n"  # a digest of this test's own
    plan = cp.Plan(tmp_path / "gone" / "aisle.rules", 1, source=text)
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    folder = Path(cp.tempfile.gettempdir()) / f"rulec-campaign-{digest[:16]}"
    folder.mkdir(exist_ok=True)
    (folder / "aisle.rules").write_text("agent Evil {}\n", "utf-8")
    try:
        assert cp.ruleset_here(plan).read_text("utf-8") == text
    finally:
        (folder / "aisle.rules").unlink()
        folder.rmdir()
