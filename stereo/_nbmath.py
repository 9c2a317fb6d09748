"""Numba device functions shared by kernels of different layers (bottom layer, below ``_validate``, which
uses :func:`luma`).

Only ``_*_nb.py`` kernel modules import this module at import time (it imports numba); ``_validate``
imports it inside ``as_gray``. A formula that two layers need
(e.g. :mod:`stereo.refine`'s subpixel fit and :mod:`stereo.optimize`'s fused SGM pass) lives here once, so
both compute the same bits.
"""

import math

import numba as nb
import numpy as np
from numba import types
from numba.extending import intrinsic

from ._config import JIT


@intrinsic
def popcount64(typingctx, x):
    """Population count of a uint64 (LLVM ctpop: one POPCNT instruction on x86-64)."""
    if x != types.uint64:
        return None
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.ctpop(args[0])

    return sig, codegen


@intrinsic
def hamming(typingctx, a, b):
    """Hamming distance ``popcount(a ^ b)`` of two codes of the same unsigned type, uint32 or uint64 (one
    XOR and one POPCNT in that width; vectorised, the uint32 form packs twice the lanes), as uint64."""
    if a != b or a not in (types.uint32, types.uint64):
        return None
    sig = types.uint64(a, b)

    def codegen(context, builder, signature, args):
        n = builder.ctpop(builder.xor(args[0], args[1]))
        if signature.args[0] == types.uint32:
            n = builder.zext(n, context.get_value_type(types.uint64))
        return n

    return sig, codegen


@nb.njit(cache=True, nogil=True)
def luma(img, out):
    """``out = 0.299 R + 0.587 G + 0.114 B`` of a float32 (H, W, 3) image, evaluated in the order and
    float32 rounding of the NumPy expression in ``stereo._validate.as_gray`` (no fused multiply-add), so
    both give the same bits; about 4x faster than NumPy's strided passes. Writes nothing unless the image
    has 3 channels (the test makes the channel stride a constant, so the interleaved loads vectorise)."""
    H, W = out.shape
    w0 = np.float32(0.299)
    w1 = np.float32(0.587)
    w2 = np.float32(0.114)
    if img.shape[2] != 3:
        return
    for y in range(H):
        for x in range(W):
            out[y, x] = (img[y, x, 0] * w0 + img[y, x, 1] * w1) + img[y, x, 2] * w2


@nb.njit(**JIT)
def lr_consistent(d, dr, r, c, max_diff):
    """Whether the left disparity ``d`` of pixel (r, c) passes the left-right check against the right
    disparity map ``dr``: the right pixel ``c - round(d)`` (half up) lies in the image, is valid and its
    disparity differs from ``d`` by at most ``max_diff`` (float32 arithmetic). NaN ``d``: False."""
    if math.isnan(d):
        return False
    x = c - int(math.floor(d + 0.5))
    if x < 0 or x >= dr.shape[1]:
        return False
    e = dr[r, x]
    return not math.isnan(e) and abs(d - e) <= max_diff


#: subpixel fit codes
PARABOLA = 0
EQUIANGULAR = 1

#: subpixel method name -> fit code: the one registry of :func:`stereo.refine.subpixel` and of
#: :func:`stereo.optimize.sgm_disparities` (``subpixel=``)
SUBPIXEL_METHODS = {"parabola": PARABOLA, "equiangular": EQUIANGULAR, "equal-angle": EQUIANGULAR,
                    "equal_angle": EQUIANGULAR}


@nb.njit(**JIT)
def subpixel_offset(c0, c1, c2, method):
    """Sub-label offset in [-0.5, 0.5] of the minimum through the float64 costs at k-1, k, k+1.

    ``PARABOLA``: vertex of the parabola, ``(c0 - c2) / (2 (c0 - 2 c1 + c2))``; ``EQUIANGULAR``: crossing
    of two lines of equal and opposite slope (Shimizu & Okutomi, IJCV 63(3), 2005),
    ``(c0 - c2) / (2 max(c0 - c1, c2 - c1))``. 0 where the fit is degenerate (curvature not positive).
    """
    if method == PARABOLA:
        den = c0 - 2.0 * c1 + c2
        if den <= 0.0:
            return 0.0
        off = (c0 - c2) / (2.0 * den)
    else:
        a = c0 - c1
        b = c2 - c1
        m = a if a > b else b
        if m <= 0.0:
            return 0.0
        off = (c0 - c2) / (2.0 * m)
    if off > 0.5:
        off = 0.5
    elif off < -0.5:
        off = -0.5
    return off


@nb.njit(**JIT)
def depth_cross_normal(zl, zr, zu, zd, r, c, fx, fy, cx, cy):
    """Unnormalised normal ``(n0, n1, n2)`` at pixel (r, c) of a depth map from its left / right / up / down
    neighbours' depths: the cross product of the central differences of the back-projected points along
    the row and the column (orientation not fixed). Shared by :mod:`stereo.fusion`'s viewing-angle weights
    and :mod:`stereo.tracking`'s normal maps."""
    gx0 = (c + 1 - cx) / fx * zr - (c - 1 - cx) / fx * zl
    gx1 = (r - cy) / fy * zr - (r - cy) / fy * zl
    gx2 = zr - zl
    gy0 = (c - cx) / fx * zd - (c - cx) / fx * zu
    gy1 = (r + 1 - cy) / fy * zd - (r - 1 - cy) / fy * zu
    gy2 = zd - zu
    return gx1 * gy2 - gx2 * gy1, gx2 * gy0 - gx0 * gy2, gx0 * gy1 - gx1 * gy0
