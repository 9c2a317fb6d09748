"""``stereo eval``: one disparity map against its ground truth, or whole datasets (Middlebury, KITTI)."""

from __future__ import annotations

import click

from ._common import (FiniteRange, handle_errors, info, max_pixels_option, output_plan, overwrite_option, progress_bar,
                      quiet_option, refuse_options, scheduler_option)
from .match import match_kwargs, match_options


def _parse_compare(ctx, param, value):
    names = []
    for v in value or ():
        parts = [s.strip().lower() for s in v.split(",")]
        if not all(parts):
            raise click.BadParameter(f"empty method name in {v!r}; expected comma-separated names, e.g. "
                                     f"opencv-sgbm,opencv-bm", param_hint="--compare")
        names += parts
    if not names:
        return []
    from stereo.pipelines.baselines import BASELINES  # the one table of peers

    bad = [n for n in names if n not in BASELINES]
    if bad:
        raise click.BadParameter(f"unknown method {bad[0]!r}; valid: {', '.join(BASELINES)}",
                                 param_hint="--compare")
    return list(dict.fromkeys(names))


def _parse_mask(value: str):
    """``[NAME=]FILE`` -> (region name, path); the name defaults to the file's stem."""
    from pathlib import Path

    if "=" in value and not Path(value).exists():
        name, path = value.split("=", 1)
        if not name.strip() or not path:
            raise click.BadParameter(f"expected NAME=FILE or FILE, got {value!r} (the {'name' if path else 'file'} "
                                     "is empty)", param_hint="--mask")
        return name.strip(), path
    return Path(value).stem, value


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("pred", required=False, type=click.Path(dir_okay=False))
@click.argument("gt", required=False, type=click.Path(dir_okay=False))
@click.option("--gt-scale", type=FiniteRange(min=0, min_open=True), default=None,
              help="Ground-truth scale: disparity = value / scale (default: 1 for PFM/NPY, 256 for 16-bit PNG; "
                   "required for 8-bit PNG/PGM: Tsukuba 16, Venus 8, Teddy/Cones 4, 2005/2006 third size 3).")
@click.option("--pred-scale", type=FiniteRange(min=0, min_open=True), default=None,
              help="Scale of PRED, as --gt-scale (default: 1 for PFM/NPY, 256 for 16-bit PNG).")
@click.option("--mask", "masks", multiple=True, metavar="[NAME=]FILE",
              help="Region mask image (repeatable): pixels whose channel 0 is 255 (or nonzero in a 0/1 mask) are "
                   "evaluated, e.g. Middlebury nonocc.png / all.png / disc.png. The region is named NAME or the "
                   "file's stem. Default: one region 'all' = every pixel with known ground truth.")
@click.option("--threshold", "thresholds", multiple=True, type=FiniteRange(min=0),
              help="Error threshold in pixels for a bad-T percentage (repeatable; default 0.5, 1, 2 and 4).")
@click.option("--confidence", "confidence_path", type=click.Path(dir_okay=False), default=None,
              help="Confidence map in [0, 1] of PRED (.pfm/.npy, from stereo match --confidence): print its "
                   "sparsification AUC (Hu & Mordohai 2012) per region and threshold, next to the optimal and the "
                   "random AUC.")
@click.option("--dataset", type=click.Path(file_okay=False), default=None,
              help="Evaluate every scene found under this folder (Middlebury v2 / 2001 / 2003 / 2005-2006 / "
                   "MiddEval3, KITTI 2012 / 2015 layouts, searched recursively) instead of PRED GT.")
@match_options
@click.option("--compare", multiple=True, callback=_parse_compare, metavar="LIST",
              help="With --dataset: also run these OpenCV peers, comma-separated: opencv-sgbm (StereoSGBM "
                   "MODE_HH, block 5), opencv-sgbm3way (the same in MODE_SGBM_3WAY), opencv-bm (StereoBM, "
                   "block 9). --fill applies to them too.")
@click.option("--only-compare", is_flag=True, default=False,
              help="With --dataset: run only the --compare methods, not ours.")
@click.option("--scene", "scene_patterns", multiple=True, metavar="GLOB",
              help="With --dataset: evaluate only scenes whose name (path under DIR) or kind (middlebury-v2, "
                   "middeval3, kitti-2015 ...) matches this shell pattern (repeatable).")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="With --dataset: folder (created if missing) for each disparity (<scene>/<method>.pfm), "
                   "its colourised error map (<scene>/<method>-error.png) and results.csv/.json/.md.")
@click.option("--format", "fmt", type=click.Choice(["table", "csv", "json"]), default="table", show_default=True,
              help="What is printed on stdout: an aligned table, CSV or JSON.")
