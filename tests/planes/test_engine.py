"""The slanted-plane engine against NumPy references, a synthetic slanted scene and its determinism."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.planes import (Geometry, Settings, disparity_planes, features, fill_from_planes, init_planes, iterate,
                           patchmatch_pair, plane_costs, window_cost)
from stereo.planes.pair import upsample_planes
from tests.conftest import random_dot_pair


def _slanted(h=60, w=96, a=0.08, b=0.04, c=9.0, seed=3):
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    gt = (a * xx + b * yy + c).astype(np.float32)
    left, right = random_dot_pair(gt, seed=seed, blur=1.2)
    rgb_l = np.stack([left, 0.7 * left + 30, 255 - left], axis=2).astype(np.float32)
    rgb_r = np.stack([right, 0.7 * right + 30, 255 - right], axis=2).astype(np.float32)
    return rgb_l, rgb_r, gt, (a, b, c)


def _unit(a, b):
    n = np.array([-a, -b, 1.0])
    return n / np.linalg.norm(n)


def _ref_cost_shift(ref, src, y, x, plane, st, sign, codes=None):
    """Bleyer et al.'s slanted-window cost of one pixel and plane, written directly in NumPy (with census
    codes: plus census_weight * min(hamming to the nearest source pixel, census_tau); with edge masks, the
    differing bits outside the sample's mask count half; with gamma_source, each weight times the colour
    similarity of the sample's match to the centre's match)."""
    H, W = ref.shape[:2]
    nx, ny, nz, v = (float(t) for t in plane)
    a, b = -nx / nz, -ny / nz
    c = v - a * x - b * y
    h = st.window // 2
    offs = np.arange(-h, h + 1, st.step)

    def match(qy, qx):  # the source features at the match of (qy, qx), linear along the row
        xs = np.clip(qx + sign * (a * qx + b * qy + c), 0, W - 1)
        xi = min(int(np.floor(xs)), W - 2)
        f = xs - xi
        return (1 - f) * src[qy, xi].astype(np.float64) + f * src[qy, xi + 1], xi, f

    centre = match(y, x)[0]
    num = den = 0.0
    for dy in offs:
        for dx in offs:
            qy, qx = y + dy, x + dx
            if not (0 <= qy < H and 0 <= qx < W):
                continue
            w = np.exp(-np.abs(ref[qy, qx, :3].astype(np.float64) - ref[y, x, :3]).sum() / st.gamma)
            if w < st.min_weight:
                continue
            s, xi, f = match(qy, qx)
            if st.gamma_source > 0:  # the source view's weight too (Yoon & Kweon)
                w *= np.exp(-np.abs(s[:3] - centre[:3]).sum() / st.gamma_source)
            col = min(np.abs(s[:3] - ref[qy, qx, :3]).sum(), st.tau_c)
            gr = min(abs(s[3] - ref[qy, qx, 3]), st.tau_g)
            rho = (1 - st.alpha) * col + st.alpha * gr
            if codes is not None:
                xn = xi + 1 if f >= 0.5 else xi
                diff = int(codes[0][qy, qx]) ^ int(codes[1][qy, xn])
                if len(codes) > 2:  # bits outside the edge mask count half
                    m = int(codes[2][qy, qx])
                    ham = bin(diff & m).count("1") + 0.5 * bin(diff & ~m).count("1")
                else:
                    ham = bin(diff).count("1")
                rho += st.census_weight * min(ham, st.census_tau)
            num += w * rho
            den += w
    return num / den


def test_window_cost_with_census_term_matches_reference():
    from stereo.costs.census import census_transform

    left, right, gt, _ = _slanted()
    fl, fr = features(left), features(right)
    cl, cr = census_transform(left, window=(5, 5)), census_transform(right, window=(5, 5))
    st = Settings(window=9, step=2, census_weight=0.1, census_tau=12)
    rng = np.random.default_rng(1)
    for y, x in [(30, 40), (1, 94)]:
        n = _unit(rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2))
        plane = np.array([*n, rng.uniform(3, 15)], np.float32)
        got = window_cost(fl, fr, Geometry.rectified(-1), y, x, plane, settings=st, codes=(cl, cr))
        assert got == pytest.approx(_ref_cost_shift(fl, fr, y, x, plane, st, -1, codes=(cl, cr)), rel=2e-4)
        assert got > window_cost(fl, fr, Geometry.rectified(-1), y, x, plane, settings=st)


def test_window_cost_with_census_edge_masks_matches_reference():
    """Edge masks (census_edge_mask) let the bits from across a colour edge count half; full masks give the
    plain census cost exactly."""
    from stereo.costs.census import census_edge_mask, census_transform

    left, right, gt, _ = _slanted()
    fl, fr = features(left), features(right)
    cl, cr = census_transform(left, window=(5, 5)), census_transform(right, window=(5, 5))
    ml = census_edge_mask(left, window=(5, 5), bound=30.0)
    share = np.mean([bin(int(v)).count("1") for v in ml.ravel()]) / 24  # bits within the colour bound
    assert 0.05 < share < 0.95
    st = Settings(window=9, step=2, census_weight=0.1, census_tau=12)
    rng = np.random.default_rng(2)
    g = Geometry.rectified(-1)
    for y, x in [(30, 40), (1, 94), (20, 10)]:
        n = _unit(rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2))
        plane = np.array([*n, rng.uniform(3, 15)], np.float32)
        got = window_cost(fl, fr, g, y, x, plane, settings=st, codes=(cl, cr, ml))
        assert got == pytest.approx(_ref_cost_shift(fl, fr, y, x, plane, st, -1, codes=(cl, cr, ml)), rel=2e-4)
        full = np.full(cl.shape, 2 ** 24 - 1, np.uint64)
        plain = window_cost(fl, fr, g, y, x, plane, settings=st, codes=(cl, cr))
        assert window_cost(fl, fr, g, y, x, plane, settings=st, codes=(cl, cr, full)) == plain
        assert got < plain  # the half-counted bits lower the census term
    with pytest.raises(InputError, match="census edge masks must match"):
        window_cost(fl, fr, g, 3, 3, plane, settings=st, codes=(cl, cr, ml[:-1]))


def _bilinear(img, u, v):
    H, W = img.shape[:2]
    if not (0 <= u <= W - 1 and 0 <= v <= H - 1):
        return None
    xi, yi = min(int(u), W - 2), min(int(v), H - 2)
    fx, fy = u - xi, v - yi
    top = (1 - fx) * img[yi, xi].astype(np.float64) + fx * img[yi, xi + 1]
    bot = (1 - fx) * img[yi + 1, xi].astype(np.float64) + fx * img[yi + 1, xi + 1]
    return (1 - fy) * top + fy * bot


def _ref_cost_homography(ref, src, y, x, plane, st, K, R, t):
    """The same cost for a posed source view: window pixels mapped by the plane-induced homography."""
    n = np.asarray(plane[:3], np.float64)
    X0 = plane[3] * np.linalg.inv(K) @ np.array([x, y, 1.0])
    d0 = n @ X0
    Hm = K @ (R + np.outer(t, n) / d0) @ np.linalg.inv(K)
    h = st.window // 2
    offs = np.arange(-h, h + 1, st.step)
    worst = (1 - st.alpha) * st.tau_c + st.alpha * st.tau_g
    num = den = 0.0
    for dy in offs:
        for dx in offs:
            qy, qx = y + dy, x + dx
            if not (0 <= qy < ref.shape[0] and 0 <= qx < ref.shape[1]):
                continue
            w = np.exp(-np.abs(ref[qy, qx, :3].astype(np.float64) - ref[y, x, :3]).sum() / st.gamma)
            if w < st.min_weight:
                continue
            p = Hm @ np.array([qx, qy, 1.0])
            s = _bilinear(src, p[0] / p[2], p[1] / p[2]) if p[2] > 0 else None
            if s is None:
                r = worst
            else:
                r = (1 - st.alpha) * min(np.abs(s[:3] - ref[qy, qx, :3]).sum(), st.tau_c) + \
                    st.alpha * min(abs(s[3] - ref[qy, qx, 3]), st.tau_g)
            num += w * r
            den += w
    return num / den


@pytest.mark.parametrize("step", [1, 2])
def test_window_cost_matches_numpy_reference(step):
    left, right, gt, (a, b, c) = _slanted()
    fl, fr = features(left), features(right)
    st = Settings(window=11, step=step)
    rng = np.random.default_rng(0)
    for y, x in [(30, 40), (2, 3), (57, 93)]:
        for _ in range(3):
            n = _unit(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))
            plane = np.array([*n, rng.uniform(2, 20)], np.float32)
            got = window_cost(fl, fr, Geometry.rectified(-1), y, x, plane, settings=st)
            want = _ref_cost_shift(fl, fr, y, x, plane, st, -1)
            assert got == pytest.approx(want, rel=2e-4, abs=1e-4)
            got_r = window_cost(fr, fl, Geometry.rectified(+1), y, x, plane, settings=st)
            assert got_r == pytest.approx(_ref_cost_shift(fr, fl, y, x, plane, st, +1), rel=2e-4, abs=1e-4)


def test_window_cost_with_source_weights_matches_reference():
    """gamma_source multiplies each sample's weight by the similarity of its match to the centre's match (both
    views' weights), with the cost normalised by the products; it changes the cost, and the early stop stays
    exact."""
    from stereo.costs.census import census_transform

    left, right, gt, _ = _slanted()
    fl, fr = features(left), features(right)
    codes = (census_transform(left, window=(5, 5)), census_transform(right, window=(5, 5)))
    st = Settings(window=11, step=2, census_weight=0.1, gamma_source=20.0)
    rng = np.random.default_rng(4)
    changed = stopped = 0
    for y, x in [(30, 40), (2, 3), (57, 93), (10, 60)]:
        for _ in range(3):
            n = _unit(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))
            plane = np.array([*n, gt[y, x] + rng.uniform(-4, 4)], np.float32)
            for ref, src, sign, cd in [(fl, fr, -1, codes), (fr, fl, +1, codes[::-1])]:
                got = window_cost(ref, src, Geometry.rectified(sign), y, x, plane, settings=st, codes=cd)
                want = _ref_cost_shift(ref, src, y, x, plane, st, sign, codes=cd)
                assert got == pytest.approx(want, rel=2e-4, abs=1e-4)
                plain = Settings(window=11, step=2, census_weight=0.1)
                changed += abs(got - window_cost(ref, src, Geometry.rectified(sign), y, x, plane, settings=plain,
                                                 codes=cd)) > 1e-3
                full, _ = _bounded_costs(ref, src, Geometry.rectified(sign), y, x, plane, st, np.inf, codes=cd)
                assert full == pytest.approx(got, rel=1e-6)
                for frac in (0.2, 0.5, 0.99, 1.01):
                    _, b = _bounded_costs(ref, src, Geometry.rectified(sign), y, x, plane, st, full * frac, codes=cd)
                    assert b == full if frac > 1 else b in (full, np.inf)
                    stopped += b == np.inf
    assert changed >= 20 and stopped >= 5


def test_source_weights_are_refused_for_posed_views_and_negative_values():
    left, right, gt, _ = _slanted()
    fl, fr = features(left), features(right)
    K = np.array([[80.0, 0, 48.0], [0, 80.0, 30.0], [0, 0, 1]])
    posed = Geometry.posed(K, K[None], np.eye(3)[None], np.array([[-0.5, 0, 0]]))
    with pytest.raises(InputError, match="gamma_source.*rectified pairs only"):
        window_cost(fl, fr[None], posed, 30, 40, np.array([0, 0, -1, 8.0], np.float32),
                    settings=Settings(window=9, gamma_source=20.0))
    with pytest.raises(InputError, match="gamma_source"):
        Settings(gamma_source=-1.0).checked()


def _bounded_costs(ref, srcs, geo, y, x, plane, st, bound, codes=None):
    """(full cost, cost with an early-stop bound) of one plane at one pixel, from the kernels."""
    from stereo.planes import _engine_nb as K
    from stereo.planes.engine import _codes, _common, _sources

    s = _sources(srcs)
    code, geom, kinv, topk = geo.arrays(s.shape[0])
    h, step, ig, mw, al, tc, tg, cw, ct, gs = _common(st, code)
    rc, sc = _codes(codes, ref, s.shape[0])
    wbuf, cbuf = K.window_buffers(h, step)
    n, wsum = K.window_setup(ref, rc, y, x, h, step, ig, mw, wbuf, cbuf)
    p = np.asarray(plane, np.float32)
    out = []
    for b in (np.inf, bound):
        out.append(float(K.plane_cost(code, s, sc, geom, kinv, topk, wbuf, cbuf, n, wsum, p[0], p[1], p[2], p[3],
                                      np.float32(x), np.float32(y), al, tc, tg, cw, ct, gs,
                                      np.empty(s.shape[0] + 8, np.float32), np.float32(b))))
    return out


def test_early_stop_changes_no_decision():
    """With a bound the kernel returns the exact cost when it is below the bound and may return inf only when
    the cost is above it (rectified pair with census codes; posed views with the mean of the 2 best of 3)."""
    from stereo.costs.census import census_transform

    left, right, gt, _ = _slanted()
    fl, fr = features(left), features(right)
    codes = (census_transform(left, window=(5, 5)), census_transform(right, window=(5, 5)))
    st = Settings(window=15, step=2, census_weight=0.1)
    f, B = 80.0, 0.5
    K = np.array([[f, 0, 48.0], [0, f, 30.0], [0, 0, 1]])
    posed = Geometry.posed(K, np.stack([K] * 3), np.stack([np.eye(3)] * 3),
                           np.array([[-B, 0, 0], [-0.5 * B, 0, 0], [B, 0, 0]]), topk=2)
    rng = np.random.default_rng(5)
    stopped = 0
    for _ in range(40):
        y, x = int(rng.integers(0, 60)), int(rng.integers(0, 96))
        n = _unit(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))
        for geo, srcs, plane, cd in [
                (Geometry.rectified(-1), fr, np.array([*n, gt[y, x] + rng.uniform(-3, 3)], np.float32), codes),
                (posed, np.stack([fr, fr, fl]), np.array([*-n, f * B / gt[y, x] * rng.uniform(0.8, 1.2)], np.float32),
                 None)]:
            full, _ = _bounded_costs(fl, srcs, geo, y, x, plane, st, np.inf, codes=cd)
            for frac in (0.5, 0.9, 0.999, 1.001, 1.5):
                _, got = _bounded_costs(fl, srcs, geo, y, x, plane, st, full * frac, codes=cd)
                if frac > 1:
                    assert got == full
                else:
                    assert got == full or got == np.inf
                    stopped += got == np.inf
    assert stopped > 50  # the bound does stop evaluations early


def test_homography_cost_matches_numpy_reference_and_rectified_model():
    left, right, gt, (a, b, c) = _slanted()
    fl, fr = features(left), features(right)
    st = Settings(window=9, step=1)
    f, B = 80.0, 0.5
    K = np.array([[f, 0, 48.0], [0, f, 30.0], [0, 0, 1]])
    R, t = np.eye(3), np.array([-B, 0.0, 0.0])  # right camera: X_r = X_l - (B, 0, 0)
    geo = Geometry.posed(K, K[None], R[None], t[None])
    y, x = 30, 50
    for n, depth in [((0.0, 0.0, -1.0), 4.0), ((0.2, -0.1, -0.97), 3.0)]:
        n = np.asarray(n) / np.linalg.norm(n)
        plane = np.array([*n, depth], np.float32)
        got = window_cost(fl, fr, geo, y, x, plane, settings=st)
        assert got == pytest.approx(_ref_cost_homography(fl, fr, y, x, plane, st, K, R, t), rel=2e-4, abs=1e-4)
    # a fronto-parallel plane at depth Z is the disparity f B / Z of the rectified pair
    Z = 4.0
    hom = window_cost(fl, fr, geo, y, x, np.array([0, 0, -1.0, Z], np.float32), settings=st)
    rect = window_cost(fl, fr, Geometry.rectified(-1), y, x, np.array([0, 0, 1.0, f * B / Z], np.float32), settings=st)
    assert hom == pytest.approx(rect, rel=1e-4, abs=1e-4)


def test_synthetic_slanted_plane_is_solved_to_a_tenth_of_a_pixel():
    left, right, gt, (a, b, c) = _slanted()
    res = patchmatch_pair(left, right, min_disp=0, ndisp=24, iterations=4, seed=1, scales=2,
                          settings=Settings(window=15, step=1))
    err = np.abs(res.disparity - gt)[8:-8, 16:-8]  # textured everywhere; skip the borders (occluded strip)
    assert err.mean() < 0.1
    abc = disparity_planes(res.planes)[8:-8, 16:-8]
    assert np.median(np.abs(abc[..., 0] - a)) < 0.01 and np.median(np.abs(abc[..., 1] - b)) < 0.01
    # the right view's planes describe the same surface seen from the right
    xr = np.arange(left.shape[1])[None, :] - gt  # noqa: F841 (documentation of the convention)
    assert np.isfinite(res.disparity_right).all()


def test_cost_of_true_plane_is_lowest_among_perturbed():
    left, right, gt, (a, b, c) = _slanted()
    fl, fr = features(left), features(right)
    st = Settings(window=15, step=1)
    y, x = 30, 50
    true = np.array([*_unit(a, b), gt[y, x]], np.float32)
    c0 = window_cost(fl, fr, Geometry.rectified(-1), y, x, true, settings=st)
    for dv, da in [(0.5, 0), (-0.5, 0), (0, 0.1), (0, -0.1)]:
        other = np.array([*_unit(a + da, b), gt[y, x] + dv], np.float32)
        assert window_cost(fl, fr, Geometry.rectified(-1), y, x, other, settings=st) > c0


@pytest.mark.parametrize("gamma_source", [0.0, 20.0])
def test_results_identical_for_one_and_two_threads_and_across_runs(gamma_source):
    import numba

    left, right, gt, _ = _slanted(h=40, w=64)
    st = Settings(window=9, step=1, gamma_source=gamma_source)
    n0 = numba.get_num_threads()
    out = []
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS), 1):
            numba.set_num_threads(threads)
            r = patchmatch_pair(left, right, min_disp=0, ndisp=20, iterations=2, seed=7, scales=2, settings=st)
            out.append((r.planes.copy(), r.planes_right.copy(), r.costs.copy()))
    finally:
        numba.set_num_threads(n0)
    for o in out[1:]:
        for u, v in zip(out[0], o):
            assert np.array_equal(u, v)
    other = patchmatch_pair(left, right, min_disp=0, ndisp=20, iterations=2, seed=8, scales=2, settings=st)
    assert not np.array_equal(other.planes, out[0][0])


def test_init_planes_face_the_camera_and_span_the_range():
    left, right, _, _ = _slanted(h=30, w=40)
    fl, fr = features(left), features(right)
    p, c = init_planes(fl, fr, Geometry.rectified(-1), lo=2.0, hi=12.0, seed=3, settings=Settings(window=5))
    assert np.allclose(np.linalg.norm(p[..., :3], axis=2), 1, atol=1e-5)
    assert (p[..., 2] > 0.05 - 1e-6).all()
    assert p[..., 3].min() >= 2 and p[..., 3].max() <= 12 and np.ptp(p[..., 3]) > 9
    assert np.allclose(c, plane_costs(fl, fr, Geometry.rectified(-1), p, settings=Settings(window=5)))
    # iterations never raise a pixel's cost
    iterate(fl, fr, Geometry.rectified(-1), p, c2 := c.copy(), lo=2.0, hi=12.0, it=0, settings=Settings(window=5))
    assert (c2 <= c).all()


def test_fill_from_planes_matches_reference():
    rng = np.random.default_rng(1)
    H, W = 5, 12
    n = rng.normal(size=(H, W, 3)) * 0.2
    n[..., 2] = 1
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    planes = np.concatenate([n, rng.uniform(5, 20, (H, W, 1))], axis=2).astype(np.float32)
    valid = rng.uniform(size=(H, W)) > 0.4
    valid[2] = False
    out = fill_from_planes(planes, valid)
    for y in range(H):
        for x in range(W):
            if valid[y, x]:
                assert out[y, x] == planes[y, x, 3]
                continue
            cands = []
            for xs in (np.nonzero(valid[y, :x])[0][-1:], np.nonzero(valid[y, x + 1:])[0][:1] + x + 1):
                for q in xs:
                    nx, ny, nz, v = planes[y, q]
                    cands.append(v - nx * (x - q) / nz)
            if cands:
                assert out[y, x] == pytest.approx(min(cands), rel=1e-5)
            else:
                assert np.isnan(out[y, x])


def test_upsample_planes_keeps_the_surface():
    a, b, c = 0.1, -0.05, 7.0
    h, w = 10, 14
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    n = _unit(a, b)
    p = np.empty((h, w, 4), np.float32)
    p[..., :3] = n
    p[..., 3] = a * xx + b * yy + c
    up = upsample_planes(p, (2 * h, 2 * w))
    Y, X = np.mgrid[0:2 * h, 0:2 * w].astype(np.float32)
    # fine disparity = 2 * coarse disparity at the fine pixel's coarse position
    want = 2 * (a * ((X + 0.5) / 2 - 0.5) + b * ((Y + 0.5) / 2 - 0.5) + c)
    assert np.allclose(up[..., 3], want, atol=1e-4)
    assert np.allclose(up[..., :3], n, atol=1e-6)


def test_prior_term_adds_the_truncated_distance_to_the_prior():
    """plane_costs with a prior = the window cost + weight * min(|d - prior|, tau) where the prior is finite."""
    left, right, _, _ = _slanted(h=30, w=40)
    fl, fr = features(left), features(right)
    st = Settings(window=7, step=1, prior_weight=0.7, prior_tau=1.5)
    p, _ = init_planes(fl, fr, Geometry.rectified(-1), lo=2.0, hi=12.0, seed=5, settings=st)
    prior = np.random.default_rng(0).uniform(2, 12, p.shape[:2]).astype(np.float32)
    prior[::3, ::2] = np.nan
    base = plane_costs(fl, fr, Geometry.rectified(-1), p, settings=st)
    got = plane_costs(fl, fr, Geometry.rectified(-1), p, settings=st, prior=prior)
    want = base + np.where(np.isfinite(prior), 0.7 * np.minimum(np.abs(p[..., 3] - prior), 1.5), 0.0)
    assert np.allclose(got, want, rtol=1e-6, atol=1e-6)
    # a zero weight switches the prior off exactly; init and iterations score with the same term
    assert np.array_equal(plane_costs(fl, fr, Geometry.rectified(-1), p, prior=prior,
                                      settings=Settings(window=7, step=1)), base)
    p2, c2 = init_planes(fl, fr, Geometry.rectified(-1), lo=2.0, hi=12.0, seed=5, settings=st, prior=prior)
    assert np.array_equal(p2, p) and np.allclose(c2, got, rtol=1e-6, atol=1e-6)
    iterate(fl, fr, Geometry.rectified(-1), p2, c3 := c2.copy(), lo=2.0, hi=12.0, it=0, settings=st, prior=prior)
    assert (c3 <= c2).all()
    assert np.allclose(c3, plane_costs(fl, fr, Geometry.rectified(-1), p2, settings=st, prior=prior), rtol=1e-5,
                       atol=1e-5)
    with pytest.raises(InputError, match="prior"):
        plane_costs(fl, fr, Geometry.rectified(-1), p, settings=st, prior=prior[:-1])


def test_prior_decides_where_the_images_cannot():
    """A textureless band gives every disparity the same cost: with a prior at the true disparity there,
    PatchMatch takes it; on the textured part the images decide even against a wrong prior."""
    left, right, gt, _ = _slanted(h=48, w=96, a=0.0, b=0.0, c=8.0)
    left[16:32, :] = 120.0  # the band is uniform in both views
    right[16:32, :] = 120.0
    st = Settings(window=9, step=1, prior_weight=1.0, prior_tau=1.0)
    prior = np.full(gt.shape, 13.0, np.float32)  # wrong by 5 px on the textured rows
    prior[16:32] = 8.0
    kw = dict(min_disp=0, ndisp=24, iterations=3, seed=2, scales=2, settings=st)
    res = patchmatch_pair(left, right, prior=prior, **kw)
    band = res.disparity[20:28, 24:-8]  # away from the band's textured edges
    assert np.median(np.abs(band - 8.0)) < 0.5
    tex = np.r_[4:12, 36:44]
    assert np.mean(np.abs(res.disparity[tex, 24:-8] - gt[tex, 24:-8]) < 0.5) > 0.99
    free = patchmatch_pair(left, right, **kw)  # no prior: the band takes what propagation brings
    assert np.median(np.abs(free.disparity[20:28, 24:-8] - 8.0)) > np.median(np.abs(band - 8.0))
    assert res.options["prior_weight"] == 1.0 and free.options["prior_weight"] == 0.0
    with pytest.raises(InputError, match="prior"):
        patchmatch_pair(left, right, prior=prior[:, :-1], **kw)


@pytest.mark.parametrize("kw, words", [
    (dict(iterations=0), "iterations"), (dict(iterations=-2), "iterations"),
    (dict(settings=Settings(window=8)), "window"), (dict(settings=Settings(window=301)), "window"),
    (dict(settings=Settings(window=99)), "window"),
    (dict(seed=1.5), "seed"), (dict(seed="x"), "seed"), (dict(seed=-1), "seed"), (dict(seed=True), "seed"),
])
def test_bad_input_one_line_errors(kw, words):
    left, right, _, _ = _slanted(h=20, w=30)
    with pytest.raises(InputError) as e:
        patchmatch_pair(left, right, min_disp=0, ndisp=10, **kw)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_homography_model_recovers_depth_of_a_slanted_plane():
    """The posed front end's path: the same pair as two posed cameras; propagation in depth space."""
    left, right, gt, (a, b, c) = _slanted(h=48, w=80)
    fl, fr = features(left), features(right)
    f, B = 100.0, 0.2
    K = np.array([[f, 0, 40.0], [0, f, 24.0], [0, 0, 1]])
    geo = Geometry.posed(K, K[None], np.eye(3)[None], np.array([[-B, 0.0, 0.0]]))
    depth = f * B / gt
    lo, hi = float(depth.min()) * 0.7, float(depth.max()) * 1.4
    st = Settings(window=11, step=1)
    p, cst = init_planes(fl, fr, geo, lo=lo, hi=hi, seed=2, settings=st)
    yy, xx = np.mgrid[0:48, 0:80]
    rays = np.stack([xx, yy, np.ones_like(xx)], axis=2) @ np.linalg.inv(K).T
    assert (np.einsum("hwk,hwk->hw", p[..., :3], rays) < 0).all()  # normals face the camera
    for it in range(8):
        iterate(fl, fr, geo, p, cst, lo=lo, hi=hi, it=it, seed=2, settings=st)
    err = np.abs(p[..., 3] - depth)[6:-6, 16:-6] / depth[6:-6, 16:-6]
    assert np.median(err) < 0.01


def test_importing_the_package_does_not_import_numba():
    import subprocess
    import sys

    code = "import sys, stereo.planes; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_posed_geometry_checks_its_inputs():
    K = np.eye(3)
    with pytest.raises(InputError, match="source views"):
        Geometry.posed(K, K[None], np.eye(3)[None], np.zeros((2, 3)))
    with pytest.raises(InputError, match="one source view"):
        Geometry.rectified(-1).arrays(2)
