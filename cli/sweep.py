"""``stereo sweep``: plane-sweep depth map of a posed image set (a thin layer over :func:`stereo.sweep`)."""

from __future__ import annotations

import sys
from pathlib import Path

import click
from stereo.costs.sweep import SWEEP_AGGREGATES, SWEEP_COSTS
from stereo.geometry.homography import SPACINGS
from stereo.pipelines.sweep import PRESETS, SWEEP_OPTIMIZERS

from ._common import (bbox_option, checked_by, FINITE, FiniteRange, handle_errors, info, max_pixels_option,
                      output_plan, overwrite_option, progress_bar, quiet_option, scheduler_option, warn)



def _split_names(values) -> list[str]:
    out = []
    for v in values or ():
        out.extend(s for s in v.replace(",", " ").split() if s)
    return out


def _default_images(cameras_path: Path, first: str) -> Path:
    """Folder of the images when --images is not given: the camera file's folder or an images/ beside it."""
    from stereo.io.images import find_image

    base = cameras_path if cameras_path.is_dir() else cameras_path.parent
    for c in (base, base / "images", base.parent / "images", base.parent.parent / "images"):
        if find_image(c, first) is not None:
            return c
    return base


def _write_confidence(path, conf):
    from stereo.io.disparity import write_disparity

    p = Path(path)
    write_disparity(p, conf, scale=65535.0 if p.suffix.lower() == ".png" else 1.0, scale_option=None)


def _inverse(depth):
    import numpy as np

    with np.errstate(divide="ignore", invalid="ignore"):
        return (1.0 / depth).astype(np.float32)


def _check_range(value):
    from stereo.pipelines.sweep import _check_range as check

    if value:  # click passes () when the option is absent
        check(value)


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--cameras", "cameras", required=True, type=click.Path(exists=True),
              help="Camera set: Middlebury *_par.txt, COLMAP text model (folder or cameras.txt), a VGG folder "
                   "(2D/*.P) or this project's cameras.json (format in docs/sweep.md).")
@click.option("--images", "images", type=click.Path(exists=True, file_okay=False), default=None,
              help="Folder of the images, named as in the camera set (default: the camera file's folder, or an "
                   "images/ folder next to it).")
@click.option("--ref", "refs", multiple=True, metavar="NAME",
              help="Reference view (an image name of the camera set). With --all it may be repeated to compute "
                   "only those views.")
@click.option("--sources", "sources", multiple=True, metavar="NAME",
              help="Source views: repeat the option or give a comma-separated list (default: the "
                   "--num-sources best views by overlap and triangulation angle, on both sides of the reference).")
@click.option("--num-sources", type=click.IntRange(1, 255), default=None,
              help="Number of source views chosen automatically (default: every useful view, at most 8).")
@click.option("--preset", type=click.Choice(list(PRESETS)), default="default", show_default=True,
              help="Method settings: fast, default or quality (docs/sweep.md); the options below override them.")
@click.option("-o", "--output", "output", required=True, type=click.Path(),
              help="Depth map (camera z in the units of the cameras' translation): .pfm (float, inf = invalid), "
                   ".npy (float32, NaN = invalid) or .png (16-bit, depth x 256, 0 = invalid). With --all: a "
                   "folder (created if missing) receiving <view>.pfm per view and cameras.json.")
@click.option("--depth-range", nargs=2, type=FINITE, default=None, metavar="NEAR FAR",
              callback=checked_by(_check_range),
              help="Depth range swept, in the units of the cameras' translation (default: from the camera "
                   "set's 3D points, else --bbox).")
@bbox_option("World bounding box of the scene (min and max corner); gives each view's depth range.")
@click.option("--planes", type=click.IntRange(2, 65535), default=None,
              help="Number of sweep planes (default: planes 0.5 px apart in the widest source view, 16-256).")
@click.option("--spacing", type=click.Choice(list(SPACINGS)), default="inverse", show_default=True,
              help="Planes uniform in inverse depth (= in disparity) or in depth.")
