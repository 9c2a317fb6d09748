"""Numba kernels of semi-global matching (see :mod:`stereo.optimize._sgm` for the maths and the API).

Every direction keeps its path costs of the previous row(s) and of the current row in separately
allocated uint16 buffers of W + 4 columns (two zero columns each side: a path that comes from outside
the image starts with L = C) and D + 2 entries (d = -1 and d = D hold ``pad``, larger than any reachable
value, so the d-loop needs no branch), plus their minima over d.

A pass walks rows top to bottom and columns left to right in its own frame; the second pass is the first
one on the image rotated by 180 degrees (``rev``), so together they cover all directions.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from .._config import JIT
from .._nbmath import lr_consistent, subpixel_offset

_U16 = np.uint16
_U8 = np.uint8

#: lanes of one :func:`_h_chunk` (uint8): a 256-bit vector
_LANES = 32


def _chunk_ptr(context, builder, aty, val, off):
    return builder.gep(context.make_array(aty)(context, builder, val).data, [off])


def _vec(builder, ptr):
    return builder.bitcast(ptr, ir.VectorType(ir.IntType(8), _LANES).as_pointer())


def _splat(builder, s):
    vt = ir.VectorType(ir.IntType(8), _LANES)
    v = builder.insert_element(ir.Constant(vt, None), s, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(v, ir.Constant(vt, None), ir.Constant(ir.VectorType(ir.IntType(32), _LANES),
                                                                          [0] * _LANES))


def _umin(builder, a, b):
    return builder.select(builder.icmp_unsigned("<", a, b), a, b)


@intrinsic
def _h_chunk(typingctx, A, B, c, t, o, j, b0, m0, p1):
    """Chunk ``j`` (entries ``d = 32 j .. 32 j + 31``) of one step of a horizontal path in uint8 arithmetic:
    ``v = c[d] + min(A[d + 1], min(A[d], A[d + 2]) + p1, b0) - m0`` (wrapping, exactly as the loop form in
    :func:`_h_step`), ``B[d + 1] = v``, ``o[d] = t[d] + v``; returns the chunk's minimum of ``v``.

    ``A`` holds the previous pixel's path costs as the previous step stored them into its ``B``: the 32
    entries ``A[32 j + 1 ..]`` are loaded as one vector, at the address of that store, and the neighbours
    ``A[d]``, ``A[d + 2]`` are that vector shifted by one lane in registers, the lanes at its ends loaded
    as single bytes (the last byte of the chunk before, the first of the chunk after, or the pads). The
    loop form loads ``A[d]`` and ``A[d + 2]`` from memory one byte off the previous store, which the store
    buffer cannot forward: every pixel waited for the previous pixel's stores to complete. The caller
    guarantees ``32 (j + 1) <= D`` (``A``, ``B``: D + 2 entries; ``c``, ``t``, ``o``: D; all uint8, C order)."""
    u8 = types.uint8
    arr = types.Array(u8, 1, "C")
    if any(a != arr for a in (A, B, c, t, o)) or j != types.int64 or any(v != u8 for v in (b0, m0, p1)):
        return None
    sig = u8(A, B, c, t, o, j, b0, m0, p1)

    def codegen(context, builder, signature, args):
        a_, b_, c_, t_, o_, j_, b0_, m0_, p1_ = args
        aty, bty, cty, tty, oty = signature.args[:5]
        i64 = j_.type
        base = builder.mul(j_, ir.Constant(i64, _LANES))
        one = ir.Constant(i64, 1)
        pa = _chunk_ptr(context, builder, aty, a_, base)
        cur = builder.load(_vec(builder, builder.gep(pa, [one])), align=1)
        first = _splat(builder, builder.load(pa))
        last = _splat(builder, builder.load(builder.gep(pa, [ir.Constant(i64, _LANES + 1)])))
        ix = ir.VectorType(ir.IntType(32), _LANES)
        lo = builder.shuffle_vector(first, cur, ir.Constant(ix, [0] + [_LANES + i for i in range(_LANES - 1)]))
        hi = builder.shuffle_vector(cur, last, ir.Constant(ix, [i + 1 for i in range(_LANES)]))
        cc = builder.load(_vec(builder, _chunk_ptr(context, builder, cty, c_, base)), align=1)
        r = _umin(builder, cur, builder.add(_umin(builder, lo, hi), _splat(builder, p1_)))
        v = builder.add(cc, builder.sub(_umin(builder, r, _splat(builder, b0_)), _splat(builder, m0_)))
        builder.store(v, _vec(builder, builder.gep(_chunk_ptr(context, builder, bty, b_, base), [one])), align=1)
        tt = builder.load(_vec(builder, _chunk_ptr(context, builder, tty, t_, base)), align=1)
        builder.store(builder.add(tt, v), _vec(builder, _chunk_ptr(context, builder, oty, o_, base)), align=1)
        vt = ir.VectorType(ir.IntType(8), _LANES)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(8), [vt]),
                                            f"llvm.vector.reduce.umin.v{_LANES}i8")
        return builder.call(fn, [v])

    return sig, codegen


@nb.njit(inline="always", **JIT)
def _h_step(vol, y, x, A, B, t, o, b0, m0, p1):
    """One step of a horizontal path (uint8) at pixel ``(y, x)``: ``B[d + 1] = v = c[d] + min(A[d + 1], min(A[d],
    A[d + 2]) + p1, b0) - m0`` with ``c = vol[y, x]``, and ``o[d] = t[d] + v`` for every d (``o`` may be
    ``t``); returns the minimum of ``v``. Whole chunks of :data:`_LANES` through :func:`_h_chunk`, the rest of D
    in the loop form. Callers pass plain variables: with an inlined helper's call inside the argument list
    numba reference-counted the arrays on every pixel (docs/conventions.md)."""
    c = vol[y, x]
    D = c.shape[0]
    n = _U8(0xFF)
    nc = D // _LANES
    for j in range(nc):
        n = min(n, _h_chunk(A, B, c, t, o, j, b0, m0, p1))
    for d in range(nc * _LANES, D):
        v = _U8(c[d] + _U8(min(min(A[d + 1], _U8(min(A[d], A[d + 2]) + p1)), b0) - m0))
        B[d + 1] = v
        o[d] = _U8(t[d] + v)
        n = min(n, v)
    return n


@nb.njit(inline="always", **JIT)
def _v_step(vol, y, x, P, Q, b2, m2, p1, o):
    """One step of the vertical path at pixel ``(y, x)`` (uint8, ``xp = x + 2``): ``Q[xp, d + 1] = v = c[d] +
    min(P[xp, d + 1], min(P[xp, d], P[xp, d + 2]) + p1, b2) - m2`` with ``c = vol[y, x]``, and ``o[d] = v``;
    returns the minimum of ``v``. The previous row's costs ``P`` were stored long before, so the shifted loads
    cost nothing here."""
    c = vol[y, x]
    xp = x + 2
    D = c.shape[0]
    n = _U8(0xFF)
    for d in range(D):
        v = _U8(c[d] + _U8(min(min(P[xp, d + 1], _U8(min(P[xp, d], P[xp, d + 2]) + p1)), b2) - m2))
        Q[xp, d + 1] = v
        o[d] = v
        n = min(n, v)
    return n


@nb.njit(inline="always", **JIT)
def _q(guide, lut, y, x, dy, dx, rev):
    """P2 of the step from (y + dy, x + dx) to (y, x) in the pass frame (guide gradient through ``lut``)."""
    H = guide.shape[0]
    W = guide.shape[1]
    yp = y + dy
    xp = x + dx
    if yp < 0 or xp < 0 or xp >= W:
        return lut[0]
    if rev:
        a = np.int32(guide[H - 1 - y, W - 1 - x])
        b = np.int32(guide[H - 1 - yp, W - 1 - xp])
    else:
        a = np.int32(guide[y, x])
        b = np.int32(guide[yp, xp])
    return lut[abs(a - b)]


@nb.njit(**JIT)
def _path_row(D, pad):
    """A zeroed path-cost vector of D + 2 entries of ``pad``'s type, d = -1 and d = D set to ``pad``."""
    b = np.full(D + 2, pad)
    for d in range(1, D + 1):
        b[d] = 0
    return b


