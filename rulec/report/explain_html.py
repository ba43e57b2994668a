"""The report's explanations in HTML: the findings, a mode timeline per robot and a "why" panel
per flagged or uncertain period (:mod:`rulec.report.explain`).

Plain HTML: ``<details>``/``<summary>`` fold the panels, ``title`` attributes give each cell of
a timeline its details on hover, links jump from a cell to its panel; no script. Every text from
the scenario or the ruleset is escaped.
"""

from __future__ import annotations

from collections.abc import Sequence
from html import escape

from rulec.report.explain import (
    FLAGGED,
    Explanation,
    View,
    explain,
    reason,
    span,
    suppliers,
    when,
)
from rulec.report.figures import VERDICT_COLOURS, mode_colour
from rulec.sim.result import REPUTATIONS, RunResult

CSS = """.findings li { margin: 0.3em 0; }
.timeline-wrap { overflow-x: auto; margin-bottom: 1.5em; }
table.timeline { border-collapse: separate; border-spacing: 1px; margin: 0; }
table.timeline th, table.timeline td { border: none; padding: 0; font-size: 0.75em; }
table.timeline th.row { text-align: right; padding-right: 0.5em; white-space: nowrap;
  background: none; font-weight: normal; }
table.timeline th.tick { text-align: left; background: none; font-weight: normal;
  border-left: 1px solid #999; padding-left: 2px; white-space: nowrap; color: #555; }
table.timeline td { width: var(--cell); min-width: var(--cell); height: 16px; }
table.timeline td a { display: block; width: 100%; height: 100%; text-decoration: none; }
table.timeline td.differs { outline: 2px solid #000; outline-offset: -2px; }
table.timeline tr.observer td { vertical-align: middle; }
.stripe { display: block; height: 4px; margin: 1px 2px; }
.swatch { display: inline-block; width: 1em; height: 1em; vertical-align: middle;
  margin: 0 0.2em 0 0.8em; border: 1px solid #888; }
details.why { border: 1px solid #ccc; margin: 0.4em 0; padding: 0.3em 0.8em; }
details.why[open] { padding-bottom: 0.8em; }
details.why.flagged { border-color: #c62828; border-width: 2px; }
details.why summary { cursor: pointer; font-weight: bold; }
details.why table td, details.why table th { font-size: 0.9em; }
td.bit-1 { background: #c8e6c9; }
td.bit-0 { background: #eeeeee; }
td.bit-unknown { background: #fff3cd; }
td.received { font-weight: bold; background: #d6e4ff; white-space: nowrap; }
td.left { text-align: left; }
.beyond { color: #c62828; font-weight: bold; }
.inside { color: #2e7d32; }
.note { color: #555; font-size: 0.9em; }"""

MAX_FLAGGED = 200
"""Explanations of flagged periods shown at most (the findings list every one)."""
MAX_PANELS = 200
"""Explanations of uncertain periods shown at most."""
MAX_CELLS = 50_000
"""Timeline cells drawn at most (about 150 bytes each): past it, the flagged and misbehaving
robots get a timeline first."""
BIT = {True: ("1", "bit-1"), False: ("0", "bit-0"), None: ("?", "bit-unknown")}


def anchor(target: str, first: int) -> str:
    """The id of the panel of a target's explanation starting at period ``first``."""
    return f"why-{_ident(target)}-{first}"


def findings(result: RunResult, explanations: Sequence[Explanation]) -> str:
    """→ a list of the flagged periods: who flagged which target when, consecutive periods with
    the same observers and truth in one item, each period linked to its panel."""
    flagged = [e for e in explanations if e.flagged]
    if not flagged:
        return "<p>No robot was flagged misbehaving in any period.</p>"
    runs: list[list[Explanation]] = []
    for e in flagged:
        last = runs[-1][-1] if runs else None
        if (
            last is not None
            and last.target == e.target
            and last.periods[0] + 1 == e.periods[0]
            and _story(last) == _story(e)
        ):
            runs[-1].append(e)
        else:
            runs.append([e])
    items = []
    for run in runs:
        e = run[0]
        periods = [r.periods[0] for r in run]
        truth = f"it flew {e.flew[0]} where the rules chose {e.rules_chose[0]}"
        if e.flew[0] == e.rules_chose[0]:
            truth = f"it flew {e.flew[0]}, as the rules chose (a false alarm)"
        head = (
            f'<a href="#{anchor(e.target, periods[0])}">{escape(e.target)} flagged misbehaving '
            f"in {escape(span(periods, result.period))}</a>"
        )
        each = ""
        if len(periods) > 1:
            links = ", ".join(f'<a href="#{anchor(e.target, k)}">{k}</a>' for k in periods)
            each = f' <span class="note">(each period: {links})</span>'
        items.append(f"<li>{head} by {escape(_names(e.flagged_by))}; {escape(truth)}.{each}</li>")
    return '<ul class="findings">\n' + "\n".join(items) + "\n</ul>"


