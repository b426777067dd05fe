"""Candidate searches over bounding spheres: for each query point, the spheres that come
within its reach, in increasing order (a CSR). The crack stage asks this of the crack
triangles' spheres (``CrackSet.candidates``: crossings, projections, contact planes) and
of the spheres of their runs (``CrackSet.group_candidates``: the segment tests of the
transparency method).

Few spheres (one step's, one frame's): a scan over blocks of BLOCK consecutive spheres,
whose own bounding spheres reject most of them at once (consecutive triangles of a sweep,
or runs in Z-order, lie close together). Many: a hash grid of the centres, with cells of
half the search span; a query scans the cells within its reach plus the largest radius
among the spheres the grid holds, so where the radii have a long tail (a new crack's first
fan, the patches of a resampled front, a long run) the largest few get a grid of their own.
"""

from __future__ import annotations

import numpy as np

from phyxel.fracture import _kernels

__all__ = ["BLOCK", "BLOCK_SCAN", "LARGE_SHARE", "LONG_TAIL", "SphereIndex", "closest_on",
           "empty_csr"]

BLOCK = 8
"""Spheres per block of the block scan."""
BLOCK_SCAN = 2048
"""Up to this many spheres, candidates come from the block scan instead of the hash grid."""
LARGE_SHARE = 0.02
"""Share of the spheres, the largest, that get a hash grid of their own (see LONG_TAIL)."""
LONG_TAIL = 1.5
"""The largest spheres get their own grid only when the largest radius exceeds this many
times the radius below which 1 − LARGE_SHARE of them lie (a second query and a merge cost
more than a slightly wider one)."""


