"""Numba kernels of the census transform, its Hamming-distance volume and the AD-census hybrid."""

import numba as nb
import numpy as np

from stereo._config import JIT, JIT_NOALIAS, PJIT
from stereo._nbmath import hamming as _hamming
from stereo._nbmath import popcount64 as _popcount64

_U64 = np.uint64
_U16 = np.uint16
_U8 = np.uint8


@nb.njit(**JIT)
def _census_kernel(P, hr, hc, rev, out, y0, y1):
    """Census codes of the image padded by (hr, hc) pixels of border replication (``P``, float32): one bit
    per window neighbour in row-major order (first neighbour = most significant bit), bit = 1 when the
    neighbour is darker than the centre; ``rev``: written with the columns reversed (``out[r, W - 1 - c]``,
    as the volume kernels read the right image's codes).

    Neighbours are taken eight at a time: one loop along the row compares the centre with eight neighbour
    rows and or-s the eight bits, as a byte, into the 64-bit codes at their place (neighbour ``n``, 0-based,
    ends at bit ``nbits - 1 - n``); the last ``nbits % 8`` are gathered one at a time in a uint8 row (32
    lanes per AVX2 register instead of 4 for uint64) and or-ed in once. With one neighbour per pass the byte
    row was loaded and stored again for every neighbour: 7x9 windows took 1.2x the time (Teddy 1.13 against
    0.95 ms), 5x5 1.1x."""
    H, W = out.shape
    nbits = (2 * hr + 1) * (2 * hc + 1) - 1
    # neighbour offsets in row-major order, the centre skipped
    oy = np.empty(nbits, np.int64)
    ox = np.empty(nbits, np.int64)
    n = 0
    for dy in range(-hr, hr + 1):
        for dx in range(-hc, hc + 1):
            if dy == 0 and dx == 0:
                continue
            oy[n] = hr + dy
            ox[n] = hc + dx
            n += 1
    code = np.zeros(W, dtype=np.uint64)
    byte = np.zeros(W, dtype=np.uint8)
    groups = nbits // 8
    for r in range(y0, y1):
        for c in range(W):
            code[c] = 0
        ctr = P[r + hr, hc:hc + W]
        for g in range(groups):
            k = 8 * g
            r0 = P[r + oy[k], ox[k]:ox[k] + W]
            r1 = P[r + oy[k + 1], ox[k + 1]:ox[k + 1] + W]
            r2 = P[r + oy[k + 2], ox[k + 2]:ox[k + 2] + W]
            r3 = P[r + oy[k + 3], ox[k + 3]:ox[k + 3] + W]
            r4 = P[r + oy[k + 4], ox[k + 4]:ox[k + 4] + W]
            r5 = P[r + oy[k + 5], ox[k + 5]:ox[k + 5] + W]
            r6 = P[r + oy[k + 6], ox[k + 6]:ox[k + 6] + W]
            r7 = P[r + oy[k + 7], ox[k + 7]:ox[k + 7] + W]
            shift = _U64(nbits - k - 8)
            for c in range(W):
                t = ctr[c]
                b = ((_U8(r0[c] < t) << _U8(7)) | (_U8(r1[c] < t) << _U8(6)) | (_U8(r2[c] < t) << _U8(5))
                     | (_U8(r3[c] < t) << _U8(4)) | (_U8(r4[c] < t) << _U8(3)) | (_U8(r5[c] < t) << _U8(2))
                     | (_U8(r6[c] < t) << _U8(1)) | _U8(r7[c] < t))
                code[c] |= _U64(b) << shift
        if nbits > 8 * groups:
            for c in range(W):
                byte[c] = 0
            for k in range(8 * groups, nbits):
                row = P[r + oy[k], ox[k]:ox[k] + W]
                for c in range(W):
                    byte[c] = _U8(_U8(byte[c] << _U8(1)) | _U8(row[c] < ctr[c]))
            for c in range(W):
                code[c] |= _U64(byte[c])
        if rev:
            for c in range(W):
                out[r, _U64(W - 1) - _U64(c)] = code[c]
        else:
            for c in range(W):
                out[r, c] = code[c]


