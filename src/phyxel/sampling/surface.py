"""Surfels: a blue-noise sampling of a shape's boundary by overlapping discs.

The boundary of a solid is a set of surface sheets, each a collection of overlapping discs
(surfels); sharp creases are where sheets intersect and are resolved at render time
(Pauly et al. 2005, §3.1; Pauly et al. 2003).

Sampling (:func:`sample_surface`):

1. draw ``OVERSAMPLE × count`` random, area-uniform candidates on the boundary
   (``Shape.surface_samples``), each with its outward normal and sheet;
2. thin them to exactly ``count`` by weighted sample elimination (Yuksel 2015): a Poisson-disk
   (blue-noise) set, evenly spread with no two samples very close. Elimination ignores
   sheets, so spacing stays even across creases; every surfel keeps the sheet of the candidate
   it came from, so a surfel at a crease belongs to exactly one sheet;
3. choose each radius so the discs leave no hole (:func:`coverage_radius`).

Why these radii. A surface point is covered by the surfel nearest to it iff that surfel's
radius reaches the farthest point of its (restricted) Voronoi cell, so each radius is that
reach, measured directly (:func:`coverage_radius`): the surface near a surfel is modelled by
its tangent plane and by the tangent planes of neighbours whose normal deviates (creases,
facets, the far side of a thin wall); on each plane the 3D Voronoi cell of the surfel is a
convex polygon cut out by the bisectors of its ``NEIGHBORS`` nearest surfels, and the radius is
``MARGIN ×`` the distance to the farthest corner (the margin absorbs curvature between the
planes). The random candidates that elimination removed act as probes: a radius never falls
below the distance to a probe that is nearer to it than to any other surfel.

A disc of the cell's area is the smallest disc around the cell, so the summed disc area is at
least the surface area; for blue noise it comes out at 2.2–3.2 × the area at 20k surfels
(a fixed radius of 1.5 × the mean neighbour distance would need about 8 ×, and a fixed
c·sqrt(A/(πk)) needs c ≈ 2.2, i.e. 4.8 ×, because elimination leaves a few larger gaps).
Checked with 3·10⁶ random surface points per shape on boxes, cylinders, spheres, the bunny
and holey_sculpture: no point left uncovered. Walls thinner than about one surfel spacing
(teapot, pipe) can leave rare gaps of a few percent of a radius.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from phyxel.geometry.shapes import Shape, SheetInfo
from phyxel.sampling import _kernels

__all__ = ["SurfaceSamples", "coverage_radius", "eliminate", "sample_surface"]

OVERSAMPLE = 5.0
"""Candidates per surfel before elimination (Yuksel 2015 uses 5)."""

NEIGHBORS = 16
"""Surfels whose bisectors bound a surfel's Voronoi cell."""

MARGIN = 1.05
"""Reach margin for what the planes miss (curvature between surfels)."""

PLANE_COSINE = 0.95
"""Neighbours whose normal deviates more than this (cos) add their tangent plane."""

PLANE_EXTENT = 2.0
"""A neighbour's plane is used up to this × half their distance from their midpoint."""

_ALPHA = 8.0  # Yuksel 2015: weight exponent
_GAMMA = 1.5  # ... and weight-limiting parameters
_BETA = 0.65


@dataclass(frozen=True)
class SurfaceSamples:
    """Surfels of a shape's boundary, in the body frame.

    position : (k, 3) float64, disc centres on the surface [m]
    normal : (k, 3) float64, unit outward normals
    radius : (k,) float64, disc radii [m]
    sheet : (k,) int32, index of the sheet each surfel belongs to
    sheets : the shape's sheets (``sheets[s].creases`` lists the sheets meeting s at a crease)
    """

    position: np.ndarray
    normal: np.ndarray
    radius: np.ndarray
    sheet: np.ndarray
    sheets: tuple[SheetInfo, ...]

    @property
    def count(self) -> int:
        """Number of surfels k."""
        return int(self.position.shape[0])


