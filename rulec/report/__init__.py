"""Report: a simulated run (:class:`~rulec.sim.result.RunResult`) → its files in an output folder.

:func:`write_report` writes verdicts.json (LANGUAGE.md §7), log.jsonl, trajectories.png (the
paper's Fig. 11), monitors.png (Fig. 12), consensus.png and report.html, a self-contained page
with all of them that explains every verdict (docs/REPORT.md), and marks the folder as rulec's
(:data:`~rulec.report.folders.MARKER`); it writes into no other non-empty folder. One run always
gives byte-identical files. Importing this package does not import matplotlib; plotting does.
"""

from __future__ import annotations

from pathlib import Path

from rulec.report.consensus import plot_consensus
from rulec.report.folders import check_folder, claim
from rulec.report.html import render_html
from rulec.report.json_outputs import log_text, verdicts_text
from rulec.report.monitors import plot_monitors
from rulec.report.trajectories import plot_trajectories
from rulec.sim.result import RunResult

__all__ = ["FILES", "write_report"]

FILES = {
    "verdicts": "verdicts.json",
    "log": "log.jsonl",
    "trajectories": "trajectories.png",
    "monitors": "monitors.png",
    "consensus": "consensus.png",
    "report": "report.html",
}
"""What write_report writes: kind → file name in the output folder."""


def write_report(
    result: RunResult, out_dir: Path, accuracy: float | None = None
) -> dict[str, Path]:
    """Run, output folder (created if missing), the ruleset's accuracy (drawn only if given) →
    the path of every file written, by kind as in :data:`FILES`.

    Everything is computed before the first file is written: a value of the log that cannot be
    JSON (TypeError) leaves the folder untouched, and so does a folder that rulec did not write
    (:class:`~rulec.report.folders.OutputError`, see :func:`~rulec.report.folders.check_folder`).
    """
    check_folder(out_dir)
    texts = {"verdicts": verdicts_text(result), "log": log_text(result)}
    images = {
        "trajectories": plot_trajectories(result),
        "monitors": plot_monitors(result, accuracy),
        "consensus": plot_consensus(result),
    }
    texts["report"] = render_html(result, images, accuracy)
    contents = {**{kind: text.encode("utf-8") for kind, text in texts.items()}, **images}
    claim(out_dir, "simulate")
    paths = {kind: out_dir / FILES[kind] for kind in FILES}
    for kind, path in paths.items():
        path.write_bytes(contents[kind])
    return paths
