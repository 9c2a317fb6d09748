"""Triangle meshes: a small container, PLY output, and marching cubes on a dense scalar grid."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError


@dataclass
class Mesh:
    """A triangle mesh: ``vertices`` float32 ``(V, 3)`` (world units), ``faces`` int32 ``(F, 3)``,
    optional ``colors`` uint8 ``(V, 3)`` RGB and ``normals`` float32 ``(V, 3)`` (unit, pointing outward: from
    the inside of the object toward the cameras / free space)."""

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray | None = None
    normals: np.ndarray | None = None

    @property
    def n_vertices(self) -> int:
        """Number of vertices ``V`` (int)."""
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        """Number of triangles ``F`` (int)."""
        return int(self.faces.shape[0])

    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box of the vertices.

        Returns
        -------
        lo, hi : (3,) float32
            Smallest and largest vertex coordinates (world units).

        Raises
        ------
        InputError
            For a mesh without vertices.
        """
        if self.n_vertices == 0:
            raise InputError("mesh is empty: it has no vertices, so it has no bbox")
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def write(self, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
        """Write the mesh as a binary little-endian PLY (vertices, normals, colours, faces), readable by Open3D and
        MeshLab.

        Parameters
        ----------
        path : str or os.PathLike
            Output file; written atomically (a temporary file in the same folder, then renamed).
        overwrite : bool, default False
            Replace an existing file; otherwise an existing ``path`` raises.

        Returns
        -------
        pathlib.Path
            The path written.
        """
        from ..io.ply import write_ply

        return write_ply(path, self.vertices, self.colors, faces=self.faces, normals=self.normals,
                         overwrite=overwrite)

    def write_points(self, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
        """Write the vertices as a point-cloud PLY (with normals and colours, no faces).

        Parameters
        ----------
        path : str or os.PathLike
            Output file; written atomically.
        overwrite : bool, default False
            Replace an existing file; otherwise an existing ``path`` raises.

        Returns
        -------
        pathlib.Path
            The path written.
        """
        from ..io.ply import write_ply

        return write_ply(path, self.vertices, self.colors, normals=self.normals, overwrite=overwrite)


def empty_mesh(color: bool = False) -> Mesh:
    """A mesh with no vertices and no faces.

    Parameters
    ----------
    color : bool, default False
        Give it an empty ``(0, 3)`` uint8 colour array (else ``colors`` is None).

    Returns
    -------
    Mesh
        ``vertices`` float32 (0, 3), ``faces`` int32 (0, 3), ``normals`` float32 (0, 3).
    """
    return Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32),
                np.zeros((0, 3), np.uint8) if color else None, np.zeros((0, 3), np.float32))


def marching_cubes_grid(values: np.ndarray, valid: np.ndarray | None, *, level: float = 0.0,
                        spacing: float = 1.0, origin=(0.0, 0.0, 0.0), inside_positive: bool = False):
    """Iso-surface of a dense grid ``values[i, j, k]`` (sample at ``origin + (i, j, k) * spacing``).

    Uses :func:`skimage.measure.marching_cubes` (Lewiner et al. 2003).

    Parameters
    ----------
    values : (nx, ny, nz) array
        Scalar samples (converted to float32).
    valid : (nx, ny, nz) bool array or None
        Observed samples. When given, triangles with a vertex on a grid edge that touches an invalid sample
        are dropped (the surface is extracted only where both ends of every crossed edge are observed).
    level : float, default 0
        Iso-level.
    spacing : float, default 1
        Grid spacing (world units).
    origin : (3,) array_like, default (0, 0, 0)
        World position of sample ``(0, 0, 0)``.
    inside_positive : bool, default False
        Values above ``level`` are the object's inside (visual hull); else below ``level`` is inside (a TSDF).

    Returns
    -------
    verts : (V, 3) float64
        Vertex positions (world units).
    faces : (F, 3) int64
        Vertex indices, wound counter-clockwise seen from outside. Both are empty when a side of the grid is
        shorter than 2 or ``level`` is not strictly between the grid's minimum and maximum.
    """
    from skimage.measure import marching_cubes

    vals = np.ascontiguousarray(values, dtype=np.float32)
    if min(vals.shape) < 2:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    lo, hi = float(np.nanmin(vals)), float(np.nanmax(vals))
    if not (lo < level < hi):
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    verts, faces, _, _ = marching_cubes(vals, level=level, allow_degenerate=False,
                                        gradient_direction="descent" if inside_positive else "ascent")
    verts = verts.astype(np.float64)
    faces = faces.astype(np.int64)
    if not inside_positive:
        faces = faces[:, ::-1].copy()  # skimage winds the 'ascent' case clockwise seen from outside
    if valid is not None and faces.size:
        vmax = np.array(vals.shape) - 1
        a = np.clip(np.floor(verts).astype(np.int64), 0, vmax)
        b = np.clip(np.ceil(verts).astype(np.int64), 0, vmax)
        okv = valid[a[:, 0], a[:, 1], a[:, 2]] & valid[b[:, 0], b[:, 1], b[:, 2]]
        keep = okv[faces].all(axis=1)
        faces = faces[keep]
    return np.asarray(origin, np.float64) + verts * spacing, faces


