"""Atomic output: a failure inside the write leaves the previous file and no temporary behind."""

from __future__ import annotations

import pytest

from stereo.errors import FormatError
from stereo.io._atomic import atomic_path, check_output_path


def test_success_replaces(tmp_path):
    out = tmp_path / "a.bin"
    out.write_bytes(b"old")
    with atomic_path(out, overwrite=True) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".bin"
        tmp.write_bytes(b"new")
    assert out.read_bytes() == b"new"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_failure_keeps_old_file(tmp_path, exc):
    out = tmp_path / "a.bin"
    out.write_bytes(b"old")
    with pytest.raises(exc):
        with atomic_path(out, overwrite=True) as tmp:
            tmp.write_bytes(b"half")
            raise exc
    assert out.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


def test_checks(tmp_path):
    (tmp_path / "x").write_text("1")
    with pytest.raises(FormatError, match="already exists"):
        check_output_path(tmp_path / "x")
    with pytest.raises(FormatError, match="does not exist"):
        check_output_path(tmp_path / "no" / "x")
    with pytest.raises(FormatError, match="folder"):
        check_output_path(tmp_path, overwrite=True)
    assert check_output_path(tmp_path / "x", overwrite=True) == tmp_path / "x"


def test_outputs_get_the_usual_permissions(tmp_path):
    import os

    out = tmp_path / "p.bin"
    with atomic_path(out) as tmp:
        tmp.write_bytes(b"x")
    umask = os.umask(0)
    os.umask(umask)
    assert (out.stat().st_mode & 0o777) == (0o666 & ~umask)


def test_a_dangling_symbolic_link_exists(tmp_path):
    import os

    os.symlink(tmp_path / "missing.bin", tmp_path / "link.bin")
    with pytest.raises(FormatError, match="already exists"):
        check_output_path(tmp_path / "link.bin")
    assert check_output_path(tmp_path / "link.bin", overwrite=True) == tmp_path / "link.bin"