@nb.njit(**JIT)
def _row_buffer(W, D, pad):
    """A zeroed path-cost row (W + 4 columns, D + 2 entries, ``pad``'s type), d = -1 and d = D set to
    ``pad``."""
    b = np.full((W + 4, D + 2), pad)
    for i in range(W + 4):
        for d in range(1, D + 1):
            b[i, d] = 0
    return b


@nb.njit(inline="always", **JIT)
def _pass(vol, guide, lut, p1, paths, rev, S, acc_, pad):
    """One pass of 2 (paths=4), 4 (paths=8) or 8 (paths=16) directions, in the frame rotated by 180
    degrees when ``rev``. Writes (``acc_``: adds) the sum of its path costs into ``S``.

    Inlined into the two entry points below, so that ``rev`` and ``acc_`` are constants there: with them
    as run-time flags, or with the pixel order reversed in memory, the pass is about 1.5x slower.

    Each direction keeps its previous-row and current-row buffers as separately allocated arrays that
    swap roles after each row (the knight moves from two rows up keep three). Distinct arrays (rather
    than slices of one) let LLVM vectorise the fused d-loop with cheap runtime alias checks.
    """
    H = vol.shape[0]
    W = vol.shape[1]
    D = vol.shape[2]
    p1 = _U16(p1)
    acc = _U16(1) if acc_ else _U16(0)
    # left direction (0, -1): previous pixel A, current B
    A = _path_row(D, pad)
    B = _path_row(D, pad)
    # (-1, 0) for every mode; (-1, -1), (-1, +1) for 8 and 16; (-1, -2), (-1, +2) for 16: prev P*, cur Q*
    P2 = _row_buffer(W, D, pad)
    Q2 = _row_buffer(W, D, pad)
    P1 = _row_buffer(W, D, pad)
    Q1 = _row_buffer(W, D, pad)
    P3 = _row_buffer(W, D, pad)
    Q3 = _row_buffer(W, D, pad)
    P4 = _row_buffer(W, D, pad)
    Q4 = _row_buffer(W, D, pad)
    P5 = _row_buffer(W, D, pad)
    Q5 = _row_buffer(W, D, pad)
    # (-2, -1), (-2, +1) for 16: rows y-2 (T*0), y-1 (T*1), y (T*2)
    T60 = _row_buffer(W, D, pad)
    T61 = _row_buffer(W, D, pad)
    T62 = _row_buffer(W, D, pad)
    T70 = _row_buffer(W, D, pad)
    T71 = _row_buffer(W, D, pad)
    T72 = _row_buffer(W, D, pad)
    # their minima over d (0 in the padding columns: a path entering from outside starts with L = C)
    MP1 = np.zeros(W + 4, np.uint16)
    MQ1 = np.zeros(W + 4, np.uint16)
    MP2 = np.zeros(W + 4, np.uint16)
    MQ2 = np.zeros(W + 4, np.uint16)
    MP3 = np.zeros(W + 4, np.uint16)
    MQ3 = np.zeros(W + 4, np.uint16)
    MP4 = np.zeros(W + 4, np.uint16)
    MQ4 = np.zeros(W + 4, np.uint16)
    MP5 = np.zeros(W + 4, np.uint16)
    MQ5 = np.zeros(W + 4, np.uint16)
    M60 = np.zeros(W + 4, np.uint16)
    M61 = np.zeros(W + 4, np.uint16)
    M62 = np.zeros(W + 4, np.uint16)
    M70 = np.zeros(W + 4, np.uint16)
    M71 = np.zeros(W + 4, np.uint16)
    M72 = np.zeros(W + 4, np.uint16)
    for yy in range(H):
        y = H - 1 - yy if rev else yy
        for d in range(1, D + 1):
            A[d] = 0
        m0 = _U16(0)
        for xx in range(W):
            x = W - 1 - xx if rev else xx
            xp = xx + 2
            q0 = _q(guide, lut, yy, xx, 0, -1, rev)
            q2 = _q(guide, lut, yy, xx, -1, 0, rev)
            b0 = _U16(m0 + q0)
            m2 = MP2[xp]
            b2 = _U16(m2 + q2)
            n0 = _U16(0xFFFF)
            n2 = _U16(0xFFFF)
            if paths == 4:
                for d in range(D):
                    c = _U16(vol[y, x, d])
                    v0 = _U16(c + _U16(min(min(A[d + 1], _U16(min(A[d], A[d + 2]) + p1)), b0) - m0))
                    v2 = _U16(c + _U16(min(min(P2[xp, d + 1], _U16(min(P2[xp, d], P2[xp, d + 2]) + p1)), b2)
                                       - m2))
                    B[d + 1] = v0
                    Q2[xp, d + 1] = v2
                    S[y, x, d] = _U16(S[y, x, d] * acc + _U16(v0 + v2))
                    n0 = min(n0, v0)
                    n2 = min(n2, v2)
            else:
                q1 = _q(guide, lut, yy, xx, -1, -1, rev)
                q3 = _q(guide, lut, yy, xx, -1, 1, rev)
                m1 = MP1[xp - 1]
                m3 = MP3[xp + 1]
                b1 = _U16(m1 + q1)
                b3 = _U16(m3 + q3)
                n1 = _U16(0xFFFF)
                n3 = _U16(0xFFFF)
                for d in range(D):
                    c = _U16(vol[y, x, d])
                    v0 = _U16(c + _U16(min(min(A[d + 1], _U16(min(A[d], A[d + 2]) + p1)), b0) - m0))
                    v1 = _U16(c + _U16(min(min(P1[xp - 1, d + 1],
                                               _U16(min(P1[xp - 1, d], P1[xp - 1, d + 2]) + p1)), b1) - m1))
                    v2 = _U16(c + _U16(min(min(P2[xp, d + 1], _U16(min(P2[xp, d], P2[xp, d + 2]) + p1)), b2)
                                       - m2))
                    v3 = _U16(c + _U16(min(min(P3[xp + 1, d + 1],
                                               _U16(min(P3[xp + 1, d], P3[xp + 1, d + 2]) + p1)), b3) - m3))
                    B[d + 1] = v0
                    Q1[xp, d + 1] = v1
                    Q2[xp, d + 1] = v2
                    Q3[xp, d + 1] = v3
                    S[y, x, d] = _U16(S[y, x, d] * acc + _U16(_U16(v0 + v1) + _U16(v2 + v3)))
                    n0 = min(n0, v0)
                    n1 = min(n1, v1)
                    n2 = min(n2, v2)
                    n3 = min(n3, v3)
                MQ1[xp] = n1
                MQ3[xp] = n3
                if paths == 16:
                    q4 = _q(guide, lut, yy, xx, -1, -2, rev)
                    q5 = _q(guide, lut, yy, xx, -1, 2, rev)
                    q6 = _q(guide, lut, yy, xx, -2, -1, rev)
                    q7 = _q(guide, lut, yy, xx, -2, 1, rev)
                    m4 = MP4[xp - 2]
                    m5 = MP5[xp + 2]
                    m6 = M60[xp - 1]
                    m7 = M70[xp + 1]
                    b4 = _U16(m4 + q4)
                    b5 = _U16(m5 + q5)
                    b6 = _U16(m6 + q6)
                    b7 = _U16(m7 + q7)
                    n4 = _U16(0xFFFF)
                    n5 = _U16(0xFFFF)
                    n6 = _U16(0xFFFF)
                    n7 = _U16(0xFFFF)
                    for d in range(D):
                        c = _U16(vol[y, x, d])
                        v4 = _U16(c + _U16(min(min(P4[xp - 2, d + 1],
                                                   _U16(min(P4[xp - 2, d], P4[xp - 2, d + 2]) + p1)), b4) - m4))
                        v5 = _U16(c + _U16(min(min(P5[xp + 2, d + 1],
                                                   _U16(min(P5[xp + 2, d], P5[xp + 2, d + 2]) + p1)), b5) - m5))
                        v6 = _U16(c + _U16(min(min(T60[xp - 1, d + 1],
                                                   _U16(min(T60[xp - 1, d], T60[xp - 1, d + 2]) + p1)), b6) - m6))
                        v7 = _U16(c + _U16(min(min(T70[xp + 1, d + 1],
                                                   _U16(min(T70[xp + 1, d], T70[xp + 1, d + 2]) + p1)), b7) - m7))
                        Q4[xp, d + 1] = v4
                        Q5[xp, d + 1] = v5
                        T62[xp, d + 1] = v6
                        T72[xp, d + 1] = v7
                        S[y, x, d] = _U16(S[y, x, d] + _U16(_U16(v4 + v5) + _U16(v6 + v7)))
                        n4 = min(n4, v4)
                        n5 = min(n5, v5)
                        n6 = min(n6, v6)
                        n7 = min(n7, v7)
                    MQ4[xp] = n4
                    MQ5[xp] = n5
                    M62[xp] = n6
                    M72[xp] = n7
            MQ2[xp] = n2
            m0 = n0
            A, B = B, A
        P1, Q1 = Q1, P1
        P2, Q2 = Q2, P2
        P3, Q3 = Q3, P3
        P4, Q4 = Q4, P4
        P5, Q5 = Q5, P5
        MP1, MQ1 = MQ1, MP1
        MP2, MQ2 = MQ2, MP2
        MP3, MQ3 = MQ3, MP3
        MP4, MQ4 = MQ4, MP4
        MP5, MQ5 = MQ5, MP5
        T60, T61, T62 = T61, T62, T60
        T70, T71, T72 = T71, T72, T70
        M60, M61, M62 = M61, M62, M60
        M70, M71, M72 = M71, M72, M70


