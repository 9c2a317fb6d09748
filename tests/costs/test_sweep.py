"""Plane-sweep cost volume: the numba kernels against a slow NumPy reference on tiny seeded inputs."""

from __future__ import annotations


import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from stereo.costs.sweep import sweep_max_cost, sweep_volume
from stereo.errors import InputError
from stereo.geometry.camera import Camera, relative_pose
from stereo.geometry.homography import plane_homography


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _setup(rng, H=9, W=11, S=3):
    K = np.array([[12.0, 0, (W - 1) / 2], [0, 12.0, (H - 1) / 2], [0, 0, 1]])
    ref_cam = Camera(K, np.eye(3), np.zeros(3), W, H, "ref")
    cams = []
    for i in range(S):
        C = np.array([0.35 * (i - 1) + 0.1, 0.15 * (-1) ** i, 0.05 * i])
        R = _rot_y(0.04 * (i - 1))
        w, h = W + (i % 2), H - (i % 2)
        Ks = K.copy()
        Ks[0, 2] += 0.3 * i
        cams.append(Camera(Ks, R, -R @ C, w, h, f"s{i}"))
    ref = rng.uniform(0, 255, (H, W)).astype(np.float32)
    srcs = [rng.uniform(0, 255, (c.height, c.width)).astype(np.float32) for c in cams]
    return ref, srcs, ref_cam, cams


def _ref_warp(src, Hm, a, H, W):
    hs, ws = src.shape
    out = np.zeros((H, W), np.float32)
    mask = np.zeros((H, W), bool)
    for r in range(H):
        for c in range(W):
            p = np.array([c, r, 1.0])
            q = Hm @ p
            if a @ p <= 0 or q[2] <= 1e-12:
                continue
            x, y = q[0] / q[2], q[1] / q[2]
            if not (-0.5 <= x <= ws - 0.5 and -0.5 <= y <= hs - 0.5):
                continue
            x = min(max(x, 0.0), ws - 1.0)
            y = min(max(y, 0.0), hs - 1.0)
            out[r, c] = map_coordinates(src.astype(np.float64), [[y], [x]], order=1, mode="nearest")[0]
            mask[r, c] = True
    return out, mask


def _ref_cost(ref, warp, mask, rad, cost):
    H, W = ref.shape
    cst = np.zeros((H, W))
    ok = np.zeros((H, W), bool)
    nbits = (2 * rad + 1) ** 2 - 1
    for r in range(H):
        for c in range(W):
            if not mask[r, c]:
                continue
            ok[r, c] = True
            rs = []
            for rr in range(max(0, r - rad), min(H, r + rad + 1)):
                for cc in range(max(0, c - rad), min(W, c + rad + 1)):
                    if mask[rr, cc]:
                        rs.append((rr, cc))
            a = np.array([ref[p] for p in rs], np.float64)
            b = np.array([warp[p] for p in rs], np.float64)
            if cost in ("sad", "ad"):
                cst[r, c] = np.abs(a - b).mean()
            elif cost == "ssd":
                cst[r, c] = ((a - b) ** 2).mean()
            elif cost == "zncc":
                va = ((a - a.mean()) ** 2).sum()
                vb = ((b - b.mean()) ** 2).sum()
                if va <= 1e-3 * len(a) or vb <= 1e-3 * len(a):
                    z = 0.0
                else:
                    z = ((a - a.mean()) * (b - b.mean())).sum() / np.sqrt(va * vb)
                cst[r, c] = 1 - z
            else:  # census, ad-census
                nb = [(p, ref[p], warp[p]) for p in rs if p != (r, c)]
                if not nb:
                    cst[r, c] = nbits / 2
                else:
                    mism = sum((rv < ref[r, c]) != (wv < warp[r, c]) for _, rv, wv in nb)
                    cst[r, c] = mism * nbits / len(nb)
                if cost == "ad-census":  # Mei et al.: rho(census, 30) + rho(AD, 10), rho(c, l) = 1 - exp(-c / l)
                    ad = abs(float(ref[r, c]) - float(warp[r, c]))
                    cst[r, c] = (1 - np.exp(-cst[r, c] / 30.0)) + (1 - np.exp(-ad / 10.0))
    return cst, ok


