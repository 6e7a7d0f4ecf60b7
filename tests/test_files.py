"""Result files are complete or absent, readable as open() would make them, in checked folders."""

from __future__ import annotations

import os
import stat

import pytest

from forceinv.files import atomic_write, atomic_write_text, check_writable_folder


def test_a_failed_write_leaves_the_previous_file(tmp_path):
    target = tmp_path / "metrics.csv"
    atomic_write_text(target, "old\n")
    with pytest.raises(RuntimeError), atomic_write(target) as handle:
        handle.write("half a fi")
        raise RuntimeError("killed")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.csv"]  # no temporary left


def test_a_failed_first_write_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError), atomic_write(tmp_path / "new" / "a.bin", "wb") as handle:
        handle.write(b"\x00")
        raise RuntimeError("disk full")
    assert list((tmp_path / "new").iterdir()) == []


@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_permissions_follow_the_umask(tmp_path, mask):
    previous = os.umask(mask)
    try:
        written = atomic_write_text(tmp_path / "report.html", "<html></html>")
    finally:
        os.umask(previous)
    assert stat.S_IMODE(written.stat().st_mode) == 0o666 & ~mask


def test_unknown_mode_is_refused(tmp_path):
    with pytest.raises(ValueError, match="mode"), atomic_write(tmp_path / "x", "a"):
        pass


def test_check_writable_folder(tmp_path):
    assert check_writable_folder(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert not (tmp_path / "a").exists()  # nothing created
    file = tmp_path / "plain"
    file.write_text("x")
    with pytest.raises(NotADirectoryError, match="existing file"):
        check_writable_folder(file)
    with pytest.raises(NotADirectoryError, match="is a file"):
        check_writable_folder(file / "sub")
