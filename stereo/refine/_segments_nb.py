"""Numba kernel of the per-segment RANSAC plane fit (see :mod:`stereo.refine.segments`)."""

from __future__ import annotations

import numba as nb
import numpy as np

from .._config import JIT, PJIT

_M64 = np.uint64(0xFFFFFFFFFFFFFFFF)


@nb.njit(**JIT)
def _mix(z):
    """splitmix64 finaliser: a well-spread 64-bit hash of ``z``."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@nb.njit(**JIT)
def _solve3(m00, m01, m02, m10, m11, m12, m20, m21, m22, r0, r1, r2):
    """Cramer's rule for a 3x3 system; ``ok`` false when it is (nearly) singular."""
    det = m00 * (m11 * m22 - m12 * m21) - m01 * (m10 * m22 - m12 * m20) + m02 * (m10 * m21 - m11 * m20)
    scale = abs(m00) + abs(m11) + abs(m22) + 1.0
    if abs(det) <= 1e-9 * scale * scale * scale:
        return False, 0.0, 0.0, 0.0
    a = (r0 * (m11 * m22 - m12 * m21) - m01 * (r1 * m22 - m12 * r2) + m02 * (r1 * m21 - m11 * r2)) / det
    b = (m00 * (r1 * m22 - m12 * r2) - r0 * (m10 * m22 - m12 * m20) + m02 * (m10 * r2 - r1 * m20)) / det
    c = (m00 * (m11 * r2 - r1 * m21) - m01 * (m10 * r2 - r1 * m20) + r0 * (m10 * m21 - m11 * m20)) / det
    return True, a, b, c


@nb.njit(inline="always", **JIT)
def _count(xs, ys, ds, a, b, c, threshold):
    """Number of samples within ``threshold`` of the plane ``d = a x + b y + c``."""
    n = 0
    for q in range(ds.shape[0]):
        if abs(a * xs[q] + b * ys[q] + c - ds[q]) <= threshold:
            n += 1
    return n


@nb.njit(**PJIT)
def fit_segments(order, bounds, need, disp, threshold, min_valid, min_inliers, iterations, seed, out):
    """For every segment ``s`` (pixels ``order[bounds[s]:bounds[s + 1]]``, flat indices into the (H, W)
    ``disp``, NaN = invalid): the RANSAC plane ``d = a x + b y + c`` of its valid pixels (``iterations``
    random triples, inliers within ``threshold``), refitted by least squares on its inliers.
    ``out[s] = (a, b, c, accepted)``; segments with ``need[s]`` false are skipped; accepted (1.0) when the
    segment has at least ``min_valid`` valid pixels and the final plane explains at least ``min_inliers`` of
    them.
    Random triples come from a hash of (seed, segment, draw): the same for any thread count."""
    W = disp.shape[1]
    flat = disp.ravel()
    S = bounds.shape[0] - 1
    for s in nb.prange(S):
        out[s, 0] = 0.0
        out[s, 1] = 0.0
        out[s, 2] = 0.0
        out[s, 3] = 0.0
        i0 = bounds[s]
        i1 = bounds[s + 1]
        nv = 0
        for i in range(i0, i1):
            if not np.isnan(flat[order[i]]):
                nv += 1
        if nv < min_valid or not need[s]:
            continue
        xs = np.empty(nv, np.float64)
        ys = np.empty(nv, np.float64)
        ds = np.empty(nv, np.float64)
        k = 0
        for i in range(i0, i1):
            p = order[i]
            v = flat[p]
            if not np.isnan(v):
                xs[k] = p % W
                ys[k] = p // W
                ds[k] = v
                k += 1
        best = -1
        ba = 0.0
        bb = 0.0
        bc = 0.0
        key = _mix(np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(s))
        for t in range(iterations):
            h = _mix(key + np.uint64(t) * np.uint64(0xD1B54A32D192ED03))
            j0 = np.int64(h % np.uint64(nv))
            j1 = np.int64((h >> np.uint64(21)) % np.uint64(nv))
            j2 = np.int64((h >> np.uint64(42)) % np.uint64(nv))
            ok, a, b, c = _solve3(xs[j0], ys[j0], 1.0, xs[j1], ys[j1], 1.0, xs[j2], ys[j2], 1.0, ds[j0], ds[j1], ds[j2])
            if not ok:
                continue
            n = _count(xs, ys, ds, a, b, c, threshold)
            if n > best:
                best = n
                ba = a
                bb = b
                bc = c
        if best < 0:
            continue
        # least squares on the inliers (normal equations, centred for conditioning)
        inl = np.empty(nv, np.bool_)
        for q in range(nv):
            inl[q] = abs(ba * xs[q] + bb * ys[q] + bc - ds[q]) <= threshold
        mx = 0.0
        my = 0.0
        md = 0.0
        n = 0
        for q in range(nv):
            if inl[q]:
                mx += xs[q]
                my += ys[q]
                md += ds[q]
                n += 1
        mx /= n
        my /= n
        md /= n
        sxx = 0.0
        sxy = 0.0
        syy = 0.0
        sxd = 0.0
        syd = 0.0
        for q in range(nv):
            if inl[q]:
                u = xs[q] - mx
                w = ys[q] - my
                e = ds[q] - md
                sxx += u * u
                sxy += u * w
                syy += w * w
                sxd += u * e
                syd += w * e
        det = sxx * syy - sxy * sxy
        if det > 1e-9 * (sxx + syy + 1.0) * (sxx + syy + 1.0):
            a = (sxd * syy - syd * sxy) / det
            b = (syd * sxx - sxd * sxy) / det
        else:  # inliers on a line (or one point): keep the RANSAC slopes
            a = ba
            b = bb
        c = md - a * mx - b * my
        n = _count(xs, ys, ds, a, b, c, threshold)
        out[s, 0] = a
        out[s, 1] = b
        out[s, 2] = c
        out[s, 3] = 1.0 if n >= min_inliers * nv else 0.0
