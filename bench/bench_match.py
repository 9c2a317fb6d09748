"""Speed of `stereo.match` end to end against OpenCV, measured in one run on the same inputs.

Prints, for Middlebury v2 Teddy (450x375, 64 disparities):
- the CPU model, then the warm time of each preset (cost + optimiser + refinement, median of repeats) and
  OpenCV StereoSGBM MODE_HH / MODE_SGBM_3WAY / StereoBM on the same pair, with the ratios ours / OpenCV HH and
  ours / OpenCV 3WAY (OpenCV's fastest SGM mode; targets: `default` <= 1.0, `fast` <= 0.6 of 3WAY), each
  preset's ratios from rounds interleaved with both SGBM modes, beside them the process CPU time (all threads)
  and its ratio to 3WAY's (OpenCV's 3WAY gains nothing from a second thread at this size; on a machine shared
  with other jobs the CPU figure is the less noisy one), and the load average before and after;
- cold first runs (empty numba cache, new process) of `stereo demo` (target <= 8 s) and of the library match,
  and the warm CLI `stereo match` (new process, cache filled) in rounds interleaved with
  `python -c "import numpy, cv2, numba"`, best and median of both and their ratio (target <= 1.5);
- `stereo --help` wall time (must not import numba);
- with ``--growth``: `default` against OpenCV HH as the image grows (0.25 to 4 MP, Teddy resized, D=64)
  and as the disparity range grows (64 to 512 at 1 MP), with ns per W*H*D (flat = linear growth);
- with ``--big``: a 3000x2000 pair with 256 disparities, time and peak resident memory (separate processes).

Usage: python bench/bench_match.py [--data DIR] [--repeat N] [--presets a,b] [--part all|speed|startup]
       [--startup-repeat N] [--cold-repeat N] [--growth] [--big]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import data_dir, median_time  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=None)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--presets", default="fast,default,quality,local,patchmatch",
                    help="comma-separated presets to time (those that exist; default: all of these)")
    ap.add_argument("--big", action="store_true",
                    help="also match a 3000x2000 pair (Motorcycle upscaled) with 256 disparities in separate "
                         "processes and print the peak resident memory of ours and of OpenCV MODE_HH")
    ap.add_argument("--part", choices=["all", "speed", "startup"], default="all",
                    help="speed: the in-process preset timings only; startup: the new-process timings only "
                         "(cold first runs, warm CLI against the imports)")
    ap.add_argument("--startup-repeat", type=int, default=5, help="rounds of the warm CLI / import timings")
    ap.add_argument("--cold-repeat", type=int, default=3,
                    help="cold first runs of `stereo demo`, each with a new empty numba cache (median printed)")
    ap.add_argument("--growth", action="store_true",
                    help="also print the time of `default` against image size (0.25..4 MP) and disparity range "
                         "(64..512), next to OpenCV MODE_HH")
    args = ap.parse_args()
    root = data_dir(args.data)
    scene = root / "middlebury_v2eval" / "teddy"
    print(f"CPU: {cpu_model()}, {os.cpu_count()} logical CPUs")
    if args.part != "startup":
        speed(scene, args)
    if args.part != "speed":
        startup(scene, args.startup_repeat, args.cold_repeat)


def speed(scene: Path, args):
    """In-process warm times of the presets against OpenCV (and --growth)."""
    import cv2

    import stereo
    from stereo.io.images import read_image
    from stereo.pipelines.baselines import opencv_bm, opencv_sgbm, opencv_sgbm3way
    from stereo.pipelines.match import PRESETS

    left = read_image(scene / "imL.png")
    right = read_image(scene / "imR.png")
    ndisp = 64
    print(f"Teddy {left.shape[1]}x{left.shape[0]}, {ndisp} disparities, cv2 threads {cv2.getNumThreads()}, "
          f"numba threads {__import__('numba').get_num_threads()}")

    print(f"load average (1, 5, 15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    t_hh = median_time(lambda: opencv_sgbm(left, right, ndisp=ndisp), args.repeat)
    t_3w = median_time(lambda: opencv_sgbm3way(left, right, ndisp=ndisp), args.repeat)
    t_bm = median_time(lambda: opencv_bm(left, right, ndisp=ndisp), args.repeat)
    row = lambda name, t: print(f"{name:<30}{t * 1e3:9.1f}{t / t_hh:13.2f}{t / t_3w:15.2f}")  # noqa: E731
    print(f"{'method':<30}{'ms':>9}{'ratio to HH':>13}{'ratio to 3WAY':>15}{'CPU ms':>9}{'CPU ratio 3WAY':>16}")
    row("opencv StereoSGBM MODE_HH", t_hh)
    row("opencv StereoSGBM SGBM_3WAY", t_3w)
    row("opencv StereoBM", t_bm)
    # each preset is timed in rounds interleaved with both SGBM modes, its ratios from the same rounds, so
    # that a neighbour's load drifting over the run shifts ours and the peers alike
    hh = lambda: opencv_sgbm(left, right, ndisp=ndisp)  # noqa: E731
    w3 = lambda: opencv_sgbm3way(left, right, ndisp=ndisp)  # noqa: E731
    presets = [p for p in (x.strip() for x in args.presets.split(",")) if p in PRESETS]
    for preset in presets:
        for fill in (False, True):
            fn = lambda: stereo.match(left, right, ndisp=ndisp, preset=preset, fill=fill)  # noqa: E731
            fn()  # compile / warm
            (t, th, tw), (c, _, cw) = interleaved_times([fn, hh, w3], args.repeat, cpu=True)
            print(f"{'stereo ' + preset + (' --fill' if fill else ''):<30}{t * 1e3:9.1f}{t / th:13.2f}{t / tw:15.2f}"
                  f"{c * 1e3:9.1f}{c / cw:16.2f}")
    res = stereo.match(left, right, ndisp=ndisp, preset="default", fill=True)
    print("default stage times (ms): " + ", ".join(f"{k} {v * 1e3:.1f}" for k, v in res.timings.items()))
    print(f"load average (1, 5, 15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())} (CPU ms: process CPU time, "
          "all threads; on a loaded machine the less noisy figure)")
    if args.growth:
        growth(left, right)


def _timed(cmd, env, cwd=None, cpu=False):
    """Wall seconds of a new process running ``cmd`` (and, with ``cpu``, the CPU seconds of it and the
    processes it waited for: on a shared machine the less noisy figure)."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode:
        sys.exit(f"{' '.join(map(str, cmd))} failed:\n{r.stderr[-2000:]}")
    return (dt, r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime) if cpu else dt


