"""Stereo datasets with ground truth: detect scene folders and read them in the toolkit's conventions.

:func:`find_scenes` walks a folder (recursively) and returns one :class:`Scene` per recognised scene. Layouts
(file names as the benchmarks publish them; ``kind`` in brackets):

==============================  ===========================================================  ================
layout                          files in one folder                                          GT encoding
==============================  ===========================================================  ================
Middlebury v2 evaluation        ``imL.png imR.png groundtruth.png nonocc.png all.png         value / scale
[``middlebury-v2``]             disc.png info.txt`` (info.txt line 1 = GT scale,             (info.txt), 0 =
                                line 2 = number of disparity labels)                         unknown
Middlebury 2001 / 2003          ``im2 im6 disp2 [disp6]`` (.png/.ppm/.pgm); scale from the   value / 8 (2001),
[``middlebury-2001``, ``-2003``] scene name (Venus, Sawtooth, Barn, Poster, Bull, Map 8;     value / 4 (2003)
                                Teddy, Cones 4), else the photometrically best of 4 / 8
Tsukuba [``middlebury-2001``]   ``scene1.row3.col3.ppm scene1.row3.col4.ppm                  value / 16
                                truedisp.row3.col3.pgm`` (the classic col3/col4 pair)
Middlebury 2005 / 2006          ``view1.png view5.png disp1.png [disp5.png]``; scale 3 for  value / 3, 0 =
[``middlebury-2005-2006``]      third size (width < 550), 2 half, 1 full size                unknown
MiddEval3 (2014)                ``im0.png im1.png disp0GT.pfm [mask0nocc.png calib.txt       pixels, inf =
[``middeval3``]                 disp1GT.pfm]``                                               unknown
KITTI 2012 [``kitti-2012``]     a folder with ``colored_0/ colored_1/`` (or ``image_0/ 1/``)   value / 256, 0 =
                                and ``disp_occ/ [disp_noc/] [calib/]``; frames ``NNNNNN_10``  unknown
KITTI 2015 [``kitti-2015``]     ``image_2/ image_3/ disp_occ_0/ [disp_noc_0/]``              value / 256
FlyingThings3D (SceneFlow)      a folder with ``frames_cleanpass/`` (else                    pixels (PFM),
[``flyingthings3d``]            ``frames_finalpass/``) and ``disparity/``; frames            dense
                                ``<split>/<letter>/<seq>/{left,right}/NNNN.png`` and
                                ``disparity/<same>/left/NNNN.pfm`` [``right/NNNN.pfm``]
==============================  ===========================================================  ================

Regions (``Scene.masks``, bool (H, W), always within the known ground truth): ``nonocc``, ``all`` and,
except for KITTI's sparse ground truth, ``disc``. They are read from the dataset's files when it has them
(v2 ``nonocc/all/disc.png``, MiddEval3 ``mask0nocc.png``, KITTI ``disp_noc``) and otherwise derived from the
ground truth (:mod:`stereo.evaluate.regions`): occlusion by the left-right consistency of the two ground
truths when the right one exists, else by a forward warp; ``disc`` from ground-truth jumps > 2 px dilated
(and the edges of occluded regions) dilated by 9 x 9, within ``nonocc``. ``Scene.derived`` lists the regions that were derived.

Disparity range (``Scene.ndisp``, ``Scene.min_disp = 0``): the dataset's own value (MiddEval3
``calib.txt`` ``ndisp``, v2 ``info.txt`` line 2), raised if needed to ``ceil(max GT) + 1``; without one,
``ceil(max GT) + 1`` rounded up to a multiple of 16; never wider than the image.

A folder with a Middlebury layout's ground truth (or one of its images and one of its masks or right-view
ground truths) but not both images and the ground truth is a broken scene: it is returned, and reading it
fails naming the missing file (a dataset run reports it as an error row). A folder with only images (e.g. a
test split) is not a scene.

Images are read lazily (on first access) with :func:`stereo.io.images.read_image` (float32 [0, 255]) and
ground truths with :func:`stereo.io.disparity.read_disparity` (float32 disparity in pixels, NaN = unknown).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError
from .metrics import BENCHMARK_METRIC

KINDS = tuple(BENCHMARK_METRIC)

#: 2001/2003 scene name -> GT scale (im2/im6 pair, Scharstein & Szeliski 2002/2003)
KNOWN_SCALES = {"tsukuba": 16.0, "venus": 8.0, "sawtooth": 8.0, "barn1": 8.0, "barn2": 8.0, "poster": 8.0,
                "bull": 8.0, "map": 8.0, "teddy": 4.0, "cones": 4.0}

_IMG_EXT = (".png", ".ppm", ".pgm", ".pnm", ".tif", ".tiff", ".bmp", ".jpg")


@dataclass(eq=False)
class Scene:
    """One stereo pair with ground truth. Arrays load on first access and are cached.

    Attributes: ``name`` (path relative to the searched root), ``kind`` (see :data:`KINDS`), ``folder``,
    ``files`` (role -> path: ``left``, ``right``, ``gt``, optionally ``gt_right``, ``gt_noc``, ``nonocc``,
    ``all``, ``disc``, ``mask0nocc``, ``calib``, ``info``; for a broken scene the expected path of a missing
    file), ``gt_scale`` (file value / disparity).
    Lazy properties: ``left``, ``right`` (float32 [0, 255]), ``gt`` (float32 px, NaN = unknown), ``masks``,
    ``derived``, ``ndisp``, ``min_disp``, ``calib``, ``metric`` (the benchmark's headline metric key).
    """

    name: str
    kind: str
    folder: Path
    files: dict[str, Path]
    gt_scale: float = 1.0
    declared_ndisp: int | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    # ------------------------------------------------------------------ images and ground truth
    def _get(self, key, fn):
        if key not in self._cache:
            self._cache[key] = fn()
        return self._cache[key]

    @property
    def left(self) -> np.ndarray:
        """Left image, float32 (H, W) or (H, W, 3) in [0, 255] (read on first access; FormatError if unreadable)."""
        return self._get("left", lambda: _read_image(self.files["left"]))

    @property
    def right(self) -> np.ndarray:
        """Right image, float32 like :attr:`left` (FormatError when its size differs from the left one)."""
        def load():
            r = _read_image(self.files["right"])
            lf = self.left
            if r.shape[:2] != lf.shape[:2]:
                raise FormatError(f"scene {self.name}: right image {str(self.files['right'])!r} is "
                                  f"{r.shape[1]}x{r.shape[0]} but the left image is {lf.shape[1]}x{lf.shape[0]}")
            return r
        return self._get("right", load)

    def _gt_file(self, role) -> np.ndarray:
        g = _read_disp(self.files[role], self.gt_scale)
        lf = self.left
        if g.shape != lf.shape[:2]:
            raise FormatError(f"scene {self.name}: ground truth {str(self.files[role])!r} is {g.shape[1]}x{g.shape[0]} "
                              f"but the left image is {lf.shape[1]}x{lf.shape[0]}")
        return g

    @property
    def gt(self) -> np.ndarray:
        """Left ground truth, float32 (H, W) disparity in pixels, NaN = unknown (FormatError when empty)."""
        def load():
            g = self._gt_file("gt")
            if not np.isfinite(g).any():
                raise FormatError(f"scene {self.name}: ground truth {str(self.files['gt'])!r} has no known pixel")
            return g
        return self._get("gt", load)

    @property
    def gt_right(self) -> np.ndarray | None:
        """Right ground truth, float32 (H, W) (NaN = unknown), or None when the dataset has none."""
        return self._get("gt_right", lambda: self._gt_file("gt_right") if "gt_right" in self.files else None)

    @property
    def calib(self) -> Any:
        """:class:`stereo.io.calib.Calib` (MiddEval3), a dict of KITTI projection matrices, or None."""
        def load():
            p = self.files.get("calib")
            if p is None:
                return None
            if self.kind.startswith("kitti"):
                return _read_kitti_calib(p)
            from ..io.calib import read_calib

            return read_calib(p)
        return self._get("calib", load)

    @property
    def metric(self) -> str:
        """Key of the benchmark's headline metric (str: ``bad-1``, ``bad-2`` or ``D1``)."""
        return BENCHMARK_METRIC[self.kind]

    @property
    def min_disp(self) -> int:
        """Smallest disparity searched (int): always 0."""
        return 0

    @property
    def ndisp(self) -> int:
        """Disparities searched (int): the dataset's own value raised to ``ceil(max GT) + 1``, else that rounded up
        to a multiple of 16; never wider than the image.
        """
        def compute():
            gmax = float(np.nanmax(self.gt))
            need = max(int(math.ceil(gmax)) + 1, 1)
            declared = self.declared_ndisp
            if declared is None and self.kind == "middeval3" and self.calib is not None:
                declared = getattr(self.calib, "ndisp", None)
            if declared:
                nd = max(int(declared), need)
            else:
                nd = int(math.ceil(need / 16.0) * 16)
            return min(nd, self.left.shape[1])
        return self._get("ndisp", compute)

    # ------------------------------------------------------------------ regions
    @property
    def masks(self) -> dict[str, np.ndarray]:
        """Evaluation regions, ``{"nonocc", "all"[, "disc"]}`` -> bool (H, W), within the known ground truth (no
        ``disc`` for KITTI); read from the dataset's mask files or derived (:attr:`derived`).
        """
        self._masks()
        return self._cache["masks"]

    @property
    def derived(self) -> tuple[str, ...]:
        """Names of the regions derived from the ground truth (tuple of str; not read from mask files)."""
        self._masks()
        return self._cache["derived"]

    def _masks(self):
        if "masks" in self._cache:
            return
        from . import regions
        from .metrics import masks_from_kitti, masks_from_middeval3

        g = self.gt
        known = np.isfinite(g)
        masks: dict[str, np.ndarray] = {}
        derived: list[str] = []
        if self.kind == "middlebury-v2":
            for r in ("nonocc", "all", "disc"):
                if r in self.files:
                    m = _read_mask(self.files[r], g.shape, self.name)
                    masks[r] = (m == 255) & known
        elif self.kind == "middeval3" and "mask0nocc" in self.files:
            m = _read_mask(self.files["mask0nocc"], g.shape, self.name)
            masks.update({k: v & known for k, v in masks_from_middeval3(m).items()})
        elif self.kind.startswith("kitti"):
            noc = self._gt_file("gt_noc") if "gt_noc" in self.files else None
            masks.update(masks_from_kitti(noc, g))
            if noc is None:
                masks["nonocc"] = known & ~regions.occlusion_forward_warp(g)
                derived.append("nonocc")
            masks = {"nonocc": masks["nonocc"], "all": masks["all"]}
        want = ("nonocc", "all") if self.kind.startswith("kitti") else ("nonocc", "all", "disc")
        if "nonocc" not in masks:
            masks["nonocc"] = known & ~regions.occlusion_lr(g, self.gt_right)
            derived.append("nonocc")
        if "all" not in masks:
            masks["all"] = known.copy()
            derived.append("all")
        if "disc" in want and "disc" not in masks:
            occ = masks["all"] & ~masks["nonocc"]
            masks["disc"] = regions.discontinuities(g, occluded=occ) & masks["nonocc"]
            derived.append("disc")
        self._cache["masks"] = {k: masks[k] for k in want}
        self._cache["derived"] = tuple(derived)

    def load(self) -> "Scene":
        """Read and check everything now (images, ground truth, masks, range, calibration).

        Returns
        -------
        Scene
            ``self``, with every array cached.

        Raises
        ------
        FormatError
            For missing, unreadable or inconsistent files.
        """
        _ = self.left, self.right, self.gt, self.masks, self.ndisp, self.calib
        return self

    def __repr__(self) -> str:
        return f"Scene({self.name!r}, kind={self.kind!r}, folder={str(self.folder)!r})"


# ---------------------------------------------------------------------------------------- readers
def _read_image(p: Path) -> np.ndarray:
    from ..io.images import read_image

    return read_image(p)


def _read_disp(p: Path, scale: float) -> np.ndarray:
    from ..io.disparity import read_disparity

    return read_disparity(p, scale=scale)


def _read_mask(p: Path, shape, scene: str | None = None) -> np.ndarray:
    """Channel 0 of a mask image, raw values (uint8 / uint16); checked against the pixel limit from its header
    before decoding. Messages name the ``scene`` when given."""
    from ..io._files import decode_image_bytes, read_bytes

    p, data = read_bytes(p, "mask file")
    raw = decode_image_bytes(p, data, "mask file")
    if raw is None:
        raise FormatError(f"cannot decode mask file {str(p)!r}: not an image or corrupt")
    if raw.ndim == 3:
        raw = raw[:, :, 0]  # equal channels in Middlebury's 3-channel masks (BGR order does not matter)
    if shape is not None and raw.shape != tuple(shape):
        raise FormatError(f"{f'scene {scene}: ' if scene else ''}mask {str(p)!r} is {raw.shape[1]}x{raw.shape[0]} "
                          f"but the ground truth is {shape[1]}x{shape[0]}")
    return raw


def read_mask(path: str | os.PathLike, *, shape: tuple | None = None) -> np.ndarray:
    """A region from a mask image: pixels whose channel 0 is the full-scale value (255 for 8-bit, 65535 for
    16-bit) or, for a 0/1 mask, nonzero.

    This reads Middlebury's ``nonocc/all/disc.png`` (255 = evaluated; ``disc.png``'s 128 = other
    non-occluded pixels is outside the region) and MiddEval3's ``mask0nocc.png`` as its non-occluded region.

    Parameters
    ----------
    path : str or os.PathLike
        The mask image.
    shape : (H, W), optional
        Expected size (checked when given).

    Returns
    -------
    (H, W) bool
        True inside the region.

    Raises
    ------
    FormatError
        For a missing or undecodable file, one larger than :func:`stereo.io.max_pixels` (refused from its header,
        before decoding) or the wrong size.
    """
    from .metrics import mask_from_values

    return mask_from_values(_read_mask(Path(path), shape))


def _read_kitti_calib(p: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    try:
        text = Path(p).read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise FormatError(f"cannot read KITTI calibration {str(p)!r}: {e}") from None
    for i, line in enumerate(text.splitlines(), 1):
        if ":" not in line:
            continue
        key, vals = line.split(":", 1)
        try:
            nums = np.array([float(v) for v in vals.split()])
        except ValueError:
            raise FormatError(f"KITTI calibration {str(p)!r} line {i}: expected numbers after {key!r}") from None
        out[key.strip()] = nums.reshape(3, 4) if nums.size == 12 else nums
    return out


def _read_info(p: Path) -> tuple[float | None, int | None]:
    """v2 ``info.txt``: line 1 GT scale, line 2 number of disparity labels."""
    try:
        lines = [ln.strip() for ln in Path(p).read_text().splitlines() if ln.strip()]
    except (OSError, UnicodeDecodeError) as e:
        raise FormatError(f"cannot read {str(p)!r}: {e}") from None
    try:
        scale = float(lines[0]) if lines else None
        nd = int(float(lines[1])) if len(lines) > 1 else None
    except ValueError:
        raise FormatError(f"{str(p)!r}: expected the GT scale on line 1 and the number of labels on line 2, "
                          f"got {lines[:2]!r}") from None
    if scale is not None and not (scale > 0 and math.isfinite(scale)):
        raise FormatError(f"{str(p)!r}: the GT scale on line 1 must be positive, got {lines[0]!r}")
    return scale, nd


def _photometric_scale(left: Path, right: Path, gt: Path, candidates=(4.0, 8.0)) -> float:
    """The GT scale among ``candidates`` whose warp ``right(r, c - value/s)`` best matches ``left``."""
    from ..io.images import read_image

    lf = read_image(left, gray=True)
    rt = read_image(right, gray=True)
    raw = _read_disp(gt, 1.0)
    if raw.shape != lf.shape:
        return candidates[0]
    h, w = lf.shape
    cols = np.arange(w)[None, :]
    rows = np.arange(h)[:, None]
    best, best_err = candidates[0], np.inf
    for s in candidates:
        xr = np.rint(cols - raw / s)
        ok = np.isfinite(xr) & (xr >= 0) & (xr < w)
        if ok.sum() < 100:
            continue
        xi = np.where(ok, xr, 0).astype(np.int64)
        err = np.abs(lf - rt[np.broadcast_to(rows, (h, w)), xi])[ok].mean()
        if err < best_err:
            best, best_err = s, err
    return float(best)


# --------------------------------------------------------------------------------------- detection
def _find(folder: Path, names: set[str], stem: str, exts=_IMG_EXT) -> Path | None:
    for ext in exts:
        if stem + ext in names:
            return folder / (stem + ext)
    return None


_PFM, _PNG = (".pfm",), (".png",)

#: the files of a scene in each Middlebury layout (module docstring): the (stem, extensions) of its left image,
#: right image and ground truth, then role -> (stem, extensions) of its other ground-truth files
_LAYOUTS = {
    "middlebury-v2": ((("imL", _IMG_EXT), ("imR", _IMG_EXT), ("groundtruth", _IMG_EXT)),
                      {m: (m, _IMG_EXT) for m in ("nonocc", "all", "disc")}),
    "middeval3": ((("im0", _IMG_EXT), ("im1", _IMG_EXT), ("disp0GT", _PFM)),
                  {"gt_right": ("disp1GT", _PFM), "mask0nocc": ("mask0nocc", _PNG)}),
    "middlebury-2005-2006": ((("view1", _IMG_EXT), ("view5", _IMG_EXT), ("disp1", _IMG_EXT)),
                             {"gt_right": ("disp5", _IMG_EXT)}),
    "middlebury-2001": ((("im2", _IMG_EXT), ("im6", _IMG_EXT), ("disp2", _IMG_EXT)),  # or 2003, by the GT scale
                        {"gt_right": ("disp6", _IMG_EXT)}),
    "tsukuba": ((("scene1.row3.col3", _IMG_EXT), ("scene1.row3.col4", _IMG_EXT), ("truedisp.row3.col3", _IMG_EXT)),
                {}),
}

_PAIR = ("left", "right", "gt")


def _layout_files(folder: Path, names: set[str], layout: str) -> dict[str, Path]:
    """Role -> path of the files of ``layout`` in ``folder`` (``left``, ``right``, ``gt``, then the others)."""
    required, others = _LAYOUTS[layout]
    files = {}
    for role, (stem, exts) in (*zip(_PAIR, required), *others.items()):
        p = _find(folder, names, stem, exts)
        if p is not None:
            files[role] = p
    return files


def _detect_folder(folder: Path, names: set[str], name: str) -> list[Scene]:
    found = {layout: _layout_files(folder, names, layout) for layout in _LAYOUTS}
    for layout, files in found.items():
        if all(role in files for role in _PAIR):
            return [_middlebury_scene(layout, folder, names, name, files)]
    scenes = _detect_kitti(folder, names, name) or _detect_flyingthings(folder, names, name)
    if scenes:
        return scenes
    # a layout's ground truth (or an image and a mask) without all of its files is a broken scene, not nothing:
    # the missing files keep their expected paths, so that reading the scene says which one is missing
    for layout, files in found.items():
        if "gt" in files or (files.keys() & {"left", "right"} and files.keys() - set(_PAIR)):
            for role, (stem, exts) in zip(_PAIR, _LAYOUTS[layout][0]):
                files.setdefault(role, folder / (stem + exts[0]))
            kind = "middlebury-2001" if layout == "tsukuba" else layout
            if layout == "middlebury-2001" and KNOWN_SCALES.get(folder.name.lower()) == 4.0:
                kind = "middlebury-2003"
            return [Scene(name, kind, folder, files)]
    return []


def _middlebury_scene(layout: str, folder: Path, names: set[str], name: str, files: dict[str, Path]) -> Scene:
    """The scene of a folder holding every file of ``layout`` (``files``: role -> path)."""
    l, r, g = (files[role] for role in _PAIR)
    if layout == "middlebury-v2":  # the v2 evaluation package
        scale, nd = (None, None)
        if "info.txt" in names:
            files["info"] = folder / "info.txt"
            scale, nd = _read_info(files["info"])
        if scale is None:
            scale = KNOWN_SCALES.get(folder.name.lower()) or _photometric_scale(l, r, g, (4.0, 8.0, 16.0))
        return Scene(name, "middlebury-v2", folder, files, gt_scale=scale, declared_ndisp=nd)
    if layout == "middeval3":
        p = _find(folder, names, "calib", (".txt",))
        if p:
            files["calib"] = p
        return Scene(name, "middeval3", folder, files, gt_scale=1.0)
    if layout == "middlebury-2005-2006":
        return Scene(name, "middlebury-2005-2006", folder, files, gt_scale=_size_scale_2005(l))
    if layout == "middlebury-2001":  # im2 / im6 of 2001 and 2003
        scale = KNOWN_SCALES.get(folder.name.lower()) or _photometric_scale(l, r, g)
        kind = "middlebury-2003" if scale == 4.0 else "middlebury-2001"
        return Scene(name, kind, folder, files, gt_scale=scale)
    return Scene(name, "middlebury-2001", folder, files, gt_scale=16.0)  # Tsukuba (5-view row)


def _size_scale_2005(left: Path) -> float:
    """2005/2006 GT scale from the image width (read from the file's header, not decoded): full size (~1300 px)
    1, half 2, third (~430) 3."""
    from ..io._files import image_header_size, read_bytes

    try:
        wh = image_header_size(read_bytes(left, "image file")[1])
    except FormatError:  # reported when the scene is read
        wh = None
    if wh is None:
        return 3.0
    w = wh[0]
    return 1.0 if w >= 1000 else 2.0 if w >= 550 else 3.0


_KITTI_FRAME = re.compile(r"^(\d{6})_10\.png$")


def _detect_kitti(folder: Path, names: set[str], name: str) -> list[Scene]:
    layouts = (
        ("kitti-2015", ("image_2", "image_3"), "disp_occ_0", "disp_noc_0"),
        ("kitti-2012", ("colored_0", "colored_1"), "disp_occ", "disp_noc"),
        ("kitti-2012", ("image_0", "image_1"), "disp_occ", "disp_noc"),
    )
    for kind, (li, ri), occ, noc in layouts:
        if not (li in names and ri in names and (occ in names or noc in names)):
            continue
        if not ((folder / li).is_dir() and (folder / ri).is_dir()):
            continue
        gt_dir = folder / (occ if occ in names else noc)
        try:
            frames = sorted(m.group(1) for m in map(_KITTI_FRAME.match, os.listdir(gt_dir)) if m)
        except OSError:
            continue
        scenes = []
        for fr in frames:
            fn = fr + "_10.png"
            files = {"left": folder / li / fn, "right": folder / ri / fn, "gt": gt_dir / fn}
            if gt_dir.name == occ and (folder / noc / fn).is_file():
                files["gt_noc"] = folder / noc / fn
            if (folder / "calib" / f"{fr}.txt").is_file():
                files["calib"] = folder / "calib" / f"{fr}.txt"
            sname = f"{name}/{fr}" if name else fr
            scenes.append(Scene(sname, kind, folder, files, gt_scale=256.0))
        if scenes:
            return scenes
    return []


#: FlyingThings3D image passes, in order of preference (Mayer et al., CVPR 2016)
_FT3D_PASSES = ("frames_cleanpass", "frames_finalpass")


def _detect_flyingthings(folder: Path, names: set[str], name: str) -> list[Scene]:
    """SceneFlow FlyingThings3D: ``frames_cleanpass/`` (or ``frames_finalpass/``) beside ``disparity/``,
    one scene per ``disparity/**/left/NNNN.pfm`` whose two views exist (the right-view disparity
    ``right/NNNN.pfm`` is used for the occlusions when present)."""
    if "disparity" not in names or not (folder / "disparity").is_dir():
        return []
    frames = next((folder / p for p in _FT3D_PASSES if p in names and (folder / p).is_dir()), None)
    if frames is None:
        return []
    scenes = []
    for gt in sorted((folder / "disparity").rglob("left/*.pfm")):
        rel = gt.parent.parent.relative_to(folder / "disparity")  # e.g. TRAIN/A/0000
        seq = frames / rel
        left = _find(seq / "left", _listdir(seq / "left"), gt.stem, (".png", ".webp", ".jpg"))
        right = _find(seq / "right", _listdir(seq / "right"), gt.stem, (".png", ".webp", ".jpg"))
        if left is None or right is None:
            continue
        files = {"left": left, "right": right, "gt": gt}
        gt_r = gt.parent.parent / "right" / gt.name
        if gt_r.is_file():
            files["gt_right"] = gt_r
        sname = "/".join(x for x in (name, rel.as_posix(), gt.stem) if x)
        scenes.append(Scene(sname, "flyingthings3d", folder, files, gt_scale=1.0))
    return scenes


def _listdir(p: Path) -> set[str]:
    try:
        return set(os.listdir(p))
    except OSError:
        return set()


def find_scenes(root: str | os.PathLike) -> list[Scene]:
    """Every scene under ``root``, recursively, in sorted order.

    Nothing is read beyond directory listings (and ``info.txt``) until a scene's arrays are accessed.

    Parameters
    ----------
    root : str or os.PathLike
        A dataset folder, or a scene folder itself.

    Returns
    -------
    list of Scene
        Named by their path relative to ``root`` (KITTI frames: ``<folder>/<frame>``; a scene at ``root``
        itself is named after the folder); broken scenes (a missing file) included, see the module docstring.

    Raises
    ------
    FormatError
        When ``root`` is missing, not a folder, or holds no recognisable scene.
    """
    rp = Path(root)
    if not rp.exists():
        raise FormatError(f"dataset folder not found: {str(rp)!r}")
    if not rp.is_dir():
        raise FormatError(f"dataset {str(rp)!r} is not a folder")
    scenes: list[Scene] = []
    for dirpath, dirnames, filenames in os.walk(rp):
        dirnames.sort()
        d = Path(dirpath)
        rel = d.relative_to(rp).as_posix()
        name = rp.resolve().name if rel == "." else rel
        found = _detect_folder(d, set(filenames) | set(dirnames), name)
        if found and (found[0].kind.startswith("kitti") or found[0].kind == "flyingthings3d"):
            dirnames[:] = []  # the image / disparity subfolders hold no further scenes
        scenes.extend(found)
    if not scenes:
        raise FormatError(
            f"no recognisable stereo scene under {str(rp)!r}; expected Middlebury (imL/imR/groundtruth, im2/im6/disp2, "
            f"view1/view5/disp1, im0/im1/disp0GT.pfm, Tsukuba scene1.row3.col3/truedisp), KITTI "
            f"(colored_0|image_2 + disp_occ|disp_occ_0) or FlyingThings3D (frames_cleanpass + disparity) folders"
        )
    return scenes


def load_scene(folder: str | os.PathLike) -> Scene:
    """The single scene in ``folder`` (not recursive).

    Parameters
    ----------
    folder : str or os.PathLike
        A scene folder in one of the layouts of the module docstring.

    Returns
    -------
    Scene
        Named after the folder; arrays load on first access.

    Raises
    ------
    FormatError
        When the folder is missing or is not exactly one scene.
    """
    p = Path(folder)
    if not p.is_dir():
        raise FormatError(f"scene folder not found: {str(p)!r}")
    found = _detect_folder(p, set(os.listdir(p)), p.resolve().name)
    if len(found) != 1:
        raise FormatError(f"{str(p)!r} is not a single stereo scene folder ({len(found)} scenes found)")
    return found[0]
