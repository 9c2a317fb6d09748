"""Numba kernels of the slanted-plane engine; see :mod:`stereo.planes` for the method and the entry points.

A plane hypothesis at a reference pixel ``(y, x)`` is four float32 numbers ``(nx, ny, nz, v)``: a unit
normal and the plane's value at that pixel (disparity for ``RECTIFIED``, camera depth for ``HOMOGRAPHY``).
What differs between the two geometries is confined to three device functions, each branching once on the
model code: :func:`_transfer` (the value of a plane at another pixel of the same view), :func:`_faces`
(whether a normal faces the camera) and the window mapping inside :func:`_plane_cost` (a disparity shift
along the row, or a plane-induced homography into every source view). Everything else (counter-based
random numbers, random planes, perturbations, red-black checkerboard passes, bilinear sampling, the
adaptive-support-weight window) is shared.

Features: ``(H, W, 4)`` float32 per view, channels R, G, B and the horizontal gray gradient
(:func:`stereo.planes.engine.features`). Window buffers (:func:`window_buffers`, one pair per thread):
``wbuf`` float32 rows qx, qy, weight, the reference features (4) and the weight class; ``cbuf`` uint64
rows: the census code of each sample and its edge mask (:func:`stereo.costs.census.census_edge_mask`; all
ones without masks). The census term's Hamming distance counts the differing bits inside the mask once and
those outside it (from neighbours across a colour edge) ``CENSUS_EDGE_SHARE`` times.
"""

import math

import numba as nb
import numpy as np

from stereo._config import JIT, PJIT
from stereo._nbmath import popcount64

RECTIFIED = 0
HOMOGRAPHY = 1

