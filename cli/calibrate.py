"""``stereo calibrate``: a stereo rig file (OpenCV YAML) from pairs of views of a chessboard or ChArUco board."""

from __future__ import annotations

import click

from stereo.geometry.calibration import SQUARE_RANGE

from ._common import (checked_by, FINITE, handle_errors, info, max_pixels_option, output_plan, overwrite_option,
                      progress_bar, quiet_option, refuse_options)


def _check_board(value):
    from stereo.geometry.calibration import parse_board

    parse_board(value)


@click.command("calibrate", context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--left", required=True, metavar="PATTERN",
              help="Left images: a quoted glob pattern like 'L*.png' (paired with --right in sorted order).")
@click.option("--right", required=True, metavar="PATTERN", help="Right images: a quoted glob pattern like 'R*.png'.")
@click.option("--board", default="9x6", show_default=True, metavar="COLSxROWS", callback=checked_by(_check_board),
              help="Chessboard: inner corners per row x per column (a 10x7-square board is 9x6). ChArUco: squares.")
@click.option("--square", required=True, type=FINITE,
              help=f"Side of one square, in the units of the rig's T (e.g. 0.025 for 25 mm in metres); "
                   f"between {SQUARE_RANGE[0]:g} and {SQUARE_RANGE[1]:g} (every real board is).")
@click.option("--pattern", "kind", type=click.Choice(["chessboard", "charuco"]), default="chessboard",
              show_default=True, help="Calibration target.")
@click.option("--marker", type=FINITE, default=None, help="ChArUco: marker side (default 0.7 x --square).")
@click.option("--dictionary", default="DICT_5X5_100", show_default=True, help="ChArUco: ArUco dictionary.")
@click.option("--rational", is_flag=True, default=False,
              help="OpenCV's rational distortion model (k1..k6; wide-angle lenses). Default: k1 k2 p1 p2.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Rig file: .yaml/.yml/.xml (OpenCV FileStorage, keys K1 D1 K2 D2 R T image_size) or .json.")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def calibrate(left, right, board, square, kind, marker, dictionary, rational, output, overwrite, quiet):
    """Calibrate a stereo rig from views of a calibration board.

    \b
    stereo calibrate --left 'L*.png' --right 'R*.png' --board 9x6 --square 0.025 -o rig.yaml

    Prints the RMS reprojection error, the error of every view and names the worst views (retake or
    drop those above about 1 px).
    """
    from stereo.errors import InputError
    from stereo.geometry.calibration import parse_board
    import glob

    if not square > 0:
        raise InputError(f"--square must be positive (the side of one square), got {square:g}")
    if not SQUARE_RANGE[0] <= square <= SQUARE_RANGE[1]:
        raise InputError(f"--square must be between {SQUARE_RANGE[0]:g} and {SQUARE_RANGE[1]:g} (the side of one "
                         f"square in your length unit, e.g. 0.025 for 25 mm in metres), got {square:g}")
    if kind != "charuco":
        refuse_options({"marker", "dictionary"}, "to --pattern charuco")
    cols, rows = parse_board(board)
    plan = output_plan(overwrite, inputs=sorted(glob.glob(left)) + sorted(glob.glob(right)))
    plan.add(output, what="output", formats=(".yaml", ".yml", ".xml", ".json"))
    plan.check()

    from stereo.io.rig import write_rig
    from stereo.pipelines.calibrate import calibrate as run

    with progress_bar(quiet, "calibrating") as on_progress:
        res = run(left, right, board=(cols, rows), square=square, kind=kind, marker=marker, dictionary=dictionary,
                  rational=rational, progress=on_progress)
    for name, why in res.skipped:
        info(f"skipped {name}: {why}", quiet)
    r = res.rig
    info(f"{len(res.views)} of {res.options['pairs']} pairs used; RMS reprojection error {res.rms:.3f} px "
         f"(left alone {res.rms_left:.3f}, right alone {res.rms_right:.3f})", quiet)
    for name, (el, er) in zip(res.views, res.view_errors):
        info(f"  {name}: {el:.3f} / {er:.3f} px", quiet)
    worst = ", ".join(f"{n} ({e:.3f} px)" for n, e in res.worst_views(3))
    info(f"worst views: {worst}", quiet)
    info(f"f = {r.K1[0, 0]:.2f} / {r.K2[0, 0]:.2f} px, baseline {r.baseline:.6g} (units of --square)", quiet)
    from pathlib import Path

    with plan.commit() as tmp:
        write_rig(tmp[Path(output)], r)
    info(f"wrote {output}", quiet)