@click.option("--cost", type=click.Choice(list(SWEEP_COSTS), case_sensitive=False), default=None,
              help="Photo-consistency: zncc (1 - ZNCC), sad (mean absolute difference), ad (single pixel), "
                   "ssd (mean squared difference), census (Hamming distance), ad-census (census + pixel AD, "
                   "Mei et al. 2011). Default: the preset's (ad-census; zncc with --preset fast).")
@click.option("--window", type=int, default=None, help="Odd window size in pixels (default: the preset's, 5).")
@click.option("--aggregate", type=click.Choice(list(SWEEP_AGGREGATES), case_sensitive=False), default=None,
              help="Combination over source views: sum (mean of the views that see a point; Okutomi-Kanade) or "
                   "best-k (mean of the best half; occlusion-robust, Kang-Szeliski-Chai). Default: best-k.")
@click.option("--k", "kbest", type=click.IntRange(1, 255), default=None,
              help="Views kept by best-k (default: half of the sources, rounded up).")
@click.option("--min-views", type=click.IntRange(1, 255), default=1, show_default=True,
              help="Hypotheses seen by fewer source views get the maximum cost.")
@click.option("--normal", "normals", multiple=True, nargs=3, type=FINITE, metavar="NX NY NZ",
              help="Also sweep planes with this normal (reference camera frame); repeatable.")
@click.option("--optimizer", type=click.Choice(list(SWEEP_OPTIMIZERS), case_sensitive=False), default=None,
              help="wta (winner-take-all), sgm (semi-global matching over the plane labels; the presets'), tv "
                   "(DTAM's Huber-TV energy, Newcombe et al. 2011).")
@click.option("--median", type=click.Choice(["0", "3", "5"]), default=None,
              help="Median filter of the inverse depth (0 = off; default: the preset's, 3).")
@click.option("--weighted-median/--no-weighted-median", default=None,
              help="Weighted median of the inverse depth guided by the reference image (default: the preset's, on).")
@click.option("--min-confidence", type=FiniteRange(0, 1), default=0.0, show_default=True,
              help="Invalidate pixels whose peak-ratio confidence (c2 - c1) / c2 is lower.")
@click.option("--min-texture", type=FiniteRange(0), default=None,
              help="Invalidate large black regions of the reference (an unlit background): pixels in a window "
                   "whose intensity standard deviation is below this (grey levels) and whose mean is within 4x "
                   "this of the image's black level, in connected regions of >= 1 % of the image; lit flat "
                   "surfaces are kept (default: the preset's, 2; 0 = off).")
@click.option("--scale", type=FiniteRange(0.05, 4.0), default=1.0, show_default=True,
              help="Resize images and cameras by this factor first (0.5 = half size, 4x faster).")
@click.option("--ply", type=click.Path(dir_okay=False), default=None,
              help="Also write the coloured point cloud (world coordinates) as PLY; with --all one file holding "
                   "the points of every view.")
@click.option("--preview", type=click.Path(), default=None,
              help="Also write a colour preview of inverse depth (PNG); with --all a folder of <view>.png.")
@click.option("--confidence", type=click.Path(), default=None,
              help="Also write the confidence map in [0, 1] (.pfm/.npy, or 16-bit .png scaled by 65535); with "
                   "--all a folder of <view>.pfm.")
@click.option("--geometric", is_flag=True, default=False,
              help="With --all: a second pass keeping only the pixels that a source view's depth map confirms "
                   "(forward-backward reprojection <= 1 px, depth within 1 %; COLMAP's geom_consistency test).")
@click.option("--all", "all_views", is_flag=True, default=False,
              help="Compute a depth map for every view (or every --ref) into the folder -o, plus cameras.json.")
