"""RGB-D sequences with camera poses: the Microsoft 7-Scenes layout and the TUM RGB-D layout.

**7-Scenes** (Shotton et al., CVPR 2013; also the layout of andyzeng/tsdf-fusion-python)::

    frame-000000.color.jpg (or .png)   RGB
    frame-000000.depth.png             uint16 depth in millimetres, 0 (and 65535) = invalid
    frame-000000.pose.txt              4x4 camera-to-world, metres
    camera-intrinsics.txt              3x3 K (optional; default fx = fy = 585, cx = 320, cy = 240)

**TUM RGB-D** (Sturm et al., IROS 2012)::

    rgb.txt, depth.txt                 "timestamp filename" lines ('#' comments)
    groundtruth.txt                    "timestamp tx ty tz qx qy qz qw" (camera-to-world, metres)
    rgb/*.png, depth/*.png             depth uint16 scaled by 5000 (5000 = 1 m), 0 = invalid

Depth frames are associated with the nearest colour frame (within ``max_time_diff`` seconds) and with the
ground-truth pose interpolated at the depth timestamp (linear in translation, slerp in rotation; frames
farther than ``max_time_diff`` from any ground-truth sample are dropped). Intrinsics: a
``camera-intrinsics.txt`` (3x3) in the folder if present, else the published calibration of the
freiburg1/2/3 sensor when the folder name says which, else the ROS default (525, 525, 319.5, 239.5).

Poses are converted to the toolkit's world-to-camera convention: ``R = R_cw^T``, ``t = -R_cw^T t_cw``.
Frames load lazily (:meth:`RGBDFrame.load_depth` / :meth:`RGBDFrame.load_color`): depth in metres as
float32 with NaN = invalid, colour float32 RGB in [0, 255].
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FormatError, InputError
from ..geometry.camera import Camera, principal_point_outside
from ._files import decode_image_bytes, image_header_size, read_bytes, read_text, resolve_in_folder

#: published TUM RGB-D colour-camera intrinsics (fx, fy, cx, cy) by sensor
TUM_INTRINSICS = {
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
    "default": (525.0, 525.0, 319.5, 239.5),
}
SEVEN_SCENES_K = np.array([[585.0, 0.0, 320.0], [0.0, 585.0, 240.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class RGBDFrame:
    """One posed RGB-D frame; images are read on demand."""

    name: str
    depth_path: Path
    color_path: Path | None
    camera: Camera
    depth_scale: float          # raw depth units per metre (1000 for 7-Scenes, 5000 for TUM)
    timestamp: float | None = None

    def load_depth(self) -> np.ndarray:
        """Read the depth map.

        Returns
        -------
        (H, W) float32
            Depth in metres (raw value / ``depth_scale``), NaN where invalid (0 or 65535); the camera's size.
        """
        return read_depth_png(self.depth_path, scale=self.depth_scale, shape=(self.camera.height, self.camera.width))

    def load_color(self) -> np.ndarray | None:
        """Read the colour image, resized (area interpolation) to the depth map's size if needed.

        Returns
        -------
        (H, W, 3) float32 or None
            RGB in [0, 255] (grey replicated), or None when the frame has no colour image.
        """
        if self.color_path is None:
            return None
        from .images import read_image

        img = read_image(self.color_path)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        h, w = self.camera.height, self.camera.width
        if img.shape[:2] != (h, w):
            import cv2

            img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        return np.ascontiguousarray(img, dtype=np.float32)


def read_depth_png(path, *, scale: float, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Read a 16-bit depth PNG as metres.

    Parameters
    ----------
    path : str or os.PathLike
        Single-channel uint16 PNG.
    scale : float
        Raw units per metre (1000 for 7-Scenes, 5000 for TUM).
    shape : (H, W), optional
        Expected size; another size raises.

    Returns
    -------
    (H, W) float32
        ``value / scale``, NaN for 0 and 65535.

    Raises
    ------
    FormatError
        For a missing or undecodable file, a file that is not single-channel 16-bit, or the wrong size.
    """
    p, data = read_bytes(path, "depth file")
    raw = decode_image_bytes(p, data, "depth file")
    if raw is None:
        raise FormatError(f"cannot decode depth file {str(p)!r}: not an image or corrupt")
    if raw.ndim != 2 or raw.dtype != np.uint16:
        raise FormatError(f"depth file {str(p)!r} must be a single-channel 16-bit PNG, got {raw.dtype} {raw.shape}")
    if shape is not None and raw.shape != tuple(shape):
        raise FormatError(f"depth file {str(p)!r} is {raw.shape[1]}x{raw.shape[0]}, expected {shape[1]}x{shape[0]}")
    d = raw.astype(np.float32) / np.float32(scale)
    d[(raw == 0) | (raw == 65535)] = np.nan
    return d


