"""Fetch the public stereo datasets into the layout `stereo eval --dataset` reads, checking SHA-256 sums.

Every file of `data/sources.json` is downloaded from its public repository at a pinned commit
(`<base>/<repo>/raw/<commit>/<path>`, base `https://github.com`), written to a temporary file beside its
target, checked against its size and SHA-256, and only then renamed into place: an interrupted or corrupted
download never leaves a file that looks complete. Files already present with the right checksum are kept
(so a second run resumes); a present file with another checksum is refused unless `--overwrite`.

Usage (standard library only; run from anywhere):

    python data/fetch.py --list
    python data/fetch.py --dest ~/stereo-data [--only middlebury_v2eval,flyingthings3d_samples]
    stereo eval --dataset ~/stereo-data/middlebury_v2eval --preset default --compare opencv-sgbm

`--base-url` replaces `https://github.com` (a mirror, or `file:///path` to a local copy laid out as
`<repo>/raw/<commit>/<path>`). Exit code 0 when every requested file is present and verified, 1 otherwise
(one line per failed file).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCES = HERE / "sources.json"
DEFAULT_BASE = "https://github.com"
CHUNK = 1 << 20


class FetchError(Exception):
    """A file that could not be fetched or verified (the message names it)."""


def load_sources(path: Path = SOURCES) -> dict:
    """The datasets table: ``{"datasets": {name: {"cite", "licence", "parts": [{"repo", "commit",
    "files": [{"src", "path", "size", "sha256"}]}]}}}``; raises FetchError when malformed."""
    try:
        table = json.loads(Path(path).read_text())
        datasets = table["datasets"]
        for name, ds in datasets.items():
            for part in ds["parts"]:
                part["repo"], part["commit"]
                for f in part["files"]:
                    f["src"], f["path"], int(f["size"])
                    if len(f["sha256"]) != 64:
                        raise ValueError(f"{name}: bad sha256 for {f['path']}")
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise FetchError(f"cannot read the sources table {str(path)!r}: {e}") from None
    return datasets


def url_of(base: str, part: dict, f: dict) -> str:
    """Download address of one file: ``<base>/<repo>/raw/<commit>/<src>`` (path segments quoted)."""
    return "/".join([base.rstrip("/"), part["repo"], "raw", part["commit"], urllib.parse.quote(f["src"])])


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def _safe_target(dest: Path, rel: str) -> Path:
    p = (dest / rel).resolve()
    if dest.resolve() not in p.parents:
        raise FetchError(f"{rel!r} would be written outside {str(dest)!r}")
    return p


def fetch_file(url: str, target: Path, size: int, sha256: str, *, overwrite: bool = False,
               timeout: float = 60.0) -> str:
    """Download ``url`` to ``target`` if it is not already there with ``sha256``; returns "kept" or
    "fetched". Raises FetchError (and leaves ``target`` as it was) on any failure or mismatch."""
    if target.is_file():
        if target.stat().st_size == size and sha256_of(target) == sha256:
            return "kept"
        if not overwrite:
            raise FetchError(f"{str(target)!r} exists with another checksum; pass --overwrite to replace it")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    tmp_path = Path(tmp)
    try:
        h, n = hashlib.sha256(), 0
        with os.fdopen(fd, "wb") as out:
            try:
                with urllib.request.urlopen(url, timeout=timeout) as resp:
                    for block in iter(lambda: resp.read(CHUNK), b""):
                        n += len(block)
                        if n > size:
                            raise FetchError(f"{url}: more than the expected {size} bytes")
                        h.update(block)
                        out.write(block)
            except (urllib.error.URLError, OSError, ValueError) as e:
                raise FetchError(f"{url}: {getattr(e, 'reason', e)}") from None
        if n != size:
            raise FetchError(f"{url}: got {n} bytes, expected {size}")
        if h.hexdigest() != sha256:
            raise FetchError(f"{url}: SHA-256 {h.hexdigest()} differs from the expected {sha256}")
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()
    return "fetched"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dest", default="stereo-data", help="folder to fill (created; default ./stereo-data)")
    ap.add_argument("--only", default=None, help="comma-separated dataset names (default: all; see --list)")
    ap.add_argument("--base-url", default=DEFAULT_BASE, help=f"download base (default {DEFAULT_BASE})")
    ap.add_argument("--sources", default=str(SOURCES), help="sources table (default data/sources.json)")
    ap.add_argument("--overwrite", action="store_true", help="replace files whose checksum differs")
    ap.add_argument("--list", action="store_true", help="list the datasets and exit")
    ap.add_argument("-q", "--quiet", action="store_true", help="only errors")
    args = ap.parse_args(argv)
    try:
        datasets = load_sources(Path(args.sources))
    except FetchError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if args.list:
        for name, ds in datasets.items():
            files = [f for p in ds["parts"] for f in p["files"]]
            mb = sum(int(f["size"]) for f in files) / 1e6
            print(f"{name}: {len(files)} files, {mb:.1f} MB; {ds.get('cite', '')}; licence: {ds.get('licence', '?')}")
        return 0
    names = list(datasets) if not args.only else [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in datasets]
    if unknown:
        print(f"error: unknown dataset {', '.join(unknown)}; known: {', '.join(datasets)}", file=sys.stderr)
        return 1
    dest = Path(args.dest).expanduser()
    if dest.exists() and not dest.is_dir():
        print(f"error: --dest {str(dest)!r} is not a folder", file=sys.stderr)
        return 1
    dest.mkdir(parents=True, exist_ok=True)
    failed = done = 0
    for name in names:
        counts = {"kept": 0, "fetched": 0}
        for part in datasets[name]["parts"]:
            for f in part["files"]:
                try:
                    target = _safe_target(dest, f["path"])
                    counts[fetch_file(url_of(args.base_url, part, f), target, int(f["size"]), f["sha256"],
                                      overwrite=args.overwrite)] += 1
                    done += 1
                except FetchError as e:
                    failed += 1
                    print(f"error: {e}", file=sys.stderr)
        if not args.quiet:
            print(f"{name}: {counts['fetched']} fetched, {counts['kept']} already present", file=sys.stderr)
    if not args.quiet:
        print(f"{done} files verified under {str(dest)!r}" + (f", {failed} failed" if failed else ""), file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