@nb.njit(**JIT)
def sgm_pass(vol, guide, lut, p1, paths, S, pad):
    """The forward aggregation pass (top-left to bottom-right) into ``S``. The second pass is this one
    on the cost volume and guide rotated by 180 degrees, its ``S`` then in the rotated frame. Releases
    the GIL, so the two passes run on two Python threads."""
    _pass(vol, guide, lut, p1, paths, False, S, False, pad)


@nb.njit(**JIT)
def sgm_pass_general(vol, guide, lut, p1, paths, rev, S, acc, pad):
    """Either pass in the image frame (``rev``: the rotated pass, read and written through reversed
    indices; ``acc``: add into ``S``): one output buffer and no rotated copy, for when memory is short.
    Compiled only when used."""
    _pass(vol, guide, lut, p1, paths, rev, S, acc, pad)


@nb.njit(**JIT)
def rotate_rows(q, out, lo, hi, y0, y1):
    """Rows ``y0 .. y1 - 1`` of ``q`` rotated by 180 degrees in the image plane: ``out[y, x] = q[H-1-y,
    W-1-x]`` (the last axis is kept), and ``lo[y]``, ``hi[y]``: the minimum and maximum of the row
    copied. Releases the GIL: run on two threads by row ranges."""
    H, W, D = q.shape
    for y in range(y0, y1):
        a = q[H - 1 - y, W - 1, 0]
        b = a
        for x in range(W):
            src = q[H - 1 - y, W - 1 - x]
            dst = out[y, x]
            for d in range(D):
                v = src[d]
                dst[d] = v
                a = min(a, v)
                b = max(b, v)
        lo[y] = a
        hi[y] = b


