"""``stereo fuse``: TSDF fusion of depth maps (a sweep folder with cameras, or an RGB-D sequence) into a mesh."""

from __future__ import annotations

from pathlib import Path

import click
from stereo.fusion.points import FUSION_DEFAULTS
from stereo.fusion.tsdf import WEIGHTINGS

from ._common import (bbox_option, FiniteRange, handle_errors, info, max_pixels_option, output_plan, overwrite_option,
                      progress_bar, quiet_option, refuse_options, warn_lost_frames)

MESH_EXTS = (".ply",)
DEPTH_EXTS = (".pfm", ".png", ".npy")
#: the value of --points given without a path: point fusion
POINT_FUSION = ":point-fusion:"


@click.command("fuse")
@click.option("--depths", type=click.Path(exists=True, file_okay=False), default=None,
              help="Folder of depth maps (<view>.pfm, as written by `stereo sweep --all`; depth = camera z in "
                   "the cameras' units).")
@click.option("--cameras", type=click.Path(exists=True), default=None,
              help="Camera file for --depths (cameras.json, Middlebury *_par.txt, COLMAP); names match the "
                   "depth files' stems.")
@click.option("--images", type=click.Path(exists=True, file_okay=False), default=None,
              help="Optional folder of colour images named like the depth maps (vertex colours).")
@click.option("--rgbd", type=click.Path(exists=True, file_okay=False), default=None,
              help="An RGB-D sequence instead: 7-Scenes layout (frame-*.depth.png in mm, *.pose.txt) or TUM "
                   "RGB-D layout (depth.txt, rgb.txt, groundtruth.txt; depth / 5000). Depth in metres.")
@click.option("-o", "--output", "outputs", multiple=True, required=True, type=click.Path(dir_okay=False),
              help="Output: MESH.ply (binary PLY with colours and normals); with --render, also DEPTH.pfm "
                   "(or .png in 1/256 units, .npy). Give -o once per output.")
@click.option("--voxel-size", type=FiniteRange(min=0, min_open=True), default=None,
              help="Voxel edge in world units (metres for RGB-D). Default: 3 median pixel footprints of the "
                   "first frame.")
@click.option("--trunc", type=FiniteRange(min=0, min_open=True), default=None,
              help="Truncation distance mu in world units (default 4 voxels).")
@bbox_option("Clip the volume to this box (min and max corner, world units; default: whatever the depth maps "
             "see).")
@click.option("--weight-cap", type=FiniteRange(min=0, min_open=True), default=64.0, show_default=True,
              help="Cap of the running weight per voxel (frames).")
@click.option("--weighting", type=click.Choice(list(WEIGHTINGS)), default="angle",
              show_default=True, help="Per-measurement weight: viewing angle and/or inverse squared depth.")
@click.option("--max-depth", type=FiniteRange(min=0, min_open=True), default=None,
              help="Ignore depth beyond this (world units; default: none).")
@click.option("--step", type=click.IntRange(min=1), default=1, show_default=True, help="Use every STEP-th frame.")
@click.option("--max-frames", type=click.IntRange(min=1), default=None, help="Use at most this many frames.")
@click.option("--points", type=click.Path(dir_okay=False), default=None, is_flag=False, flag_value=POINT_FUSION,
              help="Alone (no value): consistency-checked point fusion instead of TSDF; -o cloud.ply receives "
                   "the points confirmed by --min-views other depth maps (reprojection <= 2 px, depth within "
                   "1 %; COLMAP stereo_fusion's defaults). With a value PATH: also write the TSDF mesh's "
                   "vertices as a point cloud PLY.")
@click.option("--min-views", type=click.IntRange(min=1), default=None,
              help="Point fusion: other depth maps that must confirm a point "
                   f"(default {FUSION_DEFAULTS['min_views']}).")
@click.option("--masks", type=click.Path(exists=True, file_okay=False), default=None,
              help="Point fusion: folder of masks named like the depth maps (non-zero = keep; the depth map's size "
                   "or a scaled copy).")
@click.option("--max-reproj-error", type=FiniteRange(min=0, min_open=True), default=None,
              help="Point fusion: largest reprojection error in pixels "
                   f"(default {FUSION_DEFAULTS['max_reproj_error']:g}).")