def _read_matrix(path: Path, shape: tuple[int, int], what: str) -> np.ndarray:
    text = read_text(path, what)[1]
    try:
        vals = np.array(text.split(), dtype=np.float64)
    except ValueError as e:
        raise FormatError(f"{what} {str(path)!r}: cannot read a {shape[0]}x{shape[1]} matrix ({e})") from None
    if vals.size != shape[0] * shape[1]:
        raise FormatError(f"{what} {str(path)!r} must hold {shape[0] * shape[1]} numbers, got {vals.size}")
    if not np.isfinite(vals).all():
        raise FormatError(f"{what} {str(path)!r} holds {int((~np.isfinite(vals)).sum())} non-finite value(s) (NaN "
                          "or inf)")
    return vals.reshape(shape)


def _orthonormalize(R: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(R)
    Rn = U @ Vt
    if np.linalg.det(Rn) < 0:
        U[:, -1] *= -1
        Rn = U @ Vt
    return Rn


def camera_from_pose(T_cw: np.ndarray, K: np.ndarray, width: int, height: int, name: str = "") -> Camera:
    """A world-to-camera :class:`Camera` from a 4x4 camera-to-world pose (``R = R_cw^T``, ``t = -R_cw^T t_cw``;
    the rotation block is re-orthonormalised).

    Parameters
    ----------
    T_cw : (4, 4) array_like
        Camera-to-world pose, last row ``0 0 0 1``.
    K : (3, 3) array_like
        Intrinsics.
    width, height : int
        Image size (pixels).
    name : str, default ""
        The camera's name.

    Returns
    -------
    Camera

    Raises
    ------
    FormatError
        For a non-finite or malformed pose, or a rotation block that is not a rotation.
    """
    T = np.asarray(T_cw, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise FormatError(f"pose {name!r} must be a finite 4x4 matrix, got shape {T.shape}")
    if np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-6:
        raise FormatError(f"pose {name!r}: last row must be 0 0 0 1, got {T[3].tolist()}")
    Rcw = T[:3, :3]
    if abs(np.linalg.det(Rcw) - 1.0) > 1e-2 or np.abs(Rcw @ Rcw.T - np.eye(3)).max() > 1e-2:
        raise FormatError(f"pose {name!r}: the 3x3 block is not a rotation")
    Rcw = _orthonormalize(Rcw)
    R = Rcw.T
    return Camera(K, R, -R @ T[:3, 3], width, height, name)


def read_pose_file(path, *, K: np.ndarray, width: int, height: int) -> Camera:
    """A camera from a text file with a 4x4 camera-to-world matrix (the 7-Scenes ``.pose.txt`` format).

    Parameters
    ----------
    path : str or os.PathLike
        The pose file (16 numbers).
    K : (3, 3) array_like
        Intrinsics.
    width, height : int
        Image size (pixels).

    Returns
    -------
    Camera
        Named after the file's stem.

    Raises
    ------
    FormatError
        For a missing or malformed file (see :func:`camera_from_pose`).
    """
    p = Path(path)
    if not p.is_file():
        raise FormatError(f"pose file {str(p)!r} does not exist")
    return camera_from_pose(_read_matrix(p, (4, 4), "pose file"), K, width, height, p.stem)


def write_pose_file(path, pose, *, overwrite: bool = False) -> Path:
    """Write a 4x4 camera-to-world matrix as a 7-Scenes ``.pose.txt`` text file (atomically).

    Parameters
    ----------
    path : str or os.PathLike
        The pose file.
    pose : (4, 4) array_like
        Camera-to-world matrix.
    overwrite : bool
        Replace an existing file (default: refuse it).

    Returns
    -------
    Path
        The path written; :func:`read_pose_file` reads it back.
    """
    from ._atomic import atomic_path

    T = np.asarray(pose, np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"pose must be a finite 4x4 matrix, got shape {T.shape}")
    with atomic_path(path, overwrite=overwrite, what="pose file") as tmp:
        np.savetxt(tmp, T, fmt="%.9f")
    return Path(path)


def _frames_slice(frames: list, step: int, start: int, max_frames: int | None) -> list:
    if int(step) < 1:
        raise InputError(f"step must be a positive integer, got {step}")
    if int(start) < 0:
        raise InputError(f"start must be at least 0, got {start}")
    out = frames[int(start)::int(step)]
    if max_frames is not None:
        if int(max_frames) < 1:
            raise InputError(f"max_frames must be a positive integer, got {max_frames}")
        out = out[: int(max_frames)]
    return out


def _image_size(path: Path) -> tuple[int, int]:
    p, data = read_bytes(path, "depth file")
    wh = image_header_size(data)
    if wh is None:
        raw = decode_image_bytes(p, data, "depth file")
        if raw is None:
            raise FormatError(f"cannot decode depth file {str(path)!r}: not an image or corrupt")
        wh = (raw.shape[1], raw.shape[0])
    return wh


_NO_K_FILE = "give the frames' 3x3 K in camera-intrinsics.txt"


def _intrinsics(root: Path, default: np.ndarray, default_name: str) -> tuple[np.ndarray, str, str]:
    """``K`` of an RGB-D folder (its ``camera-intrinsics.txt``, else ``default``), where it came from in words,
    and the remedy when it does not fit (for :func:`check_intrinsics`)."""
    kfile = root / "camera-intrinsics.txt"
    if kfile.is_file():
        return _read_matrix(kfile, (3, 3), "intrinsics file"), f"intrinsics file {str(kfile)!r}", ""
    return default, (f"RGB-D folder {str(root)!r} has no camera-intrinsics.txt, and the {default_name} intrinsics "
                     f"do not fit its frames"), _NO_K_FILE


def check_intrinsics(K: np.ndarray, width: int, height: int, source: str, *, hint: str = "") -> None:
    """Refuse intrinsics that cannot belong to the ``width`` x ``height`` frames (a principal point outside them,
    :func:`stereo.geometry.camera.principal_point_outside`): RGB-D folders store no size with their ``K``.

    Parameters
    ----------
    K : (3, 3) array_like
        Intrinsics.
    width, height : int
        Size of the depth maps.
    source : str
        Where ``K`` came from, for the message.
    hint : str, default ""
        The remedy, appended to the message.

    Raises
    ------
    FormatError
        When the principal point lies outside the frames (e.g. frames resized without their intrinsics).
    """
    why = principal_point_outside(K, int(width), int(height))
    if why is not None:
        raise FormatError(f"{source}: {why}" + (f"; {hint}" if hint else ""))


def seven_scenes_intrinsics(folder, width: int, height: int) -> np.ndarray:
    """Intrinsics of a 7-Scenes folder of ``width`` x ``height`` depth maps: its ``camera-intrinsics.txt`` if
    present, else :data:`SEVEN_SCENES_K` (the dataset's 640x480 Kinect), checked by :func:`check_intrinsics`.

    Parameters
    ----------
    folder : str or os.PathLike
        The sequence folder.
    width, height : int
        Size of its depth maps.

    Returns
    -------
    (3, 3) float64
        ``K``.

    Raises
    ------
    FormatError
        For a malformed intrinsics file, or intrinsics whose principal point lies outside the frames (e.g.
        frames downscaled from 640x480 without a ``camera-intrinsics.txt``).
    """
    K, source, hint = _intrinsics(Path(folder), SEVEN_SCENES_K, "default 7-Scenes (640x480)")
    check_intrinsics(K, width, height, source, hint=hint)
    return K


def read_7scenes(folder, *, step: int = 1, start: int = 0, max_frames: int | None = None,
                 depth_scale: float = 1000.0) -> list[RGBDFrame]:
    """The frames of a 7-Scenes sequence folder (sorted by frame number), every ``step``-th from ``start``.

    Parameters
    ----------
    folder : str or os.PathLike
        Folder of ``frame-NNNNNN.depth.png``, ``.pose.txt`` and ``.color.jpg``/``.png`` files (and an optional
        ``camera-intrinsics.txt``).
    step : int, default 1
        Keep every ``step``-th frame (>= 1).
    start : int, default 0
        Index of the first frame kept (>= 0).
    max_frames : int, optional
        Keep at most this many frames (>= 1).
    depth_scale : float, default 1000
        Raw depth units per metre.

    Returns
    -------
    list of RGBDFrame
        Lazily loaded frames with their cameras (size from the first depth map).

    Raises
    ------
    FormatError
        For a missing folder, no depth frames, a frame without pose, malformed files, or intrinsics that do
        not fit the frames (:func:`seven_scenes_intrinsics`).
    InputError
        For a bad ``step``, ``start`` or ``max_frames``.
    """
    root = Path(folder)
    if not root.is_dir():
        raise FormatError(f"RGB-D folder {str(root)!r} does not exist")
    depths = sorted(root.glob("frame-*.depth.png"))
    if not depths:
        raise FormatError(f"RGB-D folder {str(root)!r} holds no frame-*.depth.png (7-Scenes layout)")
    depths = _frames_slice(depths, step, start, max_frames)
    w, h = _image_size(depths[0])
    K = seven_scenes_intrinsics(root, w, h)
    frames = []
    for dp in depths:
        stem = dp.name[: -len(".depth.png")]
        pose = root / f"{stem}.pose.txt"
        if not pose.is_file():
            raise FormatError(f"7-Scenes frame {stem!r} has no pose file {pose.name!r}")
        color = None
        for ext in (".color.jpg", ".color.png"):
            if (root / f"{stem}{ext}").is_file():
                color = root / f"{stem}{ext}"
                break
        cam = camera_from_pose(_read_matrix(pose, (4, 4), "pose file"), K, w, h, stem)
        frames.append(RGBDFrame(stem, dp, color, cam, float(depth_scale)))
    return frames


def _read_list(path: Path, ncols: int, what: str) -> list[list[str]]:
    if not path.is_file():
        raise FormatError(f"TUM RGB-D {what} {str(path)!r} does not exist")
    rows = []
    for i, line in enumerate(read_text(path, f"TUM RGB-D {what}")[1].splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        f = s.split()
        if len(f) < ncols:
            raise FormatError(f"{path.name} line {i}: expected {ncols} fields, got {len(f)}")
        rows.append(f)
    return rows


def _quat_to_R(qx, qy, qz, qw) -> np.ndarray:
    q = np.array([qw, qx, qy, qz], dtype=np.float64)
    n = np.linalg.norm(q)
    if not n > 0:
        raise FormatError("groundtruth quaternion has zero norm")
    w, x, y, z = q / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _slerp(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + a * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - a) * th) * q0 + np.sin(a * th) * q1) / np.sin(th)


def tum_intrinsics(folder) -> np.ndarray:
    """Intrinsics for a TUM RGB-D folder: ``camera-intrinsics.txt`` if present, else the published calibration
    of the freiburg1/2/3 sensor named in the folder name, else the ROS default (525, 525, 319.5, 239.5).

    Parameters
    ----------
    folder : str or os.PathLike
        The sequence folder.

    Returns
    -------
    (3, 3) float64
        ``K``.
    """
    return _tum_intrinsics(Path(folder))[0]


def _tum_intrinsics(root: Path) -> tuple[np.ndarray, str, str]:
    m = re.search(r"freiburg([123])", root.resolve().name)
    sensor = f"freiburg{m.group(1)}" if m else "default"
    fx, fy, cx, cy = TUM_INTRINSICS[sensor]
    return _intrinsics(root, np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]),
                       f"TUM {sensor} (640x480)" if m else "ROS default (640x480)")


