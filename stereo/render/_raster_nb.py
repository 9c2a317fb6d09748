"""numba kernels of :mod:`stereo.render`: triangle rasterisation and point splatting with a z-buffer.

Both kernels are serial: primitives are drawn in their input order, and a pixel takes a primitive only
when its depth is strictly smaller than the stored one, so ties keep the first primitive. (Row bands in
``prange`` were measured too: twice the first compile time, 17.9 + 10.5 s against 9.5 + 3.6 s on a busy
2-core machine, for 0.27 against 0.39 s on a 1.9 MP picture of a 56k-face mesh and no gain for points.)

Camera-frame vertices ``(x, y, z)`` project to pixel ``u = fx x / z + s y / z + cx``, ``v = fy y / z + cy``
(the centre of the top-left pixel at (0, 0)). Triangles are two-sided. Depth and colour are interpolated
perspective-correctly (barycentric weights over ``1 / z``). Triangles reach the kernel in front of the
near plane: :mod:`stereo.render.raster` clips the others first.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .._config import JIT


@nb.njit(**JIT)
def _fill_triangle(u0, v0, z0, c0r, c0g, c0b, u1, v1, z1, c1r, c1g, c1b, u2, v2, z2, c2r, c2g, c2b,
                   r_lo, r_hi, depth, image):
    """Draw one projected triangle into rows ``r_lo .. r_hi - 1`` (z-buffered, two-sided)."""
    w = depth.shape[1]
    area = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0)
    if area == 0.0 or area != area:
        return
    umin = min(u0, min(u1, u2))
    umax = max(u0, max(u1, u2))
    vmin = min(v0, min(v1, v2))
    vmax = max(v0, max(v1, v2))
    c_lo = max(int(np.ceil(umin)), 0)
    c_hi = min(int(np.floor(umax)), w - 1)
    rr_lo = max(int(np.ceil(vmin)), r_lo)
    rr_hi = min(int(np.floor(vmax)), r_hi - 1)
    if c_lo > c_hi or rr_lo > rr_hi:
        return
    inv_area = 1.0 / area
    # a pixel centre on a shared edge may fall a rounding error outside both triangles: accept that much
    eps = -1e-9
    iz0 = 1.0 / z0
    iz1 = 1.0 / z1
    iz2 = 1.0 / z2
    for r in range(rr_lo, rr_hi + 1):
        y = float(r)
        for c in range(c_lo, c_hi + 1):
            x = float(c)
            w0 = ((u2 - u1) * (y - v1) - (v2 - v1) * (x - u1)) * inv_area
            w1 = ((u0 - u2) * (y - v2) - (v0 - v2) * (x - u2)) * inv_area
            w2 = 1.0 - w0 - w1
            if w0 < eps or w1 < eps or w2 < eps:
                continue
            iz = w0 * iz0 + w1 * iz1 + w2 * iz2
            if iz <= 0.0:
                continue
            z = 1.0 / iz
            if z < depth[r, c]:
                depth[r, c] = z
                a0 = w0 * iz0 * z
                a1 = w1 * iz1 * z
                a2 = w2 * iz2 * z
                image[r, c, 0] = a0 * c0r + a1 * c1r + a2 * c2r
                image[r, c, 1] = a0 * c0g + a1 * c1g + a2 * c2g
                image[r, c, 2] = a0 * c0b + a1 * c1b + a2 * c2b


@nb.njit(**JIT)
def raster_mesh(uv, z, rgb, faces, depth, image):
    """Z-buffered triangles, every vertex in front of the near plane (the wrapper clips).

    ``uv`` (N, 2) float64 pixel positions, ``z`` (N,) float64 camera-frame depths (> 0), ``rgb`` (N, 3)
    float64 vertex colours, ``faces`` (F, 3) int32; ``depth`` (H, W) float64 filled with +inf and ``image``
    (H, W, 3) float32 are updated in place.
    """
    h = depth.shape[0]
    for f in range(faces.shape[0]):
        i0 = faces[f, 0]
        i1 = faces[f, 1]
        i2 = faces[f, 2]
        _fill_triangle(uv[i0, 0], uv[i0, 1], z[i0], rgb[i0, 0], rgb[i0, 1], rgb[i0, 2],
                       uv[i1, 0], uv[i1, 1], z[i1], rgb[i1, 0], rgb[i1, 1], rgb[i1, 2],
                       uv[i2, 0], uv[i2, 1], z[i2], rgb[i2, 0], rgb[i2, 1], rgb[i2, 2],
                       0, h, depth, image)


@nb.njit(**JIT)
def splat_points(uv, z, rad, rgb, near, depth, image):
    """Z-buffered flat discs: point ``i`` at pixel ``uv[i]`` (u, v), depth ``z[i]``, covers the pixel
    centres within ``rad[i]`` pixels and always its nearest pixel. Points with ``z < near`` are skipped.
    ``depth`` (H, W) float64 filled with +inf and ``image`` (H, W, 3) float32 are updated in place."""
    h, w = depth.shape
    for i in range(uv.shape[0]):
        zi = z[i]
        if not (zi >= near):
            continue
        u = uv[i, 0]
        v = uv[i, 1]
        rr = rad[i]
        if v + rr < -0.5 or v - rr > h - 0.5 or u + rr < -0.5 or u - rr > w - 0.5:
            continue
        rc = int(np.floor(v + 0.5))
        cc = int(np.floor(u + 0.5))
        ra = max(min(int(np.ceil(v - rr)), rc), 0)
        rb = min(max(int(np.floor(v + rr)), rc), h - 1)
        ca = max(min(int(np.ceil(u - rr)), cc), 0)
        cb = min(max(int(np.floor(u + rr)), cc), w - 1)
        r2 = rr * rr
        for r in range(ra, rb + 1):
            dy = r - v
            for c in range(ca, cb + 1):
                dx = c - u
                if dx * dx + dy * dy > r2 and not (r == rc and c == cc):
                    continue
                if zi < depth[r, c]:
                    depth[r, c] = zi
                    image[r, c, 0] = rgb[i, 0]
                    image[r, c, 1] = rgb[i, 1]
                    image[r, c, 2] = rgb[i, 2]
