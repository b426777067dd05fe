"""Rest-space geometric queries of the fracture stage (DESIGN.md "Boundary queries").

The original boundary is static in rest space: its signed distance gives the inside test of
crack nodes, the projection of end nodes back onto the surface they started on (Pauly et
al. 2005, §3.2; we project along the distance gradient instead of Alexa and Adamson's MLS
projection, since the exact distance is available). Other cracks' swept triangles answer
the crossing and projection queries exactly.
"""

from __future__ import annotations

import numpy as np

from phyxel.fracture import _kernels
from phyxel.fracture.crack_index import CrackIndex
from phyxel.fracture.surface import CrackSet

__all__ = ["boundary_gradient", "project_to_boundary", "crack_crossings", "project_to_crack"]


def boundary_gradient(geometry, points: np.ndarray, step: float) -> np.ndarray:
    """(m, 3) unit gradient of the body's signed distance (the outward normal near the
    surface): exact from the closest point on a mesh, else by central differences of width
    ``step`` [m]."""
    points = np.asarray(points, float).reshape(-1, 3)
    if getattr(geometry, "exact_closest_point", False):
        return geometry.closest_point(points)[2]
    offsets = step * np.concatenate([np.eye(3), -np.eye(3)])  # one query for all six
    phi = geometry.signed_distance((points[None] + offsets[:, None]).reshape(-1, 3))
    phi = phi.reshape(6, len(points))
    grad = (phi[:3] - phi[3:]).T
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    return np.divide(grad, norm, out=np.zeros_like(grad), where=norm > 0)


def project_to_boundary(geometry, points: np.ndarray, step: float,
                        iterations: int = 4) -> np.ndarray:
    """Closest points on the body surface: exact on a mesh, else x ← x − φ(x) ∇φ(x), a few
    Newton steps."""
    if getattr(geometry, "exact_closest_point", False):
        return geometry.closest_point(points)[1]
    x = np.array(points, float).reshape(-1, 3)
    for _ in range(iterations):
        phi = geometry.signed_distance(x)
        if np.all(np.abs(phi) < 1e-9 * step):
            break
        x -= phi[:, None] * boundary_gradient(geometry, x, step)
    return x


def crack_crossings(cracks: CrackSet | CrackIndex, start: np.ndarray, end: np.ndarray,
                    own_crack: np.ndarray):
    """First crossing of each rest segment start→end with a crack other than its own.

    Returns t (m,) in [0, 1] or inf, the crack hit (m,) int (−1 none) and the point (m, 3).
    """
    m = len(start)
    t, hit, point = np.full(m, np.inf), np.full(m, -1, np.int64), np.array(end, float)
    if len(cracks) == 0 or m == 0:
        return t, hit, point
    length = np.linalg.norm(end - start, axis=1)
    rows = np.flatnonzero(length > 0)  # a node that did not move crosses nothing
    if len(rows) == 0:
        return t, hit, point
    start, end = np.ascontiguousarray(start[rows]), np.ascontiguousarray(end[rows])
    offsets, cand, _ = cracks.candidates(start, length[rows])
    t_, hit_, point_ = np.empty(len(rows)), np.empty(len(rows), np.int64), end.copy()
    _kernels.first_crossings(start, end, offsets, cand, cracks.triangles, cracks.crack,
                             np.asarray(own_crack, np.int64)[rows], t_, hit_, point_)
    t[rows], hit[rows], point[rows] = t_, hit_, point_
    return t, hit, point


def project_to_crack(cracks: CrackSet | CrackIndex, points: np.ndarray, crack: np.ndarray,
                     radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Closest points (m, 3) on crack[s]'s triangles within ``radius`` [m] of points[s], and
    their distance (inf, the point unchanged, where that crack has no triangle in reach)."""
    m = len(points)
    out, distance = np.array(points, float), np.full(m, np.inf)
    if len(cracks) == 0 or m == 0:
        return out, distance
    offsets, cand, _ = cracks.candidates(points, radius)
    _kernels.closest_on_triangles(points, offsets, cand, cracks.triangles, cracks.crack,
                                  np.asarray(crack, np.int64), out, distance)
    return out, distance