@nb.njit(**JIT)
def guide_u8(g, out):
    """``out = clip(rint(g), 0, 255)`` as uint8 (round half to even, as NumPy)."""
    for y in range(g.shape[0]):  # 2-D loops: ``ravel`` costs a first run about 0.1 s of compiling per use
        for x in range(g.shape[1]):
            out[y, x] = np.uint8(min(max(np.rint(g[y, x]), np.float32(0.0)), np.float32(255.0)))


@nb.njit(**JIT)
def row_min_max(q, lo, hi, y0, y1):
    """``lo[y]``, ``hi[y]``: minimum and maximum of row ``y`` of ``q`` (rows ``y0 .. y1 - 1``), ``q`` being the
    volume as ``(H, W * D)`` (a free reshape of a C-contiguous volume): one vectorised loop over the whole
    row. A loop per pixel over its D entries ran about 4x slower at D = 64 (the set-up of each short loop
    costs more than its work). Releases the GIL: run on two threads by row ranges."""
    for y in range(y0, y1):
        a = q[y, 0]
        b = a
        for i in range(q.shape[1]):
            v = q[y, i]
            a = min(a, v)
            b = max(b, v)
        lo[y] = a
        hi[y] = b


@nb.njit(**JIT)
def sgm_pass4_u8(vol, guide, lut, p1, paths, S, pad):
    """The forward pass of ``paths=4`` (left-to-right and top-to-bottom) in uint8 arithmetic, writing the
    uint8 sum of its two path costs into ``S``: twice the lanes of the uint16 kernel and half its output.

    The same recursion and the same results as :func:`sgm_pass` with ``paths=4`` whenever nothing can
    exceed 255, i.e. ``2 * (max cost + P2) <= 255`` (then ``L <= max cost + P2``, ``m + P2'`` and
    ``L + P1`` stay below 256 and so does the sum of the two paths); ``pad = 255 - p1``. The caller checks
    the bound. ``paths`` (always 4) keeps the signature of :func:`sgm_pass`."""
    H = vol.shape[0]
    W = vol.shape[1]
    D = vol.shape[2]
    A = _path_row(D, pad)
    B = _path_row(D, pad)
    P = _row_buffer(W, D, pad)
    Q = _row_buffer(W, D, pad)
    MP = np.zeros(W + 4, np.uint8)
    MQ = np.zeros(W + 4, np.uint8)
    for y in range(H):
        # no right-to-left path here: the last four arguments only fill the signature and are not touched
        _forward_row_u8(vol, guide, lut, p1, y, y - 1, P, MP, Q, MQ, A, B, S[y], False, A, B, S[y], A[1:])
        P, Q = Q, P
        MP, MQ = MQ, MP


