"""Numba kernels of the block-hashed TSDF volume (see :mod:`stereo.fusion.tsdf`).

Storage (all plain arrays, owned by :class:`stereo.fusion.tsdf.TSDFVolume`):

- hash table of block coordinates: ``keys`` int32 ``(cap, 3)``, ``vals`` int32 ``(cap,)`` (-1 = empty slot),
  ``cap`` a power of two, open addressing with linear probing (Niessner et al. 2013 use buckets; linear
  probing is the same idea with less bookkeeping);
- a pool of blocks of ``B^3`` voxels (B = 8): ``tsdf`` float32 ``(nb, B^3)``, ``weight`` float32 ``(nb, B^3)``,
  ``color`` uint8 ``(nb, B^3, 3)``, ``coords`` int32 ``(nb, 3)`` (block coordinates of each pool entry).

Voxel ``(i, j, k)`` (global integer index) sits at the world point ``(i, j, k) * voxel``; it belongs to block
``floor((i, j, k) / B)`` at local index ``((i % B) * B + j % B) * B + k % B``.

Camera parameters travel as one float64 array ``cam``: ``fx fy cx cy r11..r33 t1 t2 t3`` (world to camera,
``x_cam = R x + t``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from stereo._config import JIT, PJIT
from stereo._nbmath import depth_cross_normal

B = 8
B3 = B * B * B


@nb.njit(**JIT)
def _hash(bx, by, bz, mask):
    h = (np.int64(bx) * 73856093) ^ (np.int64(by) * 19349669) ^ (np.int64(bz) * 83492791)
    return h & mask


@nb.njit(**JIT)
def _lookup(keys, vals, bx, by, bz):
    mask = vals.shape[0] - 1
    h = _hash(bx, by, bz, mask)
    while True:
        v = vals[h]
        if v < 0:
            return -1
        if keys[h, 0] == bx and keys[h, 1] == by and keys[h, 2] == bz:
            return v
        h = (h + 1) & mask


@nb.njit(**JIT)
def _floordiv(i, b):
    q = i // b  # numba follows Python semantics (floor) for integers
    return q


@nb.njit(**JIT)
def alloc_frame(depth, cam, mu, voxel, max_depth, lo, hi, stride,
                keys, vals, coords, n_used, stamp, frame_id, touched, n_touched):
    """Insert the blocks within ``[d - mu, d + mu]`` of every valid depth sample and list those of this frame.

    ``n_used`` / ``n_touched`` are 1-element int64 arrays (in/out). Blocks outside the box ``lo..hi`` (world)
    are skipped. Returns 0 when done, 1 when the pool or the hash table is full (the caller grows them and
    calls again; the work already done is kept, so the call is idempotent).
    """
    h, w = depth.shape
    fx, fy, cx, cy = cam[0], cam[1], cam[2], cam[3]
    r = cam[4:13]
    t = cam[13:16]
    # camera centre C = -R^T t
    Cx = -(r[0] * t[0] + r[3] * t[1] + r[6] * t[2])
    Cy = -(r[1] * t[0] + r[4] * t[1] + r[7] * t[2])
    Cz = -(r[2] * t[0] + r[5] * t[1] + r[8] * t[2])
    cap = vals.shape[0]
    mask = cap - 1
    pool = coords.shape[0]
    bedge = voxel * B
    inv_b = 1.0 / bedge
    # the last block handled: consecutive samples (along a ray, and from one pixel to the next) mostly fall in
    # it, and handling a block twice changes nothing, so it is skipped without a hash look-up
    lbx = np.int32(0)
    lby = np.int32(0)
    lbz = np.int32(0)
    have_last = False
    for v in range(0, h, stride):
        for u in range(0, w, stride):
            d = depth[v, u]
            if not (d > 0.0) or d > max_depth:
                continue
            # ray direction with camera-frame z = 1, in world coordinates: R^T K^-1 [u v 1]
            xc = (u - cx) / fx
            yc = (v - cy) / fy
            dx = r[0] * xc + r[3] * yc + r[6]
            dy = r[1] * xc + r[4] * yc + r[7]
            dz = r[2] * xc + r[5] * yc + r[8]
            norm = math.sqrt(dx * dx + dy * dy + dz * dz)
            z0 = d - mu
            if z0 < 1e-6:
                z0 = 1e-6
            z1 = d + mu
            step = 0.25 * bedge / norm
            ns = int((z1 - z0) / step) + 1
            for s in range(ns + 1):
                z = z0 + (z1 - z0) * s / ns
                px = Cx + z * dx
                py = Cy + z * dy
                pz = Cz + z * dz
                if px < lo[0] or py < lo[1] or pz < lo[2] or px > hi[0] or py > hi[1] or pz > hi[2]:
                    continue
                bx = np.int32(math.floor(px * inv_b))
                by = np.int32(math.floor(py * inv_b))
                bz = np.int32(math.floor(pz * inv_b))
                if have_last and bx == lbx and by == lby and bz == lbz:
                    continue
                hh = _hash(bx, by, bz, mask)
                idx = -1
                while True:
                    vv = vals[hh]
                    if vv < 0:
                        break
                    if keys[hh, 0] == bx and keys[hh, 1] == by and keys[hh, 2] == bz:
                        idx = vv
                        break
                    hh = (hh + 1) & mask
                if idx < 0:
                    # new block: refuse when the pool is full or the table more than half full
                    if n_used[0] >= pool or 2 * (n_used[0] + 1) > cap:
                        return 1
                    idx = np.int32(n_used[0])
                    n_used[0] += 1
                    keys[hh, 0] = bx
                    keys[hh, 1] = by
                    keys[hh, 2] = bz
                    vals[hh] = idx
                    coords[idx, 0] = bx
                    coords[idx, 1] = by
                    coords[idx, 2] = bz
                if stamp[idx] != frame_id:
                    stamp[idx] = frame_id
                    touched[n_touched[0]] = idx
                    n_touched[0] += 1
                lbx = bx
                lby = by
                lbz = bz
                have_last = True
    return 0


@nb.njit(**JIT)
def rehash(coords, n_used, keys, vals):
    """Fill an empty table (``vals`` all -1) with the first ``n_used`` blocks of the pool."""
    mask = vals.shape[0] - 1
    for i in range(n_used):
        bx, by, bz = coords[i, 0], coords[i, 1], coords[i, 2]
        hh = _hash(bx, by, bz, mask)
        while vals[hh] >= 0:
            hh = (hh + 1) & mask
        keys[hh, 0] = bx
        keys[hh, 1] = by
        keys[hh, 2] = bz
        vals[hh] = i


@nb.njit(**JIT)
def _depth_at(depth, uf, vf, ui, vi, mu):
    """Depth at subpixel (uf, vf): bilinear when the four neighbours are valid and within mu of each
    other (one surface), else the nearest pixel's."""
    h, w = depth.shape
    u0 = int(math.floor(uf))
    v0 = int(math.floor(vf))
    if u0 >= 0 and v0 >= 0 and u0 + 1 < w and v0 + 1 < h:
        a = depth[v0, u0]
        b = depth[v0, u0 + 1]
        c = depth[v0 + 1, u0]
        e = depth[v0 + 1, u0 + 1]
        if a > 0.0 and b > 0.0 and c > 0.0 and e > 0.0:
            lo = min(min(a, b), min(c, e))
            hi = max(max(a, b), max(c, e))
            if hi - lo < mu:
                fu = uf - u0
                fv = vf - v0
                return (a * (1.0 - fu) + b * fu) * (1.0 - fv) + (c * (1.0 - fu) + e * fu) * fv
    return depth[vi, ui]


