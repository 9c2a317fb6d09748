"""Numba kernels of marching cubes over the allocated blocks of the TSDF volume (see
:meth:`stereo.fusion.tsdf.TSDFVolume.extract_mesh`); storage as in :mod:`stereo.fusion._tsdf_nb`.

Lorensen & Cline, "Marching cubes: a high resolution 3D surface construction algorithm", SIGGRAPH 1987: one
vertex per grid edge whose ends lie on either side of the zero level (linear interpolation), polygons per
cube. The face ambiguity is resolved by the asymptotic decider (Nielson & Hamann, "The asymptotic decider:
resolving the ambiguity in marching cubes", Visualization 1991): the two inside corners of a face are joined
when the bilinear interpolant is inside at its saddle point. The decision depends only on the face's four
samples, so the two cubes that share a face draw the same contour on it and the surface has no cracks, also
across block borders. There is no transcribed case table: each cube's polygons are found by walking the contour
segments of its six faces (:func:`case_tables` caches the result for the unambiguous patterns), then
triangulated as fans; a polygon that crosses an ambiguous face twice is fanned around a centre vertex instead,
so that no triangle lies in a cube face (the neighbouring cube would have the same one).

A cube is the one whose smallest corner is voxel ``(i, j, k)``; it is meshed when that voxel's block is
allocated. Corners count as inside when observed (weight > ``min_weight``) with TSDF < 0; an unobserved corner
counts as outside with value 1 (as in a dense grid filled with 1), and a triangle is kept only when each of its
vertices lies on an edge with both ends observed. A vertex lies on the edge owned by the edge's lower voxel;
where the outside end of a crossed edge is exactly 0, the vertex is that voxel itself (one shared "corner
vertex"), so no zero-length edges appear.

Per voxel ``mask`` bits 0-2: it owns a vertex on its +i / +j / +k edge; bit 3: a corner vertex. The id of a
voxel's vertex in slot ``s`` is ``voff[block] + pre[block, voxel] + (number of lower set bits of mask)``.

The kernels are serial over a range of blocks and write only to the rows of those blocks; the caller runs
them on two threads over two halves (:func:`stereo._parallel.row_threads`): results do not depend on the
thread count.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from stereo._config import JIT

from ._tsdf_nb import _lookup

B = 8
B3 = B * B * B


def _cube_tables():
    """Corner, edge and face numbering of a cube (computed, so there is no table to get wrong).

    Corner ``c`` sits at offset ``(c & 1, (c >> 1) & 1, (c >> 2) & 1)``. Edge ``e`` runs along axis ``e // 4``
    from corner ``EDGE_LO[e]`` to ``EDGE_HI[e]``. ``FACE_CORNERS[f]`` lists the four corners of face ``f``
    counter-clockwise seen from outside the cube, ``FACE_EDGES[f, s]`` the edge from corner ``s`` to corner
    ``s + 1`` of that list.
    """
    lo, hi = [], []
    for ax in range(3):
        for c in range(8):
            if not (c >> ax) & 1:
                lo.append(c)
                hi.append(c | (1 << ax))
    edge_of = {frozenset((a, b)): e for e, (a, b) in enumerate(zip(lo, hi))}
    fc, fe = [], []
    for ax in range(3):
        u, w = (ax + 1) % 3, (ax + 2) % 3  # u x w = +ax (right-handed)
        for side in range(2):
            ring = [(side << ax) | (du << u) | (dw << w) for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1))]
            if side == 0:  # outward normal -ax: reverse to stay counter-clockwise seen from outside
                ring = ring[::-1]
            fc.append(ring)
            fe.append([edge_of[frozenset((ring[s], ring[(s + 1) % 4]))] for s in range(4)])
    return (np.array(lo, np.int64), np.array(hi, np.int64), np.array(fc, np.int64), np.array(fe, np.int64))


EDGE_LO, EDGE_HI, FACE_CORNERS, FACE_EDGES = _cube_tables()



@nb.njit(**JIT)
def block_neighbours(keys, vals, coords, nbr, q0, q1):
    """``nbr[q, o]``: pool index of the block at ``coords[q] + (dx, dy, dz)``, ``o = (dx + 1) + 3 (dy + 1) +
    9 (dz + 1)`` for offsets in -1..1 (-1 where absent; ``nbr[q, 13] = q``), for blocks ``q0 <= q < q1``."""
    for q in range(q0, q1):
        for o in range(27):
            if o == 13:
                nbr[q, o] = q
            else:
                nbr[q, o] = _lookup(keys, vals, coords[q, 0] + o % 3 - 1, coords[q, 1] + (o // 3) % 3 - 1,
                                    coords[q, 2] + o // 9 - 1)


@nb.njit(**JIT)
def _locate(nbr, q, x, y, z):
    """(pool index, local index) of voxel ``(x, y, z)`` counted from block ``q``'s first voxel (each in -8..15);
    pool index -1 when that block is absent."""
    o = ((x >> 3) + 1) + 3 * ((y >> 3) + 1) + 9 * ((z >> 3) + 1)
    return nbr[q, o], ((x & 7) * B + (y & 7)) * B + (z & 7)


@nb.njit(**JIT)
def _gather(nbr, q, tsdf, weight, lo, gt, gw):
    """TSDF and weights of the voxels ``lo .. lo + side - 1`` (each axis, from block ``q``'s first voxel, within
    -8..15) into the cubes ``gt``, ``gw`` of that side; absent blocks give TSDF 1 and weight 0."""
    s = gt.shape[0]
    for ox in range(-1, 2):
        xa = max(lo, ox * B)
        xb = min(lo + s, ox * B + B)
        for oy in range(-1, 2):
            ya = max(lo, oy * B)
            yb = min(lo + s, oy * B + B)
            for oz in range(-1, 2):
                za = max(lo, oz * B)
                zb = min(lo + s, oz * B + B)
                if xa >= xb or ya >= yb or za >= zb:
                    continue
                bi = nbr[q, (ox + 1) + 3 * (oy + 1) + 9 * (oz + 1)]
                for x in range(xa, xb):
                    for y in range(ya, yb):
                        base = ((x - ox * B) * B + (y - oy * B)) * B - oz * B
                        if bi >= 0:
                            for z in range(za, zb):
                                gt[x - lo, y - lo, z - lo] = tsdf[bi, base + z]
                                gw[x - lo, y - lo, z - lo] = weight[bi, base + z]
                        else:
                            for z in range(za, zb):
                                gt[x - lo, y - lo, z - lo] = 1.0
                                gw[x - lo, y - lo, z - lo] = 0.0


@nb.njit(**JIT)
def _inside_bits(gt, gw, a, b, c, min_weight):
    """Of the cube at ``(a, b, c)`` of the gathered grid: the bits of its observed inside corners (bit ``k`` =
    corner ``k``), and whether all its corners are observed and none is exactly 0."""
    ins = 0
    good = True
    for k in range(8):
        x = a + (k & 1)
        y = b + ((k >> 1) & 1)
        z = c + ((k >> 2) & 1)
        if gw[x, y, z] > min_weight:
            if gt[x, y, z] < 0.0:
                ins |= 1 << k
            elif gt[x, y, z] == 0.0:
                good = False
        else:
            good = False
    return ins, good


@nb.njit(**JIT)
def _cube(gt, gw, a, b, c, min_weight, ins, vv, wk, tri, cen):
    """Triangles of the cube with smallest corner ``(a, b, c)`` of the gathered grid, whose inside corners are the
    bits of ``ins`` (neither 0 nor 255); returns their number and the number of centre vertices they use.

    The triangles go to ``tri`` (up to 12 rows) as vertex keys, counter-clockwise seen from outside: key
    ``e`` < 12 = the vertex on cube edge ``e``, ``12 + k`` = the corner vertex at corner ``k``, ``20 + j`` = centre
    vertex ``j`` of this cube, the mean of the vertices listed in ``cen[j, 1:1 + cen[j, 0]]`` (keys; the
    polygon's vertices on observed edges). A polygon
    is a fan from one of its vertices, except when every vertex has a face the polygon crosses twice (two
    segments on an ambiguous face): a fan would then put a triangle into that face, which the neighbouring
    cube shares, so such a polygon is a fan around a centre vertex instead. ``vv`` (8,) float64 and ``wk``
    (6, 12) int64 are scratch."""
    nxt = wk[0]
    loop = wk[1]
    key = wk[2]
    fof = wk[3]   # face of the contour segment that starts at each edge
    eok = wk[4]   # both ends of the edge observed
    vis = wk[5]   # segments of the current polygon on each face
    for k in range(8):
        x = a + (k & 1)
        y = b + ((k >> 1) & 1)
        z = c + ((k >> 2) & 1)
        vv[k] = gt[x, y, z] if gw[x, y, z] > min_weight else 1.0
    for e in range(12):
        nxt[e] = -1
        lo = EDGE_LO[e]
        hi = EDGE_HI[e]
        if ((ins >> lo) & 1) == ((ins >> hi) & 1):
            continue
        x0 = a + (lo & 1)
        y0 = b + ((lo >> 1) & 1)
        z0 = c + ((lo >> 2) & 1)
        x1 = a + (hi & 1)
        y1 = b + ((hi >> 1) & 1)
        z1 = c + ((hi >> 2) & 1)
        eok[e] = 1 if (gw[x0, y0, z0] > min_weight and gw[x1, y1, z1] > min_weight) else 0
        out = hi if (ins >> lo) & 1 else lo
        key[e] = 12 + out if vv[out] == 0.0 else e  # the surface passes through the outside corner itself
    # oriented contour segments of the six faces: the polygon's next edge after each crossed edge
    for f in range(6):
        n_enter = 0
        s_enter = 0
        s_exit = 0
        for s in range(4):
            i0 = (ins >> FACE_CORNERS[f, s]) & 1
            i1 = (ins >> FACE_CORNERS[f, (s + 1) & 3]) & 1
            if i0 == 0 and i1 == 1:
                n_enter += 1
                s_enter = s
            elif i0 == 1 and i1 == 0:
                s_exit = s
        if n_enter == 1:
            nxt[FACE_EDGES[f, s_enter]] = FACE_EDGES[f, s_exit]
            fof[FACE_EDGES[f, s_enter]] = f
        elif n_enter == 2:
            # alternating face: asymptotic decider on the products of the diagonal samples
            if (ins >> FACE_CORNERS[f, 0]) & 1:
                p_in = vv[FACE_CORNERS[f, 0]] * vv[FACE_CORNERS[f, 2]]
                p_out = vv[FACE_CORNERS[f, 1]] * vv[FACE_CORNERS[f, 3]]
            else:
                p_in = vv[FACE_CORNERS[f, 1]] * vv[FACE_CORNERS[f, 3]]
                p_out = vv[FACE_CORNERS[f, 0]] * vv[FACE_CORNERS[f, 2]]
            step = 3 if p_in > p_out else 1  # inside corners joined: the segments cut off the outside ones
            for s in range(4):
                i0 = (ins >> FACE_CORNERS[f, s]) & 1
                i1 = (ins >> FACE_CORNERS[f, (s + 1) & 3]) & 1
                if i0 == 0 and i1 == 1:
                    nxt[FACE_EDGES[f, s]] = FACE_EDGES[f, (s + step) & 3]
                    fof[FACE_EDGES[f, s]] = f
    nt = 0
    nc = 0
    for e0 in range(12):
        if nxt[e0] < 0 or nxt[e0] == 99:
            continue
        n = 0
        e = e0
        for f in range(6):
            vis[f] = 0
        while nxt[e] != 99:
            loop[n] = e
            n += 1
            vis[fof[e]] += 1
            en = nxt[e]
            nxt[e] = 99  # visited
            if en < 0:  # cannot happen for a closed contour; stops the walk rather than read out of bounds
                break
            e = en
        # the fan's apex: a vertex whose two faces the polygon crosses once (any vertex when no face is crossed
        # twice: then the one after the first vertex on an unobserved edge, so that a single such vertex costs
        # one triangle only)
        twice = False
        for f in range(6):
            if vis[f] > 1:
                twice = True
        st = -1
        if twice:
            for p in range(n):
                if vis[fof[loop[p]]] == 1 and vis[fof[loop[(p + n - 1) % n]]] == 1:
                    st = p
                    break
        else:
            st = 0
            for p in range(n):
                if eok[loop[p]] == 0:
                    st = (p + 1) % n
                    break
        if st >= 0:
            for p in range(1, n - 1):
                ea = loop[st]
                eb = loop[(st + p) % n]
                ec = loop[(st + p + 1) % n]
                if eok[ea] == 0 or eok[eb] == 0 or eok[ec] == 0:
                    continue
                if key[ea] == key[eb] or key[eb] == key[ec] or key[ea] == key[ec]:
                    continue
                tri[nt, 0] = key[ea]
                tri[nt, 1] = key[eb]
                tri[nt, 2] = key[ec]
                nt += 1
        else:
            used = False
            for p in range(n):
                eb = loop[p]
                ec = loop[(p + 1) % n]
                if eok[eb] == 0 or eok[ec] == 0 or key[eb] == key[ec]:
                    continue
                tri[nt, 0] = 20 + nc
                tri[nt, 1] = key[eb]
                tri[nt, 2] = key[ec]
                nt += 1
                used = True
            if used:  # the centre of the polygon's vertices that exist (on observed edges)
                m = 0
                for p in range(n):
                    if eok[loop[p]] != 0:
                        m += 1
                        cen[nc, m] = key[loop[p]]
                cen[nc, 0] = m
                nc += 1
    return nt, nc


@nb.njit(**JIT)
def case_tables(tcount, ttri):
    """Triangles of each of the 256 inside-corner patterns when all corners are observed and none is exactly 0:
    ``tcount[ins]`` (-1 where a face is ambiguous, whose contour depends on the values) and the vertex keys
    ``ttri[ins, :tcount[ins]]`` as :func:`_cube` gives them."""
    gt = np.empty((2, 2, 2), np.float32)
    gw = np.ones((2, 2, 2), np.float32)
    vv = np.empty(8, np.float64)
    wk = np.empty((6, 12), np.int64)
    tri = np.empty((12, 3), np.int64)
    cen = np.empty((4, 13), np.int64)
    for ins in range(256):
        tcount[ins] = 0
        if ins == 0 or ins == 255:
            continue
        amb = False
        for f in range(6):
            n_change = 0
            for s in range(4):
                if ((ins >> FACE_CORNERS[f, s]) & 1) != ((ins >> FACE_CORNERS[f, (s + 1) & 3]) & 1):
                    n_change += 1
            if n_change == 4:
                amb = True
        if amb:
            tcount[ins] = -1
            continue
        for k in range(8):
            gt[k & 1, (k >> 1) & 1, (k >> 2) & 1] = -1.0 if (ins >> k) & 1 else 1.0
        n, _ = _cube(gt, gw, 0, 0, 0, 0.0, ins, vv, wk, tri, cen)
        tcount[ins] = n
        for r in range(n):
            for col in range(3):
                ttri[ins, r, col] = tri[r, col]


@nb.njit(**JIT)
def mesh_counts(tsdf, weight, nbr, min_weight, tcount, mask, vcnt, ccnt, ntri, fcnt, q0, q1):
    """Per voxel its vertex slots (``mask``, see the module docstring) and the triangles of its cube (``ntri``
    uint8); per block the number of vertices (``vcnt``, with the centre vertices), of centre vertices
    (``ccnt``; they follow the block's other vertices) and of triangles (``fcnt``).

    Works on rows along the third axis as bit masks (bit ``c`` = voxel ``c`` of the row): inside, observed, and
    observed with TSDF exactly 0. Cubes with all corners observed, none exactly 0 and no ambiguous face take
    their count from ``tcount`` (:func:`case_tables`). Blocks ``q0 <= q < q1``."""
    gt = np.empty((B + 1, B + 1, B + 1), np.float32)
    gw = np.empty((B + 1, B + 1, B + 1), np.float32)
    rin = np.zeros((B + 1, B + 1), np.int64)
    rob = np.zeros((B + 1, B + 1), np.int64)
    rze = np.zeros((B + 1, B + 1), np.int64)
    vv = np.empty(8, np.float64)
    wk = np.empty((6, 12), np.int64)
    tri = np.empty((12, 3), np.int64)
    cen = np.empty((4, 13), np.int64)
    for q in range(q0, q1):
        _gather(nbr, q, tsdf, weight, 0, gt, gw)
        ncen = 0
        for a in range(B + 1):
            for b in range(B + 1):
                ri = 0
                ro = 0
                rz = 0
                for c in range(B + 1):
                    if gw[a, b, c] > min_weight:
                        ro |= 1 << c
                        if gt[a, b, c] < 0.0:
                            ri |= 1 << c
                        elif gt[a, b, c] == 0.0:
                            rz |= 1 << c
                rin[a, b] = ri
                rob[a, b] = ro
                rze[a, b] = rz
        nv = 0
        nf = 0
        full = (1 << (B + 1)) - 1
        for a in range(B):
            for b in range(B):
                i00 = rin[a, b]
                i01 = rin[a, b + 1]
                i10 = rin[a + 1, b]
                i11 = rin[a + 1, b + 1]
                o00 = rob[a, b]
                z00 = rze[a, b]
                # crossed observed edges from the voxels of this row along +c, +b, +a; none where the outside end
                # is exactly 0 (the corner vertex takes its place)
                ec = (i00 ^ (i00 >> 1)) & o00 & (o00 >> 1) & ~((~i00 & z00) | (i00 & (z00 >> 1)))
                eb = (i00 ^ i01) & o00 & rob[a, b + 1] & ~((~i00 & z00) | (i00 & rze[a, b + 1]))
                ea = (i00 ^ i10) & o00 & rob[a + 1, b] & ~((~i00 & z00) | (i00 & rze[a + 1, b]))
                row = (a * B + b) * B
                for c in range(B):
                    m = ((ea >> c) & 1) | (((eb >> c) & 1) << 1) | (((ec >> c) & 1) << 2) | (((z00 >> c) & 1) << 3)
                    mask[q, row + c] = m
                    nv += (m & 1) + ((m >> 1) & 1) + ((m >> 2) & 1) + ((m >> 3) & 1)
                if ((i00 | i01 | i10 | i11) & full) == 0 or (i00 & i01 & i10 & i11 & full) == full:
                    for c in range(B):
                        ntri[q, row + c] = 0
                    continue
                good = (o00 & ~z00) & (rob[a, b + 1] & ~rze[a, b + 1]) & (rob[a + 1, b] & ~rze[a + 1, b]) \
                    & (rob[a + 1, b + 1] & ~rze[a + 1, b + 1])
                for c in range(B):
                    ins = (((i00 >> c) & 1) | (((i10 >> c) & 1) << 1) | (((i01 >> c) & 1) << 2)
                           | (((i11 >> c) & 1) << 3) | (((i00 >> (c + 1)) & 1) << 4) | (((i10 >> (c + 1)) & 1) << 5)
                           | (((i01 >> (c + 1)) & 1) << 6) | (((i11 >> (c + 1)) & 1) << 7))
                    k = tcount[ins]
                    if k < 0 or ((good >> c) & 3) != 3:
                        k = 0
                        if ins != 0 and ins != 255:
                            k, kc = _cube(gt, gw, a, b, c, min_weight, ins, vv, wk, tri, cen)
                            ncen += kc
                    ntri[q, row + c] = k
                    nf += k
        vcnt[q] = nv + ncen
        ccnt[q] = ncen
        fcnt[q] = nf


@nb.njit(**JIT)
def _trilinear_grid(gt, gw, px, py, pz):
    """Trilinear TSDF at ``(px, py, pz)`` in the gathered grid's index units; (value, all corners observed)."""
    x0 = int(math.floor(px))
    fx = px - x0
    y0 = int(math.floor(py))
    fy = py - y0
    z0 = int(math.floor(pz))
    fz = pz - z0
    for k in range(8):
        if not gw[x0 + (k & 1), y0 + ((k >> 1) & 1), z0 + ((k >> 2) & 1)] > 0.0:
            return 0.0, False
    c00 = gt[x0, y0, z0] * (1.0 - fz) + gt[x0, y0, z0 + 1] * fz
    c01 = gt[x0, y0 + 1, z0] * (1.0 - fz) + gt[x0, y0 + 1, z0 + 1] * fz
    c10 = gt[x0 + 1, y0, z0] * (1.0 - fz) + gt[x0 + 1, y0, z0 + 1] * fz
    c11 = gt[x0 + 1, y0 + 1, z0] * (1.0 - fz) + gt[x0 + 1, y0 + 1, z0 + 1] * fz
    return (c00 * (1.0 - fy) + c01 * fy) * (1.0 - fx) + (c10 * (1.0 - fy) + c11 * fy) * fx, True


@nb.njit(**JIT)
def place_vertices(tsdf, weight, color, coords, nbr, mask, voff, voxel, want_color, pre, verts, colors, normals,
                   q0, q1):
    """Per voxel the number of vertices of its block before it (``pre``); the vertices: world positions, colours
    (linear along the edge) and unit normals toward free space (central differences of the trilinear TSDF half
    a voxel either side, an axis left at 0 where a sample has an unobserved corner; 0 if all are). Blocks
    ``q0 <= q < q1``."""
    gt = np.empty((B + 3, B + 3, B + 3), np.float32)  # voxels -1 .. 9 of the block
    gw = np.empty((B + 3, B + 3, B + 3), np.float32)
    grad = np.empty(3, np.float64)
    for q in range(q0, q1):
        if voff[q + 1] == voff[q]:
            continue  # no vertex: pre[q] is never read
        _gather(nbr, q, tsdf, weight, -1, gt, gw)
        run = 0
        for a in range(B):
            for b in range(B):
                for c in range(B):
                    li = (a * B + b) * B + c
                    pre[q, li] = run
                    m = mask[q, li]
                    if m == 0:
                        continue
                    v = np.float64(gt[a + 1, b + 1, c + 1])
                    for s in range(4):
                        if not (m >> s) & 1:
                            continue
                        vid = voff[q] + run
                        run += 1
                        px = np.float64(a)
                        py = np.float64(b)
                        pz = np.float64(c)
                        if s < 3:
                            u = np.float64(gt[a + 1 + (s == 0), b + 1 + (s == 1), c + 1 + (s == 2)])
                            t = v / (v - u)
                            if s == 0:
                                px += t
                            elif s == 1:
                                py += t
                            else:
                                pz += t
                            if want_color:
                                bj, lj = _locate(nbr, q, a + (s == 0), b + (s == 1), c + (s == 2))
                                for ch in range(3):
                                    cv = (1.0 - t) * color[q, li, ch] + t * color[bj, lj, ch]
                                    colors[vid, ch] = np.uint8(min(255.0, cv + 0.5))
                        elif want_color:
                            for ch in range(3):
                                colors[vid, ch] = color[q, li, ch]
                        verts[vid, 0] = (coords[q, 0] * B + px) * voxel
                        verts[vid, 1] = (coords[q, 1] * B + py) * voxel
                        verts[vid, 2] = (coords[q, 2] * B + pz) * voxel
                        nn = 0.0
                        for ax in range(3):  # axes whose two samples have an unobserved corner stay 0
                            h0 = 0.5 if ax == 0 else 0.0
                            h1 = 0.5 if ax == 1 else 0.0
                            h2 = 0.5 if ax == 2 else 0.0
                            fp, okp = _trilinear_grid(gt, gw, px + 1.0 + h0, py + 1.0 + h1, pz + 1.0 + h2)
                            fm, okm = _trilinear_grid(gt, gw, px + 1.0 - h0, py + 1.0 - h1, pz + 1.0 - h2)
                            grad[ax] = fp - fm if (okp and okm) else 0.0
                            nn += grad[ax] * grad[ax]
                        nn = math.sqrt(nn)
                        for ax in range(3):
                            normals[vid, ax] = grad[ax] / nn if nn > 0.0 else 0.0


@nb.njit(**JIT)
def _key_vertex(nbr, q, a, b, c, kk, mask, pre, voff):
    """Vertex id of the edge or corner vertex key ``kk`` (< 20, see :func:`_cube`) of the cube at ``(a, b, c)``
    of block ``q``."""
    if kk < 12:  # edge vertex, owned by the edge's lower corner
        cn = EDGE_LO[kk]
        slot = kk // 4
    else:
        cn = kk - 12
        slot = 3
    bi, li = _locate(nbr, q, a + (cn & 1), b + ((cn >> 1) & 1), c + ((cn >> 2) & 1))
    m = mask[bi, li]
    n = 0
    for k in range(slot):
        n += (m >> k) & 1
    return voff[bi] + pre[bi, li] + n


@nb.njit(**JIT)
def fill_triangles(tsdf, weight, nbr, min_weight, tcount, ttri, mask, pre, voff, ccnt, ntri, foff, want_color,
                   faces, verts, colors, normals, q0, q1):
    """Write the triangles counted by :func:`mesh_counts` as vertex ids, block ``q``'s from row ``foff[q]``
    (from the case table where :func:`mesh_counts` used it), and the centre vertices (mean position, colour and
    normal of their polygon's vertices, the normal made unit). Blocks ``q0 <= q < q1``."""
    gt = np.empty((B + 1, B + 1, B + 1), np.float32)
    gw = np.empty((B + 1, B + 1, B + 1), np.float32)
    vv = np.empty(8, np.float64)
    wk = np.empty((6, 12), np.int64)
    tri = np.empty((12, 3), np.int64)
    cen = np.empty((4, 13), np.int64)
    cid = np.empty(4, np.int64)
    for q in range(q0, q1):
        if foff[q + 1] == foff[q]:
            continue
        _gather(nbr, q, tsdf, weight, 0, gt, gw)
        f0 = foff[q]
        c0 = voff[q + 1] - ccnt[q]
        for a in range(B):
            for b in range(B):
                for c in range(B):
                    if ntri[q, (a * B + b) * B + c] == 0:
                        continue
                    ins, good = _inside_bits(gt, gw, a, b, c, min_weight)
                    k = tcount[ins]
                    nc = 0
                    if good and k >= 0:
                        for r in range(k):
                            for col in range(3):
                                tri[r, col] = ttri[ins, r, col]
                    else:
                        k, nc = _cube(gt, gw, a, b, c, min_weight, ins, vv, wk, tri, cen)
                    for j in range(nc):
                        cid[j] = c0
                        c0 += 1
                        sx = 0.0
                        sy = 0.0
                        sz = 0.0
                        s0 = 0.0
                        s1 = 0.0
                        s2 = 0.0
                        n0 = 0.0
                        n1 = 0.0
                        n2 = 0.0
                        m = cen[j, 0]
                        for p in range(m):
                            v = _key_vertex(nbr, q, a, b, c, cen[j, 1 + p], mask, pre, voff)
                            sx += verts[v, 0]
                            sy += verts[v, 1]
                            sz += verts[v, 2]
                            n0 += normals[v, 0]
                            n1 += normals[v, 1]
                            n2 += normals[v, 2]
                            if want_color:
                                s0 += colors[v, 0]
                                s1 += colors[v, 1]
                                s2 += colors[v, 2]
                        verts[cid[j], 0] = sx / m
                        verts[cid[j], 1] = sy / m
                        verts[cid[j], 2] = sz / m
                        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
                        if nn > 0.0:
                            n0 /= nn
                            n1 /= nn
                            n2 /= nn
                        normals[cid[j], 0] = n0
                        normals[cid[j], 1] = n1
                        normals[cid[j], 2] = n2
                        if want_color:
                            colors[cid[j], 0] = np.uint8(s0 / m + 0.5)
                            colors[cid[j], 1] = np.uint8(s1 / m + 0.5)
                            colors[cid[j], 2] = np.uint8(s2 / m + 0.5)
                    for r in range(k):
                        for col in range(3):
                            kk = tri[r, col]
                            if kk >= 20:
                                faces[f0 + r, col] = cid[kk - 20]
                            else:
                                faces[f0 + r, col] = _key_vertex(nbr, q, a, b, c, kk, mask, pre, voff)
                    f0 += k
