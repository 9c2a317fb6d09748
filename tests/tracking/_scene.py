"""A synthetic room (a box of textured planes with a sphere inside) rendered from a known trajectory: exact
depth, per-pixel colour from a texture fixed to the surfaces, camera-to-world poses."""

from __future__ import annotations

import numpy as np

ROOM_LO = np.array([-1.5, -1.2, -0.2])
ROOM_HI = np.array([1.5, 1.2, 3.0])
SPHERE = (np.array([0.3, 0.2, 1.6]), 0.35)


def intrinsics(w=160, h=120, f=150.0):
    return np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])


def rot(axis, deg):
    a = np.radians(deg)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def pose(R, c):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = c
    return T


def _texture(P):
    """Smooth intensity pattern of world points (N, 3) in [0, 255] (fixed to the surfaces)."""
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    t = (np.sin(9.0 * x + 2.0 * y) * np.cos(7.0 * y - 3.0 * z) + 0.5 * np.sin(11.0 * z + 5.0 * x))
    return 127.5 + 80.0 * t


def render(T_wc, K, w=160, h=120, *, sphere=True, planes="room"):
    """Depth (float32, camera z) and colour (float32 RGB) of the scene seen from camera-to-world ``T_wc``.

    ``planes="room"``: the inside of the box; ``"wall"``: only the plane z = ROOM_HI[2] (a degenerate scene).
    """
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    R, C = T_wc[:3, :3], T_wc[:3, 3]
    d = d_cam @ R.T  # world directions with camera z = 1
    best = np.full((h, w), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        if planes == "room":
            for ax in range(3):
                for bound in (ROOM_LO[ax], ROOM_HI[ax]):
                    t = (bound - C[ax]) / d[..., ax]
                    best = np.where((t > 1e-6) & (t < best), t, best)
        else:
            t = (ROOM_HI[2] - C[2]) / d[..., 2]
            best = np.where(t > 1e-6, t, best)
        if sphere:
            c, r = SPHERE
            oc = C - c
            a = (d * d).sum(-1)
            b = 2 * (d @ oc)
            cc = oc @ oc - r * r
            disc = b * b - 4 * a * cc
            ts = (-b - np.sqrt(disc)) / (2 * a)
            best = np.where((disc >= 0) & (ts > 1e-6) & (ts < best), ts, best)
    depth = np.where(np.isfinite(best), best, np.nan)
    P = C + depth[..., None] * d
    g = _texture(P)
    col = np.stack([g, 0.8 * g + 20, 0.6 * g + 40], -1)
    col = np.where(np.isfinite(depth)[..., None], col, 0.0)
    return depth.astype(np.float32), col.astype(np.float32)


def trajectory(n, *, step_mm=8.0, step_deg=0.6):
    """Camera-to-world poses of a smooth path in the room looking roughly along +z."""
    out = []
    for i in range(n):
        R = rot([0, 1, 0], step_deg * i) @ rot([1, 0, 0], -0.5 * step_deg * i) @ rot([0, 0, 1], 0.3 * step_deg * i)
        c = np.array([-0.3 + step_mm * 1e-3 * i, 0.1 - 0.4 * step_mm * 1e-3 * i, 0.2 + 0.3 * step_mm * 1e-3 * i])
        out.append(pose(R, c))
    return np.array(out)
