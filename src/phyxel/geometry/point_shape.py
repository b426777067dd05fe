"""A solid bounded by oriented surface samples (surfels): the rest shape of a body that
re-referenced (Pauly et al. 2005, §5), when its original mesh or primitive no longer
describes it.

The signed distance is the point-set surface's implicit function (Alexa and Adamson 2004):
about x, the distance to the local tangent planes of the nearest surfels, (x − p_k)·n_k,
averaged with Gaussian weights of |x − p_k| / r (r the local sample radius). Far from the
surface it tends to the distance to the nearest tangent plane; its sign is inside/outside.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["PointSetShape"]

NEIGHBORS = 8
"""Surfels averaged per query."""


class PointSetShape:
    """points (k, 3) [m], unit outward normals (k, 3), radius (k,) sample spacing [m]."""

    def __init__(self, points: np.ndarray, normals: np.ndarray, radius: np.ndarray):
        self.points = np.asarray(points, float)
        self.normals = np.asarray(normals, float)
        self.radius = np.asarray(radius, float)
        self._tree = cKDTree(self.points)
        self._k = min(NEIGHBORS, len(self.points))

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64, axis-aligned bounding box [m]."""
        return np.array([self.points.min(axis=0), self.points.max(axis=0)])

    def signed_distance(self, points) -> np.ndarray:
        """(m,) float64 approximate signed distance to the sampled surface, < 0 inside [m]."""
        x = np.asarray(points, float).reshape(-1, 3)
        if len(x) == 0:
            return np.zeros(0)
        distance, nearest = self._tree.query(x, k=self._k)
        distance = distance.reshape(len(x), -1)
        nearest = nearest.reshape(len(x), -1)
        scale = np.maximum(2.0 * self.radius[nearest[:, :1]], distance[:, :1])
        weight = np.exp(-(distance / scale) ** 2)
        plane = np.einsum("mkc,mkc->mk", x[:, None, :] - self.points[nearest],
                          self.normals[nearest])
        return (weight * plane).sum(axis=1) / weight.sum(axis=1)

    def contains(self, points) -> np.ndarray:
        """(m,) bool, True where the point is inside (signed distance < 0)."""
        return self.signed_distance(points) < 0.0
