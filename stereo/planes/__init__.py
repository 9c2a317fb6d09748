"""stereo.planes: the slanted-plane engine (PatchMatch with one plane per pixel), for pairs and posed views.

Method: Bleyer, Rhemann & Rother, "PatchMatch Stereo - Stereo Matching with Slanted Support Windows", BMVC
2011: every pixel of a reference view holds a plane, stored as a unit normal and its value at the pixel
(disparity for a rectified pair, depth for posed views); planes start random and improve by spatial
propagation (a neighbour's plane is tried at the pixel), view propagation (the other view's plane, for a
pair) and refinement (random perturbations of value and normal with shrinking ranges). A plane is scored by
an adaptive-support-weight window (Yoon & Kweon 2006 colour weights ``exp(-|I_p - I_q|_1 / gamma)``; for a pair
optionally times the source view's ``exp(-|I'_p' - I'_q'|_1 / gamma_source)``, ``Settings.gamma_source``) over a
truncated mix of colour and gradient differences, the window pixels mapped into the source view through the
plane and sampled at sub-pixel positions (linear / bilinear interpolation). The parallel schedule is the
red-black checkerboard of Galliani, Lasinger & Schindler, "Massively Parallel Multiview Stereopsis by Surface
Normal Diffusion", ICCV 2015: the pixels of one colour read only planes of the other colour, so rows run in
parallel without races; random numbers are a hash of (seed, view, iteration, pixel, draw), so results are
identical for any thread count and on every run with the same seed. Memory: a few floats per pixel
(no (H, W, D) volume); work per iteration is linear in the pixels and independent of the value range.

Entry points (:mod:`stereo.planes.engine`; every front end drives the same kernels):

- :func:`features` (per view, (H, W, 4) float32), :class:`Settings` (window, sampling step, cost parameters,
  perturbations, neighbours), :class:`Geometry` (``Geometry.rectified(sign)`` for a pair,
  ``Geometry.posed(K_ref, Ks, Rs, ts, topk=)`` for posed source views: plane-induced homographies, cost =
  mean of the ``topk`` best views).
- :func:`init_planes` -> ``planes (H, W, 4)``, ``costs (H, W)``; :func:`iterate` (one red + black pass,
  in place; ``other=`` the other view's map for view propagation); :func:`plane_costs` (re-score a plane
  map given from outside, e.g. an initialisation); :func:`window_cost` (one pixel and plane). Each takes
  ``codes=(reference, sources)`` uint64 census codes (e.g. ``stereo.costs.census_transform`` of every view,
  computed by the caller since sibling packages do not import each other) for the census term of the cost
  (``Settings.census_weight``), optionally ``codes=(reference, sources, reference edge masks)``
  (``stereo.costs.census_edge_mask`` with the bound ``Settings.census_edge``): the differing bits from
  neighbours across a colour edge then count half.
- Kernels (``_engine_nb``) for front ends that need their own loop: ``window_buffers`` / ``window_setup`` /
  ``plane_cost`` (score planes at one pixel), ``pixel_key`` / ``uniform`` (the counter-based random stream), ``random_normal``,
  ``perturb``; the model codes ``RECTIFIED`` / ``HOMOGRAPHY``.
- :func:`plane_values`, :func:`disparity_planes` (``a, b, c`` with ``d = a x + b y + c``),
  :func:`fill_from_planes` (Bleyer et al.'s fill by the lower of the two nearest valid planes on the row).
- Coarse to fine: :func:`halve` (an image at half size) and :func:`upsample_planes` (a plane map of a
  half-size view brought up a size, for either model).

Front ends, both coarse to fine (``scales`` pyramid levels, ``coarse_iterations`` on each coarser level,
``iterations`` at full size): :func:`patchmatch_pair` (:mod:`stereo.planes.pair`, rectified pairs; used by
``stereo.match(..., optimizer="patchmatch")`` with :data:`PAIR_DEFAULTS` and :data:`PAIR_SETTINGS`) and
:func:`patchmatch_views` (:mod:`stereo.planes.views`, posed views, per-pixel best-k view selection; used by
``stereo.sweep(..., optimizer="patchmatch")`` with :data:`VIEWS_DEFAULTS` and :data:`MVS_SETTINGS`). Kernels live in
``_engine_nb.py``; importing this package
imports no numba.
"""

from __future__ import annotations

from .._lazy import lazy_getattr

_API = {
    "Settings": "engine",
    "Geometry": "engine",
    "MODELS": "engine",
    "NEIGHBOURS": "engine",
    "features": "engine",
    "init_planes": "engine",
    "iterate": "engine",
    "plane_costs": "engine",
    "window_cost": "engine",
    "plane_values": "engine",
    "disparity_planes": "engine",
    "fill_from_planes": "engine",
    "halve": "engine",
    "upsample_planes": "engine",
    "patchmatch_pair": "pair",
    "PairPlanes": "pair",
    "check_iterations": "pair",
    "check_seed": "pair",
    "PAIR_DEFAULTS": "pair",
    "PAIR_SETTINGS": "pair",
    "PAIR_CENSUS_WINDOW": "pair",
    "PAIR_PRIOR_PRESET": "pair",
    "PAIR_WMF_RADIUS": "pair",
    "PAIR_WMF_SIGMA": "pair",
    "PAIR_SEGMENT_MIN_INLIERS": "pair",
    "PAIR_FILL_CHECK": "pair",
    "patchmatch_views": "views",
    "ViewPlanes": "views",
    "MVS_SETTINGS": "views",
    "VIEWS_DEFAULTS": "views",
}

__all__ = sorted(_API)

__getattr__ = lazy_getattr(__name__, _API, globals())


def __dir__():
    return __all__
