"""Numba kernels of the surfel map (see :mod:`stereo.fusion.surfels`).

Surfels are rows of plain arrays owned by :class:`stereo.fusion.surfels.SurfelMap`: ``pos``, ``nrm`` float32
``(cap, 3)`` (world), ``rad``, ``conf`` float32 ``(cap,)``, ``col`` float32 ``(cap, 3)``, ``seen``, ``born``
int32 ``(cap,)`` (frame numbers). Camera parameters travel as ``fx fy cx cy r11..r33 t1 t2 t3`` (world to
camera). All kernels are serial: z-buffers and merges depend on the order of writes, and a serial loop
keeps results identical run to run.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from stereo._config import JIT


@nb.njit(**JIT)
def _to_camera(r, t, X, Y, Z):
    """World point to camera coordinates, ``R X + t``."""
    return (r[0] * X + r[1] * Y + r[2] * Z + t[0], r[3] * X + r[4] * Y + r[5] * Z + t[1],
            r[6] * X + r[7] * Y + r[8] * Z + t[2])


@nb.njit(**JIT)
def index_map(pos, n, cam, idx, zbuf):
    """Per pixel, the surfel whose centre projects nearest to the camera into that pixel (-1 if none)."""
    h, w = idx.shape
    fx, fy, cx, cy = cam[0], cam[1], cam[2], cam[3]
    r = cam[4:13]
    t = cam[13:16]
    idx[:, :] = -1
    zbuf[:, :] = np.inf
    for s in range(n):
        xc, yc, zc = _to_camera(r, t, pos[s, 0], pos[s, 1], pos[s, 2])
        if zc <= 1e-6:
            continue
        u = int(math.floor(fx * xc / zc + cx + 0.5))
        v = int(math.floor(fy * yc / zc + cy + 0.5))
        if u < 0 or v < 0 or u >= w or v >= h:
            continue
        if zc < zbuf[v, u]:
            zbuf[v, u] = zc
            idx[v, u] = s


@nb.njit(**JIT)
def _measurement(vmap, nmap, v, u, r, t, fx, cx, cy, hd2):
    """World point and normal of pixel (v, u), its radius (the pixel's diagonal footprint at the viewing
    angle, ``sqrt 2 z / (f cos)`` with cos clamped at 0.5, the radius of Whelan et al.'s ElasticFusion: each
    disc reaches its neighbours' centres, so splats from other viewpoints leave no holes) and its weight alpha
    (Gaussian in the distance from the image centre, sigma 0.6 of the half diagonal ``sqrt(hd2)``)."""
    z = vmap[v, u, 2]
    x0 = vmap[v, u, 0] - t[0]
    x1 = vmap[v, u, 1] - t[1]
    x2 = z - t[2]
    px = r[0] * x0 + r[3] * x1 + r[6] * x2
    py = r[1] * x0 + r[4] * x1 + r[7] * x2
    pz = r[2] * x0 + r[5] * x1 + r[8] * x2
    m0, m1, m2 = nmap[v, u, 0], nmap[v, u, 1], nmap[v, u, 2]
    nx = r[0] * m0 + r[3] * m1 + r[6] * m2
    ny = r[1] * m0 + r[4] * m1 + r[7] * m2
    nz = r[2] * m0 + r[5] * m1 + r[8] * m2
    vn = math.sqrt(vmap[v, u, 0] ** 2 + vmap[v, u, 1] ** 2 + z * z)
    cosv = abs(m0 * vmap[v, u, 0] + m1 * vmap[v, u, 1] + m2 * z) / vn
    if cosv < 0.5:
        cosv = 0.5
    rm = 1.41421356 * z / (fx * cosv)
    du = u - cx
    dv = v - cy
    alpha = math.exp(-((du * du + dv * dv) / hd2) / (2.0 * 0.36))
    return px, py, pz, nx, ny, nz, rm, alpha


@nb.njit(**JIT)
def fuse_frame(vmap, nmap, rgb, use_color, cam, frame, max_rel, cos_min, c_stable,
               idx, pos, nrm, rad, conf, col, seen, born, n, remove, new_flag):
    """Merge one frame's measurements into the surfels (Keller et al. 2013) and list the new ones.

    ``vmap``/``nmap``: camera-frame vertices and normals ``(H, W, 3)`` (NaN = invalid). For each valid pixel
    the surfels of the index map in its 3x3 neighbourhood are candidates when the measured point lies within
    ``max_rel * z`` of the surfel's plane and inside its disc (grown by the measurement's radius) and the
    normals agree (``cos_min``); the candidate nearest to the measured point (across the normal; the more
    confident one on a tie) takes the measurement (confidence-weighted
    average of position, normal, colour; confidence += alpha; the radius may only shrink). A candidate already
    updated by this frame only marks the pixel as covered. A pixel with no candidate becomes a new surfel
    (``new_flag[v, u] = 1``); an unstable surfel (confidence < ``c_stable``) that sits in front of such a
    measurement (free space seen through it) is marked in ``remove``.

    alpha = exp(-gamma^2 / (2 * 0.6^2)), gamma the pixel's distance from the image centre over the half
    diagonal (measurements near the border are less certain, Keller et al.).
    """
    h, w = idx.shape
    fx, fy, cx, cy = cam[0], cam[1], cam[2], cam[3]
    r = cam[4:13]
    t = cam[13:16]
    hd2 = (0.25 * (w * w + h * h))
    for v in range(h):
        for u in range(w):
            new_flag[v, u] = 0
            z = vmap[v, u, 2]
            if not (z > 0.0) or not (nmap[v, u, 2] == nmap[v, u, 2]):
                continue
            px, py, pz, nx, ny, nz, rm, alpha = _measurement(vmap, nmap, v, u, r, t, fx, cx, cy, hd2)
            tol = max_rel * z
            best = -1
            best_c = -1.0
            best_d = np.inf
            covered = False
            for b in range(max(v - 1, 0), min(v + 2, h)):
                for a in range(max(u - 1, 0), min(u + 2, w)):
                    s = idx[b, a]
                    if s < 0:
                        continue
                    ex = px - pos[s, 0]
                    ey = py - pos[s, 1]
                    ez = pz - pos[s, 2]
                    dn = ex * nrm[s, 0] + ey * nrm[s, 1] + ez * nrm[s, 2]
                    if abs(dn) > tol:
                        continue
                    lat2 = ex * ex + ey * ey + ez * ez - dn * dn
                    rr = rad[s] + rm
                    if lat2 > rr * rr:
                        continue
                    if nx * nrm[s, 0] + ny * nrm[s, 1] + nz * nrm[s, 2] < cos_min:
                        continue
                    if seen[s] == frame:
                        covered = True
                        continue
                    if lat2 < best_d or (lat2 == best_d and conf[s] > best_c):
                        best_d = lat2
                        best_c = conf[s]
                        best = s
            if best >= 0:
                s = best
                c0 = conf[s]
                cn = c0 + alpha
                pos[s, 0] = (c0 * pos[s, 0] + alpha * px) / cn
                pos[s, 1] = (c0 * pos[s, 1] + alpha * py) / cn
                pos[s, 2] = (c0 * pos[s, 2] + alpha * pz) / cn
                q0 = c0 * nrm[s, 0] + alpha * nx
                q1 = c0 * nrm[s, 1] + alpha * ny
                q2 = c0 * nrm[s, 2] + alpha * nz
                qq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
                if qq > 1e-12:
                    nrm[s, 0] = q0 / qq
                    nrm[s, 1] = q1 / qq
                    nrm[s, 2] = q2 / qq
                if use_color:
                    for ch in range(3):
                        col[s, ch] = (c0 * col[s, ch] + alpha * rgb[v, u, ch]) / cn
                rn = (c0 * rad[s] + alpha * rm) / cn
                if rn < rad[s]:
                    rad[s] = rn
                conf[s] = cn
                seen[s] = frame
                continue
            if covered:
                continue
            s = idx[v, u]
            if s >= 0 and conf[s] < c_stable:
                # an unstable surfel in front of this measurement: free space was seen through it
                zs = (r[6] * pos[s, 0] + r[7] * pos[s, 1] + r[8] * pos[s, 2] + t[2])
                if zs < z - tol:
                    remove[s] = 1
            new_flag[v, u] = 1


@nb.njit(**JIT)
def add_surfels(vmap, nmap, rgb, use_color, cam, frame, new_flag, pos, nrm, rad, conf, col, seen, born, n0):
    """Append a surfel for every pixel with ``new_flag`` (row-major order) from index ``n0``; returns the new
    count (the arrays have room: the caller grew them)."""
    h, w = new_flag.shape
    fx, cx, cy = cam[0], cam[2], cam[3]
    r = cam[4:13]
    t = cam[13:16]
    hd2 = (0.25 * (w * w + h * h))
    s = n0
    for v in range(h):
        for u in range(w):
            if new_flag[v, u] == 0:
                continue
            px, py, pz, nx, ny, nz, rm, alpha = _measurement(vmap, nmap, v, u, r, t, fx, cx, cy, hd2)
            pos[s, 0] = px
            pos[s, 1] = py
            pos[s, 2] = pz
            nrm[s, 0] = nx
            nrm[s, 1] = ny
            nrm[s, 2] = nz
            rad[s] = rm
            conf[s] = alpha
            for ch in range(3):
                col[s, ch] = rgb[v, u, ch] if use_color else 0.0
            seen[s] = frame
            born[s] = frame
            s += 1
    return s


@nb.njit(**JIT)
def _disc(pos, nrm, rad, s, r, t, fx, fy, cx, cy, w, h):
    """Camera-frame centre, normal facing the camera and its plane offset, and the pixel box of surfel ``s``'s
    disc (``u0 > u1`` when it is behind the camera or off the image)."""
    xc, yc, zc = _to_camera(r, t, pos[s, 0], pos[s, 1], pos[s, 2])
    if zc <= 1e-6:
        return xc, yc, zc, 0.0, 0.0, 0.0, 0.0, 1, 0, 1, 0
    n0 = r[0] * nrm[s, 0] + r[1] * nrm[s, 1] + r[2] * nrm[s, 2]
    n1 = r[3] * nrm[s, 0] + r[4] * nrm[s, 1] + r[5] * nrm[s, 2]
    n2 = r[6] * nrm[s, 0] + r[7] * nrm[s, 1] + r[8] * nrm[s, 2]
    npd = n0 * xc + n1 * yc + n2 * zc
    if npd > 0.0:
        n0, n1, n2, npd = -n0, -n1, -n2, -npd  # face the camera
    uc = fx * xc / zc + cx
    vc = fy * yc / zc + cy
    rho = fx * rad[s] / zc + 0.5
    u0 = max(int(math.floor(uc - rho)), 0)
    u1 = min(int(math.ceil(uc + rho)), w - 1)
    v0 = max(int(math.floor(vc - rho)), 0)
    v1 = min(int(math.ceil(vc + rho)), h - 1)
    return xc, yc, zc, n0, n1, n2, npd, u0, u1, v0, v1


@nb.njit(**JIT)
def _ray_disc(a, b, fx, fy, cx, cy, xc, yc, zc, n0, n1, n2, npd, r2):
    """Camera z where the ray of pixel (b, a) meets the disc (centre ``xc yc zc``, normal ``n``, squared
    radius ``r2``), or -1 if it misses."""
    dx = (a - cx) / fx
    dy = (b - cy) / fy
    den = n0 * dx + n1 * dy + n2
    if abs(den) < 1e-6:
        return -1.0
    zz = npd / den
    if zz <= 1e-6:
        return -1.0
    ex = zz * dx - xc
    ey = zz * dy - yc
    ez = zz - zc
    if ex * ex + ey * ey + ez * ez > r2:
        return -1.0
    return zz


@nb.njit(**JIT)
def splat(pos, nrm, rad, conf, born, n, cam, min_conf, born_after, tol_rel, depth, normals):
    """Render the surfels as oriented discs (Zwicker, Pfister, van Baar & Gross, "Surface splatting",
    SIGGRAPH 2001, with a depth test and flat weights): every surfel with ``conf >= min_conf`` or
    ``born > born_after`` covers the pixels whose ray meets its disc.

    A first pass keeps the nearest intersection per pixel. With ``tol_rel > 0`` a second pass blends: every
    disc meeting the pixel's ray within ``tol_rel * z`` behind the nearest one adds its depth and normal
    weighted by its confidence, so that overlapping discs of one noisy surface give their weighted mean
    instead of the nearest of them. ``depth`` (camera z) and ``normals`` (camera frame, toward the camera)
    must be NaN-filled on entry."""
    h, w = depth.shape
    fx, fy, cx, cy = cam[0], cam[1], cam[2], cam[3]
    r = cam[4:13]
    t = cam[13:16]
    for s in range(n):
        if conf[s] < min_conf and born[s] <= born_after:
            continue
        xc, yc, zc, n0, n1, n2, npd, u0, u1, v0, v1 = _disc(pos, nrm, rad, s, r, t, fx, fy, cx, cy, w, h)
        r2 = rad[s] * rad[s]
        for b in range(v0, v1 + 1):
            for a in range(u0, u1 + 1):
                zz = _ray_disc(a, b, fx, fy, cx, cy, xc, yc, zc, n0, n1, n2, npd, r2)
                if zz < 0.0:
                    continue
                cur = depth[b, a]
                if cur == cur and cur <= zz:
                    continue
                depth[b, a] = zz
                normals[b, a, 0] = n0
                normals[b, a, 1] = n1
                normals[b, a, 2] = n2
    if tol_rel <= 0.0:
        return
    acc = np.zeros((h, w, 5), np.float64)  # weight, weighted z, weighted normal
    for s in range(n):
        if conf[s] < min_conf and born[s] <= born_after:
            continue
        xc, yc, zc, n0, n1, n2, npd, u0, u1, v0, v1 = _disc(pos, nrm, rad, s, r, t, fx, fy, cx, cy, w, h)
        r2 = rad[s] * rad[s]
        c = max(conf[s], 1e-6)
        for b in range(v0, v1 + 1):
            for a in range(u0, u1 + 1):
                zz = _ray_disc(a, b, fx, fy, cx, cy, xc, yc, zc, n0, n1, n2, npd, r2)
                if zz < 0.0 or zz > depth[b, a] * (1.0 + tol_rel):
                    continue
                acc[b, a, 0] += c
                acc[b, a, 1] += c * zz
                acc[b, a, 2] += c * n0
                acc[b, a, 3] += c * n1
                acc[b, a, 4] += c * n2
    for b in range(h):
        for a in range(w):
            ws = acc[b, a, 0]
            if ws <= 0.0:
                continue
            depth[b, a] = acc[b, a, 1] / ws
            q = math.sqrt(acc[b, a, 2] ** 2 + acc[b, a, 3] ** 2 + acc[b, a, 4] ** 2)
            if q > 1e-12:
                normals[b, a, 0] = acc[b, a, 2] / q
                normals[b, a, 1] = acc[b, a, 3] / q
                normals[b, a, 2] = acc[b, a, 4] / q
