"""HTML report: a run, its plots as PNG bytes and the accuracy → one self-contained page.

The page needs nothing else: images are base64 data URIs, the CSS is inline, there is no script
and no link out of the page (only to its own panels). Every text that comes from the scenario or
the ruleset is escaped with html.escape. It opens with the findings (who flagged whom, when),
then the verdicts, a mode timeline per robot, the "why" panels of the flagged and uncertain
periods (:mod:`rulec.report.explain_html`), the figures, and the agents.
"""

from __future__ import annotations

import base64
from collections.abc import Iterable, Mapping
from html import escape
from pathlib import PurePath
from string import Template

from rulec.report import explain_html
from rulec.report.consensus import ConsensusSummary, summarise_consensus
from rulec.report.explain import when
from rulec.report.figures import VERDICT_COLOURS
from rulec.report.monitors import select_monitors
from rulec.sim.result import REPUTATIONS, RunResult

PAGE = Template("""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>$title</title>
<style>
$css
</style>
</head>
<body>
$body
</body>
</html>
""")

CSS = """body { font-family: sans-serif; margin: 2em auto; max-width: 1400px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
th, td { border: 1px solid #bbb; padding: 0.3em 0.7em; text-align: center; }
th { background: #f0f0f0; }
td.self { color: #888; }
.first { display: block; font-size: 0.8em; }
.description { white-space: pre-wrap; }
.legend span { display: inline-block; padding: 0.2em 0.6em; margin-right: 0.4em; }
figure { margin: 1em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
.warnings { background: #fff3cd; border: 1px solid #e0b000; padding: 0.3em 1em; margin: 1em 0; }"""


def render_html(
    result: RunResult, images: Mapping[str, bytes], accuracy: float | None = None
) -> str:
    """Run, PNGs by name ("trajectories", "monitors", "consensus"), accuracy → the page's text."""
    found, timelines, why = explain_html.render_explanations(result, accuracy)
    sections = [
        _overview(result, accuracy),
        _section("Findings", found),
        _verdict_matrix(result),
        _liars(result),
        _section("Mode timelines", timelines),
        _section("Why: the flagged and uncertain periods", why),
        _trajectories(images["trajectories"]),
        _monitors(result, images["monitors"]),
        _consensus(result, images["consensus"]),
        _agents(result),
    ]
    title = f"rulec report: {PurePath(result.scenario_file).name}"
    body = "\n".join([f"<h1>{escape(title)}</h1>", *sections])
    return PAGE.substitute(title=escape(title), css=_css(), body=body)


def _css() -> str:
    """→ the page's style sheet, with one class per reputation in its colour."""
    rules = [f".rep-{r} {{ background: {VERDICT_COLOURS[r]}55; }}" for r in REPUTATIONS]
    return "\n".join([CSS, explain_html.CSS, *rules])


def _overview(result: RunResult, accuracy: float | None) -> str:
    """Run, accuracy → a table of the run's settings, then the scenario's description."""
    items = [
        ("Scenario", result.scenario_file),
        ("Ruleset", f"{result.ruleset_name} ({result.ruleset_file})"),
        ("Periods", f"{result.periods} × {result.period:g} s, {result.substeps} substeps"),
        ("Accuracy", "not given" if accuracy is None else f"{accuracy:g} m"),
        ("Misbehaving", ", ".join(n for n in result.names if n in result.misbehaving) or "none"),
    ]
    if result.faults is not None:
        items.append(("Message faults", _fault_totals(result)))
    rows = "".join(f"<tr><th>{escape(k)}</th><td>{escape(v)}</td></tr>" for k, v in items)
    description = f'<p class="description">{escape(result.description)}</p>'
    warnings = "".join(f"<li>{escape(w)}</li>" for w in result.warnings)
    warned = f'<div class="warnings"><b>Warnings</b><ul>{warnings}</ul></div>' if warnings else ""
    return (
        f'<table class="overview">{rows}</table>\n'
        + (description if result.description else "")
        + warned
    )