def read_tum(folder, *, step: int = 1, start: int = 0, max_frames: int | None = None,
             max_time_diff: float = 0.02, depth_scale: float = 5000.0, K: np.ndarray | None = None) -> list[RGBDFrame]:
    """The posed frames of a TUM RGB-D sequence folder (``depth.txt``, ``rgb.txt``, ``groundtruth.txt``).

    Each depth frame gets the ground-truth pose interpolated at its timestamp (linear in translation, slerp
    in rotation) and the nearest colour frame, both within ``max_time_diff``; frames without a pose that near
    are dropped before ``step`` / ``start`` / ``max_frames`` apply.

    Parameters
    ----------
    folder : str or os.PathLike
        The sequence folder.
    step : int, default 1
        Keep every ``step``-th frame (>= 1).
    start : int, default 0
        Index of the first frame kept (>= 0).
    max_frames : int, optional
        Keep at most this many frames (>= 1).
    max_time_diff : float, default 0.02
        Largest time difference (seconds) to a pose sample or a colour frame.
    depth_scale : float, default 5000
        Raw depth units per metre.
    K : (3, 3) array_like, optional
        Intrinsics; default :func:`tum_intrinsics`.

    Returns
    -------
    list of RGBDFrame
        In timestamp order, with ``timestamp`` set.

    Raises
    ------
    FormatError
        For missing or malformed lists, no poses, no frame with a pose within ``max_time_diff``, or
        intrinsics whose principal point lies outside the frames (:func:`check_intrinsics`).
    InputError
        For a bad ``step``, ``start`` or ``max_frames``.
    """
    root = Path(folder)
    if not root.is_dir():
        raise FormatError(f"RGB-D folder {str(root)!r} does not exist")
    drows = _read_list(root / "depth.txt", 2, "depth list")
    if not drows:
        raise FormatError(f"{str(root / 'depth.txt')!r} lists no depth frames")
    rgb_file = root / "rgb.txt"
    rrows = _read_list(rgb_file, 2, "colour list") if rgb_file.is_file() else []
    grows = _read_list(root / "groundtruth.txt", 8, "ground truth")
    if not grows:
        raise FormatError(f"{str(root / 'groundtruth.txt')!r} holds no poses")
    try:
        dts = np.array([float(r[0]) for r in drows])
        rts = np.array([float(r[0]) for r in rrows]) if rrows else np.zeros(0)
        g = np.array([[float(v) for v in r[:8]] for r in grows])
    except ValueError as e:
        raise FormatError(f"TUM RGB-D folder {str(root)!r}: non-numeric timestamp or pose ({e})") from None
    if not (np.isfinite(g).all() and np.isfinite(dts).all() and np.isfinite(rts).all()):
        raise FormatError(f"TUM RGB-D folder {str(root)!r}: timestamps and poses must be finite numbers")
    bad = np.flatnonzero(~(np.linalg.norm(g[:, 4:8], axis=1) > 0))
    if bad.size:
        raise FormatError(f"{str(root / 'groundtruth.txt')!r}: the quaternion of pose {int(bad[0]) + 1} is zero")
    g = g[np.argsort(g[:, 0], kind="stable")]
    gts = g[:, 0]
    K, k_source, k_hint = (_tum_intrinsics(root) if K is None
                           else (np.asarray(K, np.float64).reshape(3, 3), "the intrinsics K", ""))
    order = np.argsort(dts, kind="stable")
    frames = []
    size = None
    for i in order:
        ts = dts[i]
        j = int(np.searchsorted(gts, ts))
        if j == 0 or j == len(gts):
            k = 0 if j == 0 else len(gts) - 1
            if abs(gts[k] - ts) > max_time_diff:
                continue
            pose = g[k, 1:]
            t_cw, q = pose[:3], pose[3:7]
        else:
            t0, t1 = gts[j - 1], gts[j]
            if min(ts - t0, t1 - ts) > max_time_diff:
                continue  # no ground-truth sample near this frame
            a = 0.0 if t1 == t0 else (ts - t0) / (t1 - t0)
            t_cw = (1 - a) * g[j - 1, 1:4] + a * g[j, 1:4]
            q0 = g[j - 1, [7, 4, 5, 6]] / np.linalg.norm(g[j - 1, 4:8])
            q1 = g[j, [7, 4, 5, 6]] / np.linalg.norm(g[j, 4:8])
            qw, qx, qy, qz = _slerp(q0, q1, a)
            q = np.array([qx, qy, qz, qw])
        T = np.eye(4)
        T[:3, :3] = _quat_to_R(*q)
        T[:3, 3] = t_cw
        dpath = resolve_in_folder(root, drows[i][1], "depth file", exts=()) or root / drows[i][1]
        if size is None:
            size = _image_size(dpath) if dpath.is_file() else None
            if size is None:
                raise FormatError(f"TUM depth file {str(dpath)!r} does not exist")
            check_intrinsics(K, size[0], size[1], k_source, hint=k_hint)
        cpath = None
        if rts.size:
            k = int(np.argmin(np.abs(rts - ts)))
            if abs(rts[k] - ts) <= max_time_diff:
                cpath = resolve_in_folder(root, rrows[k][1], "colour file", exts=()) or root / rrows[k][1]
        name = Path(drows[i][1]).stem
        frames.append(RGBDFrame(name, dpath, cpath, camera_from_pose(T, K, size[0], size[1], name),
                                float(depth_scale), float(ts)))
    if not frames:
        raise FormatError(f"TUM RGB-D folder {str(root)!r}: no depth frame has a ground-truth pose within "
                          f"{max_time_diff:g} s")
    return _frames_slice(frames, step, start, max_frames)


