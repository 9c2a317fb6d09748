"""``stereo track``: camera trajectory and model of an RGB-D sequence without given poses (KinectFusion)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from stereo.tracking.trajectory import WRITE_FORMATS as TRAJECTORY_FORMATS

from ._common import (FINITE, FiniteRange, handle_errors, info, max_pixels_option, output_plan, overwrite_option,
                      quiet_option, warn_lost_frames)

MAP_NAMES = ("tsdf", "surfels")  # checked against stereo.pipelines.track.MAPS by the tests


def _plan_outputs(output, mesh, poses_dir, rgbd, names, overwrite):
    """Every output of the run checked before any work: the trajectory, the model and one pose file per frame
    (a lost frame's is left out)."""
    from stereo.errors import InputError
    from stereo.io import PLY_FORMATS

    root = Path(rgbd).resolve()
    if poses_dir and Path(poses_dir).resolve() == root:
        raise InputError("--poses-dir must not be the input folder (its pose files would be read as given poses)")
    for p in (output, mesh):
        if p and Path(p).resolve().parent == root and Path(p).name.startswith("frame-"):
            raise InputError(f"output {str(p)!r} would land among the input frames of {rgbd!r}")
    plan = output_plan(overwrite, inputs=[p for p in Path(rgbd).iterdir() if p.is_file()])
    plan.add(output, what="trajectory output", formats=TRAJECTORY_FORMATS)
    if mesh:
        plan.add(mesh, what="--mesh", formats=PLY_FORMATS)
    poses = {}
    if poses_dir:
        plan.add_folder(poses_dir, what="--poses-dir")
        for n in names:
            poses[n] = plan.add(Path(poses_dir) / f"{n}.pose.txt", what="pose file", required=False)
    plan.check()
    return plan, poses


@click.command("track")
@click.option("--rgbd", required=True, type=click.Path(exists=True, file_okay=False),
              help="RGB-D sequence: 7-Scenes layout (frame-*.depth.png in mm; pose files optional) or TUM RGB-D.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help=f"Trajectory output ({', '.join(TRAJECTORY_FORMATS)}), TUM format: 'timestamp tx ty tz qx qy qz "
                   f"qw' (camera to world; 7-Scenes frames use the frame number as timestamp; lost frames are left "
                   f"out).")
@click.option("--mesh", type=click.Path(dir_okay=False), default=None,
              help="Also write the model: a mesh PLY (--map tsdf) or the stable surfels as a PLY point cloud "
                   "with radius, confidence and timestamp (--map surfels).")
@click.option("--map", "map_name", type=click.Choice(MAP_NAMES), default="tsdf", show_default=True,
              help="Model the frames are tracked against and fused into.")
@click.option("--voxel-size", type=FiniteRange(min=0, min_open=True), default=None,
              help="TSDF voxel edge in metres (default: 3 median pixel footprints of the first frame).")
@click.option("--trunc", type=FiniteRange(min=0, min_open=True), default=None,
              help="TSDF truncation in metres (default 4 voxels).")
@click.option("--photometric", type=FiniteRange(min=0), default=None,
              help="Weight of the photometric term in the alignment (0 = depth only; default from "
                   "bench/bench_tracking.py). Needs colour registered to the depth.")
@click.option("--max-frames", type=click.IntRange(min=1), default=None, help="Use at most this many frames.")
@click.option("--step", type=click.IntRange(min=1), default=1, show_default=True, help="Use every STEP-th frame.")
@click.option("--init-from-first-pose", is_flag=True, default=False,
              help="Start from the folder's first pose instead of the identity (the trajectory is then in the "
                   "dataset's world frame).")
@click.option("--poses-dir", type=click.Path(file_okay=False), default=None,
              help="Also write one 7-Scenes-style <frame>.pose.txt (4x4 camera to world) per tracked frame here.")
@click.option("--depth-scale", type=FINITE, default=None,
              help="Raw depth units per metre (default 1000 for 7-Scenes, 5000 for TUM).")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def track(rgbd, output, mesh, map_name, voxel_size, trunc, photometric, max_frames, step, init_from_first_pose,
          poses_dir, depth_scale, overwrite, quiet):
    """Track a depth camera against the model it builds and fuse the frames (KinectFusion, Newcombe et al.
    2011; surfels: Keller et al. 2013).

    \b
    stereo track --rgbd 7scenes/ -o poses.txt --mesh room.ply
    stereo track --rgbd 7scenes/ -o poses.txt --map surfels --mesh surfels.ply --max-frames 100
    """
    from stereo.errors import InputError

    if depth_scale is not None and not depth_scale > 0:
        raise InputError(f"--depth-scale must be positive (raw depth units per metre), got {depth_scale:g}")
    from stereo.pipelines.track import DEFAULT_PHOTOMETRIC, load_track_frames, track as run

    frames = load_track_frames(rgbd, step=step, max_frames=max_frames, depth_scale=depth_scale)[0]
    n = len(frames)
    plan, pose_files = _plan_outputs(output, mesh, poses_dir, rgbd, [f.name for f in frames], overwrite)
    bar = None
    if not quiet and sys.stderr.isatty():
        bar = click.progressbar(length=n, label="tracking", file=sys.stderr, item_show_func=lambda s: s)
        bar.__enter__()

    def on_progress(done, total, label):
        if bar is not None and done:
            bar.update(1, label)

    try:
        res = run(rgbd, map=map_name, voxel_size=voxel_size, trunc=trunc,
                  photometric=DEFAULT_PHOTOMETRIC if photometric is None else photometric, max_frames=max_frames,
                  step=step, init_from_first_pose=init_from_first_pose, depth_scale=depth_scale,
                  progress=on_progress)
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    lost = [(nm, s) for nm, s in zip(res.names, res.status) if s.startswith("lost")]
    total = res.timings.get("total", 0.0)
    info(f"tracked {len(res.status) - len(lost)} of {len(res.status)} frames ({len(lost)} lost) with a "
         f"{map_name} map: {1000 * total / max(len(res.status), 1):.0f} ms per frame", quiet)
    for nm, s in lost[:10]:
        info(f"  {nm}: {s}", quiet)
    if len(lost) > 10:
        info(f"  ... and {len(lost) - 10} more", quiet)
    warn_lost_frames(res.names, res.status, "trajectory")  # unreadable frames: an error below
    m = res.mesh() if mesh and map_name == "tsdf" else None
    if m is not None:
        info(f"mesh: {m.n_vertices} vertices, {m.n_faces} faces", quiet)
        if m.n_vertices == 0:
            raise InputError("the model's mesh is empty (nothing written): check --voxel-size and --trunc "
                             "against the scene")
    with plan.commit() as tmp:
        res.write_tum(tmp[Path(output)])
        if poses_dir:
            from stereo.io.rgbd import write_pose_file

            for name, T, ok in zip(res.names, res.poses, res.tracked):
                if ok:
                    write_pose_file(tmp[pose_files[name]], T)
        if m is not None:
            m.write(tmp[Path(mesh)])
        elif mesh:
            res.model.write_ply(tmp[Path(mesh)])
    if poses_dir:
        info(f"wrote {int(res.tracked.sum())} pose files to {poses_dir}", quiet)
    if mesh and m is None:
        info(f"surfels: {res.model.n_stable()} stable of {len(res.model)}", quiet)
    unreadable = [(nm, s) for nm, s in lost if s.startswith("lost: unreadable")]
    if unreadable:  # the other frames are tracked and written; a broken input file still fails the run
        from stereo.errors import FormatError

        nm, s = unreadable[0]
        raise FormatError(f"{len(unreadable)} of {len(res.status)} frames could not be read (left out of the "
                          f"trajectory); first: {nm}: {s[len('lost: unreadable ('):-1]}")