def _reference_volume(ref, srcs, ref_cam, cams, depths, cost, window, aggregate, k, min_views):
    H, W = ref.shape
    D, S = len(depths), len(srcs)
    rad = 0 if cost == "ad" else window // 2
    maxc = sweep_max_cost(cost, 1 if cost == "ad" else window)
    vol = np.zeros((H, W, D))
    cnt = np.zeros((H, W, D), int)
    n = np.array([0.0, 0.0, 1.0])
    for kk, z in enumerate(depths):
        a = np.linalg.inv(ref_cam.K).T @ n / z
        costs, oks = [], []
        for img, cam in zip(srcs, cams):
            R, t = relative_pose(ref_cam, cam)
            Hm = plane_homography(ref_cam.K, cam.K, R, t, n, z)
            w, m = _ref_warp(img, Hm, a, H, W)
            c_, o_ = _ref_cost(ref, w, m, rad, cost)
            costs.append(c_)
            oks.append(o_)
        costs, oks = np.array(costs), np.array(oks)
        for r in range(H):
            for c in range(W):
                vals = sorted(costs[s, r, c] for s in range(S) if oks[s, r, c])
                cnt[r, c, kk] = len(vals)
                if len(vals) < min_views or not vals:
                    vol[r, c, kk] = maxc
                elif aggregate == "sum":
                    vol[r, c, kk] = np.mean(vals)
                else:
                    vol[r, c, kk] = np.mean(vals[: min(k, len(vals))])
    return vol, cnt


@pytest.mark.parametrize("cost,window", [("zncc", 3), ("sad", 3), ("ad", 5), ("ssd", 3), ("census", 3), ("zncc", 5),
                                         ("ad-census", 3)])
@pytest.mark.parametrize("aggregate", ["sum", "best-k"])
def test_volume_matches_numpy_reference(rng, cost, window, aggregate):
    ref, srcs, ref_cam, cams = _setup(rng)
    depths = np.array([0.9, 1.4, 2.5, 6.0])
    k = 2 if aggregate == "best-k" else None
    min_views = 2 if cost == "ssd" else 1
    vol, cnt = sweep_volume(ref, srcs, ref_cam, cams, depths, cost=cost, window=window, aggregate=aggregate, k=k,
                            min_views=min_views)
    rv, rc = _reference_volume(ref, srcs, ref_cam, cams, depths, cost, window, aggregate, k or 3, min_views)
    assert vol.dtype == np.float32 and vol.shape == (9, 11, 4) and vol.flags.c_contiguous
    np.testing.assert_array_equal(cnt, rc)
    assert 0 < (cnt < 3).sum() < cnt.size  # some hypotheses are out of view of some sources
    scale = 65025.0 if cost == "ssd" else 255.0 if cost in ("sad", "ad") else 1.0
    np.testing.assert_allclose(vol, rv, rtol=1e-4, atol=2e-5 * scale)


