"""Tiled matching: any image size in bounded memory, the same pipeline on every tile.

:func:`stereo.match` comes here when the memory estimate of the whole pair (:func:`estimate_memory`)
exceeds ``max_memory``, or when ``tile=`` forces tiles. The pair is cut into tiles (full-width row bands
whenever a band fits, else tiles of rows and columns), each tile is matched by the unchanged pipeline with
an overlap margin around it, its interior is kept and the interiors are stitched. The whole-map refinement
steps (speckle removal, median, hole filling, weighted median) then run once on the stitched map, so they
give the same answer at seams as on one piece. What runs per tile is cost, optimiser, left-right check
and subpixel fit: all local, given enough margin.

Margins (:func:`tile_margins`): a band needs, above and below, the half-height of the cost window (plus
twice the guided cost filter's radius when it is on) and, for SGM, rows for the vertical paths to settle
(:data:`SGM_SETTLE`, measured on the shared Middlebury scenes; docs/scale.md). A tile that does not span the full width also needs, on each side, the disparity range
(the left pixel's match and the right view's candidates for the left-right check must lie inside the
tile) plus the half-width of the window and the settling length of the horizontal paths. Scanline DP is
not local along a row: it is tiled in full-width bands only.

Tasks run through :func:`stereo.pipelines.schedule.run_tasks` (serially, or on Dask workers: the same
bits). Images travel to Dask workers by path when the pair was given as files the workers see, else as
the tile's pixels.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .. import _validate
from .._validate import as_gray, as_image
from ..errors import InputError, ResourceError

#: (rows, columns) SGM's vertical and horizontal paths need to forget where a tile starts. Measured with
#: 128x128 tiles on the shared Middlebury 2005/2006 and MiddEval3 scenes (``bench/bench_scale.py --seams``):
#: with 32 / 64 rows the most textureless scenes (Midd1, Midd2, Monopoly) kept only 97.4 / 98.3 % of the
#: pixels within 1 px of the untiled map, with 128 rows 99.9 %; columns settle sooner (64 plus the
#: disparity range gave 99.6 % on Midd2 in full-height tiles).
SGM_SETTLE = (128, 64)

#: when ``max_memory`` is not given: this fraction of the available memory, at most
#: :data:`DEFAULT_MEMORY_CAP` (larger pieces are slower, not faster: 3000x2000 with 256 disparities took
#: 34.9 s in one piece of 6.2 GiB and 15.5 s in four bands under 2.5 GiB, most of the difference being the
#: page faults of the large volumes)
DEFAULT_MEMORY_FRACTION = 0.5
DEFAULT_MEMORY_CAP = 4 << 30

#: peak bytes of one untiled :func:`stereo.match` call per pixel and disparity, by (optimiser, cost
#: family), measured as the peak RSS above the process before the call on 1000x1000 pairs with 16 and 64
#: disparities (the slope), rounded up by about 5 % (docs/scale.md has the table)
BYTES_PER_ENTRY = {
    ("sgm", "uint8-5bit"): 4.4,  # presets: 5-bit AD-census, 4 paths in 8-bit arithmetic (volume + 3)
    ("sgm", "uint8"): 6.3,       # census or 8 paths: uint16 pass halves
    ("sgm", "float32"): 9.8,     # float volume + its uint8 quantisation + pass halves
    ("wta", "uint8"): 2.2,
    ("wta", "float32"): 5.2,
    ("dp", "uint8"): 1.4,
    ("dp", "float32"): 4.5,
}
#: extra bytes per pixel and disparity, and per pixel, of the guided cost filter (float32 volume, the
#: colour guide's per-pixel statistics; the ``local`` preset measured 35.9 per pixel and disparity and 713
#: per pixel in all)
GUIDED_BYTES_PER_ENTRY = 34.0
GUIDED_BYTES_PER_PIXEL = 640.0
#: bytes per pixel independent of the range (measured intercepts 20-64: guide, disparity maps of both
#: views, refinement) plus the float32 pair of a tile (24)
BYTES_PER_PIXEL = 96.0
#: bytes per pixel the tiler keeps for the whole pair beside the images: while tiles run, the stitched
#: map (4); afterwards the refinement on the stitched map (its copies, speckle labels and OpenCV's
#: buffers, about 24)
STITCH_BYTES_PER_PIXEL = 4.0
REFINE_BYTES_PER_PIXEL = 24.0
_COST_DTYPE = {"census": "uint8", "ad-census": "uint8"}

#: smallest interior of an automatic tile (rows, columns)
MIN_TILE = (32, 64)


def parse_size(text: Any, name: str = "max_memory") -> int:
    """Bytes from a number or a string such as ``3G``, ``3GiB``, ``512M``, ``2.5e9``.

    Parameters
    ----------
    text : int, float or str
        Plain numbers are bytes; suffixes K, M, G, T (optionally followed by B or iB) are powers of 1024.
    name : str, default "max_memory"
        The option's name in error messages.

    Returns
    -------
    int
        Bytes (> 0).
    """
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        value = float(text)
    else:
        s = str(text).strip().upper().replace(" ", "")
        for suffix in ("IB", "B"):
            if s.endswith(suffix) and len(s) > len(suffix) and s[-len(suffix) - 1] in "KMGT":
                s = s[: -len(suffix)]
                break
        mult = 1
        if s and s[-1] in "KMGT":
            mult = 1024 ** ("KMGT".index(s[-1]) + 1)
            s = s[:-1]
        try:
            value = float(s) * mult
        except ValueError:
            raise InputError(f"{name} must be a size such as 3G, 512M or a number of bytes, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a positive size such as 3G, got {text!r}")
    return int(value)


def parse_tile(value: Any) -> tuple[int, int] | None:
    """``(rows, cols)`` of a tile from ``"HxW"``, ``(H, W)`` or ``K`` (square); None stays None.

    Parameters
    ----------
    value : str, int, tuple or None

    Returns
    -------
    tuple of int or None
        Positive rows and columns of a tile's interior.
    """
    if value is None:
        return None
    if isinstance(value, str):
        text = value.lower().replace(" ", "")
        parts = text.split("x") if "x" in text else [text, text]
        try:
            if len(parts) != 2:
                raise ValueError
            th, tw = int(parts[0]), int(parts[1])
        except ValueError:
            raise InputError(f"tile must be HxW (rows x columns, e.g. 512x1024), got {value!r}") from None
    elif isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        th = tw = int(value)
    else:
        try:
            th, tw = (int(v) for v in value)
        except (TypeError, ValueError):
            raise InputError(f"tile must be HxW (rows x columns, e.g. 512x1024), got {value!r}") from None
    if th <= 0 or tw <= 0:
        raise InputError(f"tile must have positive rows and columns (HxW), got {th}x{tw}")
    return th, tw


def _window_half(opts: dict) -> tuple[int, int]:
    """Half-height and half-width of the support of one cost value (cost window, BT's neighbours, the
    guided cost filter)."""
    from ..costs import COSTS

    name = str(opts["cost"]).lower()
    win = opts.get("window")
    info = COSTS.get(name)
    if win is None and info is not None:
        win = info.default_window
    if win is None:
        wy = wx = 1  # pixel costs (BT looks at the neighbours)
    elif isinstance(win, (tuple, list)):
        wy, wx = int(win[0]) // 2, int(win[1]) // 2
    else:
        wy = wx = int(win) // 2
    cf = opts.get("cost_filter")
    if cf and str(cf).lower() != "none":
        wy += 2 * 9 + 1  # guided filter: two box filters of radius 9
        wx += 2 * 9 + 1
    return wy + 1, wx + 1


def tile_margins(opts: dict, min_disp: int, ndisp: int) -> tuple[int, int]:
    """``(rows, cols)`` of overlap around a tile interior (``cols`` only for tiles narrower than the image).

    Parameters
    ----------
    opts : dict
        Resolved match settings (``cost``, ``window``, ``cost_filter``, ``optimizer``).
    min_disp, ndisp : int
        Disparity range of the tile.

    Returns
    -------
    tuple of int
        Margin rows above and below; margin columns left and right.
    """
    wy, wx = _window_half(opts)
    # WTA is local and DP works on whole rows (full-width bands only); SGM and any other method that
    # propagates across the image get the settling margins
    sy, sx = (0, 0) if opts["optimizer"] in ("wta", "dp") else SGM_SETTLE
    return wy + sy, wx + sx + min_disp + ndisp


def estimate_memory(height: int, width: int, ndisp: int, opts: dict) -> int:
    """Peak bytes of one untiled match of ``height x width`` pixels over ``ndisp`` disparities.

    Parameters
    ----------
    height, width, ndisp : int
    opts : dict
        Resolved match settings (``cost``, ``optimizer``, ``cost_filter``).

    Returns
    -------
    int
        Estimated peak bytes above the process's memory before the call (from :data:`BYTES_PER_ENTRY`).
    """
    kind = _COST_DTYPE.get(str(opts["cost"]).lower(), "float32")
    opt = opts["optimizer"]
    paths = int(opts.get("paths") or 4)
    if (opt == "sgm" and kind == "uint8" and paths == 4 and str(opts["cost"]).lower() == "ad-census"
            and opts.get("max_cost") is not None and int(opts["max_cost"]) <= 31):
        kind = "uint8-5bit"
    per = BYTES_PER_ENTRY.get((opt, kind))
    if per is None:  # a method measured elsewhere: its registry entry's own figure
        from .match import METHODS

        per = METHODS[opt].memory_per_entry(opts) if opt in METHODS else 8.0
    per_px = BYTES_PER_PIXEL
    cf = opts.get("cost_filter")
    if cf and str(cf).lower() != "none":
        per += GUIDED_BYTES_PER_ENTRY
        per_px += GUIDED_BYTES_PER_PIXEL
    px = height * width
    return int(px * ndisp * per + px * per_px)


@dataclass(frozen=True)
class Tile:
    """One tile: its interior ``rows``/``cols`` (half-open ranges kept in the result), the ``outer``
    rows/cols matched (interior plus margins, clipped to the image) and its disparity range."""

    index: int
    rows: tuple[int, int]
    cols: tuple[int, int]
    outer_rows: tuple[int, int]
    outer_cols: tuple[int, int]
    min_disp: int
    ndisp: int


@dataclass
class TilePlan:
    """How a pair is matched: ``tiles`` (one Tile covering the image when untiled), the interior size
    ``tile`` (rows, cols), the ``margin`` (rows, cols), the estimate of the untiled run and of the largest
    tile (bytes), the memory budget and why tiles were chosen (``reason``: ``"fits"``, ``"memory"``,
    ``"forced"``)."""

    shape: tuple[int, int]
    tiles: list[Tile]
    tile: tuple[int, int]
    margin: tuple[int, int]
    estimate: int
    tile_estimate: int
    budget: int
    reason: str

    @property
    def tiled(self) -> bool:
        """Whether the match runs in tiles (False when the one-piece estimate fits)."""
        return self.reason != "fits"


def _split(n: int, size: int) -> list[tuple[int, int]]:
    """``ceil(n / size)`` near-equal half-open ranges covering ``range(n)``."""
    k = max(1, -(-n // size))
    edges = [round(i * n / k) for i in range(k + 1)]
    return [(edges[i], edges[i + 1]) for i in range(k)]


def _tiles(h: int, w: int, th: int, tw: int, margin: tuple[int, int], min_disp: int, ndisp: int) -> list[Tile]:
    my, mx = margin
    out = []
    col_ranges = [(0, w)] if tw >= w else _split(w, tw)
    for r0, r1 in _split(h, th):
        for c0, c1 in col_ranges:
            R0, R1 = max(0, r0 - my), min(h, r1 + my)
            C0, C1 = (0, w) if (c0, c1) == (0, w) else (max(0, c0 - mx), min(w, c1 + mx))
            out.append(Tile(len(out), (r0, r1), (c0, c1), (R0, R1), (C0, C1), min_disp, ndisp))
    return out


def _resident(h: int, w: int, channels: int, itemsize: int, per_pixel: float) -> int:
    """Bytes the tiler holds for the whole pair: both images and ``per_pixel`` bytes more."""
    return int(h * w * (2 * channels * itemsize + per_pixel))


def default_max_memory() -> int:
    """The memory budget when none is given: :data:`DEFAULT_MEMORY_FRACTION` of the available memory, at
    most :data:`DEFAULT_MEMORY_CAP` bytes.

    Returns
    -------
    int
        Bytes.
    """
    return int(min(DEFAULT_MEMORY_FRACTION * _validate.available_memory(), DEFAULT_MEMORY_CAP))


def plan_tiles(height: int, width: int, min_disp: int, ndisp: int, opts: dict, *, tile: Any = None,
               max_memory: Any = None, workers: int = 1, channels: int = 3, itemsize: int = 4) -> TilePlan:
    """Choose the tiles of a match: none when the estimate fits ``max_memory``, else the largest tiles that
    fit (full-width bands first), or the forced ``tile`` size.

    Parameters
    ----------
    height, width : int
        Image size.
    min_disp, ndisp : int
        Disparity range.
    opts : dict
        Resolved match settings.
    tile : str, tuple or None
        Forced tile interior ``HxW`` (rows x columns); None chooses automatically.
    max_memory : int, str or None
        Memory budget (bytes or ``3G``); default :func:`default_max_memory`.
    workers : int
        Tiles that run at once on this machine (local Dask workers): each gets a share of the budget.
    channels, itemsize : int
        Of the images as the tiler holds them (uint8 files: 1 byte).

    Returns
    -------
    TilePlan
    """
    h, w = int(height), int(width)
    budget = default_max_memory() if max_memory is None else parse_size(max_memory, "max_memory")
    est = estimate_memory(h, w, ndisp, opts)
    margin = tile_margins(opts, min_disp, ndisp)
    forced = parse_tile(tile)
    if forced is not None:
        th, tw = forced
        if th > h or tw > w:
            raise InputError(f"tile {th}x{tw} is larger than the image {w}x{h} (tile is rows x columns)")
        if tw < w and opts["optimizer"] == "dp":
            raise InputError(f"tile {th}x{tw}: scanline DP is tiled in full-width bands only; use {th}x{w}")
        tiles = _tiles(h, w, th, tw, margin, min_disp, ndisp)
        return _tiled_plan((h, w), tiles, margin, est, opts, budget, "forced")
    if est <= budget:
        whole = Tile(0, (0, h), (0, w), (0, h), (0, w), min_disp, ndisp)
        return TilePlan((h, w), [whole], (h, w), margin, est, est, budget, "fits")
    resident = _resident(h, w, channels, itemsize, STITCH_BYTES_PER_PIXEL)
    refine = _resident(h, w, channels, itemsize, REFINE_BYTES_PER_PIXEL)
    per_task = (budget - resident) // max(1, workers) if refine <= budget else 0
    my, mx = margin
    # full-width bands: the tallest whose estimate fits
    per_row = estimate_memory(1, w, ndisp, opts)
    th = int(per_task // max(1, per_row)) - 2 * my
    if th >= MIN_TILE[0]:
        th = min(th, h)
        tiles = _tiles(h, w, th, w, margin, min_disp, ndisp)
        return _tiled_plan((h, w), tiles, margin, est, opts, budget, "memory")
    if opts["optimizer"] != "dp":
        # tiles of rows and columns: square-ish outer tiles of the largest size that fits
        best = None
        for tw in sorted({w, *range(MIN_TILE[1], w, 64)}, reverse=True):
            ow = min(w, tw + 2 * mx)
            row_bytes = estimate_memory(1, ow, ndisp, opts)
            th = int(per_task // max(1, row_bytes)) - 2 * my
            if th < MIN_TILE[0]:
                continue
            th = min(th, h)
            eff = (th * tw) / ((th + 2 * my) * ow)
            if best is None or eff > best[0]:
                best = (eff, th, tw)
        if best is not None:
            _, th, tw = best
            tiles = _tiles(h, w, th, tw, margin, min_disp, ndisp)
            return _tiled_plan((h, w), tiles, margin, est, opts, budget, "memory")
    need = max(refine, resident + max(1, workers) * estimate_memory(MIN_TILE[0] + 2 * my,
                                                                    min(w, MIN_TILE[1] + 2 * mx), ndisp, opts))
    raise ResourceError(f"matching {w}x{h} pixels over {ndisp} disparities would need about {_size(est)} in one "
                        f"piece and at least {_size(need)} in the smallest tiles, more than the memory budget of "
                        f"{_size(budget)}; pass --max-memory {_size(need, option=True)} (max_memory= in Python) if that much "
                        f"is free, or reduce --ndisp or the image size")


def _size(n: float, option: bool = False) -> str:
    """``1.3 GiB`` / ``12 MiB`` (or ``1.3G`` / ``12M``, rounded up, for an option value)."""
    if n >= 2**30 / 10:
        v = math.ceil(n / 2**30 * 10) / 10 if option else n / 2**30
        return f"{v:.1f}G" if option else f"{v:.1f} GiB"
    v = math.ceil(n / 2**20) if option else n / 2**20
    return f"{v:.0f}M" if option else f"{v:.1f} MiB"


def _tiled_plan(shape, tiles, margin, est, opts, budget, reason) -> TilePlan:
    """A plan of several tiles; ``tile`` is the largest interior (the ranges are split near-equally, so
    interiors are at most the size asked for)."""
    size = (max(t.rows[1] - t.rows[0] for t in tiles), max(t.cols[1] - t.cols[0] for t in tiles))
    return TilePlan(shape, tiles, size, margin, est, _largest(tiles, opts), budget, reason)


def _largest(tiles: Sequence[Tile], opts: dict) -> int:
    return max(estimate_memory(t.outer_rows[1] - t.outer_rows[0], t.outer_cols[1] - t.outer_cols[0], t.ndisp, opts)
               for t in tiles)


def compact_pair(left: Any, right: Any) -> tuple[np.ndarray, np.ndarray]:
    """The pair validated as :func:`stereo._validate.check_pair` does, but 8-bit arrays stay uint8 (a
    quarter of the memory; tiles are converted to float32 one at a time, which gives the same values).

    Parameters
    ----------
    left, right : ndarray
        ``(H, W)`` or ``(H, W, 3)`` images.

    Returns
    -------
    tuple of ndarray
        uint8 arrays when both are uint8 with the same layout, else float32 as ``check_pair`` returns.
    """
    from .._validate import check_pair

    a, b = np.asarray(left), np.asarray(right)
    if a.dtype == np.uint8 and b.dtype == np.uint8 and a.shape == b.shape and (
            a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)) and a.size:
        return np.ascontiguousarray(a), np.ascontiguousarray(b)
    return check_pair(a, b)


# ------------------------------------------------------------------------------------------- running

@dataclass
class _TileTask:
    tile: Tile
    kwargs: dict
    left: Any = None     # the tile's pixels (outer box), or None when the images travel by path
    right: Any = None
    paths: tuple[str, str] | None = None


class _TileTasks:
    """The tasks of a plan, built when read (a tile's pixels are cropped only when it is submitted)."""

    def __init__(self, tiles, kwargs, pair, paths):
        self.tiles, self.kwargs, self.pair, self.paths = tiles, kwargs, pair, paths

    def __len__(self) -> int:
        return len(self.tiles)

    def __getitem__(self, i: int) -> _TileTask:
        t = self.tiles[i]
        if self.pair is None:
            return _TileTask(t, self.kwargs, paths=self.paths)
        return _TileTask(t, self.kwargs, _crop(self.pair[0], t), _crop(self.pair[1], t))


def _stitch(out: np.ndarray, t: Tile, interior: np.ndarray) -> None:
    (r0, r1), (c0, c1) = t.rows, t.cols
    out[r0:r1, c0:c1] = interior


_IMAGE_CACHE: dict[str, tuple[tuple[int, int], np.ndarray]] = {}


def _read_cached(path: str) -> np.ndarray:
    """The image at ``path``, kept per worker process while the file is unchanged (the tiles of one pair
    are read once per worker, not once per tile)."""
    from ..io.images import read_image

    st = os.stat(path)
    key = (st.st_size, st.st_mtime_ns)
    hit = _IMAGE_CACHE.get(path)
    if hit is not None and hit[0] == key:
        return hit[1]
    if len(_IMAGE_CACHE) >= 2:
        _IMAGE_CACHE.clear()
    img = read_image(path, keep_8bit=True)
    _IMAGE_CACHE[path] = (key, img)
    return img


def _crop(img: np.ndarray, t: Tile) -> np.ndarray:
    (R0, R1), (C0, C1) = t.outer_rows, t.outer_cols
    return np.ascontiguousarray(img[R0:R1, C0:C1], dtype=np.float32)


def _run_tile(task: _TileTask) -> np.ndarray:
    """Match one tile (outer box) and return its interior disparities, float32."""
    from .match import match

    t = task.tile
    if task.paths is not None:
        lf, rt = (_read_cached(p) for p in task.paths)
        if lf.ndim != rt.ndim:
            lf, rt = as_gray(as_image(lf)), as_gray(as_image(rt))
        left, right = _crop(lf, t), _crop(rt, t)
    else:
        left, right = task.left, task.right
    res = match(left, right, min_disp=t.min_disp, ndisp=t.ndisp, tile=False, **task.kwargs)
    (r0, r1), (c0, c1) = t.rows, t.cols
    R0, C0 = t.outer_rows[0], t.outer_cols[0]
    return np.ascontiguousarray(res.disparity[r0 - R0:r1 - R0, c0 - C0:c1 - C0])


#: settings that run on the stitched map, not per tile
_WHOLE_MAP = dict(speckle_size=0, median=0, fill=False, weighted_median=False)
#: resolved settings of :func:`stereo.match` passed on to each tile
_PER_TILE = ("cost", "window", "optimizer", "paths", "p1", "p2", "uniqueness", "lr_check", "lr_max_diff", "subpixel",
             "cost_filter", "lambda_ad", "max_cost", "speckle_range")


def match_tiles(plan, *, tile: Any = None, max_memory: Any = None, scheduler: str = "threads",
                progress: Callable[[int, int, str], None] | None = None, files: Sequence | None = None,
                timings: dict | None = None, t_all: float | None = None):
    """:func:`stereo.match` of a checked plan in tiles, or None when the plan fits in one piece.

    Parameters
    ----------
    plan : stereo.pipelines.match.MatchPlan
        Checked images (uint8 or float32) with the disparity range set, and resolved options.
    tile, max_memory, scheduler
        As for :func:`stereo.match`.
    progress : callable, optional
        ``progress(done, total, "tile")``.
    files : (left, right), optional
        What the caller passed: used as paths for Dask workers when both are paths.
    timings : dict, optional
        Seconds of the steps already run (e.g. ``range``); ``tiles``, ``refine`` and ``total`` are added.
    t_all : float, optional
        ``time.perf_counter()`` at the start of the call (for ``total``).

    Returns
    -------
    MatchResult or None
    """
    from .match import MatchResult, refine_disparity
    from .schedule import check_scheduler

    t_all = time.perf_counter() if t_all is None else t_all
    o = plan.options
    sched = check_scheduler(scheduler)
    h, w = plan.shape
    tp = plan_tiles(h, w, plan.min_disp, plan.ndisp, o, tile=tile, max_memory=max_memory,
                    channels=1 if plan.left.ndim == 2 else 3, itemsize=plan.left.itemsize,
                    workers=(os.cpu_count() or 1) if sched == "processes" else 1)
    if not tp.tiled:
        return None
    kw = {k: o[k] for k in _PER_TILE}
    kw["cost_filter"] = kw["cost_filter"] or "none"
    kw["preset"] = o["preset"]
    paths = tuple(files) if files is not None and all(isinstance(p, (str, Path)) for p in files) else None
    timings = dict(timings or {})
    t0 = time.perf_counter()
    disp, info = match_tiled(plan.left, plan.right, tp, kw, scheduler=sched, paths=paths, progress=progress)
    timings["tiles"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    disp = refine_disparity(disp, left=plan.left, speckle_size=o["speckle_size"], speckle_range=o["speckle_range"],
                            median=o["median"], fill=o["fill"], weighted_median=o["weighted_median"],
                            segments=o["segments"])
    timings["refine"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all
    o.update(min_disp=plan.min_disp, ndisp=plan.ndisp, scheduler=sched, max_memory=tp.budget, **info)
    return MatchResult(disparity=disp, min_disp=plan.min_disp, ndisp=plan.ndisp, options=o, timings=timings,
                       calib=plan.calib, left=plan.left)


def match_tiled(left: np.ndarray, right: np.ndarray, plan: TilePlan, match_kwargs: dict, *,
                scheduler: str = "threads", paths: tuple[str, str] | None = None,
                progress: Callable[[int, int, str], None] | None = None) -> tuple[np.ndarray, dict]:
    """Match every tile of ``plan`` and stitch the interiors; refinement on the stitched map is left to
    the caller (:func:`match_tiles` runs the whole-map steps on the result).

    Parameters
    ----------
    left, right : ndarray
        The pair, ``(H, W)`` or ``(H, W, 3)``, uint8 or float32 (:func:`compact_pair`).
    plan : TilePlan
    match_kwargs : dict
        Keywords of :func:`stereo.match` for each tile (preset and settings; not the range, tile or
        scheduler).
    scheduler : str
        ``threads``, ``processes`` or a Dask scheduler address.
    paths : tuple of str, optional
        The files of ``left`` and ``right``: sent to Dask workers instead of pixels when they see them.
    progress : callable, optional
        ``progress(done, total, "tile")`` after each tile.

    Returns
    -------
    disparity : ndarray
        float32 ``(H, W)`` stitched map before the whole-map refinement, NaN = invalid.
    info : dict
        ``tiles`` (count), ``tile`` (rows, cols), ``margin`` (rows, cols), ``images`` ("path" or "pixels").
    """
    from .schedule import DaskSession, check_scheduler, run_tasks

    h, w = plan.shape
    kw = dict(match_kwargs)
    kw.update(_WHOLE_MAP)
    sched = check_scheduler(scheduler)
    out = np.full((h, w), np.nan, np.float32)

    if sched == "threads":
        # one tile's pixels at a time: crop, match, stitch
        if progress is not None:
            progress(0, len(plan.tiles), "tile")
        tasks = _TileTasks(plan.tiles, kw, (left, right), None)
        for i, t in enumerate(plan.tiles):
            _stitch(out, t, _run_tile(tasks[i]))
            if progress is not None:
                progress(i + 1, len(plan.tiles), "tile")
        how = "pixels"
    else:
        with DaskSession(sched, workers=len(plan.tiles)) as s:
            by_path = paths is not None and s.shares_files(paths)
            files = tuple(str(p) for p in paths) if by_path else None
            tasks = _TileTasks(plan.tiles, kw, None if by_path else (left, right), files)
            for t, d in zip(plan.tiles, run_tasks(_run_tile, tasks, session=s, progress=progress, label="tile")):
                _stitch(out, t, d)
        how = "path" if by_path else "pixels"
    return out, dict(tiles=len(plan.tiles), tile=plan.tile, margin=plan.margin, images=how)
