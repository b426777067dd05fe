"""Which points of a surface the splats cover: the test for holes in a rendered surface.

A point p is covered by the splat with centre c, unit normal n and elliptical axes U, V
(:class:`~phyxel.render.splat_frame.SplatFrame`) if it lies within ``tolerance`` of the
splat's reach off its plane, |(p − c)·n| ≤ tolerance · max(|U|, |V|), and its foot on the
plane lies in the ellipse: (a, b) solving [U V] (a, b) = (p − c) in least squares, with
a² + b² ≤ 1. A ray through a point that no splat covers sees what is behind the surface.
Crease clip lines are not applied.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["covered"]


def covered(points: np.ndarray, center: np.ndarray, normal: np.ndarray, axis_u: np.ndarray,
            axis_v: np.ndarray, tolerance: float = 0.5) -> np.ndarray:
    """(m,) bool: whether each of ``points`` (m, 3) [m] lies on some splat (see the module
    docstring); splats as (k, 3) arrays of world centres, unit normals and axes."""
    points = np.asarray(points, np.float64)
    reach = np.maximum(np.linalg.norm(axis_u, axis=1), np.linalg.norm(axis_v, axis=1))
    out = np.zeros(len(points), bool)
    if len(points) == 0 or len(center) == 0:
        return out
    pairs = cKDTree(points).sparse_distance_matrix(cKDTree(center), float(reach.max()),
                                                   output_type="ndarray")
    i, j = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    # the pair at distance 0 is left out of the sparse matrix: test it separately
    d_self, j_self = cKDTree(center).query(points)
    i = np.concatenate([i, np.flatnonzero(d_self == 0.0)])
    j = np.concatenate([j, j_self[d_self == 0.0]])
    U, V = axis_u[j], axis_v[j]
    d = points[i] - center[j]
    g11 = np.einsum("ka,ka->k", U, U)
    g12 = np.einsum("ka,ka->k", U, V)
    g22 = np.einsum("ka,ka->k", V, V)
    du = np.einsum("ka,ka->k", d, U)
    dv = np.einsum("ka,ka->k", d, V)
    det = g11 * g22 - g12 * g12
    ok = det > 0
    det = np.where(ok, det, 1.0)
    a = (g22 * du - g12 * dv) / det
    b = (g11 * dv - g12 * du) / det
    off = np.abs(np.einsum("ka,ka->k", d, normal[j]))
    hit = ok & (a * a + b * b <= 1.0) & (off <= tolerance * reach[j])
    out[i[hit]] = True
    return out