def test_out_buffers_are_written_and_checked(rng):
    """``out=``: the result lands in the given arrays (whatever they held before) with the bits of a fresh call;
    arrays of the wrong dtype, shape or layout are refused."""
    ref, srcs, ref_cam, cams = _setup(rng)
    depths = np.array([0.9, 1.4, 2.5, 6.0])
    want_v, want_c = sweep_volume(ref, srcs, ref_cam, cams, depths, cost="ad-census", window=3, aggregate="best-k")
    bufs = (np.full((9, 11, 4), 7.5, np.float32), np.full((9, 11, 4), 9, np.uint8))
    got_v, got_c = sweep_volume(ref, srcs, ref_cam, cams, depths, cost="ad-census", window=3, aggregate="best-k",
                                out=bufs)
    assert got_v is bufs[0] and got_c is bufs[1]
    np.testing.assert_array_equal(got_v, want_v)
    np.testing.assert_array_equal(got_c, want_c)
    bad = [(bufs[0].astype(np.float64), bufs[1]), (bufs[0][:, :, :3], bufs[1]), (bufs[0], bufs[1].astype(np.int8)),
           (np.asfortranarray(bufs[0]), bufs[1]), bufs[0]]
    for out in bad:
        with pytest.raises(InputError, match="out"):
            sweep_volume(ref, srcs, ref_cam, cams, depths, cost="sad", window=3, out=out)


def test_out_of_view_is_masked_not_zero():
    """A source that sees only half the reference: the unseen half gets the maximum, the seen half 0."""
    H, W = 8, 20
    K = np.array([[20.0, 0, 9.5], [0, 20.0, 3.5], [0, 0, 1]])
    img = np.tile(np.linspace(10, 200, W, dtype=np.float32) ** 1.1 % 255, (H, 1)).astype(np.float32)
    img += np.arange(H, dtype=np.float32)[:, None] * 7
    ref_cam = Camera(K, np.eye(3), np.zeros(3), W, H)
    z, shift = 2.0, 10  # disparity f B / z = 10 px
    src_cam = Camera(K, np.eye(3), np.array([-shift * z / 20.0, 0, 0]), W, H)
    src = np.zeros_like(img)
    src[:, : W - shift] = img[:, shift:]
    vol, cnt = sweep_volume(img, [src], ref_cam, [src_cam], [z, 3.0], cost="sad", window=3)
    # reference column c lands on source column c - 10: columns < 10 are unseen
    assert (cnt[:, shift:, 0] == 1).all() and (cnt[:, :shift, 0] == 0).all()
    np.testing.assert_allclose(vol[:, shift + 1:, 0], 0, atol=1e-3)  # windows fully in view: exact match
    assert (vol[:, :shift, 0] == 255).all()
    # the border column's window reaches unseen samples: masked, they do not count (zeros would)
    assert vol[:, shift, 0].max() < 1e-3


def test_best_k_one_is_min_over_views(rng):
    ref, srcs, ref_cam, cams = _setup(rng, H=12, W=14)
    d = [1.0, 2.0, 4.0]
    v1, c1 = sweep_volume(ref, srcs, ref_cam, cams, d, cost="sad", window=3, aggregate="best-k", k=1)
    per = [sweep_volume(ref, [s], ref_cam, [c], d, cost="sad", window=3)[0] for s, c in zip(srcs, cams)]
    np.testing.assert_allclose(v1, np.min(np.stack(per), axis=0), rtol=1e-6)


def test_normal_equal_to_fronto_parallel_changes_nothing(rng):
    ref, srcs, ref_cam, cams = _setup(rng)
    d = np.array([1.0, 1.5, 2.0, 3.0])
    v0, c0 = sweep_volume(ref, srcs, ref_cam, cams, d, cost="zncc", window=3)
    v1, c1 = sweep_volume(ref, srcs, ref_cam, cams, d, cost="zncc", window=3, normals=[(0, 0, 2.0)])
    np.testing.assert_array_equal(v0, v1)
    np.testing.assert_array_equal(c0, c1)


