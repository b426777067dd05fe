"""Numba kernels of the fracture stage: segment and closest-point queries against crack
triangles (rest space), over CSR candidate lists from ``CrackSet.candidates``."""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit_parallel, prange
from phyxel.geometry._kernels import closest_point_triangle
from phyxel.mls._kernels import segment_triangle


@njit_parallel
def first_crossings(p0, p1, cand_offsets, cand, triangles, triangle_crack, skip_crack,
                    out_t, out_crack, out_point):
    """For each segment p0[s]→p1[s], the smallest parameter t ∈ [0, 1] at which it meets a
    candidate triangle whose crack differs from skip_crack[s] (out_t = inf, out_crack = −1
    when none), the crack hit and the point."""
    for s in prange(p0.shape[0]):
        hit = np.empty(3)
        out_t[s] = np.inf
        out_crack[s] = -1
        for q in range(cand_offsets[s], cand_offsets[s + 1]):
            k = cand[q]
            if triangle_crack[k] == skip_crack[s]:
                continue
            t = segment_triangle(p0[s], p1[s], triangles[k, 0], triangles[k, 1],
                                 triangles[k, 2], hit)
            if t > 1e-6 and t < out_t[s]:  # a node starting on a surface does not hit it
                out_t[s] = t
                out_crack[s] = triangle_crack[k]
                for c in range(3):
                    out_point[s, c] = hit[c]


@njit_parallel
def closest_on_triangles(points, cand_offsets, cand, triangles, triangle_crack, only_crack,
                         out_point, out_distance):
    """Closest point to points[s] on the candidate triangles of crack only_crack[s]
    (out_distance = inf when there is none)."""
    for s in prange(points.shape[0]):
        out_distance[s] = np.inf
        px, py, pz = points[s, 0], points[s, 1], points[s, 2]
        for q in range(cand_offsets[s], cand_offsets[s + 1]):
            k = cand[q]
            if triangle_crack[k] != only_crack[s]:
                continue
            qx, qy, qz, _ = closest_point_triangle(
                px, py, pz, triangles[k, 0, 0], triangles[k, 0, 1], triangles[k, 0, 2],
                triangles[k, 1, 0], triangles[k, 1, 1], triangles[k, 1, 2],
                triangles[k, 2, 0], triangles[k, 2, 1], triangles[k, 2, 2])
            d = np.sqrt((qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2)
            if d < out_distance[s]:
                out_distance[s] = d
                out_point[s, 0], out_point[s, 1], out_point[s, 2] = qx, qy, qz
