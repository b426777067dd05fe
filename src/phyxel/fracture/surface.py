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

from phyxel.fracture import _kernels
from phyxel.fracture.sphere_index import SphereIndex, closest_on
from phyxel.mls import _transparency_kernels as mls_kernels

__all__ = ["CrackSurface", "CrackSet", "TriangleGroups", "planar_cut", "set_crack_fronts"]

GROUP = 16
"""Triangles per run of ``CrackSet.groups``: neighbouring triangles of one crack (a patch,
nearly flat and compact), few enough that a segment misses most runs' slabs and spheres,
enough that the run tests cost little per triangle."""


@dataclass
class TriangleGroups:
    """The triangles in compact runs of one crack, for the segment tests of the transparency
    method (``mls._transparency_kernels.transparency_weights``): ``triangles`` and ``crack`` are the
    triangles in run order (``order`` into the set's), run g holds start[g]:start[g+1];
    plane (t, 4) and bounds (t, 6: lo, hi) per triangle (unnormalised normal, offset); per
    run a slab (unit normal, lo, hi, usable), a box (lo, hi) and a sphere (centre, radius)."""

    order: np.ndarray
    triangles: np.ndarray
    crack: np.ndarray
    start: np.ndarray
    plane: np.ndarray
    slab: np.ndarray
    box: np.ndarray
    sphere: np.ndarray
    bounds: np.ndarray

    def __len__(self) -> int:
        return len(self.start) - 1


@dataclass
class CrackSurface:
    """triangles : (m, 3, 3) float64 rest-space triangles [m];
    front : (k, 3) float64 ordered crack-front nodes [m] (empty: the crack has no front
    inside the material, every crossing cuts fully); front_closed : the front is a loop;
    normal : (3,) the crack's initial plane normal (its + sheet faces along it)."""

    triangles: np.ndarray
    front: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    front_closed: bool = False
    segments: np.ndarray | None = None
    normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    _store: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)
    _view: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def extend(self, triangles: np.ndarray) -> None:
        """Append triangles (k, 3, 3). ``triangles`` stays a view of a buffer that grows by
        doubling, so a crack swept a few triangles at a time costs O(new) a step, not a
        copy of the whole surface; earlier views keep their rows (rows are only added).
        A ``triangles`` set from outside starts a new buffer."""
        new = np.asarray(triangles, float).reshape(-1, 3, 3)
        count, more = len(self.triangles), len(new)
        store = self._store
        if store is None or self.triangles is not self._view or count + more > len(store):
            store = np.empty((max(2 * (count + more), 64), 3, 3))
            store[:count] = self.triangles
            self._store = store
        store[count:count + more] = new
        self.triangles = self._view = store[:count + more]

    def clear(self) -> None:
        """No triangles (a crack merged into another), and no buffer kept."""
        self.triangles = np.zeros((0, 3, 3))
        self._store = self._view = None

    def front_segments(self) -> np.ndarray:
        """(s, 2, 3) float64 the front's segments (a single node counts as a point segment)."""
        if self.segments is not None:
            return self.segments
        front = np.asarray(self.front, float).reshape(-1, 3)
        return _polyline_segments(front, np.array([len(front)]),
                                  np.array([bool(self.front_closed)]))[0]


