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


def _check_poses(poses, name: str) -> np.ndarray:
    P = np.asarray(poses, np.float64)
    if P.ndim != 3 or P.shape[1:] != (4, 4):
        raise InputError(f"{name} must be an (N, 4, 4) array of poses, got shape {P.shape}")
    return P


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(qx, qy, qz, qw)`` of a rotation matrix, ``qw >= 0`` (Shepperd's method)."""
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
    """Rotation matrix of a quaternion ``(qx, qy, qz, qw)`` (normalised first)."""
    x, y, z, w = np.asarray(q, np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def tum_lines(timestamps, poses) -> str:
    """The TUM trajectory text of camera-to-world ``poses`` ``(N, 4, 4)`` at ``timestamps`` ``(N,)``."""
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
    path : output text file. ``timestamps``: ``(N,)`` seconds (or frame numbers).
    poses : float ``(N, 4, 4)`` camera-to-world.

    Returns
    -------
    The path written.
    """
    from ..io._atomic import atomic_path

    text = tum_lines(timestamps, poses)
    with atomic_path(path, overwrite=overwrite, what="trajectory output") as tmp:
        Path(tmp).write_text(text)
    return Path(path)


def read_tum_trajectory(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Timestamps ``(N,)`` and camera-to-world poses ``(N, 4, 4)`` of a TUM trajectory file."""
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
    """Rigid ``(R, t)`` minimising ``sum |R src_i + t - dst_i|^2`` for point sets ``(N, 3)`` (Umeyama 1991)."""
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
    estimate, reference : float ``(N, 4, 4)`` camera-to-world poses of the same frames.

    Returns
    -------
    float, metres.
    """
    E = _check_poses(estimate, "estimate")
    G = _check_poses(reference, "reference")
    if E.shape != G.shape:
        raise InputError(f"estimate and reference must have the same shape, got {E.shape} and {G.shape}")
    A, B = E[:, :3, 3], G[:, :3, 3]
    R, t = umeyama(A, B)
    return float(np.sqrt(np.mean(np.sum((A @ R.T + t - B) ** 2, axis=1))))


def rpe(estimate, reference) -> tuple[float, float]:
    """Relative pose error per frame: RMS translation (metres) and RMS rotation (degrees) of consecutive
    pairs (``(nan, nan)`` for fewer than two poses)."""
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
           "rotation_to_quaternion", "quaternion_to_rotation"]