def empty_csr(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The candidates of m points that have none."""
    return np.zeros(m + 1, np.int64), np.zeros(0, np.int64), np.zeros(m, bool)


class SphereIndex:
    """Spheres (centres (t, 3), radii (t,)) [m], with their search structures built on
    first use and kept. ``split_tail``: whether a long tail of large radii gets a grid of its
    own. It pays for the crack triangles, with few candidates per query; the runs of
    triangles are queried by every surfel near a crack with tens of candidates each, and
    merging two such lists cost more than the wider query saves (the Fig. 1 burst's re-cut:
    2.0–2.6 s against 1.3 s for 266k surfels and 2.5k runs)."""

    def __init__(self, centres: np.ndarray, radii: np.ndarray, split_tail: bool = True):
        self.centres = np.ascontiguousarray(centres, np.float64).reshape(-1, 3)
        self.radii = np.ascontiguousarray(radii, np.float64).reshape(-1)
        self.largest = float(self.radii.max(initial=0.0))
        self.split_tail = split_tail
        self._blocks: tuple[np.ndarray, np.ndarray] | None = None
        self._classes: tuple | None = None
        self._grids: dict[tuple[int, float], tuple] = {}

    def __len__(self) -> int:
        return len(self.radii)

    def candidates(self, points: np.ndarray, radius) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CSR (offsets, indices) of the spheres within ``radius`` (scalar or per point) of
        each point (|p − c| ≤ radius + r), in increasing order, and the (m,) bool mask of
        points with any."""
        points = np.ascontiguousarray(points, np.float64).reshape(-1, 3)
        m = len(points)
        if len(self) == 0 or m == 0:
            return empty_csr(m)
        reach = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, np.float64), (m,)))
        if len(self) <= BLOCK_SCAN:
            centre, spread = self._block_spheres()

            def scan(fill, offsets, out):
                _kernels.block_candidates(points, reach, self.centres, self.radii, BLOCK,
                                          centre, spread, fill, offsets, out)
            return _two_pass(m, scan)
        found = []
        for size_class, (members, centres, radii, largest) in enumerate(self._sizes()):
            if len(members) == 0:
                continue
            # cells of half the search span or more: a query scans 3–5 cells a side
            cell, cells, start, order = self._grid(size_class,
                                                   0.5 * (float(reach.max()) + largest))

            def query(fill, offsets, out, centres=centres, radii=radii, largest=largest,
                      cell=cell, cells=cells, start=start, order=order):
                _kernels.grid_candidates(points, reach, centres, radii, largest, cells, cell,
                                         start, order, fill, offsets, out)
            found.append(_two_pass(m, query))
        (small, _, _, _), (large, _, _, _) = self._sizes()
        if len(large) == 0:
            return found[0]
        offsets = np.zeros(m + 1, np.int64)
        out = np.zeros(len(found[0][1]) + len(found[1][1]), np.int64)
        _kernels.merge_mapped(found[0][0], found[0][1], small, found[1][0], found[1][1], large,
                              offsets, out)
        return offsets, out, np.diff(offsets) > 0

    def closest(self, points: np.ndarray, radius, triangles: np.ndarray, first: int,
                out_index: np.ndarray, out_point: np.ndarray, out_distance: np.ndarray) -> None:
        """For spheres that bound triangles (sphere q bounds ``triangles[first + q]``): per
        point, the closest point on the triangles whose sphere comes within ``radius``,
        written to out_index (m,) / out_point (m, 3) / out_distance (m,) where closer than
        what they hold (at equal distance, the smaller index), so that several indexes can
        be asked in turn. One pass: no list of candidates."""
        points = np.ascontiguousarray(points, np.float64).reshape(-1, 3)
        m = len(points)
        if len(self) == 0 or m == 0:
            return
        reach = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, np.float64), (m,)))
        if len(self) <= BLOCK_SCAN:
            centre, spread = self._block_spheres()
            _kernels.block_closest(points, reach, self.centres, self.radii, BLOCK, centre,
                                   spread, first, triangles, out_index, out_point, out_distance)
            return
        for size_class, (members, centres, radii, largest) in enumerate(self._sizes()):
            if len(members):
                cell, cells, start, order = self._grid(size_class,
                                                       0.5 * (float(reach.max()) + largest))
                _kernels.grid_closest(points, reach, centres, radii, largest, cells, cell,
                                      start, order, members, first, triangles, out_index,
                                      out_point, out_distance)

    def _block_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding spheres of the blocks of BLOCK consecutive spheres."""
        if self._blocks is None:
            count = -(-len(self) // BLOCK)
            centre, spread = np.zeros((count, 3)), np.zeros(count)
            _kernels.block_spheres(self.centres, self.radii, BLOCK, centre, spread)
            self._blocks = (centre, spread)
        return self._blocks

    def _sizes(self) -> tuple:
        """The spheres in two classes by radius (LARGE_SHARE, LONG_TAIL), each as
        (indices (increasing), centres, radii, largest radius)."""
        if self._classes is None:
            cut = float(np.quantile(self.radii, 1.0 - LARGE_SHARE))
            if not self.split_tail or self.largest <= LONG_TAIL * cut:  # one grid costs less
                cut = self.largest
            classes = []
            for members in (np.flatnonzero(self.radii <= cut), np.flatnonzero(self.radii > cut)):
                radii = np.ascontiguousarray(self.radii[members])
                classes.append((members, np.ascontiguousarray(self.centres[members]), radii,
                                float(radii.max(initial=0.0))))
            self._classes = tuple(classes)
        return self._classes

    def _grid(self, size_class: int, span: float):
        """The hash grid of one size class's centres with a cell of at least ``span`` (a
        power of two in metres, so queries of similar reach share one grid)."""
        cell = float(2.0 ** np.ceil(np.log2(max(span, 1e-12))))
        if (size_class, cell) not in self._grids:
            self._grids[size_class, cell] = (cell, *_hash_grid(self._sizes()[size_class][1],
                                                               cell))
        return self._grids[size_class, cell]


def closest_on(parts, triangles: np.ndarray, points: np.ndarray,
               radius) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point, the closest point on the triangles whose bounding sphere comes within
    ``radius``, over the sphere indexes ``parts`` ((SphereIndex, first): its sphere q bounds
    triangles[first + q]): the triangle (m,) (−1: none), the point (m, 3) and the distance
    (m,) (inf: none); at equal distances, the triangle of smaller index."""
    m = len(np.asarray(points).reshape(-1, 3))
    index, point, distance = np.full(m, -1, np.int64), np.zeros((m, 3)), np.full(m, np.inf)
    triangles = np.ascontiguousarray(triangles, np.float64)
    for spheres, first in parts:
        spheres.closest(points, radius, triangles, int(first), index, point, distance)
    return index, point, distance


def _hash_grid(centres: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cells, start, order) of ``_kernels.hash_grid`` over sphere centres (t, 3)."""
    t = len(centres)
    size = 1 << max(4, int(np.ceil(np.log2(2 * t))))
    cells, start, order = np.zeros((t, 3), np.int64), np.zeros(size + 1, np.int64), \
        np.zeros(t, np.int64)
    _kernels.hash_grid(centres, cell, size, cells, start, order)
    return cells, start, order


def _two_pass(m: int, query) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CSR of a counting-then-filling candidate kernel, ``query(fill, offsets, out)``
    over m points: (offsets, indices, the mask of points with any)."""
    offsets = np.zeros(m + 1, np.int64)
    query(False, offsets, np.zeros(0, np.int64))
    counts = offsets[1:].copy()
    np.cumsum(counts, out=offsets[1:])
    out = np.zeros(int(offsets[-1]), np.int64)
    query(True, offsets, out)
    return offsets, out, counts > 0