@nb.njit(**JIT)
def _forward_row_u8(vol, guide, lut, p1, y, yp, P, MP, Q, MQ, A, B, out, back, A2, B2, U, Z):
    """One row ``y`` of the uint8 forward recursion (:func:`sgm_pass4_u8`): the left-to-right path and the
    vertical path from row ``yp`` (its path costs ``P`` and minima ``MP``; this row's go into ``Q``, ``MQ``;
    ``A``, ``B`` hold the horizontal path's vectors), the sum of the two written into ``out`` (W, D).

    ``back``: the right-to-left path of the row as well, into ``U`` (W, D) through the vectors ``A2``, ``B2``
    (``Z``: D zeros), its pixel ``W - 1 - x`` in the same loop iteration as pixel ``x`` of the other two
    (:func:`sgm4_u8_sweep_first`): each horizontal path's steps form one dependency chain (a step needs the
    previous step's minimum), and two independent chains in one loop keep the core busy while either
    waits."""
    W = vol.shape[1]
    D = vol.shape[2]
    p1 = _U8(p1)
    for d in range(1, D + 1):
        A[d] = 0
        if back:
            A2[d] = 0
    m0 = _U8(0)
    mb = _U8(0)
    for xx in range(W):
        # the vertical path into out[xx], then the left-to-right path added in place (the penalties into
        # locals first: an inlined call inside an inlined helper's arguments reference-counts per pixel)
        m2 = MP[xx + 2]
        b2 = _U8(m2 + _U8(_vertical_q(guide, lut, y, yp, xx)))
        b0 = _U8(m0 + _U8(_q(guide, lut, y, xx, 0, -1, False)))
        MQ[xx + 2] = _v_step(vol, y, xx, P, Q, b2, m2, p1, out[xx])
        m0 = _h_step(vol, y, xx, A, B, out[xx], out[xx], b0, m0, p1)
        A, B = B, A
        if back:
            x = W - 1 - xx
            q0 = lut[0] if xx == 0 else lut[abs(np.int32(guide[y, x]) - np.int32(guide[y, x + 1]))]
            bb = _U8(mb + _U8(q0))
            mb = _h_step(vol, y, x, A2, B2, Z, U[x], bb, mb, p1)
            A2, B2 = B2, A2


@nb.njit(**JIT)
def _left_decisions(R, bk, kbs, packed, y, factor, min_disp, method, out, conf, lane):
    """The left decisions of row ``y`` from its row ``R`` (W, D) of S (``packed``: keys ``sum << 7 | d``), the
    best sum ``bk[x]`` and first best index ``kbs[x]`` of every pixel (packed: ``bk`` holds the minimum key
    and ``kbs`` is not read): the confidence measures (``conf`` not empty), the uniqueness test and the
    subpixel fit, written into ``out[y]`` and ``conf[y]`` (see :func:`_left_row`). ``lane``: 0 .. D - 1 as
    uint16 (loaded rather than the loop index truncated, which kept the d-loop from vectorising well).

    One call per row, after the row's sums: written as a helper inlined into the pixel loops, every array it
    takes was reference-counted once per pixel (an atomic NRT call each), about a third of the time of the
    second sweep."""
    W = R.shape[0]
    D = R.shape[1]
    want = conf.shape[0] > 0
    sh = _U16(7) if packed else _U16(0)  # R holds sum << sh
    for x in range(W):
        if packed:
            best = _U16(bk[x] >> _U16(7))
            kb16 = _U16(bk[x] & _U16(127))
        else:
            best = bk[x]
            kb16 = kbs[x]
        kb = np.int64(kb16)
        if want:
            conf[y, x, 0] = np.float32(best)
            conf[y, x, 1] = np.float32(np.nan)
            conf[y, x, 2] = np.float32(np.nan)
            if kb > 0 and kb < D - 1:
                conf[y, x, 2] = np.float32(np.float64(R[x, kb - 1] >> sh) + np.float64(R[x, kb + 1] >> sh)
                                           - 2.0 * np.float64(best))
        if (factor > 0.0 or want) and (kb >= 2 or kb + 2 < D):
            other = _U16(0xFFFF)
            k1 = _U16(kb16 - _U16(1))
            for d in range(D):
                v = _U16(R[x, d] >> sh)
                pen = _U16(_U16(0) - _U16(_U16(lane[d] - k1) <= _U16(2)))  # 0xFFFF where |d - kb| <= 1
                other = min(other, max(v, pen))
            if want:
                conf[y, x, 1] = np.float32(other)
            if factor > 0.0 and np.float64(other) <= np.float64(best) * factor:
                out[y, x] = np.nan
                continue
        off = 0.0
        if method >= 0 and kb > 0 and kb < D - 1:
            off = subpixel_offset(np.float64(R[x, kb - 1] >> sh), np.float64(R[x, kb] >> sh),
                                  np.float64(R[x, kb + 1] >> sh), method)
        out[y, x] = np.float32(min_disp + kb + off)


