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
from html import unescape
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from rulec.report import FILES, write_report
from rulec.report.html import render_html
from rulec.report.json_outputs import log_text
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
    assert "from period 2 (4 s)" in table
    assert "from period 3 (6 s)" in table


def assert_self_contained(page: str) -> None:
    """A page that needs nothing outside itself: images as data URIs, links only to its own
    ids, no script, no style sheet or font from elsewhere."""
    sources = re.findall(r'src="([^"]*)"', page)
    assert len(sources) == 3
    assert all(s.startswith("data:image/png;base64,") for s in sources)
    without_images = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]*", "", page)
    lower = without_images.lower()
    for outside in ("http", "<script", "<link", "@import", "url(", "<iframe", "<object", "//"):
        assert outside not in lower, outside
    ids = set(re.findall(r'id="([^"]*)"', page))
    targets = re.findall(r'href="([^"]*)"', page)
    assert all(t.startswith("#") and t[1:] in ids for t in targets), targets


def test_report_is_self_contained(written: dict[str, Path]) -> None:
    assert_self_contained(written["report"].read_text(encoding="utf-8"))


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
        ("trajectories", (600, 1300)),  # A2 is flagged: the paths and a zoom
        ("monitors", (650, 800)),  # two monitors watch A2: two columns of 400 px
        ("consensus", (495, 1000)),  # three targets: 1.2 in + 1.25 in each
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


# --- the explanations, on the shipped PLANET scenario ---------------------------------------------
# The oracle is log.jsonl: it is written from the monitors' own per-period verdicts
# (rulec.sim.run._log_record), not from the run result's traces that the report reads.

ROOT = Path(__file__).resolve().parents[1]
PLANET = ROOT / "scenarios" / "planet_a2_fast.toml"


@pytest.fixture(scope="module")
def planet(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunResult, dict[str, Path]]:
    from rulec.sim.run import _accuracy, simulate
    from rulec.sim.scenario import load_scenario

    scenario, model = load_scenario(PLANET)
    result = simulate(scenario, model)
    out = tmp_path_factory.mktemp("planet")
    return result, write_report(result, out, _accuracy(model))


def _log(paths: dict[str, Path]) -> list[dict[str, object]]:
    lines = paths["log"].read_text(encoding="utf-8").splitlines()
    return [json.loads(line) for line in lines]


def _panel(page: str, target: str, period: int) -> str:
    found = re.search(
        rf'<details class="[^"]*" id="why-{target}-{period}"[^>]*>(.*?)</details>', page, re.S
    )
    assert found is not None, (target, period)
    return found.group(1)


