"""Output folders: a path → whether rulec may write a report or a campaign there, checked before
any work.

rulec writes only into a folder that is new, empty, or marked as its own by the file
:data:`MARKER`, which it puts in every folder it fills; it refuses any other folder, so that it
never overwrites files it did not write.
"""

from __future__ import annotations

import os
from pathlib import Path

MARKER = ".rulec-output"
"""The file that marks a folder rulec wrote (``rulec simulate``, ``rulec campaign``)."""


class OutputError(Exception):
    """An output folder rulec must not write into; the message says why."""


def check_folder(out: Path) -> None:
    """A path → nothing if rulec may write into it (creating it if missing), else OutputError.

    Refused: a path that is a file; a folder that holds anything and no :data:`MARKER`; a path
    below a file; a folder, or the nearest existing one above a new path, that is not writable.
    """
    if out.exists() and not out.is_dir():
        raise OutputError("exists and is not a folder")
    if out.is_dir():
        if not (out / MARKER).is_file() and any(out.iterdir()):
            raise OutputError(
                f"holds files that rulec did not write (no {MARKER}); choose an empty or new folder"
            )
        existing = out
    else:
        existing = next((p for p in out.absolute().parents if p.exists()), Path("/"))
        if not existing.is_dir():
            raise OutputError(f"cannot be created: {existing} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"cannot be written: {existing} is not writable")


def claim(out: Path, command: str) -> None:
    """Create ``out`` if missing and mark it as written by ``rulec COMMAND``."""
    out.mkdir(parents=True, exist_ok=True)
    marker = out / MARKER
    if not marker.is_file():
        marker.write_text(
            f"Written by `rulec {command}`; rulec may replace the files of this folder.\n",
            encoding="utf-8",
        )
