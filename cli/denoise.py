"""``stereo denoise``: quadratic / TV / Huber denoising of a depth or disparity map."""

from __future__ import annotations

import click
from stereo.refine.denoise import MODELS

from ._common import FiniteRange, handle_errors, info, max_pixels_option, output_plan, overwrite_option, quiet_option

#: largest --iterations (a bound on the run time)
MAX_ITERATIONS = 100_000


@click.command("denoise")
@click.argument("input_path", metavar="IN", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Output map (.pfm float, .png 16-bit with --out-scale, .npy).")
@click.option("--model", type=click.Choice(list(MODELS)), default="tv", show_default=True,
              help="Prior |grad D|^p: quadratic (p = 2, conjugate gradients), tv (p = 1, Chambolle-Pock), huber.")
@click.option("--lambda", "lam", type=FiniteRange(min=0, min_open=True), required=True,
              help="lambda in E(D) = sum 1/2 (g - D)^2 + 1/(2 lambda) |grad D|^p over the map divided by its "
                   "measured noise level (printed), so the same lambda works for millimetres and metres, depth "
                   "and disparity: larger = closer to the data (0.1-1 smooths noise of that level).")
@click.option("--epsilon", type=FiniteRange(min=0, min_open=True), default=None,
              help="Huber parameter in the map's units (default 1 % of its range).")
@click.option("--iterations", type=click.IntRange(min=1, max=MAX_ITERATIONS), default=None,
              help=f"Solver iterations (default 500 primal-dual, up to 2000 CG; at most {MAX_ITERATIONS}).")
@click.option("--scale", type=FiniteRange(min=0, min_open=True), default=None,
              help="Input scale: value = stored / scale (default 256 for a 16-bit PNG, 1 for .pfm and .npy).")
@click.option("--out-scale", type=FiniteRange(min=0, min_open=True), default=256.0, show_default=True,
              help="Output PNG scale.")
@click.option("--keep-invalid", is_flag=True, default=False,
              help="Keep invalid input pixels invalid (default: filled in by the prior).")
@overwrite_option
@quiet_option
@max_pixels_option
@handle_errors
def denoise(input_path, output, model, lam, epsilon, iterations, scale, out_scale, keep_invalid, overwrite, quiet):
    """Denoise a depth or disparity map IN by energy minimisation (invalid pixels inpainted).

    \b
    stereo denoise disp.pfm -o disp_tv.pfm --model tv --lambda 0.5
    """
    from pathlib import Path

    import numpy as np

    from stereo.io import DISPARITY_FORMATS
    from stereo.io.disparity import read_disparity, write_disparity
    from stereo.refine.denoise import denoise as run

    plan = output_plan(overwrite, inputs=[input_path])
    plan.add(output, what="output", formats=DISPARITY_FORMATS)
    plan.check()
    g = read_disparity(input_path, scale=scale, scale_option="--scale")
    sigma = noise_level(g)
    out = run(g / sigma, model=model, lam=lam, epsilon=None if epsilon is None else epsilon / sigma,
              iterations=iterations, keep_invalid=keep_invalid) * np.float32(sigma)
    with plan.commit() as tmp:
        write_disparity(tmp[Path(output)], out, scale=out_scale, label=output, scale_option="--out-scale")
    info(f"{model} denoising of {g.shape[1]}x{g.shape[0]} ({np.isfinite(g).mean():.0%} valid), noise level "
         f"{sigma:.4g}: mean change {np.nanmean(np.abs(out - g)):.4g}", quiet)


def noise_level(g) -> float:
    """The noise level the map is divided by before denoising (so ``--lambda`` has no units): a robust
    standard deviation of the differences of neighbouring valid pixels, 1.4826 median |dg| / sqrt(2)
    (their mean absolute value for maps that are mostly flat, e.g. integer disparities; 1 for a constant map)."""
    import numpy as np

    d = np.concatenate([np.abs(np.diff(g, axis=1)).ravel(), np.abs(np.diff(g, axis=0)).ravel()])
    d = d[np.isfinite(d)]
    if d.size == 0:
        return 1.0
    s = 1.4826 * float(np.median(d)) / np.sqrt(2.0)
    if not s > 0:
        s = float(d.mean())
    return s if s > 0 and np.isfinite(s) else 1.0