def test_slanted_family_helps_on_a_slanted_plane():
    """A steep textured plane: adding its normal as a sweep direction lowers the error of WTA depth."""
    from stereo.geometry.homography import depth_planes
    from stereo.geometry.synthetic import make_scene, render

    n = np.array([1.5, 0.0, 1.0])
    n /= np.linalg.norm(n)
    surf = {"planes": [(n, float(n @ np.array([0.0, 0.0, 8.0])), None)], "spheres": []}
    base = make_scene(views=3, width=96, height=72, baseline=0.6, supersample=1)
    imgs, depths = render(base.cameras, surfaces=surf, seed=3, supersample=2)
    ref = base.ref
    names = [k for k in imgs if k != ref]
    gt = depths[ref]
    planes = depth_planes(float(np.nanmin(gt)) * 0.9, float(np.nanmax(gt)) * 1.1, 48)
    errs = []
    for normals in (None, [n]):
        vol, _ = sweep_volume(imgs[ref], [imgs[k] for k in names], base.cameras[ref],
                              [base.cameras[k] for k in names], planes, cost="zncc", window=15, normals=normals)
        z = planes[vol.argmin(2)]
        errs.append(np.nanmean(np.abs(1 / z - 1 / gt)[8:-8, 8:-8]))
    assert errs[1] < 0.7 * errs[0]


def test_progress_called_per_block(rng):
    ref, srcs, ref_cam, cams = _setup(rng)
    seen = []
    sweep_volume(ref, srcs, ref_cam, cams, np.linspace(1, 5, 40), cost="sad", window=3,
                 progress=lambda done, total, label: seen.append((done, total)))
    assert seen[0] == (0, 40) and seen[-1] == (40, 40) and len(seen) > 2
    assert all(a[0] < b[0] for a, b in zip(seen, seen[1:]))


def test_bad_inputs(rng):
    ref, srcs, ref_cam, cams = _setup(rng)
    d = [1.0, 2.0]
    with pytest.raises(InputError, match="same length"):
        sweep_volume(ref, srcs[:2], ref_cam, cams, d)
    with pytest.raises(InputError, match="size of its camera"):
        sweep_volume(ref[:, :-1], srcs, ref_cam, cams, d)
    with pytest.raises(InputError, match=r"src_images\[1\] must have the size"):
        sweep_volume(ref, [srcs[0], srcs[0], srcs[2]], ref_cam, cams, d)
    with pytest.raises(InputError, match="monotonic"):
        sweep_volume(ref, srcs, ref_cam, cams, [1.0, 3.0, 2.0])
    with pytest.raises(InputError, match="positive"):
        sweep_volume(ref, srcs, ref_cam, cams, [0.0, 3.0])
    with pytest.raises(InputError, match="unknown cost"):
        sweep_volume(ref, srcs, ref_cam, cams, d, cost="mi")
    with pytest.raises(InputError, match="unknown aggregate"):
        sweep_volume(ref, srcs, ref_cam, cams, d, aggregate="max")
    with pytest.raises(InputError, match="census"):
        sweep_volume(ref, srcs, ref_cam, cams, d, cost="census", window=1)
    with pytest.raises(InputError, match="odd"):
        sweep_volume(ref, srcs, ref_cam, cams, d, window=4)
    with pytest.raises(InputError, match="min_views"):
        sweep_volume(ref, srcs, ref_cam, cams, d, min_views=4)
    with pytest.raises(InputError, match="k must be"):
        sweep_volume(ref, srcs, ref_cam, cams, d, aggregate="best-k", k=5)
    tele = Camera(np.diag([2000.0, 2000.0, 1.0]) + np.array([[0, 0, 5], [0, 0, 4], [0, 0, 0]]), np.eye(3),
                  np.zeros(3), 11, 9)
    with pytest.raises(InputError, match="edge-on"):
        sweep_volume(ref, srcs, tele, cams, d, normals=[(0.0, 1.0, 0.0)])
    with pytest.raises(InputError, match="at least one source"):
        sweep_volume(ref, [], ref_cam, [], d)
    with pytest.raises(InputError, match="Camera"):
        sweep_volume(ref, srcs, "cam", cams, d)