@nb.njit(**JIT)
def _edge_mask_kernel(P, A, hr, hc, bound, out, y0, y1):
    """Edge masks of :func:`stereo.costs.census.census_edge_mask`: bit ``nbits - 1 - n`` of ``out[r, c]`` is set
    when census neighbour ``n`` (row-major, the centre skipped) of the image ``A`` (H, W, C) float32, read
    from ``P`` (``A`` padded by (hr, hc) pixels of border replication), lies within ``bound`` of the pixel
    as the sum of the absolute channel differences (summed in channel order, in float32)."""
    H, W = out.shape
    C = A.shape[2]
    nbits = (2 * hr + 1) * (2 * hc + 1) - 1
    for r in range(y0, y1):
        for c in range(W):
            m = _U64(0)
            n = 0
            for dy in range(-hr, hr + 1):
                for dx in range(-hc, hc + 1):
                    if dy == 0 and dx == 0:
                        continue
                    s = np.float32(0.0)
                    for k in range(C):
                        s += abs(P[r + hr + dy, c + hc + dx, k] - A[r, c, k])
                    if s < bound:
                        m |= _U64(1) << _U64(nbits - 1 - n)
                    n += 1
            out[r, c] = m


@nb.njit(**JIT)
def _hamming_kernel(CL, CRrev, md, nbits, out, y0, y1):
    """out[r, c, k] = popcount(CL[r, c] ^ CR[r, c - md - k]) (uint8); nbits where c - md - k < 0. Codes
    uint64, or uint32 (both the same type) for at most 32 bits.

    ``CRrev`` is the right code image with its columns reversed (``CR[:, ::-1]``), so the inner loop over k
    reads increasing addresses and vectorises. The column index is unsigned: a signed computed index gets
    a negative-index fix-up that halves the speed of the loop."""
    H, W = CL.shape
    D = out.shape[2]
    fill = np.uint8(nbits)
    for r in range(y0, y1):
        for c in range(W):
            kmax = max(0, min(D, c - md + 1))
            a = CL[r, c]
            base = _U64(W - 1 - c + md)
            for k in range(kmax):
                out[r, c, k] = np.uint8(_hamming(a, CRrev[r, base + _U64(k)]))
            for k in range(kmax, D):
                out[r, c, k] = fill


@nb.njit(inline="always", **JIT)
def _to_u8(v):
    """``clip(rint(v), 0, 255)`` as uint8 (round half to even, as NumPy)."""
    return np.uint8(min(max(np.rint(v), np.float32(0.0)), np.float32(255.0)))


@nb.njit(**JIT)
def _planar_u8_kernel(img, reverse, out, y0, y1):
    """(H, W, C) float image -> planar uint8 ``out`` (3, H, W): rounded half to even and clipped to
    [0, 255]; channel ``min(ch, C - 1)`` goes to plane ``ch`` (a single channel is repeated); ``reverse``
    reverses the columns.

    The three channels of a pixel are read in one loop, for three channels with the stride as a constant
    (interleaved loads then vectorise; a loop per channel with stride-3 loads ran 4x slower). Reversed rows are converted in order into a small buffer and then
    copied backwards through an unsigned index (a reversed store, or a signed reversed index with its
    negative-index fix-up, kept the loops from vectorising)."""
    H, W, C = img.shape
    tmp = np.empty((3, W), np.uint8)
    last = np.uint64(W - 1)
    for r in range(y0, y1):
        if reverse:
            _row_to_u8(img[r], tmp[0], tmp[1], tmp[2])
            for ch in range(3):
                t = tmp[ch]
                o = out[ch, r]
                for c in range(W):
                    o[c] = t[last - np.uint64(c)]
        else:
            _row_to_u8(img[r], out[0, r], out[1, r], out[2, r])


@nb.njit(**JIT)
def _row_to_u8(row, t0, t1, t2):
    """One (W, C) row of :func:`_planar_u8_kernel` into the uint8 rows ``t0``, ``t1``, ``t2``."""
    W, C = row.shape
    if C == 3:  # a constant stride (LLVM then vectorises the interleaved loads)
        for c in range(W):
            t0[c] = _to_u8(row[c, 0])
            t1[c] = _to_u8(row[c, 1])
            t2[c] = _to_u8(row[c, 2])
    else:
        for c in range(W):
            t0[c] = _to_u8(row[c, 0])
            t1[c] = _to_u8(row[c, min(1, C - 1)])
            t2[c] = _to_u8(row[c, min(2, C - 1)])


