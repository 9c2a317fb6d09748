"""Regenerate docs/results.md: benchmark tables on ../shared/data for our presets and the OpenCV peers.

Datasets (each evaluated with `stereo.evaluate.evaluate_dataset`, i.e. the numbers `stereo eval --dataset`
prints): Middlebury v2 (`middlebury_v2eval`: Tsukuba, Venus, Teddy, bad-1 in nonocc / all / disc),
Middlebury 2005/2006 third size (`middlebury2005_2006`, bad-1, derived regions), MiddEval3 training quarter
size (`middlebury2014_evalQ`, bad-2), KITTI 2012 / 2015 samples (`kitti2012`, `kitti2015`, D1) and the
FlyingThings3D samples (`flyingthings3d_samples`, bad-1, derived regions). Every method runs dense
(`fill=True`: invalid pixels filled from the background the same way for all, after `quality`'s own segment
planes, `stereo.refine.segment_planes`), on one process, on the same
inputs; times are wall seconds per scene on this (shared, noisy) machine, so compare them only within one
table.

The page opens with a summary pivot (mean over the scenes of each dataset, one column per method, the
lowest in bold) and shows one bar chart per dataset (`docs/img/results_<dataset>.png`, next to the page;
needs matplotlib, the `bench` extra: `pip install ".[bench]"`; without it the charts are left out).

Usage:
    python bench/make_results.py [--data DIR] [--methods fast,default,quality,patchmatch,local,opencv-sgbm,opencv-sgbm3way,opencv-bm]
                                 [--out docs/results.md] [--datasets v2,2005,2014,kitti,things] [--no-fill]
                                 [--no-charts]
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import REPO, data_dir  # noqa: E402

DATASETS = {
    "v2": ("Middlebury v2 (Tsukuba, Venus, Teddy): bad-1 %", ["middlebury_v2eval"]),
    "2005": ("Middlebury 2005/2006, third size: bad-1 % (regions derived from the two ground truths)",
             ["middlebury2005_2006"]),
    "2014": ("Middlebury 2014 (MiddEval3) training, quarter size: bad-2 %", ["middlebury2014_evalQ"]),
    "kitti": ("KITTI 2012 / 2015 samples: D1 % (error > 3 px and > 5 %)", ["kitti2012", "kitti2015"]),
    "things": ("FlyingThings3D samples (clean pass, 960x540): bad-1 % (regions derived from the ground truth)",
               ["flyingthings3d_samples"]),
}
DEFAULT_METHODS = "fast,default,quality,patchmatch,local,opencv-sgbm,opencv-sgbm3way,opencv-bm"


def _warm_up(methods) -> dict[str, str]:
    """One call per method on a small random pair, so that numba compilation is not timed on scene 1.
    Returns {method: error message} for the methods that fail (they are left out of the tables)."""
    import numpy as np

    rng = np.random.default_rng(0)
    base = rng.uniform(0, 255, (48, 104, 3)).astype(np.float32)
    left, right = np.ascontiguousarray(base[:, :96]), np.ascontiguousarray(base[:, 8:])
    failed = {}
    for name, m in methods.items():
        try:
            m(left, right, ndisp=16, min_disp=0)
        except Exception as e:  # noqa: BLE001 - reported on the page instead of breaking the run
            failed[name] = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
            print(f"method {name} left out: {failed[name]}", file=sys.stderr)
    return failed


def pivot_lines(summary, methods) -> list[str]:
    """Markdown pivot of ``summary`` rows ``(dataset, metric, method, region, mean, scenes)``: one row per
    dataset and region, one column per method, the lowest value of a row in bold."""
    keys, cells = [], {}
    for d, mt, m, rg, v, n in summary:
        k = (d, mt, rg)
        if k not in cells:
            keys.append(k)
            cells[k] = {"scenes": n}
        cells[k][m] = v
    out = ["| dataset | metric | region | scenes | " + " | ".join(methods) + " |",
           "|---|---|---|---:|" + "---:|" * len(methods)]
    for k in keys:
        vals = [cells[k].get(m) for m in methods]
        best = min((v for v in vals if v is not None), default=None)
        txt = ["" if v is None else (f"**{v:.2f}**" if v == best else f"{v:.2f}") for v in vals]
        out.append(f"| {k[0]} | {k[1]} | {k[2]} | {cells[k]['scenes']} | " + " | ".join(txt) + " |")
    return out


def bar_chart(path: Path, title: str, metric: str, summary, methods) -> bool:
    """Grouped bars (regions on the x axis, one bar per method) of one dataset's means, as a PNG.
    Returns False when matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    regions = []
    for _, _, _, rg, _, _ in summary:
        if rg not in regions:
            regions.append(rg)
    vals = {(m, rg): v for _, _, m, rg, v, _ in summary}
    ms = [m for m in methods if any((m, rg) in vals for rg in regions)]
    fig, ax = plt.subplots(figsize=(7.0, 2.6), dpi=100)
    width = 0.8 / max(len(ms), 1)
    cmap = plt.get_cmap("tab10")
    for i, m in enumerate(ms):
        xs = [j + (i - (len(ms) - 1) / 2) * width for j in range(len(regions))]
        ys = [vals.get((m, rg), float("nan")) for rg in regions]
        ax.bar(xs, ys, width * 0.92, label=m, color=cmap(i % 10))
    ax.set_xticks(range(len(regions)), regions)
    ax.set_ylabel(f"{metric} % (lower is better)")
    ax.set_title(title, fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    ax.legend(fontsize=7, ncol=len(ms), loc="upper left", frameon=False, bbox_to_anchor=(0, -0.12))
    fig.tight_layout()
    from stereo.io import atomic_path

    with atomic_path(path, overwrite=True, what="chart") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="dataset folder (default ../shared/data or $STEREO_DATA)")
    ap.add_argument("--methods", default=DEFAULT_METHODS, help=f"comma-separated (default {DEFAULT_METHODS})")
    ap.add_argument("--datasets", default=",".join(DATASETS), help=f"subset of {','.join(DATASETS)}")
    ap.add_argument("--out", default=str(REPO / "docs" / "results.md"), help="Markdown file to (over)write")
    ap.add_argument("--no-fill", action="store_true", help="sparse output (invalid pixels count as bad)")
    ap.add_argument("--no-charts", action="store_true", help="no bar charts (they need matplotlib)")
    args = ap.parse_args(argv)

    from stereo.evaluate.datasets import find_scenes
    from stereo.evaluate.run import evaluate_dataset
    from stereo.evaluate.tables import errors_of, format_table, regions_of
    from stereo.pipelines.baselines import get_method

    root = data_dir(args.data)
    fill = not args.no_fill
    names = [m.strip() for m in args.methods.split(",") if m.strip()]
    methods = {n: get_method(n, fill=fill) for n in names}
    failed = _warm_up(methods)
    for n in failed:
        del methods[n]
    names = [n for n in names if n not in failed]
    sections, summary = [], []
    t_all = time.perf_counter()
    all_scenes = find_scenes(root)  # names relative to the data folder
    for key in [k.strip() for k in args.datasets.split(",") if k.strip()]:
        title, folders = DATASETS[key]
        scenes = [s for s in all_scenes if s.name.split("/", 1)[0] in folders]
        if not scenes:
            print(f"skip {key}: no data under {root}", file=sys.stderr)
            continue
        t0 = time.perf_counter()
        rows = evaluate_dataset(scenes, methods,
                                callback=lambda sc, r: print(f"  {sc.name}: " + ", ".join(
                                    f"{x['method']} {x['value']:.2f}" for x in r if x["region"] == "nonocc"),
                                    file=sys.stderr))
        elapsed = time.perf_counter() - t0
        print(f"{key}: {len(scenes)} scenes in {elapsed:.0f} s", file=sys.stderr)
        mine = []
        for rg in regions_of(rows):
            for m in names:
                vals = [r["value"] for r in rows if r["method"] == m and r["region"] == rg and not r["error"]]
                vals = [v for v in vals if math.isfinite(v)]
                if vals:
                    mine.append((title.split(":")[0], rows[0]["metric"], m, rg, sum(vals) / len(vals), len(vals)))
        summary += mine
        sections.append((key, title, rows, mine))
        errs = errors_of(rows)
        for e in errs:
            print("error:", *e, file=sys.stderr)

    lines = ["# Results on the shared datasets", "",
             "Generated by `python bench/make_results.py` (do not edit by hand). Protocol: "
             "[evaluation.md](evaluation.md). Every method produces a dense map "
             f"({'invalid pixels filled from the background, the same way for all, after the segment planes that are part of `quality` and `patchmatch` (docs/methods.md)' if fill else 'no filling'}); "
             "lower is better. Times are wall seconds per scene in one process on a shared 2-core machine "
             f"(every method is warmed up on a small pair first, so no numba compilation is timed). Python {platform.python_version()}.",
             "", "Reproduce one table with `stereo eval`, e.g. "
             "`stereo eval --dataset ../shared/data/middlebury_v2eval --preset default "
             "--compare opencv-sgbm,opencv-bm --fill`.", ""]
    if failed:
        lines += ["Left out (failed on a small test pair when this page was generated): "
                  + "; ".join(f"`{n}` ({msg})" for n, msg in failed.items()), ""]
    lines += ["## Summary: mean over the scenes of each dataset", "",
              "Each dataset's headline metric (%, lower is better; the lowest of a row in bold) per region.", ""]
    lines += pivot_lines(summary, names)
    out = Path(args.out)
    charts = not args.no_charts
    for key, title, rows, mine in sections:
        lines += ["", f"## {title}", ""]
        img = out.parent / "img" / f"results_{key}.png"
        if charts and img.parent.is_dir() and bar_chart(img, title.split(":")[0], rows[0]["metric"], mine, names):
            rel = img.relative_to(out.parent).as_posix()
            lines += [f"![{title.split(':')[0]}: mean {rows[0]['metric']} per region and method]({rel})", ""]
        elif charts:
            print(f"chart for {key} left out (matplotlib missing or no folder {img.parent})", file=sys.stderr)
        lines += [format_table(rows, markdown=True).rstrip()]
    lines += ["", f"Total run time {time.perf_counter() - t_all:.0f} s.", ""]
    from stereo.io import atomic_path

    with atomic_path(out, overwrite=True, what="results page") as tmp:
        tmp.write_text("\n".join(lines))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
