"""``stereo demo``: match the Middlebury 2014 Motorcycle pair that ships with scikit-image."""

from __future__ import annotations

import click
from stereo.pipelines.match import PRESETS

from ._common import (background_compile, handle_errors, info, output_plan, overwrite_option, progress_bar,
                      quiet_option)

# Calibration of scikit-image's quarter-size Motorcycle pair, as given in skimage.data.stereo_motorcycle's
# documentation (Middlebury 2014, Scharstein et al., GCPR 2014).
MOTORCYCLE_FOCAL = 994.978
MOTORCYCLE_CX, MOTORCYCLE_CY = 311.193, 254.877
MOTORCYCLE_DOFFS = 31.086
MOTORCYCLE_BASELINE = 193.001  # mm


def motorcycle():
    """scikit-image's Motorcycle pair and its ground truth, as ``skimage.data.stereo_motorcycle`` gives
    them, read from its data folder by :mod:`stereo.io` (without importing ``skimage.io``, which scans its
    plugins: 0.5-1 s of the command); through scikit-image when the files are not there.

    Returns
    -------
    left, right : (500, 741, 3) uint8
        The RGB pair.
    disparity : (500, 741) float32
        Left ground-truth disparity, NaN where there is none.
    """
    import os

    import numpy as np
    from skimage import data

    folder = getattr(data, "data_dir", None)
    paths = [os.path.join(str(folder), n) for n in ("motorcycle_left.png", "motorcycle_right.png",
                                                     "motorcycle_disp.npz")]
    if folder is None or not all(os.path.isfile(p) for p in paths):
        return data.stereo_motorcycle()
    from stereo.io.images import read_image

    with np.load(paths[2]) as z:
        gt = z["arr_0"]
    return read_image(paths[0], keep_8bit=True), read_image(paths[1], keep_8bit=True), gt


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--out", "out", default="stereo-demo", show_default=True, type=click.Path(file_okay=False),
              help="Folder for the outputs (created if missing).")
@click.option("--preset", type=click.Choice(list(PRESETS)), default="default",
              show_default=True, help="Method preset (see `stereo match --help`).")
@overwrite_option
@quiet_option
@handle_errors
def demo(out, preset, overwrite, quiet):
    """Match the Motorcycle pair (Middlebury 2014, quarter size) shipped with scikit-image, write disparity,
    depth (mm), point cloud and preview into OUT, and print the error against the ground truth next to
    OpenCV's StereoSGBM on the same pair."""
    from pathlib import Path

    import numpy as np

    import stereo

    folder = Path(out)
    names = {k: folder / v for k, v in dict(disparity="disparity.pfm", depth="depth.pfm", ply="points.ply",
                                            preview="preview.png").items()}
    plan = output_plan(overwrite)
    plan.add_folder(folder, what="--out")
    for k, p in names.items():
        plan.add(p, what=k)
    plan.check()
    left, right, gt = motorcycle()
    gt = np.where(np.isfinite(gt), gt, np.nan).astype(np.float32)
    finite = gt[np.isfinite(gt)]
    ndisp = int(16 * np.ceil((np.ceil(finite.max()) + 1) / 16))
    info(f"Motorcycle {left.shape[1]}x{left.shape[0]}, {ndisp} disparities, preset {preset}", quiet)
    with progress_bar(quiet, "matching") as bar, background_compile(
            dict(preset=preset, fill=True), bar, ndisp=ndisp, channels=3 if left.ndim == 3 else 1) as bar:
        res = stereo.match(left, right, ndisp=ndisp, preset=preset, fill=True, progress=bar)

    from stereo.io.disparity import write_disparity, write_pfm
    from stereo.io.ply import write_ply
    from stereo.io.preview import write_preview

    cam = dict(focal=MOTORCYCLE_FOCAL, baseline=MOTORCYCLE_BASELINE, doffs=MOTORCYCLE_DOFFS)
    depth = res.depth(**cam)
    pts, cols = res.points(cx=MOTORCYCLE_CX, cy=MOTORCYCLE_CY, **cam)
    with plan.commit() as tmp:
        write_disparity(tmp[names["disparity"]], res.disparity, label=names["disparity"], scale_option=None)
        write_pfm(tmp[names["depth"]], np.where(np.isfinite(depth), depth, np.inf).astype(np.float32))
        write_ply(tmp[names["ply"]], pts, cols)
        write_preview(tmp[names["preview"]], res.disparity)

    from .match import format_metrics

    click.echo(f"wrote {', '.join(str(p) for p in names.values())}")
    click.echo(f"time {res.timings['total']:.2f} s (the first run includes compiling the kernels)")
    click.echo("error against the ground truth, over all pixels with ground truth, dense output:")
    click.echo(f"stereo ({preset}):        " + format_metrics(res.disparity, gt))
    import time

    from stereo.pipelines.baselines import opencv_sgbm

    t0 = time.perf_counter()
    peer = opencv_sgbm(left, right, ndisp=ndisp, fill=True)
    click.echo("OpenCV StereoSGBM (HH): " + format_metrics(peer, gt) + f"  ({time.perf_counter() - t0:.2f} s)")
