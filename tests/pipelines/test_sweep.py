"""sweep(): rendered synthetic scenes recovered; bad input named; real data (Tsukuba 5 views, templeRing)."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import FormatError, InputError
from stereo.geometry.camera import Camera
from stereo.geometry.synthetic import make_scene
from stereo.pipelines.sweep import select_sources, source_scores, sweep, sweep_all


@pytest.fixture(scope="module")
def line_scene():
    return make_scene(layout="line", views=5)


def _bad1(scene, depth):
    """bad-1 (%) in disparity-equivalent units for the adjacent-view baseline; invalid pixels count as bad."""
    dg = scene.disparity(scene.depths[scene.ref])
    de = scene.disparity(depth)
    bad = ~np.isfinite(de) | (np.abs(de - dg) > 1.0)
    return 100.0 * bad.mean()


def _range(scene):
    d = scene.depths[scene.ref]
    return float(np.nanmin(d)) * 0.9, float(np.nanmax(d)) * 1.1


@pytest.mark.parametrize("layout,kw", [("line", {}), ("arc", dict(aggregate="best-k")),
                                       ("cross", dict(cost="sad", optimizer="sgm"))])
def test_synthetic_scene_recovered(layout, kw, line_scene):
    scene = line_scene if layout == "line" else make_scene(layout=layout, views=5)
    res = sweep(scene.images, scene.cameras, scene.ref, depth_range=_range(scene), planes=96, **kw)
    assert res.depth.dtype == np.float32 and res.depth.shape == (120, 160)
    assert res.depths.shape == (96,) and np.all(np.diff(1 / res.depths) < 0)
    assert len(res.sources) == 4 and scene.ref not in res.sources
    assert _bad1(scene, res.depth) < 3.0
    assert res.confidence.min() >= 0 and res.confidence.max() <= 1
    pts, cols = res.points()
    assert pts.shape[0] == np.isfinite(res.depth).sum() and cols.dtype == np.uint8


def test_kept_buffers_do_not_change_the_result(line_scene):
    """The volume, view-count and SGM buffers are kept between calls (stereo._arena): a call after others of
    different sizes (the buffers then hold their data) gives the bits of a call with fresh buffers."""
    from stereo import _arena

    s = line_scene
    kw = dict(depth_range=_range(s), planes=40, window=3)
    _arena.release()
    first = sweep(s.images, s.cameras, s.ref, **kw)  # fresh buffers
    sweep(s.images, s.cameras, s.ref, **dict(kw, planes=48))  # larger: new buffers, then kept
    sweep(s.images, s.cameras, "view1.png", **dict(kw, planes=36))  # another view into the kept buffers
    again = sweep(s.images, s.cameras, s.ref, **kw)
    np.testing.assert_array_equal(again.depth, first.depth)
    np.testing.assert_array_equal(again.confidence, first.confidence)


def test_more_views_beat_two(line_scene):
    s = line_scene
    rng = _range(s)
    two = sweep(s.images, s.cameras, s.ref, sources=["view3.png"], depth_range=rng, planes=96, window=3)
    five = sweep(s.images, s.cameras, s.ref, depth_range=rng, planes=96, window=3)
    assert _bad1(s, five.depth) < _bad1(s, two.depth)


def test_subpixel_in_inverse_depth(line_scene):
    s = line_scene
    kw = dict(depth_range=_range(s), planes=48)
    fine = sweep(s.images, s.cameras, s.ref, **kw)
    coarse = sweep(s.images, s.cameras, s.ref, subpixel=False, **kw)
    gt = s.disparity(s.depths[s.ref])
    e_f = np.nanmedian(np.abs(s.disparity(fine.depth) - gt))
    e_c = np.nanmedian(np.abs(s.disparity(coarse.depth) - gt))
    assert e_f < 0.7 * e_c


def test_sgm_subplane_fit_on_matching_costs(line_scene):
    """``subpixel_costs``: with SGM the sub-plane offset from the matching costs around the winner instead of
    the path sums (whose P1 steps pull the vertex towards the plane): ZNCC, 8 paths, the rendered line scene
    against its true depth."""
    s = line_scene
    gt = s.disparity(s.depths[s.ref])
    err = {}
    for flag in (False, True):
        r = sweep(s.images, s.cameras, s.ref, depth_range=_range(s), cost="zncc", window=5, paths=8,
                  subpixel_costs=flag)
        assert r.options["subpixel_costs"] is flag
        e = np.abs(s.disparity(r.depth) - gt)
        err[flag] = e[np.isfinite(e) & (e < 1)].mean()
    # measured 0.065 px (matching costs) against 0.084 px (path sums)
    assert err[True] < 0.075 and err[True] < 0.85 * err[False], err


def test_ad_census_keeps_depth_edges(line_scene):
    """The default AD-census cost against ZNCC 5x5 (both best-k + SGM) on the rendered line scene:
    fewer pixels off by more than 1 px within 3 px of the true depth edges (foreground fattening)."""
    from scipy import ndimage

    s = line_scene
    gt = s.disparity(s.depths[s.ref])
    gy, gx = np.gradient(gt)
    edge = ndimage.binary_dilation(np.hypot(gx, gy) > 0.5, iterations=3)
    bad = {}
    for label, kw in (("ad-census", {}), ("zncc", dict(cost="zncc", window=5, paths=8))):
        r = sweep(s.images, s.cameras, s.ref, depth_range=_range(s), **kw)
        assert r.options["cost"] == label
        e = np.abs(s.disparity(r.depth) - gt)
        bad[label] = 100 * (~(e[edge] <= 1)).mean()
    # measured 9.2 % against 11.5 %
    assert bad["ad-census"] < bad["zncc"] - 1.0, bad


def test_sweep_all_and_images_from_folder(tmp_path):
    import imageio.v3 as iio

    s = make_scene(views=3, width=64, height=48)
    for k, img in s.images.items():
        iio.imwrite(tmp_path / k, np.clip(np.rint(img), 0, 255).astype(np.uint8))
    cams = {k: Camera(c.K, c.R, c.t, c.width, c.height, k, {"depth_range": _range(s)}) for k, c in s.cameras.items()}
    seen = []
    out = sweep_all(tmp_path, cams, planes=32, on_result=lambda r: seen.append(r.name))
    assert list(out) == list(cams) == seen
    for k, r in out.items():
        assert r.name == k and np.isfinite(r.depth).mean() > 0.8
    half = sweep(tmp_path, cams, s.ref, planes=32, scale=0.5)
    assert half.depth.shape == (24, 32) and half.camera.width == 32


def test_select_sources():
    K = np.array([[100.0, 0, 50], [0, 100.0, 40], [0, 0, 1]])
    cams = {f"c{i}": Camera(K, np.eye(3), -np.array([0.1 * i, 0, 0]), 100, 80, f"c{i}") for i in range(6)}
    cams["same"] = Camera(K, np.eye(3), np.zeros(3), 100, 80, "same")
    assert select_sources(cams, "c2", 2) == ["c1", "c3"]
    assert "same" not in select_sources(cams, "c0", 6)
    # small angles (0.6-2.9 degrees at depth 10) are not excluded: the count is honoured
    assert sorted(select_sources(cams, "c0", 5, depth=10.0)) == ["c1", "c2", "c3", "c4", "c5"]


def test_select_sources_linear_rig_both_sides():
    """A nine-view linear rig (Middlebury 2003 layout, reference im2): every view is usable, the count is
    honoured, and a small count takes views on both sides of the reference."""
    K = np.array([[1000.0, 0, 225], [0, 1000.0, 187], [0, 0, 1]])
    cams = {f"im{i}": Camera(K, np.eye(3), -np.array([float(i), 0, 0]), 450, 375, f"im{i}") for i in range(9)}
    assert sorted(select_sources(cams, "im2", 8, depth_range=(70.0, 400.0))) == sorted(set(cams) - {"im2"})
    assert len(select_sources(cams, "im2", depth_range=(70.0, 400.0))) == 8
    four = select_sources(cams, "im2", 4, depth_range=(70.0, 400.0))
    assert len(four) == 4 and {"im0", "im1"} & set(four) and {"im3", "im4", "im5", "im6", "im7", "im8"} & set(four)


def test_select_sources_ring_neighbours_at_45_degrees():
    """A 16-view ring looking at its centre: the neighbours two steps away (45 degrees) are chosen too, the
    opposite side is not."""
    from stereo.geometry.synthetic import look_at

    K = np.array([[500.0, 0, 160], [0, 500.0, 120], [0, 0, 1]])
    cams = {}
    for i in range(16):
        a = 2 * np.pi * i / 16
        R, t = look_at([np.sin(a), 0.0, -np.cos(a)], [0.0, 0.0, 0.0])
        cams[f"v{i}"] = Camera(K, R, t, 320, 240, f"v{i}")
    auto = select_sources(cams, "v0", depth_range=(0.8, 1.2))
    assert {"v1", "v15", "v2", "v14"} <= set(auto)
    assert "v8" not in auto and "v7" not in auto
    assert len(select_sources(cams, "v0", 6, depth_range=(0.8, 1.2))) == 6
    scores = {s.name: s for s in source_scores(cams, "v0", depth_range=(0.8, 1.2))}
    assert abs(scores["v2"].angle - 45.0) < 1.0 and scores["v2"].overlap > 0.9


def test_sources_that_do_not_see_the_scene(line_scene):
    s = line_scene
    cams = dict(s.cameras)
    for name in cams:
        if name != s.ref:  # turn every source around: none sees the reference's frustum
            c = cams[name]
            R = np.diag([-1.0, 1.0, -1.0]) @ c.R
            cams[name] = Camera(c.K, R, -R @ c.center, c.width, c.height, name)
    with pytest.raises(InputError, match="no source view"):
        sweep(s.images, cams, s.ref, depth_range=_range(s))


def test_bad_inputs(line_scene):
    s = line_scene
    rng = _range(s)
    imgs = dict(s.images)
    with pytest.raises(InputError, match="camera missing for image 'extra.png'"):
        sweep({**imgs, "extra.png": imgs[s.ref]}, s.cameras, s.ref, depth_range=rng)
    with pytest.raises(InputError, match="image missing for camera 'view4.png'"):
        sweep({k: v for k, v in imgs.items() if k != "view4.png"}, s.cameras, s.ref, depth_range=rng)
    with pytest.raises(InputError, match="reference view 'nope.png' is not in the camera set"):
        sweep(imgs, s.cameras, "nope.png", depth_range=rng)
    with pytest.raises(InputError, match="near < far"):
        sweep(imgs, s.cameras, s.ref, depth_range=(5.0, 5.0))
    with pytest.raises(InputError, match="near < far"):
        sweep(imgs, s.cameras, s.ref, depth_range=(6.0, 5.0))
    with pytest.raises(InputError, match="near must be positive"):
        sweep(imgs, s.cameras, s.ref, depth_range=(0.0, 5.0))
    with pytest.raises(InputError, match="near must be positive"):
        sweep(imgs, s.cameras, s.ref, depth_range=(-1.0, 5.0))
    with pytest.raises(InputError, match="no depth range"):
        sweep(imgs, s.cameras, s.ref)
    with pytest.raises(InputError, match="is the reference view"):
        sweep(imgs, s.cameras, s.ref, sources=[s.ref], depth_range=rng)
    with pytest.raises(InputError, match="source view 'x' is not in the camera set"):
        sweep(imgs, s.cameras, s.ref, sources=["x"], depth_range=rng)
    with pytest.raises(InputError, match="unknown optimizer"):
        sweep(imgs, s.cameras, s.ref, depth_range=rng, optimizer="dp")
    with pytest.raises(InputError, match="bbox"):
        sweep(imgs, s.cameras, s.ref, bbox=((0, 0, 0), (1, -1, 1)))
    with pytest.raises(InputError, match="is 80x60, its camera says 160x120"):
        sweep({**imgs, s.ref: imgs[s.ref][::2, ::2]}, s.cameras, s.ref, depth_range=rng)
    with pytest.raises(FormatError, match="does not exist"):
        sweep("/nonexistent/folder", s.cameras, s.ref, depth_range=rng)


def test_folder_missing_image(tmp_path, line_scene):
    with pytest.raises(FormatError, match="image missing for camera 'view0.png'"):
        sweep(tmp_path, line_scene.cameras, line_scene.ref, depth_range=_range(line_scene))


# ------------------------------------------------------------------------------------------ real data

def tsukuba_setup(root):
    """The five Tsukuba views as posed cameras: on a line, equal spacing B, same K, R = I."""
    from stereo.io.images import read_image

    d = root / "middlebury2001" / "tsukuba"
    imgs = {f"col{k}": read_image(d / f"scene1.row3.col{k}.ppm") for k in range(1, 6)}
    h, w = imgs["col3"].shape[:2]
    f, B = 400.0, 0.1
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    # col k sits (k - 3) B to the right of col3: a point at depth z moves by f B (k - 3) / z to the left
    cams = {n: Camera(K, np.eye(3), -np.array([(int(n[3]) - 3) * B, 0, 0]), w, h, n) for n in imgs}
    return imgs, cams, f, B


def test_tsukuba_five_views_beat_two(shared_data):
    from stereo.io.images import read_image

    imgs, cams, f, B = tsukuba_setup(shared_data)
    ev = shared_data / "middlebury_v2eval" / "tsukuba"
    gt = read_image(ev / "groundtruth.png", gray=True) / 16.0
    nonocc = read_image(ev / "nonocc.png", gray=True) > 128
    kw = dict(depth_range=(f * B / 16.0, f * B / 0.5))  # adjacent-view disparity 0.5 ... 16
    bad = {}
    for label, src, extra in (("two", ["col4"], {}), ("five", None, {}),
                              ("old default", None, dict(planes=63, aggregate="sum", optimizer="wta",
                                                         median=0, weighted_median=False))):
        r = sweep(imgs, cams, "col3", sources=src, **kw, **extra)
        d = r.disparity(f, B)
        e = ~np.isfinite(d) | (np.abs(d - gt) > 1)
        bad[label] = 100 * e[nonocc].mean()
    # the default command: five views better than two and than two-view ``match --preset quality --fill``
    # (2.51 %), and far better than the old defaults (18.9 % in the issue; measured 2.33 % five views, 2.66 %
    # two views)
    assert bad["five"] < bad["two"] - 0.2, bad
    assert bad["five"] < 2.5 and bad["old default"] > 10.0, bad


def test_temple_black_background_gated(shared_data):
    """The default command on one templeRing view: the black background gets (almost) no depth, the object
    keeps all of it. Black background = pixels off the object's chroma silhouette (dilated 1 px) that are
    darker than 10 grey levels; measured 2.4 % of the valid pixels (21 % with the previous flat-region gate,
    64.5 % without a gate; the old test's ZNCC + --min-confidence 0.3 gave 5.0 % but lost 8.5 % of the
    object). The grey cloth the temple stands on keeps its depth (a real surface, outside the box)."""
    import cv2

    d = shared_data / "middlebury_mview" / "templeRing"
    bbox = ((-0.023121, -0.038009, -0.091940), (0.078626, 0.121636, -0.017395))
    r = sweep(d, d / "templeR_par.txt", "templeR0020.png", bbox=bbox, scale=0.5)
    img = r.image
    gray = img @ np.array([0.299, 0.587, 0.114], np.float32)
    obj = (img.max(axis=2) - img.min(axis=2)) > 25
    black = ~cv2.dilate(obj.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & (gray < 10)
    core = cv2.erode(obj.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    valid = np.isfinite(r.depth)
    X = r.camera.backproject(np.where(valid, r.depth, 1.0))
    lo, hi = np.array(bbox[0]) - 0.005, np.array(bbox[1]) + 0.005  # 5 mm tolerance (the box is ~10 cm)
    inside = np.all((X >= lo) & (X <= hi), axis=-1)
    assert valid.sum() > 5000
    assert (valid & black).sum() / valid.sum() < 0.05
    assert valid[core].mean() > 0.97 and inside[core & valid].mean() > 0.98


def _ring_sphere_scene(noise=0.7):
    """A textured sphere on a black background (sensor noise, clipped at 0) seen by five cameras on an arc."""
    from stereo.geometry.synthetic import look_at, render

    w, h = 160, 120
    K = np.array([[float(w), 0, (w - 1) / 2], [0, float(w), (h - 1) / 2], [0, 0, 1]])
    target = np.array([0.0, 0.0, 8.0])
    cams = {}
    for i in range(5):
        ang = (i - 2) * 0.5 / 8.0
        C = target + 8.0 * np.array([np.sin(ang), 0.0, -np.cos(ang)])
        R, t = (np.eye(3), np.zeros(3)) if i == 2 else look_at(C, target)
        cams[f"view{i}.png"] = Camera(K, R, t, w, h, f"view{i}.png")
    imgs, depths = render(cams, surfaces={"planes": [], "spheres": [(target, 1.6)]})
    rng = np.random.default_rng(1)
    imgs = {k: np.clip(v + rng.normal(0, noise, v.shape), 0, 255).astype(np.float32) for k, v in imgs.items()}
    return imgs, cams, depths["view2.png"]


def test_black_background_gated_object_kept():
    """Known geometry: the default sweep leaves the black background without depth and keeps the sphere;
    without the gate the background is filled (measured 82 % of the valid pixels)."""
    import cv2

    imgs, cams, gt = _ring_sphere_scene()
    obj = np.isfinite(gt)
    core = cv2.erode(obj.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    res = {}
    for label, kw in (("gate", {}), ("off", dict(min_texture=0))):
        r = sweep(imgs, cams, "view2.png", depth_range=(5.0, 12.0), **kw)
        valid = np.isfinite(r.depth)
        good = valid & (np.abs(r.depth - gt) < 0.02 * gt)
        res[label] = ((valid & ~obj).sum() / valid.sum(), valid[core].mean(), good[core].mean())
    assert res["gate"][0] < 0.03 and res["off"][0] > 0.3, res
    assert res["gate"][1] > 0.99 and res["gate"][2] > 0.9, res
    assert res["gate"][2] >= res["off"][2] - 0.01, res


def test_texture_gate_black_not_lit_flat():
    """texture_gate against a constructed image: a noisy black region is gated up to the edge of the texture
    beside it (the pixels whose centred window holds the edge too); a lit flat block, the texture and a small
    black speck inside the texture are kept."""
    from stereo.pipelines.sweep import texture_gate

    rng = np.random.default_rng(0)
    H, W = 120, 160
    img = np.clip(rng.normal(0.8, 0.6, (H, W)), 0, 255)  # black, with sensor noise
    img[:, 80:] = rng.uniform(40, 220, (H, 80))  # texture
    img[20:60, 100:140] = 180 + rng.normal(0, 0.6, (40, 40))  # a lit flat block (8 % of the image)
    img[90:96, 100:106] = np.clip(rng.normal(0.8, 0.6, (6, 6)), 0, None)  # a black speck (< 1 %)
    g = texture_gate(img.astype(np.float32), 7, 2.0)
    assert g[:, :80].all()  # the whole black region, up to the edge at column 80
    assert not g[:, 80:].any()  # texture, lit flat block and speck kept
    assert not texture_gate(img.astype(np.float32), 7, 0.0).any()  # 0 = off
