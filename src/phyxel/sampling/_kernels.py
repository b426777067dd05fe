"""numba kernels for sampling: weighted sample elimination and the Voronoi reach of surfels.

Arrays and scalars in, ``out=`` arrays written. Launchers live in
:mod:`phyxel.sampling.surface` and :mod:`phyxel.sampling.octree`.
"""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange


@njit
def _sift_down(heap, position, weight, start, size):
    """Restore the max-heap property below ``start`` (ties broken by lower index first)."""
    i = start
    while True:
        left = 2 * i + 1
        if left >= size:
            return
        best = left
        right = left + 1
        if right < size:
            a, b = heap[right], heap[left]
            if weight[a] > weight[b] or (weight[a] == weight[b] and a < b):
                best = right
        c, h = heap[best], heap[i]
        if weight[c] > weight[h] or (weight[c] == weight[h] and c < h):
            heap[i] = c
            heap[best] = h
            position[c] = i
            position[h] = best
            i = best
        else:
            return


@njit
def eliminate_samples(offsets, neighbors, distance, r_max, r_min, alpha, target, out_keep):
    """Weighted sample elimination (Yuksel, "Sample Elimination for Generating Poisson Disk
    Sample Sets", Eurographics 2015, §3).

    Each sample carries w_i = Σ_j (1 - d̂_ij / (2 r_max))^α over neighbours closer than
    2 r_max, d̂_ij = max(d_ij, r_min); the sample of largest weight is removed and its
    neighbours' weights lowered, until ``target`` samples remain.

    offsets : (n + 1,) int64, CSR row starts; neighbors : (p,) int64; distance : (p,) float64 [m]
    r_max, r_min : [m]; alpha : exponent; target : samples to keep
    out_keep : (n,) bool, out: True for the kept samples
    """
    n = offsets.shape[0] - 1
    weight = np.zeros(n)
    for i in range(n):
        for q in range(offsets[i], offsets[i + 1]):
            d = max(distance[q], r_min)
            weight[i] += (1.0 - d / (2.0 * r_max)) ** alpha
    heap = np.arange(n)
    position = np.arange(n)
    for start in range(n // 2 - 1, -1, -1):
        _sift_down(heap, position, weight, start, n)
    size = n
    for i in range(n):
        out_keep[i] = True
    while size > target:
        i = heap[0]
        size -= 1
        last = heap[size]
        heap[0] = last
        position[last] = 0
        _sift_down(heap, position, weight, 0, size)
        out_keep[i] = False
        for q in range(offsets[i], offsets[i + 1]):
            j = neighbors[q]
            if out_keep[j]:
                d = max(distance[q], r_min)
                weight[j] -= (1.0 - d / (2.0 * r_max)) ** alpha
                _sift_down(heap, position, weight, position[j], size)


_MAX_POLYGON = 64


@njit
def _clip(px, py, count, a, b, c, qx, qy):
    """Clip the convex polygon (px, py)[:count] by a·u + b·v <= c into (qx, qy); new count."""
    out = 0
    for k in range(count):
        k2 = (k + 1) % count
        s0 = px[k] * a + py[k] * b - c
        s1 = px[k2] * a + py[k2] * b - c
        if s0 <= 0.0 and out < _MAX_POLYGON:
            qx[out] = px[k]
            qy[out] = py[k]
            out += 1
        if (s0 <= 0.0) != (s1 <= 0.0) and out < _MAX_POLYGON:
            t = s0 / (s0 - s1)
            qx[out] = px[k] + t * (px[k2] - px[k])
            qy[out] = py[k] + t * (py[k2] - py[k])
            out += 1
    for k in range(out):
        px[k] = qx[k]
        py[k] = qy[k]
    return out


@njit
def _plane_reach(position, normal, neighbors, i, j, half_size, extent, px, py, qx, qy):
    """Farthest distance from surfel i to its 3D Voronoi cell within the tangent plane of
    surfel j (j == i: its own plane); for another surfel's plane only the half beyond the
    line where it meets i's plane, on j's side, is kept (the face j lies on)."""
    mx, my, mz = normal[j, 0], normal[j, 1], normal[j, 2]
    if abs(mx) < 0.9:
        ax, ay, az = 1.0, 0.0, 0.0
    else:
        ax, ay, az = 0.0, 1.0, 0.0
    d = ax * mx + ay * my + az * mz
    e1x, e1y, e1z = ax - d * mx, ay - d * my, az - d * mz
    length = np.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    e1x, e1y, e1z = e1x / length, e1y / length, e1z / length
    e2x = my * e1z - mz * e1y
    e2y = mz * e1x - mx * e1z
    e2z = mx * e1y - my * e1x
    # h: from s_i to its projection on the plane through s_j
    off = ((position[i, 0] - position[j, 0]) * mx + (position[i, 1] - position[j, 1]) * my
           + (position[i, 2] - position[j, 2]) * mz)
    hx, hy, hz = -off * mx, -off * my, -off * mz
    # start square: around s_i for its own plane; for a neighbour's plane, around the middle
    # of s_i s_j with half the distance, the part of that plane near the i-j cell boundary
    a = half_size
    cu = 0.0
    cv = 0.0
    if j != i:
        wx = 0.5 * (position[j, 0] - position[i, 0])
        wy = 0.5 * (position[j, 1] - position[i, 1])
        wz = 0.5 * (position[j, 2] - position[i, 2])
        cu = wx * e1x + wy * e1y + wz * e1z
        cv = wx * e2x + wy * e2y + wz * e2z
        a = min(a, extent * np.sqrt(wx * wx + wy * wy + wz * wz))
    px[0], py[0] = cu - a, cv - a
    px[1], py[1] = cu + a, cv - a
    px[2], py[2] = cu + a, cv + a
    px[3], py[3] = cu - a, cv + a
    count = 4
    if j != i:
        # keep the side of the crease line where s_j lies
        nx, ny, nz = normal[i, 0], normal[i, 1], normal[i, 2]
        side = ((position[j, 0] - position[i, 0]) * nx + (position[j, 1] - position[i, 1]) * ny
                + (position[j, 2] - position[i, 2]) * nz)
        sigma = 1.0 if side >= 0.0 else -1.0
        ca = -sigma * (e1x * nx + e1y * ny + e1z * nz)
        cb = -sigma * (e2x * nx + e2y * ny + e2z * nz)
        cc = sigma * (hx * nx + hy * ny + hz * nz)
        if ca != 0.0 or cb != 0.0:
            count = _clip(px, py, count, ca, cb, cc, qx, qy)
    for m in range(neighbors.shape[1]):
        if count == 0:
            break
        k = neighbors[i, m]
        if k < 0:
            continue
        wx = position[k, 0] - position[i, 0]
        wy = position[k, 1] - position[i, 1]
        wz = position[k, 2] - position[i, 2]
        # |x - s_i|² <= |x - s_k|²  with  x - s_i = h + u e1 + v e2
        ca = wx * e1x + wy * e1y + wz * e1z
        cb = wx * e2x + wy * e2y + wz * e2z
        cc = 0.5 * (wx * wx + wy * wy + wz * wz) - (hx * wx + hy * wy + hz * wz)
        if ca == 0.0 and cb == 0.0:
            continue
        count = _clip(px, py, count, ca, cb, cc, qx, qy)
    reach = 0.0
    for c in range(count):
        dx = hx + px[c] * e1x + py[c] * e2x
        dy = hy + px[c] * e1y + py[c] * e2y
        dz = hz + px[c] * e1z + py[c] * e2z
        reach = max(reach, np.sqrt(dx * dx + dy * dy + dz * dz))
    return reach


@njit_parallel
def voronoi_reach(position, normal, neighbors, half_size, plane_cosine, extent, out_reach):
    """Farthest point of each surfel's Voronoi cell on the locally piecewise-flat surface.

    The surface near surfel i is modelled by its own tangent plane and by the tangent planes
    of those neighbours whose normal deviates from n_i (cos < ``plane_cosine``): creases,
    facets and the far side of thin walls. On each plane the 3D Voronoi cell of i is the
    square [-a, a]² (a = half_size[i]) clipped by the bisector half-planes
    {x : |x - s_i| <= |x - s_k|} of the neighbours (Sutherland–Hodgman); missing neighbours
    can only leave a cell larger.

    position : (k, 3) float64 [m]; normal : (k, 3) float64, unit (true surface normals)
    neighbors : (k, q) int64, nearest other surfels of each surfel (-1 for none)
    half_size : (k,) float64 [m]; plane_cosine : float
    out_reach : (k,) float64, out: largest distance from s_i to its cell [m]
    """
    k = position.shape[0]
    for i in prange(k):
        px = np.empty(_MAX_POLYGON)
        py = np.empty(_MAX_POLYGON)
        qx = np.empty(_MAX_POLYGON)
        qy = np.empty(_MAX_POLYGON)
        reach = _plane_reach(position, normal, neighbors, i, i, half_size[i], extent, px, py,
                             qx, qy)
        for m in range(neighbors.shape[1]):
            j = neighbors[i, m]
            if j < 0:
                continue
            cosine = (normal[i, 0] * normal[j, 0] + normal[i, 1] * normal[j, 1]
                      + normal[i, 2] * normal[j, 2])
            if cosine < plane_cosine:
                reach = max(reach, _plane_reach(position, normal, neighbors, i, j,
                                                half_size[i], extent, px, py, qx, qy))
        out_reach[i] = reach
