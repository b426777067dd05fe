"""The node nearest each of a set of rest points that mostly stay put between fracture
updates: the crack nodes of arrested fronts, and the points ahead of them where their
stress is read (``front_stress.probe_directions``). They are asked for at every update, and once
the fronts have stopped, the KD-tree queries were most of an update's cost."""

from __future__ import annotations

import numpy as np

__all__ = ["NearestNodes"]


class NearestNodes:
    """``tree.query`` of rest points, remembered: rows equal to the last call's, on the
    same tree, are answered from it, the others from the tree. A new tree (resampling, a
    re-reference) or a new number of points asks the tree for all.

    >>> from scipy.spatial import cKDTree
    >>> tree, cache = cKDTree(np.eye(3)), NearestNodes()
    >>> cache.query(tree, np.eye(3) * 0.9).tolist()
    [0, 1, 2]
    """

    def __init__(self):
        self._tree = None
        self._points: np.ndarray | None = None
        self._nearest: np.ndarray | None = None

    def query(self, tree, points: np.ndarray) -> np.ndarray:
        """(m,) int64 the index of the tree point nearest each of ``points`` (m, 3)."""
        points = np.array(points, float).reshape(-1, 3)
        known = self._points
        if self._tree is tree and known is not None and known.shape == points.shape:
            nearest = self._nearest.copy()
            changed = np.flatnonzero((points != known).any(axis=1))
            if len(changed):
                nearest[changed] = tree.query(points[changed])[1]
        else:
            nearest = np.asarray(tree.query(points)[1], np.int64).reshape(-1)
        self._tree, self._points, self._nearest = tree, points, nearest
        return nearest.copy()
