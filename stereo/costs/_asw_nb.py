"""Numba kernel of adaptive support-weight aggregation (Yoon & Kweon 2006); see :mod:`stereo.costs.asw`.

Layout (chosen so every inner loop runs over a loop variable with contiguous, vectorisable access):

* ``wl[o, c]``: left weight of offset ``o = (dy + h) * win + dx + h`` around pixel ``(r, c)`` (colour term
  times the *squared* spatial term, since both images' windows use the same offset);
* ``wr[o, j]``: right colour weight around right pixel ``c_R = W - 1 - j``: the right image is given with its
  columns reversed, so the right pixels ``c - d`` for ``d = md, md + 1, ...`` are consecutive ``j``;
* the sums run, for one image row, over ``dy`` (outer), then pixels ``c``, then ``dx``, then disparities
  ``k`` (innermost, contiguous in the cost volume, the right weights and the accumulators).
"""

import numba as nb
import numpy as np

from stereo._config import JIT, PJIT


@nb.njit(**JIT)
def _neg_exp(x):
    """``exp(-x)`` for ``x >= 0`` in float32 without libm, so loops calling it vectorise.

    ``exp(-x) = exp(-x / 64) ** 64``: a degree-6 Taylor polynomial on ``[-0.5, 0]`` (x clamped to 32, where
    the weight is below 1.3e-14) followed by six squarings; relative error below 1e-5.
    """
    t = -min(x, np.float32(32.0)) * np.float32(1.0 / 64.0)
    p = np.float32(1.0 / 720.0)
    p = p * t + np.float32(1.0 / 120.0)
    p = p * t + np.float32(1.0 / 24.0)
    p = p * t + np.float32(1.0 / 6.0)
    p = p * t + np.float32(0.5)
    p = p * t + np.float32(1.0)
    p = p * t + np.float32(1.0)
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    return p * p


@nb.njit(**JIT)
def _row_weights(lab, r, h, mirror, inv_gc, spatial2, w):
    """Colour weights ``exp(-dc / gamma_c)`` (times ``spatial2[o]`` if given, size > 0) of every pixel of
    row ``r`` of the planar Lab image ``lab`` ``(3, H, W)`` for every window offset: ``w[o, c]``, 0 where the
    neighbour is outside the image. ``mirror``: the neighbour of offset ``(dy, dx)`` is at column ``c - dx``
    (for the column-reversed right image)."""
    _, H, W = lab.shape
    win = 2 * h + 1
    use_sp = spatial2.size > 0
    L0 = lab[0, r]
    A0 = lab[1, r]
    B0 = lab[2, r]
    for dy in range(-h, h + 1):
        rr = r + dy
        for dx in range(-h, h + 1):
            o = (dy + h) * win + dx + h
            wo = w[o]
            if rr < 0 or rr >= H:
                for c in range(W):
                    wo[c] = 0.0
                continue
            sx = -dx if mirror else dx
            c0 = max(0, -sx)
            c1 = min(W, W - sx)
            for c in range(c0):
                wo[c] = 0.0
            for c in range(c1, W):
                wo[c] = 0.0
            sp = spatial2[o] if use_sp else np.float32(1.0)
            # neighbour rows as views starting at column c0 + sx, indexed by the loop variable
            L1 = lab[0, rr, c0 + sx:c1 + sx]
            A1 = lab[1, rr, c0 + sx:c1 + sx]
            B1 = lab[2, rr, c0 + sx:c1 + sx]
            Lc = L0[c0:c1]
            Ac = A0[c0:c1]
            Bc = B0[c0:c1]
            wv = wo[c0:c1]
            for i in range(c1 - c0):
                dl = L1[i] - Lc[i]
                da = A1[i] - Ac[i]
                db = B1[i] - Bc[i]
                wv[i] = _neg_exp(np.sqrt(dl * dl + da * da + db * db) * inv_gc) * sp


@nb.njit(**JIT)
def _aggregate_row(vol, r, wl, wr, md, h, maxc, num, den, out):
    """Row ``r`` of the aggregated volume from the row's weight tables (see the module docstring).

    Inner loops index flat views with unsigned offsets: numba then emits no negative-index wraparound,
    which would stop LLVM vectorising them."""
    H, W, D = vol.shape
    win = 2 * h + 1
    vf = vol.reshape(H * W * D)
    wrf = wr.reshape(wr.size)
    nf = num.reshape(W * D)
    df = den.reshape(W * D)
    for i in range(W * D):
        nf[i] = 0.0
        df[i] = 0.0
    for dy in range(max(-h, -r), min(h, H - 1 - r) + 1):
        rr = r + dy
        ob = (dy + h) * win + h
        for c in range(W):
            kmax = min(D, c - md + 1)
            if kmax <= 0:
                continue
            base = W - 1 - c + md  # reversed column of the right pixel c - md
            ao = np.uint64(c * D)
            for dx in range(max(-h, -c), min(h, W - 1 - c) + 1):
                o = ob + dx
                wlo = wl[o, c]
                wo = np.uint64(o * W + base)
                vo = np.uint64((rr * W + c + dx) * D)
                for k in range(np.uint64(kmax)):
                    wgt = wlo * wrf[wo + k]
                    nf[ao + k] += wgt * vf[vo + k]
                    df[ao + k] += wgt
    for c in range(W):
        kmax = max(0, min(D, c - md + 1))
        for k in range(kmax):
            out[r, c, k] = min(num[c, k] / den[c, k], maxc)
        for k in range(kmax, D):
            out[r, c, k] = maxc


@nb.njit(**PJIT)
def _asw_kernel(vol, labL, labRrev, md, h, inv_gc, spatial2, maxc, r0, r1, nblk, out):
    """out[r, c, k] = sum_q wL(p, q) wR(p_d, q_d) vol[q, k] / sum_q wL(p, q) wR(p_d, q_d), with p = (r, c),
    p_d = (r, c - md - k) in the right image and q, q_d the same window offset around each.

    vol: float32 (H, W, D); labL: planar Lab (3, H, W) of the left image; labRrev: the same of the right
    image with its columns reversed; spatial2: float32 (win * win,) squared spatial weights; rows r0..r1-1
    are computed, in nblk row blocks (parallel units; each allocates its weight tables once).
    Out-of-image hypotheses: maxc.
    """
    H, W, D = vol.shape
    win = 2 * h + 1
    no = win * win
    empty = np.empty(0, dtype=np.float32)
    for b in nb.prange(nblk):
        wl = np.empty((no, W), dtype=np.float32)
        wr = np.empty((no, W), dtype=np.float32)
        num = np.empty((W, D), dtype=np.float32)
        den = np.empty((W, D), dtype=np.float32)
        for r in range(r0 + b * (r1 - r0) // nblk, r0 + (b + 1) * (r1 - r0) // nblk):
            _row_weights(labL, r, h, False, inv_gc, spatial2, wl)
            _row_weights(labRrev, r, h, True, inv_gc, empty, wr)
            _aggregate_row(vol, r, wl, wr, md, h, maxc, num, den, out)


def num_threads() -> int:
    """numba's current thread count (each runs one row block with its own weight tables)."""
    return int(nb.get_num_threads())