@scheduler_option("views (with --all)")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def sweep(cameras, images, refs, sources, num_sources, preset, output, depth_range, bbox, planes, spacing, cost,
          window, aggregate, kbest, min_views, normals, optimizer, median, weighted_median, min_confidence,
          min_texture, scale, ply, preview, confidence, geometric, all_views, scheduler, overwrite, quiet):
    """Depth map of a reference view from posed images by plane sweeping.

    Planes are swept through the reference camera's frustum; every source image is warped onto each plane
    by its homography and scored against the reference (see docs/sweep.md). Example (Middlebury temple):

        stereo sweep --cameras templeRing/templeR_par.txt --ref templeR0001.png -o d.pfm
        --bbox -0.023 -0.038 -0.092 0.079 0.122 -0.017 --ply d.ply
    """
    from stereo.errors import InputError

    src_names = _split_names(sources)
    kw = dict(preset=preset, depth_range=tuple(depth_range) if depth_range else None,
              bbox=bbox, planes=planes, spacing=spacing,
              cost=cost.lower() if cost else None, window=window, aggregate=aggregate.lower() if aggregate else None,
              k=kbest, min_views=min_views, normals=[tuple(n) for n in normals] or None,
              optimizer=optimizer.lower() if optimizer else None, median=None if median is None else int(median),
              weighted_median=weighted_median, min_confidence=min_confidence, min_texture=min_texture, scale=scale)
    from stereo.io import DISPARITY_FORMATS, PLY_FORMATS, PREVIEW_FORMATS
    from stereo.io.cameras import read_cameras
    from stereo.io.images import find_image

    if all_views and src_names:
        raise click.UsageError("--sources cannot be used with --all (each view picks its own sources)")
    if all_views and geometric and scheduler != "threads":
        raise click.UsageError("--geometric runs with the threads scheduler (it needs every view's depth map)")
    if not all_views and geometric:
        raise click.UsageError("--geometric checks the views against each other: it needs --all")
    if not all_views and scheduler != "threads":
        raise click.UsageError("--scheduler applies to --all (one task per view)")
    if not all_views and len(refs) != 1:
        raise click.UsageError("give exactly one --ref NAME (or --all)")
    cams = read_cameras(cameras, **({"images_dir": images} if images else {}))
    img_dir = Path(images) if images else _default_images(Path(cameras), next(iter(cams)))
    plan = output_plan(overwrite, inputs=[cameras])
    plan.add_input(*[p for p in (find_image(img_dir, n) for n in cams) if p is not None])
    if all_views:
        _sweep_all(cams, img_dir, list(refs) or None, Path(output), dict(kw, geometric=geometric) if geometric else kw,
                   num_sources, ply, preview, confidence, plan, quiet, scheduler)
        return
    ref = refs[0]
    for p, what, formats in ((output, "depth output", DISPARITY_FORMATS), (ply, "--ply", PLY_FORMATS),
                             (preview, "--preview", PREVIEW_FORMATS), (confidence, "--confidence", DISPARITY_FORMATS)):
        if p is not None:
            plan.add(p, what=what, formats=formats)
    plan.check()
    from stereo.pipelines.sweep import sweep as run

    with progress_bar(quiet, f"sweeping {ref}") as bar:
        res = run(img_dir, cams, ref, sources=src_names or None, num_sources=num_sources, progress=bar, **kw)
    import numpy as np

    ok = np.isfinite(res.depth)
    info(f"{ref}: {res.depth.shape[1]}x{res.depth.shape[0]}, {res.options['planes']} planes "
         f"{res.depths[0]:.4g}..{res.depths[-1]:.4g}, sources {_source_list(res)}; "
         f"{100 * ok.mean():.1f} % valid; {res.timings['total']:.1f} s", quiet)
    if not ok.any():
        raise InputError("no valid depth (nothing written): check the depth range and the source views")
    with plan.commit() as tmp:
        _write_one(res, tmp[Path(output)], ply and tmp[Path(ply)], preview and tmp[Path(preview)],
                   confidence and tmp[Path(confidence)])


def _source_list(res) -> str:
    """The chosen source views with their triangulation angles, e.g. ``v2.png (7.6 deg), v4.png (7.7 deg)``."""
    ang = res.options.get("source_angles") or {}
    return ", ".join(f"{s} ({ang[s]:.1f} deg)" if s in ang else s for s in res.sources)