@pytest.mark.parametrize("cost", ["zncc", "sad", "census"])
def test_volume_across_tiles_matches_numpy_reference(rng, cost):
    """An image larger than one kernel tile (partial tiles at the right and bottom edges, tile halos)."""
    from stereo.costs import _sweep_nb as K

    H, W = K.TILE_H + 5, K.TILE_W + 7
    ref, srcs, ref_cam, cams = _setup(rng, H=H, W=W, S=2)
    depths = np.array([1.1, 3.0])
    vol, cnt = sweep_volume(ref, srcs, ref_cam, cams, depths, cost=cost, window=3, aggregate="best-k", k=1)
    rv, rc = _reference_volume(ref, srcs, ref_cam, cams, depths, cost, 3, "best-k", 1, 1)
    np.testing.assert_array_equal(cnt, rc)
    assert 0 < (cnt < 2).sum() < cnt.size
    scale = 255.0 if cost == "sad" else 1.0
    if cost == "census":  # a comparison may flip on a rounding-level tie of two warped samples
        assert np.mean(np.abs(vol - rv) > 1e-4) < 1e-3
    else:
        np.testing.assert_allclose(vol, rv, rtol=1e-4, atol=2e-5 * scale)


@pytest.mark.parametrize("cost", ["zncc", "ad-census"])
def test_same_volume_for_any_thread_count_and_plane_blocks(rng, cost):
    """Tiles and plane chunks are fixed: 1 or 2 threads, and progress blocks of 8 planes, give the same bits."""
    import numba

    ref, srcs, ref_cam, cams = _setup(rng, H=40, W=150, S=3)
    d = np.linspace(0.9, 6.0, 21)  # more planes than one chunk of the kernel
    n0 = numba.get_num_threads()
    out = []
    try:
        for nt, prog in ((1, None), (min(2, numba.config.NUMBA_NUM_THREADS), None), (n0, lambda done, total, label: None)):
            numba.set_num_threads(nt)
            out.append(sweep_volume(ref, srcs, ref_cam, cams, d, cost=cost, window=5, progress=prog))
    finally:
        numba.set_num_threads(n0)
    for v, c in out[1:]:
        np.testing.assert_array_equal(v, out[0][0])
        np.testing.assert_array_equal(c, out[0][1])


def _rectified_line(rng, H, W, S=3):
    """Cameras on a line with one K and R = I (plane homographies are row shifts), subpixel and vertical offsets."""
    K = np.array([[14.0, 0, (W - 1) / 2], [0, 14.0, (H - 1) / 2], [0, 0, 1]])
    ref_cam = Camera(K, np.eye(3), np.zeros(3), W, H, "ref")
    cams = [Camera(K, np.eye(3), -np.array([0.37 * (i - 1) + 0.21, 0.03 * i, 0.0]), W + 3 * (i % 2), H, f"s{i}")
            for i in range(S)]
    ref = rng.uniform(0, 255, (H, W)).astype(np.float32)
    srcs = [rng.uniform(0, 255, (c.height, c.width)).astype(np.float32) for c in cams]
    return ref, srcs, ref_cam, cams


@pytest.mark.parametrize("cost", ["sad", "zncc", "census", "ssd"])
def test_row_shift_warp_matches_numpy_reference(rng, cost):
    """A rectified camera line takes the row-shift warp (flags set), across tiles and at the source borders."""
    from stereo.costs import _sweep_nb as K
    from stereo.costs.sweep import row_shift_flags
    from stereo.geometry.homography import sweep_homographies

    H, W = K.TILE_H + 3, K.TILE_W + 9
    ref, srcs, ref_cam, cams = _rectified_line(rng, H, W)
    depths = np.array([0.6, 1.3, 4.0])
    n = np.array([0.0, 0.0, 1.0])
    homs = np.stack([sweep_homographies(ref_cam.K, c.K, *relative_pose(ref_cam, c), n, depths) for c in cams])
    avec = (np.linalg.inv(ref_cam.K).T @ n)[None, :] / depths[:, None]
    assert row_shift_flags(homs, avec, H, W, 1).all()
    vol, cnt = sweep_volume(ref, srcs, ref_cam, cams, depths, cost=cost, window=3)
    rv, rc = _reference_volume(ref, srcs, ref_cam, cams, depths, cost, 3, "sum", 3, 1)
    np.testing.assert_array_equal(cnt, rc)
    assert 0 < (cnt < 3).sum() < cnt.size
    scale = 65025.0 if cost == "ssd" else 255.0 if cost == "sad" else 1.0
    if cost == "census":  # a comparison may flip on a rounding-level tie of two warped samples
        assert np.mean(np.abs(vol - rv) > 1e-4) < 1e-3
    else:
        np.testing.assert_allclose(vol, rv, rtol=1e-4, atol=2e-5 * scale)


