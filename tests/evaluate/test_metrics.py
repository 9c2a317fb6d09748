import math

import numpy as np
import pytest

from stereo.errors import InputError
from stereo.evaluate.metrics import (check_ground_truth, evaluate_disparity, evaluate_regions, mask_from_values,
                                     masks_from_kitti, masks_from_middeval3, masks_from_v2)

NAN = np.nan


def _hand():
    gt = np.array([[1.0, 2.0, 3.0], [4.0, NAN, 6.0]])
    pred = np.array([[1.2, 3.5, NAN], [4.0, 5.0, 0.0]])
    return pred, gt


def test_hand_computed_values():
    # errors over the 5 pixels with GT: 0.2, 1.5, inv, 0, 6  (the NaN-GT pixel is excluded)
    m = evaluate_disparity(*_hand())
    assert m["n"] == 5
    assert m["bad-0.5"] == pytest.approx(60.0)
    assert m["bad-1"] == pytest.approx(60.0)
    assert m["bad-2"] == pytest.approx(40.0)
    assert m["bad-4"] == pytest.approx(40.0)
    assert m["avg"] == pytest.approx((0.2 + 1.5 + 0 + 6) / 4)
    assert m["rms"] == pytest.approx(math.sqrt((0.04 + 2.25 + 0 + 36) / 4))
    # sorted errors 0, 0.2, 1.5, 6, inf: inverted-CDF quantiles
    assert m["A50"] == pytest.approx(1.5)
    assert m["A90"] == math.inf and m["A99"] == math.inf
    assert m["invalid"] == pytest.approx(20.0)
    assert m["D1"] == pytest.approx(40.0)  # 6 px on gt 6 and the invalid pixel


def test_any_threshold_and_strict_comparison():
    gt = np.zeros((1, 4))
    pred = np.array([[0.0, 0.5, 1.0, 1.5]])
    m = evaluate_disparity(pred, gt, thresholds=(0.5, 1.25, 0.0))
    assert m["bad-0.5"] == pytest.approx(50.0)  # 0.5 is not > 0.5
    assert m["bad-1.25"] == pytest.approx(25.0)
    assert m["bad-0"] == pytest.approx(75.0)
    assert "bad-1" not in m


def test_quantiles_even_count():
    gt = np.zeros((1, 4))
    pred = np.array([[3.0, 0.0, 2.0, 1.0]])
    m = evaluate_disparity(pred, gt)
    assert m["A50"] == 1.0 and m["A90"] == 3.0 and m["A95"] == 3.0


def test_d1_is_absolute_and_relative():
    gt = np.array([[100.0, 50.0, 10.0, 10.0]])
    pred = gt + np.array([[4.0, 4.0, 2.9, -3.5]])
    m = evaluate_disparity(pred, gt)
    # 4 on 100 (< 5 %): no; 4 on 50 (> 2.5): yes; 2.9 (< 3 px): no; 3.5 on 10: yes
    assert m["D1"] == pytest.approx(50.0)


def test_mask_and_border():
    pred, gt = _hand()
    mask = np.array([[True, True, False], [True, True, True]])
    m = evaluate_disparity(pred, gt, mask=mask)
    assert m["n"] == 4 and m["invalid"] == 0.0
    assert m["bad-1"] == pytest.approx(50.0)  # 1.5 and 6 of 0.2, 1.5, 0, 6
    g = np.arange(25, dtype=float).reshape(5, 5)
    p = g.copy()
    p[0, :] = NAN
    mb = evaluate_disparity(p, g, border=1)
    assert mb["n"] == 9 and mb["bad-1"] == 0.0
    assert evaluate_disparity(p, g)["invalid"] == pytest.approx(20.0)


def test_inf_gt_is_unknown_inf_pred_is_invalid():
    gt = np.array([[1.0, np.inf, 2.0]])
    pred = np.array([[1.0, 1.0, np.inf]])
    m = evaluate_disparity(pred, gt)
    assert m["n"] == 2 and m["invalid"] == 50.0 and m["bad-4"] == 50.0 and m["avg"] == 0.0


def test_empty_region_gives_nan():
    pred, gt = _hand()
    m = evaluate_disparity(pred, gt, mask=np.zeros(gt.shape, bool))
    assert m["n"] == 0 and math.isnan(m["bad-1"]) and math.isnan(m["avg"]) and math.isnan(m["D1"])


def test_all_invalid_prediction():
    gt = np.ones((2, 2))
    m = evaluate_disparity(np.full((2, 2), NAN), gt)
    assert m["bad-0.5"] == 100.0 and m["invalid"] == 100.0 and math.isnan(m["avg"]) and m["A50"] == math.inf


