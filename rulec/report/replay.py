"""Replay report: a :class:`~rulec.replay.ReplayResult` → verdicts.json, log.jsonl, map.png and
report.html in an output folder, and the text summary ``rulec replay`` prints (docs/REPLAY.md,
"Outputs"). Everything is computed before the first file is written.
"""

from __future__ import annotations

from datetime import UTC, datetime
from html import escape
from pathlib import Path, PurePath
from typing import TYPE_CHECKING, Any

import numpy as np

from rulec.report.folders import check_folder, claim
from rulec.report.html import CSS, PAGE, _figure, _section, _table
from rulec.report.json_outputs import _dumps
from rulec.report.track_map import flagged_vehicles, origin_text, plot_map
from rulec.runtime.verify import VERDICTS

FILES = {
    "verdicts": "verdicts.json",
    "log": "log.jsonl",
    "map": "map.png",
    "report": "report.html",
}
"""What write_replay writes: kind → file name in the output folder."""
SHOWN = 20
"""Vehicles named one by one in the text summary."""
MAX_PAIRS = 500
"""Pairs listed in report.html."""

if TYPE_CHECKING:
    from rulec.replay import ReplayResult


def write_replay(result: ReplayResult, out: Path) -> dict[str, Path]:
    """Replay, output folder → the path of every file written, by kind as in :data:`FILES`."""
    check_folder(out)
    png = plot_map(result)
    contents = {
        "verdicts": (_dumps(verdicts_json(result), indent=2) + "\n").encode("utf-8"),
        "log": "".join(_dumps(r) + "\n" for r in result.log).encode("utf-8"),
        "map": png,
        "report": render_page(result, png).encode("utf-8"),
    }
    claim(out, "replay")
    paths = {kind: out / name for kind, name in FILES.items()}
    for kind, path in paths.items():
        path.write_bytes(contents[kind])
    return paths


def when(t: float) -> str:
    """Seconds since the epoch → ISO 8601 UTC text."""
    return datetime.fromtimestamp(t, UTC).isoformat().replace("+00:00", "Z")


def verdicts_json(result: ReplayResult) -> dict[str, Any]:
    """The replay's verdicts.json: the input, the grid, what was dropped, and per vehicle and
    per (observer, target) pair the periods judged each way."""
    g, tr = result.grid, result.loaded.tracks
    frame = tr.frame
    return {
        "ruleset": result.ruleset,
        "files": list(result.files),
        "formats": [layout.name for layout in result.loaded.layouts],
        "origin": None if frame.lat0 is None else {"lat": frame.lat0, "lon": frame.lon0},
        "period": g.period,
        "substeps": g.substeps,
        "start": g.start,
        "start_utc": when(g.start),
        "periods": g.count,
        "max_gap": result.loaded.max_gap,
        "sigma": result.options.sigma,
        "observers": result.observers,
        "comm_range": result.comm_range,
        "states": dict(zip(result.states.states, result.states.quantities, strict=True)),
        "dropped": dict(
            sorted((+result.loaded.read.dropped + +result.loaded.segments.dropped).items())
        ),
        "unavailable": dict(sorted((+result.loaded.read.unavailable).items())),
        "not_measured": dict(sorted((+result.skipped).items())),
        "vehicles": {name: _vehicle(result, i) for i, name in enumerate(result.names)},
        "pairs": [
            {"observer": o, "target": t, **dict(zip(VERDICTS, c, strict=True))}
            for (o, t), c in result.pairs.items()
        ],
    }


def _vehicle(result: ReplayResult, i: int) -> dict[str, Any]:
    row = result.verdict[i]
    bad = np.flatnonzero(row == 2)
    return {
        "type": result.types[result.names[i]],
        "measured": int(np.count_nonzero(result.measured[i])),
        **dict(zip(VERDICTS, result.counts(i), strict=True)),
        "misbehaving_periods": bad.tolist(),
        "first_misbehaving_utc": when(result.grid.start + int(bad[0]) * result.grid.period)
        if len(bad)
        else None,
    }