@scheduler_option("scenes (with --dataset)")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def eval_cmd(pred, gt, gt_scale, pred_scale, masks, thresholds, confidence_path, dataset, preset, cost, window, optimizer,
             iterations, seed, paths,
             p1, p2, lambda_ad, uniqueness, no_lr_check, no_subpixel, fill, segments, compare, only_compare, scene_patterns,
             out, fmt, scheduler, overwrite, quiet):
    """Evaluate disparity maps against ground truth.

    \b
    stereo eval PRED GT [--gt-scale S] [--mask FILE]... [--threshold T]...
        metrics of one map: bad-T % (error > T px or invalid), avg / rms error (px, valid predictions),
        A50/A90/A95/A99 error quantiles, invalid %, KITTI D1 %.
    stereo eval --dataset DIR [--preset NAME | match options] [--compare opencv-sgbm,opencv-bm] [--out DIR]
        runs matching on every scene and prints scene x method x region with the benchmark's metric
        (Middlebury v2/2001-2006 bad-1, MiddEval3 bad-2, KITTI D1) and the time per scene.

    The protocol (excluded pixels, invalid predictions) is in docs/evaluation.md.
    """
    if dataset is None:
        if pred is None or gt is None:
            raise click.UsageError("give PRED and GT (one map), or --dataset DIR")
        single = {"pred", "gt", "gt_scale", "pred_scale", "masks", "thresholds", "confidence_path", "fmt", "quiet",
                  "max_pixels"}
        refuse_options({p.name for p in click.get_current_context().command.params} - single,
                       "to --dataset, not to PRED GT")
        _single(pred, gt, gt_scale, pred_scale, masks, thresholds, fmt, confidence_path)
        return
    if confidence_path is not None:
        raise click.UsageError("--confidence applies to PRED GT, not to --dataset")
    if pred is not None or gt is not None:
        raise click.UsageError("give either PRED GT or --dataset DIR, not both")
    if masks or gt_scale is not None or pred_scale is not None:
        raise click.UsageError("--mask, --gt-scale and --pred-scale apply to PRED GT, not to --dataset")
    if only_compare and not compare:
        raise click.UsageError("--only-compare needs --compare LIST")
    kw = match_kwargs(preset, cost, window, optimizer, paths, p1, p2, lambda_ad, uniqueness, no_lr_check, no_subpixel,
                      fill, iterations, seed, segments)
    _dataset(dataset, kw, compare, only_compare, scene_patterns, thresholds, out, fmt, overwrite, quiet, scheduler)


def _single(pred, gt, gt_scale, pred_scale, masks, thresholds, fmt, confidence_path=None):
    from stereo.errors import InputError
    from stereo.evaluate.datasets import read_mask
    from stereo.evaluate.metrics import DEFAULT_THRESHOLDS, check_ground_truth, evaluate_regions
    from stereo.evaluate.tables import metrics_table
    from stereo.io.disparity import read_disparity

    g = read_disparity(gt, scale=gt_scale)
    p = read_disparity(pred, scale=pred_scale, scale_option="--pred-scale")
    if p.shape != g.shape:
        raise InputError(f"PRED {pred!r} is {p.shape[1]}x{p.shape[0]} but GT {gt!r} is {g.shape[1]}x{g.shape[0]}; "
                         f"they must have the same size")
    c = None if confidence_path is None else _read_confidence(confidence_path, g.shape)
    regions = {}
    for spec in masks:
        name, path = _parse_mask(spec)
        if name in regions:
            raise InputError(f"--mask: two masks are named {name!r}; name them with NAME=FILE")
        regions[name] = read_mask(path, shape=g.shape)
    check_ground_truth(g, masks=regions, name=f"GT {gt!r}")
    res = evaluate_regions(p, g, regions, thresholds=tuple(thresholds) or DEFAULT_THRESHOLDS)
    # every refusal comes before the first line of output
    report = "" if c is None else _confidence_report(confidence_path, c, p, g, regions, tuple(thresholds) or (2.0,))
    from ._common import warn

    for name in [name for name, m in res.items() if not m.get("n")]:
        warn(f"region {name!r} holds no pixel with known ground truth; its metrics are undefined")
    click.echo(metrics_table(res, fmt=fmt), nl=False)
    click.echo(report, nl=False)


def _read_confidence(path, shape):
    """The confidence map ``path`` (as ``stereo match --confidence`` writes it: in [0, 1], NaN / inf where the
    disparity is invalid), checked against the ground truth's ``shape``."""
    import numpy as np

    from stereo.errors import InputError
    from stereo.io.disparity import read_disparity

    c = read_disparity(path, scale=1.0)
    if c.shape != shape:
        raise InputError(f"--confidence {path!r} is {c.shape[1]}x{c.shape[0]} but GT is {shape[1]}x{shape[0]}")
    v = c[np.isfinite(c)]
    if v.size == 0:
        raise InputError(f"--confidence {path!r} has no pixel with a confidence (every value is NaN or inf)")
    if v.min() < 0 or v.max() > 1:
        raise InputError(f"--confidence {path!r} holds values from {v.min():g} to {v.max():g}; a confidence is in "
                         f"[0, 1] (as stereo match --confidence writes it)")
    return c