@click.option("--max-depth-error", type=FiniteRange(min=0, min_open=True), default=None,
              help=f"Point fusion: largest relative depth difference (default {FUSION_DEFAULTS['max_depth_error']:g}).")
@click.option("--depth-normals", is_flag=True, default=None,
              help="Point fusion: also require the normals of the depth maps (estimated from them) to agree; pixels "
                   "at depth edges then add nothing. For clean depth maps of a well-calibrated set (it costs noisy "
                   "ones much of their completeness).")
@click.option("--max-normal-error", type=FiniteRange(min=0, max=180), default=None, metavar="DEG",
              help="Point fusion with --depth-normals: largest angle between two maps' normals, plus the angle "
                   f"between the two views' rays (default {FUSION_DEFAULTS['max_normal_error']:g}; 180 = no normal "
                   "test).")
@click.option("--free-space", type=FiniteRange(min=0), default=None,
              help="Point fusion: keep a point only when the depth maps confirming it are at least RATIO times "
                   f"those that see through it (default {FUSION_DEFAULTS['free_space']:g}; 0 = off).", metavar="RATIO")
@click.option("--black-is-empty/--no-black-is-empty", default=None,
              help="Point fusion with --images: pixels without depth in large black regions of the images (an "
                   "unlit background) saw no surface and contradict the points that project into them "
                   "(default on).")