def _fault_totals(result: RunResult) -> str:
    """Run with a `[faults]` table → its bundle copies sent, lost, late, and who was down when."""
    faults = result.faults or ()
    total = {
        k: sum(f.counts.get(k, 0) for f in faults) for k in ("sent", "lost", "delayed", "late")
    }
    down = []
    for name in result.names:
        ks = [f.period for f in faults if name in f.down]
        if ks:
            down.append(f"{name} in {len(ks)} periods from {when(ks[0], result.period)}")
    return (
        f"{total['sent']} bundle copies sent, {total['lost']} lost, {total['delayed']} delivered "
        f"late, {total['late']} too late; down: {'; '.join(down) or 'none'}"
    )


def _liars(result: RunResult) -> str:
    """Run with a `[resilience]` or `[liars]` table → who lied when, what the consensus refused
    and the alarms raised (who about whom, from when); nothing otherwise."""
    records = result.resilience
    if records is None:
        return ""
    how = {"signed": "signed claims", "unsigned": "unsigned reports", "off": "plain eq. (8)"}
    last = records[-1] if records else None
    head = (
        f"<p>Consensus: {escape(how[last.claims] if last else how['off'])}, "
        f"f = {last.f if last else 0}.</p>"
    )
    liars = sorted({r for rec in records for r in rec.liars})
    rows = []
    for name in liars:
        ks = [rec.period for rec in records if name in rec.liars]
        rows.append([escape(name), escape(f"{len(ks)} from {when(ks[0], result.period)}")])
    parts = [head]
    if rows:
        lied = sum(rec.sent.get("lies", 0) for rec in records)
        withheld = sum(rec.sent.get("withheld", 0) for rec in records)
        parts.append(_table(["Liar", "Periods lying"], rows, "liars"))
        parts.append(f"<p>{lied} bundle copies replaced by lies, {withheld} withheld.</p>")
    else:
        parts.append("<p>No robot lied.</p>")
    refused: dict[str, int] = {}
    for rec in records:
        for c, n in rec.refused.items():
            refused[c] = refused.get(c, 0) + n
    if refused:
        listed = ", ".join(f"{escape(c)} {n}" for c, n in sorted(refused.items()))
        parts.append(f"<p>Refused or dropped by the consensus: {listed}.</p>")
    alarms: dict[tuple[str, str, str, tuple[str, ...]], list[int]] = {}
    for rec in records:
        for kind, robot, target, _, signers in rec.alarms:
            alarms.setdefault((robot, kind, target, signers), []).append(rec.period)
    if alarms:
        arows = [
            [escape(robot), escape(kind), escape(target), escape(", ".join(signers) or "—"),
             escape(when(ks[0], result.period)), str(len(ks))]
            for (robot, kind, target, signers), ks in sorted(alarms.items())
        ]  # fmt: skip
        parts.append(_table(["Raised by", "Alarm", "About", "Signers", "First", "Times"],
                            arows, "alarms"))  # fmt: skip
    else:
        parts.append("<p>No alarm was raised.</p>")
    return _section("Liars and alarms", "\n".join(parts))


def _agents(result: RunResult) -> str:
    """Run → a table of the agents: name, type, and whether it misbehaves."""
    rows = [
        [escape(name), escape(kind), _yes_no(name in result.misbehaving)]
        for name, kind in zip(result.names, result.types, strict=True)
    ]
    return _section("Agents", _table(["Agent", "Type", "Misbehaving"], rows, "agents"))


def _yes_no(misbehaving: bool) -> str:
    """Whether an agent misbehaves → the content of its cell in the agents table."""
    return '<span class="rep-misbehaving">yes</span>' if misbehaving else "no"


def _verdict_matrix(result: RunResult) -> str:
    """Run → the reputation held by each observer (row) of each target (column) at the end."""
    head = "".join(f"<th>{escape(n)}</th>" for n in result.names)
    lines = [f"<tr><th>observer \\ target</th>{head}</tr>"]
    for obs in result.names:
        cells = "".join(_verdict_cell(result, obs, t) for t in result.names)
        lines.append(f"<tr><th>{escape(obs)}</th>{cells}</tr>")
    legend = "".join(f'<span class="rep-{r}">{r}</span>' for r in REPUTATIONS)
    table = '<table id="verdict-matrix">\n' + "\n".join(lines) + "\n</table>"
    return _section("Verdicts", f'<p class="legend">{legend}</p>\n{table}')


