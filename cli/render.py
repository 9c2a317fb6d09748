"""``stereo render``: a picture of a mesh or point cloud PLY (what ``fuse``, ``hull`` and ``sweep --ply`` write)."""

from __future__ import annotations

import click

from stereo.render.raster import COLOR_MODES
from stereo.render.view import UP_AXES, check_size

from ._common import (checked_by, FINITE, FiniteRange, handle_errors, info, max_pixels_option, output_plan,
                      overwrite_option, quiet_option, refuse_options)

BACKGROUNDS = {"white": (255, 255, 255), "black": (0, 0, 0), "gray": (128, 128, 128)}


@click.command("render")
@click.argument("model", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Picture to write (PNG, JPEG, ... by extension).")
@click.option("--cameras", type=click.Path(), default=None,
              help="View from a camera of this file (Middlebury *_par.txt, COLMAP text model, cameras.json).")
@click.option("--view", "view_name", default=None, metavar="NAME",
              help="Camera of --cameras to view from (image name or its stem; default: the first).")
@click.option("--azimuth", type=FINITE, default=None, help="Orbit: degrees about the up axis  [default: 30].")
@click.option("--elevation", type=FiniteRange(-90, 90, min_open=True, max_open=True), default=None,
              help="Orbit: degrees above the model's centre  [default: 20].")
@click.option("--distance", type=FiniteRange(min=0, min_open=True), default=None,
              help="Orbit: distance from the model's centre, world units (default: the model fills the view).")
@click.option("--up", type=click.Choice(list(UP_AXES)), default="-y", show_default=True,
              help="Orbit: world axis shown upwards (-y suits models in a camera's frame, y down).")
@click.option("--fov", type=FiniteRange(0, 179, min_open=True), default=40.0, show_default=True,
              help="Orbit: field of view across the shorter side, degrees.")
@click.option("--size", default=None, metavar="WxH", callback=checked_by(check_size),
              help="Picture size in pixels (default: the camera's, or 800x600 for an orbit).")
@click.option("--points", "as_points", is_flag=True, default=False,
              help="Draw the vertices as points even when the model has faces.")
@click.option("--point-radius", type=FiniteRange(min=0, min_open=True), default=None,
              help="Disc radius of a point, world units (default: the cloud's point spacing).")
@click.option("--color", type=click.Choice(list(COLOR_MODES)), default="auto", show_default=True,
              help="auto: the model's colours, else grey; rgb; gray; normal: normals as colours.")
@click.option("--no-shading", is_flag=True, default=False, help="Flat colours (no headlight shading).")
@click.option("--background", type=click.Choice(list(BACKGROUNDS)), default="white", show_default=True,
              help="Colour where nothing is drawn.")
@click.option("--antialias", type=click.IntRange(1, 8), default=2, show_default=True,
              help="Samples per pixel along each axis (1 = none).")
@click.option("--depth", type=click.Path(dir_okay=False), default=None,
              help="Also write the depth of the picture: camera z in world units, .pfm (inf = nothing) or .npy (NaN).")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def render(model, output, cameras, view_name, azimuth, elevation, distance, up, fov, size, as_points, point_radius,
           color, no_shading, background, antialias, depth, overwrite, quiet):
    """Picture of MODEL (a PLY mesh or point cloud): shaded triangles with a z-buffer, or splatted points.

    \b
    stereo render mesh.ply -o view.png --azimuth 45 --elevation 30 --size 800x600
    stereo render cloud.ply -o view.png --cameras templeR_par.txt --view templeR0024.png
    """
    from pathlib import Path

    from stereo.errors import InputError

    if cameras is not None:
        refuse_options({"azimuth", "elevation", "distance", "up", "fov"}, "to an orbit, not to --cameras")
    if view_name is not None and cameras is None:
        raise InputError("--view names a camera of --cameras FILE; give the camera file too")
    from stereo.io import IMAGE_FORMATS

    plan = output_plan(overwrite, inputs=[model, cameras])
    plan.add(output, what="output", formats=IMAGE_FORMATS)
    if depth is not None:
        plan.add(depth, what="--depth", formats=(".pfm", ".npy"))
    plan.check()

    from stereo.render import check_size, fit_camera, load_model, orbit_camera, pick_camera, render as draw

    wh = None if size is None else check_size(size, "--size")
    mdl = load_model(model)
    if cameras is not None:
        from stereo.io.cameras import read_cameras

        cam = pick_camera(read_cameras(cameras), view_name)
        if wh is not None:
            cam = fit_camera(cam, wh)
    else:
        import numpy as np

        pts = mdl.points[np.isfinite(mdl.points).all(axis=1)]
        if len(pts) == 0:
            raise InputError(f"PLY file {model!r} has no finite vertex: nothing to render")
        cam = orbit_camera(pts, azimuth=30.0 if azimuth is None else azimuth,
                           elevation=20.0 if elevation is None else elevation, distance=distance, up=up,
                           size=wh or (800, 600), fov=fov)
    mode = "points" if as_points else "auto"
    if point_radius is not None and mode == "auto" and mdl.faces is not None and len(mdl.faces):
        raise InputError("--point-radius applies to points and MODEL is a mesh; add --points to draw its vertices")
    res = draw(mdl, cam, mode=mode, color=color, shading=not no_shading, background=BACKGROUNDS[background],
               supersample=antialias, **({"radius": point_radius} if point_radius is not None else {}))
    if res.coverage == 0:
        raise InputError(f"nothing of the model is in view of camera {cam.name!r} (it lies behind the camera or "
                         "outside the picture): nothing written")
    from stereo.io import write_disparity, write_image

    with plan.commit() as tmp:
        write_image(tmp[Path(output)], res.image)
        if depth is not None:
            write_disparity(tmp[Path(depth)], res.depth, label=depth, scale_option=None)
    o = res.options
    what = (f"{o['faces']} faces" if o["mode"] == "mesh"
            else f"{o['points']} points (radius {o['point_radius']:.3g})")
    info(f"rendered {what} from camera {cam.name!r} at {cam.width}x{cam.height}: {res.coverage:.0%} of the "
         f"picture covered, {res.timings['total']:.2f} s", quiet)