@nb.njit(**JIT)
def _left_row(S0, S1, m, rot, packed, y, R, factor, min_disp, method, out, conf, lane, bests, kbs):
    """Sums row y of S = S0 + m * S1 into ``R`` (W, D), with ``S1`` in the frame rotated by 180 degrees
    (the second pass's own frame) when ``rot``, and writes the left disparities of that row (``packed``:
    the halves are uint8, so sums stay below 512, and D <= 128; R then holds ``sum << 7 | d``): WTA
    with uniqueness ``factor`` (exactly as ``_wta_nb.wta_left``) and the subpixel fit (as refine's
    ``_subpixel_left``; ``method < 0``: none).

    Branch-free d-loops (they vectorise): the minimum; its first index as a min over ``d`` or D; the
    runner-up outside ``kb-1 .. kb+1`` as a min over max(cost, 0xFFFF next to kb, else 0). The runner-up
    is used only when some k lies outside that neighbourhood, so the 0xFFFF entries never decide.

    ``conf`` (H, W, 3) float32, or (0, 0, 3) for none, receives the confidence measures of each pixel in
    S's units, before the uniqueness test (one predictable branch per pixel, outside the d-loops): the best
    sum, the runner-up outside ``kb-1 .. kb+1`` (NaN when there is none) and the curvature
    ``S(kb-1) - 2 S(kb) + S(kb+1)`` (NaN at the ends of the range). ``bests``, ``kbs``: (W,) uint16 scratch
    (each pixel's best sum and index, or its minimum key when ``packed``) for :func:`_left_decisions`.
    """
    W = R.shape[0]
    D = R.shape[1]
    H = S0.shape[0]
    Du = _U16(D)
    for x in range(W):
        r = R[x]
        s0 = S0[y, x]
        s1 = S1[H - 1 - y, W - 1 - x] if rot else S1[y, x]
        if packed:
            # sums < 512 and D <= 128: (sum << 7 | d) in 16 bits, whose minimum gives both the best sum and
            # its first index in one pass; R keeps the keys (the right view then needs no labels)
            bk = _U16(0xFFFF)
            for d in range(D):
                key = _U16(_U16(_U16(s0[d] + _U16(s1[d] * m)) << _U16(7)) | _U16(d))
                r[d] = key
                bk = min(bk, key)
            bests[x] = bk
        else:
            best = _U16(0xFFFF)
            for d in range(D):
                v = _U16(s0[d] + _U16(s1[d] * m))
                r[d] = v
                best = min(best, v)
            kb16 = Du
            for d in range(D):
                kb16 = min(kb16, _U16(d) if r[d] == best else Du)
            bests[x] = best
            kbs[x] = kb16
    _left_decisions(R, bests, kbs, packed, y, factor, min_disp, method, out, conf, lane)


@nb.njit(**JIT)
def _right_row(R, y, min_disp, method, best, lab, out):
    """Right disparities of one row of S held in ``R`` (W, D): WTA along the diagonals (exactly as
    ``_wta_nb.wta_right`` without uniqueness) and the subpixel fit (as refine's ``_subpixel_right``);
    ``best`` (uint16) and ``lab`` (uint16 labels, D <= 65535) are (W,) scratch.

    Right pixel x sees ``R[x + min_disp + k, k]``. Walking the left columns c upwards, the hypotheses of
    one right pixel arrive in increasing k, so a strict ``<`` keeps the lowest k on ties; for each c the
    k-loop reads ``R[c, :]`` contiguously and its targets ``x = c - min_disp - k`` through the reversed
    index ``j = W - 1 - x = (W - 1 - c + min_disp) + k`` (contiguous; the loads are unconditional so the
    selects vectorise).
    """
    W = R.shape[0]
    D = R.shape[1]
    for c in range(min_disp, W):
        r = R[c]
        j0 = W - 1 - c + min_disp  # j of x = c - min_disp, which gets its first hypothesis (k = 0) now
        kk = min(D, c - min_disp + 1)
        bj = best[j0:j0 + kk]
        lj = lab[j0:j0 + kk]
        bj[0] = r[0]
        lj[0] = 0
        for k in range(1, kk):
            v = r[k]
            o = bj[k]
            lo = lj[k]
            lj[k] = _U16(k) if v < o else lo
            bj[k] = min(v, o)
    for x in range(W):
        if x >= W - min_disp:
            out[y, x] = np.nan
            continue
        kb = np.int64(lab[W - 1 - x])
        c = x + min_disp + kb
        off = 0.0
        if method >= 0 and kb > 0 and kb < D - 1 and c + 1 < W:
            off = subpixel_offset(np.float64(R[c - 1, kb - 1]), np.float64(R[c, kb]), np.float64(R[c + 1, kb + 1]),
                                  method)
        out[y, x] = np.float32(min_disp + kb + off)


#: interleaved buffers of :func:`_diagonal_minima` (column c of S goes into buffer c % _RING)
_RING = 2


