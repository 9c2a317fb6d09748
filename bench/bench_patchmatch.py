"""Slanted-plane PatchMatch (`preset="patchmatch"`) against OpenCV StereoSGBM MODE_HH and our SGM presets,
measured in one run on the same inputs (every method dense: invalid pixels filled, each its own way).

1. Accuracy (`stereo.evaluate.evaluate_dataset`, the figures `stereo eval --dataset` prints): Middlebury v2
   bad-1 nonocc / all / disc for Tsukuba, Venus, Teddy and the average of the nine cells (published for
   PatchMatch Stereo, Bleyer et al. 2011: Tsukuba 2.09 / 2.33 / 9.31, Venus 0.21 / 0.39 / 2.62, Teddy
   2.99 / 8.16 / 9.62); MiddEval3 training quarter size bad-2 nonocc (average of the scenes); Middlebury
   2005/2006 third size bad-1 nonocc; KITTI 2012/2015 samples D1 nonocc.
2. Speed: Teddy (450 x 375, 64 disparities) warm, wall and CPU seconds of PatchMatch and of HH, and the ratio.
3. Growth: wall and CPU time of PatchMatch and HH on Teddy resized to 0.25, 1 and 2 MP (disparity range
   scaled with the width), per megapixel; PatchMatch with one full-size iteration and a 15 x 15 window
   (``GROWTH_KW``) so the table finishes on a shared machine: the question is how the time grows.
4. Memory: peak resident memory of PatchMatch on a 3000 x 2000 pair in a subprocess (one iteration, one
   scale and a 5 x 5 window, so it ends quickly: the buffers, which are all the memory there is, do not
   depend on those settings).

Usage: python bench/bench_patchmatch.py [--data DIR] [--methods opencv-sgbm,default,quality,patchmatch]
                                        [--datasets v2,2014,2005,kitti] [--scenes GLOB,...] [--skip-speed] [--skip-growth]
                                        [--skip-memory]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import REPO, data_dir  # noqa: E402

DATASETS = {"v2": ["middlebury_v2eval"], "2014": ["middlebury2014_evalQ"], "2005": ["middlebury2005_2006"],
            "kitti": ["kitti2012", "kitti2015"]}
PUBLISHED_PMS = {"tsukuba": (2.09, 2.33, 9.31), "venus": (0.21, 0.39, 2.62), "teddy": (2.99, 8.16, 9.62)}
DEFAULT_METHODS = "opencv-sgbm,default,quality,patchmatch"
GROWTH_KW = dict(iterations=1, window=15)


def _rows(root, folders, methods, patterns=None):
    from stereo.evaluate import evaluate_dataset
    from stereo.evaluate.datasets import find_scenes

    scenes = []
    for f in folders:
        if (root / f).is_dir():
            scenes += find_scenes(root / f)
    if patterns:
        from stereo.evaluate.run import select_scenes

        scenes = select_scenes(scenes, patterns)
    if not scenes:
        return []

    def tick(scene, rows):
        print(f"  {scene.name}: " + ", ".join(f"{r['method']} {r['value']:.2f}" for r in rows
                                              if r["region"] == "nonocc"), file=sys.stderr, flush=True)

    return evaluate_dataset(scenes, methods, callback=tick)


def _table(rows, methods, regions):
    """{method: {region: mean}} over the scenes, and per scene values."""
    out = {m: {} for m in methods}
    per_scene = {}
    for m in methods:
        for reg in regions:
            v = [r["value"] for r in rows if r["method"] == m and r["region"] == reg]
            out[m][reg] = float(np.mean(v)) if v else float("nan")
    for r in rows:
        per_scene.setdefault(r["scene"].split("/")[-1].lower(), {}).setdefault(r["method"], {})[r["region"]] = r["value"]
    return out, per_scene


def accuracy(root, methods, which, patterns=None):
    summary = {}
    for key in which:
        rows = _rows(root, DATASETS[key], methods, patterns)
        if not rows:
            print(f"\n{key}: no scenes found, skipped")
            continue
        metric = rows[0]["metric"]
        if key == "v2":
            _, per = _table(rows, methods, ("nonocc", "all", "disc"))
            order = [s for s in ("tsukuba", "venus", "teddy") if s in per]
            print("\nMiddlebury v2, dense, bad-1 (%): nonocc / all / disc per scene, average of the nine cells")
            print(f"{'method':<14}" + "".join(f"{s + ' ' + r:>15}" for s in order for r in ("nonocc", "all", "disc"))
                  + f"{'avg9':>8}")
            for m in methods:
                cells = [per[s][m][r] for s in order for r in ("nonocc", "all", "disc")]
                summary[(key, m)] = float(np.mean(cells))
                summary[("v2cells", m)] = cells
                print(f"{m:<14}" + "".join(f"{c:15.2f}" for c in cells) + f"{np.mean(cells):8.2f}")
            pub = [PUBLISHED_PMS[s][i] for s in order for i in range(3)]
            print(f"{'PMS published':<14}" + "".join(f"{c:15.2f}" for c in pub) + f"{np.mean(pub):8.2f}")
            if "patchmatch" in methods and "quality" in methods:
                a, b = summary[("v2cells", "patchmatch")], summary[("v2cells", "quality")]
                print(f"  patchmatch lower than quality in {sum(x < y for x, y in zip(a, b))}/9 cells")
        else:
            means, _ = _table(rows, methods, ("nonocc",))
            n = len({(r["dataset"], r["scene"]) for r in rows})
            print(f"\n{key}: {metric} nonocc (%), mean of {n} scenes, dense")
            for m in methods:
                summary[(key, m)] = means[m]["nonocc"]
                print(f"{m:<14}{means[m]['nonocc']:8.2f}")
    return summary


def _teddy(root):
    from stereo.evaluate.datasets import find_scenes

    sc = {s.name.split("/")[-1].lower(): s for s in find_scenes(root / "middlebury_v2eval")}
    return sc["teddy"]


def _time(fn, repeat=2):
    best = (float("inf"), float("inf"))
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
    return best


def speed(root):
    import stereo
    from stereo.pipelines.baselines import opencv_sgbm

    s = _teddy(root)
    left, right = s.left, s.right
    stereo.match(left[:64, :128], right[:64, :128], ndisp=16, preset="patchmatch", fill=True)  # compile / load
    opencv_sgbm(left, right, ndisp=64, fill=True)
    pm = _time(lambda: stereo.match(left, right, ndisp=64, preset="patchmatch", fill=True))
    hh = _time(lambda: opencv_sgbm(left, right, ndisp=64, fill=True), repeat=5)
    print("\nTeddy 450x375, 64 disparities, warm (best of runs): wall s, CPU s (all threads)")
    print(f"  patchmatch   wall {pm[0]:8.2f}  cpu {pm[1]:8.2f}")
    print(f"  opencv HH    wall {hh[0]:8.3f}  cpu {hh[1]:8.3f}")
    print(f"  ratio patchmatch / HH: {pm[0] / hh[0]:.0f}x wall, {pm[1] / hh[1]:.0f}x CPU; target <= 10 s wall on 2 "
          f"cores: {'met' if pm[0] <= 10 else 'missed'} (on a shared machine wall is inflated by other work; "
          f"CPU / 2 = {pm[1] / 2:.1f} s is the wall time on 2 free cores if both threads stay busy)")


def growth(root):
    import cv2

    import stereo
    from stereo.pipelines.baselines import opencv_sgbm

    s = _teddy(root)
    print(f"\nGrowth: Teddy resized, ndisp scaled with the width; patchmatch with {GROWTH_KW}; wall s, CPU s "
          f"(all threads) and CPU s per MP")
    print(f"{'MP':>6}{'size':>12}{'ndisp':>7}{'pm wall':>9}{'pm cpu':>9}{'cpu/MP':>8}{'HH wall':>9}{'HH cpu':>8}"
          f"{'cpu/MP':>8}")
    per_mp = []
    for mp in (0.25, 1.0, 2.0):
        f = np.sqrt(mp * 1e6 / (450 * 375))
        w, h = int(round(450 * f)), int(round(375 * f))
        L = cv2.resize(s.left, (w, h), interpolation=cv2.INTER_CUBIC)
        R = cv2.resize(s.right, (w, h), interpolation=cv2.INTER_CUBIC)
        nd = int(16 * np.ceil(64 * f / 16))
        pm = _time(lambda: stereo.match(L, R, ndisp=nd, preset="patchmatch", fill=True, **GROWTH_KW), repeat=1)
        hh = _time(lambda: opencv_sgbm(L, R, ndisp=nd, fill=True), repeat=1)
        real = w * h / 1e6
        per_mp.append((pm[1] / real, hh[1] / real))
        print(f"{real:6.2f}{f'{w}x{h}':>12}{nd:7d}{pm[0]:9.1f}{pm[1]:9.1f}{pm[1] / real:8.1f}{hh[0]:9.2f}{hh[1]:8.2f}"
              f"{hh[1] / real:8.2f}", flush=True)
    print(f"  CPU per MP at 2 MP / at 0.25 MP (1.0 = linear in pixels): patchmatch {per_mp[-1][0] / per_mp[0][0]:.2f}, "
          f"HH {per_mp[-1][1] / per_mp[0][1]:.2f}")


_MEM_CHILD = r"""
import json, resource, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import stereo