def _story(e: Explanation) -> tuple[object, ...]:
    return (e.flagged_by, e.flew[0], e.rules_chose[0])


def timelines(result: RunResult, explanations: Sequence[Explanation]) -> str:
    """→ per robot, the mode it flew against the mode the rules chose, then each observer's
    candidates (stripes in the modes' colours) on its verdict (the cell's colour), per period."""
    links = {(e.target, k): anchor(e.target, e.periods[0]) for e in explanations for k in e.periods}
    parts = [_legend(result)]
    shown = _timeline_robots(result, explanations)
    if len(shown) < len(result.names):
        parts.append(
            f'<p class="note">The run is too long for a timeline of every robot: {len(shown)} '
            f"of {len(result.names)} are shown, the flagged and misbehaving ones first.</p>"
        )
    for i, target in enumerate(result.names):
        if target not in shown:
            continue
        rows = [_ticks(result, _tick(_cell(result.periods)))]
        rows.append(_mode_row(result, i, "flew", result.modes))
        if result.rules_modes is not None:
            rows.append(_mode_row(result, i, "rules chose", result.rules_modes))
        for obs in result.names:
            if (obs, target) in result.monitors:
                rows.append(_observer_row(result, obs, target, links))
        style = f"--cell: {_cell(result.periods)}px"
        table = f'<table class="timeline" style="{style}">\n' + "\n".join(rows) + "\n</table>"
        parts.append(f'<h3>{escape(target)}</h3>\n<div class="timeline-wrap">{table}</div>')
    return "\n".join(parts)


def why_panels(result: RunResult, explanations: Sequence[Explanation]) -> str:
    """→ one folded panel per explanation, by target; the first of consecutive flagged periods
    open. The first MAX_FLAGGED flagged and MAX_PANELS uncertain explanations."""
    if not explanations:
        return "<p>No period was flagged or left uncertain.</p>"
    parts = [
        '<p class="note">Sub-events: 1 held, 0 did not, ? unknown. <i>own</i> is what each '
        "observer's own measurements decided (its lower approximation); <i>agreed</i> is the "
        "result of the consensus; <i>supplied by</i> names the observers whose own knowledge "
        "had the agreed value; ? → 1 is a value an observer lacked and received through the "
        "consensus. "
        "<i>true</i> is the simulation's truth, which no observer sees.</p>"
    ]
    flagged_ones = [e for e in explanations if e.flagged]
    uncertain = [e for e in explanations if not e.flagged]
    kept = {id(e) for e in flagged_ones[:MAX_FLAGGED]} | {id(e) for e in uncertain[:MAX_PANELS]}
    for what, found, most in (
        ("flagged", flagged_ones, MAX_FLAGGED),
        ("uncertain", uncertain, MAX_PANELS),
    ):
        if len(found) > most:
            parts.append(
                f'<p class="note">The first {most} of {len(found)} explanations of {what} '
                "periods are given in full; the others only by their heading.</p>"
            )
    flagged = {(e.target, e.periods[0]) for e in explanations if e.flagged}
    for target in result.names:
        mine = [e for e in explanations if e.target == target]
        if mine:
            parts.append(f"<h3>{escape(target)}</h3>")
            for e in mine:
                first = e.flagged and (target, e.periods[0] - 1) not in flagged
                parts.append(_panel(result, e, opened=first, full=id(e) in kept))
    return "\n".join(parts)