def _rows(table_html: str) -> list[list[str]]:
    """An HTML table → its rows as lists of cell texts (tags stripped, spaces collapsed)."""
    rows = re.findall(r"<tr>(.*?)</tr>", table_html, re.S)
    cells = [re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", r, re.S) for r in rows]
    return [[" ".join(unescape(re.sub(r"<[^>]+>", " ", c)).split()) for c in row] for row in cells]


def test_why_a2_was_flagged_at_66_s_and_by_whom(planet: tuple[RunResult, dict[str, Path]]) -> None:
    _, paths = planet
    page = paths["report"].read_text(encoding="utf-8")
    record = next(r for r in _log(paths) if r["period"] == 33)
    watching = [m for m in record["monitors"] if m["target"] == "A2"]  # type: ignore[attr-defined]
    flagged = [m["observer"] for m in watching if m["verdict"] == "misbehaving"]
    assert flagged == ["A1", "A3", "A4"]  # the scenario's [expect], by hand
    panel = _panel(page, "A2", 33)
    assert "period 33 (66 s): A2 flagged misbehaving by A1, A3 and A4</summary>" in panel
    assert "A2 flew <b>Fast</b>; the rules chose <b>Right</b>" in panel
    table = panel.split('<table class="candidates">')[1].split("</table>")[0]
    rows = {r[0]: r for r in _rows(table)[1:]}
    assert set(rows) == {m["observer"] for m in watching}
    for m in watching:
        row = rows[m["observer"]]
        assert row[1] == m["verdict"] and row[2] == m["verdict_alone"]
        assert row[3] == "Right*"  # Right is the only candidate, and forced
        ((mode, distance),) = m["distances"].items()
        assert mode == "Right" and distance > 6.0
        assert row[4] == f"Right {distance:.2f} m > 6 m"
    # A3 alone could not decide FRONT; the consensus gave it, from A1 and A4.
    assert rows["A3"][2] == "uncertain" and "the consensus decided it" in rows["A3"][5]
    sub = _rows(panel.split('<table class="subevents">')[1].split("</table>")[0])
    assert sub[0] == ["Sub-event", "true", "own: A1", "own: A3", "own: A4", "agreed", "supplied by"]
    front = next(r for r in sub if r[0] == "FRONT")
    assert front == ["FRONT", "1", "1", "? → 1", "1", "1", "A1, A4"]
    agreed = watching[0]["agreed"]
    assert all(m["agreed"] == agreed for m in watching)
    for row in sub[1:]:
        expected = agreed[row[0]]
        assert row[5] == {True: "1", False: "0", None: "?"}[expected]
    assert "(FRONT, from A1 and A4) make Right the only candidate" in panel
    assert '<details class="why flagged" id="why-A2-33" open>' in page
    assert '<details class="why flagged" id="why-A2-34">' in page  # the next one is folded


def test_every_flagged_and_uncertain_period_is_explained(
    planet: tuple[RunResult, dict[str, Path]],
) -> None:
    from rulec.report.explain import explain

    result, paths = planet
    flagged, uncertain = set(), set()
    for record in _log(paths):
        for m in record["monitors"]:  # type: ignore[attr-defined]
            key = (m["target"], record["period"])
            if m["verdict"] == "misbehaving":
                flagged.add(key)
            elif m["verdict"] == "uncertain":
                uncertain.add(key)
    explanations = explain(result)
    got_flagged = {(e.target, e.periods[0]) for e in explanations if e.flagged}
    assert got_flagged == flagged == {("A2", 33), ("A2", 34)}
    assert all(len(e.periods) == 1 for e in explanations if e.flagged)
    order = [(result.names.index(e.target), e.periods[0]) for e in explanations]
    assert order == sorted(order)  # by target, then by period, as on the page
    assert all(
        list(e.periods) == list(range(e.periods[0], e.periods[-1] + 1)) for e in explanations
    )
    covered = [(e.target, k) for e in explanations for k in e.periods]
    assert len(covered) == len(set(covered))
    assert set(covered) == flagged | uncertain
    page = paths["report"].read_text(encoding="utf-8")
    for e in explanations:
        assert f'id="why-{e.target}-{e.periods[0]}"' in page


def test_every_agreed_sub_event_has_a_supplier(planet: tuple[RunResult, dict[str, Path]]) -> None:
    """A lower approximation is never a false 1 and the consensus only spreads what an observer
    decided: every agreed 1 comes from an observer's own 1, every agreed 0 from an exact 0."""
    from rulec.report.explain import explain, suppliers

    result, _ = planet
    checked = 0
    for e in explain(result):
        for views in e.views:
            for j in range(len(result.region_names)):
                agreed = {v.agreed[j] for v in views} - {None}
                by = suppliers(views, j)
                if agreed:
                    checked += 1
                    assert by, (e.target, e.periods, result.region_names[j])
                assert all(v.own[j] in agreed for v in views if v.observer in by)
                assert not agreed or all(v.own[j] is None or v.own[j] in agreed for v in views), (
                    "an own known value contradicts the agreed one"
                )
    assert checked > 100


def test_timelines_frame_the_periods_flown_against_the_rules(
    planet: tuple[RunResult, dict[str, Path]],
) -> None:
    _, paths = planet
    page = paths["report"].read_text(encoding="utf-8")
    records = _log(paths)
    for name in ("A1", "A2", "A3", "A4"):
        differs = [r["period"] for r in records if r["modes"][name] != r["rules_chose"][name]]  # type: ignore[index]
        section = page.split(f"<h3>{name}</h3>")[1].split("</table>")[0]
        framed = re.findall(r'<td class="mode differs"[^>]*title="period (\d+) ', section)
        assert sorted({int(k) for k in framed}) == differs
        assert len(framed) == 2 * len(differs)  # the flown row and the rules' row
        if name == "A2":
            assert differs == [33, 34, 35]
    assert "period 33 (66 s): flew Fast (flew Fast, rules chose Right)" in page


def test_trajectories_mark_who_flagged_and_zoom(planet: tuple[RunResult, dict[str, Path]]) -> None:
    import matplotlib.image

    from rulec.report.trajectories import extent, flags

    result, paths = planet
    assert [(f.observer, f.target, f.periods) for f in flags(result)] == [
        ("A1", "A2", (33, 34)),
        ("A3", "A2", (33, 34)),
        ("A4", "A2", (33, 34)),
    ]
    assert matplotlib.image.imread(paths["trajectories"]).shape[:2] == (600, 1300)
    x0, x1, y0, y1 = extent(result)  # fitted to the paths, not to the goals at x = ±3000
    assert -1700 < x0 < -1400 and 1400 < x1 < 1700 and -900 < y0 < -620 and 640 < y1 < 900


def test_the_planet_report_is_self_contained(planet: tuple[RunResult, dict[str, Path]]) -> None:
    assert_self_contained(planet[1]["report"].read_text(encoding="utf-8"))


def test_the_scenario_warnings_are_in_the_report(tmp_path: Path) -> None:
    from rulec.sim.run import simulate
    from rulec.sim.scenario import load_scenario

    text = PLANET.read_text(encoding="utf-8").replace('ruleset = "../', f'ruleset = "{ROOT}/')
    text = text.replace("noise = 0.5", "noise = 2.0").replace("duration = 120.0", "duration = 4.0")
    path = tmp_path / "noisy.toml"
    path.write_text(text, encoding="utf-8")
    scenario, model = load_scenario(path)
    result = simulate(scenario, model)
    assert len(result.warnings) == 1 and "expect false alarms" in result.warnings[0]
    page = render_html(result, dict.fromkeys(("trajectories", "monitors", "consensus"), b""))
    warnings = page.split('<div class="warnings">')[1].split("</div>")[0]
    assert "noise 2 gives measured paths up to 17 (3σ at the start and at a sample)" in warnings
    assert f"{path}:" in warnings


def test_an_own_one_is_known_where_it_is_not_marked_exact() -> None:
    """A lower approximation is never a false 1: an own 1 counts as known (and supplies an
    agreed 1) whatever its exact flag; an own 0 counts only where exact."""
    from rulec.report.explain import explain, suppliers

    base = make_result()
    trace = base.monitors[("A1", "A2")]
    ones = np.zeros((PERIODS, 2), dtype=bool)
    ones[:, 0] = True  # sub-event R1 measured 1 in every period, R2 measured 0
    exact = np.zeros((PERIODS, 2), dtype=bool)  # nothing marked exact
    agreed = ones.copy()
    known = np.ones((PERIODS, 2), dtype=bool)
    traced = dataclasses.replace(
        trace, own=ones, own_exact=exact, agreed=agreed, known=known, forced=None, resolved=None
    )
    result = dataclasses.replace(base, region_names=("R1", "R2"), monitors={("A1", "A2"): traced})
    e, later = [e for e in explain(result, ACCURACY) if e.flagged]  # A1 flags A2 at 2 and 3
    (view,) = e.views[0]
    assert (e.periods, later.periods) == ((2,), (3,))
    assert view.own == (True, None) and view.agreed == (True, False)
    assert suppliers(e.views[0], 0) == ("A1",) and suppliers(e.views[0], 1) == ()


def test_message_faults_are_in_the_why_panels(tmp_path: Path) -> None:
    """With a `[faults]` table, a panel gives its period's bundle copies and who was down, as
    log.jsonl records them, and the round in which each observer decided the target."""
    from rulec.sim.run import simulate
    from rulec.sim.scenario import load_scenario

    text = PLANET.read_text(encoding="utf-8").replace('ruleset = "../', f'ruleset = "{ROOT}/')
    text = text.replace("duration = 120.0", "duration = 68.0").split("[expect]")[0]
    text += '[faults]\nloss = 0.3\nseed = 3\n\n[[faults.crash]]\nrobot = "A4"\nat = 60.0\n'
    text += "restart = 68.0\n"
    path = tmp_path / "faulty.toml"
    path.write_text(text, encoding="utf-8")
    scenario, model = load_scenario(path)
    result = simulate(scenario, model)
    page = render_html(result, dict.fromkeys(("trajectories", "monitors", "consensus"), b""))
    record = json.loads(log_text(result).splitlines()[33])
    assert record["period"] == 33
    faults = record["faults"]
    assert faults["down"] == ["A4"]  # type: ignore[index]
    rounds = ", ".join(
        f"{m['observer']} {m['decided_round']}"
        for m in record["monitors"]  # type: ignore[attr-defined]
        if m["target"] == "A2"
    )
    panel = _panel(page, "A2", 33)
    expected = (
        f"Message faults: {faults['sent']} bundle copies sent, {faults['lost']} lost, "  # type: ignore[index]
        f"{faults['delayed']} delivered late, {faults['late']} too late for the period; "  # type: ignore[index]
        f"down: A4. Round in which each observer decided A2: {rounds}."
    )
    assert unescape(expected) in unescape(panel)
    assert "<th>Message faults</th>" in page and "A4 in 4 periods from period 30 (60 s)" in page


def test_a_long_run_gives_a_bounded_page_whose_links_all_resolve() -> None:
    """Random verdicts over many periods: every flagged period is in the findings and has a
    panel to link to, but the page stays within a few megabytes."""
    from rulec.report import explain_html

    rng = np.random.default_rng(7)
    periods, names = 1500, tuple(f"R{i}" for i in range(8))
    choices = ("cooperative", "uncertain", "misbehaving", "unobserved")
    monitors = {}
    for o in names:
        for t in names:
            if o != t:
                verdicts = tuple(
                    str(v) for v in rng.choice(choices, periods, p=[0.6, 0.3, 0.05, 0.05])
                )
                cand = rng.random((periods, 2)) < 0.7
                monitors[(o, t)] = MonitorTrace(
                    o,
                    t,
                    verdicts,
                    cand,
                    np.where(cand, rng.random((periods, 2)) * 2 * ACCURACY, np.nan),
                    np.zeros(periods, dtype=bool),
                    np.full((periods, 2, 2, 2), np.nan),
                    np.zeros((periods, 2, 2)),
                )
    result = dataclasses.replace(
        make_result(),
        names=names,
        types=("uav",) * len(names),
        positions=np.zeros((periods + 1, len(names), 2)),
        modes=rng.integers(0, 2, (periods, len(names))),
        goals=(None,) * len(names),
        monitors=monitors,
        consensus=(),
        log=(),
        substeps=1,
    )
    page = render_html(result, dict.fromkeys(("trajectories", "monitors", "consensus"), b"x"), 1.0)
    assert len(page) < 12_000_000
    flagged = {
        (t, k)
        for (o, t), m in monitors.items()
        for k, v in enumerate(m.verdicts)
        if v == "misbehaving"
    }
    ids = set(re.findall(r'id="([^"]*)"', page))
    assert {f"why-{t}-{k}" for t, k in flagged} <= ids
    assert all(h[1:] in ids for h in re.findall(r'href="([^"]*)"', page))
    assert f"The first {explain_html.MAX_FLAGGED} of " in page
    assert "of 8 are shown, the flagged and misbehaving ones first" in page
