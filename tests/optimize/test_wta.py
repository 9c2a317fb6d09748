"""WTA and right-view WTA against NumPy, uniqueness test, the optimize() registry."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.optimize import OPTIMIZERS, optimize, wta, wta_right


def _uniq_ref(costs, k, u):
    """The documented test on one cost vector: keep k if best * (1 + u/100) < min outside k-1..k+1."""
    if u == 0:
        return True
    others = [c for j, c in enumerate(costs) if abs(j - k) > 1]
    return not others or float(costs[k]) * (1 + u / 100) < min(float(c) for c in others)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_wta_matches_numpy(dtype, rng):
    C = (rng.random((5, 7, 9)) * 200).astype(dtype)
    lab = wta(C)
    assert lab.dtype == np.int32
    np.testing.assert_array_equal(lab, np.argmin(C, axis=2))


@pytest.mark.parametrize("u", [0.0, 5.0, 25.0])
def test_wta_uniqueness(u, rng):
    C = rng.integers(0, 20, (6, 8, 7)).astype(np.uint8)  # many ties: the test has work to do
    lab = wta(C, uniqueness=u)
    k = np.argmin(C, axis=2)
    for y in range(6):
        for x in range(8):
            exp = k[y, x] if _uniq_ref(C[y, x], k[y, x], u) else -1
            assert lab[y, x] == exp
    if u > 0:
        assert (lab == -1).any()


@pytest.mark.parametrize("min_disp", [0, 2])
@pytest.mark.parametrize("u", [0.0, 10.0])
def test_wta_right_matches_numpy(min_disp, u, rng):
    H, W, D = 4, 9, 5
    C = rng.random((H, W, D)).astype(np.float32)
    lab = wta_right(C, min_disp=min_disp, uniqueness=u)
    for y in range(H):
        for x in range(W):
            ks = [k for k in range(D) if x + min_disp + k < W]
            if not ks:
                assert lab[y, x] == -1
                continue
            vals = np.array([C[y, x + min_disp + k, k] for k in ks])
            kb = int(np.argmin(vals))
            exp = kb if _uniq_ref(vals, kb, u) else -1
            assert lab[y, x] == exp


def test_wta_right_consistent_with_left_on_a_constant_shift():
    # a volume whose best hypothesis is k = 3 everywhere: right labels are 3 where the pair exists
    H, W, D = 3, 12, 6
    C = np.full((H, W, D), 10, np.uint8)
    C[:, :, 3] = 0
    r = wta_right(C, min_disp=1)
    assert (r[:, : W - 1 - 3] == 3).all()


def test_registry_and_errors(rng):
    assert set(OPTIMIZERS) == {"wta", "dp", "sgm"}
    C = rng.integers(0, 50, (5, 6, 4)).astype(np.uint8)
    np.testing.assert_array_equal(optimize(C), wta(C))
    lab = optimize(C, optimizer="sgm", paths=4, uniqueness=5.0)
    assert lab.shape == (5, 6) and lab.dtype == np.int32
    assert optimize(C, optimizer="DP").shape == (5, 6)
    with pytest.raises(InputError, match="valid names: dp, sgm, wta"):
        optimize(C, optimizer="graphcut")
    with pytest.raises(InputError, match="uniqueness"):
        wta(C, uniqueness=-1)


def test_import_is_light():
    import subprocess
    import sys

    code = "import sys, stereo.optimize; assert 'numba' not in sys.modules, 'numba imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def _confidence_ref(C):
    """Slow reference: first argmin and (c2 - c1) / c2 with c2 the best cost outside k* +- 1."""
    H, W, D = C.shape
    lab = np.zeros((H, W), np.int32)
    conf = np.zeros((H, W), np.float32)
    for y in range(H):
        for x in range(W):
            c = C[y, x].astype(np.float64)
            k = int(np.argmin(c))
            rest = [c[j] for j in range(D) if abs(j - k) > 1]
            lab[y, x] = k
            if rest and min(rest) > 0:
                conf[y, x] = np.float32((min(rest) - c[k]) / min(rest))
    return lab, conf


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_wta_confidence_against_numpy(rng, dtype):
    from stereo.optimize import wta_confidence

    for D in (1, 2, 3, 4, 9):
        C = rng.integers(0, 7, (5, 6, D)).astype(dtype)  # small range: many ties
        lab, conf = wta_confidence(C)
        ref_lab, ref_conf = _confidence_ref(C)
        np.testing.assert_array_equal(lab, ref_lab)
        np.testing.assert_array_equal(conf, ref_conf)
        np.testing.assert_array_equal(lab, wta(C))  # the same winner as wta


def test_wta_confidence_example():
    from stereo.optimize import wta_confidence

    vol = np.array([[[5, 1, 2, 4, 3], [1, 1, 1, 1, 1]]], np.float32)
    lab, conf = wta_confidence(vol)
    assert lab.tolist() == [[1, 0]]
    assert conf[0, 0] == pytest.approx((3 - 1) / 3)  # second minimum outside labels 0..2 is 3
    assert conf[0, 1] == 0.0
