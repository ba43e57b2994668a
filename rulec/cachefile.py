"""A file of rulec's on-disk caches (the parser tables, the check's monitor package), written whole
or not at all.

The bytes go to a temporary file beside the target, which then takes its name: a reader sees the
old file or the new one, never a part of one, and two processes writing at once leave one of
theirs. A cache that cannot be written (a read-only or full disk) is left as it is: the caller
computes the value again next time, so no error is raised.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["store"]


def store(path: Path, data: bytes, prefix: str) -> bool:
    """``data`` → ``path`` atomically (the temporary file's name starts with ``prefix``); whether it
    was written."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=prefix, dir=path.parent)
    except OSError:
        return False
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError:
        Path(tmp).unlink(missing_ok=True)
        return False
    return True
