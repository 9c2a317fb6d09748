"""Trajectories: TUM RGB-D text files and the error measures of Sturm et al. (IROS 2012).

Poses here are 4x4 camera-to-world transforms (the TUM and 7-Scenes convention; the toolkit's cameras hold
the inverse, world-to-camera). A TUM trajectory line is ``timestamp tx ty tz qx qy qz qw``.

- ATE (absolute trajectory error): RMS distance of the camera centres after the rigid alignment of the
  estimate onto the reference that minimises it (Umeyama, "Least-squares estimation of transformation
  parameters between two point patterns", PAMI 1991; no scale).
- RPE (relative pose error) per frame: RMS over consecutive pairs of the translation and rotation angle of
  ``inv(G_i^-1 G_i+1) E_i^-1 E_i+1``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import FormatError, InputError

#: extensions of the trajectory files :func:`write_tum` writes (TUM text, as ``groundtruth.txt``)
WRITE_FORMATS = (".txt",)


def _check_poses(poses, name: str) -> np.ndarray:
    P = np.asarray(poses, np.float64)
    if P.ndim != 3 or P.shape[1:] != (4, 4):
        raise InputError(f"{name} must be an (N, 4, 4) array of poses, got shape {P.shape}")
    return P


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(qx, qy, qz, qw)`` of a rotation matrix, ``qw >= 0`` (Shepperd's method).

    Parameters
    ----------
    R : array_like, shape (3, 3)
        Rotation matrix (orthonormal, determinant +1; not checked). Only the upper-left 3x3 block is read.

    Returns
    -------
    numpy.ndarray, float64, shape (4,)
        Unit quaternion ``(qx, qy, qz, qw)`` with ``qw >= 0`` (of the two equivalent signs, the one with a
        non-negative scalar part), the TUM order.
    """
    R = np.asarray(R, np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-300))
        q = np.empty(4)
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def quaternion_to_rotation(q) -> np.ndarray:
    """Rotation matrix of a quaternion ``(qx, qy, qz, qw)`` (normalised first).

    Parameters
    ----------
    q : array_like, shape (4,)
        Quaternion ``(qx, qy, qz, qw)`` (scalar last, the TUM order), any non-zero length; ``q`` and ``-q``
        give the same rotation. A zero quaternion gives a NaN matrix.

    Returns
    -------
    numpy.ndarray, float64, shape (3, 3)
        The rotation matrix.
    """
    x, y, z, w = np.asarray(q, np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def tum_lines(timestamps, poses) -> str:
    """The TUM trajectory text of camera-to-world poses.

    Parameters
    ----------
    timestamps : array_like, shape (N,)
        Time of each pose in seconds (or frame numbers); written with 6 decimals.
    poses : array_like, float, shape (N, 4, 4)
        Camera-to-world rigid transforms (translation in metres).

    Returns
    -------
    str
        A ``#`` header line, then one ``timestamp tx ty tz qx qy qz qw`` line per pose (quaternion from
        :func:`rotation_to_quaternion`), newline-terminated.

    Raises
    ------
    InputError
        If ``poses`` is not ``(N, 4, 4)`` or ``timestamps`` does not have ``N`` entries.
    """
    P = _check_poses(poses, "poses")
    ts = np.asarray(timestamps, np.float64).reshape(-1)
    if ts.shape[0] != P.shape[0]:
        raise InputError(f"timestamps must have one entry per pose ({P.shape[0]}), got {ts.shape[0]}")
    lines = ["# timestamp tx ty tz qx qy qz qw (camera to world, metres)"]
    for t, T in zip(ts, P):
        q = rotation_to_quaternion(T[:3, :3])
        lines.append(f"{t:.6f} " + " ".join(f"{v:.9f}" for v in (*T[:3, 3], *q)))
    return "\n".join(lines) + "\n"


def write_tum(path: str | os.PathLike, timestamps, poses, *, overwrite: bool = False) -> Path:
    """Write a TUM trajectory file atomically (refuses an existing file unless ``overwrite``).

    Parameters
    ----------
    path : str or os.PathLike
        Output text file; its folder must exist.
    timestamps : array_like, shape (N,)
        Time of each pose in seconds (or frame numbers).
    poses : array_like, float, shape (N, 4, 4)
        Camera-to-world rigid transforms (metres).
    overwrite : bool, default False
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The path written (text as :func:`tum_lines`).

    Raises
    ------
    InputError
        For poses or timestamps of the wrong shape (:func:`tum_lines`); nothing is written.
    FormatError
        If the folder does not exist, ``path`` is a folder, or the file exists without ``overwrite``.
    """
    from ..io._atomic import atomic_path

    text = tum_lines(timestamps, poses)
    with atomic_path(path, overwrite=overwrite, what="trajectory output") as tmp:
        Path(tmp).write_text(text)
    return Path(path)


def read_tum_trajectory(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Timestamps and camera-to-world poses of a TUM trajectory file.

    Blank lines and lines starting with ``#`` are skipped; every other line must hold exactly 8 numbers
    ``timestamp tx ty tz qx qy qz qw`` (quaternions are normalised, see :func:`quaternion_to_rotation`).

    Parameters
    ----------
    path : str or os.PathLike
        The trajectory text file.

    Returns
    -------
    timestamps : numpy.ndarray, float64, shape (N,)
        The first column, in file order (not sorted).
    poses : numpy.ndarray, float64, shape (N, 4, 4)
        Camera-to-world transforms (``N`` may be 0 for a file with only comments).

    Raises
    ------
    FormatError
        If the file does not exist or a line is not 8 numbers (the message names the line).
    """
    p = Path(path)
    if not p.is_file():
        raise FormatError(f"trajectory file {str(p)!r} does not exist")
    ts, poses = [], []
    for i, line in enumerate(p.read_text().splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        try:
            v = [float(x) for x in s.split()]
        except ValueError:
            raise FormatError(f"{p.name} line {i}: expected 8 numbers, got {s!r}") from None
        if len(v) != 8:
            raise FormatError(f"{p.name} line {i}: expected 8 numbers, got {len(v)}")
        T = np.eye(4)
        T[:3, :3] = quaternion_to_rotation(v[4:8])
        T[:3, 3] = v[1:4]
        ts.append(v[0])
        poses.append(T)
    return np.array(ts), np.array(poses).reshape(-1, 4, 4)


def umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rigid ``(R, t)`` minimising ``sum |R src_i + t - dst_i|^2`` (Umeyama 1991, without scale).

    Parameters
    ----------
    src, dst : array_like, float, shape (N, 3)
        Corresponding points (row ``i`` of ``src`` matches row ``i`` of ``dst``), no NaN. At least 3
        non-collinear points determine the rotation uniquely.

    Returns
    -------
    R : numpy.ndarray, float64, shape (3, 3)
        Proper rotation (determinant +1; a reflection is never returned).
    t : numpy.ndarray, float64, shape (3,)
        Translation, in the units of the points.
    """
    A = np.asarray(src, np.float64)
    B = np.asarray(dst, np.float64)
    ma, mb = A.mean(0), B.mean(0)
    U, _, Vt = np.linalg.svd((B - mb).T @ (A - ma))
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt)) or 1.0
    R = U @ D @ Vt
    return R, mb - R @ ma


