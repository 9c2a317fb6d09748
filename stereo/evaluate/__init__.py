"""stereo.evaluate: Middlebury / KITTI metrics, dataset readers, result tables and error maps.

- :func:`evaluate_disparity`, :func:`evaluate_regions` (``metrics``): bad-t, avg, rms, A50-A99, invalid, D1;
  :func:`check_ground_truth`: refuse a ground truth with no pixel to evaluate.
- :func:`find_scenes`, :func:`load_scene`, :class:`Scene`, :func:`read_mask` (``datasets``).
- :func:`derive_masks` (``regions``): occlusion / discontinuity regions from the ground truth.
- :func:`evaluate_dataset`, :func:`evaluate_scene` (``run``): methods x scenes x regions rows.
- :func:`format_table`, :func:`write_tables` (``tables``); :func:`error_map` (``errormap``).

The protocol (what counts as invalid, excluded pixels, default thresholds) is in docs/evaluation.md.
Loaded lazily.
"""

from __future__ import annotations

from .._lazy import lazy_getattr

_API = {
    "evaluate_disparity": "metrics",
    "evaluate_regions": "metrics",
    "check_ground_truth": "metrics",
    "BENCHMARK_METRIC": "metrics",
    "DEFAULT_THRESHOLDS": "metrics",
    "find_scenes": "datasets",
    "load_scene": "datasets",
    "read_mask": "datasets",
    "Scene": "datasets",
    "derive_masks": "regions",
    "evaluate_dataset": "run",
    "evaluate_scene": "run",
    "format_table": "tables",
    "write_tables": "tables",
    "error_map": "errormap",
    "write_error_map": "errormap",
}

__all__ = sorted(_API)


__getattr__ = lazy_getattr(__name__, _API, globals())


def __dir__():
    return __all__