# ---------------------------------------------------------------------------------------------------------
# counter-based random numbers: a pure function of (seed, view, iteration, pixel, draw), so results do not
# depend on which thread handles which pixel, nor in which order
# ---------------------------------------------------------------------------------------------------------

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@nb.njit(**JIT)
def _mix(z):
    """splitmix64 finaliser (Steele, Lea & Flood, OOPSLA 2014) of a uint64."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@nb.njit(**JIT)
def pixel_key(seed, view, it, pix):
    """uint64 key of one pixel visit: hash of the seed, view number, iteration number and pixel index."""
    k = _mix(np.uint64(seed) + _GOLDEN)
    k = _mix(k ^ (np.uint64(view) * _M1 + np.uint64(1)))
    k = _mix(k ^ (np.uint64(it) * _M2 + np.uint64(7)))
    return _mix(k ^ (np.uint64(pix) * _GOLDEN + np.uint64(3)))


@nb.njit(**JIT)
def uniform(key, draw):
    """Draw number ``draw`` of the stream ``key``: a float in [0, 1) with 24 random bits."""
    z = _mix(key + (np.uint64(draw) + np.uint64(1)) * _GOLDEN)
    return np.float32(z >> np.uint64(40)) * np.float32(1.0 / 16777216.0)


# ---------------------------------------------------------------------------------------------------------
# model-specific device functions (branch once on the model code)
# ---------------------------------------------------------------------------------------------------------


@nb.njit(**JIT)
def _dot_ray(model, kinv, nx, ny, nz, x, y):
    """``n . ray(x, y)``: the viewing ray is ``(0, 0, -1)`` in disparity space (RECTIFIED) and
    ``K^-1 (x, y, 1)`` in the camera frame (HOMOGRAPHY)."""
    if model == RECTIFIED:
        return -nz
    rx = kinv[0] * x + kinv[1] * y + kinv[2]
    ry = kinv[3] * x + kinv[4] * y + kinv[5]
    rz = kinv[6] * x + kinv[7] * y + kinv[8]
    return nx * rx + ny * ry + nz * rz


@nb.njit(**JIT)
def _faces(model, kinv, nx, ny, nz, x, y, min_cos):
    """Whether a unit normal faces the camera at pixel (x, y): ``n . ray < -min_cos * |ray|``."""
    d = _dot_ray(model, kinv, nx, ny, nz, x, y)
    if model == RECTIFIED:
        return d < -min_cos
    rx = kinv[0] * x + kinv[1] * y + kinv[2]
    ry = kinv[3] * x + kinv[4] * y + kinv[5]
    rz = kinv[6] * x + kinv[7] * y + kinv[8]
    return d < -min_cos * math.sqrt(rx * rx + ry * ry + rz * rz)


@nb.njit(**JIT)
def _transfer(model, kinv, nx, ny, nz, v, x0, y0, x, y):
    """Value at pixel (x, y) of the plane with normal n and value v at pixel (x0, y0); NaN if the plane is
    seen edge-on or from behind there.

    RECTIFIED: ``d(x, y) = v - (nx (x - x0) + ny (y - y0)) / nz``. HOMOGRAPHY: the plane through
    ``X0 = v K^-1 (x0, y0, 1)`` with normal n meets the ray ``K^-1 (x, y, 1)`` at depth
    ``(n . X0) / (n . K^-1 (x, y, 1))``."""
    if model == RECTIFIED:
        if nz <= 0.0:
            return np.float32(np.nan)
        return np.float32(v - (nx * (x - x0) + ny * (y - y0)) / nz)
    d0 = v * _dot_ray(model, kinv, nx, ny, nz, x0, y0)
    den = _dot_ray(model, kinv, nx, ny, nz, x, y)
    if den >= 0.0 or d0 >= 0.0:
        return np.float32(np.nan)
    return np.float32(d0 / den)


# ---------------------------------------------------------------------------------------------------------
# shared device functions: random planes, perturbation, sampling, the window
# ---------------------------------------------------------------------------------------------------------


@nb.njit(**JIT)
def random_normal(key, draw, model, kinv, x, y, min_cos):
    """A unit normal uniform on the sphere (draws ``draw``, ``draw + 1``), flipped to face the camera;
    tilted toward the viewing ray until it faces it by ``min_cos``. Returns (nx, ny, nz)."""
    z = np.float32(2.0) * uniform(key, draw) - np.float32(1.0)
    phi = np.float32(2.0 * math.pi) * uniform(key, draw + 1)
    r = math.sqrt(max(0.0, 1.0 - z * z))
    nx = np.float32(r * math.cos(phi))
    ny = np.float32(r * math.sin(phi))
    nz = np.float32(z)
    if _dot_ray(model, kinv, nx, ny, nz, x, y) > 0.0:
        nx, ny, nz = -nx, -ny, -nz
    return _face_camera(model, kinv, nx, ny, nz, x, y, min_cos)


@nb.njit(**JIT)
def _face_camera(model, kinv, nx, ny, nz, x, y, min_cos):
    """Blend a unit normal with the reversed viewing ray until it faces the camera by ``min_cos``."""
    if _faces(model, kinv, nx, ny, nz, x, y, min_cos):
        return nx, ny, nz
    if model == RECTIFIED:
        rx, ry, rz = np.float32(0.0), np.float32(0.0), np.float32(-1.0)
    else:
        rx = kinv[0] * x + kinv[1] * y + kinv[2]
        ry = kinv[3] * x + kinv[4] * y + kinv[5]
        rz = kinv[6] * x + kinv[7] * y + kinv[8]
        rn = math.sqrt(rx * rx + ry * ry + rz * rz)
        rx, ry, rz = rx / rn, ry / rn, rz / rn
    for _ in range(8):
        nx = np.float32(0.5 * nx - 0.5 * rx)
        ny = np.float32(0.5 * ny - 0.5 * ry)
        nz = np.float32(0.5 * nz - 0.5 * rz)
        s = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = np.float32(nx / s), np.float32(ny / s), np.float32(nz / s)
        if _faces(model, kinv, nx, ny, nz, x, y, min_cos):
            break
    return nx, ny, nz


@nb.njit(**JIT)
def perturb(key, draw, model, kinv, x, y, nx, ny, nz, v, dv, dn, lo, hi, min_cos):
    """Bleyer et al.'s plane refinement step: ``v + U(-dv, dv)`` clipped to [lo, hi] and
    ``normalise(n + U(-dn, dn)^3)``, kept facing the camera (draws ``draw .. draw + 3``).
    Returns (nx, ny, nz, v)."""
    v2 = v + dv * (np.float32(2.0) * uniform(key, draw) - np.float32(1.0))
    v2 = min(max(v2, lo), hi)
    px = nx + dn * (np.float32(2.0) * uniform(key, draw + 1) - np.float32(1.0))
    py = ny + dn * (np.float32(2.0) * uniform(key, draw + 2) - np.float32(1.0))
    pz = nz + dn * (np.float32(2.0) * uniform(key, draw + 3) - np.float32(1.0))
    s = math.sqrt(px * px + py * py + pz * pz)
    if s < 1e-6:
        px, py, pz, s = nx, ny, nz, np.float32(1.0)
    px, py, pz = np.float32(px / s), np.float32(py / s), np.float32(pz / s)
    if not _faces(model, kinv, px, py, pz, x, y, min_cos):
        px, py, pz = _face_camera(model, kinv, px, py, pz, x, y, min_cos)
    return px, py, pz, np.float32(v2)


#: weight classes of the window samples: class ``min(int(2 e), NCLASS - 1)`` for the weight ``exp(-e)``
NCLASS = 16


@nb.njit(**JIT)
def window_buffers(h, step):
    """Per-thread window buffers for half-size ``h`` and sampling ``step``: ``wbuf`` float32 ``(2 m, 8)`` and
    ``cbuf`` uint64 ``(2 m + NCLASS + 1, 2)`` with ``m`` the most samples a window can have (the second halves
    and the tail are working space of :func:`window_setup`)."""
    m = ((2 * h) // step + 1) ** 2
    return np.empty((2 * m, 8), np.float32), np.empty((2 * m + NCLASS + 1, 2), np.uint64)


@nb.njit(**JIT)
def window_setup(ref, rcodes, y, x, h, step, inv_gamma, min_w, wbuf, cbuf):
    """Fill ``wbuf`` with the window samples of reference pixel (y, x): offsets ``-h, -h + step, ... <= h``
    in both directions, clipped at the image; per sample qx, qy, the Yoon-Kweon weight
    ``exp(-|I_p - I_q|_1 / gamma)`` and the four reference features; samples with a weight below ``min_w``
    are left out (their share of the cost is negligible). ``rcodes``: (H, W, 2) uint64 census codes and
    edge masks of the reference view (an empty (0, 0, 2) array when the census term is off); each sample's
    pair goes to ``cbuf``.
    Buffers from :func:`window_buffers`.

    The samples are ordered heaviest first (by weight class, window order within a class), so that a
    candidate plane's partial cost reaches the bound of an early stop sooner; the cost is the same sum.
    Returns (count, sum of weights)."""
    H, W, _ = ref.shape
    m = wbuf.shape[0] // 2
    use_codes = rcodes.shape[0] == H
    c0 = ref[y, x, 0]
    c1 = ref[y, x, 1]
    c2 = ref[y, x, 2]
    cnt = cbuf[2 * m:, 0]
    for k in range(NCLASS + 1):
        cnt[k] = 0
    n = 0
    wsum = np.float32(0.0)
    for dy in range(-h, h + 1, step):
        qy = y + dy
        if qy < 0 or qy >= H:
            continue
        for dx in range(-h, h + 1, step):
            qx = x + dx
            if qx < 0 or qx >= W:
                continue
            f0 = ref[qy, qx, 0]
            f1 = ref[qy, qx, 1]
            f2 = ref[qy, qx, 2]
            e = (abs(f0 - c0) + abs(f1 - c1) + abs(f2 - c2)) * inv_gamma
            wgt = np.float32(math.exp(-e))
            keep = wgt >= min_w  # written anyway and overwritten by the next sample if dropped: no branch
            j = m + n
            wbuf[j, 0] = qx
            wbuf[j, 1] = qy
            wbuf[j, 2] = wgt
            wbuf[j, 3] = f0
            wbuf[j, 4] = f1
            wbuf[j, 5] = f2
            wbuf[j, 6] = ref[qy, qx, 3]
            cls = min(np.uint64(e * np.float32(2.0)), np.uint64(NCLASS - 1))
            wbuf[j, 7] = np.float32(cls)
            cnt[cls + np.uint64(1)] += np.uint64(keep)
            if use_codes:
                cbuf[j, 0] = rcodes[qy, qx, 0]
                cbuf[j, 1] = rcodes[qy, qx, 1]
            wsum += wgt * np.float32(keep)
            n += np.int64(keep)
    for k in range(NCLASS):  # counting sort by class: cnt[k] = first slot of class k
        cnt[k + 1] += cnt[k]
    for j in range(m, m + n):
        cls = np.uint64(wbuf[j, 7])
        d = cnt[cls]
        cnt[cls] = d + np.uint64(1)
        for k in range(8):
            wbuf[d, k] = wbuf[j, k]
        cbuf[d, 0] = cbuf[j, 0]
        cbuf[d, 1] = cbuf[j, 1]
    return n, wsum


#: share of a differing census bit from across a colour edge (outside the edge mask). Middlebury v2 avg9 of
#: the pair preset: 5.47 with every bit counted fully (1), 4.82 with those bits dropped (0), 4.92 at half;
#: dropping them loses MiddEval3 (10.80 against 10.14) and KITTI (4.98 against 4.34), half does not
#: (10.11, 4.48): see docs/methods.md
CENSUS_EDGE_SHARE = 0.5


@nb.njit(inline="always", **JIT)
def _hamming(x, mask):
    """Weighted Hamming distance of the differing bits ``x``: once inside ``mask``, ``CENSUS_EDGE_SHARE``
    times outside it (exact: with a full mask it is ``popcount(x)``)."""
    return (np.float32(popcount64(x & mask)) + np.float32(CENSUS_EDGE_SHARE) * np.float32(popcount64(x & ~mask)))


@nb.njit(**JIT)
def _rho(s0, s1, s2, s3, q0, q1, q2, q3, alpha, tau_c, tau_g):
    """Bleyer et al.'s pixel dissimilarity: ``(1 - alpha) min(|I_q - I'_q'|_1, tau_c) + alpha min(|dI_q -
    dI'_q'|, tau_g)`` (horizontal gray gradient)."""
    col = abs(s0 - q0) + abs(s1 - q1) + abs(s2 - q2)
    gr = abs(s3 - q3)
    return (np.float32(1.0) - alpha) * min(col, tau_c) + alpha * min(gr, tau_g)


#: colour-difference step of :func:`source_weight_table` (RGB L1 units)
SOURCE_WEIGHT_STEP = 0.5


def source_weight_table(gamma_source: float) -> np.ndarray:
    """float32 ``exp(-k SOURCE_WEIGHT_STEP / gamma_source)`` for k = 0 .. 765 / step + 1 (linearly interpolated
    by :func:`_cost_shift`: relative error below ``(step / gamma_source) ** 2 / 8``); an empty table when
    ``gamma_source`` is 0 (off)."""
    if gamma_source <= 0.0:
        return np.zeros(0, np.float32)
    k = np.arange(int(765 / SOURCE_WEIGHT_STEP) + 2, dtype=np.float64)
    return np.exp(-k * SOURCE_WEIGHT_STEP / gamma_source).astype(np.float32)


@nb.njit(inline="always", **JIT)
def _row_sample(src, r, xs, wmax, W):
    """The four features of row ``r`` of ``src`` at column ``xs`` clamped to ``[0, wmax = W - 1]``, linear
    between the two nearest columns: (s0, s1, s2, s3, left column as uint64, fraction)."""
    xs = min(max(xs, np.float32(0.0)), wmax)
    xi = min(int(xs), W - 2)
    f = xs - xi
    u0 = np.uint64(xi)
    u1 = u0 + np.uint64(1)
    g = np.float32(1.0) - f
    return (g * src[r, u0, 0] + f * src[r, u1, 0], g * src[r, u0, 1] + f * src[r, u1, 1],
            g * src[r, u0, 2] + f * src[r, u1, 2], g * src[r, u0, 3] + f * src[r, u1, 3], u0, f)


@nb.njit(**JIT)
def _cost_shift(src, scodes, wbuf, cbuf, n, wsum, sign, nx, ny, nz, v, x0, y0, alpha, tau_c, tau_g, beta, tau_h,
                gtab, bound):
    """Window cost of a rectified pair: sample q of the window matches ``(qy, qx + sign d(q))`` in the
    source view, ``d`` the plane's disparity at q, linearly interpolated along the row (border clamped).
    With census codes (``scodes`` (H, W) uint64, ``beta > 0``) each sample adds ``beta min(hamming, tau_h)``
    between its code and the code of the nearest source pixel. Stops early and returns inf once the partial
    sum shows the cost exceeds ``bound`` (every term is non-negative, so the decision is the same as after
    the full sum).

    With a table ``gtab`` (:func:`source_weight_table`; an empty array switches it off) each sample's weight is
    multiplied by ``exp(-|I'_q' - I'_p'|_1 / gamma_source)``, the colour similarity of its match to the
    centre's match ``p'`` in the source view (Yoon & Kweon's weights from both views), and the cost is
    normalised by the sum of the products. The early
    stop stays exact: the samples not yet summed add at most their reference weights to that sum, so a
    partial sum above ``bound`` times (the products so far + those weights) already makes the cost exceed
    ``bound``.

    Indices are unsigned (no negative-index wrap-around code per load) and the nearest census column is
    chosen without a branch (a fractional part above or below one half is a coin flip for the branch
    predictor); the arithmetic is the reference expression, sample by sample in window order."""
    H, W, _ = src.shape
    a = -nx / nz
    b = -ny / nz
    c = v - a * x0 - b * y0
    acc = np.float32(0.0)
    lim = bound * wsum
    use_codes = beta > 0.0 and scodes.shape[0] == H
    wmax = np.float32(W - 1)
    both = gtab.shape[0] > 1
    last = np.uint64(max(gtab.shape[0] - 2, 0))
    p0 = p1 = p2 = np.float32(0.0)
    if both:  # the centre's match in the source view
        p0, p1, p2, _, _, _ = _row_sample(src, np.uint64(y0), x0 + sign * v, wmax, W)
    ws = np.float32(0.0)
    rest = wsum
    for i in range(n):
        qx = wbuf[i, 0]
        qy = wbuf[i, 1]
        r = np.uint64(qy)
        s0, s1, s2, s3, u0, f = _row_sample(src, r, qx + sign * (a * qx + b * qy + c), wmax, W)
        rho = _rho(s0, s1, s2, s3, wbuf[i, 3], wbuf[i, 4], wbuf[i, 5], wbuf[i, 6], alpha, tau_c, tau_g)
        if use_codes:
            xn = u0 + np.uint64(f >= 0.5)
            ham = _hamming(cbuf[i, 0] ^ scodes[r, xn], cbuf[i, 1])
            rho += beta * min(ham, tau_h)
        w = wbuf[i, 2]
        if both:
            # the remaining samples can add at most their reference weights to the sum of products
            rest -= w
            e = (abs(s0 - p0) + abs(s1 - p1) + abs(s2 - p2)) * np.float32(1.0 / SOURCE_WEIGHT_STEP)
            k = min(np.uint64(e), last)
            t = min(e - np.float32(k), np.float32(1.0))
            w = w * (gtab[k] + t * (gtab[k + np.uint64(1)] - gtab[k]))
            ws += w
            lim = bound * (ws + rest)
        acc += w * rho
        if acc > lim:
            return np.float32(np.inf)
    if both:
        return acc / ws
    return acc / wsum


@nb.njit(**JIT)
def _cost_homography(src, scodes, g, kinv, wbuf, cbuf, n, wsum, nx, ny, nz, v, x0, y0, alpha, tau_c, tau_g, beta,
                     tau_h, bound):
    """Window cost against one posed source view: ``H = A + b (n^T K^-1) / d0`` with ``A = K_s R K^-1``,
    ``b = K_s t`` (``g[0:9]``, ``g[9:12]``) and ``d0 = n . X0`` (plane ``n . X = d0``); samples that
    leave the source image get the truncation cost ``(1 - alpha) tau_c + alpha tau_g (+ beta tau_h)``; the
    census term (if on) compares with the code of the nearest source pixel. Returns inf as soon as the
    partial sum shows the cost exceeds ``bound`` (terms are non-negative).

    Samples are bilinear in the four feature channels (row interpolation first, then between the rows),
    inside ``[0, W - 1] x [0, H - 1]`` only, with unsigned indices (no negative-index wrap-around code per
    load)."""
    d0 = v * _dot_ray(HOMOGRAPHY, kinv, nx, ny, nz, x0, y0)
    # m = n^T K^-1 / d0
    m0 = (nx * kinv[0] + ny * kinv[3] + nz * kinv[6]) / d0
    m1 = (nx * kinv[1] + ny * kinv[4] + nz * kinv[7]) / d0
    m2 = (nx * kinv[2] + ny * kinv[5] + nz * kinv[8]) / d0
    h00 = g[0] + g[9] * m0
    h01 = g[1] + g[9] * m1
    h02 = g[2] + g[9] * m2
    h10 = g[3] + g[10] * m0
    h11 = g[4] + g[10] * m1
    h12 = g[5] + g[10] * m2
    h20 = g[6] + g[11] * m0
    h21 = g[7] + g[11] * m1
    h22 = g[8] + g[11] * m2
    SH, SW, _ = src.shape
    use_codes = beta > 0.0 and scodes.shape[0] == SH
    worst = (np.float32(1.0) - alpha) * tau_c + alpha * tau_g
    if use_codes:
        worst += beta * tau_h
    umax = SW - 1
    vmax = SH - 1
    xlast = max(SW - 2, 0)
    ylast = max(SH - 2, 0)
    one = np.uint64(1)
    acc = 0.0
    lim = bound * wsum
    for i in range(n):
        qx = wbuf[i, 0]
        qy = wbuf[i, 1]
        w = h20 * qx + h21 * qy + h22
        r = worst
        if w > 1e-12:
            iw = 1.0 / w
            u = (h00 * qx + h01 * qy + h02) * iw
            vv = (h10 * qx + h11 * qy + h12) * iw
            if u >= 0.0 and vv >= 0.0 and u <= umax and vv <= vmax:
                xi = min(int(u), xlast)
                yi = min(int(vv), ylast)
                fx = np.float32(u - xi)
                fy = np.float32(vv - yi)
                a0 = np.uint64(yi)
                c0 = np.uint64(xi)
                a1 = min(a0 + one, np.uint64(vmax))
                c1 = min(c0 + one, np.uint64(umax))
                t = src[a0, c0, 0] + fx * (src[a0, c1, 0] - src[a0, c0, 0])
                s0 = t + fy * (src[a1, c0, 0] + fx * (src[a1, c1, 0] - src[a1, c0, 0]) - t)
                t = src[a0, c0, 1] + fx * (src[a0, c1, 1] - src[a0, c0, 1])
                s1 = t + fy * (src[a1, c0, 1] + fx * (src[a1, c1, 1] - src[a1, c0, 1]) - t)
                t = src[a0, c0, 2] + fx * (src[a0, c1, 2] - src[a0, c0, 2])
                s2 = t + fy * (src[a1, c0, 2] + fx * (src[a1, c1, 2] - src[a1, c0, 2]) - t)
                t = src[a0, c0, 3] + fx * (src[a0, c1, 3] - src[a0, c0, 3])
                s3 = t + fy * (src[a1, c0, 3] + fx * (src[a1, c1, 3] - src[a1, c0, 3]) - t)
                r = _rho(s0, s1, s2, s3, wbuf[i, 3], wbuf[i, 4], wbuf[i, 5], wbuf[i, 6], alpha, tau_c, tau_g)
                if use_codes:
                    ham = _hamming(cbuf[i, 0] ^ scodes[int(vv + 0.5), int(u + 0.5)], cbuf[i, 1])
                    r += beta * min(ham, tau_h)
        acc += wbuf[i, 2] * r
        if acc > lim:
            return np.float32(np.inf)
    return np.float32(acc / wsum)


@nb.njit(**JIT)
def plane_cost(model, srcs, scodes, geom, kinv, topk, wbuf, cbuf, n, wsum, nx, ny, nz, v, x0, y0, alpha, tau_c,
               tau_g, beta, tau_h, gtab, scratch, bound):
    """Cost of plane (n, v) at reference pixel (x0, y0) whose window is in ``wbuf`` (:func:`window_setup`).

    RECTIFIED: one source view ``srcs[0]``, ``geom[0, 0]`` the sign of the shift (-1 when the reference is
    the left view). HOMOGRAPHY: the mean of the ``topk`` lowest costs over the source views ``srcs[s]``
    with ``geom[s]`` their 12 numbers. ``scodes``: (S, H, W) uint64 census codes of the sources ((S, 0, 0)
    when the census term is off; ``cbuf`` holds the window's codes). ``gtab``: the source-view weights of
    :func:`_cost_shift` (RECTIFIED only; empty = off). ``scratch``: float32 of size >= 2 nsrc.
    Infinite if the plane is seen edge-on. ``bound``: the caller only needs to know whether the cost is below it (inf may be
    returned for costs above it)."""
    if model == RECTIFIED:
        if nz <= 0.0:
            return np.float32(np.inf)
        return _cost_shift(srcs[0], scodes[0], wbuf, cbuf, n, wsum, np.float32(geom[0, 0]), nx, ny, nz, v, x0, y0, alpha,
                           tau_c, tau_g, beta, tau_h, gtab, bound)
    if v <= 0.0 or _dot_ray(model, kinv, nx, ny, nz, x0, y0) >= 0.0:
        return np.float32(np.inf)
    ns = srcs.shape[0]
    best = scratch[ns:]
    k = min(max(topk, 1), ns)
    # a view whose cost exceeds k * bound either is not among the k lowest (its value does not matter) or
    # makes their mean exceed the bound; once k views are known, one whose cost exceeds the k-th lowest of
    # them is not among the final k lowest either. Such a view may stop early and count as inf. (The k-th
    # lowest is loosened by 1e-5 so that a partial sum's rounding can never cut off a view that belongs.)
    vbound = bound * np.float32(k)
    for j in range(k):
        best[j] = np.float32(np.inf)  # the k lowest so far, ascending
    for s in range(ns):
        c = _cost_homography(srcs[s], scodes[s], geom[s], kinv, wbuf, cbuf, n, wsum, nx, ny, nz, v, x0, y0, alpha,
                             tau_c, tau_g, beta, tau_h, min(vbound, best[k - 1] * np.float32(1.00001)))
        scratch[s] = c
        if c < best[k - 1]:
            j = k - 1
            while j > 0 and best[j - 1] > c:
                best[j] = best[j - 1]
                j -= 1
            best[j] = c
    tot = np.float32(0.0)
    for j in range(k):  # partial selection sort of the k best
        b_ = j
        for s in range(j + 1, ns):
            if scratch[s] < scratch[b_]:
                b_ = s
        t = scratch[j]
        scratch[j] = scratch[b_]
        scratch[b_] = t
        tot += scratch[j]
    return tot / np.float32(k)


@nb.njit(inline="always", **JIT)
def _prior_cost(prior, y, x, v, weight, tau):
    """``weight * min(|v - prior[y, x]|, tau)``; 0 without a prior (an empty array) or where it is NaN."""
    if prior.shape[0] == 0:
        return np.float32(0.0)
    p = prior[y, x]
    if not (p == p):
        return np.float32(0.0)
    return np.float32(weight * min(abs(v - p), tau))


# ---------------------------------------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------------------------------------


@nb.njit(**PJIT)
def init_kernel(model, ref, srcs, rcodes, scodes, geom, kinv, topk, seed, view, lo, hi, h, step, inv_gamma, min_w,
                alpha, tau_c, tau_g, beta, tau_h, gtab, min_cos, prior, pw, ptau, planes, costs):
    """Random planes (value uniform in [lo, hi], normal uniform on the hemisphere facing the camera) and
    their costs, for every pixel; rows in parallel (each writes its own row)."""
    H, W, _ = ref.shape
    for y in nb.prange(H):
        wbuf, cbuf = window_buffers(h, step)
        scratch = np.empty(2 * srcs.shape[0] + 8, np.float32)
        for x in range(W):
            key = pixel_key(seed, view, 0, y * W + x)
            nx, ny, nz = random_normal(key, 0, model, kinv, np.float32(x), np.float32(y), min_cos)
            v = np.float32(lo + (hi - lo) * uniform(key, 2))
            planes[y, x, 0] = nx
            planes[y, x, 1] = ny
            planes[y, x, 2] = nz
            planes[y, x, 3] = v
            n, wsum = window_setup(ref, rcodes, y, x, h, step, inv_gamma, min_w, wbuf, cbuf)
            costs[y, x] = plane_cost(model, srcs, scodes, geom, kinv, topk, wbuf, cbuf, n, wsum, nx, ny, nz, v, np.float32(x),
                                     np.float32(y), alpha, tau_c, tau_g, beta, tau_h, gtab, scratch,
                                     np.float32(np.inf)) + _prior_cost(prior, y, x, v, pw, ptau)


@nb.njit(**PJIT)
def cost_kernel(model, ref, srcs, rcodes, scodes, geom, kinv, topk, h, step, inv_gamma, min_w, alpha, tau_c, tau_g,
                beta, tau_h, gtab, prior, pw, ptau, planes, costs):
    """``costs[y, x]`` = cost of ``planes[y, x]`` at every pixel (rows in parallel)."""
    H, W, _ = ref.shape
    for y in nb.prange(H):
        wbuf, cbuf = window_buffers(h, step)
        scratch = np.empty(2 * srcs.shape[0] + 8, np.float32)
        for x in range(W):
            n, wsum = window_setup(ref, rcodes, y, x, h, step, inv_gamma, min_w, wbuf, cbuf)
            costs[y, x] = plane_cost(model, srcs, scodes, geom, kinv, topk, wbuf, cbuf, n, wsum, planes[y, x, 0],
                                     planes[y, x, 1], planes[y, x, 2], planes[y, x, 3], np.float32(x),
                                     np.float32(y), alpha, tau_c, tau_g, beta, tau_h, gtab, scratch,
                                     np.float32(np.inf)) + _prior_cost(prior, y, x, planes[y, x, 3], pw, ptau)


@nb.njit(**JIT)
def _view_candidate(other, sign, y, x, v):
    """RECTIFIED view propagation: the plane of the other view's pixel ``(y, x + sign round(v))``
    expressed in this view's coordinates (d = a' x + b' y + c' with the other view's d = a x_o + b y + c and
    ``x_o = x + sign d``). Returns (ok, nx, ny, nz, value at (x, y))."""
    W = other.shape[1]
    xo = x + sign * int(math.floor(v + 0.5))
    if xo < 0 or xo >= W:
        return False, np.float32(0.0), np.float32(0.0), np.float32(0.0), np.float32(0.0)
    onx = other[y, xo, 0]
    ony = other[y, xo, 1]
    onz = other[y, xo, 2]
    ov = other[y, xo, 3]
    if not onz > 0.0:
        return False, np.float32(0.0), np.float32(0.0), np.float32(0.0), np.float32(0.0)
    a = -onx / onz
    b = -ony / onz
    c = ov - a * xo - b * y
    den = np.float32(1.0) - sign * a
    if den < 0.05:
        return False, np.float32(0.0), np.float32(0.0), np.float32(0.0), np.float32(0.0)
    a2 = a / den
    b2 = b / den
    c2 = c / den
    s = math.sqrt(a2 * a2 + b2 * b2 + 1.0)
    return True, np.float32(-a2 / s), np.float32(-b2 / s), np.float32(1.0 / s), np.float32(a2 * x + b2 * y + c2)


@nb.njit(**PJIT)
def checkerboard_pass(model, colour, ref, srcs, rcodes, scodes, geom, kinv, topk, seed, view, it, lo, hi, h, step,
                      inv_gamma, min_w, alpha, tau_c, tau_g, beta, tau_h, gtab, min_cos, nbrs, other, n_refine, dv0, dn0, levels, prior, pw, ptau, planes, costs):
    """Update the pixels with ``(x + y) % 2 == colour`` (rows in parallel): each compares its plane with
    the planes of the neighbours at offsets ``nbrs (k, 2)`` (dy, dx; odd Manhattan length, so they have
    the other colour and are not written in this pass; Galliani et al. ICCV 2015), with the view candidate
    from ``other`` (RECTIFIED only; an empty array switches it off) and with ``n_refine`` perturbations
    (level ``l`` = scale ``0.5 ** l``, stratified over ``levels`` levels: value by ``dv0 * scale``, normal by
    ``dn0 * scale``), and keeps the lowest cost. Every random number is drawn from the pixel's key for
    (seed, view, it), so the result is the same for any thread count."""
    H, W, _ = ref.shape
    nnb = nbrs.shape[0]
    use_view = other.shape[0] == H and model == RECTIFIED
    sign = np.int64(geom[0, 0]) if model == RECTIFIED else 0
    for y in nb.prange(H):
        wbuf, cbuf = window_buffers(h, step)
        scratch = np.empty(2 * srcs.shape[0] + 8, np.float32)
        fy = np.float32(y)
        for x in range((y + colour) % 2, W, 2):
            fx = np.float32(x)
            bnx = planes[y, x, 0]
            bny = planes[y, x, 1]
            bnz = planes[y, x, 2]
            bv = planes[y, x, 3]
            bc = costs[y, x]
            n, wsum = window_setup(ref, rcodes, y, x, h, step, inv_gamma, min_w, wbuf, cbuf)
            # spatial propagation
            for j in range(nnb):
                yy = y + nbrs[j, 0]
                xx = x + nbrs[j, 1]
                if yy < 0 or yy >= H or xx < 0 or xx >= W:
                    continue
                cnx = planes[yy, xx, 0]
                cny = planes[yy, xx, 1]
                cnz = planes[yy, xx, 2]
                cv = _transfer(model, kinv, cnx, cny, cnz, planes[yy, xx, 3], np.float32(xx), np.float32(yy),
                               fx, fy)
                if not (cv >= lo and cv <= hi):
                    continue
                if cnx == bnx and cny == bny and cnz == bnz and abs(cv - bv) <= 1e-4 * (abs(bv) + 1.0):
                    continue  # the same plane: no need to evaluate it again
                pc = _prior_cost(prior, y, x, cv, pw, ptau)
                c = plane_cost(model, srcs, scodes, geom, kinv, topk, wbuf, cbuf, n, wsum, cnx, cny, cnz, cv, fx, fy, alpha,
                               tau_c, tau_g, beta, tau_h, gtab, scratch, bc - pc) + pc
                if c < bc:
                    bc, bnx, bny, bnz, bv = c, cnx, cny, cnz, cv
            # view propagation
            if use_view:
                ok, cnx, cny, cnz, cv = _view_candidate(other, sign, y, x, bv)
                if ok and cv >= lo and cv <= hi:
                    pc = _prior_cost(prior, y, x, cv, pw, ptau)
                    c = plane_cost(model, srcs, scodes, geom, kinv, topk, wbuf, cbuf, n, wsum, cnx, cny, cnz, cv, fx, fy, alpha,
                                   tau_c, tau_g, beta, tau_h, gtab, scratch, bc - pc) + pc
                    if c < bc:
                        bc, bnx, bny, bnz, bv = c, cnx, cny, cnz, cv
            # plane refinement
            key = pixel_key(seed, view, it + 1, y * W + x)
            u = uniform(key, 0)
            for k in range(n_refine):
                lev = (np.float32(k) + u) * levels / n_refine
                scale = np.float32(0.5 ** lev)
                cnx, cny, cnz, cv = perturb(key, 1 + 4 * k, model, kinv, fx, fy, bnx, bny, bnz, bv, dv0 * scale,
                                            dn0 * scale, lo, hi, min_cos)
                pc = _prior_cost(prior, y, x, cv, pw, ptau)
                c = plane_cost(model, srcs, scodes, geom, kinv, topk, wbuf, cbuf, n, wsum, cnx, cny, cnz, cv, fx, fy, alpha,
                               tau_c, tau_g, beta, tau_h, gtab, scratch, bc - pc) + pc
                if c < bc:
                    bc, bnx, bny, bnz, bv = c, cnx, cny, cnz, cv
            planes[y, x, 0] = bnx
            planes[y, x, 1] = bny
            planes[y, x, 2] = bnz
            planes[y, x, 3] = bv
            costs[y, x] = bc


@nb.njit(**PJIT)
def values_kernel(planes, out):
    """The value channel of a plane map (``planes[..., 3]``) as a contiguous (H, W) array."""
    H, W, _ = planes.shape
    for y in nb.prange(H):
        for x in range(W):
            out[y, x] = planes[y, x, 3]


@nb.njit(**JIT)
def fill_kernel(planes, kinv, valid, out, src):
    """Bleyer et al.'s filling: an invalid pixel takes the lower of the disparities that the nearest valid
    pixels to its left and to its right along the row predict there by their planes (extrapolated); one
    side only at the row ends; the row stays NaN if it has no valid pixel. ``out``: (H, W) float32 with the
    valid disparities already in place; ``src``: (H, W) int64, the column whose plane was used (own column
    where valid or unfilled)."""
    H, W, _ = planes.shape
    for y in range(H):
        last = -1
        for x in range(W):
            src[y, x] = x
            if valid[y, x]:
                last = x
                continue
            out[y, x] = np.nan
            if last >= 0:
                out[y, x] = _transfer(RECTIFIED, kinv, planes[y, last, 0], planes[y, last, 1], planes[y, last, 2],
                                      planes[y, last, 3], np.float32(last), np.float32(y), np.float32(x),
                                      np.float32(y))
                src[y, x] = last
        nxt = -1
        for x in range(W - 1, -1, -1):
            if valid[y, x]:
                nxt = x
                continue
            if nxt >= 0:
                d = _transfer(RECTIFIED, kinv, planes[y, nxt, 0], planes[y, nxt, 1], planes[y, nxt, 2],
                              planes[y, nxt, 3], np.float32(nxt), np.float32(y), np.float32(x), np.float32(y))
                if math.isnan(out[y, x]) or d < out[y, x]:
                    out[y, x] = d
                    src[y, x] = nxt
