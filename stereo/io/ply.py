"""PLY point clouds and meshes (Turk, "The PLY polygon file format", 1994).

:func:`write_ply` writes binary little-endian PLY with the property names Open3D, MeshLab and CloudCompare
read: ``x y z`` (float), optional ``nx ny nz`` (float) and ``red green blue`` (uchar) per vertex, and an
optional ``face`` element with ``property list uchar int vertex_indices``.

:func:`read_ply` is a small reader for such files (binary little/big-endian or ascii, scalar vertex
properties, one list property per face); it is not a general PLY library.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ._files import read_bytes
from ..errors import FormatError, InputError
from ._atomic import atomic_path, check_output_path

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}

#: extensions :func:`write_ply` writes
WRITE_FORMATS = (".ply",)


class PlyData(NamedTuple):
    """What :func:`read_ply` returns; absent parts are ``None``."""

    points: np.ndarray            # (N, 3) float32
    colors: np.ndarray | None     # (N, 3) uint8
    normals: np.ndarray | None    # (N, 3) float32
    faces: np.ndarray | None      # (F, K) int32 (K vertices per face, all faces alike)


def _check_nx3(a, name: str, n: int | None) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 2 or arr.shape[1] != 3 or (n is not None and arr.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(N, 3)"
        raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"{name} must be numeric, got dtype {arr.dtype}")
    return arr


def write_ply(path: str | os.PathLike, points, colors=None, *, faces=None, normals=None,
              extra=None, overwrite: bool = False) -> Path:
    """Write a point cloud or triangle/polygon mesh as binary little-endian PLY, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Output file.
    points : (N, 3) numeric array
        Finite vertex positions (stored as float32).
    colors : (N, 3) array, optional
        uint8 RGB, or values in [0, 255] that are rounded and clipped.
    faces : (F, K) int array, optional
        Vertex indices in ``[0, N)``, ``3 <= K <= 255`` (typically triangles).
    normals : (N, 3) array, optional
        Finite vertex normals (stored as float32).
    extra : mapping of str to (N,) array, optional
        Further per-vertex float properties (e.g. a surfel's ``radius``), finite, written after the colours.
    overwrite : bool, default False
        Replace an existing file (otherwise refused).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    InputError
        For bad shapes or dtypes, non-finite values or face indices out of range.
    FormatError
        For an unusable output path.
    """
    if Path(path).suffix.lower() not in WRITE_FORMATS:
        raise InputError(f"PLY output {str(path)!r}: the extension must be .ply, got {Path(path).suffix or 'none'!r}")
    pts = _check_nx3(points, "points", None).astype(np.float32)
    n = pts.shape[0]
    if not np.isfinite(pts).all():
        raise InputError("points must be finite (drop invalid points before writing a PLY)")
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    nrm = col = None
    if normals is not None:
        nrm = _check_nx3(normals, "normals", n).astype(np.float32)
        if not np.isfinite(nrm).all():
            raise InputError("normals must be finite")
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    if colors is not None:
        c = _check_nx3(colors, "colors", n)
        if c.dtype != np.uint8:
            cf = c.astype(np.float64)
            if not np.isfinite(cf).all():
                raise InputError("colors must be finite")
            c = np.clip(np.rint(cf), 0, 255).astype(np.uint8)
        col = c
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    ext = {}
    for name, vals in (extra or {}).items():
        a = np.asarray(vals, dtype=np.float32).reshape(-1)
        if a.shape[0] != n or not np.isfinite(a).all() or not str(name).isidentifier():
            raise InputError(f"extra property {name!r} must be a finite (N,) array with N = {n} and an "
                             f"identifier name, got shape {np.asarray(vals).shape}")
        ext[str(name)] = a
        fields.append((str(name), "<f4"))
    fc = None
    if faces is not None:
        fa = np.asarray(faces)
        if fa.ndim != 2 or fa.shape[1] < 3 or fa.shape[1] > 255:
            raise InputError(f"faces must have shape (F, K) with 3 <= K <= 255, got {fa.shape}")
        if fa.size and not np.issubdtype(fa.dtype, np.integer):
            raise InputError(f"faces must hold integer vertex indices, got dtype {fa.dtype}")
        if fa.size and (fa.min() < 0 or fa.max() >= n):
            raise InputError(f"faces must index vertices in [0, {n}), got indices {fa.min()}..{fa.max()}")
        fc = fa.astype(np.int32)
    p = check_output_path(path, overwrite=overwrite, what="PLY output")

    vert = np.empty(n, dtype=np.dtype(fields))
    vert["x"], vert["y"], vert["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    if nrm is not None:
        vert["nx"], vert["ny"], vert["nz"] = nrm[:, 0], nrm[:, 1], nrm[:, 2]
    if col is not None:
        vert["red"], vert["green"], vert["blue"] = col[:, 0], col[:, 1], col[:, 2]
    header = ["ply", "format binary_little_endian 1.0", "comment written by stereo", f"element vertex {n}",
              "property float x", "property float y", "property float z"]
    if nrm is not None:
        header += ["property float nx", "property float ny", "property float nz"]
    if col is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    for name, a in ext.items():
        vert[name] = a
        header.append(f"property float {name}")
    face_bytes = b""
    if fc is not None:
        k = fc.shape[1]
        header += [f"element face {fc.shape[0]}", "property list uchar int vertex_indices"]
        frec = np.empty(fc.shape[0], dtype=np.dtype([("n", "u1"), ("idx", "<i4", (k,))]))
        frec["n"] = k
        frec["idx"] = fc
        face_bytes = frec.tobytes()
    header.append("end_header")
    with atomic_path(p, overwrite=overwrite, what="PLY output") as tmp:
        with open(tmp, "wb") as f:
            f.write(("\n".join(header) + "\n").encode("ascii"))
            f.write(vert.tobytes())
            f.write(face_bytes)
    return p


def _parse_header(p: Path, data: bytes):
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise FormatError(f"PLY file {str(p)!r} is not a PLY file (no 'ply' magic or no 'end_header')")
    nl = data.find(b"\n", end)
    if nl < 0:
        raise FormatError(f"PLY file {str(p)!r} is truncated after its header")
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise FormatError(f"PLY file {str(p)!r} has a non-ascii header") from None
    fmt = None
    elements = []  # [name, count, [(prop, type) or (prop, ('list', count_type, item_type))]]
    for ln, line in enumerate(lines[1:], start=2):
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        try:
            if parts[0] == "format":
                fmt = parts[1]
            elif parts[0] == "element":
                elements.append([parts[1], int(parts[2]), []])
            elif parts[0] == "property":
                if not elements:
                    raise ValueError
                if parts[1] == "list":
                    elements[-1][2].append((parts[4], ("list", _PLY_TYPES[parts[2]], _PLY_TYPES[parts[3]])))
                else:
                    elements[-1][2].append((parts[2], _PLY_TYPES[parts[1]]))
            else:
                raise ValueError
        except (ValueError, IndexError, KeyError):
            raise FormatError(f"PLY file {str(p)!r}, header line {ln}: cannot parse {line.strip()[:60]!r}") from None
    if fmt not in ("binary_little_endian", "binary_big_endian", "ascii"):
        raise FormatError(f"PLY file {str(p)!r} has unsupported format {fmt!r}")
    return fmt, elements, nl + 1


def _read_binary(p, data, pos, fmt, elements):
    bo = "<" if fmt == "binary_little_endian" else ">"
    out = {}
    for name, count, props in elements:
        lists = [pr for pr in props if isinstance(pr[1], tuple)]
        if not lists:
            dt = np.dtype([(pn, bo + t) for pn, t in props])
            need = dt.itemsize * count
            if len(data) - pos < need:
                raise FormatError(f"PLY file {str(p)!r} is truncated in element {name!r}")
            out[name] = np.frombuffer(data, dtype=dt, count=count, offset=pos)
            pos += need
            continue
        if len(props) != 1:
            raise FormatError(f"PLY file {str(p)!r}: element {name!r} mixes list and scalar properties (unsupported)")
        pn, (_, ct, it) = props[0]
        if count == 0:
            out[name] = np.zeros((0, 3), dtype=np.int32)
            continue
        cdt, idt = np.dtype(bo + ct), np.dtype(bo + it)
        if len(data) - pos < cdt.itemsize:
            raise FormatError(f"PLY file {str(p)!r} is truncated in element {name!r}")
        k = int(np.frombuffer(data, dtype=cdt, count=1, offset=pos)[0])
        dt = np.dtype([("n", cdt), ("idx", idt, (k,))])
        need = dt.itemsize * count
        if len(data) - pos < need:
            raise FormatError(f"PLY file {str(p)!r} is truncated in element {name!r}")
        rec = np.frombuffer(data, dtype=dt, count=count, offset=pos)
        if (rec["n"] != k).any():
            raise FormatError(f"PLY file {str(p)!r}: faces with different vertex counts are not supported")
        out[name] = rec["idx"].astype(np.int32)
        pos += need
    return out


def _read_ascii(p, data, pos, elements):
    tokens = data[pos:].split()
    i = 0
    out = {}
    try:
        for name, count, props in elements:
            lists = [pr for pr in props if isinstance(pr[1], tuple)]
            if not lists:
                m = len(props)
                vals = np.array(tokens[i:i + m * count], dtype=np.float64)
                if vals.size != m * count:
                    raise FormatError(f"PLY file {str(p)!r} is truncated in element {name!r}")
                i += m * count
                rec = np.empty(count, dtype=np.dtype([(pn, t) for pn, t in props]))
                vals = vals.reshape(count, m)
                for j, (pn, _) in enumerate(props):
                    rec[pn] = vals[:, j]
                out[name] = rec
                continue
            if len(props) != 1:
                raise FormatError(f"PLY file {str(p)!r}: element {name!r} mixes list and scalar properties")
            rows = []
            for _ in range(count):
                k = int(tokens[i])
                rows.append([int(t) for t in tokens[i + 1:i + 1 + k]])
                i += 1 + k
            if len({len(r) for r in rows}) > 1 or any(len(r) < 3 for r in rows):
                raise FormatError(f"PLY file {str(p)!r}: faces with different vertex counts are not supported")
            out[name] = np.array(rows, dtype=np.int32).reshape(count, -1 if count else 3)
    except (IndexError, ValueError):
        raise FormatError(f"PLY file {str(p)!r} is truncated or has a malformed ascii body") from None
    return out


def read_ply(path: str | os.PathLike) -> PlyData:
    """Read a PLY file written by :func:`write_ply` (or any simple PLY with x/y/z vertices).

    Parameters
    ----------
    path : str or os.PathLike
        A binary (little- or big-endian) or ascii PLY with scalar vertex properties and at most one list
        property per face.

    Returns
    -------
    PlyData
        ``points`` (N, 3) float32, ``colors`` (N, 3) uint8 or None, ``normals`` (N, 3) float32 or None,
        ``faces`` (F, K) int32 or None (all faces with the same vertex count K).

    Raises
    ------
    FormatError
        For missing, truncated or unsupported files, vertices without x/y/z, or face indices out of range.
    """
    p, data = read_bytes(path, "PLY file")
    fmt, elements, pos = _parse_header(p, data)
    if fmt == "ascii":
        out = _read_ascii(p, data, pos, elements)
    else:
        out = _read_binary(p, data, pos, fmt, elements)
    if "vertex" not in out:
        raise FormatError(f"PLY file {str(p)!r} has no vertex element")
    v = out["vertex"]
    names = v.dtype.names or ()
    if not all(k in names for k in ("x", "y", "z")):
        raise FormatError(f"PLY file {str(p)!r}: vertices lack x, y, z properties")
    pts = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float32)
    cols = nrm = None
    if all(k in names for k in ("red", "green", "blue")):
        cols = np.stack([v["red"], v["green"], v["blue"]], axis=1).astype(np.uint8)
    if all(k in names for k in ("nx", "ny", "nz")):
        nrm = np.stack([v["nx"], v["ny"], v["nz"]], axis=1).astype(np.float32)
    faces = out.get("face")
    if faces is not None and faces.size and (faces.min() < 0 or faces.max() >= len(pts)):
        raise FormatError(f"PLY file {str(p)!r}: face indices out of range for {len(pts)} vertices")
    return PlyData(np.ascontiguousarray(pts), cols, nrm, faces)