def peak_mb():
    # this process's own high-water mark: VmHWM belongs to the address space exec created; ru_maxrss is
    # carried over from the parent on Linux (the bench process, large after the accuracy runs)
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
rng = np.random.default_rng(0)
h, w = 2000, 3000
import cv2
base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + 64, 3)).astype(np.float32), (0, 0), 1.5)
left, right = np.ascontiguousarray(base[:, 64:]), np.ascontiguousarray(base[:, :w])
before = peak_mb()
t0 = time.perf_counter()
res = stereo.match(left, right, ndisp=256, preset="patchmatch", fill=True, iterations=1, window=5)
print(json.dumps(dict(peak_mb=peak_mb(), inputs_mb=before,
                      seconds=time.perf_counter() - t0, valid=float(np.isfinite(res.disparity).mean()))))
"""


def memory():
    out = subprocess.run([sys.executable, "-c", _MEM_CHILD, str(REPO)], capture_output=True, text=True, timeout=3600)
    if out.returncode != 0:
        print("\nmemory run failed:", out.stderr.strip().splitlines()[-1:])
        return
    r = json.loads(out.stdout.strip().splitlines()[-1])
    print(f"\nMemory, 3000x2000, ndisp 256 (one iteration, 5x5 window): peak RSS {r['peak_mb']:.0f} MB "
          f"(process with the input pair before matching: {r['inputs_mb']:.0f} MB), {r['seconds']:.1f} s; "
          f"target < 2048 MB: {'met' if r['peak_mb'] < 2048 else 'missed'}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--methods", default=DEFAULT_METHODS)
    ap.add_argument("--datasets", default="v2,2014,2005,kitti")
    ap.add_argument("--scenes", default="", help="comma-separated shell patterns of scene names (default: all)")
    ap.add_argument("--skip-speed", action="store_true")
    ap.add_argument("--skip-growth", action="store_true")
    ap.add_argument("--skip-memory", action="store_true")
    args = ap.parse_args()
    root = data_dir(args.data)
    from stereo.pipelines.baselines import get_method

    names = [m.strip() for m in args.methods.split(",") if m.strip()]
    methods = {n: get_method(n, fill=True) for n in names}
    which = [d.strip() for d in args.datasets.split(",") if d.strip()]
    if which:
        # warm up (no compilation timed)
        rng = np.random.default_rng(0)
        base = rng.uniform(0, 255, (48, 104, 3)).astype(np.float32)
        for m in methods.values():
            m(np.ascontiguousarray(base[:, :96]), np.ascontiguousarray(base[:, 8:]), ndisp=16, min_disp=0)
        summary = accuracy(root, methods, which, [p for p in args.scenes.split(",") if p])
        if "patchmatch" in methods:
            print("\nTargets (patchmatch): v2 avg9 <= 4.5; MiddEval3 bad-2 <= 9.0; 2005/2006 bad-1 <= 5.5; "
                  "KITTI D1 below quality")
            for key, goal in (("v2", 4.5), ("2014", 9.0), ("2005", 5.5), ("kitti", summary.get(("kitti", "quality")))):
                if (key, "patchmatch") in summary and goal is not None:
                    v = summary[(key, "patchmatch")]
                    others = {m: summary[(key, m)] for m in methods if m != "patchmatch" and (key, m) in summary}
                    print(f"  {key:<6} patchmatch {v:6.2f} (goal {goal:.2f}: {'met' if v <= goal else 'missed'}); "
                          + ", ".join(f"{m} {x:.2f}" for m, x in others.items()))
    if not args.skip_speed:
        speed(root)
    if not args.skip_growth:
        growth(root)
    if not args.skip_memory:
        memory()


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