def ate_rmse(estimate, reference) -> float:
    """Absolute trajectory error (metres): RMS camera-centre distance after the rigid Umeyama alignment.

    Parameters
    ----------
    estimate, reference : array_like, float, shape (N, 4, 4)
        Camera-to-world poses of the same frames (row ``i`` of both is frame ``i``).

    Returns
    -------
    float
        RMS distance of the camera centres in metres (the units of the translations), after the rigid
        alignment of ``estimate`` onto ``reference`` (:func:`umeyama`).

    Raises
    ------
    InputError
        If either is not ``(N, 4, 4)`` or the shapes differ.
    """
    E = _check_poses(estimate, "estimate")
    G = _check_poses(reference, "reference")
    if E.shape != G.shape:
        raise InputError(f"estimate and reference must have the same shape, got {E.shape} and {G.shape}")
    A, B = E[:, :3, 3], G[:, :3, 3]
    R, t = umeyama(A, B)
    return float(np.sqrt(np.mean(np.sum((A @ R.T + t - B) ** 2, axis=1))))


def rpe(estimate, reference) -> tuple[float, float]:
    """Relative pose error per frame: RMS translation and rotation of consecutive pairs.

    For each ``i >= 1`` the error is ``inv(G_{i-1}^-1 G_i) E_{i-1}^-1 E_i`` (no alignment needed: relative
    motions do not depend on the world frame).

    Parameters
    ----------
    estimate, reference : array_like, float, shape (N, 4, 4)
        Camera-to-world poses of the same frames.

    Returns
    -------
    translation : float
        RMS translation error per frame in metres (the units of the poses).
    rotation : float
        RMS rotation error per frame in degrees.
        Both are NaN for fewer than two poses.

    Raises
    ------
    InputError
        If either is not ``(N, 4, 4)`` or the shapes differ.
    """
    E = _check_poses(estimate, "estimate")
    G = _check_poses(reference, "reference")
    if E.shape != G.shape:
        raise InputError(f"estimate and reference must have the same shape, got {E.shape} and {G.shape}")
    tr, rot = [], []
    for i in range(1, len(E)):
        de = np.linalg.inv(E[i - 1]) @ E[i]
        dg = np.linalg.inv(G[i - 1]) @ G[i]
        D = np.linalg.inv(dg) @ de
        tr.append(np.linalg.norm(D[:3, 3]))
        rot.append(np.degrees(np.arccos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1))))
    if not tr:
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(np.square(tr)))), float(np.sqrt(np.mean(np.square(rot))))


__all__ = ["write_tum", "read_tum_trajectory", "tum_lines", "umeyama", "ate_rmse", "rpe",
           "rotation_to_quaternion", "quaternion_to_rotation", "WRITE_FORMATS"]