@nb.njit(**PJIT)
def integrate_blocks(depth, rgb, wmap, cam, mu, voxel, wmax, max_depth, touched, coords,
                     tsdf, weight, color, use_color, use_wmap):
    """Update every voxel of the listed blocks with the projective truncated signed distance of this frame.

    sdf = d(pixel) - z(voxel) (depth bilinear inside one surface, else nearest pixel), skipped when sdf < -mu (behind the surface, unobserved);
    tsdf_m = min(1, sdf / mu); running average s = (w s + w_m s_m) / (w + w_m), w = min(w + w_m, wmax)
    (Curless & Levoy 1996; Newcombe et al. 2011). Parallel over disjoint blocks: deterministic.
    """
    h, w = depth.shape
    fx, fy, cx, cy = cam[0], cam[1], cam[2], cam[3]
    r = cam[4:13]
    t = cam[13:16]
    inv_mu = 1.0 / mu
    for q in nb.prange(touched.shape[0]):
        bi = touched[q]
        ox = coords[bi, 0] * B
        oy = coords[bi, 1] * B
        oz = coords[bi, 2] * B
        for a in range(B):
            X = (ox + a) * voxel
            for b in range(B):
                Y = (oy + b) * voxel
                # partial products for the voxel row along z
                xc0 = r[0] * X + r[1] * Y + t[0]
                yc0 = r[3] * X + r[4] * Y + t[1]
                zc0 = r[6] * X + r[7] * Y + t[2]
                for c in range(B):
                    Z = (oz + c) * voxel
                    zc = zc0 + r[8] * Z
                    if zc <= 1e-9:
                        continue
                    xc = xc0 + r[2] * Z
                    yc = yc0 + r[5] * Z
                    uf = fx * xc / zc + cx
                    vf = fy * yc / zc + cy
                    ui = int(math.floor(uf + 0.5))
                    vi = int(math.floor(vf + 0.5))
                    if ui < 0 or vi < 0 or ui >= w or vi >= h:
                        continue
                    d = _depth_at(depth, uf, vf, ui, vi, mu)
                    if not (d > 0.0) or d > max_depth:
                        continue
                    sdf = d - zc
                    if sdf < -mu:
                        continue
                    s = sdf * inv_mu
                    if s > 1.0:
                        s = 1.0
                    wm = 1.0
                    if use_wmap:
                        wm = wmap[vi, ui]
                        if not (wm > 0.0):
                            continue
                    li = (a * B + b) * B + c
                    w0 = weight[bi, li]
                    wn = w0 + wm
                    tsdf[bi, li] = np.float32((w0 * tsdf[bi, li] + wm * s) / wn)
                    if use_color:
                        for ch in range(3):
                            cv = (w0 * color[bi, li, ch] + wm * rgb[vi, ui, ch]) / wn
                            if cv < 0.0:
                                cv = 0.0
                            if cv > 255.0:
                                cv = 255.0
                            color[bi, li, ch] = np.uint8(cv + 0.5)
                    if wn > wmax:
                        wn = wmax
                    weight[bi, li] = np.float32(wn)


