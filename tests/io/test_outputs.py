"""stereo.io.OutputPlan: checks before any work, all outputs or none, exclusive creation, stale temporaries."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from stereo.errors import FormatError, InputError
from stereo.io import DISPARITY_FORMATS, OutputPlan, write_disparity


def test_checks(tmp_path):
    (tmp_path / "in.png").write_bytes(b"x")
    (tmp_path / "old.pfm").write_bytes(b"x")
    plan = OutputPlan(inputs=[tmp_path / "in.png"])
    plan.add(tmp_path / "a.tif", formats=DISPARITY_FORMATS)
    with pytest.raises(InputError, match="cannot write .tif"):
        plan.check()
    for path, msg in ((tmp_path / "old.pfm", "already exists; pass overwrite=True"),
                      (tmp_path / "no" / "a.pfm", "does not exist"),
                      (tmp_path / "." / "in.png", "is the input"),
                      (tmp_path, "is a folder")):
        plan = OutputPlan(inputs=[tmp_path / "in.png"])
        plan.add(path)
        with pytest.raises(FormatError, match=msg):
            plan.check()
    plan = OutputPlan(hint="pass --overwrite")
    plan.add(tmp_path / "a.pfm", what="disparity")
    plan.add(tmp_path / "sub" / ".." / "a.pfm", what="depth")
    with pytest.raises(FormatError, match="depth .* and disparity .* are the same file"):
        plan.check()


def test_all_or_nothing(tmp_path):
    d = np.ones((3, 4), np.float32)
    (tmp_path / "b.pfm").write_bytes(b"old")
    plan = OutputPlan(overwrite=True)
    a, b = plan.add(tmp_path / "a.pfm"), plan.add(tmp_path / "b.pfm")
    plan.check()
    with pytest.raises(KeyboardInterrupt):
        with plan.commit() as tmp:
            write_disparity(tmp[a], d)
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.pfm"] and (tmp_path / "b.pfm").read_bytes() == b"old"
    with plan.commit() as tmp:
        write_disparity(tmp[a], d)
        write_disparity(tmp[b], d)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pfm", "b.pfm"]


def test_optional_outputs_may_be_left_out(tmp_path):
    d = np.ones((3, 4), np.float32)
    (tmp_path / "in.pfm").write_bytes(b"x")
    plan = OutputPlan(inputs=[tmp_path / "in.pfm"])
    a = plan.add(tmp_path / "a.pfm")
    b = plan.add(tmp_path / "b.pfm", required=False)
    plan.add(tmp_path / "in.pfm", required=False)
    with pytest.raises(FormatError, match="is the input"):  # checked like every output
        plan.check()
    plan = OutputPlan()
    a, b = plan.add(tmp_path / "a.pfm"), plan.add(tmp_path / "b.pfm", required=False)
    with plan.commit() as tmp:
        write_disparity(tmp[a], d)  # b left out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pfm", "in.pfm"]
    plan = OutputPlan()
    c = plan.add(tmp_path / "c.pfm")
    plan.add(tmp_path / "e.pfm", required=False)
    with pytest.raises(RuntimeError, match="planned but not written"):  # a required one may not be
        with plan.commit() as tmp:
            pass
    assert not (tmp_path / "c.pfm").exists() and c == tmp_path / "c.pfm"


def test_folders_are_created_at_commit_and_removed_if_empty(tmp_path):
    plan = OutputPlan()
    out = plan.add_folder(tmp_path / "out")
    f = plan.add(out / "x.pfm")
    plan.check()
    assert not out.exists()
    with pytest.raises(RuntimeError):
        with plan.commit():
            assert out.is_dir()
            raise RuntimeError
    assert not out.exists()
    with plan.commit() as tmp:
        write_disparity(tmp[f], np.zeros((2, 2), np.float32))
    assert f.is_file()


def test_exclusive_creation_and_stale_temporaries(tmp_path):
    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True).stdout)
    stale = [tmp_path / f".a.pfm.{dead}-0123abcd.stereo-tmp.pfm", tmp_path / ".a.pfm.x1y2z3w4.tmp.pfm"]
    live = tmp_path / f".a.pfm.{os.getpid()}-0123abcd.stereo-tmp.pfm"
    for p in [*stale, live]:
        p.write_bytes(b"half")
    plan = OutputPlan()
    a = plan.add(tmp_path / "a.pfm")
    plan.check()
    assert not any(p.exists() for p in stale) and live.exists()  # a running process's temporary is kept
    live.unlink()
    with pytest.raises(FormatError, match="appeared while"):
        with plan.commit() as tmp:
            write_disparity(tmp[a], np.zeros((2, 2), np.float32))
            (tmp_path / "a.pfm").write_bytes(b"theirs")  # a concurrent run got there first
    assert (tmp_path / "a.pfm").read_bytes() == b"theirs"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pfm"]


def test_a_symbolic_link_counts_as_an_existing_output_even_when_dangling(tmp_path):
    link = tmp_path / "d.pfm"
    os.symlink(tmp_path / "missing" / "x.pfm", link)
    plan = OutputPlan(hint="pass --overwrite")
    plan.add(link, what="output")
    with pytest.raises(FormatError, match=r"output .*d\.pfm' already exists \(a symbolic link to a missing file\); "
                                          r"pass --overwrite"):
        plan.check()  # refused before any work, not after it as "appeared while this run was computing"
    plan = OutputPlan(overwrite=True)
    d = plan.add(link)
    with plan.commit() as tmp:
        write_disparity(tmp[d], np.zeros((2, 2), np.float32))
    assert not link.is_symlink() and link.is_file() and not (tmp_path / "missing").exists()
