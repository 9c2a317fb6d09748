"""Run bad inputs through every command and write the table of what each gets (docs/robustness.md).

Each case runs the command line (`python -m cli.main ...`, the `stereo` console script) in a fresh folder,
with a time limit, next to a "precious" file that must survive. A case is judged by what a user sees:

* refused: exit code 1 or 2, one line on stderr naming the problem, no traceback, no output written;
* accepted / warned: exit code 0, outputs valid in the format their extension says (and a one-line
  warning for a degenerate result);
* and for every case: no traceback, no hang (time limit), no existing file lost or changed, no temporary
  left behind.

    python docs/make_robustness.py              # writes docs/robustness.md
    python docs/make_robustness.py --check      # only prints the summary, exit 1 on any failure
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
TIMEOUT = 120.0
# root ignores permission bits: run the commands without the capabilities that bypass them
_UNPRIVILEGED = (["setpriv", "--bounding-set=-dac_override,-dac_read_search,-fowner", "--inh-caps=-dac_override"]
                 if hasattr(os, "getuid") and os.getuid() == 0 and shutil.which("setpriv") else [])


@dataclass
class Case:
    name: str
    args: list
    expect: str                       # "refused", "accepted" or "warned"
    outputs: list = field(default_factory=list)   # files that must exist (accepted) / must not (refused)
    setup: object = None              # callable(folder) run before
    check: object = None              # callable(folder) -> str ("" when the outputs are right)
    interrupt: float | None = None    # send SIGTERM after this many seconds
    changes: list = field(default_factory=list)   # existing files the case is meant to replace or remove


# ------------------------------------------------------------------------------------------- inputs

def png_declaring(path, w, h):
    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xFFFFFFFF)

    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(b"\x00" * 1000)) + chunk(b"IEND", b""))


def base_inputs(d: Path):
    """A textured pair, a calib file, a posed scene (cameras.json + images), a precious file."""
    import imageio.v3 as iio

    from stereo.geometry.synthetic import make_scene
    from stereo.io.cameras import write_cameras_json
    from stereo.io.disparity import write_pfm

    g = np.random.default_rng(0)
    a = (g.random((60, 96)) * 255).astype(np.uint8)
    iio.imwrite(d / "left.png", a)
    iio.imwrite(d / "right.png", np.roll(a, -4, axis=1))
    (d / "calib.txt").write_text("cam0=[100 0 48; 0 100 30; 0 0 1]\nbaseline=50\nndisp=16\n")
    s = make_scene(views=3, width=96, height=72)
    (d / "scene").mkdir()
    for k, img in s.images.items():
        iio.imwrite(d / "scene" / k, np.clip(np.rint(img), 0, 255).astype(np.uint8))
    write_cameras_json(d / "scene" / "cameras.json", s.cameras)
    write_pfm(d / "gt.pfm", np.full((60, 96), 4.0, np.float32))
    (d / "precious.pfm").write_bytes(b"precious")


def run_case(case: Case, template: Path, env) -> dict:
    d = Path(tempfile.mkdtemp(prefix="stereo-robust-"))
    try:
        shutil.copytree(template, d, dirs_exist_ok=True)
        if case.setup:
            case.setup(d)
        before = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in d.rglob("*")
                  if p.is_file() and not p.is_symlink()}
        cmd = [*_UNPRIVILEGED, sys.executable, "-m", "cli.main", *[str(a) for a in case.args]]
        t0 = time.perf_counter()
        hang = False
        proc = subprocess.Popen(cmd, cwd=d, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            if case.interrupt is not None:
                time.sleep(case.interrupt)
                proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
            hang = True
        dt = time.perf_counter() - t0
        rc = proc.returncode
        lost = [str(p.relative_to(d)) for p, h in before.items() if str(p.relative_to(d)) not in case.changes
                and (not p.exists() or hashlib.sha256(p.read_bytes()).hexdigest() != h)]
        temps = [str(p.relative_to(d)) for p in d.rglob(".*") if ".stereo-tmp" in p.name or p.name.endswith(".tmp")]
        lines = [ln for ln in err.splitlines() if ln.strip()]
        message = next((ln for ln in lines if ln.startswith(("Error:", "warning:", "Usage:"))), lines[-1] if lines
                       else "")
        if rc == 2 and any(ln.startswith("Error:") for ln in lines):  # click usage errors print usage first
            message = next(ln for ln in lines if ln.startswith("Error:"))
        problems = []
        if "Traceback" in err:
            problems.append("traceback")
        if hang:
            problems.append("hang")
        if lost:
            problems.append(f"lost {', '.join(lost)}")
        if temps:
            problems.append(f"temporaries left: {', '.join(temps)}")
        if case.expect == "refused":
            if (rc not in (1, 2)) if case.interrupt is None else rc in (0, None):
                problems.append(f"silent: exit {rc}")
            errs = [ln for ln in lines if ln.startswith("Error:")]
            if case.interrupt is None and len(errs) != 1:
                problems.append("not one error line")
            made = [o for o in case.outputs if (d / o).exists() and (d / o) not in before]
            if made:
                problems.append(f"wrote {', '.join(made)}")
        else:
            if rc != 0:
                problems.append(f"exit {rc}")
            if case.expect == "warned" and not any(ln.startswith("warning:") for ln in lines):
                problems.append("no warning")
            missing = [o for o in case.outputs if not (d / o).exists()]
            if missing:
                problems.append(f"missing {', '.join(missing)}")
            if case.check and not missing:
                bad = case.check(d)
                if bad:
                    problems.append(bad)
        if case.interrupt is not None and case.expect == "refused":
            message = f"exit {rc} after SIGTERM" + (f"; {message}" if message else "")
        return dict(name=case.name, command="stereo " + " ".join(str(a) for a in case.args), expect=case.expect,
                    rc=rc, message=message[:160], seconds=dt, problems=problems)
    finally:
        shutil.rmtree(d, ignore_errors=True)


# -------------------------------------------------------------------------------------------- cases

def _is_pfm(path):
    def check(d):
        from stereo.io.disparity import read_pfm

        try:
            read_pfm(d / path)
        except Exception as e:  # report, do not crash the table
            return f"{path} is not a PFM ({e})"
        return ""
    return check


def _gone(path):
    def check(d):
        return f"{path} is still there" if (d / path).exists() else _is_pfm("d.pfm")(d)
    return check


def _is_ply(path):
    def check(d):
        from stereo.io.ply import read_ply

        try:
            read_ply(d / path)
        except Exception as e:
            return f"{path} is not a PLY ({e})"
        return ""
    return check


def _readonly_folder(d):
    (d / "ro").mkdir()
    os.chmod(d / "ro", 0o555)


def cases() -> list[Case]:
    M = ["match", "left.png", "right.png"]
    S = ["sweep", "--cameras", "scene/cameras.json", "--depth-range", 5, 14, "--planes", 16]
    return [
        # ----- input files
        Case("missing input", [*M[:2], "nope.png", "-o", "d.pfm", "--ndisp", 16], "refused", ["d.pfm"]),
        Case("folder as input", [*M[:2], "scene", "-o", "d.pfm", "--ndisp", 16], "refused", ["d.pfm"]),
        Case("/dev/zero as image", [*M[:2], "/dev/zero", "-o", "d.pfm", "--ndisp", 16], "refused", ["d.pfm"]),
        Case("FIFO as image", [*M[:2], "fifo.png", "-o", "d.pfm", "--ndisp", 16], "refused", ["d.pfm"],
             setup=lambda d: os.mkfifo(d / "fifo.png")),
        Case("PNG declaring 30000x30000", [*M[:2], "bomb.png", "-o", "d.pfm", "--ndisp", 16], "refused", ["d.pfm"],
             setup=lambda d: png_declaring(d / "bomb.png", 30000, 30000)),
        Case("image over --max-pixels", [*M, "-o", "d.pfm", "--ndisp", 16, "--max-pixels", 1000], "refused",
             ["d.pfm"]),
        Case("empty image file", [*M[:2], "empty.png", "-o", "d.pfm", "--ndisp", 16], "refused", ["d.pfm"],
             setup=lambda d: (d / "empty.png").write_bytes(b"")),
        Case("truncated PNG", [*M[:2], "cut.png", "-o", "d.pfm", "--ndisp", 16], "refused", ["d.pfm"],
             setup=lambda d: (d / "cut.png").write_bytes((d / "right.png").read_bytes()[:100])),
        Case("calib.txt with a UTF-8 BOM", [*M, "-o", "d.pfm", "--calib", "bom.txt", "--depth", "z.pfm"],
             "accepted", ["d.pfm", "z.pfm"], check=_is_pfm("z.pfm"),
             setup=lambda d: (d / "bom.txt").write_bytes(b"\xef\xbb\xbf" + (d / "calib.txt").read_bytes())),
        Case("malformed calib.txt", [*M, "-o", "d.pfm", "--calib", "bad.txt"], "refused", ["d.pfm"],
             setup=lambda d: (d / "bad.txt").write_text("cam0=[100 0 48; 0 100 30]\nbaseline=50\n")),
        Case("calib with doffs=-1000 (all depth invalid)", [*M, "-o", "d.pfm", "--calib", "doffs.txt",
                                                           "--depth", "z.pfm"], "warned", ["d.pfm", "z.pfm"],
             setup=lambda d: (d / "doffs.txt").write_text((d / "calib.txt").read_text() + "doffs=-1000\n")),
        # ----- outputs
        Case("output folder missing", [*M, "-o", "no/d.pfm", "--ndisp", 16], "refused"),
        Case("output folder not writable", [*M, "-o", "ro/d.pfm", "--ndisp", 16], "refused", ["ro/d.pfm"],
             setup=_readonly_folder),
        Case("-o names the left image (--overwrite)", [*M, "-o", "./left.png", "--ndisp", 16, "--overwrite"],
             "refused"),
        Case("-o is a link to an input", [*M, "-o", "link.pfm", "--ndisp", 16, "--overwrite"], "refused",
             setup=lambda d: os.symlink(d / "left.png", d / "link.pfm")),
        Case("--depth names -o under another spelling", [*M, "-o", "d.pfm", "--depth", "./d.pfm", "--calib",
                                                         "calib.txt"], "refused", ["d.pfm"]),
        Case("existing output without --overwrite", [*M, "-o", "precious.pfm", "--ndisp", 16], "refused"),
        Case("existing output with --overwrite", [*M, "-o", "out.pfm", "--ndisp", 16, "--overwrite"], "accepted",
             ["out.pfm"], check=_is_pfm("out.pfm"), setup=lambda d: (d / "out.pfm").write_bytes(b"old"),
             changes=["out.pfm"]),
        Case("-o is a FIFO (--overwrite)", [*M, "-o", "fifo.pfm", "--ndisp", 16, "--overwrite"], "refused",
             setup=lambda d: os.mkfifo(d / "fifo.pfm")),
        Case("unknown output extension", [*M, "-o", "d.tif", "--ndisp", 16], "refused", ["d.tif"]),
        Case("--depth depth.png (would be PFM bytes)", [*M, "-o", "d.pfm", "--calib", "calib.txt", "--depth",
                                                        "depth.png"], "refused", ["d.pfm", "depth.png"]),
        Case("--preview x.pfm", [*M, "-o", "d.pfm", "--ndisp", 16, "--preview", "x.pfm"], "refused",
             ["d.pfm", "x.pfm"]),
        Case("16-bit PNG --scale overflow", [*M, "-o", "d.png", "--ndisp", 320, "--scale", 256], "refused",
             ["d.png"]),
        Case("stale temporary of a killed run", [*M, "-o", "d.pfm", "--ndisp", 16], "accepted", ["d.pfm"],
             setup=lambda d: (d / ".d.pfm.999999-deadbeef.stereo-tmp.pfm").write_bytes(b"half"),
             check=_gone(".d.pfm.999999-deadbeef.stereo-tmp.pfm"), changes=[".d.pfm.999999-deadbeef.stereo-tmp.pfm"]),
        Case("SIGTERM during the run (--overwrite)", ["match", "big_l.png", "big_r.png", "-o", "precious.pfm",
                                                     "--ndisp", 128, "--overwrite", "--preset", "patchmatch"],
             "refused", interrupt=2.5, setup=_big_pair),  # PatchMatch on this pair takes far more than 2.5 s
        # ----- options
        Case("--focal 0", [*M, "-o", "d.pfm", "--ndisp", 16, "--depth", "z.pfm", "--focal", 0, "--baseline", 1],
             "refused", ["d.pfm", "z.pfm"]),
        Case("--calib with --focal", [*M, "-o", "d.pfm", "--calib", "calib.txt", "--focal", 100], "refused",
             ["d.pfm"]),
        Case("--p2 below --p1", [*M, "-o", "d.pfm", "--ndisp", 16, "--p1", 10, "--p2", 5], "refused", ["d.pfm"]),
        Case("--p1 10.5", [*M, "-o", "d.pfm", "--ndisp", 16, "--p1", 10.5], "refused", ["d.pfm"]),
        Case("--ndisp 0", [*M, "-o", "d.pfm", "--ndisp", 0], "refused", ["d.pfm"]),
        Case("denoise --iterations 1e9", ["denoise", "gt.pfm", "-o", "o.pfm", "--lambda", 1, "--iterations",
                                          "1000000000"], "refused", ["o.pfm"]),
        # ----- disparity and PFM files
        Case("PFM with the wrong scale sign", ["eval", "swapped.pfm", "gt.pfm"], "refused",
             setup=lambda d: (d / "swapped.pfm").write_bytes(_swapped_pfm())),
        Case("PFM declaring 100000x100000", ["eval", "huge.pfm", "gt.pfm"], "refused",
             setup=lambda d: (d / "huge.pfm").write_bytes(b"Pf\n100000 100000\n-1\n" + b"\0" * 64)),
        Case("eval: GT without a valid pixel", ["eval", "gt.pfm", "nan.pfm"], "refused",
             setup=lambda d: (d / "nan.pfm").write_bytes(b"Pf\n96 60\n-1\n" + b"\x00\x00\x80\x7f" * 5760)),
        # ----- camera sets
        Case("JSON cameras nested 100000 deep", [*S, "--cameras", "deep.json", "--ref", "view0.png", "-o", "z.pfm",
                                                 "--images", "scene"], "refused", ["z.pfm"],
             setup=lambda d: (d / "deep.json").write_text("[" * 100000 + "]" * 100000)),
        Case("par file naming ../secret.png", ["sweep", "--cameras", "scene/x_par.txt", "--images", "scene",
                                               "--ref", "view0.png", "-o", "z.pfm", "--depth-range", 5, 14],
             "refused", ["z.pfm"], setup=_traversal_par),
        Case("sweep --all, views a.png and a.jpg", ["sweep", "--cameras", "twins/c.json", "--images", "twins",
                                                    "--all", "-o", "out", "--depth-range", 5, 14], "refused",
             ["out"], setup=_twins),
        Case("sweep --all, cam0/0001.png and cam1/0001.png", ["sweep", "--cameras", "nested/c.json", "--images",
                                                              "nested", "--all", "-o", "out", "--depth-range", 5,
                                                              14, "--planes", 16],
             "accepted", ["out/cam0-0001.pfm", "out/cam1-0001.pfm", "out/cam2-0001.pfm", "out/cameras.json"],
             setup=_nested),
        # ----- fusion, hull
        Case("fuse -o m.ply --points m.ply", ["fuse", "--depths", "depths", "--cameras", "depths/cameras.json",
                                              "-o", "m.ply", "--points", "m.ply"], "refused", ["m.ply"],
             setup=_depths),
        Case("fuse --voxel-size 1000 (empty mesh)", ["fuse", "--depths", "depths", "--cameras",
                                                     "depths/cameras.json", "-o", "m.ply", "--voxel-size", 1000],
             "refused", ["m.ply"], setup=_depths),
        Case("fuse --render with a garbage pose", ["fuse", "--depths", "depths", "--cameras", "depths/cameras.json",
                                                   "-o", "m.ply", "--render", "pose.txt", "-o", "r.pfm"], "refused",
             ["m.ply", "r.pfm"], setup=lambda d: (_depths(d), (d / "pose.txt").write_text("1 2 x\n"))),
        Case("fuse from sweep --all", ["fuse", "--depths", "depths", "--cameras", "depths/cameras.json", "-o",
                                       "m.ply"], "accepted", ["m.ply"], setup=_depths, check=_is_ply("m.ply")),
        Case("hull -o mesh.obj", ["hull", "--cameras", "scene/cameras.json", "--images", "scene", "-o", "mesh.obj"],
             "refused", ["mesh.obj"]),
        Case("hull -o a link to an input image", ["hull", "--cameras", "scene/cameras.json", "--images", "scene",
                                                 "-o", "view0.ply", "--overwrite"], "refused",
             setup=lambda d: os.symlink(d / "scene" / "view0.png", d / "view0.ply")),
        Case("hull --threshold 250 (empty silhouettes)", ["hull", "--cameras", "scene/cameras.json", "--images",
                                                         "scene", "-o", "h.ply", "--threshold", 250], "refused",
             ["h.ply"]),
        Case("hull --max-holes 0 (silhouette check)", ["hull", "--cameras", "scene/cameras.json", "--images",
                                                      "scene", "-o", "h.ply", "--no-fill-holes", "--close", 0,
                                                      "--max-holes", 0], "refused", ["h.ply"]),
        # ----- point fusion, sweep options
        Case("fuse --points (point fusion)", ["fuse", "--depths", "depths", "--cameras", "depths/cameras.json",
                                              "-o", "cloud.ply", "--points"], "accepted", ["cloud.ply"],
             setup=_depths, check=_is_ply("cloud.ply")),
        Case("fuse --points -o a link to cameras.json", ["fuse", "--depths", "depths", "--cameras",
                                                         "depths/cameras.json", "-o", "c.ply", "--points",
                                                         "--overwrite"], "refused",
             setup=lambda d: (_depths(d), os.link(d / "depths" / "cameras.json", d / "c.ply"))),
        Case("fuse --min-views without --points", ["fuse", "--depths", "depths", "--cameras", "depths/cameras.json",
                                                   "-o", "m.ply", "--min-views", 2], "refused", ["m.ply"],
             setup=_depths),
        Case("fuse --points --masks folder without masks", ["fuse", "--depths", "depths", "--cameras",
                                                            "depths/cameras.json", "-o", "cloud.ply", "--points",
                                                            "--masks", "nomasks"], "refused", ["cloud.ply"],
             setup=lambda d: (_depths(d), (d / "nomasks").mkdir())),
        Case("sweep --geometric without --all", [*S, "--ref", "view0.png", "-o", "z.pfm", "--geometric"], "refused",
             ["z.pfm"]),
        # ----- tracking
        Case("track -o names an input (--overwrite)", ["track", "--rgbd", "rgbd", "-o", "rgbd/camera-intrinsics.txt",
                                                       "--overwrite"], "refused", setup=_rgbd),
        Case("track --poses-dir is the input folder", ["track", "--rgbd", "rgbd", "-o", "p.txt", "--poses-dir",
                                                       "rgbd"], "refused", ["p.txt"], setup=_rgbd),
        Case("track --mesh m.obj", ["track", "--rgbd", "rgbd", "-o", "p.txt", "--mesh", "m.obj"], "refused",
             ["p.txt", "m.obj"], setup=_rgbd),
        Case("track into a read-only folder", ["track", "--rgbd", "rgbd", "-o", "ro/p.txt"], "refused",
             ["ro/p.txt"], setup=lambda d: (_rgbd(d), _readonly_folder(d))),
        Case("track an empty folder", ["track", "--rgbd", "scene", "-o", "p.txt"], "refused", ["p.txt"]),
        Case("track --depth-scale 0", ["track", "--rgbd", "rgbd", "-o", "p.txt", "--depth-scale", 0], "refused",
             ["p.txt"], setup=_rgbd),
        Case("fuse --track -o a link to a depth frame", ["fuse", "--rgbd", "rgbd", "--track", "-o", "m.ply",
                                                         "--overwrite"], "refused",
             setup=lambda d: (_rgbd(d), os.link(d / "rgbd" / "frame-000000.depth.png", d / "m.ply"))),
        Case("fuse --track without --rgbd", ["fuse", "--depths", "depths", "--cameras", "depths/cameras.json",
                                             "--track", "-o", "m.ply"], "refused", ["m.ply"], setup=_depths),
        # ----- rigs: calibrate, rectify, match --confidence
        Case("calibrate --square 0", ["calibrate", "--left", "L*.png", "--right", "R*.png", "--square", 0, "-o",
                                      "rig.yaml"], "refused", ["rig.yaml"]),
        Case("calibrate --board 9by6", ["calibrate", "--left", "left.png", "--right", "right.png", "--board", "9by6",
                                        "--square", 0.025, "-o", "rig.yaml"], "refused", ["rig.yaml"]),
        Case("calibrate -o rig.txt", ["calibrate", "--left", "left.png", "--right", "right.png", "--square", 0.025,
                                      "-o", "rig.txt"], "refused", ["rig.txt"]),
        Case("calibrate: pattern matching nothing", ["calibrate", "--left", "L*.png", "--right", "R*.png",
                                                     "--square", 0.025, "-o", "rig.yaml"], "refused", ["rig.yaml"]),
        Case("calibrate: no board in the images", ["calibrate", "--left", "left.png", "--right", "right.png",
                                                   "--square", 0.025, "-o", "rig.yaml"], "refused", ["rig.yaml"]),
        Case("calibrate -o a link to a left image", ["calibrate", "--left", "left.png", "--right", "right.png",
                                                     "--square", 0.025, "-o", "rig.yaml", "--overwrite"], "refused",
             setup=lambda d: os.link(d / "left.png", d / "rig.yaml")),
        Case("rectify -o the inputs' folder (--overwrite)", ["rectify", "left.png", "right.png", "-o", ".",
                                                             "--overwrite"], "refused"),
        Case("rectify -o a file", ["rectify", "left.png", "right.png", "-o", "precious.pfm"], "refused"),
        Case("rectify into a read-only folder", ["rectify", "left.png", "right.png", "-o", "ro/rect"], "refused",
             ["ro/rect"], setup=_readonly_folder),
        Case("rectify --rig garbage", ["rectify", "left.png", "right.png", "--rig", "calib.txt", "-o", "rect"],
             "refused", ["rect"]),
        Case("match --confidence c.png", [*M, "-o", "d.pfm", "--ndisp", 16, "--confidence", "c.png"], "refused",
             ["d.pfm", "c.png"]),
        Case("match --confidence names -o", [*M, "-o", "d.pfm", "--ndisp", 16, "--confidence", "./d.pfm"],
             "refused", ["d.pfm"]),
        # ----- render
        Case("render a mesh", ["render", "cube.ply", "-o", "v.png", "--depth", "v.pfm"], "accepted",
             ["v.png", "v.pfm"], setup=_cube, check=_is_pfm("v.pfm")),
        Case("render -o a link to the model", ["render", "cube.ply", "-o", "v.png", "--overwrite"], "refused",
             setup=lambda d: (_cube(d), os.link(d / "cube.ply", d / "v.png"))),
        Case("render --depth d.png", ["render", "cube.ply", "-o", "v.png", "--depth", "d.png"], "refused",
             ["v.png", "d.png"], setup=_cube),
        Case("render a PLY that is not one", ["render", "precious.pfm", "-o", "v.png"], "refused", ["v.png"]),
        Case("render into a read-only folder", ["render", "cube.ply", "-o", "ro/v.png"], "refused", ["ro/v.png"],
             setup=lambda d: (_cube(d), _readonly_folder(d))),
        Case("render --size 0x0", ["render", "cube.ply", "-o", "v.png", "--size", "0x0"], "refused", ["v.png"],
             setup=_cube),
        # ----- values that pass a range check but mean nothing, and options of another mode
        Case("16-bit PNG --scale 0.001 (every value rounds to 0)", [*M, "-o", "d.png", "--ndisp", 16, "--scale",
                                                                    0.001], "refused", ["d.png"]),
        Case("--scale nan", [*M, "-o", "d.pfm", "--ndisp", 16, "--scale", "nan"], "refused", ["d.pfm"]),
        Case("--roi reaching outside the image", [*M, "-o", "d.pfm", "--ndisp", 16, "--roi", -5, 0, 10, 10],
             "refused", ["d.pfm"]),
        Case("--tile abc", [*M, "-o", "d.pfm", "--ndisp", 16, "--tile", "abc"], "refused", ["d.pfm"]),
        Case("eval PRED GT --compare opencv-bm", ["eval", "gt.pfm", "gt.pfm", "--compare", "opencv-bm"], "refused"),
        Case("track --voxel-size 1e-9 (memory)", ["track", "--rgbd", "rgbd", "-o", "p.txt", "--voxel-size", 1e-9],
             "refused", ["p.txt"], setup=_rgbd),
        Case("fuse --images folder without the images", ["fuse", "--depths", "depths", "--cameras",
                                                         "depths/cameras.json", "-o", "m.ply", "--images", "noimg"],
             "refused", ["m.ply"], setup=lambda d: (_depths(d), (d / "noimg").mkdir())),
        # ----- damaged or odd inputs found by a later audit
        Case("truncated TIFF (decoder messages)", [*M[:2], "cut.tif", "-o", "d.pfm", "--ndisp", 16], "refused",
             ["d.pfm"], setup=_cut_tiff),
        Case("-o is a dangling link", [*M, "-o", "dangling.pfm", "--ndisp", 16], "refused",
             setup=lambda d: os.symlink(d / "nowhere.pfm", d / "dangling.pfm")),
        Case("match --gt without a known pixel", [*M, "-o", "d.pfm", "--ndisp", 16, "--gt", "nan.npy"], "refused",
             ["d.pfm"], setup=lambda d: np.save(d / "nan.npy", np.full((60, 96), np.nan, np.float32))),
        Case("eval --confidence all NaN", ["eval", "gt.pfm", "gt.pfm", "--confidence", "nan.npy"], "refused",
             setup=lambda d: np.save(d / "nan.npy", np.full((60, 96), np.nan, np.float32))),
        Case("--rig a ROS camera_info YAML", [*M, "-o", "d.pfm", "--rig", "ros.yaml"], "refused", ["d.pfm"],
             setup=lambda d: (d / "ros.yaml").write_text("image_width: 96\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                                                         "  data: [100, 0, 48, 0, 100, 30, 0, 0, 1]\n")),
        Case("track -o p.ply (a text trajectory)", ["track", "--rgbd", "rgbd", "-o", "p.ply"], "refused", ["p.ply"],
             setup=_rgbd),
        Case("fuse --depths with a folder named x.pfm", ["fuse", "--depths", "depths", "--cameras",
                                                          "depths/cameras.json", "-o", "m.ply"], "refused", ["m.ply"],
             setup=lambda d: (_depths(d), (d / "depths" / "x.pfm").mkdir())),
        Case("fuse --depths with an all-NaN depth map", ["fuse", "--depths", "depths", "--cameras",
                                                         "depths/cameras.json", "-o", "m.ply"], "refused", ["m.ply"],
             setup=_nan_depth),
    ]


def _cut_tiff(d):
    import cv2

    ok, buf = cv2.imencode(".tif", cv2.imread(str(d / "right.png"), cv2.IMREAD_UNCHANGED))
    (d / "cut.tif").write_bytes(buf.tobytes()[: int(len(buf) * 0.7)])


def _nan_depth(d):
    from stereo.io.disparity import write_pfm

    _depths(d)
    last = sorted((d / "depths").glob("*.pfm"))[-1]
    last.unlink()
    write_pfm(last, np.full((72, 96), np.nan, np.float32))


def _big_pair(d):
    import imageio.v3 as iio

    a = (np.random.default_rng(1).random((900, 1200)) * 255).astype(np.uint8)
    iio.imwrite(d / "big_l.png", a)
    iio.imwrite(d / "big_r.png", np.roll(a, -20, axis=1))


def _rgbd(d):
    """A tiny 7-Scenes-style folder: two depth frames of a wall with colour and intrinsics."""
    import imageio.v3 as iio

    (d / "rgbd").mkdir()
    np.savetxt(d / "rgbd" / "camera-intrinsics.txt", np.array([[50.0, 0, 32], [0, 50.0, 24], [0, 0, 1]]))
    for i in range(2):
        iio.imwrite(d / "rgbd" / f"frame-{i:06d}.depth.png", np.full((48, 64), 1000 + 10 * i, np.uint16))
        iio.imwrite(d / "rgbd" / f"frame-{i:06d}.color.png", np.full((48, 64, 3), 128, np.uint8))


def _cube(d):
    from stereo.io.ply import write_ply

    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int32)
    write_ply(d / "cube.ply", v, faces=f)


def _swapped_pfm() -> bytes:
    d = np.random.default_rng(0).uniform(1, 60, (60, 96)).astype(np.float32)
    return b"Pf\n96 60\n1\n" + np.ascontiguousarray(d[::-1], "<f4").tobytes()  # says big-endian, is little


def _traversal_par(d):
    import imageio.v3 as iio

    iio.imwrite(d / "secret.png", np.zeros((72, 96), np.uint8))
    k, r = "100 0 48 0 100 36 0 0 1", "1 0 0 0 1 0 0 0 1"
    (d / "scene" / "x_par.txt").write_text(f"2\nview0.png {k} {r} 0 0 0\n../secret.png {k} {r} 1 0 0\n")


def _twins(d):
    import imageio.v3 as iio

    from stereo.io.cameras import read_cameras, write_cameras_json

    cams = list(read_cameras(d / "scene" / "cameras.json").values())
    (d / "twins").mkdir()
    iio.imwrite(d / "twins" / "a.png", np.zeros((72, 96), np.uint8))
    iio.imwrite(d / "twins" / "a.jpg", np.zeros((72, 96), np.uint8))
    write_cameras_json(d / "twins" / "c.json", {"a.png": cams[0], "a.jpg": cams[1]})


def _nested(d):
    from stereo.io.cameras import read_cameras, write_cameras_json

    cams = read_cameras(d / "scene" / "cameras.json")
    (d / "nested").mkdir()
    out = {}
    for i, (n, c) in enumerate(cams.items()):
        (d / "nested" / f"cam{i}").mkdir()
        shutil.copy(d / "scene" / n, d / "nested" / f"cam{i}" / "0001.png")
        out[f"cam{i}/0001.png"] = c
    write_cameras_json(d / "nested" / "c.json", out)


def _depths(d):
    from stereo.geometry.synthetic import make_scene
    from stereo.io.cameras import write_cameras_json
    from stereo.io.disparity import write_pfm

    s = make_scene(views=3, width=96, height=72)
    (d / "depths").mkdir(exist_ok=True)
    for k, z in s.depths.items():
        write_pfm(d / "depths" / (Path(k).stem + ".pfm"), np.where(np.isfinite(z), z, np.inf).astype(np.float32))
    write_cameras_json(d / "depths" / "cameras.json", {k: s.cameras[k] for k in s.depths})


def kill_trials(template: Path, env, tries: int = 11) -> dict:
    """SIGKILL an --overwrite run with four outputs at spread-out times (most inside the write phase):
    afterwards the outputs must be all old or all new, never a mix, and the next run removes any temporary."""
    outs = ["d.pfm", "z.pfm", "c.ply", "p.png"]
    args = ["match", "left.png", "right.png", "-o", "d.pfm", "--calib", "calib.txt", "--depth", "z.pfm", "--ply",
            "c.ply", "--preview", "p.png", "--overwrite", "-q"]
    d = Path(tempfile.mkdtemp(prefix="stereo-robust-kill-"))
    mixes = leftovers = 0
    states = []
    try:
        shutil.copytree(template, d, dirs_exist_ok=True)
        cmd = [*_UNPRIVILEGED, sys.executable, "-m", "cli.main", *args]
        subprocess.run(cmd, cwd=d, env=env, capture_output=True, timeout=TIMEOUT)  # the first outputs
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=d, env=env, capture_output=True, timeout=TIMEOUT)
        total = time.perf_counter() - t0
        import imageio.v3 as iio

        left = iio.imread(d / "left.png")
        for i in range(tries):
            iio.imwrite(d / "right.png", np.roll(left, -(5 + i), axis=1))  # new outputs differ from the old
            old = {o: hashlib.sha256((d / o).read_bytes()).hexdigest() for o in outs}
            proc = subprocess.Popen(cmd, cwd=d, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(total * (0.5 + 0.6 * i / max(1, tries - 1)))  # the second half of the run, the writes
            proc.kill()
            proc.wait()
            new = {o: hashlib.sha256((d / o).read_bytes()).hexdigest() if (d / o).exists() else None for o in outs}
            changed = [o for o in outs if new[o] != old[o]]
            states.append("new" if len(changed) == len(outs) else "old" if not changed else "MIX")
            mixes += 0 < len(changed) < len(outs) or None in new.values()
        subprocess.run(cmd, cwd=d, env=env, capture_output=True, timeout=TIMEOUT)
        leftovers = len([p for p in d.rglob(".*") if ".stereo-tmp" in p.name])
    finally:
        shutil.rmtree(d, ignore_errors=True)
    problems = ([f"{mixes} runs left a mix of old and new outputs"] if mixes else []) + \
        ([f"{leftovers} temporaries left after the next run"] if leftovers else [])
    return dict(name=f"SIGKILL at {tries} times around the end of an --overwrite run with 4 outputs",
                command="stereo " + " ".join(args) + "  (killed)", expect="all old or all new", rc="-9",
                message="outputs after each kill: " + " ".join(states), seconds=0.0, problems=problems)


# ----------------------------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(REPO / "docs" / "robustness.md"))
    ap.add_argument("--check", action="store_true", help="print the summary only")
    ap.add_argument("--only", default=None, metavar="TEXT",
                    help="run only the cases whose name contains TEXT (implies --check)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    env = dict(os.environ, PYTHONPATH=str(REPO))
    template = Path(tempfile.mkdtemp(prefix="stereo-robust-template-"))
    try:
        base_inputs(template)
        rows = []
        for c in cases():
            if args.only is not None and args.only not in c.name:
                continue
            r = run_case(c, template, env)
            rows.append(r)
            print(f"{'ok ' if not r['problems'] else 'BAD'} {r['name']}: exit {r['rc']} {r['message'][:90]}"
                  f"{'  <- ' + '; '.join(r['problems']) if r['problems'] else ''}", file=sys.stderr)
        if args.only is not None:
            args.check = True
        else:
            r = kill_trials(template, env)
            rows.append(r)
            print(f"{'ok ' if not r['problems'] else 'BAD'} {r['name']}: {r['message']}", file=sys.stderr)
    finally:
        shutil.rmtree(template, ignore_errors=True)
    n_tb = sum("traceback" in r["problems"] for r in rows)
    n_hang = sum("hang" in r["problems"] for r in rows)
    n_lost = sum(any(p.startswith("lost") for p in r["problems"]) for r in rows)
    n_bad = sum(bool(r["problems"]) for r in rows)
    summary = (f"{len(rows)} cases: {n_tb} tracebacks, {n_hang} hangs, {n_lost} lost files, "
               f"{n_bad - n_tb - n_hang - n_lost} other failures (silent wrong outputs, missing errors, leftovers)")
    print(summary)
    if not args.check:
        uid = ("root without the capabilities that bypass file permissions (setpriv)" if _UNPRIVILEGED
               else "root (permission bits do not bind it)" if hasattr(os, "getuid") and os.getuid() == 0
               else "a user")
        lines = [
            "# What `stereo` refuses, and how",
            "",
            "Generated by `python docs/make_robustness.py` (do not edit): every case runs the command line in a "
            "fresh folder next to a file that must survive, with a time limit of "
            f"{TIMEOUT:.0f} s. Expected: *refused* = exit 1 (a library error) or 2 (a usage error) with one "
            "line naming the problem and no output written; *accepted* / *warned* = exit 0 with valid outputs "
            "(and a one-line warning for a degenerate result). Every case is also checked for tracebacks, hangs, "
            "existing files lost or changed, and temporaries left behind.",
            "",
            f"**{summary}.** Run as {uid}.",
            "",
            "| case | expected | exit | what the user sees | verdict |",
            "|---|---|---|---|---|",
        ]
        for r in rows:
            msg = r["message"].replace("|", "\\|").replace(str(Path(tempfile.gettempdir())), "/tmp")
            msg = re.sub(r"\b\d+\.\d+ s\b", "T s", msg)  # timings vary between runs
            verdict = "ok" if not r["problems"] else "**" + "; ".join(r["problems"]) + "**"
            lines.append(f"| {r['name']} | {r['expect']} | {r['rc']} | {msg} | {verdict} |")
        lines += ["", "Commands (run in the case's folder):", ""]
        for r in rows:
            lines.append(f"- {r['name']}: `{r['command']}`")
        Path(args.out).write_text("\n".join(lines) + "\n")
        print(f"wrote {args.out}")
    return 1 if n_bad else 0


if __name__ == "__main__":
    sys.exit(main())
