"""Accuracy of our presets next to OpenCV StereoBM / StereoSGBM (MODE_HH and MODE_SGBM_3WAY), measured in one run on the same inputs.

1. Middlebury v2 (Tsukuba, Venus, Teddy; `middlebury_v2eval`), dense output (every method's invalid pixels
   filled by the same background-favouring fill): bad-1 (% of pixels with error > 1 px) in the nonocc / all /
   disc regions, the average of the nine cells, and the time per scene. Published nonocc figures for
   reference: SGM (Hirschmüller 2008) 3.26 / 1.00 / 6.02, adaptive support weights (Yoon & Kweon 2006)
   1.38 / 0.71 / 7.88.
2. MiddEval3 training, quarter size (`middlebury2014_evalQ`, all scenes): bad-2 over nonocc, dense, for each
   method, and the average.

Usage: python bench/bench_middlebury.py [--data DIR] [--methods a,b,...] [--skip-2014]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import data_dir  # noqa: E402

DEFAULT_METHODS = "opencv-bm,opencv-sgbm,opencv-sgbm3way,local,fast,default,quality"
PUBLISHED = {"SGM (Hirschmüller 2008)": (3.26, 1.00, 6.02), "ASW (Yoon & Kweon 2006)": (1.38, 0.71, 7.88)}


def run_method(fn, scene, nd):
    t0 = time.perf_counter()
    d = fn(scene.left, scene.right, ndisp=nd, min_disp=0)
    return d, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=None)
    ap.add_argument("--methods", default=DEFAULT_METHODS)
    ap.add_argument("--skip-2014", action="store_true")
    args = ap.parse_args()
    root = data_dir(args.data)

    from stereo.evaluate.datasets import find_scenes
    from stereo.evaluate.metrics import evaluate_regions
    from stereo.pipelines.baselines import get_method

    names = [m.strip() for m in args.methods.split(",") if m.strip()]
    methods = {n: get_method(n, fill=True) for n in names}
    scenes = {s.name.split("/")[-1].lower(): s for s in find_scenes(root / "middlebury_v2eval")}
    order = [s for s in ("tsukuba", "venus", "teddy") if s in scenes]
    regions = ("nonocc", "all", "disc")
    # warm up the kernels once so times are warm
    for fn in methods.values():
        s = scenes[order[0]]
        run_method(fn, s, 16 * math.ceil(s.ndisp / 16))

    print("Middlebury v2, dense output, bad-1 (%) per region; time per scene in ms")
    head = f"{'method':<16}" + "".join(f"{s + ' ' + r:>15}" for s in order for r in regions) + f"{'avg9':>8}"
    head += "".join(f"{'ms ' + s:>12}" for s in order)
    print(head)
    table = {}
    for name, fn in methods.items():
        cells, times = [], []
        for sname in order:
            s = scenes[sname]
            nd = 16 * math.ceil(s.ndisp / 16)
            d, t = run_method(fn, s, nd)
            m = evaluate_regions(d, s.gt, s.masks, thresholds=(1.0,))
            cells += [m[r]["bad-1"] for r in regions]
            times.append(t)
        table[name] = cells
        print(f"{name:<16}" + "".join(f"{c:15.2f}" for c in cells) + f"{np.mean(cells):8.2f}"
              + "".join(f"{t * 1e3:12.1f}" for t in times))
    for name, (a, b, c) in PUBLISHED.items():
        print(f"  published nonocc, {name}: Tsukuba {a}, Venus {b}, Teddy {c}")
    for peer in ("opencv-sgbm", "opencv-sgbm3way"):
        if peer not in table:
            continue
        ref = table[peer]
        for name, cells in table.items():
            if name.startswith("opencv"):
                continue
            wins = sum(c < r for c, r in zip(cells, ref))
            nonocc_all = all(cells[i] <= ref[i] for i in range(len(cells)) if i % 3 != 2)
            lost = [f"{order[i // 3]} {regions[i % 3]}" for i in range(len(cells)) if cells[i] > ref[i]]
            print(f"  {name}: beats {peer} in {wins}/9 cells, at least as good in nonocc+all of every scene: "
                  f"{nonocc_all}, avg {np.mean(cells):.2f} vs {np.mean(ref):.2f}"
                  + (f"; loses {', '.join(lost)}" if lost else ""))
    if "opencv-bm" in table:
        ref = table["opencv-bm"]
        for name, cells in table.items():
            if not name.startswith("opencv"):
                per_scene = [all(cells[3 * i + j] < ref[3 * i + j] for j in range(3)) for i in range(len(order))]
                print(f"  {name}: beats opencv-bm in every region of every scene: {all(per_scene)}")

    if args.skip_2014:
        return
    scenes14 = sorted(find_scenes(root / "middlebury2014_evalQ"), key=lambda s: s.name)
    if not scenes14:
        return
    print("\nMiddEval3 training (quarter size), dense output, bad-2 (%) over nonocc")
    print(f"{'scene':<14}" + "".join(f"{n:>16}" for n in methods))
    sums = {n: [] for n in methods}
    for s in scenes14:
        row = []
        for name, fn in methods.items():
            d, _ = run_method(fn, s, s.ndisp)
            v = evaluate_regions(d, s.gt, {"nonocc": s.masks["nonocc"]}, thresholds=(2.0,))["nonocc"]["bad-2"]
            sums[name].append(v)
            row.append(v)
        print(f"{s.name.split('/')[-1]:<14}" + "".join(f"{v:16.2f}" for v in row))
    print(f"{'average':<14}" + "".join(f"{np.mean(v):16.2f}" for v in sums.values()))


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
