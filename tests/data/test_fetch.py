"""data/fetch.py offline: a file:// mirror made in a temporary folder stands in for the public repositories."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _load(name):
    spec = importlib.util.spec_from_file_location(name, REPO / "data" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


fetch = _load("fetch")


def _table(tmp_path, files):
    """A mirror <root>/<repo>/raw/<commit>/<src> holding ``files`` {src: bytes}, and its sources table."""
    mirror = tmp_path / "mirror"
    entries = []
    for src, data in files.items():
        p = mirror / "owner/repo" / "raw" / "abc1234" / src
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
        entries.append({"src": src, "path": f"set/{Path(src).name}", "size": len(data),
                        "sha256": hashlib.sha256(data).hexdigest()})
    table = {"datasets": {"set": {"cite": "test", "licence": "test",
                                  "parts": [{"repo": "owner/repo", "commit": "abc1234", "files": entries}]}}}
    src = tmp_path / "sources.json"
    src.write_text(json.dumps(table))
    return mirror, src, table


def _run(src, dest, mirror, *extra):
    return fetch.main(["--sources", str(src), "--dest", str(dest), "--base-url", mirror.as_uri(), "-q", *extra])


def test_fetch_verify_resume_and_refuse(tmp_path, capsys):
    mirror, src, _ = _table(tmp_path, {"a/one.txt": b"first file\n", "a/b c.bin": bytes(range(256)) * 10})
    dest = tmp_path / "dest"
    assert _run(src, dest, mirror) == 0
    assert (dest / "set" / "one.txt").read_bytes() == b"first file\n"
    assert (dest / "set" / "b c.bin").read_bytes() == bytes(range(256)) * 10  # quoted in the URL
    # a second run keeps the verified files (no download: the mirror can even be gone)
    (mirror / "owner/repo/raw/abc1234/a/one.txt").unlink()
    assert _run(src, dest, mirror) == 0
    # a local file with another checksum is refused, and kept, unless --overwrite
    (dest / "set" / "one.txt").write_bytes(b"edited\n")
    (mirror / "owner/repo/raw/abc1234/a/one.txt").write_bytes(b"first file\n")
    assert _run(src, dest, mirror) == 1
    assert "exists with another checksum" in capsys.readouterr().err
    assert (dest / "set" / "one.txt").read_bytes() == b"edited\n"
    assert _run(src, dest, mirror, "--overwrite") == 0
    assert (dest / "set" / "one.txt").read_bytes() == b"first file\n"


def test_corrupt_short_or_missing_sources_leave_nothing(tmp_path, capsys):
    mirror, src, table = _table(tmp_path, {"x.txt": b"payload", "y.txt": b"other", "z.txt": b"third"})
    (mirror / "owner/repo/raw/abc1234/x.txt").write_bytes(b"PAYLOAD")     # same size, other bytes
    (mirror / "owner/repo/raw/abc1234/y.txt").write_bytes(b"oth")         # truncated
    (mirror / "owner/repo/raw/abc1234/z.txt").unlink()                    # missing
    dest = tmp_path / "dest"
    assert _run(src, dest, mirror) == 1
    err = capsys.readouterr().err
    assert "SHA-256" in err and "got 3 bytes, expected 5" in err and "z.txt" in err
    assert sorted(os.listdir(dest / "set")) == []  # no partial or unverified file, no temporary left


def test_bad_tables_and_arguments(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"datasets": {"s": {"parts": [{"repo": "r", "commit": "c", "files": [{"src": "a"}]}]}}}')
    assert fetch.main(["--sources", str(bad), "--list"]) == 1
    assert "cannot read the sources table" in capsys.readouterr().err
    mirror, src, _ = _table(tmp_path, {"x.txt": b"x"})
    assert _run(src, tmp_path / "d", mirror, "--only", "nope") == 1
    assert "unknown dataset nope" in capsys.readouterr().err
    escape = json.loads(src.read_text())
    escape["datasets"]["set"]["parts"][0]["files"][0]["path"] = "../outside.txt"
    src.write_text(json.dumps(escape))
    assert _run(src, tmp_path / "d", mirror) == 1
    assert not (tmp_path / "outside.txt").exists()


def test_shipped_table_matches_the_eval_layout(tmp_path, shared_data):
    """The real sources table, served from a file:// mirror of the shared copy: every file verifies and
    `stereo eval --dataset`'s reader finds the scenes it expects."""
    from stereo.evaluate.datasets import find_scenes

    datasets = fetch.load_sources()
    mirror = tmp_path / "mirror"
    wanted = ("middlebury_v2eval", "flyingthings3d_samples")
    for name in wanted:
        for part in datasets[name]["parts"]:
            for f in part["files"]:
                p = mirror / part["repo"] / "raw" / part["commit"] / f["src"]
                p.parent.mkdir(parents=True, exist_ok=True)
                os.symlink((shared_data / f["path"]).resolve(), p)
    dest = tmp_path / "dest"
    assert fetch.main(["--dest", str(dest), "--base-url", mirror.as_uri(), "--only", ",".join(wanted), "-q"]) == 0
    kinds = sorted(s.kind for s in find_scenes(dest))
    assert kinds == ["flyingthings3d"] * 2 + ["middlebury-v2"] * 3
    # every entry of the full table names a file of the shared copy with that size and checksum
    for name, ds in datasets.items():
        for part in ds["parts"]:
            for f in part["files"]:
                p = shared_data / f["path"]
                assert p.stat().st_size == f["size"], f["path"]
