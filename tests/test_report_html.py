"""Tests of rulec.report: a small hand-built RunResult → verdicts.json, log.jsonl, PNGs, HTML.

The run is test data for the report stage, not a stand-in for the simulator: 3 agents on straight
lines, 2 modes, 5 periods of 4 substeps, A2 misbehaving, a monitor for every ordered pair with
verdicts chosen so that every reputation and both first-detection cases occur, and NaN wherever a
mode is no candidate or the target is unobserved. Expected reputations are written out by hand
from LANGUAGE.md §4.10, not computed by the code under test.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from rulec.report import FILES, write_report
from rulec.report.monitors import COLUMN, select_monitors
from rulec.sim.result import ConsensusRecord, MonitorTrace, RunResult

NAMES = ("A1", "A2", "A3")
MODES = ("Cruise", "Avoid")
PERIODS, SUBSTEPS, PERIOD, ACCURACY = 5, 4, 2.0, 1.0
HOSTILE = '<script>alert(1)</script> & "quoted" <img src=x onerror=alert(2)>'
VERDICTS = {
    ("A1", "A2"): ("unobserved", "cooperative", "misbehaving", "misbehaving", "cooperative"),
    ("A3", "A2"): ("cooperative", "uncertain", "cooperative", "misbehaving", "misbehaving"),
    ("A2", "A1"): ("unobserved",) * 5,
    ("A3", "A1"): ("cooperative", "cooperative", "unobserved", "cooperative", "uncertain"),
    ("A1", "A3"): ("cooperative",) * 5,
    ("A2", "A3"): ("uncertain", "unobserved", "cooperative", "cooperative", "unobserved"),
}
REPUTATION = {  # (reputation, first misbehaving period), by hand from §4.10
    ("A1", "A2"): ("misbehaving", 2),
    ("A3", "A2"): ("misbehaving", 3),
    ("A2", "A1"): ("unobserved", None),
    ("A3", "A1"): ("uncertain", None),
    ("A1", "A3"): ("cooperative", None),
    ("A2", "A3"): ("cooperative", None),
}
DISTANCES = {  # per verdict: distance of each mode, NaN where the mode is no candidate
    "cooperative": (0.3, np.nan),
    "uncertain": (0.6, 0.8),
    "misbehaving": (2.5, 4.0),
    "unobserved": (np.nan, np.nan),
}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _positions() -> NDArray[np.float64]:
    """→ true positions (samples, 3, 2): straight lines at constant speed, one per agent."""
    s = np.arange(PERIODS * SUBSTEPS + 1, dtype=np.float64)[:, None, None]
    start = np.array([[0.0, 0.0], [40.0, 5.0], [10.0, 30.0]])
    velocity = np.array([[2.0, 0.0], [-2.0, 0.5], [0.5, -1.5]])
    return start[None] + s * velocity[None]


def _trace(observer: str, target: str, positions: NDArray[np.float64]) -> MonitorTrace:
    """A monitor whose mode m prediction is the true path shifted by its distance in y."""
    verdicts = VERDICTS[(observer, target)]
    column = positions[:, NAMES.index(target)]
    true = np.stack([column[k * SUBSTEPS : (k + 1) * SUBSTEPS + 1] for k in range(PERIODS)])
    distances = np.array([DISTANCES[v] for v in verdicts])
    shift = np.stack([np.zeros_like(distances), distances], axis=-1)  # (periods, modes, 2)
    observed = np.array([v != "unobserved" for v in verdicts])
    return MonitorTrace(
        observer=observer,
        target=target,
        verdicts=verdicts,
        candidates=~np.isnan(distances),
        distances=distances,
        consensus_decided=np.array([k % 2 == 1 for k in range(PERIODS)]),
        predicted=true[:, None] + shift[:, :, None],
        measured=np.where(observed[:, None, None], true + 0.1, np.nan),
    )


def make_result(misbehaving: frozenset[str] = frozenset({"A2"})) -> RunResult:
    """→ the small run described in the module docstring."""
    positions = _positions()
    consensus = tuple(
        ConsensusRecord(period=k, target=t, rounds=(k + i) % 3, diameter=2, optimal=1 + k % 2)
        for k in range(PERIODS)
        for i, t in enumerate(NAMES)
    )
    log = (
        {"period": np.int64(0), "event": "start", "ok": np.bool_(True)},
        {"period": 1, "distance": np.float64(0.25), "modes": np.array([1, 0]), "gap": np.nan},
        {"period": 2, "targets": ("A1", "A2"), "nested": {"x": np.float32(1.5), 3: None}},
    )
    return RunResult(
        scenario_file="scenarios/small <test>.toml",
        ruleset_name="small",
        ruleset_file="rulesets/small.rules",
        period=PERIOD,
        substeps=SUBSTEPS,
        names=NAMES,
        types=("uav", "<b>uav</b>", "default"),
        mode_names=MODES,
        misbehaving=misbehaving,
        positions=positions,
        modes=np.array([[k % 2, 0, 1] for k in range(PERIODS)], dtype=np.int64),
        goals=((45.0, 0.0), None, (12.0, 0.0)),
        monitors={pair: _trace(*pair, positions) for pair in VERDICTS},
        consensus=consensus,
        log=log,
        description=HOSTILE,
    )


@pytest.fixture(scope="module")
def result() -> RunResult:
    return make_result()


@pytest.fixture(scope="module")
def written(result: RunResult, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return write_report(result, tmp_path_factory.mktemp("report") / "out", accuracy=ACCURACY)


def _matrix_cells(page: str) -> dict[tuple[str, str], str]:
    """report.html → reputation class of each off-diagonal cell of the verdict matrix."""
    table = re.search(r'<table id="verdict-matrix">(.*?)</table>', page, re.S)
    assert table is not None
    cells = re.findall(r'<td class="rep rep-(\w+)" title="(\w+) watching (\w+)">', table.group(1))
    return {(obs, tgt): rep for rep, obs, tgt in cells}


def test_writes_every_file(written: dict[str, Path]) -> None:
    assert set(written) == set(FILES)
    for kind, path in written.items():
        assert path.name == FILES[kind]
        assert path.is_file()
        assert path.stat().st_size > 0


def test_verdicts_json_follows_the_schema(written: dict[str, Path]) -> None:
    data = json.loads(written["verdicts"].read_text(encoding="utf-8"))
    assert list(data) == ["scenario", "ruleset", "periods", "agents", "verdicts", "consensus"]
    assert (data["scenario"], data["ruleset"], data["periods"]) == (
        "scenarios/small <test>.toml",
        "small",
        PERIODS,
    )
    assert data["agents"] == list(NAMES)
    got = {}
    for item in data["verdicts"]:
        first = item.get("first_detection_period")
        expected = {"observer", "target", "reputation"} | (
            {"first_detection_period"} if first is not None else set()
        )
        assert set(item) == expected
        got[(item["observer"], item["target"])] = (item["reputation"], first)
    assert got == REPUTATION
    # §7 lists period, target, rounds, diameter; RunResult.verdicts_json adds "optimal".
    assert all(
        set(c) == {"period", "target", "rounds", "diameter", "optimal"} for c in data["consensus"]
    )
    assert len(data["consensus"]) == PERIODS * len(NAMES)


def test_log_jsonl_has_one_strict_json_object_per_record(
    result: RunResult, written: dict[str, Path]
) -> None:
    lines = written["log"].read_text(encoding="utf-8").splitlines()
    assert len(lines) == len(result.log)
    records = [json.loads(line, parse_constant=pytest.fail) for line in lines]
    assert records == [
        {"period": 0, "event": "start", "ok": True},
        {"period": 1, "distance": 0.25, "modes": [1, 0], "gap": None},
        {"period": 2, "targets": ["A1", "A2"], "nested": {"x": 1.5, "3": None}},
    ]


def test_verdict_matrix_has_the_reputation_of_every_pair(written: dict[str, Path]) -> None:
    page = written["report"].read_text(encoding="utf-8")
    assert _matrix_cells(page) == {pair: rep for pair, (rep, _) in REPUTATION.items()}
    table = page.split('<table id="verdict-matrix">')[1].split("</table>")[0]
    assert table.count('<td class="self">—</td>') == len(NAMES)
    assert "from period 2 (t = 4 s)" in table
    assert "from period 3 (t = 6 s)" in table


def test_report_is_self_contained(written: dict[str, Path]) -> None:
    page = written["report"].read_text(encoding="utf-8")
    sources = re.findall(r'src="([^"]*)"', page)
    assert len(sources) == 3
    assert all(s.startswith("data:image/png;base64,") for s in sources)
    without_images = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]*", "", page)
    assert "http" not in without_images.lower()
    assert "<script" not in page.lower()
    assert "<link" not in page.lower()


def test_report_embeds_the_written_pngs(written: dict[str, Path]) -> None:
    page = written["report"].read_text(encoding="utf-8")
    embedded = {
        base64.b64decode(s) for s in re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]*)", page)
    }
    assert embedded == {written[k].read_bytes() for k in ("trajectories", "monitors", "consensus")}


def test_report_escapes_scenario_and_ruleset_text(written: dict[str, Path]) -> None:
    page = written["report"].read_text(encoding="utf-8")
    assert HOSTILE not in page
    assert "alert(1)" in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; &quot;quoted&quot;" in page
    assert "&lt;img src=x onerror=alert(2)&gt;" in page
    assert "<b>uav</b>" not in page
    assert "&lt;b&gt;uav&lt;/b&gt;" in page
    assert "small &lt;test&gt;.toml" in page


def test_report_shows_the_consensus_summary(written: dict[str, Path]) -> None:
    page = written["report"].read_text(encoding="utf-8")
    table = page.split('<table id="consensus">')[1].split("</table>")[0]
    # A1: rounds 0,1,2,0,1 (max 2, mean 0.80); diameter 2; optimal 1,2,1,2,1 (max 2, mean 1.40)
    row = (
        "<td>A1</td><td>5</td><td>2</td><td>0.80</td><td>2</td><td>2.00</td><td>2</td><td>1.40</td>"
    )
    assert row in table


@pytest.mark.parametrize(
    ("kind", "size"),
    [
        ("trajectories", (600, 800)),
        ("monitors", (650, 800)),  # two monitors watch A2: two columns of 400 px
        ("consensus", (350, 800)),
    ],
)
def test_pngs_are_valid_and_of_fixed_size(
    written: dict[str, Path], kind: str, size: tuple[int, int]
) -> None:
    import matplotlib.image

    assert written[kind].read_bytes().startswith(PNG_SIGNATURE)
    assert matplotlib.image.imread(written[kind]).shape[:2] == size


def test_writing_twice_gives_identical_files(
    result: RunResult, written: dict[str, Path], tmp_path: Path
) -> None:
    again = write_report(result, tmp_path, accuracy=ACCURACY)
    for kind, path in written.items():
        assert again[kind].read_bytes() == path.read_bytes(), kind


def test_accuracy_line_is_drawn_only_when_given(
    result: RunResult, written: dict[str, Path], tmp_path: Path
) -> None:
    without = write_report(result, tmp_path)
    assert without["monitors"].read_bytes() != written["monitors"].read_bytes()
    assert without["trajectories"].read_bytes() == written["trajectories"].read_bytes()
    assert "<th>Accuracy</th><td>not given</td>" in without["report"].read_text(encoding="utf-8")


def test_monitors_of_misbehaving_targets_are_shown_by_target_then_observer() -> None:
    shown = select_monitors(make_result(frozenset({"A2", "A1"})))
    assert [(t.observer, t.target) for t in shown] == [
        ("A2", "A1"),
        ("A3", "A1"),
        ("A1", "A2"),
        ("A3", "A2"),
    ]


def test_without_misbehaviour_the_four_most_observed_monitors_are_shown(tmp_path: Path) -> None:
    import matplotlib.image

    result = make_result(frozenset())
    shown = [(t.observer, t.target) for t in select_monitors(result)]
    # observed periods: A3→A1 4, A1→A3 5, A2→A3 3, A1→A2 4, A3→A2 5, A2→A1 0
    assert shown == [("A3", "A2"), ("A1", "A3"), ("A3", "A1"), ("A1", "A2")]
    paths = write_report(result, tmp_path)
    width = int(4 * COLUMN[0] * 100)
    assert matplotlib.image.imread(paths["monitors"]).shape[:2] == (650, width)


def test_importing_the_package_does_not_import_matplotlib() -> None:
    code = "import sys, rulec.report; assert 'matplotlib' not in sys.modules, 'imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_run_with_nothing_to_show_still_gives_every_file(tmp_path: Path) -> None:
    import matplotlib.image

    empty = dataclasses.replace(
        make_result(),
        names=("A$1", "A2", "A3"),
        positions=np.zeros((PERIODS * SUBSTEPS + 1, 3, 2)),  # nobody moves
        goals=(None, None, None),
        monitors={},
        consensus=(),
        log=(),
    )
    paths = write_report(empty, tmp_path)
    assert paths["log"].read_bytes() == b""
    assert matplotlib.image.imread(paths["monitors"]).shape[:2] == (650, 400)
    page = paths["report"].read_text(encoding="utf-8")
    assert "No consensus rounds were recorded." in page
    assert page.count('class="rep rep-unobserved"') == 6


def test_a_log_value_that_is_not_json_is_refused(tmp_path: Path) -> None:
    bad = dataclasses.replace(make_result(), log=({"when": object()},))
    with pytest.raises(
        TypeError, match=r"^object value <object object at \w+> cannot be written as JSON$"
    ):
        write_report(bad, tmp_path / "out")
    assert not (tmp_path / "out").exists()
