"""``stereo denoise``: quadratic / TV / Huber denoising of a depth or disparity map."""

from __future__ import annotations

import click
from stereo.refine.denoise import MODELS

from ._common import handle_errors, info, overwrite_option, quiet_option


@click.command("denoise")
@click.argument("input_path", metavar="IN", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Output map (.pfm float, .png 16-bit with --out-scale, .npy).")
@click.option("--model", type=click.Choice(list(MODELS)), default="tv", show_default=True,
              help="Prior |grad D|^p: quadratic (p = 2, conjugate gradients), tv (p = 1, Chambolle-Pock), huber.")
@click.option("--lambda", "lam", type=click.FloatRange(min=0, min_open=True), required=True,
              help="lambda in E(D) = sum 1/2 (g - D)^2 + 1/(2 lambda) |grad D|^p: larger = closer to the data. "
                   "In the map's units (e.g. 0.1-1 for disparities in pixels).")
@click.option("--epsilon", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Huber parameter in the map's units (default 1 % of its range).")
@click.option("--iterations", type=click.IntRange(min=1), default=None,
              help="Solver iterations (default 500 primal-dual, up to 2000 CG).")
@click.option("--scale", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Input PNG scale: value = stored / scale (default 256 for 16-bit).")
@click.option("--out-scale", type=click.FloatRange(min=0, min_open=True), default=256.0, show_default=True,
              help="Output PNG scale.")
@click.option("--keep-invalid", is_flag=True, default=False,
              help="Keep invalid input pixels invalid (default: filled in by the prior).")
@overwrite_option
@quiet_option
@handle_errors
def denoise(input_path, output, model, lam, epsilon, iterations, scale, out_scale, keep_invalid, overwrite, quiet):
    """Denoise a depth or disparity map IN by energy minimisation (invalid pixels inpainted).

    \b
    stereo denoise disp.pfm -o disp_tv.pfm --model tv --lambda 0.5
    """
    import numpy as np

    from stereo.io import check_output_path
    from stereo.io.disparity import read_disparity, write_disparity
    from stereo.refine.denoise import denoise as run

    check_output_path(output, overwrite=overwrite, what="output")
    g = read_disparity(input_path, scale=scale)
    out = run(g, model=model, lam=lam, epsilon=epsilon, iterations=iterations, keep_invalid=keep_invalid)
    write_disparity(output, out, scale=out_scale, overwrite=overwrite)
    info(f"{model} denoising of {g.shape[1]}x{g.shape[0]} ({np.isfinite(g).mean():.0%} valid): mean change "
         f"{np.nanmean(np.abs(out - g)):.4g}", quiet)