def _verdict_cell(result: RunResult, observer: str, target: str) -> str:
    """Run, observer, target → the matrix cell: the reputation, and when it was first detected."""
    if observer == target:
        return '<td class="self">—</td>'
    reputation, first = result.reputation(observer, target)
    title = escape(f"{observer} watching {target}")
    detail = ""
    if first is not None:
        link = explain_html.anchor(target, first)
        detail = f'<a class="first" href="#{link}">from {escape(when(first, result.period))}</a>'

    rep = escape(reputation)
    return f'<td class="rep rep-{rep}" title="{title}">{rep}{detail}</td>'


def _consensus(result: RunResult, png: bytes) -> str:
    """Run, its consensus plot → per target, rounds used beside the diameter and optimal bound."""
    summaries = summarise_consensus(result)
    if not summaries:
        return _section("Consensus", "<p>No consensus rounds were recorded.</p>")
    head = [
        "Target",
        "Periods",
        "Rounds max",
        "Rounds mean",
        "Diameter max",
        "Diameter mean",
        "Optimal max",
        "Optimal mean",
    ]
    table = _table(head, [_consensus_row(s) for s in summaries], "consensus")
    caption = (
        "One panel per target: the rounds the consensus used in each period (bars) against "
        "the diameter of its observers' communication graph (Theorem 1's bound, dashed) and "
        "the optimal bound (dots)."
    )
    return _section("Consensus", table + "\n" + _figure(png, "Consensus rounds", caption))


def _consensus_row(s: ConsensusSummary) -> list[str]:
    """One target's summary → the cells of its row."""
    pairs = (s.rounds, s.diameter, s.optimal)
    numbers = [text for top, mean in pairs for text in (str(top), f"{mean:.2f}")]
    return [escape(s.target), str(s.periods), *numbers]


def _trajectories(png: bytes) -> str:
    """The trajectories plot → its section."""
    caption = (
        "True paths of the agents; misbehaving robots in red; goals and waypoints in black "
        "(arrows at the edge point to those outside the view). A marker per observer, stacked "
        "above the target, shows where the target was when that observer first flagged it; "
        "the flagged stretch of path is overdrawn in grey. The zoom shows the first flagged "
        "stretch with the paths the flagging observer predicted for the modes it allowed."
    )
    return _section("Trajectories", _figure(png, "Trajectories", caption))


def _monitors(result: RunResult, png: bytes) -> str:
    """Run, the monitors plot → its section, saying which monitors it shows."""
    shown = select_monitors(result)
    which = (
        "The monitors watching a misbehaving robot"
        if any(t.target in result.misbehaving for t in shown)
        else f"The {len(shown)} most observed monitors (none watches a misbehaving robot)"
    )
    caption = (
        f"{which}. Above: the measured path of the target against the predicted path of every "
        "candidate mode, over the first flagged periods (else the worst fitting one) and one "
        "period either side. Below, over time: the distance of each candidate (dots in the "
        "modes' colours) and of the best one (line) against the accuracy, on the verdicts."
    )
    return _section("Monitors", _figure(png, "Monitors", caption))


def _table(head: Iterable[str], rows: Iterable[list[str]], css_id: str) -> str:
    """Header texts, rows of already escaped cells, an id → an HTML table."""
    lines = ["<tr>" + "".join(f"<th>{escape(h)}</th>" for h in head) + "</tr>"]
    lines += ["<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows]
    return f'<table id="{css_id}">\n' + "\n".join(lines) + "\n</table>"


def _figure(png: bytes, alt: str, caption: str) -> str:
    """PNG bytes, alternative text, caption → a figure with the image as a data URI."""
    data = base64.b64encode(png).decode("ascii")
    return (
        f'<figure><img alt="{escape(alt)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{escape(caption)}</figcaption></figure>"
    )


def _section(heading: str, content: str) -> str:
    """Heading, content → a section of the page."""
    return f"<section>\n<h2>{escape(heading)}</h2>\n{content}\n</section>"