@click.option("--render", "render_pose", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Ray-cast the volume for this camera: a 4x4 camera-to-world text file (7-Scenes .pose.txt; "
                   "intrinsics of the first frame) or a camera file (its first camera); write it to the "
                   "-o DEPTH.pfm output.")
@click.option("--track", "track_poses", is_flag=True, default=False,
              help="With --rgbd: estimate the poses by tracking each frame against the model (as `stereo track`) "
                   "instead of reading them; the first frame is at the identity.")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def fuse(depths, cameras, images, rgbd, outputs, voxel_size, trunc, bbox, weight_cap, weighting, max_depth,
         step, max_frames, points, min_views, masks, max_reproj_error, max_depth_error, depth_normals,
         max_normal_error, free_space, black_is_empty, render_pose, track_poses, overwrite, quiet):
    """Fuse depth maps into one surface (TSDF, Curless & Levoy 1996) and write its mesh.

    \b
    stereo fuse --depths out/ --cameras out/cameras.json -o mesh.ply
    stereo fuse --rgbd 7scenes/ -o room.ply --voxel-size 0.01 --trunc 0.04
    stereo fuse --rgbd 7scenes/ -o room.ply --render frame-000001.pose.txt -o frame1.pfm
    stereo fuse --rgbd frames/ --track -o room.ply
    stereo fuse --depths out/ --cameras out/cameras.json -o cloud.ply --points
    """
    if points == POINT_FUSION:
        _point_fusion(depths, cameras, images, rgbd, outputs, bbox, min_views, masks, max_reproj_error,
                      max_depth_error, depth_normals, max_normal_error, free_space, black_is_empty, render_pose,
                      overwrite, quiet)
        return
    for name, v in (("--min-views", min_views), ("--masks", masks), ("--max-reproj-error", max_reproj_error),
                    ("--max-depth-error", max_depth_error), ("--depth-normals", depth_normals),
                    ("--max-normal-error", max_normal_error),
                    ("--free-space", free_space),
                    ("--[no-]black-is-empty", black_is_empty)):
        if v is not None:
            raise click.UsageError(f"{name} goes with point fusion (--points without a value)")
    if (rgbd is None) == (depths is None):
        raise click.UsageError("give either --depths DIR --cameras FILE, or --rgbd DIR")
    if depths is not None and cameras is None:
        raise click.UsageError("--depths needs --cameras FILE")
    if rgbd is not None and (cameras is not None or images is not None):
        raise click.UsageError("--cameras and --images go with --depths, not with --rgbd")
    mesh_out = [o for o in outputs if Path(o).suffix.lower() in MESH_EXTS]
    depth_out = [o for o in outputs if Path(o).suffix.lower() in DEPTH_EXTS]
    other = [o for o in outputs if o not in mesh_out and o not in depth_out]
    if other:
        raise click.BadParameter(f"unknown output type {other[0]!r}: use .ply for the mesh and .pfm/.png/.npy "
                                 f"for a rendered depth map", param_hint="-o")
    if len(mesh_out) > 1 or len(depth_out) > 1:
        raise click.BadParameter("at most one mesh (.ply) and one depth map output", param_hint="-o")
    if depth_out and render_pose is None:
        raise click.UsageError(f"output {depth_out[0]!r} is a depth map: it needs --render POSE")
    if render_pose is not None and not depth_out:
        raise click.UsageError("--render needs a depth map output: -o DEPTH.pfm")
    if track_poses:
        if rgbd is None:
            raise click.UsageError("--track needs --rgbd DIR")
        if bbox is not None or render_pose is not None:
            raise click.UsageError("--track does not combine with --bbox or --render")

    from stereo.io import DISPARITY_FORMATS, PLY_FORMATS
    from stereo.pipelines.fuse import fuse as run, load_frames, read_render_camera

    plan = output_plan(overwrite, inputs=_input_files(cameras, render_pose, folders=(depths, rgbd, images)))
    for o in mesh_out:
        plan.add(o, what="mesh output", formats=PLY_FORMATS)
    for o in depth_out:
        plan.add(o, what="rendered depth output", formats=DISPARITY_FORMATS)
    if points:
        plan.add(points, what="--points", formats=PLY_FORMATS)
    plan.check()
    if track_poses:
        _fuse_tracked(rgbd, voxel_size, trunc, max_frames, step, max_depth, mesh_out, points, plan, quiet)
        return
    cam = None
    if render_pose is not None:  # checked before fusing
        like = load_frames(depths, cameras, rgbd=rgbd, max_frames=1)[0].camera
        cam = read_render_camera(render_pose, like=like)
    with progress_bar(quiet, "fusing frames") as bar:
        res = run(depths, cameras, rgbd=rgbd, images=images, voxel_size=voxel_size, trunc=trunc, bbox=bbox,
                  weight_cap=weight_cap, weighting=weighting, max_depth=max_depth, step=step,
                  max_frames=max_frames, mesh=bool(mesh_out or points), progress=bar)
    vol = res.volume
    info(f"fused {len(res.frames)} frames at voxel {vol.voxel_size:g}, trunc {vol.trunc:g}: "
         f"{res.timings['integrate'] / len(res.frames) * 1000:.0f} ms per frame; {res.memory}", quiet)
    if res.mesh is not None:
        info(f"mesh: {res.mesh.n_vertices} vertices, {res.mesh.n_faces} faces ({res.timings['mesh']:.2f} s)",
             quiet)
        _refuse_empty(res.mesh, vol.voxel_size)
    depth = None
    if cam is not None:
        import numpy as np

        depth = vol.raycast(cam)
        info(f"rendered {cam.width}x{cam.height} depth for {cam.name or render_pose}: "
             f"{np.isfinite(depth).mean():.0%} of pixels hit the surface", quiet)
    from stereo.io.disparity import write_disparity

    with plan.commit() as tmp:
        if mesh_out:
            res.mesh.write(tmp[Path(mesh_out[0])])
        if points:
            res.mesh.write_points(tmp[Path(points)])
        if depth is not None:
            out = Path(depth_out[0])
            write_disparity(tmp[out], depth, label=out, scale_option=None,
                            **({"scale": 256.0} if out.suffix.lower() == ".png" else {}))


def _input_files(*files, folders=()):
    """The files a run reads: the given ones and every regular file of the given folders (None skipped)."""
    out = [f for f in files if f is not None]
    for d in folders:
        if d is not None:
            out += [p for p in Path(d).iterdir() if p.is_file()]
    return out


def _refuse_empty(mesh, voxel_size):
    """A one-line error (nothing written) for a fused mesh without vertices."""
    from stereo.errors import InputError

    if mesh.n_vertices == 0:
        raise InputError(f"the fused mesh is empty (nothing written): no surface at voxel size "
                         f"{voxel_size:g}; check --voxel-size, --trunc and --bbox against the scene")


def _fuse_tracked(rgbd, voxel_size, trunc, max_frames, step, max_depth, mesh_out, points, plan, quiet):
    """``--track``: poses estimated by tracking each frame against the model, then the mesh outputs."""
    from stereo.pipelines.track import track as run_track

    with progress_bar(quiet, "tracking frames") as bar:
        res = run_track(rgbd, voxel_size=voxel_size, trunc=trunc, max_frames=max_frames, step=step,
                        max_depth=max_depth, progress=bar)
    info(f"tracked {len(res.status) - res.n_lost} of {len(res.status)} frames ({res.n_lost} lost)", quiet)
    warn_lost_frames(res.names, res.status, "model")
    m = res.mesh()
    info(f"mesh: {m.n_vertices} vertices, {m.n_faces} faces", quiet)
    _refuse_empty(m, res.options.get("voxel_size", voxel_size or 0.0))
    with plan.commit() as tmp:
        if mesh_out:
            m.write(tmp[Path(mesh_out[0])])
        if points:
            m.write_points(tmp[Path(points)])


def _normal_note(o: dict) -> str:
    """The summary's words for the normal test of point fusion's options ``o``."""
    if o.get("normals") is None:
        return ""
    return f", normals ({o['normals']}) within {o['max_normal_error']:g} deg + the rays' angle"


def _point_fusion(depths, cameras, images, rgbd, outputs, bbox, min_views, masks, max_reproj_error,
                  max_depth_error, depth_normals, max_normal_error, free_space, black_is_empty, render_pose,
                  overwrite, quiet):
    """``--points``: consistency-checked point fusion of a depth folder into one PLY cloud."""
    if rgbd is not None or depths is None or cameras is None:
        raise click.UsageError("point fusion (--points) needs --depths DIR --cameras FILE")
    refuse_options({"voxel_size", "trunc", "weight_cap", "weighting", "max_depth", "step", "max_frames",
                    "track_poses"}, "to TSDF fusion, not to point fusion (--points)")
    if render_pose is not None:
        raise click.UsageError("--render goes with TSDF fusion, not with point fusion (--points)")
    if len(outputs) != 1 or Path(outputs[0]).suffix.lower() not in MESH_EXTS:
        raise click.BadParameter("point fusion writes one point cloud: give -o CLOUD.ply once", param_hint="-o")
    if black_is_empty and images is None:
        raise click.UsageError("--black-is-empty needs --images DIR (the images the depth maps were computed from)")
    if max_normal_error is not None and not depth_normals:
        raise click.UsageError("--max-normal-error needs --depth-normals (the depth folder holds no normals)")
    from stereo.io import PLY_FORMATS
    from stereo.pipelines.fuse import fuse_points

    plan = output_plan(overwrite, inputs=_input_files(cameras, folders=(depths, images, masks)))
    plan.add(outputs[0], what="point cloud", formats=PLY_FORMATS)
    plan.check()
    with progress_bar(quiet, "fusing points") as bar:
        res = fuse_points(depths, cameras, images=images, masks=masks, bbox=bbox, min_views=min_views,
                          max_reproj_error=max_reproj_error, max_depth_error=max_depth_error,
                          depth_normals=bool(depth_normals), max_normal_error=max_normal_error,
                          free_space=free_space, black_is_empty=black_is_empty is not False, progress=bar)
    o = res.options
    black = "; black image regions as free space" if o["empty"] else ""
    maps = "map" if o["min_views"] == 1 else "maps"
    info(f"fused {o['views']} depth maps into {len(res.points)} points (each confirmed by >= {o['min_views']} "
         f"other {maps} and >= {o['free_space']:g} x those that see through it{black}; reprojection <= "
         f"{o['max_reproj_error']:g} px, depth within {100 * o['max_depth_error']:g} %{_normal_note(o)}) in "
         f"{res.timings['total']:.1f} s", quiet)
    if len(res.points) == 0:
        from stereo.errors import InputError

        raise InputError("point fusion kept no point (nothing written): no pixel is confirmed by --min-views "
                         "other depth maps (and --free-space); check the depth maps, --min-views and the error "
                         "limits")
    with plan.commit() as tmp:
        res.write(tmp[Path(outputs[0])])