@nb.njit(**JIT)
def _voxel_index(keys, vals, i, j, k):
    """(pool index, local index) of global voxel (i, j, k); pool index -1 when its block is absent."""
    bx = i // B
    by = j // B
    bz = k // B
    bi = _lookup(keys, vals, bx, by, bz)
    li = ((i - bx * B) * B + (j - by * B)) * B + (k - bz * B)
    return bi, li


@nb.njit(**JIT)
def _trilinear(keys, vals, tsdf, weight, px, py, pz, inv_voxel, min_weight):
    """Trilinear TSDF at a world point; returns (value, ok) with ok False if a corner is unobserved."""
    gx = px * inv_voxel
    gy = py * inv_voxel
    gz = pz * inv_voxel
    i0 = int(math.floor(gx))
    j0 = int(math.floor(gy))
    k0 = int(math.floor(gz))
    fx = gx - i0
    fy = gy - j0
    fz = gz - k0
    bx = i0 // B
    by = j0 // B
    bz = k0 // B
    a0 = i0 - bx * B
    b0 = j0 - by * B
    c0 = k0 - bz * B
    if a0 < B - 1 and b0 < B - 1 and c0 < B - 1:
        # all eight corners in one block: one hash look-up (most samples of a ray cast)
        bi = _lookup(keys, vals, bx, by, bz)
        if bi < 0:
            return 0.0, False
        l0 = (a0 * B + b0) * B + c0
        if (weight[bi, l0] <= min_weight or weight[bi, l0 + 1] <= min_weight
                or weight[bi, l0 + B] <= min_weight or weight[bi, l0 + B + 1] <= min_weight
                or weight[bi, l0 + B * B] <= min_weight or weight[bi, l0 + B * B + 1] <= min_weight
                or weight[bi, l0 + B * B + B] <= min_weight or weight[bi, l0 + B * B + B + 1] <= min_weight):
            return 0.0, False
        c00 = tsdf[bi, l0] * (1.0 - fz) + tsdf[bi, l0 + 1] * fz
        c01 = tsdf[bi, l0 + B] * (1.0 - fz) + tsdf[bi, l0 + B + 1] * fz
        c10 = tsdf[bi, l0 + B * B] * (1.0 - fz) + tsdf[bi, l0 + B * B + 1] * fz
        c11 = tsdf[bi, l0 + B * B + B] * (1.0 - fz) + tsdf[bi, l0 + B * B + B + 1] * fz
        return (c00 * (1.0 - fy) + c01 * fy) * (1.0 - fx) + (c10 * (1.0 - fy) + c11 * fy) * fx, True
    acc = 0.0
    for di in range(2):
        wx = fx if di == 1 else 1.0 - fx
        for dj in range(2):
            wy = fy if dj == 1 else 1.0 - fy
            for dk in range(2):
                wz = fz if dk == 1 else 1.0 - fz
                bi, li = _voxel_index(keys, vals, i0 + di, j0 + dj, k0 + dk)
                if bi < 0:
                    return 0.0, False
                if weight[bi, li] <= min_weight:
                    return 0.0, False
                acc += wx * wy * wz * tsdf[bi, li]
    return acc, True


