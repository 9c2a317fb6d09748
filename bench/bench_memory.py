"""Measured memory peaks against the estimates that guard them (visual hull, ASW cost).

Each case runs in a fresh subprocess: the kernels are loaded by a tiny call, the peak resident memory is
reset (``/proc/self/clear_refs``), and the peak (``VmHWM``) during the call minus the resident memory just
before it is compared with the estimate the library checks before allocating. The estimate must bound the
peak (ratio peak / estimate <= 1). Linux only.

    python bench/bench_memory.py hull --resolution 128 256 384
    python bench/bench_memory.py hull --resolution 256 512 --temple ../shared/data/middlebury_mview/templeSparseRing
    python bench/bench_memory.py asw --size 640x480 --ndisp 64
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

HULL = r"""
import json, resource, sys
def _kib(key):
    for ln in open('/proc/self/status'):
        if ln.startswith(key):
            return int(ln.split()[1]) * 1024
import numpy as np
from stereo.fusion.hull import estimate_hull_memory, visual_hull
from stereo.fusion.synthetic import orbit_cameras, scene_depth
res = int(sys.argv[1])
cams = orbit_cameras(12, radius=2.5, width=640, height=480, elevation=0.4)
# a sphere and a box: silhouettes with corners and curved outlines
sil = [np.isfinite(scene_depth(c, spheres=[((0.05, -0.03, 0.02), 0.45)], boxes=[((-0.5, -0.2, -0.6), (0.3, 0.4, -0.1))]))
       for c in cams]
box = ((-0.6, -0.5, -0.7), (0.6, 0.55, 0.55))
visual_hull(cams, sil, resolution=16, bbox=box)  # load the compiled kernels
open('/proc/self/clear_refs', 'w').write('5')  # reset the peak (VmHWM) after loading the kernels
rss0 = _kib('VmRSS')
est = estimate_hull_memory(cams, resolution=res, bbox=box)
h = visual_hull(cams, sil, resolution=res, bbox=box)
peak = _kib('VmHWM')
print(json.dumps({"resolution": res, "grid": list(h.values.shape), "peak": peak - rss0, "estimate": est}))
"""

TEMPLE = r"""
import json, sys
from pathlib import Path
from stereo.fusion.hull import estimate_hull_memory, silhouettes_from_threshold, visual_hull
from stereo.io.cameras import read_cameras
from stereo.io.images import read_image
def _kib(key):
    for ln in open('/proc/self/status'):
        if ln.startswith(key):
            return int(ln.split()[1]) * 1024
d = Path(sys.argv[2])
cams = read_cameras(next(d.glob("*_par.txt")), images_dir=d)
cl = list(cams.values())
sil = silhouettes_from_threshold([read_image(d / n) for n in cams], 25, channel="chroma", min_luma=10)
visual_hull(cl, sil, resolution=16)  # load the compiled kernels
open('/proc/self/clear_refs', 'w').write('5')
rss0 = _kib('VmRSS')
res = int(sys.argv[1])
h = visual_hull(cl, sil, resolution=res)
peak = _kib('VmHWM') - rss0
print(json.dumps({"resolution": res, "grid": list(h.values.shape), "peak": peak,
                  "estimate": estimate_hull_memory(cl, resolution=res, bbox=h.bbox)}))
"""

ASW = r"""
import json, resource, sys
def _kib(key):
    for ln in open('/proc/self/status'):
        if ln.startswith(key):
            return int(ln.split()[1]) * 1024
import numpy as np
from stereo.costs import build_volume
from stereo.costs.asw import estimate_asw_memory
w, h, nd, win = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
g = np.random.default_rng(0)
left = g.uniform(0, 255, (h, w, 3)).astype(np.float32)
right = np.roll(left, -4, axis=1)
build_volume(left[:8, :40], right[:8, :40], cost="asw", ndisp=4, window=5)  # load the compiled kernels
open('/proc/self/clear_refs', 'w').write('5')  # reset the peak (VmHWM) after loading the kernels
rss0 = _kib('VmRSS')
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
est = estimate_asw_memory(h, w, nd, window=win)
v = build_volume(left, right, cost="asw", ndisp=nd, window=win)
peak = _kib('VmHWM')
print(json.dumps({"size": f"{w}x{h}", "ndisp": nd, "peak": peak - rss0, "estimate": est, "base": base - rss0}))
"""


def run(code, *args):
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(r.stderr)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("hull")
    a.add_argument("--resolution", type=int, nargs="+", default=[128, 256, 384])
    a.add_argument("--temple", default=None, metavar="DIR",
                   help="the Middlebury templeSparseRing folder instead of the synthetic scene (default bounds)")
    b = sub.add_parser("asw")
    b.add_argument("--size", nargs="+", default=["320x240", "640x480"])
    b.add_argument("--ndisp", type=int, default=64)
    b.add_argument("--window", type=int, default=35)
    args = ap.parse_args(argv)
    print("| case | peak MiB | estimate MiB | peak / estimate |")
    print("|---|---|---|---|")
    worst = 0.0
    if args.what == "hull":
        cases = [run(TEMPLE, r, args.temple) if args.temple else run(HULL, r) for r in args.resolution]
        names = [f"{'temple ' if args.temple else ''}hull resolution {c['resolution']} "
                 f"(grid {'x'.join(map(str, c['grid']))})" for c in cases]
    else:
        cases = [run(ASW, *s.split("x"), args.ndisp, args.window) for s in args.size]
        names = [f"asw {c['size']}, {c['ndisp']} disparities, window {args.window}" for c in cases]
    for n, c in zip(names, cases):
        ratio = c["peak"] / c["estimate"]
        worst = max(worst, ratio)
        print(f"| {n} | {c['peak'] / 2**20:.0f} | {c['estimate'] / 2**20:.0f} | {ratio:.2f} |")
    print(f"worst peak / estimate: {worst:.2f} ({'bounded' if worst <= 1 else 'NOT bounded'})")


if __name__ == "__main__":
    main()