def _confidence_report(path, c, p, g, regions, thresholds) -> str:
    """Sparsification AUC lines of the confidence map ``c`` (one per region and threshold)."""
    import numpy as np

    from stereo.errors import InputError
    from stereo.refine.confidence import sparsification

    err = np.abs(p.astype(np.float64) - g)
    lines, counted = [], 0
    for name, m in (regions or {"all": None}).items():
        for t in thresholds:
            s = sparsification(c, err, threshold=t, mask=m)
            counted += s["count"]
            lines.append(f"confidence {name} bad-{t:g}: AUC {s['auc']:.4f} (optimal {s['optimal']:.4f}, random "
                         f"{s['random']:.4f}) over {s['count']} pixels with a disparity and ground truth")
    if not counted:
        raise InputError(f"--confidence {path!r}: no pixel has a confidence, a disparity in PRED and known ground "
                         f"truth{' inside the masks' if regions else ''}; the AUC is undefined")
    return "\n".join(lines) + "\n"


def _method_name(kw):
    extra = [f"{k}={v}" for k, v in kw.items() if k not in ("preset", "fill") and v is not None]
    return "+".join([kw["preset"], *extra])


def _dataset(root, kw, compare, only_compare, patterns, thresholds, out, fmt, overwrite, quiet, scheduler="threads"):
    import os
    from pathlib import Path

    from stereo.errors import FormatError
    from stereo.evaluate.datasets import find_scenes
    from stereo.evaluate.metrics import DEFAULT_THRESHOLDS
    from stereo.evaluate.run import TABLE_FILES, evaluate_dataset, method_table, output_paths, select_scenes
    from stereo.evaluate.tables import errors_of, format_table, to_csv, to_json
    from stereo.pipelines.baselines import get_method

    fill = kw["fill"]
    specs = {}  # column -> (method, fill, options): Dask workers build the matchers from these
    if not only_compare:
        options = {k: v for k, v in kw.items() if k not in ("preset", "fill") and v is not None}
        specs[_method_name(kw)] = (kw["preset"], fill, options)
    for name in compare:
        specs[name] = (name, fill, {})
    methods = method_table({k: get_method(m, fill=f, **o) for k, (m, f, o) in specs.items()})
    scenes = select_scenes(find_scenes(root), patterns)
    if out is not None:
        o = Path(out)
        planned = [o / f for f in TABLE_FILES] + [p for s in scenes for m in methods
                                                  for p in output_paths(s, m, o).values()]
        existing = [p for p in planned if os.path.lexists(p)]  # a symbolic link counts, even a dangling one
        if existing and not overwrite:
            raise FormatError(f"{len(existing)} of the {len(planned)} outputs planned in {out!r} exist already (from "
                              f"an earlier or interrupted run, e.g. {str(existing[0])!r}); pass --overwrite to compute "
                              f"them again, or choose another --out")
        plan = output_plan(overwrite, inputs=[])
        plan.add_folder(o, what="--out")
        plan.check()
    ts = tuple(thresholds) or DEFAULT_THRESHOLDS
    info(f"{len(scenes)} scene(s), method(s): {', '.join(methods)}", quiet)
    with progress_bar(quiet, "evaluating") as bar:
        if scheduler == "threads":
            rows = evaluate_dataset(scenes, methods, thresholds=ts, out=out, overwrite=overwrite, progress=bar)
        else:  # one task per scene on the Dask workers
            from stereo.pipelines.batch import evaluate_scenes

            rows = evaluate_scenes(scenes, specs, thresholds=ts, out=out, overwrite=overwrite, scheduler=scheduler,
                                   progress=bar)
    if out is not None and not all(r.get("error") for r in rows):  # else nothing was written
        info(f"wrote disparities, error maps and results.csv, results.json, results.md to {out}", quiet)
    if fmt == "csv":
        click.echo(to_csv(rows), nl=False)
    elif fmt == "json":
        click.echo(to_json(rows))
    else:
        click.echo(format_table(rows), nl=False)
    errs = errors_of(rows)
    if errs and all(r.get("error") for r in rows):
        from stereo.errors import FormatError

        raise FormatError(f"no scene could be evaluated; first error: {errs[0][0]} / {errs[0][1]}: {errs[0][2]}")
    if errs:  # the table and files of the other scenes are written; the run still fails
        from stereo.errors import FormatError

        n_bad = len({s for s, _, _ in errs})
        raise FormatError(f"{n_bad} of {len(scenes)} scene(s) could not be evaluated with every method (see the "
                          f"'error' rows); first: {errs[0][0]} / {errs[0][1]}: {errs[0][2]}")