@nb.njit(**JIT)
def _normal_at(keys, vals, tsdf, weight, px, py, pz, voxel, inv_voxel, min_weight, r, nout, v, u):
    """Unit TSDF gradient at a world point, rotated by ``r`` (world to camera) into ``nout[v, u]``."""
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    for ax in range(3):
        ex = voxel if ax == 0 else 0.0
        ey = voxel if ax == 1 else 0.0
        ez = voxel if ax == 2 else 0.0
        fp, okp = _trilinear(keys, vals, tsdf, weight, px + ex, py + ey, pz + ez, inv_voxel, min_weight)
        fm, okm = _trilinear(keys, vals, tsdf, weight, px - ex, py - ey, pz - ez, inv_voxel, min_weight)
        if not (okp and okm):
            return
        if ax == 0:
            g0 = fp - fm
        elif ax == 1:
            g1 = fp - fm
        else:
            g2 = fp - fm
    nn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    if not (nn > 0.0):
        return
    g0 /= nn
    g1 /= nn
    g2 /= nn
    nout[v, u, 0] = r[0] * g0 + r[1] * g1 + r[2] * g2
    nout[v, u, 1] = r[3] * g0 + r[4] * g1 + r[5] * g2
    nout[v, u, 2] = r[6] * g0 + r[7] * g1 + r[8] * g2


