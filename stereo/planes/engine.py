"""The slanted-plane engine: one reference view, its plane map, and the operations every front end shares.

See the package docstring (:mod:`stereo.planes`) for the method and how a front end drives it. The
geometry of a front end is a :class:`Geometry`: the model code and the numbers that map a plane at a
reference pixel into the source views. The matching settings shared by every front end are a
:class:`Settings`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_image, check_float, check_int, check_window
from ..errors import InputError

#: geometry model name -> kernel code
MODELS = {"rectified": 0, "homography": 1}

#: neighbour offsets (dy, dx) of the red-black checkerboard: the four adjacent pixels and the four at
#: distance 5 along the axes (Galliani et al., "Massively parallel multiview stereopsis by surface normal
#: diffusion", ICCV 2015: odd Manhattan length, so a neighbour always has the other colour)
NEIGHBOURS = np.array([[0, -1], [0, 1], [-1, 0], [1, 0], [0, -5], [0, 5], [-5, 0], [5, 0]], np.int64)


@dataclass(frozen=True)
class Settings:
    """Matching settings shared by every front end of the engine.

    ``window``: odd side of the square support window in pixels; ``step``: sample every ``step``-th pixel
    of it in both directions (1 = every pixel; Bleyer et al. use a dense 35 x 35 window); ``gamma``: colour
    bandwidth of the Yoon-Kweon weights ``exp(-|I_p - I_q|_1 / gamma)`` (RGB L1 in [0, 255] units);
    ``alpha``, ``tau_c``, ``tau_g``: the pixel dissimilarity ``(1 - alpha) min(|I_q - I'_q'|_1, tau_c) +
    alpha min(|dI_q/dx - dI'_q'/dx|, tau_g)``; ``n_refine``: perturbations tried per pixel visit;
    ``levels``: the perturbation scales span ``1 .. 0.5 ** levels`` of (half the value range, 1 for the
    normal); ``min_cos``: normals must face the camera by at least this cosine; ``min_weight``: window
    samples whose weight is below it are skipped (their share of the cost is negligible);
    ``census_weight``, ``census_tau``: when census codes are given (``codes=``) each window sample adds
    ``census_weight * min(hamming, census_tau)`` between its code and the code of the nearest source pixel
    (0 = off); ``census_edge``: with it above 0 a front end also gives each reference pixel's edge mask
    (:func:`stereo.costs.census.census_edge_mask` with this colour bound), and the differing bits from
    neighbours across a colour edge count half in ``hamming`` (0 = every bit counts fully);
    ``prior_weight``, ``prior_tau``: when a front end gives a prior (``prior=``, an (H, W) map of plane values
    from another method, NaN = none) a plane whose value at the pixel is v costs ``prior_weight * min(|v -
    prior|, prior_tau)`` more (0 = off); ``gamma_source``: with it above 0 (rectified pairs only) each window
    sample's weight is multiplied by ``exp(-|I'_q' - I'_p'|_1 / gamma_source)``, the colour similarity of the
    sample's match ``q'`` to the centre's match ``p'`` in the source view, and the cost is normalised by the
    sum of those products (the weights of both views, as in Yoon & Kweon, "Adaptive Support-Weight Approach
    for Correspondence Search", PAMI 2006; 0 = the reference view's weights only, as in Bleyer et al.).
    """

    window: int = 35
    step: int = 2
    gamma: float = 10.0
    alpha: float = 0.9
    tau_c: float = 10.0
    tau_g: float = 2.0
    n_refine: int = 3
    levels: float = 8.0
    min_cos: float = 0.05
    min_weight: float = 1e-3
    census_weight: float = 0.0
    census_tau: float = 64.0
    census_edge: float = 0.0
    prior_weight: float = 0.0
    prior_tau: float = 1.0
    gamma_source: float = 0.0
    neighbours: np.ndarray = field(default_factory=lambda: NEIGHBOURS.copy(), compare=False, repr=False)

    def checked(self) -> "Settings":
        """These settings with every value checked.

        Returns
        -------
        Settings
            ``self``, unchanged.

        Raises
        ------
        InputError
            Naming the first value out of its range: ``window`` odd in [1, 101], ``step`` in [1, window],
            ``gamma``, ``tau_c``, ``tau_g`` > 0, ``alpha`` in [0, 1], ``n_refine`` in [0, 64], ``levels`` in
            [0, 40], ``min_cos`` in [0, 0.99], ``min_weight`` in [0, 0.5], the census, prior and ``gamma_source``
            values >= 0, ``neighbours`` (k, 2) offsets of odd Manhattan length.
        """
        check_window(self.window, "window", maximum=101)
        check_int(self.step, "step", minimum=1, maximum=max(1, self.window))
        for name in ("gamma", "tau_c", "tau_g"):
            check_float(getattr(self, name), name, minimum=0.0, strict_min=True)
        check_float(self.alpha, "alpha", minimum=0.0, maximum=1.0)
        check_int(self.n_refine, "n_refine", minimum=0, maximum=64)
        check_float(self.levels, "levels", minimum=0.0, maximum=40.0)
        check_float(self.min_cos, "min_cos", minimum=0.0, maximum=0.99)
        check_float(self.min_weight, "min_weight", minimum=0.0, maximum=0.5)
        check_float(self.census_weight, "census_weight", minimum=0.0)
        check_float(self.census_tau, "census_tau", minimum=0.0)
        check_float(self.census_edge, "census_edge", minimum=0.0)
        check_float(self.prior_weight, "prior_weight", minimum=0.0)
        check_float(self.prior_tau, "prior_tau", minimum=0.0)
        check_float(self.gamma_source, "gamma_source", minimum=0.0)
        nb_ = np.asarray(self.neighbours)
        if nb_.ndim != 2 or nb_.shape[1] != 2 or nb_.shape[0] < 1 or (np.abs(nb_).sum(axis=1) % 2 != 1).any():
            raise InputError(f"neighbours must be (k, 2) offsets (dy, dx) of odd Manhattan length, got {nb_.tolist()}")
        return self


@dataclass
class Geometry:
    """How a plane at a reference pixel maps window pixels into the source views.

    ``model``: ``"rectified"`` (values are disparities; one source view, ``sign = -1`` when the reference
    is the left image, whose pixel (r, c) matches (r, c - d), ``+1`` when it is the right image) or
    ``"homography"`` (values are camera depths; ``sources`` posed views, each given by ``A = K_s R K_r^-1``
    and ``b = K_s t`` for the relative pose ``X_s = R X_r + t``, and ``kinv = K_r^-1``; a plane
    ``n . X = d0`` maps reference pixel q to ``(A + b n^T K_r^-1 / d0) q``). ``topk``: with several source
    views the cost is the mean of the ``topk`` lowest.
    """

    model: str = "rectified"
    sign: float = -1.0
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    kinv: np.ndarray | None = None
    topk: int = 1

    @staticmethod
    def rectified(sign: float = -1.0) -> "Geometry":
        """The rectified pair seen from the left (``sign=-1``) or the right (``+1``) image.

        Parameters
        ----------
        sign : float, default -1.0
            Direction of the match: reference pixel (r, c) with disparity d matches source pixel
            (r, c + sign * d); -1 when the reference is the left image, +1 when it is the right one.

        Returns
        -------
        Geometry
            Model ``"rectified"`` (plane values are disparities in pixels).
        """
        return Geometry(model="rectified", sign=float(sign))

    @staticmethod
    def posed(K_ref, Ks, Rs, ts, *, topk: int = 1) -> "Geometry":
        """Posed source views against a reference camera (plane-induced homographies).

        Parameters
        ----------
        K_ref : array_like, shape (3, 3)
            Intrinsics of the reference view (pixels).
        Ks : array_like, shape (S, 3, 3)
            Intrinsics of the ``S`` source views.
        Rs : array_like, shape (S, 3, 3)
            Rotations of the relative poses ``X_s = R X_ref + t``.
        ts : array_like, shape (S, 3)
            Translations of the relative poses (world units; plane values are depths in the same units).
        topk : int, default 1
            The cost of a plane is the mean of its ``topk`` lowest source-view costs (>= 1; more than ``S``
            means all).

        Returns
        -------
        Geometry
            Model ``"homography"`` with ``A = K_s R K_ref^-1`` (S, 3, 3), ``b = K_s t`` (S, 3) and ``kinv``.

        Raises
        ------
        InputError
            If the three arrays do not describe the same positive number of views, or ``topk < 1``.
        """
        K = np.asarray(K_ref, np.float64).reshape(3, 3)
        Ks = np.asarray(Ks, np.float64).reshape(-1, 3, 3)
        Rs = np.asarray(Rs, np.float64).reshape(-1, 3, 3)
        ts = np.asarray(ts, np.float64).reshape(-1, 3)
        if not (len(Ks) == len(Rs) == len(ts)) or len(Ks) == 0:
            raise InputError(f"Ks, Rs and ts must describe the same positive number of source views, got "
                             f"{len(Ks)}, {len(Rs)}, {len(ts)}")
        kinv = np.linalg.inv(K)
        A = np.einsum("sij,sjk,kl->sil", Ks, Rs, kinv)
        b = np.einsum("sij,sj->si", Ks, ts)
        return Geometry(model="homography", A=A, b=b, kinv=kinv, topk=check_int(topk, "topk", minimum=1))

    def arrays(self, nsrc: int):
        """The numbers the kernels take.

        Parameters
        ----------
        nsrc : int
            Number of source images the caller passes (must match the geometry: 1 for a rectified pair).

        Returns
        -------
        model : int
            Kernel code of the model (:data:`MODELS`).
        geom : numpy.ndarray, float64, shape (S, 12)
            Per source view ``A`` (row-major, 9) then ``b`` (3); for a rectified pair ``geom[0, 0]`` is the
            sign and the rest 0.
        kinv : numpy.ndarray, float64, shape (9,)
            ``K_ref^-1`` row-major (zeros for a rectified pair).
        topk : int
            Views averaged per cost (1 for a rectified pair).

        Raises
        ------
        InputError
            For an unknown model or a number of source images the geometry does not describe.
        """
        if self.model not in MODELS:
            raise InputError(f"unknown geometry model {self.model!r}; valid names: {', '.join(MODELS)}")
        code = MODELS[self.model]
        if code == 0:
            if nsrc != 1:
                raise InputError(f"a rectified geometry takes exactly one source view, got {nsrc}")
            geom = np.zeros((1, 12), np.float64)
            geom[0, 0] = self.sign
            return code, geom, np.zeros(9, np.float64), 1
        geom = np.concatenate([np.asarray(self.A, np.float64).reshape(-1, 9),
                               np.asarray(self.b, np.float64).reshape(-1, 3)], axis=1)
        if geom.shape[0] != nsrc:
            raise InputError(f"the geometry describes {geom.shape[0]} source views, got {nsrc} source images")
        return code, np.ascontiguousarray(geom), np.ascontiguousarray(self.kinv, np.float64).reshape(9), int(self.topk)


def features(img) -> np.ndarray:
    """Matching features of an image: float32 ``(H, W, 4)``, channels R, G, B (gray repeated) and the
    horizontal gradient of the gray image by central differences ``(I(x + 1) - I(x - 1)) / 2`` (one-sided
    at the borders).

    Parameters
    ----------
    img : array_like, shape (H, W) or (H, W, 3)
        Image with intensities in [0, 255].

    Returns
    -------
    numpy.ndarray, float32, shape (H, W, 4)
        R, G, B in [0, 255] and the horizontal gradient of the gray image (intensity per pixel).

    Raises
    ------
    InputError
        For a non-numeric or empty array, one that is not (H, W) or (H, W, 3), or non-finite values.
    """
    a = as_image(img, "image")
    rgb = a if a.ndim == 3 else np.repeat(a[:, :, None], 3, axis=2)
    from .._validate import as_gray

    g = as_gray(a)
    out = np.zeros(a.shape[:2] + (4,), np.float32)
    out[:, :, :3] = rgb
    if g.shape[1] > 1:
        out[:, :, 3] = np.gradient(g, axis=1)
    return out


def _sources(srcs) -> np.ndarray:
    s = np.asarray(srcs, np.float32)
    if s.ndim == 3:
        s = s[None]
    if s.ndim != 4 or s.shape[3] != 4:
        raise InputError(f"source features must be (S, H, W, 4) (see features()), got shape {s.shape}")
    return np.ascontiguousarray(s)


def _common(settings: Settings, code: int):
    """The kernels' window and cost parameters of ``settings`` for a geometry of model ``code``."""
    from ._engine_nb import RECTIFIED, source_weight_table

    st = settings.checked()
    if st.gamma_source > 0.0 and code != RECTIFIED:
        raise InputError("gamma_source (weights from the source view) is defined for rectified pairs only, got a "
                         "posed geometry")
    return (st.window // 2, int(st.step), np.float32(1.0 / st.gamma), np.float32(st.min_weight),
            np.float32(st.alpha), np.float32(st.tau_c), np.float32(st.tau_g), np.float32(st.census_weight),
            np.float32(st.census_tau), source_weight_table(st.gamma_source))


def _codes(codes, ref, nsrc):
    """(reference codes and edge masks (H, W, 2), source codes (S, H', W')) uint64 for the kernels from
    ``(reference codes, source codes[, reference edge masks])``; empty when None, full masks when none
    are given."""
    if codes is None:
        return np.zeros((0, 0, 2), np.uint64), np.zeros((nsrc, 0, 0), np.uint64)
    if len(codes) not in (2, 3):
        raise InputError(f"codes must be (reference codes, source codes[, reference edge masks]), got {len(codes)} "
                         f"arrays")
    rc, sc = codes[0], codes[1]
    rc = np.asarray(rc, np.uint64)
    sc = np.ascontiguousarray(sc, np.uint64)
    if sc.ndim == 2:
        sc = sc[None]
    if rc.shape != ref.shape[:2] or sc.shape[0] != nsrc:
        raise InputError(f"codes must be (reference (H, W), sources (S, H, W)) census codes matching the features, "
                         f"got {rc.shape} and {sc.shape}")
    both = np.empty(rc.shape + (2,), np.uint64)
    both[..., 0] = rc
    if len(codes) == 3:
        rm = np.asarray(codes[2], np.uint64)
        if rm.shape != rc.shape:
            raise InputError(f"census edge masks must match the reference codes {rc.shape}, got {rm.shape}")
        both[..., 1] = rm
    else:
        both[..., 1] = np.uint64(0xFFFFFFFFFFFFFFFF)
    return both, sc


def init_planes(ref: np.ndarray, srcs, geometry: Geometry, *, lo: float, hi: float, seed: int = 0, view: int = 0,
                settings: Settings = Settings(), codes=None, prior=None):
    """Random plane map of a reference view and its costs.

    Parameters
    ----------
    ref : (H, W, 4) float32 features of the reference view (:func:`features`).
    srcs : (S, H', W', 4) float32 features of the source views (one (H, W, 4) array for a rectified pair).
    geometry : :class:`Geometry` of the source views.
    lo, hi : the range of plane values (disparities or depths) drawn uniformly and kept by propagation.
    seed, view : the random stream (results are a function of seed, view, iteration and pixel only).
    settings : :class:`Settings`.
    codes : optional ``(reference (H, W), sources (S, H', W'))`` uint64 census codes (e.g.
        :func:`stereo.costs.census.census_transform` of each view) for the census term of the cost, and
        optionally third the reference's edge masks (:func:`stereo.costs.census.census_edge_mask`).
    prior : optional (H, W) float32 map of plane values of the reference view (NaN where there is none);
        with ``settings.prior_weight > 0`` every cost gains ``prior_weight * min(|v - prior|, prior_tau)``.

    Returns
    -------
    planes : (H, W, 4) float32 ``(nx, ny, nz, value)`` per pixel (unit normal facing the camera).
    costs : (H, W) float32 window cost of each pixel's plane.
    """
    from ._engine_nb import init_kernel

    s = _sources(srcs)
    code, geom, kinv, topk = geometry.arrays(s.shape[0])
    h, step, ig, mw, al, tc, tg, cw, ct, gs = _common(settings, code)
    H, W = ref.shape[:2]
    planes = np.empty((H, W, 4), np.float32)
    costs = np.empty((H, W), np.float32)
    rc, sc = _codes(codes, ref, s.shape[0])
    init_kernel(code, np.ascontiguousarray(ref, np.float32), s, rc, sc, geom, kinv, topk, np.uint64(seed),
                np.uint64(view), np.float32(lo), np.float32(hi), h, step, ig, mw, al, tc, tg, cw, ct, gs,
                np.float32(settings.min_cos), *_prior(prior, ref, settings), planes, costs)
    return planes, costs


def plane_costs(ref: np.ndarray, srcs, geometry: Geometry, planes: np.ndarray, *,
                settings: Settings = Settings(), codes=None, prior=None) -> np.ndarray:
    """Window cost of every pixel's plane (e.g. after a front end changed planes from outside, such as an
    initialisation from another method).

    Parameters
    ----------
    ref, srcs, geometry, settings, codes, prior : as :func:`init_planes`.
    planes : numpy.ndarray, float32, shape (H, W, 4)
        ``(nx, ny, nz, value)`` per reference pixel (see :func:`init_planes`).

    Returns
    -------
    numpy.ndarray, float32, shape (H, W)
        Adaptive-weight mean of the truncated dissimilarity, in ``[0, (1 - alpha) tau_c + alpha tau_g]``
        plus ``census_weight`` times the truncated census term when ``codes`` are given (a mean of ``topk``
        views for posed views) plus the prior term, inf for a plane seen edge-on or behind the camera.

    Raises
    ------
    InputError
        For source features that are not (S, H', W', 4), a geometry that does not match them, codes or a
        prior that do not match the images, or bad ``settings``.
    """
    from ._engine_nb import cost_kernel

    s = _sources(srcs)
    code, geom, kinv, topk = geometry.arrays(s.shape[0])
    h, step, ig, mw, al, tc, tg, cw, ct, gs = _common(settings, code)
    costs = np.empty(ref.shape[:2], np.float32)
    rc, sc = _codes(codes, ref, s.shape[0])
    cost_kernel(code, np.ascontiguousarray(ref, np.float32), s, rc, sc, geom, kinv, topk, h, step, ig, mw, al, tc, tg,
                cw, ct, gs, *_prior(prior, ref, settings), np.ascontiguousarray(planes, np.float32), costs)
    return costs


_NO_OTHER = np.zeros((0, 0, 4), np.float32)
_NO_PRIOR = np.zeros((0, 0), np.float32)


def _prior(prior, ref, settings: Settings):
    """(prior (H, W) float32 or empty, weight, tau) for the kernels: the cost of a plane whose value at a pixel
    is v gains ``prior_weight * min(|v - prior|, prior_tau)`` where the prior is finite."""
    if prior is None or settings.prior_weight <= 0:
        return _NO_PRIOR, np.float32(0.0), np.float32(0.0)
    p = np.ascontiguousarray(prior, np.float32)
    if p.shape != ref.shape[:2]:
        raise InputError(f"prior must be an (H, W) map of the reference view {ref.shape[:2]}, got {p.shape}")
    return p, np.float32(settings.prior_weight), np.float32(settings.prior_tau)


def iterate(ref: np.ndarray, srcs, geometry: Geometry, planes: np.ndarray, costs: np.ndarray, *, lo: float,
            hi: float, it: int, seed: int = 0, view: int = 0, settings: Settings = Settings(),
            other: np.ndarray | None = None, codes=None, prior=None) -> None:
    """One iteration (red pass, then black pass) of propagation and refinement, in place.

    Each pass updates the pixels of one colour of the checkerboard from the planes of their neighbours of
    the other colour (:data:`NEIGHBOURS`), the view candidate and ``settings.n_refine`` random
    perturbations, keeping the plane of lowest cost; pixels of one colour are independent, so rows run in
    parallel and the result is the same for any thread count.

    Parameters
    ----------
    ref, srcs, geometry, lo, hi, seed, view, settings, codes, prior : as :func:`init_planes` (``costs`` must
        hold costs with the same prior).
    planes : (H, W, 4) float32, updated in place. costs : (H, W) float32, updated in place.
    it : iteration number (0, 1, ...): part of the random stream.
    other : (H, W, 4) float32 plane map of the other view of a rectified pair (view propagation), or None.
    """
    from ._engine_nb import checkerboard_pass

    s = _sources(srcs)
    code, geom, kinv, topk = geometry.arrays(s.shape[0])
    h, step, ig, mw, al, tc, tg, cw, ct, gs = _common(settings, code)
    ot = _NO_OTHER if other is None else np.ascontiguousarray(other, np.float32)
    if other is not None and (code != 0 or ot.shape != planes.shape):
        raise InputError("other (view propagation) needs a rectified geometry and a plane map of the same shape")
    nbrs = np.ascontiguousarray(settings.neighbours, np.int64)
    ref = np.ascontiguousarray(ref, np.float32)
    rc, sc = _codes(codes, ref, s.shape[0])
    dv0 = np.float32(0.5 * (hi - lo))
    pr = _prior(prior, ref, settings)
    for colour in (0, 1):
        checkerboard_pass(code, colour, ref, s, rc, sc, geom, kinv, topk, np.uint64(seed), np.uint64(view),
                          np.uint64(it), np.float32(lo), np.float32(hi), h, step, ig, mw, al, tc, tg, cw, ct, gs,
                          np.float32(settings.min_cos), nbrs,
                          ot, int(settings.n_refine), dv0, np.float32(1.0), np.float32(settings.levels), *pr, planes, costs)


def window_cost(ref: np.ndarray, srcs, geometry: Geometry, y: int, x: int, plane, *,
                settings: Settings = Settings(), codes=None) -> float:
    """Cost of one plane at one reference pixel (the kernel's own evaluation; for tests and for front ends
    that score a few hypotheses).

    Parameters
    ----------
    ref, srcs, geometry, settings, codes : as :func:`init_planes`.
    y, x : int
        Row and column of the reference pixel (inside the image).
    plane : array_like, shape (4,)
        ``(nx, ny, nz, value)``: unit normal and disparity (rectified) or depth (posed) at the pixel.

    Returns
    -------
    float
        The window cost as in :func:`plane_costs` (inf for a plane seen edge-on or behind the camera).

    Raises
    ------
    InputError
        As :func:`plane_costs`.
    """
    from ._engine_nb import plane_cost, window_buffers, window_setup

    s = _sources(srcs)
    code, geom, kinv, topk = geometry.arrays(s.shape[0])
    h, step, ig, mw, al, tc, tg, cw, ct, gs = _common(settings, code)
    ref = np.ascontiguousarray(ref, np.float32)
    rc, sc = _codes(codes, ref, s.shape[0])
    wbuf, cbuf = window_buffers(h, step)
    n, wsum = window_setup(ref, rc, int(y), int(x), h, step, ig, mw, wbuf, cbuf)
    p = np.asarray(plane, np.float32)
    return float(plane_cost(code, s, sc, geom, kinv, topk, wbuf, cbuf, n, wsum, p[0], p[1], p[2], p[3],
                            np.float32(x), np.float32(y), al, tc, tg, cw, ct, gs, np.empty(s.shape[0] + 8, np.float32),
                            np.float32(np.inf)))


def halve(img: np.ndarray, size: tuple[int, int] | None = None) -> np.ndarray:
    """An image at about half size by pixel-area averaging (``cv2.INTER_AREA``), float32.

    Parameters
    ----------
    img : numpy.ndarray, shape (H, W) or (H, W, C)
        The image.
    size : tuple of int, optional
        ``(width, height)`` of the result (e.g. that of a halved camera, :meth:`Camera.scaled`); default
        ``((W + 1) // 2, (H + 1) // 2)``.

    Returns
    -------
    numpy.ndarray, float32
    """
    import cv2

    h, w = img.shape[:2]
    wh = ((w + 1) // 2, (h + 1) // 2) if size is None else (int(size[0]), int(size[1]))
    return np.ascontiguousarray(cv2.resize(np.ascontiguousarray(img, np.float32), wh, interpolation=cv2.INTER_AREA),
                                dtype=np.float32)


def upsample_planes(planes: np.ndarray, shape: tuple[int, int], *, K_from=None, K_to=None) -> np.ndarray:
    """A plane map of a half-size view brought to the next size up.

    Rectified model (no ``K``): values are disparities; each pixel takes the plane of the coarse pixel that
    contains it, with its normal (slopes in (x, y, d) space do not change with the scale) and twice the
    coarse disparity at its position ``((x + 0.5) / 2 - 0.5, (y + 0.5) / 2 - 0.5)``.

    Homography model (``K_from``, ``K_to``: the intrinsics of the two sizes of one camera): values are
    depths; each pixel takes the plane of the nearest coarse pixel (the camera-frame normal is the same at
    every size) with that plane's depth along its own viewing ray, or the coarse depth where the plane is
    seen edge-on there.

    Parameters
    ----------
    planes : numpy.ndarray, float32, shape (h, w, 4)
        ``(nx, ny, nz, value)`` per pixel of the half-size view.
    shape : tuple of int
        ``(H, W)`` of the larger view, about ``(2 h, 2 w)`` (pixels beyond the coarse map take the last
        coarse row or column).
    K_from, K_to : array_like, shape (3, 3), optional
        Intrinsics of the coarse and of the larger view (homography model).

    Returns
    -------
    numpy.ndarray, float32, shape (H, W, 4)
        The larger plane map (disparities in its pixels, or depths).

    Raises
    ------
    InputError
        If only one of ``K_from`` and ``K_to`` is given.
    """
    if (K_from is None) != (K_to is None):
        raise InputError("upsample_planes takes both K_from and K_to (depth planes) or neither (disparity planes)")
    H, W = shape
    h, w = planes.shape[:2]
    if K_from is None:
        ys = np.minimum(np.arange(H) // 2, h - 1)
        xs = np.minimum(np.arange(W) // 2, w - 1)
        p = planes[ys[:, None], xs[None, :]]
        yc = ((np.arange(H, dtype=np.float32) + 0.5) / 2 - 0.5)[:, None] - ys[:, None]
        xc = ((np.arange(W, dtype=np.float32) + 0.5) / 2 - 0.5)[None, :] - xs[None, :]
        out = np.empty((H, W, 4), np.float32)
        out[:, :, :3] = p[:, :, :3]
        out[:, :, 3] = 2.0 * (p[:, :, 3] - (p[:, :, 0] * xc + p[:, :, 1] * yc) / p[:, :, 2])
        return out
    xs = np.clip(np.rint((np.arange(W) + 0.5) * (w / W) - 0.5), 0, w - 1).astype(np.int64)
    ys = np.clip(np.rint((np.arange(H) + 0.5) * (h / H) - 0.5), 0, h - 1).astype(np.int64)
    P = planes[ys[:, None], xs[None, :]].astype(np.float64)
    n = P[..., :3]
    ones = np.ones((H, W))
    ray_from = np.stack([np.broadcast_to(xs[None, :], (H, W)), np.broadcast_to(ys[:, None], (H, W)), ones], -1)
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    ray_to = np.stack([u, v, ones], -1)
    kf = np.linalg.inv(np.asarray(K_from, np.float64).reshape(3, 3))
    kt = np.linalg.inv(np.asarray(K_to, np.float64).reshape(3, 3))
    d0 = P[..., 3] * np.einsum("hwc,hwc->hw", n, ray_from @ kf.T)  # n . X0 of the coarse pixel's point
    den = np.einsum("hwc,hwc->hw", n, ray_to @ kt.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = d0 / den
    bad = ~((den < 0) & (d0 < 0) & np.isfinite(depth))
    depth[bad] = P[..., 3][bad]
    out = P.astype(np.float32)
    out[..., 3] = depth
    return out


def plane_values(planes: np.ndarray) -> np.ndarray:
    """The value channel (disparity or depth at each pixel) of a plane map.

    Parameters
    ----------
    planes : numpy.ndarray, shape (H, W, 4)
        ``(nx, ny, nz, value)`` per pixel.

    Returns
    -------
    numpy.ndarray, float32, shape (H, W)
        ``planes[:, :, 3]`` (a contiguous copy): disparities in pixels or depths in world units.
    """
    return np.ascontiguousarray(planes[:, :, 3], dtype=np.float32)


def disparity_planes(planes: np.ndarray) -> np.ndarray:
    """The slope form of a disparity plane map: ``d(x, y) = a x + b y + c`` (x = column, y = row).

    Parameters
    ----------
    planes : numpy.ndarray, float32, shape (H, W, 4)
        ``(nx, ny, nz, d)`` per pixel: unit normal in (x, y, disparity) space and the disparity at the pixel.

    Returns
    -------
    numpy.ndarray, float32, shape (H, W, 3)
        ``(a, b, c)`` per pixel with ``a = -nx / nz``, ``b = -ny / nz``; inf or NaN where ``nz = 0``.
    """
    H, W = planes.shape[:2]
    nz = planes[:, :, 2]
    a = -planes[:, :, 0] / nz
    b = -planes[:, :, 1] / nz
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    c = planes[:, :, 3] - a * xx - b * yy
    return np.ascontiguousarray(np.stack([a, b, c], axis=2), dtype=np.float32)


def fill_from_planes(planes: np.ndarray, valid: np.ndarray, *, lo: float | None = None,
                     hi: float | None = None, return_source: bool = False):
    """Dense disparity of a rectified plane map: valid pixels keep their disparity, each invalid pixel takes
    the lower of the disparities the nearest valid pixels to its left and to its right along the row predict
    there with their planes (Bleyer et al. 2011; one side only at the row ends).

    Parameters
    ----------
    planes : numpy.ndarray, float32, shape (H, W, 4)
        ``(nx, ny, nz, d)`` per pixel (see :func:`disparity_planes`).
    valid : numpy.ndarray, bool, shape (H, W)
        Pixels whose plane is trusted (e.g. those passing the left-right check).
    lo, hi : float, optional
        Clip the result to ``[lo, hi]`` (pixels) when given.
    return_source : bool
        Also return the column whose plane gave each pixel its value.

    Returns
    -------
    disparity : numpy.ndarray, float32, shape (H, W)
        Disparity in pixels; NaN on rows without a valid pixel.
    source : numpy.ndarray, int64, shape (H, W)
        Only with ``return_source``: the column of the plane used (the pixel's own column where valid or
        unfilled).

    Raises
    ------
    InputError
        If ``valid`` is not the plane map's size.
    """
    from ._engine_nb import fill_kernel

    v = np.ascontiguousarray(valid, dtype=np.bool_)
    if v.shape != planes.shape[:2]:
        raise InputError(f"valid must have the plane map's size {planes.shape[1]}x{planes.shape[0]}, "
                         f"got {v.shape[1] if v.ndim > 1 else v.shape}x{v.shape[0]}")
    out = np.where(v, planes[:, :, 3], np.float32(np.nan)).astype(np.float32)
    src = np.empty(v.shape, np.int64)
    fill_kernel(np.ascontiguousarray(planes, np.float32), np.zeros(9, np.float64), v, out, src)
    if lo is not None or hi is not None:
        np.clip(out, lo, hi, out=out)
    return (out, src) if return_source else out
