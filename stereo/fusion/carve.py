"""Space carving / voxel colouring: remove voxels that are not photo-consistent across the views that see
them, visibility handled by ordered plane sweeps.

Seitz & Dyer, "Photorealistic scene reconstruction by voxel coloring", CVPR 1997 / IJCV 1999;
Kutulakos & Seitz, "A theory of shape by space carving", IJCV 38(3), 2000 (multi-pass plane sweep: six
sweeps along +-x, +-y, +-z, each using only the cameras behind the sweep plane, repeated until no voxel is
carved).

Visibility: a camera judges a voxel in a sweep only when it lies on the side the sweep comes from and the
ray to the voxel is within 60 degrees of the sweep axis (nearly in-plane cameras see voxels of a plane
through other voxels of the same plane, which the sweep does not order); after each plane its occupied
surface voxels mark the pixels they cover. Photo-consistency: mean colours of the voxel's unmarked
footprint across views against an adaptive threshold (Slabaugh, Culbertson, Malzbender & Stevens,
"Methods for volumetric reconstruction of visual scenes", IJCV 57(3), 2004). See
:func:`stereo.fusion._hull_nb.carve_sweep` and docs/fusion.md.

Starts from a visual hull (or any occupancy grid) and only ever removes voxels, so the result stays inside
the hull; it recovers concavities that silhouettes cannot see when the surface is textured enough for the
colour test and at least ``min_views`` cameras see into them, and keeps the hull on uniform regions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._validate import check_float, check_int
from ..errors import InputError
from .hull import HullResult, _cam_rows, _pairs, hull_mesh
from .mesh import Mesh


@dataclass
class CarveResult:
    """Result of :func:`space_carve`.

    ``occupancy``: bool ``(nx, ny, nz)`` grid of the kept voxels, voxel ``(i, j, k)`` centred at
    ``origin + (i, j, k) * voxel_size``; ``origin``: float64 (3,); ``voxel_size``: world units; ``mesh``:
    the surface of the kept voxels; ``carved``: voxels removed; ``passes``: rounds of six sweeps run;
    ``options``: the settings used (``threshold``, ``spread_weight``, ``min_views``, ``max_passes`` and
    ``start``: ``"hull"`` for a :class:`~stereo.fusion.hull.HullResult`, ``"grid"`` for a bool grid);
    ``timings``: seconds of ``prepare`` (checks, image stack), ``carve`` (the sweeps), ``mesh`` and
    ``total``.
    """

    occupancy: np.ndarray
    origin: np.ndarray
    voxel_size: float
    mesh: Mesh
    carved: int
    passes: int
    options: dict = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    def volume(self) -> float:
        """Volume of the kept voxels.

        Returns
        -------
        float
            Kept voxels times ``voxel_size ** 3`` (world units cubed).
        """
        return float(self.occupancy.sum()) * self.voxel_size ** 3


def _carved_values(values: np.ndarray, occ: np.ndarray) -> np.ndarray:
    """The hull's grid values with the carved voxels set to -1 and their kept 6-neighbours to
    ``clip(f, 0.001, 1)``, so marching cubes keeps the hull's sub-voxel outline wherever nothing was carved
    and puts the new surface half way between a kept and a carved voxel."""
    carved = (values >= 0) & ~occ
    near = np.zeros_like(carved)
    for ax in range(3):
        for sh in (1, -1):
            near |= np.roll(carved, sh, axis=ax) & _not_wrapped(carved.shape, ax, sh)
    out = values.astype(np.float32).copy()
    sel = occ & near
    out[sel] = np.clip(out[sel], 1e-3, 1.0)
    out[carved] = -1.0
    return out


def _not_wrapped(shape, axis: int, shift: int) -> np.ndarray:
    m = np.ones(shape, bool)
    idx = [slice(None)] * 3
    idx[axis] = 0 if shift > 0 else shape[axis] - 1
    m[tuple(idx)] = False
    return m


def space_carve(cameras, images, hull: HullResult | np.ndarray, *, origin=None, voxel_size: float | None = None,
                threshold: float = 20.0, min_views: int = 2, max_passes: int = 8,
                spread_weight: float = 1.0) -> CarveResult:
    """Carve a visual hull with the photo-consistency of the images (Kutulakos & Seitz 2000).

    Parameters
    ----------
    cameras : sequence of Camera or mapping name -> Camera
        The views, in the order of ``images``.
    images : sequence or mapping of (H, W) or (H, W, 3) arrays
        One image per camera, of the camera's size, RGB or grey in [0, 255] (grey is replicated to three
        channels; a fourth channel is ignored).
    hull : HullResult or (nx, ny, nz) bool array
        The starting occupancy: a :class:`~stereo.fusion.hull.HullResult` (its ``occupancy``, ``origin`` and
        ``voxel_size``), or a bool grid of voxel centres with ``origin`` and ``voxel_size``. Voxels are only
        ever removed.
    origin : (3,) array_like, optional
        World position of voxel ``(0, 0, 0)``; needed with a bool grid, ignored with a HullResult.
    voxel_size : float, optional
        Voxel edge (world units, > 0); needed with a bool grid, ignored with a HullResult.
    threshold : float, default 20
        Largest RMS standard deviation (grey levels, >= 0) across the views that see a voxel of its mean
        footprint colours, raised by ``spread_weight`` times the mean RMS standard deviation within the
        footprints (fine texture or an outline inside a footprint tolerates larger differences).
    min_views : int, default 2
        Views needed to judge a voxel (>= 1); a voxel seen by fewer is kept.
    max_passes : int, default 8
        Rounds of six sweeps (+-x, +-y, +-z), >= 1; stops earlier when a round removes nothing.
    spread_weight : float, default 1
        Weight (>= 0) of the within-footprint spread in the threshold.

    Returns
    -------
    CarveResult
        ``occupancy`` bool of the grid's shape (the kept voxels), ``mesh`` (with a HullResult it keeps the
        hull's sub-voxel outline where nothing was carved), ``carved`` voxel count, ``passes``, ``options``
        and ``timings``.

    Raises
    ------
    InputError
        When cameras and images do not pair up (count, sizes), a knob is out of range, or a bool grid comes
        without ``origin`` / ``voxel_size``.
    """
    from . import _hull_nb as K

    t_all = time.perf_counter()
    cams, _ = _pairs(cameras, [np.ones((c.height, c.width), bool) for c in
                               (cameras.values() if isinstance(cameras, dict) else cameras)])
    imgs = list(images.values()) if isinstance(images, dict) else list(images)
    if len(imgs) != len(cams):
        raise InputError(f"cameras and images must have the same count, got {len(cams)} cameras and "
                         f"{len(imgs)} images")
    thr = check_float(threshold, "threshold", minimum=0.0)
    sw = check_float(spread_weight, "spread_weight", minimum=0.0)
    mv = check_int(min_views, "min_views", minimum=1)
    mp = check_int(max_passes, "max_passes", minimum=1)
    if isinstance(hull, HullResult):
        occ = np.ascontiguousarray(hull.occupancy.copy())
        org = hull.origin.astype(np.float64)
        h = float(hull.voxel_size)
    else:
        occ = np.ascontiguousarray(np.asarray(hull, bool).copy())
        if occ.ndim != 3 or origin is None or voxel_size is None:
            raise InputError("hull must be a HullResult, or a 3-D bool grid with origin and voxel_size")
        org = np.asarray(origin, np.float64).reshape(3)
        h = check_float(voxel_size, "voxel_size", minimum=0.0, strict_min=True)
    hmax = max(c.height for c in cams)
    wmax = max(c.width for c in cams)
    stack = np.zeros((len(cams), hmax, wmax, 3), np.float32)
    sizes = np.zeros((len(cams), 2), np.int64)
    for i, (c, im) in enumerate(zip(cams, imgs)):
        a = np.asarray(im, np.float32)
        if a.ndim == 2:
            a = np.repeat(a[:, :, None], 3, axis=2)
        if a.shape[:2] != (c.height, c.width):
            raise InputError(f"images[{i}] has size {a.shape[1]}x{a.shape[0]} but camera {c.name!r} is "
                             f"{c.width}x{c.height}")
        stack[i, : c.height, : c.width] = a[:, :, :3]
        sizes[i] = (c.height, c.width)
    camr = _cam_rows(cams)
    centers = np.stack([c.center for c in cams]).astype(np.float64)
    marks = np.zeros((len(cams), hmax, wmax), np.uint8)
    t_carve = time.perf_counter()
    total = 0
    passes = 0
    for passes in range(1, mp + 1):
        n_pass = 0
        for axis in range(3):
            for direction in (1, -1):
                marks[:] = 0
                n_pass += K.carve_sweep(occ, org, h, axis, direction, camr, centers, stack, sizes, thr, sw, mv,
                                         marks)
        total += n_pass
        if n_pass == 0:
            break
    t_mesh = time.perf_counter()
    if isinstance(hull, HullResult):
        vals = _carved_values(hull.values, occ)
    else:
        vals = np.where(occ, np.float32(1.0), np.float32(-1.0))
    mesh = hull_mesh(vals, org, h)
    t_end = time.perf_counter()
    options = dict(threshold=thr, spread_weight=sw, min_views=mv, max_passes=mp,
                   start="hull" if isinstance(hull, HullResult) else "grid")
    timings = {"prepare": t_carve - t_all, "carve": t_mesh - t_carve, "mesh": t_end - t_mesh, "total": t_end - t_all}
    return CarveResult(occ, org, h, mesh, total, passes, options, timings)


__all__ = ["space_carve", "CarveResult"]