@nb.njit(**JIT)
def ray_ranges(coords, n_used, cam, bedge, tile, zmin, zmax):
    """Camera-z range of the allocated blocks seen through each ``tile x tile`` pixel tile (Open3D's ray
    casting does the same with a block range map): every block's eight corners are projected, and the
    tiles of their bounding box take the min / max of their depths. A tile no block covers keeps
    ``zmin = inf`` (its rays hit nothing). Serial over blocks (min/max, any order gives the same result)."""
    th, tw = zmin.shape
    fx, fy, cx, cy = cam[0], cam[1], cam[2], cam[3]
    r = cam[4:13]
    t = cam[13:16]
    zmin[:] = np.inf
    zmax[:] = -np.inf
    for q in range(n_used):
        x0 = coords[q, 0] * bedge
        y0 = coords[q, 1] * bedge
        z0 = coords[q, 2] * bedge
        umin = 1e30
        umax = -1e30
        vmin = 1e30
        vmax = -1e30
        dmin = 1e30
        dmax = -1e30
        behind = False
        for k in range(8):
            X = x0 + bedge * (k & 1)
            Y = y0 + bedge * ((k >> 1) & 1)
            Z = z0 + bedge * ((k >> 2) & 1)
            xc = r[0] * X + r[1] * Y + r[2] * Z + t[0]
            yc = r[3] * X + r[4] * Y + r[5] * Z + t[1]
            zc = r[6] * X + r[7] * Y + r[8] * Z + t[2]
            dmin = min(dmin, zc)
            dmax = max(dmax, zc)
            if zc <= 1e-6:
                behind = True
                continue
            u = fx * xc / zc + cx
            v = fy * yc / zc + cy
            umin = min(umin, u)
            umax = max(umax, u)
            vmin = min(vmin, v)
            vmax = max(vmax, v)
        if dmax <= 1e-6:
            continue
        if behind:
            # the block straddles the camera plane: it may cover any pixel
            ta0, ta1, tb0, tb1 = 0, tw - 1, 0, th - 1
            dmin = 0.0
        else:
            ta0 = int(math.floor((umin + 0.5) / tile))
            ta1 = int(math.floor((umax + 0.5) / tile))
            tb0 = int(math.floor((vmin + 0.5) / tile))
            tb1 = int(math.floor((vmax + 0.5) / tile))
            if ta1 < 0 or tb1 < 0 or ta0 >= tw or tb0 >= th:
                continue
            ta0 = max(ta0, 0)
            tb0 = max(tb0, 0)
            ta1 = min(ta1, tw - 1)
            tb1 = min(tb1, th - 1)
        for b in range(tb0, tb1 + 1):
            for a in range(ta0, ta1 + 1):
                if dmin < zmin[b, a]:
                    zmin[b, a] = dmin
                if dmax > zmax[b, a]:
                    zmax[b, a] = dmax