def test_against_naive_reference(rng):
    gt = rng.uniform(0, 30, (17, 23))
    gt[rng.random(gt.shape) < 0.1] = NAN
    pred = gt + rng.normal(0, 2, gt.shape)
    pred[rng.random(gt.shape) < 0.05] = NAN
    mask = rng.random(gt.shape) < 0.7
    m = evaluate_disparity(pred, gt, mask=mask, thresholds=(0.7, 3.3))
    errs, n = [], 0
    for r in range(gt.shape[0]):
        for c in range(gt.shape[1]):
            if mask[r, c] and not np.isnan(gt[r, c]):
                n += 1
                errs.append((abs(pred[r, c] - gt[r, c]) if not np.isnan(pred[r, c]) else None, gt[r, c]))
    assert m["n"] == n
    for t in (0.7, 3.3):
        assert m[f"bad-{t:g}"] == pytest.approx(100 * sum(e is None or e > t for e, _ in errs) / n)
    valid = [e for e, _ in errs if e is not None]
    assert m["avg"] == pytest.approx(sum(valid) / len(valid))
    assert m["rms"] == pytest.approx(math.sqrt(sum(e * e for e in valid) / len(valid)))
    assert m["D1"] == pytest.approx(100 * sum(e is None or (e > 3 and e > 0.05 * abs(g)) for e, g in errs) / n)
    full = sorted(math.inf if e is None else e for e, _ in errs)
    assert m["A90"] == full[math.ceil(0.9 * n) - 1]


def test_regions():
    pred, gt = _hand()
    res = evaluate_regions(pred, gt)
    assert list(res) == ["all"] and res["all"]["n"] == 5
    res = evaluate_regions(pred, gt, {"top": np.array([[1, 1, 1], [0, 0, 0]]), "bottom": np.array([[0, 0, 0], [1, 1, 1]])})
    assert res["top"]["n"] == 3 and res["bottom"]["n"] == 2
    assert res["top"]["invalid"] == pytest.approx(100 / 3)


@pytest.mark.parametrize("kwargs, match", [
    (dict(pred=np.zeros((2, 3)), gt=np.zeros((3, 2))), "same size"),
    (dict(pred=np.zeros((2, 2)), gt=np.zeros((2, 2)), mask=np.ones((3, 3), bool)), "mask"),
    (dict(pred=np.zeros((2, 2)), gt=np.zeros((2, 2)), thresholds=(-1,)), "threshold"),
    (dict(pred=np.zeros((2, 2, 2)), gt=np.zeros((2, 2))), "2-D"),
    (dict(pred=np.zeros((2, 2)), gt=np.zeros((2, 2)), border=-1), "border"),
])
def test_bad_input(kwargs, match):
    pred, gt = kwargs.pop("pred"), kwargs.pop("gt")
    with pytest.raises(InputError, match=match):
        evaluate_disparity(pred, gt, **kwargs)


def test_mask_readers():
    non = np.array([[255, 0], [255, 255]], np.uint8)
    all_ = np.full((2, 2), 255, np.uint8)
    disc = np.array([[255, 0], [128, 128]], np.uint8)
    m = masks_from_v2(np.dstack([non] * 3), all_, disc)
    assert m["nonocc"].tolist() == [[True, False], [True, True]]
    assert m["all"].all() and m["disc"].tolist() == [[True, False], [False, False]]
    m3 = masks_from_middeval3(np.array([[255, 128], [0, 255]], np.uint8))
    assert m3["nonocc"].tolist() == [[True, False], [False, True]]
    assert m3["all"].tolist() == [[True, True], [False, True]]
    k = masks_from_kitti(np.array([[1.0, NAN]]), np.array([[1.0, 2.0]]))
    assert k["nonocc"].tolist() == [[True, False]] and k["all"].tolist() == [[True, True]]
    assert mask_from_values(disc).tolist() == [[True, False], [False, False]]
    assert mask_from_values(np.array([[0, 1]], np.uint8)).tolist() == [[False, True]]
    assert mask_from_values(np.array([[65535, 300]], np.uint16)).tolist() == [[True, False]]


def test_check_ground_truth_refuses_nothing_to_evaluate():
    _, gt = _hand()
    check_ground_truth(gt)
    with pytest.raises(InputError, match="^no pixel to evaluate: --gt 'g.npy' has no known disparity$"):
        check_ground_truth(np.full((2, 3), NAN), name="--gt 'g.npy'")
    with pytest.raises(InputError, match="no known disparity inside the masks"):
        check_ground_truth(gt, masks={"a": np.isnan(gt), "b": np.zeros(gt.shape, bool)})
    check_ground_truth(gt, masks={"a": np.isnan(gt), "b": np.ones(gt.shape, bool)})  # one region is enough
