"""``stereo match``: disparity (and depth, point cloud, preview) of a rectified pair."""

from __future__ import annotations

from pathlib import Path

import click

from stereo.costs import COSTS
from stereo.pipelines.match import METHODS, PRESETS

from ._common import (background_compile, checked_by, FINITE, FiniteRange, handle_errors, info, max_pixels_option,
                      output_plan, overwrite_option, progress_bar, quiet_option, scheduler_option, warn)


def _check_tile(value):
    from stereo.pipelines.tiled import parse_tile

    parse_tile(value)


def _check_memory(value):
    from stereo.pipelines.tiled import parse_size

    parse_size(value, "--max-memory")


def parse_window(value):
    """``K`` (square) or ``HxW`` (rows x columns); None stays None."""
    if value is None:
        return None
    text = str(value).lower().replace(" ", "")
    try:
        if "x" in text:
            a, b = text.split("x")
            return (int(a), int(b))
        return int(text)
    except ValueError:
        raise click.BadParameter(f"expected K or HxW (e.g. 5 or 7x9), got {value!r}", param_hint="--window") from None


def match_options(f):
    """Options that choose the method; shared by `stereo match` and `stereo eval --dataset`."""
    opts = [
        click.option("--preset", type=click.Choice(list(PRESETS), case_sensitive=False), default="default",
                     show_default=True,
                     help="Method preset: fast (AD+census 5x5 + 4-path SGM), default (AD+census 7x9 + 4-path SGM), "
                          "quality (default + weighted median), local (guided-filtered census + WTA), "
                          "patchmatch (slanted-plane PatchMatch Stereo, no cost volume in the search; default's map as a "
                          "bounded prior). "
                          "Options below override single settings of the preset."),
        click.option("--cost", type=click.Choice(list(COSTS), case_sensitive=False), default=None,
                     help="Matching cost (default: the preset's)."),
        click.option("--window", default=None, metavar="K|HxW",
                     help="Cost window in pixels: odd K for a square, or HxW (e.g. 7x9 for census).",
                     callback=lambda ctx, p, v: parse_window(v)),
        click.option("--optimizer", type=click.Choice(list(METHODS), case_sensitive=False), default=None,
                     help="wta = winner-take-all, dp = scanline dynamic programming, sgm = semi-global matching, "
                          "patchmatch = slanted-plane PatchMatch (Bleyer et al. 2011; --window is its support window)."),
        click.option("--iterations", type=int, default=None,
                     help="PatchMatch: propagation iterations at full size (default 3)."),
        click.option("--seed", type=int, default=None, help="PatchMatch: seed of the random search (default 0)."),
        click.option("--paths", type=click.Choice(["4", "8", "16"]), default=None,
                     help="SGM path directions (default: the preset's)."),
        click.option("--p1", type=click.IntRange(min=0), default=None, help="SGM penalty for a disparity change of 1, in cost units (the presets' AD+census "
                          "costs run 0..31; default: 0.4 of the cost range)."),
        click.option("--p2", type=click.IntRange(min=0), default=None, help="SGM penalty for larger jumps, in cost units, >= P1 (default: 1.2 of the cost range)."),
        click.option("--lambda-ad", "lambda_ad", type=FiniteRange(min=0, min_open=True), default=None,
                     help="AD+census: scale of the AD term, rho(c) = 1 - exp(-c / lambda) (presets: 30; Mei et al. "
                          "10; larger = less weight on colour differences)."),
        click.option("--uniqueness", type=FiniteRange(0, 100), default=None,
                     help="WTA uniqueness margin in percent (0 = off)."),
        click.option("--no-lr-check", is_flag=True, default=False, help="Skip the left-right consistency check."),
        click.option("--no-subpixel", is_flag=True, default=False, help="Integer disparities only."),
        click.option("--fill", is_flag=True, default=False,
                     help="Fill invalid pixels (background-favouring) so the map is dense."),
        click.option("--segments/--no-segments", default=None,
                     help="With --fill: invalid pixels of a colour segment whose valid disparities fit one plane "
                          "take that plane first (default: on for quality and patchmatch)."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def match_kwargs(preset, cost, window, optimizer, paths, p1, p2, lambda_ad, uniqueness, no_lr_check, no_subpixel,
                 fill, iterations=None, seed=None, segments=None):
    """Keyword arguments of :func:`stereo.match` from the shared options (checked before any work)."""
    for name, v in (("--p1", p1), ("--p2", p2)):
        if v is not None and not (v >= 0 and float(v).is_integer()):
            raise click.BadParameter(f"SGM penalties are whole numbers >= 0 in 8-bit cost units, got {v:g}",
                                     param_hint=name)
    if p1 is not None and p2 is not None and p2 < p1:
        raise click.BadParameter(f"--p2 ({p2:g}) must be at least --p1 ({p1:g})", param_hint="--p2")
    kw = dict(preset=preset.lower(), cost=cost, window=window, optimizer=optimizer,
              paths=None if paths is None else int(paths), p1=p1, p2=p2, lambda_ad=lambda_ad, uniqueness=uniqueness,
              lr_check=False if no_lr_check else None, subpixel=False if no_subpixel else None, fill=fill)
    if segments is not None:
        if not fill:
            raise click.UsageError("--segments/--no-segments act on filled pixels: give --fill too")
        kw["segments"] = segments
    if iterations is not None:
        kw["iterations"] = iterations
    if seed is not None:
        kw["seed"] = seed
    return kw


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("left", type=click.Path(dir_okay=False))
@click.argument("right", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "output", required=True, type=click.Path(dir_okay=False),
              help="Disparity output; format from the extension: .pfm (float, inf = invalid), .png (16-bit, "
                   "value = disparity x --scale, 0 = invalid) or .npy (float32, NaN = invalid).")
@click.option("--ndisp", type=int, default=None,
              help="Number of disparities searched, in pixels (default: from --calib, else estimated from "
                   "a coarse dense match of the pair reduced to about 200 px wide).")
@click.option("--min-disp", type=int, default=None,
              help="Smallest disparity searched, in pixels (default 0; with neither --ndisp nor --calib, "
                   "from the same estimate).")
@click.option("--calib", type=click.Path(dir_okay=False), default=None,
              help="Middlebury calib.txt: sets the disparity range and enables --depth/--ply in millimetres.")
@click.option("--focal", type=FINITE, default=None, help="Focal length in pixels (for --depth/--ply without --calib).")
@click.option("--baseline", type=FINITE, default=None,
              help="Baseline (for --depth/--ply without --calib); depth comes out in its units.")
@match_options
@click.option("--rig", type=click.Path(dir_okay=False), default=None,
              help="Rig file (OpenCV YAML/XML with K1 D1 K2 D2 R T image_size, JSON, Middlebury calib.txt, KITTI "
                   "calibration): the pair is rectified first; the disparity is in the rectified left frame and "
                   "--depth/--ply use the rectified Q (units of T).")
@click.option("--alpha", type=FiniteRange(0, 1), default=1.0, show_default=True,
              help="With --rig: 0 keeps only pixels valid in both rectified views, 1 every original pixel.")
@click.option("--frame", type=click.Choice(["rectified", "original"]), default="rectified", show_default=True,
              help="With --rig: 'original' writes --depth on the original left image's pixel grid (Z in that "
                   "camera's frame) and --ply points in that camera's frame.")
@click.option("--refine-rectification/--no-refine-rectification", "refine_rect", default=None,
              help="Correct the residual vertical disparity (row offset, rotation, scale) measured from feature "
                   "matches before matching (default: on with --rig).")
@click.option("--mask", "mask_path", type=click.Path(dir_okay=False), default=None,
              help="Image of the left view's size: pixels where it is 0 are not matched and invalid in the output.")
@click.option("--roi", type=int, nargs=4, default=None, metavar="X Y W H",
              help="Match only this rectangle of the left image (pixels, inside the image); the rest is invalid.")
@click.option("--confidence", "confidence_path", type=click.Path(dir_okay=False), default=None,
              help="Write the confidence in [0, 1] of every pixel of the disparity (.pfm with inf = invalid, or .npy "
                   "with NaN): left-right difference, peak ratio and curvature of the aggregated cost, combined "
                   "(patchmatch: the left-right difference).")
@click.option("--depth", type=click.Path(dir_okay=False), default=None,
              help="Write the depth map (.pfm, inf = invalid, or .npy; Z = baseline * f / (d + doffs)).")
@click.option("--ply", type=click.Path(dir_okay=False), default=None, help="Write a coloured point cloud (binary PLY).")
@click.option("--normals", type=click.Path(dir_okay=False), default=None,
              help="PatchMatch: write the plane normals, .png (colour: RGB = (n + 1) / 2 of the unit normal in "
                   "(column, row, disparity) space) or .npy (float32 H x W x 3).")
@click.option("--preview", type=click.Path(dir_okay=False), default=None,
              help="Write a colourised disparity PNG (invalid in black); its range is printed.")
@click.option("--scale", type=FiniteRange(min=0, min_open=True), default=256.0, show_default=True,
              help="Scale of 16-bit PNG disparity output (KITTI uses 256).")
@click.option("--gt", type=click.Path(dir_okay=False), default=None,
              help="Ground-truth disparity (PFM, PNG, PGM, NPY): print the error metrics.")
@click.option("--gt-scale", type=FiniteRange(min=0, min_open=True), default=None,
              help="Ground-truth scale: disparity = value / scale (256 for 16-bit PNG; Tsukuba 16, Venus 8, "
                   "Teddy/Cones 4 for the 8-bit Middlebury files).")
@click.option("--tile", default=None, metavar="HxW", callback=checked_by(_check_tile),
              help="Match in tiles of H rows x W columns (plus overlap margins) and stitch them (default: only when "
                   "the memory estimate exceeds --max-memory; see docs/scale.md).")
@click.option("--max-memory", "max_memory", default=None, metavar="SIZE",
              callback=checked_by(_check_memory),
              help="Memory budget, e.g. 3G or 512M: larger pairs are matched in tiles that fit (default: half the "
                   "available memory, at most 4G).")
@scheduler_option("tiles")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def match(left, right, output, ndisp, min_disp, calib, focal, baseline, preset, cost, window, optimizer, iterations,
          seed, paths, p1, p2, lambda_ad, uniqueness, no_lr_check, no_subpixel, fill, segments, rig, alpha, frame,
          refine_rect, mask_path, roi, confidence_path, depth, ply, normals, preview, scale, gt, gt_scale, tile, max_memory,
          scheduler, overwrite, quiet):
    """Disparity map of the rectified pair LEFT, RIGHT (left pixel (r, c) matches right (r, c - d))."""
    from stereo.errors import InputError
    from stereo.io import DISPARITY_FORMATS, PLY_FORMATS, PREVIEW_FORMATS

    kw = match_kwargs(preset, cost, window, optimizer, paths, p1, p2, lambda_ad, uniqueness, no_lr_check, no_subpixel,
                      fill, iterations, seed, segments)
    if normals is not None:
        chosen = (optimizer or PRESETS[preset.lower()]["optimizer"]).lower()
        if chosen != "patchmatch":
            raise InputError("--normals needs a plane-based method: --optimizer patchmatch or --preset patchmatch")
    for name, v in (("--focal", focal), ("--baseline", baseline)):
        if v is not None and not v > 0:
            raise click.BadParameter(f"must be a positive number, got {v:g}", param_hint=name)
    if (calib is not None or rig is not None) and (focal is not None or baseline is not None):
        raise click.UsageError("--calib/--rig give the focal length and the baseline; do not also give "
                               "--focal/--baseline")
    if (depth or ply) and calib is None and rig is None and (focal is None or baseline is None):
        raise InputError("--depth and --ply need --rig FILE or --calib FILE (or both --focal and --baseline)")
    if rig is not None and calib is not None:
        raise InputError("give --rig or --calib, not both (a Middlebury calib.txt can be passed as --rig)")
    if frame == "original" and rig is None:
        raise InputError("--frame original needs --rig (the original frame is the unrectified left camera's)")
    plan = output_plan(overwrite, inputs=[left, right, calib, gt, rig, mask_path])
    plan.add(output, what="output", formats=DISPARITY_FORMATS)
    if depth:
        plan.add(depth, what="--depth", formats=(".pfm", ".npy"))
    if ply:
        plan.add(ply, what="--ply", formats=PLY_FORMATS)
    if preview:
        plan.add(preview, what="--preview", formats=PREVIEW_FORMATS)
    if normals:
        plan.add(normals, what="--normals", formats=(".png", ".npy"))
    if confidence_path:
        plan.add(confidence_path, what="--confidence", formats=(".pfm", ".npy"))
    plan.check()

    from stereo.io.images import read_image
    from stereo.pipelines.tiled import parse_size, parse_tile

    tile = parse_tile(tile)
    if max_memory is not None:
        max_memory = parse_size(max_memory, "--max-memory")
    left_img = read_image(left, keep_8bit=True)
    right_img = read_image(right, keep_8bit=True)
    rig_obj = mask = None
    if rig is not None:
        from stereo.io.rig import read_rig

        rig_obj = read_rig(rig, image_size=(left_img.shape[1], left_img.shape[0]))
        rig_obj.check_size(left_img.shape[1], left_img.shape[0])
    if mask_path is not None:
        m = read_image(mask_path, gray=True)
        if m.shape != left_img.shape[:2]:
            raise InputError(f"--mask {mask_path!r} is {m.shape[1]}x{m.shape[0]}, the left image is "
                             f"{left_img.shape[1]}x{left_img.shape[0]}")
        mask = m > 0
    cal = None
    if calib is not None:
        from stereo.io.calib import read_calib

        cal = read_calib(calib)
    if str(output).lower().endswith(".png"):
        top = (min_disp or 0) + (ndisp if ndisp is not None else (cal.ndisp if cal is not None and cal.ndisp else 0))
        if top and top * scale > 65535:
            raise click.BadParameter(f"disparities up to {top} do not fit a 16-bit PNG at scale {scale:g} (at most "
                                     f"{65535 / scale:g}); use a smaller --scale or a .pfm output",
                                     param_hint="--scale")
    gt_map = None
    if gt is not None:
        from stereo.evaluate.metrics import check_ground_truth
        from stereo.io.disparity import read_disparity

        gt_map = read_disparity(gt, scale=gt_scale)
        if gt_map.shape != left_img.shape[:2]:
            raise InputError(f"ground truth {gt!r} is {gt_map.shape[1]}x{gt_map.shape[0]}, "
                             f"the images are {left_img.shape[1]}x{left_img.shape[0]}")
        check_ground_truth(gt_map, name=f"--gt {gt!r}")  # before matching: the metrics would all be undefined

    import numpy as np

    import stereo

    # with Dask the workers may read the files themselves (by path, when they share this filesystem)
    pair = (left, right) if scheduler != "threads" else (left_img, right_img)
    with progress_bar(quiet, "matching") as bar, background_compile(kw, bar) as bar:
        if rig_obj is not None or mask is not None or roi is not None or refine_rect or confidence_path:
            res = stereo.match(left_img, right_img, ndisp=ndisp, min_disp=min_disp, calib=cal, progress=bar,
                               rig=rig_obj, alpha=alpha, refine_rectification=refine_rect, mask=mask, roi=roi,
                               confidence=confidence_path is not None, tile=tile, max_memory=max_memory,
                               scheduler=scheduler, **kw)
        else:
            res = stereo.match(*pair, ndisp=ndisp, min_disp=min_disp, calib=cal, progress=bar, tile=tile,
                               max_memory=max_memory, scheduler=scheduler, **kw)
    tiles = (f", {res.options['tiles']} tiles of {res.options['tile'][0]}x{res.options['tile'][1]}"
             if res.options.get("tiles") else "")
    info(f"disparity range [{res.min_disp}, {res.min_disp + res.ndisp}), {res.options['cost']} + "
         f"{res.options['optimizer']}{tiles}, {res.timings['total']:.2f} s", quiet)
    if "rectification" in res.report:
        info(f"rectification: {res.report['rectification']}; disparity in the rectified left frame "
             f"{res.disparity.shape[1]}x{res.disparity.shape[0]}", quiet)
    if "row_correction" in res.report:
        from .rectify import format_row_correction

        info(format_row_correction(res.report["row_correction"]), quiet)

    if not np.isfinite(res.disparity).any():
        warn("every disparity is invalid (check the disparity range and the pair)")
    cam = dict(focal=focal, baseline=baseline) if cal is None and rig_obj is None else {}
    if rig_obj is not None:
        cam = dict(frame=frame)
    z = res.depth(**cam) if depth else None
    if z is not None and not np.isfinite(z).any():
        warn("every depth is invalid (no disparity d with d + doffs > 0: check doffs in the calib file)")
    pts = cols = None
    if ply:
        pts, cols = res.points(**cam)
        if len(pts) == 0:
            warn("the point cloud is empty (no valid depth)")

    from stereo.io.disparity import write_disparity

    with plan.commit() as tmp:
        write_disparity(tmp[Path(output)], res.disparity, scale=scale, label=output)
        if confidence_path:
            write_disparity(tmp[Path(confidence_path)], res.confidence, label=confidence_path, scale_option=None)
        if depth:
            write_disparity(tmp[Path(depth)], z, label=depth, scale_option=None)
        if ply:
            from stereo.io.ply import write_ply

            write_ply(tmp[Path(ply)], pts, cols)
        if normals:
            _write_normals(tmp[Path(normals)], res.normals)
        lo = hi = None
        if preview:
            from stereo.io.preview import write_preview

            lo, hi = write_preview(tmp[Path(preview)], res.disparity)
    if ply:
        info(f"point cloud: {len(pts)} points", quiet)
    if preview:
        info(f"preview colour range: {lo:.2f} .. {hi:.2f} px", quiet)
    if gt_map is not None:
        click.echo(format_metrics(res.disparity, gt_map))


def _write_normals(path, normals):
    """The normal map as .npy (float32 H x W x 3) or a colour PNG (RGB = (n + 1) / 2), at ``path``."""
    import numpy as np

    if str(path).lower().endswith(".npy"):
        with open(path, "wb") as fh:
            np.save(fh, np.asarray(normals, np.float32))
        return
    from stereo.io.images import write_image

    rgb = np.clip(np.rint((np.asarray(normals, np.float64) + 1.0) * 127.5), 0, 255).astype(np.uint8)
    write_image(path, rgb, overwrite=True)


def format_metrics(pred, gt) -> str:
    """One line of the standard metrics over the pixels with known ground truth."""
    from stereo.evaluate.metrics import evaluate_disparity

    m = evaluate_disparity(pred, gt)
    return ("bad-0.5 {:.2f}%  bad-1 {:.2f}%  bad-2 {:.2f}%  bad-4 {:.2f}%  avg {:.3f} px  rms {:.3f} px  "
            "invalid {:.2f}%".format(m["bad-0.5"], m["bad-1"], m["bad-2"], m["bad-4"], m["avg"], m["rms"],
                                     m["invalid"]))
