"""``stereo hull``: visual hull (and optionally space carving) of a posed image set."""

from __future__ import annotations

from pathlib import Path

import click

from ._common import (bbox_option, FiniteRange, handle_errors, info, max_pixels_option, output_plan, overwrite_option,
                      quiet_option, refuse_options)



@click.command("hull")
@click.option("--cameras", type=click.Path(exists=True), required=True,
              help="Camera file (Middlebury *_par.txt, cameras.json, COLMAP).")
@click.option("--images", type=click.Path(exists=True, file_okay=False), required=True,
              help="Folder with the images named in the camera file.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Output mesh MESH.ply.")
@click.option("--masks", type=click.Path(exists=True, file_okay=False), default=None,
              help="Folder of silhouette masks (non-zero = object) named like the images (any image "
                   "extension). Default: threshold the images (--threshold).")
@click.option("--threshold", type=FiniteRange(0, 255), default=40.0, show_default=True,
              help="Silhouette = --channel above T (grey levels 0-255) on a dark background.")
@click.option("--channel", type=click.Choice(["luma", "max", "chroma"]), default="luma", show_default=True,
              help="What --threshold applies to: grey level, brightest channel, or chroma (max - min of RGB; "
                   "use --channel chroma --threshold 25 for the Middlebury temple on its grey cloth).")
@click.option("--min-luma", type=FiniteRange(0, 255), default=0.0, show_default=True,
              help="Also require this grey level.")
@click.option("--close", "close_px", type=click.IntRange(0, 256), default=2, show_default=True, metavar="PX",
              help="Morphological closing of the silhouettes with a disc of radius PX (joins cracks and shadow "
                   "lines up to 2 PX wide; 0 = off).")
@click.option("--fill-holes/--no-fill-holes", default=True, show_default=True,
              help="Fill holes enclosed by each silhouette up to 5 % of its area (shadows cut out of a dark "
                   "object); larger see-through gaps are kept.")
@click.option("--max-holes", type=FiniteRange(0, 1), default=0.005, show_default=True,
              help="Silhouette check: fail (exit 1, nothing written) when a silhouette still has more than this "
                   "fraction of its area in small enclosed holes (1 = no check).")
@click.option("--resolution", type=click.IntRange(4, 2048), default=128, show_default=True,
              help="Voxels along the longest side of the box (refined coarse to fine).")
@bbox_option("Box to carve (min and max corner, world units; default: found from the cameras and silhouettes).")
@click.option("--carve", is_flag=True, default=False,
              help="Then remove photo-inconsistent voxels (space carving, Kutulakos & Seitz 2000; needs textured surfaces).")
@click.option("--carve-threshold", type=FiniteRange(min=0), default=20.0, show_default=True,
              help="Largest colour standard deviation (grey levels) of a kept voxel across views.")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def hull(cameras, images, output, masks, threshold, channel, min_luma, close_px, fill_holes, max_holes, resolution,
         bbox, carve, carve_threshold, overwrite, quiet):
    """Visual hull of posed silhouettes, meshed with marching cubes.

    \b
    stereo hull --cameras templeSR_par.txt --images templeSparseRing/ -o hull.ply --channel chroma --threshold 25
    """
    from stereo.errors import FormatError, InputError

    if not carve:
        refuse_options({"carve_threshold"}, "to --carve")
    if masks is not None:
        refuse_options({"threshold", "channel", "min_luma"}, "to silhouettes from the images, not to --masks")
    from stereo.fusion.hull import check_hull_memory, silhouette_iou, silhouettes_from_threshold, visual_hull
    from stereo.io import PLY_FORMATS
    from stereo.io.cameras import read_cameras
    from stereo.io.images import find_image, read_image

    cams = read_cameras(cameras, images_dir=images)
    names = list(cams)

    def find(folder, n, what):
        p = find_image(folder, n)  # names that leave the folder are refused
        if p is None:
            raise FormatError(f"no {what} for camera {n!r} in {str(folder)!r}")
        return p

    img_files = [find(Path(images), n, "image") for n in names]
    mask_files = [find(Path(masks), n, "mask") for n in names] if masks is not None else []
    plan = output_plan(overwrite, inputs=[cameras, *img_files, *mask_files])
    plan.add(output, what="output", formats=PLY_FORMATS)
    plan.check()
    if bbox is not None:  # else visual_hull checks its grid once the box is found, before allocating it
        check_hull_memory([cams[n] for n in names], resolution=resolution, bbox=bbox)
    imgs = [read_image(p) for p in img_files]
    if masks is not None:
        sil = [read_image(p, gray=True) > 0 for p in mask_files]
        for p, s_, n in zip(mask_files, sil, names):
            if s_.shape != (cams[n].height, cams[n].width):
                raise InputError(f"mask {str(p)!r} is {s_.shape[1]}x{s_.shape[0]} but camera {n!r} is "
                                 f"{cams[n].width}x{cams[n].height}")
    else:
        sil = silhouettes_from_threshold(imgs, threshold, channel=channel, min_luma=min_luma)
    sil = _checked_silhouettes(names, sil, close_px, fill_holes, max_holes, quiet)
    cam_list = [cams[n] for n in names]
    res = visual_hull(cam_list, sil, resolution=resolution, bbox=bbox)
    mesh = res.mesh
    iou = silhouette_iou(mesh, cam_list, sil)
    lo, hi = mesh.bbox()
    info(f"visual hull of {len(names)} views at voxel {res.voxel_size:.4g}: {mesh.n_faces} faces; bbox "
         f"({', '.join(f'{v:.4f}' for v in lo)}) .. ({', '.join(f'{v:.4f}' for v in hi)}); silhouette IoU min {iou.min():.3f} "
         f"mean {iou.mean():.3f} ({res.timings['total']:.1f} s)", quiet)
    if carve:
        from stereo.fusion.carve import space_carve

        cr = space_carve(cam_list, imgs, res, threshold=carve_threshold)
        info(f"space carving removed {cr.carved} voxels in {cr.passes} passes "
             f"({cr.volume() / max(res.volume(), 1e-30):.1%} of the hull's volume left; {cr.timings['total']:.1f} s)",
             quiet)
        mesh = cr.mesh
    with plan.commit() as tmp:
        mesh.write(tmp[Path(output)])


def _checked_silhouettes(names, sil, close_px, fill_holes, max_holes, quiet):
    """Closing and hole filling of the silhouettes, then the silhouette check (a one-line error when it fails)."""
    import numpy as np

    from stereo.errors import InputError
    from stereo.fusion.hull import hole_fraction, refine_silhouettes

    before = np.array([hole_fraction(m) for m in sil])
    sil = refine_silhouettes(sil, close=close_px, fill_holes=fill_holes)
    after = np.array([hole_fraction(m) for m in sil])
    worst = int(np.argmax(after))
    info(f"silhouettes: closing {close_px} px, holes {'filled' if fill_holes else 'kept'}; small enclosed holes "
         f"before {100 * before.mean():.2f} % mean / {100 * before.max():.2f} % max, after "
         f"{100 * after.mean():.2f} % / {100 * after[worst]:.2f} % ({names[worst]})", quiet)
    if after[worst] > max_holes:
        raise InputError(f"silhouette check failed: {names[worst]!r} has {100 * after[worst]:.2f} % of its area in "
                         f"small enclosed holes (more than --max-holes {max_holes:g}): shadows cut out by the "
                         f"threshold? use --fill-holes, a larger --close or another --threshold/--channel")
    return sil