@nb.njit(inline="always", **JIT)
def _absdiff_u8(a, b):
    """|a - b| of two uint8 values, computed in uint8 (numba widens a plain subtraction to 64 bits)."""
    return np.uint8(max(a, b) - min(a, b))


@nb.njit(**JIT_NOALIAS)
def _ad_census_kernel(Lp, Rrev, CL, CRrev, md, lut, stride, smax, fill, out, y0, y1):
    """Mei et al. hybrid through one table: ``out = lut[hamming * stride + min(sad_rgb, smax)]`` (uint32 table of
    values <= 255, stored as uint8; ``stride``, ``smax``: uint16, see :func:`stereo.costs.census._hybrid_lut`),
    ``fill`` where ``c - md - k < 0``.

    ``Lp`` is the left image as planar uint8 ``(3, H, W)``; ``Rrev`` the right image planar with its columns
    reversed and ``CRrev`` the right census codes reversed, so that the loop over k reads increasing
    addresses. ``sad_rgb`` is the sum of the three absolute channel differences (0..765).

    Codes are uint64, or uint32 for windows of at most 32 neighbours (twice the lanes in the Hamming loop).
    Three loops per pixel, each vectorising on its own: the Hamming distances, the table
    index in 8/16-bit arithmetic (every intermediate cast back, else numba computes it in 64 bits), and the
    table look-up (32-bit entries: a vector gather; from a uint8 table it was byte loads one at a time and
    60 % of the kernel's time). Column indices are unsigned (no negative-index fix-up). Serial with ``noalias`` (no array
    argument overlaps another): as fast as the same loop under ``prange`` was, whose outlined body numba
    compiles with that flag, and compiled in 0.8 s instead of 2.1 s (run by
    :func:`stereo._parallel.row_threads` on two row ranges)."""
    C, H, W = Lp.shape
    D = out.shape[2]
    for r in range(y0, y1):
        ham = np.empty(D, np.uint8)
        idx = np.empty(D, np.uint16)
        for c in range(W):
            kmax = max(0, min(D, c - md + 1))
            a = CL[r, c]
            base = _U64(W - 1 - c + md)
            for k in range(kmax):
                ham[k] = np.uint8(_hamming(a, CRrev[r, base + _U64(k)]))
            l0 = Lp[0, r, c]
            l1 = Lp[1, r, c]
            l2 = Lp[2, r, c]
            for k in range(kmax):
                j = base + _U64(k)
                s = _U16(_U16(_U16(_absdiff_u8(l0, Rrev[0, r, j])) + _U16(_absdiff_u8(l1, Rrev[1, r, j])))
                         + _U16(_absdiff_u8(l2, Rrev[2, r, j])))
                idx[k] = _U16(_U16(_U16(ham[k]) * stride) + min(s, smax))
            for k in range(kmax):
                out[r, c, k] = np.uint8(lut[idx[k]])
            for k in range(kmax, D):
                out[r, c, k] = fill


@nb.njit(**PJIT)
def _ad_census_f32_kernel(L, R, CL, CR, md, lut_census, lut_ad, ad_step, fill, out):
    """Float32 variant of :func:`_ad_census_kernel` (no scaling, no rounding)."""
    H, W, C = L.shape
    D = out.shape[2]
    inv = np.float32(1.0 / C)
    nlut = lut_ad.shape[0]
    for r in nb.prange(H):
        for c in range(W):
            kmax = min(D, c - md + 1)
            if kmax < 0:
                kmax = 0
            a = CL[r, c]
            for k in range(kmax):
                cr = c - md - k
                s = np.float32(0.0)
                for ch in range(C):
                    s += abs(L[r, c, ch] - R[r, cr, ch])
                idx = min(np.int64(s * inv * ad_step + np.float32(0.5)), nlut - 1)
                h = _popcount64(a ^ CR[r, cr])
                out[r, c, k] = lut_census[h] + lut_ad[idx]
            for k in range(kmax, D):
                out[r, c, k] = fill
