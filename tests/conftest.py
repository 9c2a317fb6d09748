"""Shared fixtures. Real datasets are read from ../shared/data (or $STEREO_DATA) and tests that need
them skip cleanly when they are absent.

Which ``stereo`` is tested: the installed package (``pip install ".[test]" && python -m pytest``, as CI
does), so that a packaging mistake fails the tests; the source tree is removed from ``sys.path`` and the
run stops if ``stereo`` would still come from it. Developers test the source tree by putting it on
``PYTHONPATH`` explicitly (``PYTHONPATH=$PWD python -m pytest``) or with ``STEREO_TEST_SOURCE=1``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _same(entry: str, folder: Path) -> bool:
    try:
        return Path(entry or os.getcwd()).resolve() == folder
    except OSError:
        return False


#: "source" when the source tree is tested on purpose, else "installed"
TEST_MODE = ("source" if os.environ.get("STEREO_TEST_SOURCE") == "1"
             or any(_same(p, REPO) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p)
             else "installed")
if TEST_MODE == "installed":  # `python -m pytest` put the current folder (the source tree) first
    sys.path[:] = [p for p in sys.path if not _same(p, REPO)]


def pytest_configure(config):
    config.addinivalue_line("markers", "compile_notice: keep the command line's first-compile notice on")
    try:
        import stereo
    except ImportError:
        pytest.exit("stereo is not installed: pip install \".[test]\" (or test the source tree with "
                    "PYTHONPATH=$PWD python -m pytest)", returncode=4)
    where = Path(stereo.__file__).resolve().parent
    if TEST_MODE == "installed" and where == REPO / "stereo":
        pytest.exit(f"stereo would be imported from the source tree ({where}), not the installed package; "
                    f"install it with pip install \".[test]\" (not -e), or set STEREO_TEST_SOURCE=1", returncode=4)


@pytest.fixture(autouse=True)
def _quiet_first_compile(request, monkeypatch):
    """The command line's one-line notice that kernels are being compiled (cli._common) goes to whichever
    test compiles a kernel first on a cold cache: tests that count a command's output lines would depend on
    the order and on the cache. It is off except in tests marked ``compile_notice``, which check it."""
    if request.node.get_closest_marker("compile_notice"):
        return
    try:
        import cli._common as common
    except ImportError:  # the CLI is not importable here
        return
    monkeypatch.setattr(common, "_say_compiling", lambda: None)


@pytest.fixture
def package_env(tmp_path):
    """(env, cwd) for subprocesses that must import the same ``stereo`` as the tests."""
    import stereo

    env = dict(os.environ)
    root = str(Path(stereo.__file__).resolve().parents[1])
    env["PYTHONPATH"] = root if TEST_MODE == "source" else os.pathsep.join(
        p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and not _same(p, REPO))
    return env, str(tmp_path)


def package_dir() -> Path:
    """The folder of the ``stereo`` package under test."""
    import stereo

    return Path(stereo.__file__).resolve().parent


def shared_data_dir() -> Path | None:
    env = os.environ.get("STEREO_DATA")
    cands = [Path(env)] if env else []
    cands.append(REPO.parent / "shared" / "data")
    for c in cands:
        if c.is_dir():
            return c
    return None


@pytest.fixture
def shared_data():
    """Path of ../shared/data; skips the test when it is absent."""
    d = shared_data_dir()
    if d is None:
        pytest.skip("../shared/data is not present")
    return d


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_dot_pair(disparity: np.ndarray, *, seed: int = 0, blur: float = 0.8, noise: float = 0.0):
    """Rectified pair with a known left disparity map: a random-dot texture T(r, x) seen as the right image
    R(r, x) = T(r, x) and the left image L(r, c) = T(r, c - d(r, c)) (linear interpolation).

    Occlusions follow from the map itself (no depth ordering is simulated), so tests judge pixels away from
    disparity jumps and borders.
    """
    import cv2

    g = np.random.default_rng(seed)
    h, w = disparity.shape
    tex = g.uniform(0, 255, size=(h, w + 8)).astype(np.float32)
    if blur > 0:
        tex = cv2.GaussianBlur(tex, (0, 0), blur)
        tex = (tex - tex.min()) / (np.ptp(tex) + 1e-6) * 255
    xs = np.arange(w, dtype=np.float32)[None, :] - disparity.astype(np.float32) + 4
    mapx = xs.astype(np.float32)
    mapy = np.repeat(np.arange(h, dtype=np.float32)[:, None], w, axis=1)
    left = cv2.remap(tex, mapx, mapy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    right = tex[:, 4:4 + w].copy()
    if noise > 0:
        left = left + g.normal(0, noise, left.shape).astype(np.float32)
        right = right + g.normal(0, noise, right.shape).astype(np.float32)
    return np.clip(left, 0, 255).astype(np.float32), np.clip(right, 0, 255).astype(np.float32)


def layered_pair(layers, *, seed: int = 0, blur: float = 0.8, oversample: int = 8):
    """Physically consistent rectified pair of fronto-parallel-or-slanted layers with occlusions.

    ``layers``: list of ``(H, W)`` float disparity maps of the layers in left-image coordinates, NaN where a
    layer is absent. Each layer carries its own random-dot texture fixed to the surface (indexed by the
    left-image column); each view sees the nearest layer (largest disparity). Returns ``(left, right, gt)``
    with ``gt`` the disparity of the visible layer in the left view (the right view is rendered by
    splatting finely sampled surface points, so half-occluded regions appear as in real pairs).
    """
    import cv2

    g = np.random.default_rng(seed)
    h, w = layers[0].shape
    texs = []
    for _ in layers:
        t = g.uniform(0, 255, size=(h, w + 2)).astype(np.float32)
        t = cv2.GaussianBlur(t, (0, 0), blur) if blur > 0 else t
        texs.append((t - t.min()) / (np.ptp(t) + 1e-6) * 255)
    stack = np.stack([np.where(np.isfinite(d), d, -np.inf) for d in layers])
    gt = stack.max(axis=0).astype(np.float32)
    vis = stack.argmax(axis=0)
    left = np.zeros((h, w), np.float32)
    for i, t in enumerate(texs):
        left[vis == i] = t[:, :w][vis == i]
    right = np.zeros((h, w), np.float32)
    u = np.arange(w * oversample, dtype=np.float64) / oversample
    cols = np.arange(w)
    for r in range(h):
        xs, vals, ds = [], [], []
        for i, d in enumerate(layers):
            du = np.interp(u, cols, d[r])  # NaN where the layer is absent
            ok = np.isfinite(du)
            xs.append(np.floor(u[ok] - du[ok] + 0.5).astype(int))
            vals.append(np.interp(u[ok], np.arange(w + 2), texs[i][r]))
            ds.append(du[ok])
        x, val, dd = np.concatenate(xs), np.concatenate(vals), np.concatenate(ds)
        m = (x >= 0) & (x < w)
        x, val, dd = x[m], val[m], dd[m]
        best = np.full(w, -np.inf)
        np.maximum.at(best, x, dd)
        keep = dd >= best[x] - 0.25  # the nearest surface (within a quarter pixel of disparity)
        acc = np.bincount(x[keep], weights=val[keep], minlength=w)
        cnt = np.bincount(x[keep], minlength=w)
        right[r] = np.where(cnt > 0, acc / np.maximum(cnt, 1), 0)
    return left.astype(np.float32), right.astype(np.float32), gt


@pytest.fixture
def planes_scene():
    """(left, right, gt): a fronto-parallel background (d = 8) with a slanted plane (d from 14 to 20) in
    front, rendered with its occlusions."""
    h, w = 96, 128
    r, c = np.mgrid[0:h, 0:w].astype(np.float32)
    back = np.full((h, w), 8.0, np.float32)
    front = np.full((h, w), np.nan, np.float32)
    inside = (r > 24) & (r < 72) & (c > 40) & (c < 100)
    front[inside] = 14.0 + 6.0 * (c[inside] - 40) / 60.0
    return layered_pair([back, front], seed=3)


def _unprivileged(cmd: list[str]) -> list[str]:
    """``cmd`` run so that permission bits bind: as is for a normal user; for root (whose capabilities
    ignore them) under ``setpriv`` without the file-permission capabilities. Skips the test when root
    has no ``setpriv``."""
    import shutil

    if not hasattr(os, "getuid") or os.getuid() != 0:
        return cmd
    sp = shutil.which("setpriv")
    if sp is None:
        pytest.skip("running as root without setpriv: permission bits cannot be tested")
    return [sp, "--bounding-set=-dac_override,-dac_read_search,-fowner", "--inh-caps=-dac_override", *cmd]


@pytest.fixture
def unprivileged():
    """A function wrapping a command line so that file permission bits bind (see :func:`_unprivileged`)."""
    return _unprivileged