def startup(scene: Path, repeat: int = 5, cold_repeat: int = 3):
    """First-run and start-up times, each in a new process: the cold `stereo demo` (``cold_repeat`` runs, each
    with a new empty numba cache: median, best and worst) and library match with an empty numba cache, then
    the warm `stereo match` (cache filled) in rounds interleaved with `python -c "import numpy, cv2, numba"`,
    best and median of each and their ratios; `stereo --help`.

    The package is run as an installed package runs: a copy of ``stereo/`` and ``cli/`` in a temporary
    folder, compiled to bytecode there as pip compiles it at install (PYTHONDONTWRITEBYTECODE would make
    every run compile the package's sources again), so the tree stays clean. The installed dependencies keep
    their own bytecode (a PYTHONPYCACHEPREFIX would hide it and make the first run compile numpy's, numba's,
    cv2's, ... sources too: 1-2 s that no installed first run pays)."""
    stereo_cmd = [sys.executable, "-m", "cli.main"]  # the console script `stereo`, also from a source tree
    # every process runs in the temporary folder: `python -c` and `-m` put the working directory first on
    # sys.path, which must not be the source tree
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        import shutil

        src = tmp / "site"
        for pkg in ("stereo", "cli"):
            shutil.copytree(HERE.parent / pkg, src / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.nb[ic]"))
        base = {k: v for k, v in os.environ.items()
                if k not in ("PYTHONDONTWRITEBYTECODE", "NUMBA_CACHE_DIR", "PYTHONPYCACHEPREFIX")}
        base.update(PYTHONPATH=os.pathsep.join(
            [str(src)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
        subprocess.run([sys.executable, "-m", "compileall", "-q", str(src)], env=base, check=True)  # as pip installs
        runs = []
        for k in range(max(1, cold_repeat)):
            env = dict(base, NUMBA_CACHE_DIR=str(tmp / f"numba-demo{k}"))
            runs.append(_timed(stereo_cmd + ["demo", "--out", str(tmp / f"demo{k}"), "-q"], env, cwd=tmp, cpu=True))
        t = [r[0] for r in runs]
        c = [r[1] for r in runs]
        print(f"cold first run `stereo demo` end to end (empty numba cache, new process): median {np.median(t):.2f} s "
              f"(target <= 8; best {min(t):.2f}, worst {max(t):.2f} of {len(t)}; CPU median {np.median(c):.1f} s)")
        env = dict(base, NUMBA_CACHE_DIR=str(tmp / "numba"))
        code = ("import stereo; from stereo.io.images import read_image;"
                f"l=read_image({str(scene / 'imL.png')!r}); r=read_image({str(scene / 'imR.png')!r});"
                "stereo.match(l, r, ndisp=64, preset='default', fill=True)")
        t, c = _timed([sys.executable, "-c", code], env, cwd=tmp, cpu=True)
        print(f"cold first run library match, default --fill (empty numba cache, new process): {t:.2f} s "
              f"(CPU {c:.1f} s)")
        cmd = stereo_cmd + ["match", str(scene / "imL.png"), str(scene / "imR.png"), "-o", str(tmp / "d.pfm"),
                            "--ndisp", "64", "--fill", "--overwrite", "-q"]
        _timed(cmd, env, cwd=tmp)  # the CLI's own kernels, if any beyond the library's
        imp = [sys.executable, "-c", "import numpy, cv2, numba"]
        t_cli, t_imp = [], []
        for _ in range(max(1, repeat)):
            t_imp.append(_timed(imp, env, cwd=tmp))
            t_cli.append(_timed(cmd, env, cwd=tmp))
        best = lambda ts: min(ts)  # noqa: E731
        med = lambda ts: float(np.median(ts))  # noqa: E731
        print(f"{'new process, cache filled':<44}{'best s':>8}{'median s':>10}   ({len(t_cli)} interleaved rounds)")
        print(f"{'warm `stereo match` Teddy end to end':<44}{best(t_cli):8.2f}{med(t_cli):10.2f}")
        label = 'python -c "import numpy, cv2, numba"'
        print(f"{label:<44}{best(t_imp):8.2f}{med(t_imp):10.2f}")
        ratios = [a / b for a, b in zip(t_cli, t_imp)]
        print(f"{'ratio (target <= 1.5)':<44}{best(t_cli) / best(t_imp):8.2f}{med(t_cli) / med(t_imp):10.2f}"
              f"   (per round: median {med(ratios):.2f})")
        times = [_timed(stereo_cmd + ["--help"], env, cwd=tmp) for _ in range(3)]
        print(f"`stereo --help`: {min(times):.3f} s")


def interleaved_times(fns, repeat, cpu=False):
    """Median wall time in seconds of each of ``fns``, called in turn for ``repeat`` rounds (with ``cpu``:
    ``(wall medians, process CPU time medians)``)."""
    times = [[] for _ in fns]
    cpus = [[] for _ in fns]
    for _ in range(max(1, repeat)):
        for f, ts, cs in zip(fns, times, cpus):
            c0 = time.process_time()
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
            cs.append(time.process_time() - c0)
    walls = [float(np.median(ts)) for ts in times]
    return (walls, [float(np.median(cs)) for cs in cpus]) if cpu else walls


def cpu_model() -> str:
    """The CPU's model name (from `lscpu`, else /proc/cpuinfo, else the platform module)."""
    import platform

    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for ln in out.splitlines():
            if ln.strip().startswith("Model name:"):
                return ln.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    try:
        for ln in open("/proc/cpuinfo"):
            if ln.startswith("model name"):
                return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


BIG_CODE = """
import sys, time, cv2, numpy as np
from skimage import data
l, r, _ = data.stereo_motorcycle()
l = cv2.resize(l, (3000, 2000), interpolation=cv2.INTER_CUBIC).astype(np.float32)
r = cv2.resize(r, (3000, 2000), interpolation=cv2.INTER_CUBIC).astype(np.float32)
t = time.perf_counter()
if sys.argv[1] == 'opencv':
    from stereo.pipelines.baselines import opencv_sgbm
    d = opencv_sgbm(l, r, ndisp=256)
else:
    import stereo
    d = stereo.match(l, r, ndisp=256, preset=sys.argv[1]).disparity
dt = time.perf_counter() - t
hwm = [x for x in open('/proc/self/status') if x.startswith('VmHWM')][0].split()[1]
print(dt, int(hwm) / 2**20)
"""


def growth(left, right):
    """`default` and OpenCV HH on Teddy resized to 0.25..4 MP (D=64) and at 1 MP with D=64..512 (at 0.25 MP
    a range of 512 would cover nearly the whole width, which OpenCV then skips)."""
    import cv2

    import stereo
    from stereo.pipelines.baselines import opencv_sgbm

    H, W = left.shape[:2]
    print("\ngrowth of `default` (Teddy resized; ns per W*H*D should stay flat), OpenCV HH beside it")
    print(f"{'size':>11}{'MP':>6}{'D':>5}{'ours ms':>10}{'ns/eval':>9}{'HH ms':>10}{'ratio':>7}")
    for mp, nd in [(0.25, 64), (1.0, 64), (2.0, 64), (4.0, 64), (1.0, 128), (1.0, 256), (1.0, 512)]:
        s = np.sqrt(mp * 1e6 / (W * H))
        w, h = int(round(W * s)), int(round(H * s))
        lr = np.ascontiguousarray(cv2.resize(left, (w, h), interpolation=cv2.INTER_CUBIC))
        rr = np.ascontiguousarray(cv2.resize(right, (w, h), interpolation=cv2.INTER_CUBIC))
        reps = 2 if mp >= 2 or nd >= 256 else 3
        fn = lambda: stereo.match(lr, rr, ndisp=nd, preset="default")  # noqa: E731
        fn()
        t = median_time(fn, reps)
        th = median_time(lambda: opencv_sgbm(lr, rr, ndisp=nd), reps)
        print(f"{w:5d}x{h:<5d}{w * h / 1e6:6.2f}{nd:5d}{t * 1e3:10.1f}{t / (w * h * nd) * 1e9:9.2f}"
              f"{th * 1e3:10.1f}{t / th:7.2f}")


def big_run():
    print("\n3000x2000 pair (Motorcycle upscaled), 256 disparities, separate processes:")
    print(f"{'method':<28}{'s':>9}{'peak RSS GiB':>14}")
    for name in ("opencv", "fast", "default"):
        r = subprocess.run([sys.executable, "-c", BIG_CODE, name], capture_output=True, text=True)
        if r.returncode:
            print(f"{name:<28} failed: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}")
            continue
        dt, gib = map(float, r.stdout.split())
        label = "opencv StereoSGBM MODE_HH" if name == "opencv" else f"stereo {name}"
        print(f"{label:<28}{dt:9.1f}{gib:14.2f}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
    if "--big" in sys.argv:
        big_run()
