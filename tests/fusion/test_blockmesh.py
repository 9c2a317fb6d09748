"""Marching cubes over the TSDF blocks (TSDFVolume.extract_mesh): against a dense scikit-image reference, closed
and consistently wound surfaces across block borders (also with ambiguous faces), exact zeros, unobserved
voxels, thread counts."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from stereo.fusion.mesh import compact, edge_keys, marching_cubes_grid, merge_by_key
from stereo.fusion.synthetic import orbit_cameras, sphere_depth
from stereo.fusion.tsdf import BLOCK, TSDFVolume

VOX = 0.02


def _field_volume(block_lo, block_hi, field, weight=None):
    """A volume whose blocks ``block_lo .. block_hi`` (inclusive, block coordinates) hold ``field(ijk)`` (voxel
    indices (N, 3) -> TSDF (N,)) with weight 1 (or ``weight(ijk)``)."""
    g = np.stack(np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(block_lo, block_hi)], indexing="ij"), -1)
    coords = g.reshape(-1, 3).astype(np.int32)
    n = coords.shape[0]
    vol = TSDFVolume(voxel_size=VOX, trunc=4 * VOX, initial_blocks=n)
    vol.coords[:n] = coords
    vol._n_used[0] = n
    vol._alloc_table(vol.vals.shape[0])
    ijk = _voxel_indices(vol)
    vol.tsdf[:n] = np.asarray(field(ijk), np.float32).reshape(n, -1)
    vol.weight[:n] = 1.0 if weight is None else np.asarray(weight(ijk), np.float32).reshape(n, -1)
    return vol


def _voxel_indices(vol):
    """Global voxel indices (N * 512, 3) of the allocated voxels, in pool order."""
    a, b, c = np.meshgrid(np.arange(BLOCK), np.arange(BLOCK), np.arange(BLOCK), indexing="ij")
    local = np.stack([a.ravel(), b.ravel(), c.ravel()], 1)
    return (vol.coords[: vol.n_blocks, None, :] * BLOCK + local[None]).reshape(-1, 3)


def _dense(vol, min_weight=0.0):
    """Dense TSDF (1 where unobserved) and observed mask over the allocated blocks plus one voxel, and the
    index of its first voxel."""
    ijk = _voxel_indices(vol)
    lo = ijk.min(0)
    shape = ijk.max(0) - lo + 2
    t = np.ones(shape, np.float32)
    w = np.zeros(shape, np.float32)
    i = ijk - lo
    t[i[:, 0], i[:, 1], i[:, 2]] = vol.tsdf[: vol.n_blocks].ravel()
    w[i[:, 0], i[:, 1], i[:, 2]] = vol.weight[: vol.n_blocks].ravel()
    valid = w > min_weight
    return np.where(valid, t, np.float32(1.0)), valid, lo


def _skimage_reference(vol, min_weight=0.0):
    """The former meshing path: scikit-image marching cubes (Lewiner) on a dense copy, triangles with a vertex on
    an edge touching an unobserved voxel dropped, vertices merged by grid edge. Vertices in voxel units."""
    t, valid, lo = _dense(vol, min_weight)
    v, f = marching_cubes_grid(t, valid)
    v, f = merge_by_key(v, f, edge_keys(v))
    v, f, _ = compact(v, f)
    return v + lo, f


def _crossed_edges(vol):
    """Independent truth: the zero crossing of every observed voxel edge whose ends are on either side of 0
    (inside = TSDF < 0), by linear interpolation, in voxel units; only crossings at a cube of an allocated
    block (its smallest corner allocated)."""
    t, valid, lo = _dense(vol)
    alloc = np.zeros_like(valid)
    ijk = _voxel_indices(vol) - lo
    alloc[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
    out = []
    for ax in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[ax] = slice(0, -1)
        b[ax] = slice(1, None)
        ta, tb = t[tuple(a)].astype(np.float64), t[tuple(b)].astype(np.float64)
        ok = valid[tuple(a)] & valid[tuple(b)] & ((ta < 0) != (tb < 0)) & alloc[tuple(a)]
        p = np.argwhere(ok).astype(np.float64)
        p[:, ax] += ta[ok] / (ta[ok] - tb[ok])
        out.append(p)
    return np.concatenate(out) + lo


def _match(a, b, tol):
    """Whether the point sets ``a`` and ``b`` (voxel units) are equal within ``tol``, matched by grid edge."""
    if a.shape != b.shape:
        return False
    k = edge_keys(np.concatenate([a, b]))
    ka, kb = k[: len(a)], k[len(a):]
    ia, ib = np.argsort(ka), np.argsort(kb)
    return bool(np.array_equal(ka[ia], kb[ib]) and np.abs(a[ia] - b[ib]).max() < tol)


def _edges(faces):
    """Directed edges (F * 3, 2) of the triangles."""
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


def _assert_closed_and_oriented(faces):
    """Every undirected edge in exactly two triangles, every directed edge in one (consistent winding)."""
    e = _edges(faces)
    _, cnt = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    assert (cnt == 2).all(), f"{(cnt != 2).sum()} edges not shared by exactly two triangles"
    _, dcnt = np.unique(e, axis=0, return_counts=True)
    assert (dcnt == 1).all(), "inconsistent winding"


def _sphere_field(centre, radius):
    return lambda ijk: np.clip((np.linalg.norm(ijk * VOX - centre, axis=1) - radius) / (4 * VOX), -1, 1)


def test_sphere_field_matches_the_skimage_path_and_is_closed():
    centre, radius = np.array([0.013, -0.021, 0.007]), 0.23  # 12 voxels: crosses many block borders
    vol = _field_volume((-3, -3, -3), (2, 2, 2), _sphere_field(centre, radius))
    m = vol.extract_mesh()
    V = m.vertices.astype(np.float64) / VOX
    rv, rf = _skimage_reference(vol)
    # the same vertices (float32 rounding apart), the same number of triangles, both closed spheres
    assert _match(V, rv, 1e-4)
    assert _match(V, _crossed_edges(vol), 1e-4)
    assert m.n_faces == len(rf)
    _assert_closed_and_oriented(m.faces)
    n_edges = len(_edges(m.faces)) // 2
    assert m.n_vertices - n_edges + m.n_faces == 2  # Euler characteristic of a sphere
    # the same surface: area and enclosed volume within 0.5% of the reference mesh's
    def area_volume(v, f):
        a, b, c = (v[f[:, k]] for k in range(3))
        return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum(), np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6
    (a0, v0), (a1, v1) = area_volume(V, m.faces), area_volume(rv, rf)
    assert abs(a0 / a1 - 1) < 5e-3 and abs(v0 / v1 - 1) < 5e-3
    assert abs(v0 * VOX ** 3 / (4 / 3 * np.pi * radius ** 3) - 1) < 0.02
    # outward winding and normals
    P = m.vertices - centre
    fn = np.cross(V[m.faces[:, 1]] - V[m.faces[:, 0]], V[m.faces[:, 2]] - V[m.faces[:, 0]])
    assert ((fn * P[m.faces[:, 0]]).sum(1) > 0).all()
    np.testing.assert_allclose((m.normals * P).sum(1) / np.linalg.norm(P, axis=1), 1.0, atol=0.02)


def test_random_field_with_ambiguous_faces_is_closed_across_block_borders():
    rng = np.random.default_rng(5)
    lo, hi = np.array([-2, -1, -1]), np.array([1, 1, 0])
    shape = (hi - lo + 1) * BLOCK
    noise = rng.uniform(-1, 1, shape).astype(np.float32)
    # outside on the outer layer of the allocated region: every contour closes inside it
    edge = np.zeros(shape, bool)
    edge[[0, -1]] = edge[:, [0, -1]] = edge[:, :, [0, -1]] = True
    noise[edge] = 0.5

    def field(ijk):
        i = ijk - lo * BLOCK
        return noise[i[:, 0], i[:, 1], i[:, 2]]

    vol = _field_volume(lo, hi, field)
    m = vol.extract_mesh()
    assert m.n_faces > 10000
    _assert_closed_and_oriented(m.faces)
    V = m.vertices.astype(np.float64) / VOX
    # one vertex per crossed edge, shared by all its cubes; plus centre vertices of polygons that cross a face
    # twice, each inside its cube
    on_edge = (np.abs(V - np.round(V)) < 1e-4).sum(1) >= 2
    assert _match(V[on_edge], _crossed_edges(vol), 1e-4)
    centre = V[~on_edge]
    assert 0 < len(centre) < 0.05 * m.n_vertices
    assert (np.floor(centre).max(0) - np.floor(centre).min(0) >= 0).all()
    assert len(np.unique(m.vertices, axis=0)) == m.n_vertices
    # faces spanning two blocks exist (the closure above is tested across block borders)
    blk = np.floor_divide(np.floor(V[m.faces] + 1e-9).astype(int), BLOCK)
    assert (blk.min(1) != blk.max(1)).any(1).sum() > 1000
    # the skimage path (Lewiner: a different ambiguity resolution) has about as many triangles
    rv, rf = _skimage_reference(vol)
    assert abs(len(rf) / m.n_faces - 1) < 0.05
    # a tenth of the voxels unobserved: an open surface, still edge-manifold and consistently wound, vertices
    # finite and on observed edges (or centres)
    seen = rng.uniform(size=shape) > 0.1
    vol2 = _field_volume(lo, hi, field, lambda ijk: seen[tuple((ijk - lo * BLOCK).T)].astype(np.float32))
    m2 = vol2.extract_mesh()
    V2 = m2.vertices.astype(np.float64) / VOX
    assert np.isfinite(V2).all() and m2.n_faces > 5000
    e = _edges(m2.faces)
    _, cnt = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    assert cnt.max() == 2 and len(np.unique(e, axis=0)) == len(e)
    on_edge = (np.abs(V2 - np.round(V2)) < 1e-4).sum(1) >= 2
    assert np.isin(edge_keys(np.concatenate([V2[on_edge], _crossed_edges(vol2)]))[: on_edge.sum()],
                   edge_keys(np.concatenate([V2[on_edge], _crossed_edges(vol2)]))[on_edge.sum():]).all()


def test_plane_through_voxels_with_exact_zeros():
    k0 = 3  # the plane z = 3 voxels: TSDF exactly 0 on a layer of voxels

    def field(ijk):
        return np.clip((ijk[:, 2] - k0) / 4.0, -1, 1)

    def weight(ijk):  # observed where i >= -6
        return (ijk[:, 0] >= -6).astype(np.float32)

    vol = _field_volume((-1, -1, -1), (1, 0, 1), field, weight)
    m = vol.extract_mesh()
    V = m.vertices.astype(np.float64) / VOX
    assert m.n_faces > 0 and np.abs(V[:, 2] - k0).max() < 1e-5
    # the lattice points of the observed part of the plane, each once; two triangles per lattice square
    i_lo, i_hi, j_lo, j_hi = -6, 2 * BLOCK - 1, -BLOCK, BLOCK - 1
    assert m.n_vertices == len(np.unique(m.vertices, axis=0)) == (i_hi - i_lo + 1) * (j_hi - j_lo + 1)
    assert m.n_faces == 2 * (i_hi - i_lo) * (j_hi - j_lo)
    fn = np.cross(V[m.faces[:, 1]] - V[m.faces[:, 0]], V[m.faces[:, 2]] - V[m.faces[:, 0]])
    assert (fn[:, 2] > 0).all()  # facing +z, the outside (TSDF > 0)
    np.testing.assert_allclose(0.5 * fn[:, 2].sum(), (i_hi - i_lo) * (j_hi - j_lo))


def test_unobserved_voxels_drop_only_their_triangles():
    centre, radius = np.array([0.0, 0.0, 0.0]), 0.19
    ok = lambda ijk: ((ijk[:, 0] < 4) | (ijk[:, 1] < 0)).astype(np.float32) * 3.0  # a quarter above x = 4 unseen
    vol = _field_volume((-2, -2, -2), (1, 1, 1), _sphere_field(centre, radius), ok)
    m = vol.extract_mesh()
    V = m.vertices.astype(np.float64) / VOX
    # every vertex on an edge with both ends observed: x < 4 or y < 0 at both ends
    lo_end = np.floor(V + 1e-7)
    hi_end = np.ceil(V - 1e-7)
    assert (((lo_end[:, 0] < 4) | (lo_end[:, 1] < 0)) & ((hi_end[:, 0] < 4) | (hi_end[:, 1] < 0))).all()
    full = _field_volume((-2, -2, -2), (1, 1, 1), _sphere_field(centre, radius)).extract_mesh()
    assert 0.6 * full.n_faces < m.n_faces < 0.9 * full.n_faces
    # min_weight: weights 3 count as unobserved at min_weight 3, the whole field at 2
    assert vol.extract_mesh(min_weight=3.0).n_faces == 0
    assert vol.extract_mesh(min_weight=2.0).n_faces == m.n_faces


def test_fused_sphere_like_the_skimage_path_and_thread_count_independent():
    cams = orbit_cameras(8, radius=2.0, width=160, height=120)
    vol = TSDFVolume(voxel_size=VOX, trunc=4 * VOX)
    for cam in cams:
        vol.integrate(sphere_depth(cam, [0.05, -0.03, 0.02], 0.5), cam, color=np.full((120, 160, 3), 90.0))
    m = vol.extract_mesh()
    V = m.vertices.astype(np.float64) / VOX
    rv, rf = _skimage_reference(vol)
    # the poles are unobserved: where the surface ends, the triangulations keep slightly different triangles
    ce = _crossed_edges(vol)
    k = edge_keys(np.concatenate([V, rv, ce]))
    kv, kr, kc = k[: len(V)], k[len(V): len(V) + len(rv)], k[len(V) + len(rv):]
    assert np.isin(kv, kc).all() and len(np.unique(kv)) == len(kv)
    assert np.isin(kr, kv).mean() > 0.999
    assert abs(m.n_faces / len(rf) - 1) < 5e-3
    e = _edges(m.faces)
    _, cnt = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    assert cnt.max() == 2 and (cnt == 1).mean() < 0.01  # a manifold with a boundary at the poles only
    assert len(np.unique(e, axis=0)) == len(e)
    assert (m.colors == 90).all()
    n0 = numba.get_num_threads()
    try:
        runs = []
        for k in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
            numba.set_num_threads(k)
            runs.append(vol.extract_mesh())
    finally:
        numba.set_num_threads(n0)
    for r in runs[1:]:
        for name in ("vertices", "faces", "colors", "normals"):
            np.testing.assert_array_equal(getattr(r, name), getattr(runs[0], name))


@pytest.mark.parametrize("n_blocks", [1, 2])
def test_tiny_volumes(n_blocks):
    # a sphere of 2 voxels inside one block (or across two): closed
    centre = np.array([4.3 * n_blocks, 4.1, 3.9]) * VOX
    vol = _field_volume((0, 0, 0), (n_blocks - 1, 0, 0), _sphere_field(centre, 2.2 * VOX))
    m = vol.extract_mesh()
    assert m.n_faces > 8
    _assert_closed_and_oriented(m.faces)