def compact(verts: np.ndarray, faces: np.ndarray, *, merge_tol: float | None = None):
    """Drop unreferenced vertices and (with ``merge_tol``) merge vertices closer than it on a grid.

    Parameters
    ----------
    verts : (V, 3) float array
        Vertex positions.
    faces : (F, 3) int array
        Vertex indices.
    merge_tol : float, optional
        Merge vertices that round to the same cell of a grid of this spacing (keeping the first); faces that
        become degenerate are dropped. None or 0: no merging.

    Returns
    -------
    verts : (V', 3)
        The referenced vertices, same dtype as the input.
    faces : (F', 3) int64
        Faces re-indexed into ``verts``.
    index : (V',) int64
        For each new vertex the index of the old vertex it came from.
    """
    if faces.size == 0:
        return np.zeros((0, 3), verts.dtype), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    if merge_tol:
        q = np.round(verts / merge_tol).astype(np.int64)
        _, first, inv = np.unique(q, axis=0, return_index=True, return_inverse=True)
        faces = inv.reshape(-1)[faces]
        verts = verts[first]
        src = first
        deg = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
        faces = faces[~deg]
    else:
        src = np.arange(verts.shape[0])
    used = np.unique(faces)
    remap = np.full(verts.shape[0], -1, np.int64)
    remap[used] = np.arange(used.size)
    return verts[used], remap[faces], src[used]


def edge_keys(verts: np.ndarray) -> np.ndarray:
    """An id of the grid edge each marching-cubes vertex lies on: the vertex's integer corner and the axis along
    which it is fractional. Equal ids = the same vertex, also across separately meshed chunks.

    Parameters
    ----------
    verts : (V, 3) float array
        Vertices in grid units (voxel indices), as marching cubes produces them.

    Returns
    -------
    (V,) int64
        The edge ids (relative to the smallest corner of ``verts``, so only comparable within one call).
    """
    r = np.round(verts)
    frac = np.abs(verts - r)
    axis = np.argmax(frac, axis=1)
    base = r.astype(np.int64)
    rows = np.arange(verts.shape[0])
    base[rows, axis] = np.floor(verts[rows, axis]).astype(np.int64)
    base -= base.min(axis=0)
    span = base.max(axis=0) + 1
    return ((base[:, 0] * span[1] + base[:, 1]) * span[2] + base[:, 2]) * 3 + axis


def merge_by_key(verts: np.ndarray, faces: np.ndarray, keys: np.ndarray):
    """Merge vertices with equal ``keys`` and drop faces that became degenerate.

    Parameters
    ----------
    verts : (V, 3) array
        Vertex positions.
    faces : (F, 3) int array
        Vertex indices.
    keys : (V,) array
        One key per vertex (e.g. :func:`edge_keys`); the first vertex of each key is kept.

    Returns
    -------
    verts : (V', 3)
        One vertex per distinct key, in key order.
    faces : (F', 3) int64
        Faces re-indexed, without those that lost a corner to a merge.
    """
    _, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    faces = inv.reshape(-1)[faces]
    verts = verts[first]
    deg = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    return verts, faces[~deg]


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals from the face winding (counter-clockwise seen from outside = outward).

    Parameters
    ----------
    verts : (V, 3) float array
        Vertex positions.
    faces : (F, 3) int array
        Vertex indices.

    Returns
    -------
    (V, 3) float32
        Unit normals, zero where a vertex has no face (or its faces cancel).
    """
    n = np.zeros_like(verts, dtype=np.float64)
    if faces.size:
        v0, v1, v2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
        fn = np.cross(v1 - v0, v2 - v0)
        for k in range(3):
            np.add.at(n, faces[:, k], fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(norm > 0, n / np.maximum(norm, 1e-30), 0.0).astype(np.float32)
