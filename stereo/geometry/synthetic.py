"""Rendered synthetic posed scenes with known depth: textured planes and a sphere, ray cast in NumPy.

The world frame is the reference camera's frame (reference at the origin, looking down +z, y down). The
surfaces carry a solid 3D texture (a sum of random sinusoids of the world position, squashed by ``tanh``),
so every view sees the same surface pattern and photo-consistency holds exactly up to resampling. Each
image is rendered with ``supersample x supersample`` rays per pixel (box-filtered), the depth maps with one
ray through each pixel centre.

Used by the tests and the documentation of the plane sweep: ``make_scene()`` returns the images, cameras
and true depth maps of every view.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import check_choice, check_float, check_int
from ..errors import InputError
from .camera import Camera

__all__ = ["SyntheticScene", "make_scene", "render", "look_at", "default_surfaces"]


@dataclass
class SyntheticScene:
    """Images (float32 in [0, 255]), cameras and true depth maps (float32, camera z) of every view."""

    images: dict[str, np.ndarray]
    cameras: dict[str, Camera]
    depths: dict[str, np.ndarray]
    ref: str
    baseline: float
    surfaces: dict = field(default_factory=dict, repr=False)

    def disparity(self, depth: np.ndarray, *, baseline: float | None = None) -> np.ndarray:
        """Disparity-equivalent of a depth map of the reference view: ``f * B / z``.

        Parameters
        ----------
        depth : (H, W) array_like
            Camera-frame z of the reference view.
        baseline : float, optional
            ``B``; default the scene's ``baseline`` (the spacing of its cameras).

        Returns
        -------
        (H, W) float32
            ``f * B / z`` with ``f`` the reference focal length (pixels); NaN stays NaN, ``z = 0`` gives inf.
        """
        f = self.cameras[self.ref].K[0, 0]
        b = self.baseline if baseline is None else baseline
        with np.errstate(divide="ignore", invalid="ignore"):
            return (f * b / np.asarray(depth, dtype=np.float64)).astype(np.float32)


def look_at(center, target, up=(0.0, -1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a camera at ``center`` looking at ``target`` (image y along ``-up``).

    Parameters
    ----------
    center, target : (3,) array_like
        Camera centre and the point it looks at (world units).
    up : (3,) array_like, default (0, -1, 0)
        World up direction (the world frame has y down).

    Returns
    -------
    R : (3, 3) float64
        World-to-camera rotation.
    t : (3,) float64
        ``-R @ center``.

    Raises
    ------
    InputError
        When the viewing direction is parallel to ``up``.
    """
    c = np.asarray(center, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - c
    z /= np.linalg.norm(z)
    upv = np.asarray(up, dtype=np.float64)
    x = np.cross(-upv, z)
    if np.linalg.norm(x) < 1e-9:
        raise InputError("look_at: the viewing direction is parallel to up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ c


def default_surfaces() -> dict:
    """The scene: a slanted back wall, a floor, a slanted side panel and a sphere (world = reference frame).

    Returns
    -------
    dict
        ``"planes"``: list of ``(n (3,), d, box)`` for planes ``n^T X = d``, ``box`` None or ``(lo, hi)``
        limiting the visible patch; ``"spheres"``: list of ``(center (3,), radius)``.
    """
    wall_n = np.array([0.12, -0.1, 1.0])
    wall_n /= np.linalg.norm(wall_n)
    panel_n = np.array([-0.6, 0.0, 1.0])
    panel_n /= np.linalg.norm(panel_n)
    return {
        # planes n^T X = d, with an optional box (lo, hi) limiting the visible patch
        "planes": [
            (wall_n, float(wall_n @ np.array([0.0, 0.0, 11.0])), None),
            (np.array([0.0, 1.0, 0.0]), 2.2, None),
            (panel_n, float(panel_n @ np.array([2.3, -0.3, 7.5])), (np.array([1.3, -1.8, 5.0]), np.array([3.5, 1.2, 10.0]))),
        ],
        "spheres": [(np.array([-0.7, 0.3, 7.0]), 1.4)],
    }


def _texture(X: np.ndarray, seed: int, channels: int) -> np.ndarray:
    """Solid texture of world points ``(..., 3)``: values in [0, 255], shape ``(..., channels)``."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(channels):
        acc = np.zeros(X.shape[:-1])
        for lam in (0.18, 0.25, 0.35, 0.5, 0.7, 1.0):
            for _ in range(4):
                w = rng.normal(size=3)
                w *= 2 * np.pi / lam / np.linalg.norm(w)
                acc += np.sin(X @ w + rng.uniform(0, 2 * np.pi)) * (lam ** 0.5)
        acc /= np.sqrt((np.array([0.18, 0.25, 0.35, 0.5, 0.7, 1.0]) * 4 / 2).sum())
        out.append(127.5 + 110.0 * np.tanh(1.2 * acc))
    return np.stack(out, axis=-1)


def _cast(cam: Camera, u: np.ndarray, v: np.ndarray, surfaces: dict) -> tuple[np.ndarray, np.ndarray]:
    """World points and camera depths of the first surface hit along the rays of pixels ``(u, v)``."""
    Kinv = np.linalg.inv(cam.K)
    rays_c = np.stack([u, v, np.ones_like(u)], axis=-1) @ Kinv.T  # camera frame, z = 1
    dirs = rays_c @ cam.R  # world frame (R^T r)
    o = cam.center
    best = np.full(u.shape, np.inf)
    for n, d, box in surfaces["planes"]:
        den = dirs @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (d - o @ n) / den
        s = np.where((np.abs(den) > 1e-12) & (s > 1e-6), s, np.inf)
        if box is not None:
            P = o + dirs * np.where(np.isfinite(s), s, 0.0)[..., None]
            inside = np.all((P >= box[0]) & (P <= box[1]), axis=-1)
            s = np.where(inside, s, np.inf)
        best = np.minimum(best, s)
    for c, r in surfaces["spheres"]:
        oc = o - c
        a = np.einsum("...i,...i", dirs, dirs)
        b = 2 * dirs @ oc
        cc = oc @ oc - r * r
        disc = b * b - 4 * a * cc
        with np.errstate(invalid="ignore"):
            sq = np.sqrt(np.maximum(disc, 0.0))
        s1 = (-b - sq) / (2 * a)
        s2 = (-b + sq) / (2 * a)
        s = np.where(s1 > 1e-6, s1, s2)
        s = np.where((disc >= 0) & (s > 1e-6), s, np.inf)
        best = np.minimum(best, s)
    # rays_c has z = 1, so the ray parameter is the camera depth
    X = o + dirs * np.where(np.isfinite(best), best, 0.0)[..., None]
    return X, best


def render(cameras: dict[str, Camera], *, surfaces: dict | None = None, seed: int = 0, supersample: int = 3,
           color: bool = False) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Render every camera of a scene of textured planes and spheres.

    Parameters
    ----------
    cameras : dict name -> Camera
        The views to render.
    surfaces : dict, optional
        Planes and spheres as :func:`default_surfaces` returns them (the default).
    seed : int, default 0
        Seed of the solid texture.
    supersample : int, default 3
        Rays per pixel along each axis (box-filtered), in [1, 8].
    color : bool, default False
        Render three independent texture channels instead of one.

    Returns
    -------
    images : dict name -> (H, W) or (H, W, 3) float32
        In [0, 255]; 0 where the rays hit nothing.
    depths : dict name -> (H, W) float32
        Camera-frame z through each pixel centre, NaN where the ray hits nothing.
    """
    surfaces = default_surfaces() if surfaces is None else surfaces
    ss = check_int(supersample, "supersample", minimum=1, maximum=8)
    ch = 3 if color else 1
    images, depths = {}, {}
    for name, cam in cameras.items():
        h, w = cam.height, cam.width
        off = (np.arange(ss) + 0.5) / ss - 0.5
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
        oy, ox = np.meshgrid(off, off, indexing="ij")
        uu = u[:, :, None] + ox.reshape(1, 1, -1)
        vv = v[:, :, None] + oy.reshape(1, 1, -1)
        X, s = _cast(cam, uu, vv, surfaces)
        tex = _texture(X, seed, ch)
        tex = np.where(np.isfinite(s)[..., None], tex, 0.0)
        img = tex.mean(axis=2)
        img = img[..., 0] if ch == 1 else img
        images[name] = np.ascontiguousarray(np.clip(img, 0, 255), dtype=np.float32)
        _, z = _cast(cam, u, v, surfaces)
        depths[name] = np.where(np.isfinite(z), z, np.nan).astype(np.float32)
    return images, depths


_LAYOUTS = {"line": "line", "cross": "cross", "arc": "arc"}


def make_scene(*, views: int = 5, width: int = 160, height: int = 120, layout: str = "line",
               baseline: float = 0.3, seed: int = 0, supersample: int = 3, color: bool = False) -> SyntheticScene:
    """A posed synthetic scene (depths about 4.5 ... 13 units) seen by ``views`` cameras.

    Parameters
    ----------
    views : int, default 5
        Number of cameras, in [2, 25].
    width, height : int, default 160, 120
        Image size (pixels, >= 8); the focal length is ``width`` pixels.
    layout : {"line", "cross", "arc"}, default "line"
        ``"line"``: cameras on the x axis ``baseline`` apart with R = I (reference in the middle);
        ``"cross"``: the reference plus cameras ``baseline`` to its left, right, top and bottom (and further
        out for more views), R = I; ``"arc"``: cameras on a horizontal arc ``baseline`` apart, all looking at
        the point (0, 0, 8) (rotated views: general homographies).
    baseline : float, default 0.3
        Camera spacing (world units, > 0).
    seed, supersample, color
        As for :func:`render`.

    Returns
    -------
    SyntheticScene
        Images named ``view0.png`` ... in camera order, their cameras and true depth maps; ``ref`` is the
        reference view (the middle one; ``view0.png`` for ``"cross"``), whose camera is the world frame.

    Examples
    --------
    >>> scene = make_scene(views=3, width=16, height=12, supersample=1)
    >>> scene.ref, scene.images[scene.ref].shape, scene.depths[scene.ref].dtype
    ('view1.png', (12, 16), dtype('float32'))
    """
    views = check_int(views, "views", minimum=2, maximum=25)
    width = check_int(width, "width", minimum=8)
    height = check_int(height, "height", minimum=8)
    baseline = check_float(baseline, "baseline", minimum=0.0, strict_min=True)
    lay = check_choice(layout, "layout", _LAYOUTS)
    f = float(width)
    K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    mid = views // 2
    cams: dict[str, Camera] = {}
    target = np.array([0.0, 0.0, 8.0])
    for i in range(views):
        k = i - mid
        name = f"view{i}.png"
        if lay == "line":
            C = np.array([k * baseline, 0.0, 0.0])
            R = np.eye(3)
            t = -C
        elif lay == "cross":
            ring, side = divmod(i - 1, 4) if i else (-1, 0)
            if i == 0:
                C = np.zeros(3)
            else:
                step = (ring + 1) * baseline
                C = [np.array([-step, 0, 0]), np.array([step, 0, 0]), np.array([0, -step, 0]),
                     np.array([0, step, 0])][side].astype(np.float64)
            R, t = np.eye(3), -C
        else:  # arc around the target
            ang = k * baseline / np.linalg.norm(target)
            C = target + np.linalg.norm(target) * np.array([np.sin(ang), 0.0, -np.cos(ang)])
            if k == 0:
                R, t = np.eye(3), np.zeros(3)
            else:
                R, t = look_at(C, target)
        cams[name] = Camera(K, R, t, width, height, name)
    ref = "view0.png" if lay == "cross" else f"view{mid}.png"
    surfaces = default_surfaces()
    images, depths = render(cams, surfaces=surfaces, seed=seed, supersample=supersample, color=color)
    return SyntheticScene(images, cams, depths, ref, baseline, surfaces)