def diagonal_scratch(W, D):
    """Entries of the uint16 ``best`` scratch of :func:`_right_row_packed` for a row of W columns and D
    hypotheses: W minima, then the :data:`_RING` buffers of :func:`_diagonal_minima`."""
    return W + _RING * (W + D)


@nb.njit(**JIT)
def _diagonal_minima(R, min_disp, best):
    """``best[W - 1 - x] = min_k R[x + min_disp + k, k]`` over the hypotheses inside the row (the right view's
    minimum key of every right pixel x); ``best`` has :func:`diagonal_scratch` entries, those past W are
    scratch.

    Column c's keys go to right pixels ``W - 1 - c + min_disp + k`` (contiguous in k, one entry lower for
    each next column). Min-ed into one buffer, each column's vector loads would overlap the stores of the
    column just before at an offset of one entry, which the store buffer cannot forward (the loads wait
    for the stores to complete). So the columns alternate between :data:`_RING` buffers (a column's loads
    meet the stores of the column before the last, long completed), merged at the end; hypotheses outside
    the image (k > c - min_disp) land past the row in each buffer. Keys are distinct (the low bits hold k),
    so the minima do not depend on the order."""
    W = R.shape[0]
    D = R.shape[1]
    n = W + D
    for g in range(_RING):
        b = best[W + g * n:W + g * n + W]
        for j in range(W):
            b[j] = _U16(0xFFFF)
    for c in range(min_disp, W):
        j0 = W + (c % _RING) * n + W - 1 - c + min_disp
        a = best[j0:j0 + D]
        r = R[c]
        for k in range(D):
            a[k] = min(a[k], r[k])
    for j in range(W):
        m = best[W + j]
        for g in range(1, _RING):
            m = min(m, best[W + g * n + j])
        best[j] = m


@nb.njit(**JIT)
def _right_row_packed(R, y, min_disp, method, best, out):
    """:func:`_right_row` on the packed keys ``sum << 7 | k`` of :func:`_left_row`: the minimum key along
    each diagonal is the best sum and its lowest k at once (one min per hypothesis, no label select;
    :func:`_diagonal_minima`). ``best``: :func:`diagonal_scratch` uint16 scratch."""
    W = R.shape[0]
    D = R.shape[1]
    _diagonal_minima(R, min_disp, best)
    for x in range(W):
        if x >= W - min_disp:
            out[y, x] = np.nan
            continue
        kb = np.int64(best[W - 1 - x] & _U16(127))
        c = x + min_disp + kb
        off = 0.0
        if method >= 0 and kb > 0 and kb < D - 1 and c + 1 < W:
            off = subpixel_offset(np.float64(R[c - 1, kb - 1] >> _U16(7)), np.float64(R[c, kb] >> _U16(7)),
                                  np.float64(R[c + 1, kb + 1] >> _U16(7)), method)
        out[y, x] = np.float32(min_disp + kb + off)


@nb.njit(inline="always", **JIT)
def _fused(S0, S1, two, rot, packed, factor, min_disp, method, right, lr_max, out_left, out_right, conf, y0, y1):
    H, W, D = S0.shape
    m = _U16(1) if two else _U16(0)
    R = np.empty((W, D), np.uint16)
    best = np.empty(W + _RING * (W + D), np.uint16)  # diagonal_scratch(W, D): the tail is scratch of _diagonal_minima
    lab = np.empty(W, np.uint16)
    bests = np.empty(W, np.uint16)
    kbs = np.empty(W, np.uint16)
    lane = np.empty(D, np.uint16)
    for d in range(D):
        lane[d] = d
    for y in range(y0, y1):
        _left_row(S0, S1, m, rot, packed, y, R, factor, min_disp, method, out_left, conf, lane, bests, kbs)
        if right:
            if packed:
                _right_row_packed(R, y, min_disp, method, best, out_right)
            else:
                _right_row(R, y, min_disp, method, best, lab, out_right)
            if lr_max >= 0:  # the left-right check of this row, while it is in cache
                for x in range(W):
                    if not lr_consistent(out_left[y, x], out_right, y, x, lr_max):
                        out_left[y, x] = np.nan


@nb.njit(**JIT)
def fused_disparities(S0, S1, two, rot, factor, min_disp, method, right, lr_max, out_left, out_right, conf, y0, y1):
    """Left (and, if ``right``, right) disparities of rows ``y0 .. y1 - 1`` from ``S = S0 + S1`` (``S1``
    rotated by 180 degrees when ``rot``; ``two`` false: ``S = S0``) without materialising S: each row of
    S is summed into a small buffer (in cache) and the WTA and subpixel steps of both views read it there;
    with ``right`` and ``lr_max >= 0`` the left row is then left-right checked (float32 ``lr_max``, as
    ``stereo.refine.lr_check``). ``conf``: (H, W, 3) float32 confidence measures to write (see
    :func:`_left_row`), or (0, 0, 3) for none. Releases the GIL: disjoint row ranges run on Python threads."""
    _fused(S0, S1, two, rot, False, factor, min_disp, method, right, lr_max, out_left, out_right, conf, y0, y1)


