"""Depth / disparity map denoising by energy minimisation.

    E(D) = sum_valid 1/2 (g - D)^2 + 1/(2 lambda) sum |grad D|^p

``model="quadratic"`` (p = 2): the Euler-Lagrange equations are linear, ``(M + L / lambda) D = M g`` (M the
mask of valid pixels, L the graph Laplacian), solved by preconditioned conjugate gradients.
``model="tv"`` (p = 1, total variation; Rudin, Osher & Fatemi 1992) and ``model="huber"`` (|.| replaced by
the Huber function with parameter ``epsilon``, quadratic below it: no staircasing in smooth slopes) are
solved with the primal-dual algorithm of Chambolle & Pock, "A first-order primal-dual algorithm for convex
problems with applications to imaging", JMIV 2011 (Algorithm 1; section 6.2 for TV and Huber-ROF).

Invalid pixels (NaN, or outside ``valid``) are excluded from the data term, so the prior fills them in
(inpainting). Larger ``lambda`` means a weaker prior (closer to the data). Values keep their units: for a
depth map in metres, ``lambda`` scales like 1/metres for TV.
"""

from __future__ import annotations

import numpy as np

from .._validate import check_choice, check_float, check_int, check_memory
from ..errors import InputError

MODELS = {"quadratic": "quadratic", "tv": "tv", "huber": "huber"}


def denoise(depth, *, model: str = "tv", lam: float = 1.0, epsilon: float | None = None, valid=None,
            iterations: int | None = None, tol: float = 1e-6, keep_invalid: bool = False) -> np.ndarray:
    """Denoise a depth or disparity map by minimising the energy of the module docstring.

    Parameters
    ----------
    depth : (H, W) numeric array
        The map, NaN / inf = invalid (left out of the data term, so the prior fills it in).
    model : {"quadratic", "tv", "huber"}, default "tv"
        The prior: quadratic (conjugate gradients), total variation or Huber (primal-dual).
    lam : float, default 1
        Lambda of the energy (> 0); larger = weaker prior (closer to the data).
    epsilon : float, optional
        Huber parameter in value units (> 0; default 1 % of the valid range). Only for ``"huber"``.
    valid : (H, W) bool array, optional
        Extra mask of the pixels in the data term.
    iterations : int, optional
        CG iterations (default 2000, stops earlier at relative residual ``tol``) or primal-dual iterations
        (default 500).
    tol : float, default 1e-6
        Relative residual that stops CG (quadratic only).
    keep_invalid : bool, default False
        NaN again where the input was NaN / inf (default: the inpainted values).

    Returns
    -------
    (H, W) float32
        The denoised map, in the units of ``depth``.

    Raises
    ------
    InputError
        For a bad map or mask, an unknown model, bad knobs, or a map without a valid pixel.
    ResourceError
        When the solver's buffers would not fit in memory.
    """
    from . import _denoise_nb as K

    kind = check_choice(model, "model", MODELS)
    lam = check_float(lam, "lambda", minimum=0.0, strict_min=True)
    g = np.asarray(depth)
    if g.ndim != 2 or min(g.shape) < 1 or not (np.issubdtype(g.dtype, np.floating) or np.issubdtype(g.dtype, np.integer)):
        raise InputError(f"depth must be a numeric (H, W) map, got shape {g.shape} dtype {g.dtype}")
    g = g.astype(np.float64)
    m = np.isfinite(g)
    if valid is not None:
        v = np.asarray(valid, bool)
        if v.shape != g.shape:
            raise InputError(f"valid must have shape {g.shape} like the map, got {v.shape}")
        m &= v
    if not m.any():
        raise InputError("depth has no valid pixel: nothing to denoise")
    check_memory(g.size * 8 * 8, f"denoising a {g.shape[1]}x{g.shape[0]} map")
    gz = np.where(m, g, 0.0)
    mask = m.astype(np.float64)
    x = np.where(m, g, float(np.mean(g[m])))
    if kind == "quadratic":
        it = 2000 if iterations is None else check_int(iterations, "iterations", minimum=1)
        tol = check_float(tol, "tol", minimum=0.0)
        K.quadratic_cg(gz, mask, 1.0 / lam, x, tol, it)
    else:
        it = 500 if iterations is None else check_int(iterations, "iterations", minimum=1)
        if kind == "huber":
            if epsilon is None:
                rng = float(np.ptp(g[m]))
                eps = 0.01 * rng if rng > 0 else 1e-3
            else:
                eps = check_float(epsilon, "epsilon", minimum=0.0, strict_min=True)
        else:
            eps = 0.0
        K.primal_dual(gz, mask, 1.0 / (2.0 * lam), eps, it, x)
    out = x.astype(np.float32)
    if keep_invalid:
        out[~np.isfinite(np.asarray(depth, np.float64))] = np.nan
    return out


def energy(D, g, *, model: str = "tv", lam: float = 1.0, epsilon: float = 0.0) -> float:
    """The energy E(D) of the module docstring for data ``g``, with the same discretisation as the solvers
    (forward differences).

    Parameters
    ----------
    D : (H, W) array
        The candidate map.
    g : (H, W) array
        The data, NaN = invalid (no data term).
    model : {"quadratic", "tv", "huber"}, default "tv"
        The prior.
    lam : float, default 1
        Lambda of the energy.
    epsilon : float, default 0
        Huber parameter (``"huber"`` with ``epsilon <= 0`` is TV).

    Returns
    -------
    float
        ``E(D)``.
    """
    D = np.asarray(D, np.float64)
    g = np.asarray(g, np.float64)
    m = np.isfinite(g)
    data = 0.5 * ((D - np.where(m, g, 0.0)) ** 2)[m].sum()
    gx = np.zeros_like(D)
    gy = np.zeros_like(D)
    gx[:, :-1] = D[:, 1:] - D[:, :-1]
    gy[:-1] = D[1:] - D[:-1]
    if model == "quadratic":
        prior = (gx ** 2 + gy ** 2).sum()
    else:
        n = np.sqrt(gx ** 2 + gy ** 2)
        if model == "huber" and epsilon > 0:
            n = np.where(n <= epsilon, n ** 2 / (2 * epsilon), n - epsilon / 2)
        prior = n.sum()
    return float(data + prior / (2.0 * lam))


__all__ = ["denoise", "energy", "MODELS"]
