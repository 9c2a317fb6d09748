"""bench/make_results.py's summary pivot and bar charts, on a hand-made summary (no benchmark run)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mr():
    sys.path.insert(0, str(REPO / "bench"))
    try:
        spec = importlib.util.spec_from_file_location("make_results", REPO / "bench" / "make_results.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.path.remove(str(REPO / "bench"))


SUMMARY = [("Set A", "bad-1", "ours", "nonocc", 2.5, 3), ("Set A", "bad-1", "peer", "nonocc", 4.0, 3),
           ("Set A", "bad-1", "ours", "all", 6.0, 3), ("Set A", "bad-1", "peer", "all", 5.5, 3),
           ("Set B", "D1", "peer", "nonocc", 7.25, 2)]


def test_pivot_has_methods_as_columns_and_bolds_the_best(mr):
    lines = mr.pivot_lines(SUMMARY, ["ours", "peer"])
    assert lines[0] == "| dataset | metric | region | scenes | ours | peer |"
    assert lines[2] == "| Set A | bad-1 | nonocc | 3 | **2.50** | 4.00 |"
    assert lines[3] == "| Set A | bad-1 | all | 3 | 6.00 | **5.50** |"
    assert lines[4] == "| Set B | D1 | nonocc | 2 |  | **7.25** |"  # a method without a value: empty cell
    assert len(lines) == 5


def test_bar_chart_is_a_png(mr, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "chart.png"
    assert mr.bar_chart(out, "Set A", "bad-1", SUMMARY[:4], ["ours", "peer"])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import imageio.v3 as iio

    assert iio.imread(out).shape[1] == 700  # 7 in at 100 dpi
