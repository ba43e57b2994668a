"""rulec.cachefile.store: whole or not at all, never an error for an unwritable cache."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from rulec import cachefile


def test_store_writes_whole_and_replaces(tmp_path: Path) -> None:
    target = tmp_path / "deep" / "entry.bin"
    assert cachefile.store(target, b"first", ".t-")
    assert cachefile.store(target, b"second, longer", ".t-")
    assert target.read_bytes() == b"second, longer"
    assert sorted(p.name for p in target.parent.iterdir()) == ["entry.bin"]  # no temporary left


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0, reason="root writes anywhere")
def test_unwritable_cache_is_left_as_it_is(tmp_path: Path) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "entry.bin").write_bytes(b"old")
    folder.chmod(0o500)
    try:
        assert not cachefile.store(folder / "entry.bin", b"new", ".t-")
        assert (folder / "entry.bin").read_bytes() == b"old"
    finally:
        folder.chmod(0o700)


def test_a_file_where_the_folder_should_be(tmp_path: Path) -> None:
    (tmp_path / "taken").write_bytes(b"")
    assert not cachefile.store(tmp_path / "taken" / "entry.bin", b"x", ".t-")
    assert (tmp_path / "taken").read_bytes() == b""
