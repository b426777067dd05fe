"""Crack surfaces in rest space: the exact geometry that cuts node pairs.

DESIGN.md "A crack owns a swept surface": every propagation step sweeps front edges into
triangles; those triangles answer the segment queries of the transparency method exactly
(they cannot leak). A crack also has its current front, the polyline of crack nodes still
inside the material; pairs crossing the surface near the front are only partly cut
(Organ et al. 1996; Pauly et al. 2005, §2.1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["CrackSurface", "planar_cut"]


@dataclass
class CrackSurface:
    """triangles : (m, 3, 3) float64 rest-space triangles [m];
    front : (k, 3) float64 ordered crack-front nodes [m] (empty: the crack has no front
    inside the material, every crossing cuts fully); front_closed : the front is a loop."""

    triangles: np.ndarray
    front: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    front_closed: bool = False
    segments: np.ndarray | None = None

    def set_fronts(self, fronts) -> None:
        """Use the segments of several fronts (objects with ``nodes`` and ``closed``) that
        grow the same surface, after a split (§3.3)."""
        parts = [CrackSurface(self.triangles, f.nodes, f.closed).front_segments()
                 for f in fronts]
        self.segments = np.concatenate(parts) if parts else np.zeros((0, 2, 3))

    def front_segments(self) -> np.ndarray:
        """(s, 2, 3) float64 the front's segments (a single node counts as a point segment)."""
        if self.segments is not None:
            return self.segments
        front = np.asarray(self.front, float).reshape(-1, 3)
        if len(front) == 0:
            return np.zeros((0, 2, 3))
        if len(front) == 1:
            return np.stack([front, front], axis=1)
        ends = np.roll(front, -1, axis=0) if self.front_closed else front[1:]
        starts = front if self.front_closed else front[:-1]
        return np.stack([starts, ends], axis=1)


def planar_cut(point, normal, half_size: float, front=None) -> CrackSurface:
    """A square of edge 2·half_size centred at ``point`` in the plane of ``normal`` (two
    triangles); ``front`` optionally gives the crack front polyline (k, 3)."""
    n = np.asarray(normal, float)
    n /= np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(n, helper)
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    c = np.asarray(point, float)
    corners = [c + half_size * (sa * a + sb * b) for sa, sb in ((-1, -1), (1, -1), (1, 1),
                                                                (-1, 1))]
    triangles = np.array([[corners[0], corners[1], corners[2]],
                          [corners[0], corners[2], corners[3]]])
    return CrackSurface(triangles, np.zeros((0, 3)) if front is None else np.asarray(front))
