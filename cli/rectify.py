"""``stereo rectify``: rectify a stereo pair with a rig file (calibrated) or from feature matches."""

from __future__ import annotations

from pathlib import Path

import click

from ._common import (FiniteRange, handle_errors, info, max_pixels_option, output_plan, overwrite_option, progress_bar,
                      quiet_option, refuse_options)


def is_16bit(path) -> bool:
    """True when an image file stores 16-bit samples (so outputs keep the full depth)."""
    import cv2
    import numpy as np

    data = np.fromfile(str(path), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    return img is not None and img.dtype == np.uint16


def to_storable(img, sixteen: bool):
    """Float [0, 255] image -> uint16 (full depth) or uint8 for writing."""
    import numpy as np

    if sixteen:
        return np.clip(np.rint(img * (65535.0 / 255.0)), 0, 65535).astype(np.uint16)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def format_row_correction(corr: dict) -> str:
    """One line saying what the row refinement corrected (or why not)."""
    if not corr.get("applied"):
        return f"rows not corrected: {corr.get('reason', 'not measurable')}"
    return (f"rows corrected from {corr['matches']} feature matches: offset {corr['offset']:+.3f} px, rotation "
            f"{corr['rotation_deg']:+.4f} deg, vertical scale {1e6 * corr['scale']:+.0f} ppm (at most "
            f"{corr['max_correction']:.2f} px); median |dy| {corr['before']:.3f} -> {corr['after']:.3f} px")


@click.command("rectify", context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("left", type=click.Path(dir_okay=False))
@click.argument("right", type=click.Path(dir_okay=False))
@click.option("--rig", type=click.Path(dir_okay=False), default=None,
              help="Rig file (OpenCV YAML/XML with K1 D1 K2 D2 R T image_size, JSON, Middlebury calib.txt, KITTI "
                   "calibration). Without it the pair is rectified from feature matches (uncalibrated).")
@click.option("-o", "--output", "outdir", required=True, type=click.Path(file_okay=False),
              help="Output folder (created if missing): left.png, right.png and rig.yaml (with Q and the ROIs) or, "
                   "uncalibrated, rectification.yaml (H1, H2, F).")
@click.option("--alpha", type=FiniteRange(0, 1), default=1.0, show_default=True,
              help="0: keep only pixels valid in both rectified views (no black borders); 1: keep every pixel.")
@click.option("--refine-rectification/--no-refine-rectification", "refine", default=None,
              help="Correct the residual vertical disparity measured from feature matches (default: on with --rig "
                   "when enough matches are found).")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def rectify(left, right, rig, outdir, alpha, refine, overwrite, quiet):
    """Rectify the pair LEFT, RIGHT so that left (r, c) matches right (r, c - d), d >= 0.

    \b
    stereo rectify L.png R.png --rig rig.yaml -o rect/
    stereo rectify L.png R.png -o rect/            (uncalibrated: no metric depth)
    """
    out = Path(outdir)
    if rig is None:
        refuse_options({"alpha"}, "to calibrated rectification (--rig FILE)")
    names = ["left.png", "right.png", "rig.yaml" if rig else "rectification.yaml"]
    plan = output_plan(overwrite, inputs=[left, right, rig])
    plan.add_folder(out, what="--output")
    for n in names:
        plan.add(out / n, what="output")
    plan.check()

    from stereo.io.images import read_image, write_image
    from stereo.pipelines.rectify import rectify as run

    lf, rt = read_image(left), read_image(right)
    rig_obj = None
    if rig is not None:
        from stereo.io.rig import read_rig

        rig_obj = read_rig(rig, image_size=(lf.shape[1], lf.shape[0]))
    with progress_bar(quiet, "rectifying") as on_progress:
        res = run(lf, rt, rig=rig_obj, alpha=alpha, refine_rows=refine, progress=on_progress)
    rep = res.report
    if res.rig is None:
        info(f"uncalibrated: {rep['inliers']} of {rep['matches']} feature matches fit the fundamental matrix "
             f"(MAGSAC++); disparities of the matches {rep['disparity_min']:.1f} .. {rep['disparity_max']:.1f} px", quiet)
    else:
        r = res.rig
        info(f"calibrated: f = {r.focal:.2f} px, baseline {r.baseline:.6g}, rectified {r.width}x{r.height}, "
             f"ROI left {r.roi1}, right {r.roi2}", quiet)
    if "row_correction" in rep:
        info(format_row_correction(rep["row_correction"]), quiet)
    info(f"residual vertical disparity: median {rep['residual_dy']:.3f} px over {rep['residual_matches']} feature "
         f"matches", quiet)
    sixteen = is_16bit(left) and is_16bit(right)
    with plan.commit() as tmp:
        write_image(tmp[out / "left.png"], to_storable(res.left, sixteen))
        write_image(tmp[out / "right.png"], to_storable(res.right, sixteen))
        if res.rig is not None:
            from stereo.io.rig import write_rig

            write_rig(tmp[out / "rig.yaml"], res.rig)
        else:
            _write_homographies(tmp[out / "rectification.yaml"], res)
    info(f"wrote {', '.join(str(out / n) for n in names)}", quiet)


def _write_homographies(path, res):
    """The uncalibrated rectification (H1, H2, F, inliers, residual, image size) as OpenCV FileStorage YAML."""
    import cv2
    import numpy as np

    rc = res.rectification
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("H1", rc.H1)
    fs.write("H2", rc.H2)
    fs.write("F", np.asarray(rc.report["F"], np.float64))
    fs.write("inliers", int(rc.report["inliers"]))
    fs.write("residual_dy", float(res.report["residual_dy"]))
    fs.startWriteStruct("image_size", cv2.FileNode_SEQ | cv2.FileNode_FLOW)
    for v in rc.size:
        fs.write("", int(v))
    fs.endWriteStruct()
    fs.release()
