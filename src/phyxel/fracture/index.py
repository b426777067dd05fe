"""A point index for a set that only grows (the surfels, as fracture surfaces are sampled):
a KD-tree over most points plus a small tail searched directly, rebuilt when the tail is
long, so neither queries nor appends cost a rebuild every step."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["GrowingIndex"]

TAIL = 4096
"""Points beyond the tree before it is rebuilt."""


class GrowingIndex:
    def __init__(self):
        self._tree: cKDTree | None = None
        self._treed = 0

    def query_ball(self, all_points: np.ndarray, centres: np.ndarray, radius: float) -> np.ndarray:
        """Sorted unique indices of ``all_points`` (k, 3) within ``radius`` of any centre."""
        k = len(all_points)
        if k - self._treed > TAIL or self._tree is None or k < self._treed:
            self._tree = cKDTree(all_points) if k else None
            self._treed = k
        found: list[np.ndarray] = []
        if self._tree is not None and len(centres):
            hits = self._tree.query_ball_point(centres, r=radius)
            found.extend(np.asarray(h, np.int64) for h in hits)
        if k > self._treed and len(centres):
            tail = all_points[self._treed:]
            near = cKDTree(centres).query(tail, distance_upper_bound=radius)[0]
            found.append(self._treed + np.flatnonzero(np.isfinite(near)))
        if not found:
            return np.zeros(0, np.int64)
        return np.unique(np.concatenate(found))
