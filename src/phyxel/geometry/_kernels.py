"""numba kernels for triangle meshes: a bounding-volume hierarchy and exact signed distance.

Arrays and scalars in, ``out=`` arrays written; no dataclasses cross this boundary. The
launcher is :class:`phyxel.geometry.mesh.MeshShape`.

Signed distance uses the closest point on the triangle soup (Ericson, "Real-Time Collision
Detection", 2005, §5.1.5) found through a median-split AABB tree, and takes its sign from the
angle-weighted pseudo-normal of the closest feature (face, edge or vertex), which is exact for
a closed, consistently oriented mesh (Bærentzen & Aanæs, "Signed distance computation using the
angle weighted pseudonormal", IEEE TVCG 2005).
"""

from __future__ import annotations

import math

import numpy as np

from phyxel._jit import njit, njit_parallel, prange

# closest-feature codes returned by closest_point_triangle
FEATURE_FACE = 0
FEATURE_VERTEX = 1  # + corner index 0..2
FEATURE_EDGE = 4  # + edge index 0..2, edge k joins corners k and (k + 1) % 3

_STACK_DEPTH = 128
_BLOCK = 64


@njit
def build_bvh(tri_lo, tri_hi, centroid, leaf_size, order, node_lo, node_hi, node_left,
              node_start, node_count):
    """Median-split AABB tree over triangles.

    tri_lo, tri_hi : (t, 3) float64, triangle bounding boxes [m]
    centroid : (t, 3) float64, triangle centroids [m]
    order : (t,) int64, out: triangle permutation; leaf ranges index into it
    node_lo, node_hi : (2t, 3) float64, out: node boxes [m]
    node_left : (2t,) int64, out: left child (right child is left + 1), -1 for a leaf
    node_start, node_count : (2t,) int64, out: leaf range in ``order``
    Returns the number of nodes used.
    """
    t = tri_lo.shape[0]
    for i in range(t):
        order[i] = i
    stack_node = np.empty(_STACK_DEPTH, np.int64)
    stack_start = np.empty(_STACK_DEPTH, np.int64)
    stack_end = np.empty(_STACK_DEPTH, np.int64)
    top = 0
    stack_node[0] = 0
    stack_start[0] = 0
    stack_end[0] = t
    top = 1
    used = 1
    while top > 0:
        top -= 1
        node = stack_node[top]
        s = stack_start[top]
        e = stack_end[top]
        # node box and centroid extent
        clo = np.full(3, np.inf)
        chi = np.full(3, -np.inf)
        for a in range(3):
            node_lo[node, a] = np.inf
            node_hi[node, a] = -np.inf
        for q in range(s, e):
            f = order[q]
            for a in range(3):
                node_lo[node, a] = min(node_lo[node, a], tri_lo[f, a])
                node_hi[node, a] = max(node_hi[node, a], tri_hi[f, a])
                clo[a] = min(clo[a], centroid[f, a])
                chi[a] = max(chi[a], centroid[f, a])
        if e - s <= leaf_size:
            node_left[node] = -1
            node_start[node] = s
            node_count[node] = e - s
            continue
        axis = 0
        for a in range(1, 3):
            if chi[a] - clo[a] > chi[axis] - clo[axis]:
                axis = a
        keys = np.empty(e - s)
        for q in range(s, e):
            keys[q - s] = centroid[order[q], axis]
        perm = np.argsort(keys, kind="mergesort")
        block = order[s:e].copy()
        for q in range(e - s):
            order[s + q] = block[perm[q]]
        mid = (s + e) // 2
        left = used
        used += 2
        node_left[node] = left
        node_start[node] = s
        node_count[node] = e - s
        stack_node[top] = left
        stack_start[top] = s
        stack_end[top] = mid
        top += 1
        stack_node[top] = left + 1
        stack_start[top] = mid
        stack_end[top] = e
        top += 1
    return used