def summary(result: ReplayResult) -> str:
    """The text ``rulec replay`` prints: input, grid, what was dropped, verdicts per vehicle."""
    g = result.grid
    judged = [result.counts(i) for i in range(len(result.names))]
    total = np.sum(judged, axis=0) if judged else np.zeros(3, dtype=int)
    dropped = +result.loaded.read.dropped + +result.loaded.segments.dropped
    lines = [
        f"{result.ruleset}: replayed {len(result.files)} file(s), "
        f"{len(result.loaded.fixes)} fixes, {len(result.names)} vehicles, {g.count} periods "
        f"of {g.period:g} s from {when(g.start)}",
        f"  frame: {origin_text(result)}; observers: "
        + (f"the station {result.observers!r}" if result.observers != "vehicles"
           else f"each vehicle, links within {result.comm_range:g} m"),
        "  dropped: " + (", ".join(f"{n} {r}" for r, n in sorted(dropped.items())) or "nothing"),
        f"  vehicle-periods judged: {total[0]} cooperative, {total[1]} uncertain, "
        f"{total[2]} misbehaving",
    ]  # fmt: skip
    if +result.skipped:
        lines.append(
            "  not measured: " + ", ".join(f"{n} {r}" for r, n in sorted(result.skipped.items()))
        )
    bad = flagged_vehicles(result)
    for v in bad[:SHOWN]:
        first = int(np.flatnonzero(result.verdict[v] == 2)[0])
        lines.append(
            f"  misbehaving: {result.names[v]}: {judged[v][2]} of {sum(judged[v])} periods judged, "
            f"first at {when(g.start + first * g.period)} (period {first})"
        )
    if len(bad) > SHOWN:
        lines.append(f"  ... and {len(bad) - SHOWN} more vehicles misbehaving (see verdicts.json)")
    if not bad:
        lines.append("  no vehicle was judged misbehaving")
    return "\n".join(lines)


def render_page(result: ReplayResult, png: bytes) -> str:
    """Replay and its map → report.html, one self-contained page."""
    title = f"rulec replay: {PurePath(result.ruleset).name}"
    body = "\n".join(
        [
            f"<h1>{escape(title)}</h1>",
            _section("Input", f"<pre>{escape(summary(result))}</pre>"),
            _section("Map", _figure(png, "Map of the tracks", _caption(result))),
            _section("Vehicles", _vehicles_table(result)),
            _section("Pairs", _pairs_table(result)),
        ]
    )
    return PAGE.substitute(title=escape(title), css=CSS, body=body)


def _caption(result: ReplayResult) -> str:
    return (
        f"Tracks projected to a local frame ({origin_text(result)}, azimuthal equidistant), in "
        "km; crosses: periods judged misbehaving, dots: uncertain, at the vehicle's position at "
        "the period's start."
    )


def _vehicles_table(result: ReplayResult) -> str:
    rows = []
    order = flagged_vehicles(result)
    order += [i for i in range(len(result.names)) if i not in set(order)]
    for i in order:
        c = result.counts(i)
        rows.append([escape(result.names[i]), escape(result.types[result.names[i]]),
                     str(int(np.count_nonzero(result.measured[i]))), *map(str, c)])  # fmt: skip
    head = ["vehicle", "type", "periods measured", *(f"periods {v}" for v in VERDICTS)]
    return _table(head, rows, "vehicles")


def _pairs_table(result: ReplayResult) -> str:
    """The pairs, those with the most misbehaving periods first (the first MAX_PAIRS of them)."""
    pairs = sorted(result.pairs.items(), key=lambda p: (-p[1][2], -p[1][1], p[0]))
    rows = [[escape(o), escape(t), *map(str, c)] for (o, t), c in pairs[:MAX_PAIRS]]
    more = len(pairs) - MAX_PAIRS
    note = (
        f"<p>... and {more} more pairs (all of them are in verdicts.json).</p>" if more > 0 else ""
    )
    return _table(["observer", "target", *(f"periods {v}" for v in VERDICTS)], rows, "pairs") + note