def test_row_shift_flags_reject_other_homographies(rng):
    """Rotated or zooming sources, slanted planes and far image corners do not pass as row shifts."""
    from stereo.costs.sweep import ROW_SHIFT_TOL, row_shift_flags

    sx = np.array([[1.0, 0, 3.25], [0, 1.0, -0.5], [0, 0, 1.0]])
    a = np.array([[0.0, 0.0, 0.5]])
    assert row_shift_flags(sx[None, None], a, 100, 200, 2).all()
    assert row_shift_flags(2.0 * sx[None, None], a, 100, 200, 2).all()  # scale of H does not matter
    assert not row_shift_flags(-sx[None, None], a, 100, 200, 2).any()  # behind the camera
    assert not row_shift_flags(sx[None, None], np.array([[1e-3, 0.0, 0.5]]), 100, 200, 2).any()
    for i, j in ((0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)):
        h = sx.copy()
        h[i, j] += 1e-6
        assert not row_shift_flags(h[None, None], a, 100, 200, 2).any(), (i, j)
        h[i, j] = sx[i, j] + 0.1 * ROW_SHIFT_TOL / 400 / (400 if i == 2 else 1)  # projective terms scale with u^2
        assert row_shift_flags(h[None, None], a, 100, 200, 2).all(), (i, j)


def test_row_shift_warp_equals_general_warp(rng):
    """The kernel with the row-shift warp and with the general warp on the same rectified set: same volume."""
    from stereo.costs import _sweep_nb as K
    from stereo.costs.sweep import row_shift_flags
    from stereo.geometry.homography import sweep_homographies

    H, W = 40, 150
    ref, srcs, ref_cam, cams = _rectified_line(rng, H, W)
    depths = np.linspace(0.5, 5.0, 18)
    n = np.array([0.0, 0.0, 1.0])
    homs = np.ascontiguousarray(
        np.stack([sweep_homographies(ref_cam.K, c.K, *relative_pose(ref_cam, c), n, depths) for c in cams]))
    avec = np.ascontiguousarray((np.linalg.inv(ref_cam.K).T @ n)[None, :] / depths[:, None])
    flags = row_shift_flags(homs, avec, H, W, 2)
    assert flags.all()
    hs, ws = H, W + 3
    stack = np.zeros((3, hs, ws), np.float32)
    for i, s in enumerate(srcs):
        stack[i, :, : s.shape[1]] = s
    sizes = np.array([s.shape for s in srcs], np.int64)
    z32, z64 = np.zeros((1, 1), np.float32), np.zeros((1, 1))
    out = []
    for f in (flags, np.zeros_like(flags)):
        vol = np.empty((H, W, len(depths)), np.float32)
        cnt = np.empty((H, W, len(depths)), np.uint8)
        K._sweep_tiles(ref, stack.reshape(3, -1), ws, sizes, homs, f, avec, 0, len(depths), K.COST_SSD, 2,
                       K.AGG_SUM, 3, 1, np.float32(65025), z32, z64, z64, vol, cnt, 10.0, 30.0)
        out.append((vol, cnt))
    np.testing.assert_array_equal(out[0][1], out[1][1])
    np.testing.assert_allclose(out[0][0], out[1][0], rtol=1e-6, atol=1e-3)