class CrackSet:
    """Crack surfaces flattened for the kernels, with a search tree over their triangles:
    triangles (t, 3, 3), crack (t,) int32 owner, front_segments (s, 2, 3) with front_offsets
    (c+1,) per crack, the triangles' bounding spheres (centres, radii) and reach = the
    largest radius [m]; candidate searches go through ``sphere_index``.

    ``triangles``/``triangle_crack`` restrict the triangles to a subset (say, the ones swept
    this step) while the fronts of every crack still count for d_s."""

    def __init__(self, surfaces: list[CrackSurface], triangles: np.ndarray | None = None,
                 triangle_crack: np.ndarray | None = None):
        if triangles is None:
            triangles = np.concatenate(
                [s.triangles for s in surfaces] or [np.zeros((0, 3, 3))])
            triangle_crack = np.repeat(np.arange(len(surfaces)),
                                       [len(s.triangles) for s in surfaces])
        self.triangles = np.asarray(triangles, float).reshape(-1, 3, 3)
        self.crack = np.asarray(triangle_crack, np.int32).reshape(-1)
        segments = [s.front_segments() for s in surfaces]
        self.front_segments = np.concatenate(segments or [np.zeros((0, 2, 3))]).reshape(-1, 2, 3)
        self.front_offsets = np.zeros(len(surfaces) + 1, np.int64)
        np.cumsum([len(s) for s in segments], out=self.front_offsets[1:])
        t = len(self.triangles)
        self.centres, self.radii = np.zeros((t, 3)), np.zeros(t)
        if t:
            _kernels.triangle_spheres(self.triangles, self.centres, self.radii)
        self.reach = float(self.radii.max(initial=0.0))
        self._spheres = SphereIndex(self.centres, self.radii)
        self._segment_grids: dict[float, tuple] = {}
        self._groups: TriangleGroups | None = None
        self._group_spheres: SphereIndex | None = None

    def __len__(self) -> int:
        return len(self.triangles)

    def candidates(self, points: np.ndarray, radius) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CSR (offsets, indices) of the triangles that may meet a segment of length ≤ radius
        (scalar or per point) starting at each point (their bounding spheres come within the
        radius), in increasing order, and the (m,) bool mask of points with any."""
        return self._spheres.candidates(points, radius)

    def closest(self, points: np.ndarray, radius) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per point, the closest point on the triangles whose bounding sphere comes within
        ``radius`` (scalar or per point): the triangle (m,) (−1: none), the point (m, 3) and
        its distance (m,) (inf: none); at equal distances, the triangle of smaller index."""
        return closest_on([(self._spheres, 0)], self.triangles, points, radius)

    def groups(self) -> TriangleGroups:
        """The triangles of each crack in Z-order of their centres (so that runs are compact
        patches, not the long strips of one sweep), in runs of at most GROUP, bounded."""
        if self._groups is None:
            t = len(self.triangles)
            order = np.lexsort((_morton(self.centres), self.crack))
            triangles = np.ascontiguousarray(self.triangles[order])
            crack = np.ascontiguousarray(self.crack[order])
            start = np.zeros(t + 1, np.int64)
            count = _kernels.crack_groups(crack, GROUP, start)
            start = start[: count + 1].copy()
            groups = TriangleGroups(order, triangles, crack, start, np.zeros((t, 4)),
                                    np.zeros((count, 6)), np.zeros((count, 6)),
                                    np.zeros((count, 4)), np.zeros((t, 6)))
            if t:
                _kernels.group_bounds(triangles, start, groups.plane, groups.slab,
                                      groups.box, groups.sphere, groups.bounds)
            self._groups = groups
        return self._groups

    def group_candidates(self, points: np.ndarray,
                         radius) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CSR (offsets, indices) of the runs of ``groups`` whose bounding sphere comes within
        the radius (scalar or per point) of each point, in increasing order (so their
        triangles are too), and the (m,) bool mask of points with any."""
        if self._group_spheres is None:
            sphere = self.groups().sphere
            self._group_spheres = SphereIndex(sphere[:, :3], sphere[:, 3], split_tail=False)
        return self._group_spheres.candidates(points, radius)

    def segment_grid(self, cell: float) -> tuple:
        """The front segments in a dense grid (``mls._transparency_kernels.segment_grid``)
        with cells of at least ``cell`` [m] (and at most 64 per axis): (lo, cell, dims,
        start, items)."""
        grids = self._segment_grids
        if cell not in grids:
            ends = self.front_segments.reshape(-1, 3)
            lo = ends.min(axis=0) if len(ends) else np.zeros(3)
            extent = (ends.max(axis=0) - lo) if len(ends) else np.zeros(3)
            size = max(float(cell), float(extent.max()) / 64.0, 1e-12)
            dims = np.minimum(np.floor(extent / size).astype(np.int64) + 1, 65)
            start, items = mls_kernels.segment_grid(self.front_segments, lo, size, dims)
            grids[cell] = (lo, size, dims, start, items)
        return grids[cell]


def set_crack_fronts(surfaces: list[CrackSurface], fronts) -> None:
    """Every surface's front segments from the fronts (objects with ``nodes``, ``closed``
    and ``crack``): surface c takes the segments of the fronts of crack c, in their order
    (several after a split, §3.3)."""
    nodes = np.concatenate([f.nodes for f in fronts]) if fronts else np.zeros((0, 3))
    segments, owner = _polyline_segments(nodes, np.array([len(f.nodes) for f in fronts],
                                                         np.int64),
                                         np.array([bool(f.closed) for f in fronts], bool))
    crack = np.array([f.crack for f in fronts], np.int64)[owner]
    order = np.argsort(crack, kind="stable")
    segments = segments[order]
    bounds = np.searchsorted(crack[order], np.arange(len(surfaces) + 1))
    for c, surface in enumerate(surfaces):
        surface.segments = segments[bounds[c]:bounds[c + 1]]


def _polyline_segments(nodes: np.ndarray, sizes: np.ndarray,
                       closed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The segments (s, 2, 3) of polylines stored one after another in ``nodes`` (k, 3),
    sizes[f] nodes each, closed[f] for a loop, in order, and (s,) the polyline of each. A
    loop closes back to its first node; an open polyline has no segment from its last node;
    a single node is a point segment."""
    count = len(nodes)
    start = np.repeat(np.cumsum(sizes) - sizes, sizes)
    size = np.repeat(sizes, sizes)
    loop = np.repeat(closed, sizes)
    last = np.arange(count) - start == size - 1
    rows = np.flatnonzero(loop | ~last | (size == 1))
    end = np.where(last, np.where(loop, start, np.arange(count)), np.arange(count) + 1)
    owner = np.repeat(np.arange(len(sizes)), sizes)
    return np.stack([nodes[rows], nodes[end[rows]]], axis=1).reshape(-1, 2, 3), owner[rows]


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """The 10 low bits of v (int64) moved to every third bit."""
    v = (v | (v << 16)) & 0x030000FF
    v = (v | (v << 8)) & 0x0300F00F
    v = (v | (v << 4)) & 0x030C30C3
    return (v | (v << 2)) & 0x09249249


def _morton(points: np.ndarray) -> np.ndarray:
    """(m,) int64 Z-order codes of points on a 1024³ grid over their bounding box."""
    if len(points) == 0:
        return np.zeros(0, np.int64)
    lo = points.min(axis=0)
    extent = max(float((points.max(axis=0) - lo).max()), 1e-300)
    q = np.minimum(((points - lo) * (1023.0 / extent)).astype(np.int64), 1023)
    return _spread_bits(q[:, 0]) | (_spread_bits(q[:, 1]) << 1) | (_spread_bits(q[:, 2]) << 2)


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
