"""Every crack's triangles in one search structure kept between fracture updates, for the
queries against all cracks: the fronts' crossings and end-node projections
(``fracture.queries``) and the contact stage's crack planes.

The cracks grow at every update by a few hundred triangles, while the surfaces hold tens of
thousands: rebuilding the triangles' spheres and hash grid each time cost a fifth of a
Fig. 12 step. So the index is a log of two parts, like a log-structured merge tree: the
triangles up to the last rebuild in a ``CrackSet`` with its hash grid, and the ones
appended since in a small ``CrackSet`` scanned in blocks. It is rebuilt when the appended
part exceeds BLOCK_SCAN triangles, and from the surfaces when a merge moved triangles from
one crack to another (``stage._join``: a crack's triangle count fell).
"""

from __future__ import annotations

import numpy as np

from phyxel.fracture import _kernels
from phyxel.fracture.sphere_index import BLOCK_SCAN, closest_on
from phyxel.fracture.surface import CrackSet, CrackSurface

__all__ = ["CrackIndex"]


class CrackIndex:
    """triangles (t, 3, 3) and crack (t,) int32 of every crack surface (in the order they
    were indexed, not by crack), with ``candidates`` as ``CrackSet.candidates``.

    >>> index = CrackIndex()
    >>> index.sync([CrackSurface(np.zeros((2, 3, 3)))]).triangles.shape
    (2, 3, 3)
    """

    def __init__(self):
        self._triangles = np.zeros((0, 3, 3))
        self._crack = np.zeros(0, np.int32)
        self._size = 0
        self._counts: list[int] = []
        self._base = CrackSet([])
        self._recent = CrackSet([])

    def __len__(self) -> int:
        return self._size

    @property
    def triangles(self) -> np.ndarray:
        return self._triangles[: self._size]

    @property
    def crack(self) -> np.ndarray:
        return self._crack[: self._size]

    @property
    def reach(self) -> float:
        """The largest triangle's bounding radius [m]."""
        return max(self._base.reach, self._recent.reach)

    def sync(self, surfaces: list[CrackSurface]) -> CrackIndex:
        """Take in the triangles the surfaces gained since the last call (their triangle
        arrays only grow, but for merges, which rebuild the index). Returns self."""
        counts = [len(s.triangles) for s in surfaces]
        old = self._counts
        if len(counts) < len(old) or any(c < o for c, o in zip(counts, old, strict=False)):
            self._reset()
            old = []
        grown = [c for c in range(len(counts)) if counts[c] > (old[c] if c < len(old) else 0)]
        if grown:
            first = [old[c] if c < len(old) else 0 for c in grown]
            self._append(np.concatenate([surfaces[c].triangles[f:] for c, f in
                                         zip(grown, first, strict=True)]),
                         np.repeat(np.asarray(grown, np.int32),
                                   [counts[c] - f for c, f in zip(grown, first, strict=True)]))
        self._counts = counts
        return self

    def candidates(self, points: np.ndarray, radius) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CSR (offsets, indices into ``triangles``) of the triangles whose bounding sphere
        comes within ``radius`` (scalar or per point) of each point, in increasing order,
        and the (m,) bool mask of points with any (``CrackSet.candidates``)."""
        base = self._base.candidates(points, radius)
        if len(self._recent) == 0:
            return base
        recent = self._recent.candidates(points, radius)
        m = len(base[0]) - 1
        offsets = np.zeros(m + 1, np.int64)
        out = np.zeros(len(base[1]) + len(recent[1]), np.int64)
        _kernels.merge_candidates(base[0], base[1], recent[0], recent[1], len(self._base),
                                  offsets, out)
        return offsets, out, base[2] | recent[2]

    def closest(self, points: np.ndarray, radius) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``CrackSet.closest`` over every crack: the triangle (an index into
        ``triangles``), the closest point and its distance per point."""
        return closest_on([(self._base._spheres, 0), (self._recent._spheres, len(self._base))],
                          self.triangles, points, radius)

    def _reset(self) -> None:
        self._size = 0
        self._counts = []
        self._base = self._recent = CrackSet([])

    def _append(self, triangles: np.ndarray, crack: np.ndarray) -> None:
        start, stop = self._size, self._size + len(triangles)
        if stop > len(self._triangles):  # grow by doubling: appends cost O(new) amortised
            capacity = max(2 * len(self._triangles), stop, 256)
            grown = np.zeros((capacity, 3, 3))
            grown[:start] = self._triangles[:start]
            labels = np.zeros(capacity, np.int32)
            labels[:start] = self._crack[:start]
            self._triangles, self._crack = grown, labels
        self._triangles[start:stop] = triangles
        self._crack[start:stop] = crack
        self._size = stop
        based = len(self._base)
        if stop - based > BLOCK_SCAN:
            self._base = CrackSet([], self.triangles, self.crack)
            self._recent = CrackSet([])
        else:
            self._recent = CrackSet([], self._triangles[based:stop], self._crack[based:stop])
