"""Render docs/img/readme_motorcycle.png, the picture at the top of the README.

The Middlebury 2014 Motorcycle pair that ships with scikit-image (`skimage.data.stereo_motorcycle()`,
quarter size, 741x500) matched by `stereo.match(preset="default", fill=True)` and by OpenCV's StereoSGBM
(`stereo.pipelines.baselines.opencv_sgbm`, the peer of `stereo eval --compare`), both dense. Top row: the
left image and the two disparity maps (Turbo, one colour range for all three maps: the ground truth's 1st to
99th percentile); bottom row: the ground truth and the two error maps of `stereo.evaluate.error_map` at the
MiddEval3 threshold of 2 px (blue = within 2 px, yellow to red = 1-2x, 2-4x, 4-8x, > 8x, black = no ground
truth). Panels are half size; the PNG is palette-quantised to stay small. Run from the repository root:

    python docs/make_readme_figure.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OUT = ROOT / "docs" / "img" / "readme_motorcycle.png"
LABEL_H = 22


def _panel(rgb: np.ndarray, text: str) -> np.ndarray:
    """Half-size panel with a label strip above it."""
    import cv2

    small = cv2.resize(np.asarray(rgb, np.uint8), (rgb.shape[1] // 2, rgb.shape[0] // 2),
                       interpolation=cv2.INTER_AREA)
    strip = np.full((LABEL_H, small.shape[1], 3), 255, np.uint8)
    cv2.putText(strip, text, (4, LABEL_H - 7), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([strip, small], axis=0)


def main() -> int:
    from PIL import Image
    from skimage import data

    import stereo
    from stereo.evaluate import error_map, evaluate_disparity
    from stereo.io import colorize
    from stereo.pipelines.baselines import opencv_sgbm

    left, right, gt = data.stereo_motorcycle()
    gt = np.where(np.isfinite(gt), gt, np.nan).astype(np.float32)
    ndisp = int(16 * np.ceil((np.ceil(np.nanmax(gt)) + 1) / 16))
    ours = stereo.match(left, right, ndisp=ndisp, preset="default", fill=True).disparity
    peer = opencv_sgbm(left, right, ndisp=ndisp, fill=True)
    lo, hi = np.nanpercentile(gt, [1, 99])
    bad = {k: evaluate_disparity(d, gt, thresholds=(2.0,))["bad-2"] for k, d in (("ours", ours), ("peer", peer))}
    top = [_panel(left, "left image (Middlebury 2014 Motorcycle)"),
           _panel(colorize(ours, vmin=lo, vmax=hi)[0], "stereo, preset default"),
           _panel(colorize(peer, vmin=lo, vmax=hi)[0], "OpenCV StereoSGBM")]
    bottom = [_panel(colorize(gt, vmin=lo, vmax=hi)[0], "ground truth"),
              _panel(error_map(ours, gt, threshold=2.0), f"error, stereo: {bad['ours']:.1f} % over 2 px"),
              _panel(error_map(peer, gt, threshold=2.0), f"error, OpenCV: {bad['peer']:.1f} % over 2 px")]
    gap = np.full((top[0].shape[0], 4, 3), 255, np.uint8)
    rows = [np.concatenate([p for pair in zip(r, [gap] * 3) for p in pair][:-1], axis=1) for r in (top, bottom)]
    fig = np.concatenate([rows[0], np.full((4, rows[0].shape[1], 3), 255, np.uint8), rows[1]], axis=0)
    img = Image.fromarray(fig).quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    tmp = OUT.with_name("." + OUT.name + ".tmp.png")
    img.save(tmp, optimize=True)
    tmp.replace(OUT)
    print(f"wrote {OUT.relative_to(ROOT)} ({OUT.stat().st_size // 1024} KB): bad-2 (all pixels with ground truth) "
          f"stereo {bad['ours']:.2f} %, OpenCV StereoSGBM {bad['peer']:.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
