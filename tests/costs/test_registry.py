import subprocess
import sys

import numpy as np
import pytest

from stereo.costs import COSTS, build_volume
from stereo.errors import InputError

EXPECTED = {"ad", "sd", "bt", "census", "sad", "ssd", "ncc", "zncc", "ad-census", "asw"}


def test_registry_names():
    assert set(COSTS) == EXPECTED


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_every_cost_builds_a_volume(rng, name):
    L = rng.integers(0, 256, (12, 17, 3)).astype(np.float32)
    R = np.roll(L, -2, axis=1)
    win = {"census": 3, "ad-census": (3, 5), "asw": 5}.get(name, None if name in ("ad", "sd", "bt") else 3)
    v = build_volume(L, R, cost=name, min_disp=1, ndisp=4, window=win)
    assert v.shape == (12, 17, 4) and v.flags.c_contiguous
    assert v.dtype == (np.uint8 if name in ("census", "ad-census") else np.float32)
    # every out-of-image hypothesis (c - d < 0) carries the volume's maximum
    assert np.all(v[:, 0, :] == v.max())
    # true disparity 2 = hypothesis 1 wins in the textured interior
    assert np.mean(v[2:-2, 6:-3].argmin(axis=2) == 1) > 0.8


def test_registry_dispatch_equals_builders(rng):
    from stereo.costs.census import census_volume
    from stereo.costs.window import zncc_volume

    L = rng.integers(0, 256, (12, 17)).astype(np.float32)
    R = rng.integers(0, 256, (12, 17)).astype(np.float32)
    np.testing.assert_array_equal(build_volume(L, R, ndisp=3), census_volume(L, R, ndisp=3))
    np.testing.assert_array_equal(build_volume(L, R, cost="ZNCC", ndisp=3, window=5),
                                  zncc_volume(L, R, ndisp=3, window=5))


def test_registry_errors(rng):
    L = rng.integers(0, 256, (12, 17)).astype(np.float32)
    with pytest.raises(InputError, match="valid names: ad, ad-census, asw, bt"):
        build_volume(L, L, cost="sobel", ndisp=3)
    with pytest.raises(InputError, match="pixel cost"):
        build_volume(L, L, cost="ad", ndisp=3, window=5)
    with pytest.raises(InputError, match="does not take"):
        build_volume(L, L, cost="census", ndisp=3, truncate=3)
    with pytest.raises(InputError, match="odd"):
        build_volume(L, L, cost="sad", ndisp=3, window=4)


def test_import_is_light():
    code = "import sys, stereo.costs; assert 'numba' not in sys.modules, 'numba imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_check_cost_window_is_the_builders_rule_without_images(rng):
    from stereo.costs import check_cost_window

    assert check_cost_window("ad-census") == (7, 9) and check_cost_window("SAD", 5) == 5
    assert check_cost_window("ad") is None and check_cost_window("bt", 1) == 1
    L = rng.integers(0, 256, (12, 70)).astype(np.float32)
    for cost, window, msg in (("census", 4, "odd"), ("ad-census", (5, 4), "odd"), ("census", (9, 9), "64 neighbours"),
                              ("sad", 53, "at most 51"), ("asw", 103, "at most 101"), ("asw", 4, "odd"),
                              ("ad", 5, "pixel cost")):
        with pytest.raises(InputError, match=msg):
            check_cost_window(cost, window)
        with pytest.raises(InputError, match=msg):  # the builder says the same
            build_volume(L, L, cost=cost, ndisp=3, window=window)