def sample_surface(shape: Shape, count: int, rng: np.random.Generator) -> SurfaceSamples:
    """Blue-noise surfels covering the boundary of ``shape`` without holes.

    shape : any :class:`~phyxel.geometry.shapes.Shape` (body frame)
    count : number of surfels; exactly this many are returned
    rng : the only source of randomness (same seed, same surfels)
    """
    count = int(count)
    if count < 1:
        raise ValueError(f"surfel count must be at least 1, got {count}")
    area = shape.area
    candidates, normals, sheet = shape.surface_samples(np.sqrt(area / (OVERSAMPLE * count)), rng)
    keep = eliminate(candidates, count, area)
    position = np.ascontiguousarray(candidates[keep])
    normal = np.ascontiguousarray(normals[keep])
    radius = coverage_radius(
        position,
        shape.geometric_normal(position, normal),
        area,
        probes=candidates[~keep],
    )
    return SurfaceSamples(
        position,
        normal,
        radius,
        np.ascontiguousarray(sheet[keep], dtype=np.int32),
        tuple(shape.sheets()),
    )


def eliminate(points: np.ndarray, count: int, area: float) -> np.ndarray:
    """(n,) bool mask that keeps ``count`` of ``points`` as a Poisson-disk set.

    points : (n, 3) float64, random samples on a surface of ``area`` [m²].
    Weighted sample elimination (Yuksel 2015, §3) with the 2D maximal Poisson-disk radius
    r_max = sqrt(A / (2 √3 count)) and weight limiting r_min = r_max (1 - (count/n)^γ) β.
    """
    n = len(points)
    keep = np.ones(n, np.bool_)
    if count >= n:
        return keep
    r_max = np.sqrt(area / (2.0 * np.sqrt(3.0) * count))
    r_min = r_max * (1.0 - (count / n) ** _GAMMA) * _BETA
    offsets, neighbors, distance = _pairs_csr(points, 2.0 * r_max)
    _kernels.eliminate_samples(offsets, neighbors, distance, r_max, r_min, _ALPHA, count, keep)
    return keep


def coverage_radius(
    position: np.ndarray, normal: np.ndarray, area: float, probes: np.ndarray | None = None
) -> np.ndarray:
    """(k,) float64, disc radii [m] under which the surfels cover the whole surface.

    position : (k, 3) float64, surfel centres on the surface [m]
    normal : (k, 3) float64, unit normals of the true surface (face normals for meshes)
    area : surface area [m²]
    probes : (p, 3) float64, optional further surface points [m] the discs must reach
    See the module docstring for the construction.
    """
    k = len(position)
    if k == 1:
        return np.array([np.sqrt(area / np.pi)])
    q = min(NEIGHBORS, k - 1)
    tree = cKDTree(position)
    distance, neighbors = tree.query(position, k=q + 1)
    distance, neighbors = distance[:, 1:], np.ascontiguousarray(neighbors[:, 1:], np.int64)
    unit = np.sqrt(area / (np.pi * k))
    half_size = np.maximum(4.0 * unit, distance[:, -1])
    reach = np.empty(k)
    _kernels.voronoi_reach(
        np.ascontiguousarray(position),
        np.ascontiguousarray(normal),
        neighbors,
        half_size,
        PLANE_COSINE,
        PLANE_EXTENT,
        reach,
    )
    if probes is not None and len(probes):
        probe_distance, nearest = tree.query(probes)
        np.maximum.at(reach, nearest, probe_distance)
    return MARGIN * reach


def _pairs_csr(points: np.ndarray, radius: float):
    """Symmetric CSR of point pairs closer than ``radius``: offsets, neighbours, distances."""
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1]]).astype(np.int64)
    j = np.concatenate([pairs[:, 1], pairs[:, 0]]).astype(np.int64)
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    distance = np.linalg.norm(points[i] - points[j], axis=1)
    offsets = np.zeros(len(points) + 1, np.int64)
    np.cumsum(np.bincount(i, minlength=len(points)), out=offsets[1:])
    return offsets, j, distance
