"""The one atomic-write helper: whole file or nothing, no temporary files left behind."""

from __future__ import annotations

import os
import stat

import pytest

from sarl_marl._atomic import NEW_FILE_MODE, atomic_write


def test_writes_bytes_and_text(tmp_path):
    path = tmp_path / "sub" / "f.bin"
    with atomic_write(path) as fh:
        fh.write(b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"
    with atomic_write(path, "w", newline="") as fh:
        fh.write("a,b\r\né\n")
    assert path.read_bytes() == "a,b\r\né\n".encode()
    assert stat.S_IMODE(os.stat(path).st_mode) == NEW_FILE_MODE  # not mkstemp's 0o600
    assert sorted(p.name for p in path.parent.iterdir()) == ["f.bin"]


def test_an_error_mid_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "f.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError, match="disk on fire"):
        with atomic_write(path, "w") as fh:
            fh.write("half of the new")
            raise RuntimeError("disk on fire")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_bad_modes():
    with pytest.raises(ValueError, match="mode"):
        with atomic_write("x", "a"):
            pass
    with pytest.raises(ValueError, match="newline"):
        with atomic_write("x", "wb", newline=""):
            pass
