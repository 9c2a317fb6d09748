"""Scale: tiled matching in bounded memory and Dask batches, measured against the untiled run and OpenCV.

Every run of a matcher is its own process; its peak resident memory is the OS's (``wait4`` rusage of the
child, which includes the interpreter, imports and numba's compiled code). Times are the matcher call alone
(after a small warm-up call in the same process, so compilation is not counted).

    --big       3000x2000 (MiddEval3 Shelves upscaled, disparities < 256) with 256 disparities: untiled
                (tile=False), tiled automatically under --max-memory (default 2.5G), OpenCV SGBM MODE_HH
    --huge      12000x8000 (the 3000x2000 pair as a 4x4 mosaic) with 256 disparities, tiled under
                --huge-memory (default 3G): time and peak
    --seams     every shared Middlebury 2005/2006 and MiddEval3 scene, untiled against 128x128 tiles:
                % of pixels within 1 px (and identical), benchmark score of each
    --dask      `stereo eval --dataset middlebury2005_2006` serial against --scheduler processes: same table?
                wall times side by side
    --project   per-tile times of the 3000x2000 run and a simulated time against the number of workers
    --memory-model  bytes per pixel and disparity of each preset (peak RSS slope between 16 and 64 disparities)
    --narrow    per-tile disparity ranges from a coarse pass (an experiment, not in the library): mean ndisp,
                time and agreement on the 3000x2000 pair (400-row bands), scores on MiddEval3 (128x128 tiles)

Usage: python bench/bench_scale.py [--data DIR] [--big] [--huge] [--seams] [--dask] [--project] [--memory-model]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import REPO, data_dir  # noqa: E402

GIB = 2.0 ** 30

# child process: match one pair, print the call's seconds and the result summary as JSON
CHILD = r"""
import json, sys, time
sys.path.insert(0, {repo!r})
import numpy as np
spec = json.loads(sys.argv[1])
if spec["method"] == "opencv":
    import cv2
    from stereo.io.images import read_image
    from stereo.pipelines.baselines import opencv_sgbm
    l, r = read_image(spec["left"], keep_8bit=True), read_image(spec["right"], keep_8bit=True)
    opencv_sgbm(l[:64, :400], r[:64, :400], ndisp=spec["ndisp"])
    t = time.perf_counter()
    d = opencv_sgbm(l, r, ndisp=spec["ndisp"])
    t = time.perf_counter() - t
    info = {{}}
else:
    import stereo
    from stereo.io.images import read_image
    kw = spec["kw"]
    small_l = read_image(spec["left"])[:96, :400]
    small_r = read_image(spec["right"])[:96, :400]
    stereo.match(small_l, small_r, ndisp=spec["ndisp"], preset=kw.get("preset", "default"), tile=False)
    stereo.match(small_l, small_r, ndisp=spec["ndisp"], preset=kw.get("preset", "default"), tile="48x400")
    del small_l, small_r
    t = time.perf_counter()
    res = stereo.match(spec["left"], spec["right"], ndisp=spec["ndisp"], **kw)
    t = time.perf_counter() - t
    d = res.disparity
    info = {{k: res.options.get(k) for k in ("tiles", "tile", "margin", "max_memory") if k in res.options}}
    info["timings"] = res.timings
if spec.get("save"):
    np.save(spec["save"], d)
