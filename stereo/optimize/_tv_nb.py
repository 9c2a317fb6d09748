"""Numba kernels of the Huber-TV optimiser (see :mod:`stereo.optimize._tv` for the maths).

The per-volume kernels run ``prange`` over rows and write only their own rows of one output array while
they read other arrays, so results are identical for any number of threads; the per-image primal-dual
steps are serial. Kernels never raise.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .._config import JIT, PJIT


@nb.njit(**PJIT)
def cost_range(vol, cmin, cmax, lab):
    """Per pixel: lowest and highest cost and the (first) label of the lowest."""
    H, W, D = vol.shape
    for r in nb.prange(H):
        for c in range(W):
            lo = vol[r, c, 0]
            hi = lo
            k0 = 0
            for k in range(1, D):
                x = vol[r, c, k]
                if x < lo:
                    lo = x
                    k0 = k
                if x > hi:
                    hi = x
            cmin[r, c] = lo
            cmax[r, c] = hi
            lab[r, c] = k0


@nb.njit(**PJIT)
def search(vol, d, theta, lam, cmin, cmax, a):
    """Exhaustive point-wise step: ``a = argmin_k (d - x_k)^2 / (2 theta) + lam C[k]``, ``x_k = k / (D - 1)``.

    A label ``k`` farther from ``d`` than ``|d - x_n| + sqrt(2 theta lam (cmax - cmin))`` (``x_n`` the label
    nearest ``d``, at most half a plane away) has a higher value than ``x_n`` whatever the costs, so the
    search is limited to that interval around ``d`` (Newcombe et al. 2011 bound it the same way), which
    shrinks as ``theta`` is annealed. Ties keep the lowest label.
    """
    H, W, D = vol.shape
    step = 1.0 / (D - 1)
    for r in nb.prange(H):
        for c in range(W):
            dv = d[r, c]
            rad = math.sqrt(2.0 * theta * lam * (cmax[r, c] - cmin[r, c])) + 0.5 * step
            k0 = max(0, int(math.floor((dv - rad) * (D - 1))))
            k1 = min(D - 1, int(math.ceil((dv + rad) * (D - 1))))
            kn = min(D - 1, max(0, int(math.floor(dv * (D - 1) + 0.5))))
            k0 = min(k0, kn)
            k1 = max(k1, kn)
            best = 1e300
            bx = dv
            for k in range(k0, k1 + 1):
                x = k * step
                e = (dv - x) * (dv - x) / (2.0 * theta) + lam * vol[r, c, k]
                if e < best:
                    best = e
                    bx = x
            a[r, c] = bx


@nb.njit(**JIT)
def dual_step(dbar, g, qx, qy, sigma, eps):
    """``q <- proj_{|q| <= 1}((q + sigma g grad dbar) / (1 + sigma eps))`` (the Huber norm's dual step)."""
    H, W = dbar.shape
    for r in range(H):
        for c in range(W):
            gx = dbar[r, c + 1] - dbar[r, c] if c + 1 < W else 0.0
            gy = dbar[r + 1, c] - dbar[r, c] if r + 1 < H else 0.0
            w = g[r, c]
            px = (qx[r, c] + sigma * w * gx) / (1.0 + sigma * eps)
            py = (qy[r, c] + sigma * w * gy) / (1.0 + sigma * eps)
            n = math.sqrt(px * px + py * py)
            if n > 1.0:
                px /= n
                py /= n
            qx[r, c] = px
            qy[r, c] = py


@nb.njit(**JIT)
def primal_step(d, dnew, a, g, qx, qy, tau, theta):
    """``d_new = (d + tau (div(g q) + a / theta)) / (1 + tau / theta)`` (``div`` = minus the adjoint of the
    forward differences)."""
    H, W = d.shape
    for r in range(H):
        for c in range(W):
            w = g[r, c]
            div = 0.0
            if c + 1 < W:
                div += w * qx[r, c]
            if c > 0:
                div -= g[r, c - 1] * qx[r, c - 1]
            if r + 1 < H:
                div += w * qy[r, c]
            if r > 0:
                div -= g[r - 1, c] * qy[r - 1, c]
            dnew[r, c] = (d[r, c] + tau * (div + a[r, c] / theta)) / (1.0 + tau / theta)


@nb.njit(**JIT)
def relax(d, dnew, dbar):
    """``dbar = 2 d_new - d``, then ``d = d_new`` (Chambolle & Pock's over-relaxation)."""
    H, W = d.shape
    for r in range(H):
        for c in range(W):
            x = dnew[r, c]
            dbar[r, c] = 2.0 * x - d[r, c]
            d[r, c] = x


@nb.njit(**PJIT)
def data_rows(vol, a, lam, out):
    """Per row: ``sum lam C(a)`` (``C`` interpolated linearly between planes)."""
    H, W, D = vol.shape
    for r in nb.prange(H):
        s = 0.0
        for c in range(W):
            x = a[r, c] * (D - 1)
            k = min(D - 2, max(0, int(math.floor(x))))
            f = min(1.0, max(0.0, x - k))
            s += lam * (vol[r, c, k] * (1.0 - f) + vol[r, c, k + 1] * f)
        out[r] = s


@nb.njit(**PJIT)
def refine(vol, d, a, theta, lam, out):
    """Sub-plane refinement: one Newton step on ``(d - x)^2 / (2 theta) + lam C(x)`` at the label of ``a``,
    with the cost's derivatives from central differences (kept within half a plane)."""
    H, W, D = vol.shape
    step = 1.0 / (D - 1)
    for r in nb.prange(H):
        for c in range(W):
            k = min(D - 1, max(0, int(math.floor(a[r, c] * (D - 1) + 0.5))))
            x = k * step
            if k == 0 or k == D - 1:
                out[r, c] = x
                continue
            c0 = vol[r, c, k - 1]
            c1 = vol[r, c, k]
            c2 = vol[r, c, k + 1]
            g1 = lam * (c2 - c0) / (2.0 * step) + (x - d[r, c]) / theta
            g2 = lam * (c2 - 2.0 * c1 + c0) / (step * step) + 1.0 / theta
            dx = 0.0
            if g2 > 0.0:
                dx = -g1 / g2
                dx = min(0.5 * step, max(-0.5 * step, dx))
            out[r, c] = x + dx


@nb.njit(**JIT)
def rof_rows(d, a, g, theta, eps, out):
    """Per row: ``sum g |grad d|_eps + (d - a)^2 / (2 theta)`` (the part of the energy that the primal-dual
    steps change)."""
    H, W = d.shape
    for r in range(H):
        s = 0.0
        for c in range(W):
            gx = d[r, c + 1] - d[r, c] if c + 1 < W else 0.0
            gy = d[r + 1, c] - d[r, c] if r + 1 < H else 0.0
            n = math.sqrt(gx * gx + gy * gy)
            hub = n * n / (2.0 * eps) if n <= eps else n - 0.5 * eps
            s += g[r, c] * hub + (d[r, c] - a[r, c]) ** 2 / (2.0 * theta)
        out[r] = s


@nb.njit(**JIT)
def pd_steps(x, xnew, xbar, xprev, a, g, qx, qy, tau, sigma, eps, theta, inner, rows):
    """``inner`` primal-dual steps of the Huber-ROF problem in ``x`` for fixed ``a``; ``x`` is reset to its
    value before the steps when they raised ``sum g |grad x|_eps + (x - a)^2 / (2 theta)`` (serial: a
    few hundred microseconds, cheaper than the launch of a parallel region)."""
    rof_rows(x, a, g, theta, eps, rows)
    before = rows.sum()
    xprev[:, :] = x
    for _ in range(inner):
        dual_step(xbar, g, qx, qy, sigma, eps)
        primal_step(x, xnew, a, g, qx, qy, tau, theta)
        relax(x, xnew, xbar)
    rof_rows(x, a, g, theta, eps, rows)
    if rows.sum() > before:
        x[:, :] = xprev
        xbar[:, :] = xprev
