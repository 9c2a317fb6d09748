"""stereo.pipelines.batch: dataset scenes as tasks of a scheduler."""

from __future__ import annotations

import os

import cv2
import numpy as np

from stereo.evaluate.datasets import find_scenes
from stereo.pipelines import batch, schedule


def _v2(folder, seed=0):
    folder.mkdir(parents=True)
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (40, 69)).astype(np.float32), (3, 3), 0.7)
    cv2.imwrite(str(folder / "imL.png"), np.rint(base[:, :64]).astype(np.uint8))
    cv2.imwrite(str(folder / "imR.png"), np.rint(base[:, 5:]).astype(np.uint8))
    cv2.imwrite(str(folder / "groundtruth.png"), np.full((40, 64), 5 * 8, np.uint8))
    (folder / "info.txt").write_text("8\n16\n")


def test_a_broken_scene_does_not_make_the_workers_look_unshared(tmp_path, monkeypatch):
    _v2(tmp_path / "data" / "good")
    _v2(tmp_path / "data" / "broken")
    (tmp_path / "data" / "broken" / "imR.png").unlink()
    asked = []

    class Session:  # a scheduler whose workers see the client's files
        def __init__(self, *a, **k):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def shares_files(self, paths):
            asked.extend(paths)
            return all(os.path.exists(p) for p in paths)

    monkeypatch.setattr(schedule, "DaskSession", Session)
    monkeypatch.setattr(schedule, "run_tasks", lambda fn, tasks, **k: [fn(t) for t in tasks])
    out = tmp_path / "out"
    rows = batch.evaluate_scenes(find_scenes(tmp_path / "data"), {"opencv-bm": ("opencv-bm", False, {})},
                                 thresholds=(1.0,), out=out, scheduler="tcp://127.0.0.1:8786")
    assert asked and all(os.path.exists(p) for p in asked)
    broken = [r for r in rows if r["scene"] == "broken"]
    assert len(broken) == 1 and "imR.png" in broken[0]["error"]
    assert (out / "good" / "opencv-bm.pfm").is_file() and (out / "results.csv").is_file()