def detect_rgbd_layout(folder) -> str:
    """Which RGB-D layout ``folder`` holds.

    Parameters
    ----------
    folder : str or os.PathLike
        The sequence folder.

    Returns
    -------
    {"7scenes", "tum"}
        ``"tum"`` with ``depth.txt`` and ``groundtruth.txt``, ``"7scenes"`` with ``frame-*.depth.png``.

    Raises
    ------
    FormatError
        When the folder is missing or is neither.
    """
    root = Path(folder)
    if not root.is_dir():
        raise FormatError(f"RGB-D folder {str(root)!r} does not exist")
    if (root / "depth.txt").is_file() and (root / "groundtruth.txt").is_file():
        return "tum"
    if any(root.glob("frame-*.depth.png")):
        return "7scenes"
    raise FormatError(f"RGB-D folder {str(root)!r} is neither a 7-Scenes folder (frame-*.depth.png, *.pose.txt) "
                      f"nor a TUM RGB-D folder (depth.txt, rgb.txt, groundtruth.txt)")


def read_rgbd(folder, *, layout: str = "auto", step: int = 1, start: int = 0,
              max_frames: int | None = None) -> list[RGBDFrame]:
    """Posed RGB-D frames of a 7-Scenes or TUM RGB-D folder.

    Parameters
    ----------
    folder : str or os.PathLike
        The sequence folder.
    layout : {"auto", "7scenes", "tum"}, default "auto"
        ``"auto"`` uses :func:`detect_rgbd_layout`.
    step : int, default 1
        Keep every ``step``-th frame (>= 1).
    start : int, default 0
        Index of the first frame kept (>= 0).
    max_frames : int, optional
        Keep at most this many frames (>= 1).

    Returns
    -------
    list of RGBDFrame
        As :func:`read_7scenes` or :func:`read_tum` (with their default depth scales and, for TUM,
        intrinsics and time tolerance).

    Raises
    ------
    InputError
        For an unknown layout or bad frame selection.
    FormatError
        As the readers.
    """
    if layout not in ("auto", "7scenes", "tum"):
        raise InputError(f"unknown RGB-D layout {layout!r}; valid names: 7scenes, auto, tum")
    kind = detect_rgbd_layout(folder) if layout == "auto" else layout
    reader = read_7scenes if kind == "7scenes" else read_tum
    return reader(folder, step=step, start=start, max_frames=max_frames)


__all__ = ["RGBDFrame", "read_rgbd", "read_7scenes", "read_tum", "detect_rgbd_layout", "read_depth_png",
           "camera_from_pose", "read_pose_file", "write_pose_file", "tum_intrinsics", "TUM_INTRINSICS",
           "check_intrinsics", "seven_scenes_intrinsics"]
