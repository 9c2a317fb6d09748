"""Numba kernels of the plane sweep (see :mod:`stereo.costs.sweep` for the meaning of every argument).

The cost volume is built by one fused kernel, :func:`_sweep_tiles`: ``prange`` over tasks, each task one
tile of ``TILE_H x TILE_W`` reference pixels times one chunk of at most ``PLANE_CHUNK`` planes. For every
plane and source view the task warps the source into the tile plus a halo of ``rad`` pixels (bilinear,
with its validity mask), sums the window terms with running column sums and direct row sums, scores the
tile and aggregates over the views into plane-major task buffers, which :func:`_store_chunk` moves into the
volume once per chunk (each pixel's run of ``PLANE_CHUNK`` planes written in one pass). Homographies that
are pure row shifts (a rectified camera line, flagged by the wrapper) take :func:`_warp_tile_shift`, a
vectorised blend of contiguous source rows; others the general :func:`_warp_tile`. The tiling is fixed (it does not depend on the thread count) and the tasks
write disjoint parts of the volume, so results are bit-identical for any number of threads.

Kernels never raise. Buffers are allocated once per task, never per pixel or per plane.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .._config import JIT, PJIT

COST_AD, COST_SSD, COST_ZNCC, COST_CENSUS, COST_AD_CENSUS = 0, 1, 2, 3, 4
AGG_SUM, AGG_BESTK = 0, 1

#: reference pixels per task (rows, columns) and planes per task (16 float32 = one 64-byte cache line)
TILE_H, TILE_W, PLANE_CHUNK = 32, 128, 16


@nb.njit(**PJIT)
def _ref_stats(ref, rad, nfull, sr, vr):
    """Per reference pixel, over its window clipped to the image: sample count ``n``, sum and ``n sum x^2 - sum^2``.

    Computed once per sweep (not per plane): the ZNCC of a window whose samples are all seen by a source
    uses these; windows with unseen samples recompute them over the seen ones. Rows are independent.
    """
    H, W = ref.shape
    for r in nb.prange(H):
        ra = max(0, r - rad)
        rb = min(H, r + rad + 1)
        for c in range(W):
            ca = max(0, c - rad)
            cb = min(W, c + rad + 1)
            a = 0.0
            b = 0.0
            for rr in range(ra, rb):
                for cc in range(ca, cb):
                    x = np.float64(ref[rr, cc])
                    a += x
                    b += x * x
            n = np.float64((rb - ra) * (cb - ca))
            nfull[r, c] = np.float32(n)
            sr[r, c] = a
            vr[r, c] = n * b - a * a


@nb.njit(**JIT)
def _warp_tile(src, stride, hs, ws, Hm, a, r0, c0, H, W, rad, wt, mt, xi, fxs, fys, oks, ucol):
    """Bilinear warp of ``src[:hs, :ws]`` through the homography ``Hm`` onto a tile of the reference grid.

    ``src`` is the source flattened row-major with row stride ``stride`` (at least 2 x 2, padded by the
    caller). Tile position ``(e, j)`` is reference pixel ``(r0 - rad + e, c0 - rad + j)``. ``mt`` = 1 where
    that pixel is inside the reference image, the sample lies inside the source (pixel centres 0 ... ws-1,
    plus half a pixel at the edges, where the border pixels are extended) and the plane point is in front
    of both cameras (``a . p > 0`` and third coordinate > 0); elsewhere ``wt`` = 0 and ``mt`` = 0.

    Per row, two branch-free passes: the coordinates, which are affine in the column along a row
    (``x' = (h00 u + b0) / (h20 u + b2)``, the row terms ``b`` once per row; a vectorised loop), with the
    validity, clamped cell index and bilinear weights into ``xi``, ``fxs``, ``fys``, ``oks``; then the
    four reads and the interpolation. ``ucol`` receives the column coordinates (float64, converted once per
    call: AVX2 has no vector int64 -> float64 conversion).
    """
    ER, EC = wt.shape
    xmax = ws - 1.0
    ymax = hs - 1.0
    xhi = ws - 0.5
    yhi = hs - 0.5
    x0max = np.float64(max(ws - 2, 0))
    y0max = np.float64(max(hs - 2, 0))
    jlo = min(EC, max(0, rad - c0))  # tile columns inside the reference image: jlo <= j < jhi
    jhi = max(jlo, min(EC, W - c0 + rad))
    h00 = Hm[0, 0]
    h10 = Hm[1, 0]
    h20 = Hm[2, 0]
    a0 = a[0]
    for j in range(EC):
        ucol[j] = np.float64(c0 - rad + j)
    istride = np.uint32(stride)
    n = jhi - jlo
    # views starting at the first column inside the image: indices straight from range(n) carry no
    # wraparound check, so both loops below vectorise (pass 1) or run without per-element branches (pass 2)
    uv = ucol[jlo:jhi]
    xv = xi[:n]
    fxv = fxs[:n]
    fyv = fys[:n]
    for e in range(ER):
        r = r0 - rad + e
        wr = wt[e]
        mr = mt[e]
        if r < 0 or r >= H:
            for j in range(EC):
                wr[j] = 0.0
                mr[j] = 0.0
            continue
        for j in range(jlo):
            wr[j] = 0.0
            mr[j] = 0.0
        for j in range(jhi, EC):
            wr[j] = 0.0
            mr[j] = 0.0
        v = np.float64(r)
        b0 = Hm[0, 1] * v + Hm[0, 2]
        b1 = Hm[1, 1] * v + Hm[1, 2]
        b2 = Hm[2, 1] * v + Hm[2, 2]
        ai = a[1] * v + a[2]
        wv = wt[e, jlo:jhi]
        mv = mt[e, jlo:jhi]
        for j in range(n):
            u = uv[j]
            q3 = h20 * u + b2
            front = (a0 * u + ai > 0.0) & (q3 > 1e-12)
            iq = 1.0 / q3
            x = (h00 * u + b0) * iq
            y = (h10 * u + b1) * iq
            ok = front & (x >= -0.5) & (x <= xhi) & (y >= -0.5) & (y <= yhi)
            xc = min(max(x, 0.0), xmax)
            yc = min(max(y, 0.0), ymax)
            x0 = min(np.floor(xc), x0max)
            y0 = min(np.floor(yc), y0max)
            cell = y0 * stride + x0
            xv[j] = np.uint32(np.int32(cell)) if ok else np.uint32(0)
            fxv[j] = np.float32(xc - x0) if ok else np.float32(0.0)
            fyv[j] = np.float32(yc - y0) if ok else np.float32(0.0)
            mv[j] = np.float32(1.0) if ok else np.float32(0.0)
        for j in range(n):
            i0 = xv[j]
            fx = fxv[j]
            s00 = src[i0]
            s01 = src[i0 + 1]
            s10 = src[i0 + istride]
            s11 = src[i0 + istride + 1]
            top = s00 + fx * (s01 - s00)
            bot = s10 + fx * (s11 - s10)
            wv[j] = (top + fyv[j] * (bot - top)) * mv[j]


@nb.njit(**JIT)
def _warp_tile_shift(src, stride, hs, ws, Hm, a, r0, c0, H, W, rad, wt, mt):
    """:func:`_warp_tile` for a homography that shifts rows: ``x' = u + sx``, ``y' = v + sy`` (``Hm / Hm[2, 2]``).

    The fronto-parallel plane homographies of a rectified camera line with one ``K`` and one ``R`` (a
    multi-baseline rig, Okutomi & Kanade 1993) are such shifts, to rounding (``row_shift_flags`` in
    :mod:`stereo.costs.sweep`, which also requires ``a[0] = 0``). A tile row then reads
    two source rows at one offset with one pair of bilinear weights, so the interior of the row is a
    vectorised blend of contiguous samples; the columns whose sample cell leaves the source (where the
    border pixels are extended) take the formulas of :func:`_warp_tile`.
    """
    ER, EC = wt.shape
    xmax = ws - 1.0
    ymax = hs - 1.0
    xhi = ws - 0.5
    yhi = hs - 0.5
    x0max = np.float64(max(ws - 2, 0))
    y0max = np.float64(max(hs - 2, 0))
    jlo = min(EC, max(0, rad - c0))
    jhi = max(jlo, min(EC, W - c0 + rad))
    sx = Hm[0, 2] / Hm[2, 2]
    sy = Hm[1, 2] / Hm[2, 2]
    fsx = np.floor(sx)
    fx = np.float32(sx - fsx)
    ib = np.int64(fsx)
    # tile columns whose cell (u + ib, u + ib + 1) lies inside the source: ja <= j < jb (u = c0 - rad + j)
    ja = min(max(jlo, -ib - (c0 - rad)), jhi)
    jb = max(ja, min(jhi, ws - 2 - ib - (c0 - rad) + 1))
    for e in range(ER):
        r = r0 - rad + e
        wr = wt[e]
        mr = mt[e]
        v = np.float64(r)
        y = v + sy
        ai = a[1] * v + a[2]  # a[0] = 0: whether the plane is in front is one test per row
        if r < 0 or r >= H or not ((y >= -0.5) & (y <= yhi) & (ai > 0.0)):
            for j in range(EC):
                wr[j] = 0.0
                mr[j] = 0.0
            continue
        for j in range(jlo):
            wr[j] = 0.0
            mr[j] = 0.0
        for j in range(jhi, EC):
            wr[j] = 0.0
            mr[j] = 0.0
        yc = min(max(y, 0.0), ymax)
        y0 = min(np.floor(yc), y0max)
        fy = np.float32(yc - y0)
        row = np.int64(y0) * stride
        for j in range(jlo, ja):
            _warp_px(src, stride, row, fy, np.float64(c0 - rad + j) + sx, xmax, xhi, x0max, wr, mr, j)
        for j in range(jb, jhi):
            _warp_px(src, stride, row, fy, np.float64(c0 - rad + j) + sx, xmax, xhi, x0max, wr, mr, j)
        m = jb - ja
        if m <= 0:
            continue
        base = row + (c0 - rad + ja) + ib
        s0 = src[base:base + m + 1]
        s1 = src[base + stride:base + stride + m + 1]
        wv = wr[ja:jb]
        mv = mr[ja:jb]
        for j in range(m):
            top = s0[j] + fx * (s0[j + 1] - s0[j])
            bot = s1[j] + fx * (s1[j + 1] - s1[j])
            wv[j] = top + fy * (bot - top)
            mv[j] = 1.0


@nb.njit(**JIT)
def _warp_px(src, stride, row, fy, x, xmax, xhi, x0max, wr, mr, j):
    """One sample of :func:`_warp_tile_shift` by the general formulas (source row ``row``, weight ``fy``)."""
    ok = (x >= -0.5) & (x <= xhi)
    xc = min(max(x, 0.0), xmax)
    x0 = min(np.floor(xc), x0max)
    f = np.float32(xc - x0)
    i0 = row + np.int64(x0)
    s00 = src[i0]
    s01 = src[i0 + 1]
    s10 = src[i0 + stride]
    s11 = src[i0 + stride + 1]
    top = s00 + f * (s01 - s00)
    bot = s10 + f * (s11 - s10)
    m = np.float32(1.0) if ok else np.float32(0.0)
    wr[j] = (top + fy * (bot - top)) * m
    mr[j] = m


@nb.njit(**JIT)
def _tile_cost(reft, wt, mt, rad, code, r0, c0, th, tw, nfull, sr, vr, cost, ok, cm, f1, c1, c2, c3,
               rn, g1, r1, r2, r3, rsr, rvr, pf):
    """Window cost of one warped view on a tile: mean AD / SSD over the valid window samples, or 1 - ZNCC.

    Window sums: running column sums over the tile rows (``cm`` count, ``f1`` float32 AD/SD terms; ``c1``,
    ``c2``, ``c3`` float64 ZNCC terms w, w^2, w ref, exact enough that flat windows stay flat), then direct
    sums of ``2 rad + 1`` columns (loops ordered so that the inner one runs along the row and vectorises).
    Samples outside the image or unseen are zero in ``wt`` / ``mt``, so the sums need no clipping. ZNCC
    takes the reference statistics of fully seen windows from ``nfull``, ``sr``, ``vr`` (:func:`_ref_stats`)
    and recomputes them over the seen samples elsewhere (a band of ``rad`` pixels along the edges of a
    view's footprint). ZNCC = ``(n Swr - Sw Sr) / sqrt((n Srr - Sr^2) (n Sww - Sw^2))`` (S: sums over the seen
    window samples), a window being flat when either factor is at most ``1e-3 n^2`` (a variance of 1e-3
    grey levels^2).
    """
    EC = wt.shape[1]
    nwin = 2 * rad + 1
    for j in range(EC):
        cm[j] = 0.0
        f1[j] = 0.0
        c1[j] = 0.0
        c2[j] = 0.0
        c3[j] = 0.0
    if code != COST_ZNCC:
        sq = code == COST_SSD
        for e in range(2 * rad):
            for j in range(EC):
                d = reft[e, j] - wt[e, j]
                q = d * d if sq else abs(d)
                cm[j] += mt[e, j]
                f1[j] += q * mt[e, j]
        for i in range(th):
            e = i + 2 * rad
            if i == 0:
                for j in range(EC):
                    d = reft[e, j] - wt[e, j]
                    q = d * d if sq else abs(d)
                    cm[j] += mt[e, j]
                    f1[j] += q * mt[e, j]
            else:  # row e enters the window, row i - 1 leaves it
                ra, wa, ma = reft[e], wt[e], mt[e]
                rb, wb, mb = reft[i - 1], wt[i - 1], mt[i - 1]
                for j in range(EC):
                    d = ra[j] - wa[j]
                    q = d * d if sq else abs(d)
                    d0 = rb[j] - wb[j]
                    q0 = d0 * d0 if sq else abs(d0)
                    cm[j] += ma[j] - mb[j]
                    f1[j] += q * ma[j] - q0 * mb[j]
            for jo in range(tw):
                rn[jo] = cm[jo]
                g1[jo] = f1[jo]
            for dc in range(1, nwin):
                cmd = cm[dc:dc + tw]
                f1d = f1[dc:dc + tw]
                for jo in range(tw):
                    rn[jo] += cmd[jo]
                    g1[jo] += f1d[jo]
            mrow = mt[i + rad, rad:rad + tw]
            crow = cost[i, :tw]
            orow = ok[i, :tw]
            for jo in range(tw):
                m = mrow[jo]
                crow[jo] = g1[jo] / max(rn[jo], np.float32(1.0)) * m
                orow[jo] = np.uint8(m)
        return
    for e in range(2 * rad):
        for j in range(EC):
            w = np.float64(wt[e, j])
            cm[j] += mt[e, j]
            c1[j] += w
            c2[j] += w * w
            c3[j] += w * reft[e, j]
    for i in range(th):
        e = i + 2 * rad
        r = r0 + i
        if i == 0:
            for j in range(EC):
                w = np.float64(wt[e, j])
                cm[j] += mt[e, j]
                c1[j] += w
                c2[j] += w * w
                c3[j] += w * reft[e, j]
        else:  # row e enters the window, row i - 1 leaves it
            ra, wa, ma = reft[e], wt[e], mt[e]
            rb, wb, mb = reft[i - 1], wt[i - 1], mt[i - 1]
            for j in range(EC):
                w = np.float64(wa[j])
                w0 = np.float64(wb[j])
                cm[j] += ma[j] - mb[j]
                c1[j] += w - w0
                c2[j] += w * w - w0 * w0
                c3[j] += w * ra[j] - w0 * rb[j]
        for jo in range(tw):
            rn[jo] = cm[jo]
            r1[jo] = c1[jo]
            r2[jo] = c2[jo]
            r3[jo] = c3[jo]
        for dc in range(1, nwin):
            cmd = cm[dc:dc + tw]
            c1d = c1[dc:dc + tw]
            c2d = c2[dc:dc + tw]
            c3d = c3[dc:dc + tw]
            for jo in range(tw):
                rn[jo] += cmd[jo]
                r1[jo] += c1d[jo]
                r2[jo] += c2d[jo]
                r3[jo] += c3d[jo]
        # windows with unseen samples (a band of rad pixels along the edges of the view's footprint) take
        # the reference statistics over their seen samples: flag them (vectorised), then patch (rare)
        mrow = mt[i + rad, rad:rad + tw]  # row views: indices straight from range() vectorise
        nrow = nfull[r, c0:c0 + tw]
        srow = sr[r, c0:c0 + tw]
        vrow = vr[r, c0:c0 + tw]
        npart = 0
        for jo in range(tw):
            part = (mrow[jo] != 0.0) & (rn[jo] != nrow[jo])
            pf[jo] = np.uint8(part)
            npart += np.uint8(part)
        if npart > 0:
            for jo in range(tw):
                if pf[jo] != 0:
                    sa = 0.0
                    sb = 0.0
                    for ee in range(i, i + nwin):
                        for jj in range(jo, jo + nwin):
                            xr = np.float64(reft[ee, jj]) * mt[ee, jj]
                            sa += xr
                            sb += xr * reft[ee, jj]
                    rsr[jo] = sa
                    rvr[jo] = rn[jo] * sb - sa * sa
        crow = cost[i, :tw]
        orow = ok[i, :tw]
        for jo in range(tw):
            # n^2 (co)variances in float64 (they cancel), their ratio in float32; no division by n
            m = mrow[jo]
            p_ = pf[jo] != 0
            n = np.float64(rn[jo])
            sw = r1[jo]
            sr_p = rsr[jo]
            sr_f = srow[jo]
            vr_p = rvr[jo]
            vr_f = vrow[jo]
            srr = sr_p if p_ else sr_f
            nvr = vr_p if p_ else vr_f
            nvw = n * r2[jo] - sw * sw
            ncov = n * r3[jo] - srr * sw
            tol = 1e-3 * n * n
            flat = (nvr <= tol) | (nvw <= tol)
            z = np.float32(ncov) / np.sqrt(max(np.float32(nvr) * np.float32(nvw), np.float32(1e-30)))
            z = np.float32(0.0) if flat else min(max(z, np.float32(-1.0)), np.float32(1.0))
            crow[jo] = (np.float32(1.0) - z) * m
            orow[jo] = np.uint8(m)


@nb.njit(**JIT)
def _tile_census(reft, wt, mt, rad, th, tw, cost, ok, mis, nv):
    """Census (Zabih & Woodfill 1994) Hamming distance over the valid samples, scaled to (2 rad + 1)^2 - 1 bits.

    Per tile row, the mismatches and valid neighbours are counted in ``mis`` / ``nv`` (int32, at least
    ``tw``) one window offset at a time, the inner loop along the row (it vectorises); the centre is
    counted as a valid neighbour that never mismatches and taken off at the end.
    """
    nwin = 2 * rad + 1
    nbits = nwin * nwin - 1
    for i in range(th):
        rcv = reft[i + rad, rad:rad + tw]
        wcv = wt[i + rad, rad:rad + tw]
        for jo in range(tw):
            mis[jo] = 0
            nv[jo] = 0
        for ee in range(nwin):
            rr = reft[i + ee]
            ww = wt[i + ee]
            mm = mt[i + ee]
            for dj in range(nwin):
                for jo in range(tw):
                    m = mm[jo + dj] != 0.0
                    x = (rr[jo + dj] < rcv[jo]) != (ww[jo + dj] < wcv[jo])
                    mis[jo] += np.int32(m & x)
                    nv[jo] += np.int32(m)
        for jo in range(tw):
            if mt[i + rad, jo + rad] == 0.0:
                cost[i, jo] = 0.0
                ok[i, jo] = 0
                continue
            nval = nv[jo] - 1
            if nval == 0:
                cost[i, jo] = np.float32(0.5 * nbits)
            else:
                cost[i, jo] = np.float32(mis[jo] * nbits / nval)
            ok[i, jo] = 1


@nb.njit(**JIT)
def _tile_ad_census(reft, wt, mt, rad, th, tw, cost, ok, mis, nv, lam_ad, lam_census, clut):
    """AD-census (Mei et al. 2011) of one warped view on a tile: ``rho(census, lam_census) + rho(AD, lam_ad)``
    with ``rho(c, lam) = 1 - exp(-c / lam)``, the census distance of :func:`_tile_census` (scaled to a full
    window) and the absolute difference of the centre samples; in [0, 2).

    ``clut[b] = rho(b, lam_census)`` for whole distances ``b`` (:func:`census_rho_table`): where every
    neighbour was seen the distance is a whole number of bits and the table holds the same float64 value
    the exponential gives, so only the other pixels pay for a call of ``exp`` (scalar, in libm: it was a
    fifth of the sweep's time)."""
    _tile_census(reft, wt, mt, rad, th, tw, cost, ok, mis, nv)
    top = clut.shape[0] - 1
    for i in range(th):
        for jo in range(tw):
            if ok[i, jo] != 0:
                ad = abs(reft[i + rad, jo + rad] - wt[i + rad, jo + rad])
                c = cost[i, jo]
                b = np.int64(c)
                if c == np.float32(b) and b <= top:
                    rc = clut[b]
                else:
                    rc = 1.0 - np.exp(-c / lam_census)
                cost[i, jo] = np.float32(rc + (1.0 - np.exp(-ad / lam_ad)))


@nb.njit(**JIT)
def census_rho_table(nbits, lam_census):
    """``1 - exp(-b / lam_census)`` in float64 for ``b = 0 .. nbits`` (the census term of
    :func:`_tile_ad_census` at whole distances, computed by the same expression)."""
    t = np.empty(nbits + 1, np.float64)
    for b in range(nbits + 1):
        t[b] = 1.0 - np.exp(-np.float32(b) / lam_census)
    return t


@nb.njit(**JIT)
def _tile_aggregate(costs, oks, th, tw, agg, kbest, min_views, maxcost, pv, pc, vs, acc, a64):
    """Combine the per-view costs of one plane on a tile: mean over the seeing views, or mean of the best ``kbest``.

    Unseen views have cost 0 and ``oks`` 0 (:func:`_tile_cost`, :func:`_tile_census`). The plane's costs and
    view counts go to the tile buffers ``pv``, ``pc`` (contiguous rows; :func:`_store_chunk` moves them
    into the volume). Scratch: ``vs`` (S, TILE_W) float32, ``acc`` (TILE_W) float32, ``a64`` (TILE_W) float64.
    Best-k sorts the views of a whole row at once (a bubble pass is a min and a max of two rows, which
    vectorise); sorted per pixel with branches, it was about a sixth of the sweep's time.
    """
    S = costs.shape[0]
    for i in range(th):
        prow = pv[i, :tw]
        crow = pc[i, :tw]
        if agg == AGG_SUM:
            for jo in range(tw):
                acc[jo] = 0.0
                crow[jo] = 0
            for s in range(S):
                cs = costs[s, i, :tw]
                os_ = oks[s, i, :tw]
                for jo in range(tw):
                    acc[jo] += cs[jo]
                    crow[jo] = np.uint8(crow[jo] + os_[jo])
            # float32 division of float32 operands rounds as float64 division then float32 rounding did
            for jo in range(tw):
                n = crow[jo]
                prow[jo] = maxcost if (n < min_views) | (n == 0) else acc[jo] / np.float32(n)
            continue
        # best-k, vectorised along the row: the seen costs (unseen ones +inf, so they sort last), kbest passes
        # of a bubble sort over the views (pass p leaves the p-th smallest in row p of vs), then the mean of the
        # smallest min(kbest, n), summed in ascending order in float64 as the per-pixel sort summed them
        for jo in range(tw):
            crow[jo] = 0
        for s in range(S):
            cs = costs[s, i, :tw]
            os_ = oks[s, i, :tw]
            v = vs[s, :tw]
            for jo in range(tw):
                v[jo] = cs[jo] if os_[jo] != 0 else np.float32(np.inf)
                crow[jo] = np.uint8(crow[jo] + os_[jo])
        kk = min(kbest, S)
        for p in range(kk):
            for s in range(S - 1, p, -1):
                lo = vs[s - 1, :tw]
                hi = vs[s, :tw]
                for jo in range(tw):
                    x = lo[jo]
                    y = hi[jo]
                    lo[jo] = min(x, y)
                    hi[jo] = max(x, y)
        for jo in range(tw):
            a64[jo] = 0.0
        for p in range(kk):
            v = vs[p, :tw]
            for jo in range(tw):
                a64[jo] += v[jo] if p < crow[jo] else np.float32(0.0)
        for jo in range(tw):
            n = crow[jo]
            if n < min_views or n == 0:
                prow[jo] = maxcost
            else:
                prow[jo] = np.float32(a64[jo] / (kbest if kbest < n else n))


@nb.njit(**JIT)
def _store_chunk(pl, plc, r0, c0, th, tw, ka, kb, vol, cnt):
    """Move a task's planes ``ka <= k < kb`` from its plane-major buffers into the volume (pixel-major).

    Per pixel the planes of a chunk are one contiguous run of the volume, so each cache line of it is
    written once per task rather than once per plane.
    """
    nk = kb - ka
    for i in range(th):
        vrow = vol[r0 + i, c0:c0 + tw, ka:kb]
        crow = cnt[r0 + i, c0:c0 + tw, ka:kb]
        for jo in range(tw):
            for kk in range(nk):
                vrow[jo, kk] = pl[kk, i, jo]
                crow[jo, kk] = plc[kk, i, jo]


@nb.njit(**PJIT)
def _sweep_tiles(ref, srcs, stride, sizes, homs, shift, avec, k0, k1, code, rad, agg, kbest, min_views, maxcost, nfull, sr,
                 vr, vol, cnt, lam_ad, lam_census):
    """Planes ``k0 <= k < k1`` of the sweep volume: per task (tile x plane chunk) warp, score, aggregate.

    ``srcs[s]`` is source ``s`` flattened row-major with row stride ``stride`` (``sizes[s]`` its height and
    width). ``lam_ad``, ``lam_census``: the scales of the AD-census cost (:func:`_tile_ad_census`).
    """
    H, W = ref.shape
    S = srcs.shape[0]
    nty = (H + TILE_H - 1) // TILE_H
    ntx = (W + TILE_W - 1) // TILE_W
    nkc = (k1 - k0 + PLANE_CHUNK - 1) // PLANE_CHUNK
    ER = TILE_H + 2 * rad
    EC = TILE_W + 2 * rad
    clut = census_rho_table((2 * rad + 1) * (2 * rad + 1) - 1, lam_census)
    for t in nb.prange(nty * ntx * nkc):
        kc = t // (nty * ntx)
        ty = (t % (nty * ntx)) // ntx
        tx = t % ntx
        r0 = ty * TILE_H
        c0 = tx * TILE_W
        th = min(TILE_H, H - r0)
        tw = min(TILE_W, W - c0)
        ka = k0 + kc * PLANE_CHUNK
        kb = min(k1, ka + PLANE_CHUNK)
        reft = np.zeros((ER, EC), dtype=np.float32)
        for e in range(ER):
            r = r0 - rad + e
            if 0 <= r < H:
                for j in range(EC):
                    c = c0 - rad + j
                    if 0 <= c < W:
                        reft[e, j] = ref[r, c]
        wt = np.empty((ER, EC), dtype=np.float32)
        mt = np.empty((ER, EC), dtype=np.float32)
        costs = np.empty((S, TILE_H, TILE_W), dtype=np.float32)
        oks = np.empty((S, TILE_H, TILE_W), dtype=np.uint8)
        cm = np.empty(EC, dtype=np.float32)
        f1 = np.empty(EC, dtype=np.float32)
        c1 = np.empty(EC, dtype=np.float64)
        c2 = np.empty(EC, dtype=np.float64)
        c3 = np.empty(EC, dtype=np.float64)
        rn = np.empty(TILE_W, dtype=np.float32)
        g1 = np.empty(TILE_W, dtype=np.float32)
        r1 = np.empty(TILE_W, dtype=np.float64)
        r2 = np.empty(TILE_W, dtype=np.float64)
        r3 = np.empty(TILE_W, dtype=np.float64)
        rsr = np.empty(TILE_W, dtype=np.float64)
        rvr = np.empty(TILE_W, dtype=np.float64)
        pf = np.empty(TILE_W, dtype=np.uint8)
        vs = np.empty((S, TILE_W), dtype=np.float32)
        acc = np.empty(TILE_W, dtype=np.float32)
        a64 = np.empty(TILE_W, dtype=np.float64)
        pl = np.empty((PLANE_CHUNK, TILE_H, TILE_W), dtype=np.float32)
        plc = np.empty((PLANE_CHUNK, TILE_H, TILE_W), dtype=np.uint8)
        xi = np.empty(EC, dtype=np.uint32)
        fxs = np.empty(EC, dtype=np.float32)
        fys = np.empty(EC, dtype=np.float32)
        okr = np.empty(EC, dtype=np.float32)
        ucol = np.empty(EC, dtype=np.float64)
        mis = np.empty(TILE_W, dtype=np.int32)
        nv = np.empty(TILE_W, dtype=np.int32)
        for k in range(ka, kb):
            for s in range(S):
                if shift[s, k]:
                    _warp_tile_shift(srcs[s], stride, sizes[s, 0], sizes[s, 1], homs[s, k], avec[k], r0, c0, H, W, rad,
                                     wt, mt)
                else:
                    _warp_tile(srcs[s], stride, sizes[s, 0], sizes[s, 1], homs[s, k], avec[k], r0, c0, H, W, rad, wt,
                               mt, xi, fxs, fys, okr, ucol)
                if code == COST_CENSUS:
                    _tile_census(reft, wt, mt, rad, th, tw, costs[s], oks[s], mis, nv)
                elif code == COST_AD_CENSUS:
                    _tile_ad_census(reft, wt, mt, rad, th, tw, costs[s], oks[s], mis, nv, lam_ad, lam_census, clut)
                else:
                    _tile_cost(reft, wt, mt, rad, code, r0, c0, th, tw, nfull, sr, vr, costs[s], oks[s], cm, f1,
                               c1, c2, c3, rn, g1, r1, r2, r3, rsr, rvr, pf)
            _tile_aggregate(costs, oks, th, tw, agg, kbest, min_views, maxcost, pl[k - ka], plc[k - ka], vs, acc, a64)
        _store_chunk(pl, plc, r0, c0, th, tw, ka, kb, vol, cnt)


@nb.njit(**PJIT)
def _merge_direction(vol, cnt, dvol, dcnt, avec, inv_labels, maxcost):
    """Fold the volume of a slanted plane family into the fronto-parallel labels, keeping the minimum.

    Plane ``j`` of the family has inverse depth ``avec[j] . (c, r, 1)`` at pixel ``(r, c)``; it lands on the
    label of nearest inverse depth in ``inv_labels`` (monotonic) if it lies within half a label step of the
    label range. Rows are independent (prange over rows).
    """
    H, W, D = vol.shape
    Dd = dvol.shape[2]
    dec = inv_labels[0] > inv_labels[D - 1]
    for r in nb.prange(H):
        for c in range(W):
            for j in range(Dd):
                x = dvol[r, c, j]
                if x >= maxcost:
                    continue
                iz = avec[j, 0] * c + avec[j, 1] * r + avec[j, 2]
                # binary search in the monotonic inverse depths
                lo = 0
                hi = D - 1
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    if (inv_labels[mid] > iz) == dec:
                        lo = mid
                    else:
                        hi = mid
                k = lo if abs(inv_labels[lo] - iz) <= abs(inv_labels[hi] - iz) else hi
                if k == 0 or k == D - 1:
                    step = 1.0
                    if D > 1:
                        step = abs(inv_labels[1] - inv_labels[0]) if k == 0 else abs(inv_labels[D - 1] - inv_labels[D - 2])
                    if abs(inv_labels[k] - iz) > 0.5 * step:
                        continue
                if x < vol[r, c, k]:
                    vol[r, c, k] = x
                    cnt[r, c, k] = dcnt[r, c, j]


def num_threads() -> int:
    """Number of numba threads (the number of plane groups run in parallel)."""
    return int(nb.get_num_threads())