@njit
def propagate_flips(order, predecessor, parity, flip):
    """Face orientation along a breadth-first tree: flip[c] = flip[pred[c]] xor parity[c].

    order : (t,) int32, breadth-first order; predecessor : (t,) int32, -9999 for roots
    parity : (t,) bool, True if face c is wound against its predecessor
    flip : (t,) bool, in/out
    """
    for q in range(order.shape[0]):
        c = order[q]
        p = predecessor[c]
        if p >= 0:
            flip[c] = flip[p] ^ parity[c]


@njit
def closest_point_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point on triangle abc to p and the feature it lies on (Ericson 2005, §5.1.5).

    Returns (qx, qy, qz, feature) with feature FEATURE_FACE, FEATURE_VERTEX + corner or
    FEATURE_EDGE + edge.
    """
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, FEATURE_VERTEX + 0
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, FEATURE_VERTEX + 1
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        den = d1 - d3
        v = d1 / den if den > 0.0 else 0.0
        return ax + v * abx, ay + v * aby, az + v * abz, FEATURE_EDGE + 0
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, FEATURE_VERTEX + 2
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        den = d2 - d6
        w = d2 / den if den > 0.0 else 0.0
        return ax + w * acx, ay + w * acy, az + w * acz, FEATURE_EDGE + 2
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        den = (d4 - d3) + (d5 - d6)
        w = (d4 - d3) / den if den > 0.0 else 0.0
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), FEATURE_EDGE + 1
    den = va + vb + vc
    if den <= 0.0:
        return ax, ay, az, FEATURE_VERTEX + 0
    v = vb / den
    w = vc / den
    return (ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w,
            FEATURE_FACE)


@njit
def _box_distance2(px, py, pz, lo, hi, node):
    dx = max(lo[node, 0] - px, 0.0, px - hi[node, 0])
    dy = max(lo[node, 1] - py, 0.0, py - hi[node, 1])
    dz = max(lo[node, 2] - pz, 0.0, pz - hi[node, 2])
    return dx * dx + dy * dy + dz * dz


@njit_parallel
def mesh_signed_distance(points, vertices, faces, face_normal, vertex_normal, edge_normal,
                         node_lo, node_hi, node_left, node_start, node_count, order,
                         out_distance, out_closest, out_face):
    """Exact signed distance from points to a closed triangle mesh.

    points : (m, 3) float64 [m]
    vertices : (v, 3) float64 [m]; faces : (t, 3) int64
    face_normal : (t, 3) float64, unit; vertex_normal : (v, 3) float64, angle-weighted
    pseudo-normals; edge_normal : (t, 3, 3) float64, pseudo-normal of edge k of face f
    node_* , order : the tree from :func:`build_bvh`
    out_distance : (m,) float64, out: signed distance, negative inside [m]
    out_closest : (m, 3) float64, out: closest surface point [m]
    out_face : (m,) int64, out: face holding the closest point
    """
    m = points.shape[0]
    block_count = (m + _BLOCK - 1) // _BLOCK
    for b in prange(block_count):
        stack = np.empty(_STACK_DEPTH, np.int64)
        stack_d = np.empty(_STACK_DEPTH)
        for i in range(b * _BLOCK, min(m, (b + 1) * _BLOCK)):
            px, py, pz = points[i, 0], points[i, 1], points[i, 2]
            best = np.inf
            best_face = -1
            best_feature = 0
            qx = qy = qz = 0.0
            top = 0
            stack[0] = 0
            stack_d[0] = _box_distance2(px, py, pz, node_lo, node_hi, 0)
            top = 1
            while top > 0:
                top -= 1
                node = stack[top]
                if stack_d[top] >= best:
                    continue
                left = node_left[node]
                if left < 0:
                    for q in range(node_start[node], node_start[node] + node_count[node]):
                        f = order[q]
                        a = faces[f, 0]
                        bb = faces[f, 1]
                        c = faces[f, 2]
                        cx, cy, cz, feature = closest_point_triangle(
                            px, py, pz,
                            vertices[a, 0], vertices[a, 1], vertices[a, 2],
                            vertices[bb, 0], vertices[bb, 1], vertices[bb, 2],
                            vertices[c, 0], vertices[c, 1], vertices[c, 2])
                        d2 = (px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2
                        if d2 < best:
                            best = d2
                            best_face = f
                            best_feature = feature
                            qx, qy, qz = cx, cy, cz
                    continue
                dl = _box_distance2(px, py, pz, node_lo, node_hi, left)
                dr = _box_distance2(px, py, pz, node_lo, node_hi, left + 1)
                # push the farther child first so the nearer one is visited next
                if dl <= dr:
                    if dr < best:
                        stack[top] = left + 1
                        stack_d[top] = dr
                        top += 1
                    if dl < best:
                        stack[top] = left
                        stack_d[top] = dl
                        top += 1
                else:
                    if dl < best:
                        stack[top] = left
                        stack_d[top] = dl
                        top += 1
                    if dr < best:
                        stack[top] = left + 1
                        stack_d[top] = dr
                        top += 1
            # sign from the pseudo-normal of the closest feature
            f = best_face
            if best_feature == FEATURE_FACE:
                nx, ny, nz = face_normal[f, 0], face_normal[f, 1], face_normal[f, 2]
            elif best_feature < FEATURE_EDGE:
                v = faces[f, best_feature - FEATURE_VERTEX]
                nx, ny, nz = vertex_normal[v, 0], vertex_normal[v, 1], vertex_normal[v, 2]
            else:
                k = best_feature - FEATURE_EDGE
                nx, ny, nz = edge_normal[f, k, 0], edge_normal[f, k, 1], edge_normal[f, k, 2]
            side = (px - qx) * nx + (py - qy) * ny + (pz - qz) * nz
            distance = np.sqrt(best)
            out_distance[i] = -distance if side < 0.0 else distance
            out_closest[i, 0] = qx
            out_closest[i, 1] = qy
            out_closest[i, 2] = qz
            out_face[i] = f


# --- improved gradient noise (Perlin 2002), for bump maps and threshold textures -------------
@njit
def _fade(t):
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@njit
def _grad(h, x, y, z):
    h = h & 15
    u = x if h < 8 else y
    if h < 4:
        v = y
    elif h == 12 or h == 14:
        v = x
    else:
        v = z
    return (u if (h & 1) == 0 else -u) + (v if (h & 2) == 0 else -v)


@njit
def perlin(perm, x, y, z):
    """Improved gradient noise in about [−1, 1] (Perlin 2002, "Improving Noise");
    perm : (512,) int64, a permutation of 0..255 repeated twice."""
    fx = math.floor(x)
    fy = math.floor(y)
    fz = math.floor(z)
    X = int(fx) & 255
    Y = int(fy) & 255
    Z = int(fz) & 255
    x -= fx
    y -= fy
    z -= fz
    u = _fade(x)
    v = _fade(y)
    w = _fade(z)
    A = perm[X] + Y
    AA = perm[A] + Z
    AB = perm[A + 1] + Z
    B = perm[X + 1] + Y
    BA = perm[B] + Z
    BB = perm[B + 1] + Z
    l1 = _grad(perm[AA], x, y, z) + u * (_grad(perm[BA], x - 1, y, z) - _grad(perm[AA], x, y, z))
    l2 = (_grad(perm[AB], x, y - 1, z)
          + u * (_grad(perm[BB], x - 1, y - 1, z) - _grad(perm[AB], x, y - 1, z)))
    l3 = (_grad(perm[AA + 1], x, y, z - 1)
          + u * (_grad(perm[BA + 1], x - 1, y, z - 1) - _grad(perm[AA + 1], x, y, z - 1)))
    l4 = (_grad(perm[AB + 1], x, y - 1, z - 1)
          + u * (_grad(perm[BB + 1], x - 1, y - 1, z - 1) - _grad(perm[AB + 1], x, y - 1, z - 1)))
    m1 = l1 + v * (l2 - l1)
    m2 = l3 + v * (l4 - l3)
    return m1 + w * (m2 - m1)