print(json.dumps(dict(seconds=t, valid=float(np.isfinite(d).mean()), **info)))
"""


def run_child_rss(spec: dict) -> dict:
    """Run one matcher in a new process: its JSON line plus ``peak_gib``, the child's own peak RSS from
    ``os.wait4``."""

    code = CHILD.format(repo=str(REPO))
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        pid = os.fork()
        if pid == 0:  # child: exec the matcher with stdout/stderr to the files
            os.dup2(out.fileno(), 1)
            os.dup2(err.fileno(), 2)
            os.execv(sys.executable, [sys.executable, "-c", code, json.dumps(spec)])
        _, status, ru = os.wait4(pid, 0)
        out.seek(0)
        err.seek(0)
        text, etext = out.read(), err.read()
    if os.waitstatus_to_exitcode(status):
        lines = etext.strip().splitlines()
        raise RuntimeError(lines[-1] if lines else f"exit status {status}")
    res = json.loads(text.strip().splitlines()[-1])
    res["peak_gib"] = ru.ru_maxrss * 1024 / GIB
    return res


def make_pair(data: Path, folder: Path, width: int, height: int, mosaic: int = 1) -> tuple[Path, Path]:
    """MiddEval3 Shelves (quarter size, disparities < 60) resized to width x height (disparities scale by
    the width factor: < 256 at 3000 wide), optionally tiled ``mosaic`` x ``mosaic`` times."""
    import cv2

    scene = data / "middlebury2014_evalQ" / "trainingQ" / "Shelves"
    paths = []
    for name in ("im0", "im1"):
        p = folder / f"{name}_{width * mosaic}x{height * mosaic}.png"
        if not p.exists():
            img = cv2.imread(str(scene / f"{name}.png"), cv2.IMREAD_COLOR)
            big = cv2.resize(img, (width, height), interpolation=cv2.INTER_CUBIC)
            if mosaic > 1:
                big = np.tile(big, (mosaic, mosaic, 1))
            cv2.imwrite(str(p), big, [cv2.IMWRITE_PNG_COMPRESSION, 1])
            del img, big
        paths.append(p)
    return paths[0], paths[1]


def big(data: Path, folder: Path, max_memory: str) -> dict:
    left, right = make_pair(data, folder, 3000, 2000)
    print(f"\n3000x2000 (Shelves upscaled), 256 disparities, preset default; one process per run")
    print(f"{'run':<40}{'s':>8}{'peak GiB':>10}{'vs untiled':>12}  tiles")
    base = dict(left=str(left), right=str(right), ndisp=256)
    rows = {}
    save = {k: str(folder / f"big_{k}.npy") for k in ("untiled", "tiled")}
    for name, spec in (("untiled", dict(base, method="ours", kw=dict(tile=False), save=save["untiled"])),
                       ("tiled", dict(base, method="ours", kw=dict(max_memory=max_memory), save=save["tiled"])),
                       ("opencv", dict(base, method="opencv"))):
        try:
            rows[name] = r = run_child_rss(spec)
        except RuntimeError as e:
            print(f"{name:<40} failed: {e}")
            continue
        label = {"untiled": "stereo default, untiled (tile=False)",
                 "tiled": f"stereo default, --max-memory {max_memory}",
                 "opencv": "OpenCV StereoSGBM MODE_HH"}[name]
        ratio = r["seconds"] / rows["untiled"]["seconds"] if "untiled" in rows else float("nan")
        tiles = f"{r.get('tiles', '')} x {r.get('tile', '')} margin {r.get('margin', '')}" if r.get("tiles") else ""
        print(f"{label:<40}{r['seconds']:8.2f}{r['peak_gib']:10.2f}{ratio:12.3f}  {tiles}")
    if all(os.path.exists(p) for p in save.values()):
        a, b = np.load(save["untiled"]), np.load(save["tiled"])
        both_nan = np.isnan(a) & np.isnan(b)
        print(f"tiled vs untiled: {100 * np.mean((np.abs(a - b) <= 1) | both_nan):.2f} % within 1 px, "
              f"{100 * np.mean((a == b) | both_nan):.2f} % identical")
    return rows


def huge(data: Path, folder: Path, max_memory: str) -> None:
    left, right = make_pair(data, folder, 3000, 2000, mosaic=4)
    print(f"\n12000x8000 (the 3000x2000 pair as a 4x4 mosaic), 256 disparities, --max-memory {max_memory}")
    spec = dict(left=str(left), right=str(right), ndisp=256, method="ours", kw=dict(max_memory=max_memory))
    r = run_child_rss(spec)
    print(f"time {r['seconds']:.1f} s, peak RSS {r['peak_gib']:.2f} GiB, {r.get('tiles')} tiles of {r.get('tile')} "
          f"(margin {r.get('margin')}), valid {100 * r['valid']:.1f} %; stages "
          + ", ".join(f"{k} {v:.1f} s" for k, v in r.get("timings", {}).items()))


def seams(data: Path, tile: str = "128x128") -> None:
    import stereo
    from stereo.evaluate.datasets import find_scenes
    from stereo.evaluate.metrics import evaluate_regions

    scenes = [s for s in find_scenes(data / "middlebury2005_2006") + find_scenes(data / "middlebury2014_evalQ")]
    print(f"\nseams: untiled against {tile} tiles (preset default), every shared 2005/2006 and MiddEval3 scene")
    print(f"{'scene':<34}{'within 1 px %':>14}{'identical %':>13}{'score untiled':>15}{'score tiled':>13}{'diff':>7}")
    worst = (100.0, 0.0)
    for sc in scenes:
        sc.load()
        a = stereo.match(sc.left, sc.right, ndisp=sc.ndisp, min_disp=sc.min_disp, tile=False).disparity
        b = stereo.match(sc.left, sc.right, ndisp=sc.ndisp, min_disp=sc.min_disp, tile=tile).disparity
        nan2 = np.isnan(a) & np.isnan(b)
        within = 100 * np.mean((np.abs(a - b) <= 1) | nan2)
        same = 100 * np.mean((a == b) | nan2)
        sa = evaluate_regions(a, sc.gt, sc.masks)
        sb = evaluate_regions(b, sc.gt, sc.masks)
        region = "nonocc" if "nonocc" in sa else next(iter(sa))
        va, vb = sa[region][sc.metric], sb[region][sc.metric]
        worst = (min(worst[0], within), max(worst[1], abs(va - vb)))
        print(f"{sc.name:<34}{within:14.2f}{same:13.2f}{va:15.2f}{vb:13.2f}{vb - va:7.2f}")
    print(f"worst: {worst[0]:.2f} % within 1 px (target >= 99.5), largest score change {worst[1]:.2f} (target <= 0.1)")


def dask_eval(data: Path) -> None:
    root = data / "middlebury2005_2006"
    print(f"\n`stereo eval --dataset {root.name}`: serial against --scheduler processes (same machine)")
    out = {}
    for sched in ("threads", "processes"):
        cmd = [sys.executable, "-m", "cli.main", "eval", "--dataset", str(root), "--format", "csv", "--quiet",
               "--scheduler", sched]
        t = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)))
        wall = time.perf_counter() - t
        if r.returncode:
            print(f"{sched}: failed: {r.stderr.strip().splitlines()[-1]}")
            return
        out[sched] = (r.stdout, wall)
    strip = [_without_times(out[s][0]) for s in ("threads", "processes")]
    print(f"wall time: threads {out['threads'][1]:.1f} s, processes {out['processes'][1]:.1f} s "
          f"({os.cpu_count()} cores); tables {'identical' if strip[0] == strip[1] else 'DIFFER'} "
          f"(every column but time_s)")


def _without_times(csv_text: str) -> list[list[str]]:
    import csv
    import io

    rows = list(csv.reader(io.StringIO(csv_text)))
    if not rows:
        return rows
    keep = [i for i, h in enumerate(rows[0]) if h != "time_s"]
    return [[r[i] for i in keep] for r in rows]


def project(data: Path, folder: Path) -> None:
    """Measured per-tile times of the 3000x2000 pair (tiles of ~0.5 GiB) and, from them, a simulated wall
    time on k workers (greedy list scheduling in task order, plus the measured serial stitch/refine)."""
    import stereo
    from stereo.io.images import read_image

    left, right = make_pair(data, folder, 3000, 2000)
    lf, rt = read_image(left, keep_8bit=True), read_image(right, keep_8bit=True)
    times = []
    last = [time.perf_counter()]

    def prog(done, total, label):
        now = time.perf_counter()
        if done:
            times.append(now - last[0])
        last[0] = now

    stereo.match(lf[:96, :400], rt[:96, :400], ndisp=256, tile="48x400")
    res = stereo.match(lf, rt, ndisp=256, max_memory="1.5G", progress=prog)
    serial = res.timings["total"] - res.timings["tiles"]
    print(f"\nprojection (a simulation from measured per-tile times, not a cluster run): 3000x2000, 256 "
          f"disparities, {len(times)} tiles of {res.options['tile']}, per tile {np.mean(times):.2f} s "
          f"(min {min(times):.2f}, max {max(times):.2f}); serial part (range, stitch, refine) {serial:.2f} s")
    print(f"{'workers':>8}{'simulated s':>13}{'speed-up':>10}")
    t1 = None
    for k in (1, 2, 4, 8, 16, 32):
        load = [0.0] * k
        for t in times:
            i = int(np.argmin(load))
            load[i] += t
        total = max(load) + serial
        t1 = t1 or total
        print(f"{k:8d}{total:13.2f}{t1 / total:10.2f}")


def _narrowed(plan, lf, rt, md, nd, f):
    """The plan's tiles with ranges from a coarse match at 1/f size: the 1st..99th percentile of the coarse
    disparities in the tile's outer box, widened by 15 % of the span plus 3 coarse pixels, rounded out to 8."""
    import dataclasses
    import math

    import cv2

    import stereo

    def small(im):
        return cv2.resize(np.asarray(im, np.float32), (round(im.shape[1] / f), round(im.shape[0] / f)),
                          interpolation=cv2.INTER_AREA)

    c = stereo.match(small(lf), small(rt), min_disp=md // f, ndisp=max(8, math.ceil(nd / f)), preset="fast",
                     tile=False).disparity
    out = []
    for t in plan.tiles:
        (R0, R1), (C0, C1) = t.outer_rows, t.outer_cols
        blk = c[R0 // f:max(R0 // f + 1, R1 // f), C0 // f:max(C0 // f + 1, C1 // f)]
        v = blk[np.isfinite(blk)]
        if v.size < 0.2 * blk.size:
            out.append(t)
            continue
        lo, hi = np.percentile(v, [1, 99]) * f
        m = 0.15 * (hi - lo) + 3 * f
        lo, hi = max(md, 8 * math.floor((lo - m) / 8)), min(md + nd, 8 * math.ceil((hi + m) / 8))
        out.append(dataclasses.replace(t, min_disp=int(lo), ndisp=int(max(8, hi - lo))))
    return dataclasses.replace(plan, tiles=out)


def _tiled_run(lf, rt, md, nd, tile, narrow, f):
    from stereo.pipelines import tiled
    from stereo.pipelines.match import PRESETS, refine_disparity

    opts = dict(PRESETS["default"], optimizer="sgm", paths=4, speckle_range=2.0, fill=False)
    plan = tiled.plan_tiles(lf.shape[0], lf.shape[1], md, nd, opts, tile=tile)
    t = time.perf_counter()
    if narrow:
        plan = _narrowed(plan, lf, rt, md, nd, f)
    d, _ = tiled.match_tiled(lf, rt, plan, dict(preset="default"))
    d = refine_disparity(d, left=lf, speckle_size=opts["speckle_size"], median=opts["median"])
    return d, time.perf_counter() - t, float(np.mean([x.ndisp for x in plan.tiles]))


def narrow(data: Path, folder: Path) -> None:
    import stereo
    from stereo.evaluate.datasets import find_scenes
    from stereo.evaluate.metrics import evaluate_regions
    from stereo.io.images import read_image

    left, right = make_pair(data, folder, 3000, 2000)
    lf, rt = read_image(left, keep_8bit=True), read_image(right, keep_8bit=True)
    stereo.match(lf[:96, :400], rt[:96, :400], ndisp=64, tile="48x400")
    print("\nper-tile ranges from a coarse pass (1/8 size) against the global range, 3000x2000, 256 disparities, "
          "400-row bands")
    maps = []
    for nar in (False, True):
        d, t, mnd = _tiled_run(lf, rt, 0, 256, "400x3000", nar, 8)
        maps.append(d)
        print(f"{'narrowed' if nar else 'global  '}: {t:.1f} s, mean ndisp per tile {mnd:.0f}")
    a, b = maps
    print(f"narrowed vs global: {100 * np.mean((np.abs(a - b) <= 1) | (np.isnan(a) & np.isnan(b))):.2f} % within 1 px")
    print(f"{'MiddEval3 (128x128)':<24}{'ndisp':>6}{'bad-2 global':>14}{'narrowed':>10}{'mean nd':>9}")
    for s in find_scenes(data / "middlebury2014_evalQ"):
        s.load()
        row = []
        for nar in (False, True):
            d, t, mnd = _tiled_run(s.left, s.right, s.min_disp, s.ndisp, "128x128", nar, 2)
            m = evaluate_regions(d, s.gt, s.masks)
            row.append((m["nonocc" if "nonocc" in m else next(iter(m))][s.metric], mnd))
        print(f"{s.name:<24}{s.ndisp:6d}{row[0][0]:14.2f}{row[1][0]:10.2f}{row[1][1]:9.0f}")


def memory_model(folder: Path, data: Path) -> None:
    left, right = make_pair(data, folder, 3000, 2000)
    print("\nmemory model: peak RSS above the process before the call, 1000x1000 crop, 16 and 64 disparities")
    print(f"{'preset':<10}{'B/(px*disp)':>12}{'B/px':>8}")
    code = r"""
import sys, json, resource, gc
sys.path.insert(0, {repo!r})
import stereo
from stereo.io.images import read_image
l = read_image({l!r})[:1000, :1000]; r = read_image({r!r})[:1000, :1000]
stereo.match(l[:64, :128], r[:64, :128], ndisp=16, preset={p!r}, tile=False)
gc.collect(); base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
stereo.match(l, r, ndisp={d}, preset={p!r}, tile=False)
print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - base))
"""
    for preset in ("fast", "default", "quality", "local"):
        extra = {}
        for d in (16, 64):
            src = code.format(repo=str(REPO), l=str(left), r=str(right), p=preset, d=d)
            extra[d] = int(subprocess.run([sys.executable, "-c", src], capture_output=True, text=True,
                                          check=True).stdout.split()[-1])
        slope = (extra[64] - extra[16]) / (1e6 * 48)
        print(f"{preset:<10}{slope:12.2f}{(extra[16] - slope * 16e6) / 1e6:8.1f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=None)
    ap.add_argument("--work", default=None, help="folder for the generated large pairs (default: a temp folder)")
    ap.add_argument("--big", action="store_true")
    ap.add_argument("--max-memory", default="2.5G", help="budget of the tiled 3000x2000 run")
    ap.add_argument("--huge", action="store_true")
    ap.add_argument("--huge-memory", default="3G", help="budget of the 12000x8000 run")
    ap.add_argument("--seams", action="store_true")
    ap.add_argument("--dask", action="store_true")
    ap.add_argument("--project", action="store_true")
    ap.add_argument("--memory-model", action="store_true")
    ap.add_argument("--narrow", action="store_true")
    args = ap.parse_args()
    data = data_dir(args.data)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.work) if args.work else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        if args.memory_model:
            memory_model(folder, data)
        if args.big:
            big(data, folder, args.max_memory)
        if args.project:
            project(data, folder)
        if args.seams:
            seams(data)
        if args.narrow:
            narrow(data, folder)
        if args.dask:
            dask_eval(data)
        if args.huge:
            huge(data, folder, args.huge_memory)


if __name__ == "__main__":
    main()