@nb.njit(**PJIT)
def raycast(cam, height, width, keys, vals, tsdf, weight, voxel, mu, step_frac, near, far,
            lo, hi, min_weight, zmin, zmax, tile, out, nout, want_normals):
    """Depth (camera z) of the first + to - zero crossing of the TSDF along each pixel's ray; NaN if none.

    Rays march from ``near`` to ``far`` (clipped to the box ``lo..hi`` of allocated blocks and to the depth
    range ``zmin..zmax`` of the blocks seen through their ``tile x tile`` pixel tile, see ``ray_ranges``) in steps of
    ``step_frac * mu`` (world distance), jump over absent blocks to their exit, sample the TSDF by trilinear
    interpolation, and refine a crossing by two secant (regula falsi) steps. Parallel over rows.

    With ``want_normals``, ``nout`` ``(height, width, 3)`` receives the unit TSDF gradient at the hit (central
    differences of the trilinear field, one voxel apart), rotated into the camera frame: the surface normal
    toward free space (KinectFusion's surface prediction); NaN where there is no hit or a sample is unobserved.
    """
    fx, fy, cx, cy = cam[0], cam[1], cam[2], cam[3]
    r = cam[4:13]
    t = cam[13:16]
    Cx = -(r[0] * t[0] + r[3] * t[1] + r[6] * t[2])
    Cy = -(r[1] * t[0] + r[4] * t[1] + r[7] * t[2])
    Cz = -(r[2] * t[0] + r[5] * t[1] + r[8] * t[2])
    inv_voxel = 1.0 / voxel
    bedge = voxel * B
    for v in nb.prange(height):
        for u in range(width):
            out[v, u] = np.nan
            if want_normals:
                nout[v, u, 0] = np.nan
                nout[v, u, 1] = np.nan
                nout[v, u, 2] = np.nan
            xc = (u - cx) / fx
            yc = (v - cy) / fy
            dx = r[0] * xc + r[3] * yc + r[6]
            dy = r[1] * xc + r[4] * yc + r[7]
            dz = r[2] * xc + r[5] * yc + r[8]
            norm = math.sqrt(dx * dx + dy * dy + dz * dz)
            # clip [near, far] to the slab box lo..hi
            t0 = near
            t1 = far
            ok = True
            for ax in range(3):
                o = Cx if ax == 0 else (Cy if ax == 1 else Cz)
                dd = dx if ax == 0 else (dy if ax == 1 else dz)
                if abs(dd) < 1e-12:
                    if o < lo[ax] or o > hi[ax]:
                        ok = False
                    continue
                ta = (lo[ax] - o) / dd
                tb = (hi[ax] - o) / dd
                if ta > tb:
                    ta, tb = tb, ta
                if ta > t0:
                    t0 = ta
                if tb < t1:
                    t1 = tb
            zlo = zmin[v // tile, u // tile]
            zhi = zmax[v // tile, u // tile]
            if zlo > t0:
                t0 = zlo
            if zhi < t1:
                t1 = zhi
            if not ok or t0 >= t1:
                continue
            step = step_frac * mu / norm
            tt = t0
            have_prev = False
            fprev = 0.0
            tprev = 0.0
            while tt <= t1:
                px = Cx + tt * dx
                py = Cy + tt * dy
                pz = Cz + tt * dz
                bx = int(math.floor(px / bedge))
                by = int(math.floor(py / bedge))
                bz = int(math.floor(pz / bedge))
                if _lookup(keys, vals, bx, by, bz) < 0:
                    # jump to the exit of this empty block (plus a hair)
                    te = 1e30
                    for ax in range(3):
                        p = px if ax == 0 else (py if ax == 1 else pz)
                        dd = dx if ax == 0 else (dy if ax == 1 else dz)
                        bc = bx if ax == 0 else (by if ax == 1 else bz)
                        if dd > 1e-12:
                            te = min(te, ((bc + 1) * bedge - p) / dd)
                        elif dd < -1e-12:
                            te = min(te, (bc * bedge - p) / dd)
                    have_prev = False
                    tt += max(te, 0.0) + 1e-4 * step
                    continue
                f, good = _trilinear(keys, vals, tsdf, weight, px, py, pz, inv_voxel, min_weight)
                if not good:
                    have_prev = False
                    tt += step
                    continue
                if not have_prev and f <= 0.0:
                    # entered the observed band already behind a surface (after an empty block or an
                    # unobserved corner): look back by fractions of a step for the positive side
                    for back in (0.25, 0.5, 0.75, 1.0):
                        tb_ = tt - back * step
                        fb_, gb_ = _trilinear(keys, vals, tsdf, weight, Cx + tb_ * dx, Cy + tb_ * dy,
                                              Cz + tb_ * dz, inv_voxel, min_weight)
                        if gb_ and fb_ > 0.0:
                            have_prev = True
                            fprev = fb_
                            tprev = tb_
                            break
                if have_prev and fprev > 0.0 and f <= 0.0:
                    # regula falsi on [tprev, tt]
                    ta, fa, tb, fb = tprev, fprev, tt, f
                    ts = tb
                    for _ in range(2):
                        ts = ta + (tb - ta) * fa / (fa - fb)
                        fs, g2 = _trilinear(keys, vals, tsdf, weight, Cx + ts * dx, Cy + ts * dy, Cz + ts * dz,
                                            inv_voxel, min_weight)
                        if not g2:
                            break
                        if fs > 0.0:
                            ta, fa = ts, fs
                        else:
                            tb, fb = ts, fs
                    out[v, u] = ts
                    if want_normals:
                        _normal_at(keys, vals, tsdf, weight, Cx + ts * dx, Cy + ts * dy, Cz + ts * dz, voxel,
                                   inv_voxel, min_weight, r, nout, v, u)
                    break
                if have_prev and fprev < 0.0 and f >= 0.0:
                    break  # back side of a surface seen from behind: no visible surface here
                have_prev = True
                fprev = f
                tprev = tt
                tt += step


@nb.njit(**PJIT)
def sample_points(keys, vals, tsdf, weight, color, pts, inv_voxel, out_t, out_ok, out_c):
    """Trilinear TSDF and colour at world points ``pts`` (N, 3); ``out_ok`` False where a corner is unobserved
    (the colour is then the weighted mean of the observed corners, or 0)."""
    for n in nb.prange(pts.shape[0]):
        gx = pts[n, 0] * inv_voxel
        gy = pts[n, 1] * inv_voxel
        gz = pts[n, 2] * inv_voxel
        i0 = int(math.floor(gx))
        j0 = int(math.floor(gy))
        k0 = int(math.floor(gz))
        fx = gx - i0
        fy = gy - j0
        fz = gz - k0
        acc = 0.0
        c0 = 0.0
        c1 = 0.0
        c2 = 0.0
        wsum = 0.0
        ok = True
        for di in range(2):
            wx = fx if di == 1 else 1.0 - fx
            for dj in range(2):
                wy = fy if dj == 1 else 1.0 - fy
                for dk in range(2):
                    wz = fz if dk == 1 else 1.0 - fz
                    bi, li = _voxel_index(keys, vals, i0 + di, j0 + dj, k0 + dk)
                    if bi < 0 or weight[bi, li] <= 0.0:
                        ok = False
                        continue
                    ww = wx * wy * wz
                    acc += ww * tsdf[bi, li]
                    c0 += ww * color[bi, li, 0]
                    c1 += ww * color[bi, li, 1]
                    c2 += ww * color[bi, li, 2]
                    wsum += ww
        out_ok[n] = ok
        out_t[n] = acc if ok else np.nan
        if wsum > 0.0:
            out_c[n, 0] = np.uint8(min(255.0, c0 / wsum + 0.5))
            out_c[n, 1] = np.uint8(min(255.0, c1 / wsum + 0.5))
            out_c[n, 2] = np.uint8(min(255.0, c2 / wsum + 0.5))
        else:
            out_c[n, 0] = 0
            out_c[n, 1] = 0
            out_c[n, 2] = 0


@nb.njit(**JIT)
def angle_weights(d, fx, fy, cx, cy, out, r0, r1):
    """``out = clip(cos, 0.05, 1)`` where the depth ``d`` is finite (0 elsewhere), with ``cos`` the cosine
    between the viewing ray and the normal from central differences of the back-projected points (0 where
    the normal is undefined: image border, a missing neighbour); rows ``r0 <= r < r1``."""
    H, W = d.shape
    for r in range(r0, r1):
        for c in range(W):
            z = d[r, c]
            if not np.isfinite(z):
                out[r, c] = 0.0
                continue
            cosv = 0.0
            if 0 < r < H - 1 and 0 < c < W - 1:
                zl = d[r, c - 1]
                zr = d[r, c + 1]
                zu = d[r - 1, c]
                zd = d[r + 1, c]
                n0, n1, n2 = depth_cross_normal(zl, zr, zu, zd, r, c, fx, fy, cx, cy)
                nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
                x0 = (c - cx) / fx * z
                x1 = (r - cy) / fy * z
                xn = max(np.sqrt(x0 * x0 + x1 * x1 + z * z), 1e-12)
                if np.isfinite(nn) and nn > 0:
                    cosv = abs(n0 * x0 + n1 * x1 + n2 * z) / xn / max(nn, 1e-20)
                    if not np.isfinite(cosv):
                        cosv = 0.0
            out[r, c] = min(max(cosv, 0.05), 1.0)
