"""Colour for a terminal: severities of diagnostics, verdicts, passed and failed tests.

Colour is on when the stream is a terminal (and ``TERM`` is not ``dumb``), off when it is piped or
written to a file. ``NO_COLOR`` set to anything but the empty string turns it off; otherwise
``FORCE_COLOR`` set to anything but ``""``, ``0`` or ``false`` turns it on even when piped
(https://no-color.org, https://force-color.org; ``NO_COLOR`` wins when both are set, as in
CPython). Colouring only wraps words of an already laid out text in escape sequences, so that
columns stay aligned on the screen.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from typing import TextIO

RESET = "\x1b[0m"
CODES = {
    "error": "\x1b[1;31m",
    "warning": "\x1b[1;33m",
    "info": "\x1b[1;36m",
    "good": "\x1b[32m",
    "bad": "\x1b[1;31m",
    "doubt": "\x1b[33m",
    "dim": "\x1b[2m",
}


def colour_wanted(stream: TextIO, environ: Mapping[str, str] | None = None) -> bool:
    """Whether to colour what is written to ``stream``, by the conventions above."""
    env = os.environ if environ is None else environ
    if env.get("NO_COLOR", ""):
        return False
    if env.get("FORCE_COLOR", "").lower() not in ("", "0", "false"):
        return True
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):  # a closed or odd stream
        return False
    return tty and env.get("TERM", "") != "dumb"


def paint(text: str, kind: str) -> str:
    """``text`` in the colour of ``kind`` (a key of CODES)."""
    return f"{CODES[kind]}{text}{RESET}"


# One pattern per kind of output; each group that matches is painted in its colour.
_DIAGNOSTIC = re.compile(r"(?m)^(?:[^\n]*?: )?\b(?P<sev>error|warning|info)(?P<code>\[[^\]\n]*\]):")
_SUMMARY = re.compile(r"(?m): (?P<word>ok|FAILED): (?=\d+ error)")
_VERDICT = re.compile(
    r"(?<![\w@-])(?P<v>misbehaving|uncertain|cooperative|unobserved)(?P<at>@\d+)?(?![\w-])"
)
_OUTCOME = re.compile(
    r"(?m)(?P<good>: passed$|^expectations met$|\b0 failed$)"
    r"|(?P<bad>: expected .*$|^expectations NOT met:|\b[1-9]\d* failed$)"
    r"|(?P<none>^no expectations$)"
)
_VERDICT_KIND = {
    "misbehaving": "bad",
    "uncertain": "doubt",
    "cooperative": "good",
    "unobserved": "dim",
}


def diagnostics(text: str) -> str:
    """Rendered diagnostics and check summaries with their severities coloured."""

    def sev(m: re.Match[str]) -> str:
        start, end = m.start("sev") - m.start(), m.end("code") - m.start()
        whole = m.group(0)
        return whole[:start] + paint(whole[start:end], m.group("sev")) + whole[end:]

    def word(m: re.Match[str]) -> str:
        w = m.group("word")
        return f": {paint(w, 'good' if w == 'ok' else 'bad')}: "

    return _SUMMARY.sub(word, _DIAGNOSTIC.sub(sev, text))


def verdicts(text: str) -> str:
    """A verdict table, test outcomes and expectations with verdicts and outcomes coloured."""

    def verdict(m: re.Match[str]) -> str:
        return paint(m.group(0), _VERDICT_KIND[m.group("v")])

    def outcome(m: re.Match[str]) -> str:
        kind = "good" if m.group("good") else "bad" if m.group("bad") else "doubt"
        return paint(m.group(0), kind)

    return _OUTCOME.sub(outcome, _VERDICT.sub(verdict, text))