def render_explanations(result: RunResult, accuracy: float | None) -> tuple[str, str, str]:
    """Run, the ruleset's accuracy (where the run has none per agent) → the HTML of (findings,
    timelines, why panels)."""
    explanations = explain(result, accuracy)
    return (
        findings(result, explanations),
        timelines(result, explanations),
        why_panels(result, explanations),
    )


# --- timelines ---------------------------------------------------------------------------------

WIDTH = 1100
"""Pixels a timeline's periods take at most, before the cells reach their smallest size."""


def _cell(periods: int) -> int:
    """Periods → the width of a timeline's cell in pixels (from 6 to 16)."""
    return max(6, min(16, WIDTH // max(periods, 1)))


def _tick(cell: int) -> int:
    """A cell's width → the periods between labels on the timeline (a label is ~70 px)."""
    return next(t for t in (5, 10, 20, 50, 100, 200, 500, 1000, 10_000) if t * (cell + 1) >= 70)


def _timeline_robots(result: RunResult, explanations: Sequence[Explanation]) -> list[str]:
    """The robots that get a timeline: all, if their cells are at most MAX_CELLS; else the
    flagged and misbehaving ones first, then the others, while the cells stay within it."""
    flagged = {e.target for e in explanations if e.flagged} | set(result.misbehaving)
    order = sorted(result.names, key=lambda n: (n not in flagged, result.names.index(n)))
    shown: list[str] = []
    cells = 0
    for name in order:
        rows = 3 + sum(1 for o in result.names if (o, name) in result.monitors)
        if shown and cells + rows * result.periods > MAX_CELLS:
            break
        shown.append(name)
        cells += rows * result.periods
    return [n for n in result.names if n in shown]


def _legend(result: RunResult) -> str:
    modes = "".join(
        f'<span class="swatch" style="background:{mode_colour(m)}"></span>{escape(name)}'
        for m, name in enumerate(result.mode_names)
    )
    verdicts = "".join(
        f'<span class="swatch" style="background:{VERDICT_COLOURS[r]}"></span>{r}'
        for r in REPUTATIONS
    )
    return (
        f'<p class="note">Modes:{modes}<br>Observer rows, the verdict:{verdicts}; the stripes '
        "in a cell are the observer's candidate modes. A framed cell is a period in which the "
        "robot did not fly the mode the rules chose. Hover a cell for its details; a flagged or "
        "uncertain cell links to its explanation.</p>"
    )


def _ticks(result: RunResult, tick: int) -> str:
    cells = []
    for k in range(0, result.periods, tick):
        width = min(tick, result.periods - k)
        label = f"{k} · {k * result.period:g} s" if width == tick else ""
        cells.append(f'<th class="tick" colspan="{width}">{escape(label)}</th>')
    return '<tr><th class="row">period · time</th>' + "".join(cells) + "</tr>"


def _mode_row(result: RunResult, i: int, label: str, modes: object) -> str:
    import numpy as np

    flew = np.asarray(result.modes)[:, i]
    chose = flew if result.rules_modes is None else np.asarray(result.rules_modes)[:, i]
    row = np.asarray(modes)[:, i]
    cells = []
    for k in range(result.periods):
        m = int(row[k])
        name = result.mode_names[m]
        differs = " differs" if flew[k] != chose[k] else ""
        title = f"{when(k, result.period)}: {label} {name}"
        if differs:
            title += f" (flew {result.mode_names[int(flew[k])]}, rules chose "
            title += f"{result.mode_names[int(chose[k])]})"
        cells.append(
            f'<td class="mode{differs}" style="background:{mode_colour(m)}" '
            f'title="{escape(title)}"></td>'
        )
    return f'<tr><th class="row">{escape(label)}</th>' + "".join(cells) + "</tr>"


def _observer_row(
    result: RunResult, observer: str, target: str, links: dict[tuple[str, int], str]
) -> str:
    trace = result.monitors[(observer, target)]
    cells = []
    for k, verdict in enumerate(trace.verdicts):
        modes = [m for m, c in enumerate(trace.candidates[k]) if c]
        stripes = "".join(
            f'<span class="stripe" style="background:{mode_colour(m)}"></span>' for m in modes
        )
        shown = ", ".join(f"{result.mode_names[m]} {trace.distances[k, m]:.2f} m" for m in modes)
        title = f"{when(k, result.period)}: {observer} sees {target} {verdict}"
        if verdict != "unobserved":
            title += f"; candidates {shown or 'none'}"
        content = stripes
        if verdict in (FLAGGED, "uncertain") and (target, k) in links:
            content = f'<a href="#{links[(target, k)]}">{stripes}</a>'
        alpha = "" if verdict == FLAGGED else "88"
        cells.append(
            f'<td style="background:{VERDICT_COLOURS[verdict]}{alpha}" title="{escape(title)}">'
            f"{content}</td>"
        )
    label = f"{observer} sees it"
    return f'<tr class="observer"><th class="row">{escape(label)}</th>' + "".join(cells) + "</tr>"


# --- why panels --------------------------------------------------------------------------------


def _panel(result: RunResult, e: Explanation, opened: bool, full: bool = True) -> str:
    """An explanation → its panel; with ``full`` False, only its heading and one line (a run
    with more explanations than are given in full)."""
    when_text = span(e.periods, result.period)
    if e.flagged:
        head = f"{when_text}: {e.target} flagged misbehaving by {_names(e.flagged_by)}"
    else:
        head = f"{when_text}: {e.target} uncertain to {_names(e.uncertain_to)}"
    css = "why flagged" if e.flagged else "why"
    is_open = " open" if opened else ""
    body = (
        [
            f"<p>{escape(_summary(result, e))}</p>",
            _truth(result, e),
            _faults(result, e),
            _subevents(result, e),
            _candidates(result, e),
        ]
        if full
        else ['<p class="note">Left out: the run has more such periods than are shown.</p>']
    )
    return (
        f'<details class="{css}" id="{anchor(e.target, e.periods[0])}"{is_open}>'
        f"<summary>{escape(head)}</summary>\n" + "\n".join(body) + "\n</details>"
    )


def _summary(result: RunResult, e: Explanation) -> str:
    """The explanation in one or two sentences."""
    views = [v for vs in e.views for v in vs]
    regions = result.region_names
    agreed = sorted(
        {regions[j] for v in views for j, a in enumerate(v.agreed) if a},
        key=regions.index,
    )
    supplied = [
        f"{regions[j]}, from {_names(suppliers(e.views[0], j))}"
        for j in range(len(regions))
        if regions[j] in agreed
    ]
    held = f"the agreed sub-events ({'; '.join(supplied) or 'none held'})"
    if e.flagged:
        bad = [v for v in views if v.verdict == FLAGGED]
        cands = _union(v.candidates for v in bad)
        dists = [d for v in bad for d in v.distances]
        if not dists:
            return f"For {_names(e.flagged_by)}, {held} left no mode possible."
        far = f"{min(dists):.2f}–{max(dists):.2f} m" if len(dists) > 1 else f"{dists[0]:.2f} m"
        only = "the only candidate" if len(cands) == 1 else "the candidates"
        s = (
            f"For {_names(e.flagged_by)}, {held} make {_names(cands)} {only}; "
            f"{e.target}'s measured path is {far} from the prediction, beyond the accuracy "
            f"{e.accuracy:g} m."
        )
        decided = [v.observer for v in bad if v.alone != FLAGGED]
        if decided:
            s += (
                f" {_names(decided)} flagged it only through the consensus: on "
                f"{'its' if len(decided) == 1 else 'their'} own measurements the verdict was "
                f"{_names(sorted({v.alone for v in bad if v.alone != FLAGGED}))}."
            )
        return s
    unsure = [v for v in views if v.verdict == "uncertain"]
    unknown = sorted(
        {regions[j] for v in unsure for j, a in enumerate(v.agreed) if a is None},
        key=regions.index,
    )
    forced_unresolved = any(m in v.forced for v in unsure for m in v.unresolved)
    if forced_unresolved:
        return (
            f"A candidate of {e.target} is within the accuracy {e.accuracy:g} m only through "
            "the unresolved uncertainty box of the measurement: neither cooperative nor "
            "misbehaving."
        )
    cause = f"{', '.join(unknown)} unknown" if unknown else "the own-state conditions unknown"
    close = _names(_union(v.within(e.accuracy) for v in unsure))
    return (
        f"With {cause}, the rules' choice is open: {close} within the accuracy "
        f"{e.accuracy:g} m, none forced, so {e.target} is neither cooperative nor misbehaving."
    )


def _truth(result: RunResult, e: Explanation) -> str:
    flew, chose = _values(e.flew), _values(e.rules_chose)
    if flew == chose:
        text = f"Truth: {e.target} flew {flew}, as the rules chose."
        return f'<p class="note">{escape(text)}</p>'
    return (
        f'<p class="note">Truth: {escape(e.target)} flew <b>{escape(flew)}</b>; the rules chose '
        f"<b>{escape(chose)}</b>.</p>"
    )


def _faults(result: RunResult, e: Explanation) -> str:
    """The message faults of the explanation's periods (a scenario's `[faults]`), if any: the
    bundle copies sent, lost, delivered late and too late, the robots down, and the round of the
    consensus in which each observer decided the target (0: before any exchange)."""
    if result.faults is None:
        return ""
    records = [f for f in result.faults if f.period in e.periods]
    if not records:
        return ""
    count = {
        k: sum(f.counts.get(k, 0) for f in records) for k in ("sent", "lost", "delayed", "late")
    }
    down = sorted({n for f in records for n in f.down}, key=result.names.index)
    target = result.names.index(e.target)
    rounds: dict[str, set[int]] = {}
    for f in records:
        for o, t, r in zip(f.observer, f.target, f.decided, strict=True):
            if int(t) == target:
                rounds.setdefault(result.names[int(o)], set()).add(int(r))
    decided = ", ".join(
        f"{o} {'/'.join(str(r) for r in sorted(rs))}"
        for o, rs in sorted(rounds.items(), key=lambda i: result.names.index(i[0]))
    )
    text = (
        f"Message faults: {count['sent']} bundle copies sent, {count['lost']} lost, "
        f"{count['delayed']} delivered late, {count['late']} too late for the period; "
        f"down: {', '.join(down) or 'none'}. Round in which each observer decided "
        f"{e.target}: {decided or 'none'}."
    )
    return f'<p class="note faults">{escape(text)}</p>'


def _subevents(result: RunResult, e: Explanation) -> str:
    regions = result.region_names
    if not regions:
        return ""
    views = e.views[0]
    agreed_sets = {v.agreed for v in views}
    head = ["Sub-event"]
    if e.truth[0]:
        head.append("true")
    head += [f"own: {v.observer}" for v in views]
    head += ["agreed"] if len(agreed_sets) == 1 else [f"agreed: {v.observer}" for v in views]
    head.append("supplied by")
    rows = []
    for j, region in enumerate(regions):
        cells = [f"<th>{escape(region)}</th>"]
        if e.truth[0]:
            values = sorted({t[j] for t in e.truth})
            text = "/".join("1" if b else "0" for b in values)
            cells.append(
                f'<td class="bit-{int(values[0])}">{text}</td>'
                if len(values) == 1
                else f"<td>{text}</td>"
            )
        for v in views:
            cells.append(_bit(v.own[j], v.agreed[j] if v.own[j] is None else None))
        shown = [views[0]] if len(agreed_sets) == 1 else list(views)
        cells += [_bit(v.agreed[j]) for v in shown]
        by = suppliers(views, j)
        cells.append(f'<td class="left">{escape(", ".join(by)) if by else "—"}</td>')
        rows.append("<tr>" + "".join(cells) + "</tr>")
    header = "<tr>" + "".join(f"<th>{escape(h)}</th>" for h in head) + "</tr>"
    when_text = (
        "at the start of each period" if len(e.periods) > 1 else "at the start of the period"
    )
    return (
        f"<h4>Sub-events of {escape(e.target)} {when_text}</h4>\n"
        f'<table class="subevents">{header}\n' + "\n".join(rows) + "</table>"
    )


def _candidates(result: RunResult, e: Explanation) -> str:
    head = [
        "Observer",
        "Verdict",
        "Own measurements alone",
        "Candidates (forced *)",
        "Distance against accuracy",
        "Why",
    ]
    rows = []
    for i, v in enumerate(e.views[0]):
        per_period = [vs[i] for vs in e.views]
        dist = []
        for m, mode in enumerate(v.candidates):
            ds = [p.distances[m] for p in per_period]
            lo, hi = min(ds), max(ds)
            inside = sum(d <= e.accuracy for d in ds)
            if lo == hi:
                sign = "≤" if hi <= e.accuracy else ">"
                text = f"{mode} {lo:.2f} m {sign} {e.accuracy:g} m"
            else:
                text = f"{mode} {lo:.2f}–{hi:.2f} m"
                if 0 < inside < len(ds):
                    text += f", ≤ {e.accuracy:g} m in {inside} of {len(ds)} periods"
                else:
                    text += f" {'≤' if inside else '>'} {e.accuracy:g} m"
            css = "inside" if inside == len(ds) else ("beyond" if inside == 0 else "")
            dist.append(f'<span class="{css}">{escape(text)}</span>')
        cands = ", ".join(escape(m) + ("*" if m in v.forced else "") for m in v.candidates)
        why = (
            reason(v, e.accuracy, result.region_names)
            if len(per_period) == 1
            else _group_reason(v, e, result)
        )
        if v.alone != v.verdict:
            why += f"; the consensus decided it (alone: {v.alone})"
        rows.append(
            [
                f"<th>{escape(v.observer)}</th>",
                f'<td class="rep-{escape(v.verdict)}">{escape(v.verdict)}</td>',
                f'<td class="rep-{escape(v.alone)}">{escape(v.alone)}</td>',
                f"<td>{cands or '—'}</td>",
                f'<td class="left">{"<br>".join(dist) or "—"}</td>',
                f'<td class="left">{escape(why)}</td>',
            ]
        )
    header = "<tr>" + "".join(f"<th>{escape(h)}</th>" for h in head) + "</tr>"
    body = "\n".join("<tr>" + "".join(r) + "</tr>" for r in rows)
    return f'<h4>Candidates and verdicts</h4>\n<table class="candidates">{header}\n{body}</table>'


def _group_reason(v: View, e: Explanation, result: RunResult) -> str:
    """The reason of an uncertain view over the periods of a group (its distances vary; its
    candidates, forced modes and knowledge do not)."""
    i = next(n for n, w in enumerate(e.views[0]) if w.observer == v.observer)
    views = [vs[i] for vs in e.views]
    if any(w.verdict != "uncertain" for w in views):
        return "; ".join(sorted({reason(w, e.accuracy, result.region_names) for w in views}))
    unknown = [r for r, a in zip(result.region_names, v.agreed, strict=True) if a is None]
    open_ = f": {', '.join(unknown)} unknown" if unknown else ""
    if any(m in v.forced for m in v.unresolved):
        return "a forced candidate is within accuracy only through the unresolved uncertainty box"
    return f"in every period a candidate within {e.accuracy:g} m, none forced{open_}"


def _bit(value: bool | None, received: bool | None = None) -> str:
    """A sub-event's value → its cell; with the agreed value an observer received in place of
    its own unknown, as '? → 1'."""
    text, css = BIT[value]
    if received is not None:
        text = f"? → {BIT[received][0]}"
        css = "received"
    return f'<td class="{css}">{text}</td>'


def _names(names: Sequence[str]) -> str:
    """['A1', 'A3', 'A4'] → 'A1, A3 and A4'."""
    names = list(names)
    if len(names) <= 1:
        return "".join(names) or "none"
    return ", ".join(names[:-1]) + " and " + names[-1]


def _union(groups: object) -> list[str]:
    out: list[str] = []
    for g in groups:  # type: ignore[attr-defined]
        for m in g:
            if m not in out:
                out.append(m)
    return out


def _values(values: Sequence[str]) -> str:
    """Per-period values → the value, or the values in order of first appearance."""
    return " / ".join(_union([values]))


def _ident(name: str) -> str:
    """A name → a fragment identifier safe in an id and a URL (other characters as -xx-)."""
    return "".join(c if c.isalnum() or c in "_-" else f".{ord(c):x}." for c in name)
