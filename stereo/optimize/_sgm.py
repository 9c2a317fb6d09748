"""Semi-global matching (Hirschmüller 2005, 2008) on any ``(H, W, D)`` cost volume.

H. Hirschmüller, "Accurate and efficient stereo processing by semi-global matching and mutual
information", CVPR 2005; "Stereo processing by semiglobal matching and mutual information", IEEE TPAMI
30(2), 2008.

For every path direction r the cost is aggregated along the path::

    L_r(p, d) = C(p, d) + min( L_r(p-r, d),
                               L_r(p-r, d-1) + P1,  L_r(p-r, d+1) + P1,
                               min_k L_r(p-r, k) + P2'(p, r) )  -  min_k L_r(p-r, k)

and ``S(p, d) = sum_r L_r(p, d)`` is returned. A path enters the image with ``L_r(p, d) = C(p, d)``
(every pixel whose predecessor p - r lies outside the image starts a path). Subtracting the minimum keeps
``L_r <= Cmax + P2``, hence ``S <= paths * (Cmax + P2)``, which must stay below 65536 so that L and S fit
uint16 (checked, with Cmax = the volume's maximum when a default penalty is derived, else 255; otherwise
an :class:`~stereo.errors.InputError` says how large P2 may be).

Directions: ``paths=4`` the horizontal and vertical ones; ``8`` adds the diagonals; ``16`` adds the
eight knight moves (+-1, +-2), (+-2, +-1). As in OpenCV's full two-pass mode, one pass walks the image top
to bottom and left to right and evaluates the directions that come from above or from the left; the second
pass does the same on the image rotated by 180 degrees. The two passes run on two threads, each writing
its own half of S, added at the end: the result is the same for any number of threads (integer sums).

Adaptive P2 (``guide`` given): the guide image ``I`` (gray, or RGB turned to luma) is rounded to 8 bits
and for a step from ``q = p - r`` to ``p``::

    P2'(p, r) = max(P1, floor(P2 / (1 + |I(p) - I(q)| / p2_gamma)))

i.e. the full P2 inside uniform regions and a penalty that falls like Hirschmüller's ``P2 / |dI|`` across
intensity edges (``p2_gamma`` intensity levels halve it), never below P1. ``guide=None``: constant P2.

Costs: uint8 volumes are used as they are. uint16 and float32 volumes are quantised to uint8 as
``q = clip(round((C - offset) * cost_scale), 0, 255)``: with ``cost_scale=None`` (the default)
``offset = min(C)`` and ``cost_scale = 255 / (max(C) - min(C))`` (a uint16 volume whose values are all
<= 255 is used with offset 0 and scale 1); with an explicit ``cost_scale`` the offset is 0 and values
outside [0, 255] are clipped. ``p1`` and ``p2`` are always in the units of the 8-bit costs the kernel
sees (for a uint8 volume, the volume's own units).

Default penalties (derived from the 8-bit cost range, ``R = max(q) - min(q)`` of the quantised volume,
at least 1): ``p1 = max(1, round(0.4 R))``, ``p2 = max(p1 + 1, round(1.2 R))``; e.g. a 7x9 census
volume (R = 62) gets P1 = 25, P2 = 74, the uint8 AD-census volume (R = 255) P1 = 102, P2 = 306 and the
presets' 5-bit AD-census volume (R = 31) P1 = 12, P2 = 37. The ratios were chosen on Middlebury v2
(Tsukuba, Venus, Teddy) for both costs and checked on the MiddEval3 quarter-size training scenes: the
optimum is broad (P1 = 0.35..0.5 R, P2 = 0.9..1.3 R within a few tenths of a percent of bad-1), so they
are not fitted to one scene.

Memory: the output S is ``H*W*D*2`` bytes; the two-thread mode needs a second buffer of the same size for
the rotated pass and, for volumes up to 256 MiB, a rotated copy of the uint8 volume (``H*W*D`` bytes:
the rotated pass then walks memory forwards, which is about 1.4x faster than through reversed indices).
When both do not fit in the available memory (``check_memory``) the passes run one after the other
into the one output (same result, one thread); when even S does not fit, the call is refused up front
with the estimate. There is no strip mode: SGM's vertical paths make strips approximate,
and S itself is the result. Scratch buffers (up to 256 MiB each) are kept between calls in the process's
arena (:mod:`stereo._arena`, freed when idle) so that repeated calls of one size do not pay page faults
again; ``out=`` reuses the output.

uint8 mode (:func:`sgm_disparities`, 4 paths): when ``2 * (max cost + P2) <= 255`` (e.g. the presets'
5-bit costs) and memory allows, both passes run in uint8 arithmetic and write uint8 per-pass sums (3 bytes
per entry with the rotated copy, against 4 for the uint16 halves). Nothing can overflow under that bound,
so the result is the uint16 kernel's, bit for bit.

Fused fast path (:func:`sgm_disparities`): when only disparities are wanted, the two pass halves are not
added into S; one row-parallel pass sums each row of S into a small buffer (W x D uint16, in cache) and
runs the left WTA (with uniqueness), the right-view WTA and the subpixel fits there. It returns exactly
(bit for bit) what ``sgm`` followed by ``wta``, ``wta_right`` and ``stereo.refine.subpixel`` /
``subpixel_right`` return, without writing S and reading it back four times. Both halves are then
scratch, kept between calls (up to 256 MiB each); the memory rule is the one of ``sgm``.

Two-stage sweeps (:func:`sgm_disparities`, 4 paths, at most 128 hypotheses, ``3 * (max cost + P2) <= 255``,
e.g. the presets' 5-bit costs with their default penalties): no rotated copy and no pass halves. One thread
sweeps the top half of the rows downwards while the other sweeps the bottom half upwards, each computing
both horizontal paths and its vertical path and writing their uint8 sum (one buffer of ``H*W*D`` bytes);
then each continues its vertical sweep into the other half, adds its path to that sum, which gives S one
row at a time, and decides the row's disparities (both views, subpixel, left-right check) while it is in
cache. The same integer sums, hence the same results bit for bit, in 2 bytes per entry (volume included)
instead of 4.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _arena, _validate
from .._validate import as_gray, as_image, check_choice, check_float, check_int, check_memory, check_volume
from .._parallel import row_threads, run_pair
from ..errors import InputError

__all__ = ["sgm", "sgm_disparities", "quantize_volume", "default_penalties", "P2_GAMMA"]

#: default intensity scale of the adaptive P2 (intensity levels of the guide that halve P2)
P2_GAMMA = 16.0

_SCRATCH_KEEP = 256 << 20
_scratch_lock = threading.Lock()


def quantize_volume(volume: np.ndarray, cost_scale: float | None = None) -> tuple[np.ndarray, float, float]:
    """The uint8 volume SGM works on (see the module docstring).

    Parameters
    ----------
    volume : (H, W, D) array
        uint8 (returned as is), uint16 (all values <= 255: cast) or float32 costs.
    cost_scale : float, optional
        ``q = clip(round(C * cost_scale), 0, 255)`` (offset 0); None = map [min, max] onto [0, 255].

    Returns
    -------
    q : (H, W, D) uint8
        The quantised volume.
    offset, scale : float
        ``q = round((C - offset) * scale)``.

    Raises
    ------
    InputError
        For a bad volume or a non-positive ``cost_scale``.
    """
    v = check_volume(volume)
    if v.dtype == np.uint8:
        return v, 0.0, 1.0
    if cost_scale is None:
        lo = float(v.min())
        hi = float(v.max())
        if v.dtype == np.uint16 and hi <= 255:
            return v.astype(np.uint8), 0.0, 1.0
        scale = 255.0 / (hi - lo) if hi > lo else 1.0
        offset = lo
    else:
        scale = check_float(cost_scale, "cost_scale", minimum=0, strict_min=True)
        offset = 0.0
    q = np.empty(v.shape, np.uint8)
    # in slabs to keep the float temporaries small
    step = max(1, (1 << 24) // max(1, v.shape[1] * v.shape[2]))
    for r0 in range(0, v.shape[0], step):
        t = (v[r0:r0 + step].astype(np.float32) - np.float32(offset)) * np.float32(scale)
        np.clip(np.rint(t), 0, 255, out=t)
        q[r0:r0 + step] = t
    return q, offset, scale


def default_penalties(cost_range: int) -> tuple[int, int]:
    """Default SGM penalties for an 8-bit cost range ``R`` (module docstring).

    Parameters
    ----------
    cost_range : int
        ``max(q) - min(q)`` of the quantised volume (values below 1 count as 1).

    Returns
    -------
    p1, p2 : int
        ``max(1, round(0.4 R))`` and ``max(p1 + 1, round(1.2 R))``.

    Examples
    --------
    >>> default_penalties(62)          # a 7x9 census volume
    (25, 74)
    """
    r = max(1, int(cost_range))
    p1 = max(1, int(round(r * 0.4)))
    p2 = max(p1 + 1, int(round(r * 1.2)))
    return p1, p2


def _min_max(q: np.ndarray) -> tuple[int, int]:
    """Minimum and maximum of a C-contiguous uint8 volume (two threads)."""
    from ._sgm_nb import row_min_max

    lo = np.empty(q.shape[0], np.uint8)
    hi = np.empty(q.shape[0], np.uint8)
    row_threads(row_min_max, q.shape[0], q.reshape(q.shape[0], -1), lo, hi)
    return int(lo.min()), int(hi.max())


def _p2_lut(p1: int, p2: int, gamma: float | None) -> np.ndarray:
    t = np.arange(256, dtype=np.float64)
    if gamma is None:
        lut = np.full(256, p2, dtype=np.float64)
    else:
        lut = np.floor(p2 / (1.0 + t / gamma))
    return np.maximum(lut, p1).astype(np.uint16)


def _guide_u8(guide: Any, shape: tuple[int, int]) -> np.ndarray:
    g = as_gray(as_image(guide, "guide"))
    if g.shape != shape:
        raise InputError(f"guide must have the volume's height and width {shape[1]}x{shape[0]}, "
                         f"got {g.shape[1]}x{g.shape[0]}")
    from ._sgm_nb import guide_u8

    out = np.empty(g.shape, np.uint8)
    guide_u8(g, out)
    return out


@dataclass
class _Plan:
    """The checked inputs of one SGM call and the choices made for them (shared by :func:`sgm` and
    :func:`sgm_disparities`).

    ``q``: the uint8 volume; ``qr``: its copy rotated by 180 degrees when the second pass walks a rotated
    copy, else None; ``guide``: the uint8 guide (zeros without one); ``lut``: P2 per guide difference;
    ``p1``, ``p2``, ``paths``: the penalties and directions; ``pad``: the kernels' padding value
    ``65535 - p1``; ``cmax``: an upper bound of the uint8 costs; ``extra``: bytes of the quantised copy;
    ``available``: bytes of memory available, read once for every choice of this call.
    """

    q: np.ndarray
    qr: np.ndarray | None
    guide: np.ndarray
    lut: np.ndarray
    p1: int
    p2: int
    paths: int
    pad: Any
    cmax: int
    extra: int
    available: int

    def fits(self, nbytes: float) -> bool:
        """Whether ``nbytes`` more fit in the memory available at the start of the call."""
        return nbytes <= self.available

    def two_threads(self) -> bool:
        """Whether both uint16 pass halves (two S-sized buffers) fit (the output is not touched yet, so the
        reading does not show it: ask for both halves)."""
        return self.fits(self.q.size * 4 + self.extra)


def _setup(volume: Any, paths: Any, p1: Any, p2: Any, guide: Any, p2_gamma: Any, cost_scale: Any,
           locked: bool = False, rotate: bool = True) -> _Plan:
    """Check the inputs of one SGM call and make its :class:`_Plan` (the rotated copy is made here because
    it yields the cost range on the way; ``rotate=False``: no copy, the cost range always read, so that
    ``cmax`` is the volume's maximum and the caller can choose the kernel by it)."""
    paths = check_int(paths, "paths")
    if paths not in (4, 8, 16):
        raise InputError(f"paths must be 4, 8 or 16, got {paths}")
    v = check_volume(volume)
    H, W, D = v.shape
    n = H * W * D
    extra = n if v.dtype != np.uint8 else 0
    available = _validate.available_memory()
    check_memory(n * 2 + extra, f"SGM over a {W}x{H}x{D} cost volume",
                 hint="reduce the number of disparities or the image size", available=available)
    q, _, _ = quantize_volume(v, cost_scale)
    qr = None
    if rotate and _rotate(n, extra, paths, available):
        qr, lo, cmax = _rotated(q, locked)  # the passes' rotated copy, and the cost range on the way
    elif p1 is None or p2 is None or not rotate:
        lo, cmax = _min_max(q)
    else:
        lo, cmax = 0, 255  # the bound below then holds for any uint8 costs, without a pass over the volume
    if p1 is None or p2 is None:
        d1, d2 = default_penalties(cmax - lo)
    else:
        d1 = d2 = 0
    p1 = d1 if p1 is None else check_int(p1, "p1", minimum=0)
    p2 = d2 if p2 is None else check_int(p2, "p2", minimum=0)
    p2 = max(p2, p1)
    limit = 65535 // paths - cmax
    if p2 > limit:
        raise InputError(f"p2 must be at most {limit} for {paths} paths and costs up to {cmax} "
                         f"(paths * (max cost + p2) must fit 16 bits), got {p2}")
    if guide is None:
        g = np.zeros((H, W), np.uint8)
        lut = _p2_lut(p1, p2, None)
    else:
        g = _guide_u8(guide, (H, W))
        gamma = check_float(p2_gamma, "p2_gamma", minimum=0, strict_min=True)
        lut = _p2_lut(p1, p2, gamma)
    return _Plan(q=q, qr=qr, guide=g, lut=lut, p1=p1, p2=p2, paths=paths, pad=np.uint16(65535 - p1), cmax=cmax,
                 extra=extra, available=available)


def _rotate(n: int, extra: int, paths: int, available: int) -> bool:
    """Whether the second pass walks a rotated copy of the volume (the fast path, one more volume of
    memory): up to 256 MiB while memory allows; with 4 paths whenever the uint8 halves and the copy fit."""
    return (paths == 4 and 3 * n + extra <= available) or (n <= _SCRATCH_KEEP and n * 5 <= available)


def _rotated(q: np.ndarray, locked: bool) -> tuple[np.ndarray, int, int]:
    """``(q rotated by 180 degrees in the image plane, min(q), max(q))``, on two threads."""
    from ._sgm_nb import rotate_rows

    qr = _cached("rot", q.shape, locked, np.uint8)
    lo = np.empty(q.shape[0], np.uint8)
    hi = np.empty(q.shape[0], np.uint8)
    row_threads(rotate_rows, q.shape[0], q, qr, lo, hi)
    return qr, int(lo.min()), int(hi.max())


def _cached(key: str, shape: tuple, locked: bool, dtype=np.uint16) -> np.ndarray:
    """The scratch buffer ``key`` of the last call (:mod:`stereo._arena`, so its pages are not faulted in
    again) when it fits, else a new one; only while holding the lock (the caller then gives it back)."""
    if locked:
        return _arena.take("sgm." + key, shape, dtype)
    return np.empty(shape, dtype)


def _keep(key: str, buf: np.ndarray, locked: bool) -> None:
    if locked and buf.nbytes <= _SCRATCH_KEEP:
        _arena.give("sgm." + key, buf)


def sgm(volume: Any, *, paths: int = 8, p1: int | None = None, p2: int | None = None, guide: Any = None,
        p2_gamma: float = P2_GAMMA, cost_scale: float | None = None, out: np.ndarray | None = None) -> np.ndarray:
    """Semi-global aggregation of a cost volume: the summed path costs ``S``.

    Labels are then ``wta(S)``; ``S`` is itself a cost volume (lower = better) usable by any optimiser. When
    only disparities are wanted, :func:`sgm_disparities` gives the same result faster.

    Parameters
    ----------
    volume : (H, W, D) array
        Cost volume, lower = better (uint8, uint16 or float32 kept, other numeric dtypes converted to
        float32; float costs must be finite).
    paths : {4, 8, 16}, default 8
        Path directions (module docstring).
    p1, p2 : int, optional
        Penalties for a disparity change of 1 and of more than 1, in the units of the 8-bit costs the kernel
        sees; None = derived from the cost range (:func:`default_penalties`). ``p2`` is raised to ``p1`` if
        smaller; ``paths * (Cmax + P2)`` must stay below 65536.
    guide : (H, W) or (H, W, 3) array, optional
        Image in [0, 255] (rounded to 8-bit luma) that adapts P2 to its gradient along each path; None =
        constant P2.
    p2_gamma : float, default P2_GAMMA
        Guide intensity difference that halves P2 (only with ``guide``).
    cost_scale : float, optional
        Quantisation of non-uint8 volumes, ``q = clip(round(C * cost_scale), 0, 255)``; None = map
        [min, max] onto [0, 255].
    out : (H, W, D) uint16 array, optional
        A writeable C-contiguous array to write S into (returned).

    Returns
    -------
    (H, W, D) uint16
        ``S = sum_r L_r``, at most ``paths * (Cmax + P2) < 65536``.

    Raises
    ------
    InputError
        For a bad volume, guide, penalties that could overflow uint16 (saying how large P2 may be) or a bad
        ``out``.
    ResourceError
        When S does not fit in the available memory.
    """
    locked = _scratch_lock.acquire(blocking=False)
    try:
        plan = _setup(volume, paths, p1, p2, guide, p2_gamma, cost_scale, locked)
        q, qr, g, lut, p1, paths, pad = plan.q, plan.qr, plan.guide, plan.lut, plan.p1, plan.paths, plan.pad
        shape = q.shape
        if out is None:
            S0 = np.empty(shape, np.uint16)
        else:
            if not (isinstance(out, np.ndarray) and out.dtype == np.uint16 and out.shape == shape
                    and out.flags.c_contiguous and out.flags.writeable):
                raise InputError(f"out must be a writeable C-contiguous uint16 array of shape {shape}, got "
                                 f"{getattr(out, 'dtype', type(out).__name__)} {getattr(out, 'shape', '')}")
            S0 = out
        if plan.two_threads():
            S1 = _cached("S1", shape, locked)
            _two_passes(q, qr, g, lut, p1, paths, S0, S1, pad)
            np.add(S0, S1[::-1, ::-1] if qr is not None else S1, out=S0)  # bounded: paths * (Cmax + P2) < 65536
            _keep("S1", S1, locked)
        else:
            qr = None  # not used: the passes run through reversed indices
            _sequential_passes(q, g, lut, p1, paths, S0, pad, locked)
        if qr is not None:
            _keep("rot", qr, locked)
    finally:
        if locked:
            _scratch_lock.release()
    return S0


def _two_passes(q, qr, g, lut, p1, paths, S0, S1, pad, narrow=False) -> None:
    """Pass 1 (top-left to bottom-right) into S0 and pass 2 into S1, on two threads when numba may use two
    (the kernel releases the GIL).

    Pass 2 is pass 1 on the volume and guide rotated by 180 degrees: on the rotated copy ``qr`` when given
    (S1 then holds its path costs in the rotated frame), else through reversed indices (S1 in the image
    frame; slower, no copy). Each pass owns its output, so the result does not depend on the number of
    threads. Python threads rather than a numba parallel loop: the large pass kernel is compiled once, not
    again inside a parallel region (seconds of first-run time). ``narrow``: the uint8 kernel of 4 paths
    (the caller checked its bound; it needs ``qr``)."""
    from . import _sgm_nb as k

    pass_fn = k.sgm_pass4_u8 if narrow else k.sgm_pass
    gr = None if qr is None else np.ascontiguousarray(g[::-1, ::-1])

    def second():
        if qr is None:
            k.sgm_pass_general(q, g, lut, p1, paths, True, S1, False, pad)
        else:
            pass_fn(qr, gr, lut, p1, paths, S1, pad)

    run_pair(lambda: pass_fn(q, g, lut, p1, paths, S0, pad), second)


def _sequential_passes(q, g, lut, p1, paths, S, pad, locked) -> None:
    """Both passes into one output in the image frame (the second adds): half the memory, no rotated
    copy, one thread. For when memory is short: the other scratch buffers are dropped, not kept."""
    from . import _sgm_nb as k

    if locked:
        _arena.release()
    k.sgm_pass_general(q, g, lut, p1, paths, False, S, False, pad)
    k.sgm_pass_general(q, g, lut, p1, paths, True, S, True, pad)


def _split(plan: _Plan) -> bool:
    """Whether :func:`sgm_disparities` runs the two-stage 4-path sweeps (:func:`_split_sweeps`): 4 paths, at
    most 128 hypotheses, ``3 * (max cost + P2) <= 255`` (the sum of three path costs fits uint8) and memory
    for one uint8 buffer of the volume's size."""
    D = plan.q.shape[2]
    return (plan.paths == 4 and D <= 128 and 3 * (plan.cmax + plan.p2) <= 255
            and plan.fits(plan.q.size + plan.extra))


def _sweep_scratch(W: int, D: int, pad) -> tuple:
    """Scratch of one vertical sweep of :func:`_split_sweeps`, carved from one NumPy allocation at staggered
    offsets (each part starts 576 bytes past a page boundary of its own, apart from the others): the
    previous- and current-row path buffers ``P``, ``Q`` ((W + 4, D + 2) uint8, zero with d = -1 and d = D set
    to ``pad``: the zero state of a sweep) and their minima ``MP``, ``MQ`` (zero), the two horizontal paths'
    vectors ``A``, ``B``, ``A2``, ``B2`` (D + 2, ends ``pad``), uint8 rows ``T``, ``U`` (W, D), ``Z`` (D zeros), a
    uint16 row ``R`` (W, D), ``lane`` = 0 .. D - 1 as uint16 (loaded by the kernels: a vector of 64-bit ``d``
    truncated in a d-loop is slow) and a uint16 ``best`` of ``diagonal_scratch(W, D)`` entries for the right
    view. :func:`_sgm_nb.sgm4_u8_sweep_first` takes the first eleven, :func:`_sgm_nb.sgm4_u8_sweep_second` the
    first four and the last three.

    With separately allocated buffers their placement was left to the allocator, and at unlucky distances
    (equal low 12 address bits of a load and an earlier store) the d-loops ran 6-20x slower. Carved here
    rather than in the kernels (as before): there, the arrays' ``view`` and ``reshape`` made the optimiser's
    first-run compile take about 12 CPU seconds instead of 7."""
    from ._sgm_nb import diagonal_scratch

    n = (W + 4) * (D + 2)
    page = ((n + 4095) // 4096) * 4096
    rpage = ((2 * W * D + 4095) // 4096) * 4096
    step = page + 576
    o = 6 * step + rpage + 576  # lane, then U one part later, then best two parts later
    buf = np.zeros(o + 4 * step + 64, np.uint8)
    P = buf[0:n].reshape(W + 4, D + 2)
    Q = buf[step:step + n].reshape(W + 4, D + 2)
    T = buf[2 * step:2 * step + W * D].reshape(W, D)
    # D <= 128 on this path: the four vectors and Z fit in one part of at least 4672 bytes
    A, B, A2, B2 = (buf[3 * step + 1152 * i:3 * step + 1152 * i + D + 2] for i in range(4))
    Z = buf[3 * step + 4608 - D:3 * step + 4608]
    MP = buf[4 * step:4 * step + W + 4]
    MQ = buf[5 * step:5 * step + W + 4]
    R = buf[6 * step:6 * step + 2 * W * D].view(np.uint16).reshape(W, D)
    lane = buf[o:o + 2 * D].view(np.uint16)
    lane[:] = np.arange(D, dtype=np.uint16)
    U = buf[o + step:o + step + W * D].reshape(W, D)
    # fits: 2 * step >= 2 * (W + 4) * (D + 2) >= 2 * diagonal_scratch(W, D) = 2 * (3 W + 2 D) bytes
    best = buf[o + 2 * step:o + 2 * step + 2 * diagonal_scratch(W, D)].view(np.uint16)
    for b in (P, Q):
        b[:, 0] = pad
        b[:, D + 1] = pad
    for b in (A, B, A2, B2):
        b[0] = pad
        b[D + 1] = pad
    return P, MP, Q, MQ, A, B, T, A2, B2, U, Z, R, lane, best


def _split_sweeps(q, g, lut, p1, X, pad, factor, md, method, right, lr_max, out_l, out_r, conf) -> None:
    """4-path SGM and the fused disparity decisions in two stages of two threads, without a rotated copy and
    without writing the two pass halves (the volume is read twice, ``X`` written once and read once).

    The top half of the rows is swept top to bottom by one thread while the other sweeps the bottom half
    bottom to top; for each row both compute the horizontal paths (both directions) and their own vertical
    path, and write the sum of these three into ``X`` (:func:`_sgm_nb.sgm4_u8_sweep_first`). Then each thread
    continues its vertical sweep into the other half, where ``X`` lacks only that path: adding it gives S row
    by row, and the row's disparities are decided while it is in cache
    (:func:`_sgm_nb.sgm4_u8_sweep_second`). Integer sums of the same path costs as the two-pass kernels:
    the same S, hence the same disparities bit for bit, for any number of threads (with one thread the four
    parts run in order)."""
    from . import _sgm_nb as k

    H, W, D = q.shape
    h = H // 2
    sa = _sweep_scratch(W, D, pad)
    sb = _sweep_scratch(W, D, pad)
    run_pair(lambda: k.sgm4_u8_sweep_first(q, g, lut, p1, 0, h, 1, X, *sa[:11]),
             lambda: k.sgm4_u8_sweep_first(q, g, lut, p1, H - 1, H - h, -1, X, *sb[:11]))
    # each sweep's path costs of its last row are in P after an even number of rows, else in Q
    sa = _continue(sa, h)
    sb = _continue(sb, H - h)
    tail = (factor, md, method, right, lr_max, out_l, out_r, conf)
    run_pair(lambda: k.sgm4_u8_sweep_second(q, g, lut, p1, h, H - h, 1, X, *sa[:4], *sa[11:], *tail),
             lambda: k.sgm4_u8_sweep_second(q, g, lut, p1, h - 1, h, -1, X, *sb[:4], *sb[11:], *tail))


def _continue(scratch: tuple, rows: int) -> tuple:
    """The scratch of :func:`_sweep_scratch` after a kernel swept ``rows`` rows with it: the kernels swap the
    roles of ``P, MP`` (the previous row) and ``Q, MQ`` after each row, so after an odd count the state to
    continue from is in ``Q, MQ``."""
    P, MP, Q, MQ = scratch[:4]
    return (Q, MQ, P, MP) + scratch[4:] if rows % 2 else scratch


def sgm_disparities(volume: Any, *, paths: int = 8, p1: int | None = None, p2: int | None = None,
                    guide: Any = None, p2_gamma: float = P2_GAMMA, cost_scale: float | None = None,
                    uniqueness: float = 0.0, min_disp: int = 0, subpixel: str | None = "equiangular",
                    right: bool = True, lr_max_diff: float | None = None,
                    measures_out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """SGM disparities of the left and right views, without materialising the aggregated volume.

    Equal bit for bit to the modular chain::

        S = sgm(volume, paths=..., p1=..., p2=..., guide=..., p2_gamma=..., cost_scale=...)
        disp_left = stereo.refine.subpixel(S, wta(S, uniqueness=uniqueness), method=subpixel, min_disp=min_disp)
        disp_right = stereo.refine.subpixel_right(S, wta_right(S, min_disp=min_disp), method=subpixel,
                                                  min_disp=min_disp)

    Parameters
    ----------
    volume : (H, W, D) array
        Cost volume, lower = better (uint8, uint16 or float32 kept, other numeric dtypes converted to
        float32; float costs must be finite).
    paths, p1, p2, guide, p2_gamma, cost_scale
        As for :func:`sgm`.
    uniqueness : float, default 0
        Percent in [0, 100]: keep a label only when the runner-up outside ``k*-1 .. k*+1`` is more than
        ``uniqueness`` % worse (module docstring); 0 disables the test.
        Applies to the left view only (the right view is used for the left-right check).
    min_disp : int, default 0
        Disparity of hypothesis 0 (the volume does not know it).
    subpixel : {"parabola", "equiangular"} or None, default "equiangular"
        Subpixel fit (:data:`stereo._nbmath.SUBPIXEL_METHODS`); None = integer disparities
        ``min_disp + label``.
    right : bool, default True
        Also return the right view's map.
    lr_max_diff : float, optional
        With ``right``: the left map comes back left-right checked, equal to
        ``stereo.refine.lr_check(disp_left, disp_right, max_diff=lr_max_diff)`` (each row checked while it is
        in cache); the right map is returned unchanged.
    measures_out : (H, W, 3) float32 array, optional
        C-contiguous; receives per pixel, in the units of the aggregated cost S, the best sum ``S(k*)``, the
        best sum outside ``k*-1 .. k*+1`` (the second peak of Hu & Mordohai's PKRN; NaN when the range has no
        such hypothesis) and the curvature ``S(k*-1) - 2 S(k*) + S(k*+1)`` (NaN at the ends of the range):
        the inputs of :mod:`stereo.refine.confidence`. Written by the fused pass (no aggregated volume is
        kept); without it the pass does no extra work.

    Returns
    -------
    disp_left : (H, W) float32
        Left disparities in pixels, NaN = invalid.
    disp_right : (H, W) float32 or None
        Right-view disparities (NaN = invalid), None when ``right`` is false.

    Raises
    ------
    InputError
        As :func:`sgm`, plus more than 65535 hypotheses, an unknown subpixel method or ``lr_max_diff`` without
        ``right``.
    ResourceError
        When the aggregation buffers do not fit in the available memory.
    """
    from .._nbmath import SUBPIXEL_METHODS
    from . import _sgm_nb as k
    from ._wta import _factor

    factor = _factor(uniqueness)
    md = check_int(min_disp, "min_disp", minimum=0)
    method = -1 if subpixel is None else check_choice(subpixel, "subpixel method", SUBPIXEL_METHODS)
    right = bool(right)
    if lr_max_diff is None:
        lr_max = np.float32(-1.0)
    else:
        if not right:
            raise InputError("lr_max_diff needs right=True (the check compares the two views)")
        lr_max = np.float32(check_float(lr_max_diff, "lr_max_diff", minimum=0.0))
    locked = _scratch_lock.acquire(blocking=False)
    try:
        plan = _setup(volume, paths, p1, p2, guide, p2_gamma, cost_scale, locked, rotate=False)
        q, g, lut, p1, paths, pad = plan.q, plan.guide, plan.lut, plan.p1, plan.paths, plan.pad
        shape = q.shape
        H, W, D = shape
        if D > 65535:  # the kernel keeps right-view labels in uint16
            raise InputError(f"the number of hypotheses must be at most 65535 for sgm_disparities, got {D}")
        out_l = np.empty((H, W), np.float32)
        out_r = np.empty((H, W), np.float32) if right else out_l  # not written when right is false
        if measures_out is None:
            conf = np.empty((0, 0, 3), np.float32)
        else:
            conf = measures_out
            if not (isinstance(conf, np.ndarray) and conf.dtype == np.float32 and conf.shape == (H, W, 3)
                    and conf.flags.c_contiguous):
                raise InputError(f"measures_out must be a C-contiguous float32 array of shape {(H, W, 3)}")
        if _split(plan):
            X = _cached("S0", shape, locked, np.uint8)
            _split_sweeps(q, g, lut, p1, X, np.uint8(255 - p1), factor, md, method, right, lr_max, out_l, out_r,
                          conf)
            _keep("S0", X, locked)
            return out_l, (out_r if right else None)
        qr = None
        if _rotate(q.size, plan.extra, paths, plan.available):
            qr, _, _ = _rotated(q, locked)
        # 4 paths with small costs and penalties: uint8 passes on the rotated copy (the same results, see
        # _sgm_nb.sgm_pass4_u8); with two uint8 halves that is 3 bytes per entry against the uint16 halves' 4
        narrow = qr is not None and paths == 4 and 2 * (plan.cmax + plan.p2) <= 255
        two = narrow or plan.two_threads()
        if narrow:
            S0 = _cached("S0", shape, locked, np.uint8)
            S1 = _cached("S1", shape, locked, np.uint8)
            _two_passes(q, qr, g, lut, p1, paths, S0, S1, np.uint8(255 - p1), narrow=True)
        elif two:
            S0 = _cached("S0", shape, locked)
            S1 = _cached("S1", shape, locked)
            _two_passes(q, qr, g, lut, p1, paths, S0, S1, pad)
        else:
            S0 = _cached("S0", shape, locked)
            S1 = S0  # read with weight 0 by the fused pass
            qr = None  # not used: the passes run through reversed indices
            _sequential_passes(q, g, lut, p1, paths, S0, pad, locked)
        fused = k.fused_disparities_packed if narrow and D <= 128 else k.fused_disparities
        row_threads(fused, H, S0, S1, two, qr is not None, factor, md, method, right, lr_max, out_l, out_r, conf)
        _keep("S0", S0, locked)
        if two:
            _keep("S1", S1, locked)
        if qr is not None:
            _keep("rot", qr, locked)
    finally:
        if locked:
            _scratch_lock.release()
    return out_l, (out_r if right else None)
