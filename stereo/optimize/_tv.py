"""Huber-TV optimiser of a cost volume: DTAM's global energy (Newcombe, Lovegrove & Davison 2011).

R. A. Newcombe, S. J. Lovegrove and A. J. Davison, "DTAM: Dense tracking and mapping in real-time",
ICCV 2011, section 2.2. The labels ``x`` of an ``(H, W, D)`` volume, normalised to [0, 1]
(``x = k / (D - 1)``; for sweep planes uniform in inverse depth, an inverse depth), minimise

    E(x) = sum_u  g(u) |grad x(u)|_eps  +  lam C(u, x(u))

with the Huber norm ``|y|_eps = |y|^2 / (2 eps)`` for ``|y| <= eps`` else ``|y| - eps / 2`` and the
edge weight ``g = exp(-alpha |grad I|^beta)`` of the guide image ``I`` (intensities / 255), so that depth
edges are cheap where the image has edges. ``C`` is the volume divided by the median over pixels of its
per-pixel range (so ``lam`` does not depend on the cost's units). The non-convex data term is decoupled
from the convex regulariser by an auxiliary field ``a``:

    E_theta(x, a) = sum_u  g |grad x|_eps  +  (x - a)^2 / (2 theta)  +  lam C(u, a(u))

and the two are alternated: for fixed ``a``, ``inner`` primal-dual steps (Chambolle & Pock 2011, with
over-relaxation; an ``x`` that would raise the energy is not taken, so the energy never rises at fixed
``theta``) of the Huber-ROF problem in ``x``; for fixed ``x``, an exhaustive search of ``a`` over the
planes of every pixel (bounded to the interval that can win). ``theta`` is annealed from ``theta_start``
by ``theta <- theta (1 - anneal n)`` at iteration ``n`` down to ``theta_end``, so that ``x`` and ``a``
meet; a final Newton step on the cost around ``a`` gives sub-plane labels.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import as_gray, as_image, check_float, check_int, check_volume
from ..errors import InputError

__all__ = ["tv", "TVResult"]


@dataclass
class TVResult:
    """Result of :func:`tv`.

    ``labels``: float32 ``(H, W)`` sub-plane labels in ``[0, D - 1]``. ``energy``: ``E_theta(x, a)`` after
    each iteration (float64, at that iteration's ``theta``). ``thetas``: the ``theta`` of each iteration.
    ``options``: the settings used (with the cost ``scale`` found); ``timings``: seconds per stage and
    ``"total"``.
    """

    labels: np.ndarray
    energy: np.ndarray
    thetas: np.ndarray
    options: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)


def edge_weights(guide: Any, *, alpha: float = 5.0, beta: float = 1.0) -> np.ndarray:
    """DTAM's per-pixel regularisation weight ``g = exp(-alpha |grad I|^beta)``.

    Parameters
    ----------
    guide
        ``(H, W)`` or ``(H, W, 3)`` image in [0, 255] (RGB is converted to luma).
    alpha, beta
        Strength and exponent; ``|grad I|`` is the forward-difference gradient of ``I / 255``.

    Returns
    -------
    g : float64 ``(H, W)`` in (0, 1].
    """
    a = check_float(alpha, "alpha", minimum=0.0)
    b = check_float(beta, "beta", minimum=0.0, strict_min=True)
    I = as_gray(as_image(guide, "guide")).astype(np.float64) / 255.0
    gx = np.zeros_like(I)
    gy = np.zeros_like(I)
    gx[:, :-1] = I[:, 1:] - I[:, :-1]
    gy[:-1] = I[1:] - I[:-1]
    return np.exp(-a * np.hypot(gx, gy) ** b)


def tv(volume: Any, guide: Any = None, *, lam: float = 0.2, alpha: float = 5.0, beta: float = 1.0,
       epsilon: float = 1e-3, theta_start: float = 0.2, theta_end: float = 1e-4, anneal: float = 1e-3,
       inner: int = 3, max_iter: int = 500, scale: float | None = None) -> TVResult:
    """Sub-plane labels of ``volume`` minimising DTAM's Huber-TV energy (module docstring).

    Parameters
    ----------
    volume
        ``(H, W, D)`` costs, lower = better, ``D >= 2`` (any real dtype; computed in float32).
    guide
        ``(H, W)`` / ``(H, W, 3)`` reference image in [0, 255] for the edge weights; None = uniform weights.
    lam
        Weight of the data term against the regulariser (costs in units of their median per-pixel range).
    alpha, beta
        Edge weights :func:`edge_weights`.
    epsilon
        Huber threshold in normalised label units (gradients below it are smoothed quadratically).
    theta_start, theta_end, anneal
        Coupling schedule ``theta <- theta (1 - anneal n)``; iterations stop when ``theta < theta_end``
        (``anneal=0`` with ``theta_start == theta_end``: fixed ``theta`` for ``max_iter`` iterations).
    inner
        Primal-dual steps per iteration.
    max_iter
        Upper bound on the iterations.
    scale
        Cost unit; default the median over pixels of ``max_k C - min_k C`` (1 when that is 0).

    Returns
    -------
    :class:`TVResult`
    """
    from . import _tv_nb as K

    t0 = time.perf_counter()
    v = check_volume(volume)
    if v.dtype != np.float32:
        v = v.astype(np.float32)
    v = np.ascontiguousarray(v)
    H, W, D = v.shape
    if D < 2:
        raise InputError(f"volume must have at least 2 hypotheses for the TV optimiser, got {D}")
    if not np.isfinite(v).all():
        raise InputError("volume must hold finite costs for the TV optimiser")
    lam = check_float(lam, "lam", minimum=0.0, strict_min=True)
    eps = check_float(epsilon, "epsilon", minimum=0.0, strict_min=True)
    th0 = check_float(theta_start, "theta_start", minimum=0.0, strict_min=True)
    th1 = check_float(theta_end, "theta_end", minimum=0.0, strict_min=True)
    if th1 > th0:
        raise InputError(f"theta_end must be at most theta_start, got {th1:g} > {th0:g}")
    anneal = check_float(anneal, "anneal", minimum=0.0, maximum=0.5)
    inner = check_int(inner, "inner", minimum=1, maximum=1000)
    max_iter = check_int(max_iter, "max_iter", minimum=1, maximum=100000)
    if guide is None:
        g = np.ones((H, W), np.float64)
    else:
        g = edge_weights(guide, alpha=alpha, beta=beta)
        if g.shape != (H, W):
            raise InputError(f"guide must have the volume's size {W}x{H}, got {g.shape[1]}x{g.shape[0]}")
    cmin = np.empty((H, W), np.float32)
    cmax = np.empty((H, W), np.float32)
    lab0 = np.empty((H, W), np.int64)
    K.cost_range(v, cmin, cmax, lab0)
    if scale is None:
        sc = float(np.median(cmax - cmin))
        sc = sc if sc > 0 else 1.0
    else:
        sc = check_float(scale, "scale", minimum=0.0, strict_min=True)
    vn = v if sc == 1.0 else v * np.float32(1.0 / sc)
    cmin = cmin / np.float32(sc)
    cmax = cmax / np.float32(sc)
    x = (lab0 / (D - 1)).astype(np.float64)
    a = x.copy()
    xbar = x.copy()
    xnew = np.empty_like(x)
    qx = np.zeros_like(x)
    qy = np.zeros_like(x)
    rows = np.empty(H, np.float64)
    tau = sigma = 1.0 / math.sqrt(8.0) * 0.99  # tau sigma L^2 < 1 with L^2 = 8 max g^2 <= 8
    energy, thetas = [], []
    theta = th0
    n = 0
    xprev = np.empty_like(x)
    while n < max_iter and theta >= th1:
        # primal-dual steps need not descend: an x that raised the energy is not taken (the duals go on)
        K.pd_steps(x, xnew, xbar, xprev, a, g, qx, qy, tau, sigma, eps, theta, inner, rows)
        K.search(vn, x, theta, lam, cmin, cmax, a)
        K.rof_rows(x, a, g, theta, eps, rows)
        e = float(rows.sum())
        K.data_rows(vn, a, lam, rows)
        energy.append(e + float(rows.sum()))
        thetas.append(theta)
        theta *= 1.0 - anneal * n
        n += 1
    out = np.empty_like(x)
    K.refine(vn, x, a, thetas[-1], lam, out)
    labels = np.clip(out * (D - 1), 0.0, D - 1.0).astype(np.float32)
    opts = dict(lam=lam, alpha=alpha, beta=beta, epsilon=eps, theta_start=th0, theta_end=th1, anneal=anneal,
                inner=inner, max_iter=max_iter, scale=sc, iterations=n)
    return TVResult(labels=labels, energy=np.array(energy), thetas=np.array(thetas), options=opts,
                    timings={"total": time.perf_counter() - t0})