def _write_one(res, output, ply, preview, confidence):
    from stereo.io.disparity import write_disparity

    write_disparity(output, res.depth, scale_option=None)
    if confidence:
        _write_confidence(confidence, res.confidence)
    if preview:
        from stereo.io.preview import write_preview

        write_preview(preview, _inverse(res.depth))
    if ply:
        from stereo.io.ply import write_ply

        pts, cols = res.points()
        write_ply(ply, pts, cols)


def _sweep_all(cams, img_dir, refs, out_dir: Path, kw, num_sources, ply, preview, confidence, plan, quiet,
               scheduler="threads"):
    import numpy as np

    from stereo.errors import InputError
    from stereo.geometry.camera import Camera
    from stereo.io import PLY_FORMATS
    from stereo.io.cameras import view_stems, write_cameras_json
    from stereo.io.disparity import write_disparity
    from stereo.pipelines.sweep import sweep_all

    names = refs or list(cams)
    for r in names:
        if r not in cams:
            raise InputError(f"reference view {r!r} is not in the camera set")
    stems = view_stems(names)  # one naming rule, injective (refused up front if two views collide)
    # every output is planned and checked before the long computation
    for d, what in ((out_dir, "--output"), (preview, "--preview"), (confidence, "--confidence")):
        if d is not None:
            plan.add_folder(d, what=what)
    plan.add(out_dir / "cameras.json", what="cameras file", formats=(".json",))
    for s in stems.values():  # a view without any valid depth is left out (below)
        plan.add(out_dir / f"{s}.pfm", what="depth map", required=False)
        if preview:
            plan.add(Path(preview) / f"{s}.png", what="preview", required=False)
        if confidence:
            plan.add(Path(confidence) / f"{s}.pfm", what="confidence map", required=False)
    if ply:
        plan.add(ply, what="--ply", formats=PLY_FORMATS)
    plan.check()
    written, empty = {}, []
    clouds, colours = [], []

    def write(res):
        s = stems[res.name]
        if not np.isfinite(res.depth).any():  # nothing to write or fuse: said once at the end
            empty.append(res.name)
            return
        write_disparity(tmp[out_dir / f"{s}.pfm"], res.depth)
        if confidence:
            write_disparity(tmp[Path(confidence) / f"{s}.pfm"], res.confidence)
        if preview:
            from stereo.io.preview import write_preview

            write_preview(tmp[Path(preview) / f"{s}.png"], _inverse(res.depth))
        if ply:
            pts, cols = res.points()
            clouds.append(pts.astype(np.float32))
            colours.append(cols)
        c = res.camera
        written[res.name] = Camera(c.K, c.R, c.t, c.width, c.height, c.name,
                                   dict(c.extra, depth_range=(float(res.depths[0]), float(res.depths[-1]))))
        # one line per view when there is no progress bar (stderr not a terminal)
        info(f"{res.name}: sources {_source_list(res)}; {100 * np.isfinite(res.depth).mean():.1f} % valid",
             quiet or sys.stderr.isatty())

    with plan.commit() as tmp, progress_bar(quiet, "sweeping views") as bar:
        if scheduler == "threads":
            sweep_all(img_dir, cams, refs=names, on_result=write, keep=False, progress=bar, num_sources=num_sources,
                      **kw)
        else:  # one task per view on the Dask workers, results written here in order
            from stereo.pipelines.batch import sweep_views

            for res in sweep_views(img_dir, cams, names, scheduler=scheduler, progress=bar, num_sources=num_sources,
                                   **kw):
                write(res)
        if not written:
            raise InputError("no view has valid depth (nothing written): check the depth range and the source views")
        write_cameras_json(tmp[out_dir / "cameras.json"], written)
        if ply:
            from stereo.io.ply import write_ply

            write_ply(tmp[Path(ply)], np.concatenate(clouds) if clouds else np.zeros((0, 3), np.float32),
                      np.concatenate(colours) if colours and colours[0] is not None else None)
    if empty:
        warn(f"{len(empty)} view(s) without any valid depth left out: {', '.join(empty)} (check the depth range and "
             "their source views)")
    info(f"{len(written)} depth maps and cameras.json written to {str(out_dir)!r}", quiet)
