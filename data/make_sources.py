"""Write data/sources.json (what data/fetch.py downloads) from a verified local copy of the datasets.

For every dataset in RULES, each file of the local copy (the layout `stereo eval --dataset` reads) is
mapped to its path in the public repository it came from, pinned at a commit, with its size and SHA-256
computed here. Run it only against a copy whose files were checked (e.g. ../shared/data, whose
MANIFEST.sha256 is compared too):

    python data/make_sources.py --data ../shared/data
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

# dataset -> (citation, licence note, [(repo, commit, source folder, target folder, files or None = all)])
# Sources and commits are those recorded for the shared copy; targets are the folders eval reads.
_MB2014_SCENES = ["Adirondack", "Jadeplant", "Motorcycle", "MotorcycleE", "Piano", "PianoL", "Pipes",
                  "Playroom", "Recycle", "Shelves", "Teddy"]
_MB2005_SCENES = ["Baby1", "Baby2", "Baby3", "Books", "Bowling1", "Bowling2", "Cloth1", "Cloth2", "Cloth3",
                  "Cloth4", "Dolls", "Flowerpots", "Lampshade1", "Lampshade2", "Laundry", "Midd1", "Midd2",
                  "Moebius", "Monopoly", "Rocks2", "Wood1", "Wood2"]
RULES = {
    "middlebury_v2eval": (
        "Scharstein & Szeliski, IJCV 2002 (Middlebury v2 evaluation: Tsukuba, Venus, Teddy with masks)",
        "the terms of the Middlebury stereo pages (cite the paper)",
        [("t-taniai/LocalExpStereo", "db6e2ad", f"data/MiddV2/{s}", f"middlebury_v2eval/{s}", None)
         for s in ("tsukuba", "venus", "teddy")]),
    "middlebury2005_2006": (
        "Scharstein & Pal, CVPR 2007; Hirschmueller & Scharstein, CVPR 2007 (third size)",
        "the terms of the Middlebury stereo pages (cite the paper)",
        [("Homay0118/DDL_demo", "69cc478", f"MiddEval2/{s}", f"middlebury2005_2006/{s}", None)
         for s in _MB2005_SCENES]),
    "middlebury2014_evalQ": (
        "Scharstein et al., GCPR 2014 (MiddEval3 training, quarter size)",
        "the terms of the Middlebury stereo pages (cite the paper)",
        [p for s in _MB2014_SCENES for p in (
            ("Homay0118/DDL_demo", "69cc478", f"MiddEval3/trainingQ/{s}", f"middlebury2014_evalQ/trainingQ/{s}",
             ["im0.png", "im1.png", "calib.txt"]),
            ("Homay0118/DDL_demo", "69cc478", f"MiddEval3GT/trainingQ/{s}", f"middlebury2014_evalQ/trainingQ/{s}",
             ["disp0GT.pfm", "mask0nocc.png"]))]),
    "flyingthings3d_samples": (
        "Mayer et al., CVPR 2016 (SceneFlow FlyingThings3D, two training frames)",
        "the terms of the SceneFlow dataset page (cite the paper)",
        [("tlkvstepan/PracticalDeepStereo_NIPS2018", "1f76b4b", "test/data/flyingthings3d",
          "flyingthings3d_samples", None)]),
}


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def build(data: Path) -> dict:
    manifest = {}
    mf = data / "MANIFEST.sha256"
    if mf.is_file():
        for line in mf.read_text().splitlines():
            if line.strip():
                digest, rel = line.split(maxsplit=1)
                manifest[rel.strip().removeprefix("./")] = digest
    out = {}
    for name, (cite, licence, parts) in RULES.items():
        plist = []
        for repo, commit, src, dst, only in parts:
            folder = data / dst
            files = sorted(only) if only else sorted(p.relative_to(folder).as_posix()
                                                     for p in folder.rglob("*") if p.is_file())
            entries = []
            for rel in files:
                p = folder / rel
                if not p.is_file():
                    sys.exit(f"missing {p}")
                digest = _sha256(p)
                target = f"{dst}/{rel}"
                if manifest and manifest.get(target) != digest:
                    sys.exit(f"{target}: SHA-256 differs from {mf}")
                entries.append({"src": f"{src}/{rel}", "path": target, "size": p.stat().st_size, "sha256": digest})
            plist.append({"repo": repo, "commit": commit, "files": entries})
        out[name] = {"cite": cite, "licence": licence, "parts": plist}
    return {"comment": "written by data/make_sources.py; read by data/fetch.py", "datasets": out}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="verified local copy (e.g. ../shared/data)")
    ap.add_argument("--out", default=str(HERE / "sources.json"))
    args = ap.parse_args(argv)
    table = build(Path(args.data))
    Path(args.out).write_text(json.dumps(table, indent=1) + "\n")
    n = sum(len(p["files"]) for d in table["datasets"].values() for p in d["parts"])
    print(f"wrote {args.out}: {len(table['datasets'])} datasets, {n} files", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