@nb.njit(**JIT)
def fused_disparities_packed(S0, S1, two, rot, factor, min_disp, method, right, lr_max, out_left, out_right, conf,
                             y0, y1):
    """:func:`fused_disparities` for uint8 halves and at most 128 hypotheses (sums below 512): the minimum
    and its index come from one pass over packed ``sum << 7 | d`` keys. A separate entry point (the
    packing as a constant) because as a run-time flag it slowed both variants."""
    _fused(S0, S1, two, rot, True, factor, min_disp, method, right, lr_max, out_left, out_right, conf, y0, y1)


@nb.njit(**JIT)
def _vertical_q(guide, lut, y, yp, x):
    """P2 of the vertical step from row ``yp`` to row ``y`` at column ``x`` (``lut[0]`` when ``yp`` is
    outside the image: the path then starts with L = C whatever the penalty)."""
    if yp < 0 or yp >= guide.shape[0]:
        return lut[0]
    return lut[abs(np.int32(guide[y, x]) - np.int32(guide[yp, x]))]


@nb.njit(**JIT)
def sgm4_u8_sweep_first(vol, guide, lut, p1, first, count, step, X, P, MP, Q, MQ, A, B, T, A2, B2, U, Z):
    """First half of a vertical sweep of the two-stage 4-path SGM (uint8 arithmetic, see
    :func:`stereo.optimize._sgm._split_sweeps`): rows ``first, first + step, ...`` (``count`` rows, ``step``
    +1 = top to bottom, -1 = bottom to top). For each row the three path costs left-to-right, right-to-left
    and along the sweep are computed and their sum is written into ``X`` (uint8; the caller checks
    ``3 * (max cost + P2) <= 255``, so nothing overflows and the recursion is the one of
    :func:`sgm_pass4_u8`). ``P`` (W + 4, D + 2) and ``MP`` (W + 4) hold the sweep's path costs of the previous
    row and their minima (zero state), ``Q``, ``MQ`` the current row's (their roles swap after each row, so
    the last row's state ends in ``P``, ``MP`` after an even ``count``, else in ``Q``, ``MQ``); ``A``, ``B``
    and ``A2``, ``B2`` (D + 2) the vectors of the two horizontal paths, ``T`` and ``U`` (W, D) uint8 rows and
    ``Z`` D zeros; all from :func:`stereo.optimize._sgm._sweep_scratch`.

    The two horizontal paths walk the row at the same time (:func:`_forward_row_u8` with ``back``), pixel ``x``
    left to right (with the vertical path, into ``T``) and pixel ``W - 1 - x`` right to left (into ``U``), and
    ``X = T + U`` after the row (the first stage took 2.7 ms per half of Teddy with the paths one after the
    other, 2.15 ms interleaved)."""
    W = vol.shape[1]
    D = vol.shape[2]
    for i in range(count):
        y = first + i * step
        _forward_row_u8(vol, guide, lut, p1, y, y - step, P, MP, Q, MQ, A, B, T, True, A2, B2, U, Z)
        xr = X[y]
        for x in range(W):
            o = xr[x]
            t = T[x]
            u = U[x]
            for d in range(D):
                o[d] = _U8(t[d] + u[d])
        P, Q = Q, P
        MP, MQ = MQ, MP


@nb.njit(**JIT)
def sgm4_u8_sweep_second(vol, guide, lut, p1, first, count, step, X, P, MP, Q, MQ, R, lane, best, factor, min_disp,
                         method, right, lr_max, out_left, out_right, conf):
    """Second half of a vertical sweep (see :func:`sgm4_u8_sweep_first`): on rows ``first, first + step,
    ...`` (``count`` rows) the sweep's path cost continues from the state ``P``, ``MP`` and is added to ``X``,
    which the other sweep's first half filled with the other three paths: that is S, as packed keys
    ``S << 7 | d`` (S < 512, D <= 128) of one row in cache, from which the row's left disparities (WTA with
    uniqueness, subpixel, measures), right disparities and left-right check are computed exactly as in
    :func:`fused_disparities_packed`. ``R`` (W, D) uint16, ``lane`` and ``best`` are scratch from
    :func:`stereo.optimize._sgm._sweep_scratch`."""
    H = vol.shape[0]
    W = vol.shape[1]
    D = vol.shape[2]
    p1 = _U8(p1)
    bks = np.empty(W, np.uint16)
    for i in range(count):
        y = first + i * step
        yp = y - step
        for x in range(W):
            xp = x + 2
            m2 = MP[xp]
            b2 = _U8(m2 + _U8(_vertical_q(guide, lut, y, yp, x)))
            n2 = _U8(0xFF)
            bk = _U16(0xFFFF)
            r = R[x]
            s = X[y, x]
            for d in range(D):
                c = vol[y, x, d]
                v2 = _U8(c + _U8(min(min(P[xp, d + 1], _U8(min(P[xp, d], P[xp, d + 2]) + p1)), b2) - m2))
                Q[xp, d + 1] = v2
                n2 = min(n2, v2)
                key = _U16(_U16(_U16(_U16(s[d]) + _U16(v2)) << _U16(7)) | lane[d])
                r[d] = key
                bk = min(bk, key)
            MQ[xp] = n2
            bks[x] = bk
        _left_decisions(R, bks, bks, True, y, factor, min_disp, method, out_left, conf, lane)
        if right:
            _right_row_packed(R, y, min_disp, method, best, out_right)
            if lr_max >= 0:
                for x in range(W):
                    if not lr_consistent(out_left[y, x], out_right, y, x, lr_max):
                        out_left[y, x] = np.nan
        P, Q = Q, P
        MP, MQ = MQ, MP
