"""Outer surfels cut by a crack get a copy across it.

A surfel follows one piece (``surfel_parts``). An outer surfel whose disc a crack cuts covers
both sides of the crack's seam with the outer surface, but moves with the piece its centre
lies in: the strip of the other piece's surface that only this disc covered is open once
the pieces part (Pauly et al. 2005, §3.1: each piece is bounded by its own sheets, which meet
at a crease). So a boundary surfel whose disc a crack cuts gets a copy on the crack's other
side, with the same normal, radius and sheet, a quarter radius beyond the line where the
crack meets the disc, embedded in the nodes it sees from there. At render time both are
clipped at the crease with the fracture face, each on its own side
(``phyxel.render.creases``). Each surfel is split once (``Surfels.split``).

The crack near a disc is the tangent plane of its nearest fracture surfel: the fracture
sheets cover the crack to a surfel radius (their seam with the outer surface too), so a crack
through a disc has one within two radii of its centre. A plane, not the crack's triangles:
testing diameters of every disc near a crack against them cost 0.9 s in the first 10 frames
of the plate (8,000 discs against 47,000 small triangles), the plane 0.14 s in all; where the crack
ends short of the disc, the copy is a harmless duplicate on the same side.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from phyxel.mls.embedding import append_embedding, build_embedding
from phyxel.mls.transparency import normalise, visible_from_anchor
from phyxel.state import SHEET_BOUNDARY, SHEET_FRACTURE

__all__ = ["BEYOND", "ON_SURFACE", "split_cut_surfels"]

BEYOND = 0.25
"""Distance of a copy's centre beyond the crack, in surfel radii."""
ON_SURFACE = 0.1
"""A copy is made only if its centre and its rim lie within this many surfel radii of the
outer surface."""


def split_cut_surfels(world, candidates: np.ndarray) -> np.ndarray:
    """Copy the boundary surfels among ``candidates`` (indices) not split before whose disc
    a crack cuts, across the crack (see the module docstring). Returns the rows of the
    copies."""
    surfels, nodes = world.surfels, world.nodes
    rows = np.asarray(candidates, np.int64)
    rows = rows[(surfels.kind[rows] == SHEET_BOUNDARY) & (surfels.split[rows] == 0)]
    if len(rows) == 0:
        return np.zeros(0, np.int64)
    # the crack's plane near a disc: the tangent plane of its nearest fracture surfel (the
    # fracture sheets cover the crack to a radius, so a crack through a disc has one
    # within two radii of its centre)
    fracture = np.flatnonzero(surfels.kind == SHEET_FRACTURE)
    if len(fracture) == 0:
        return np.zeros(0, np.int64)
    centre, radius = surfels.rest_position[rows], surfels.radius[rows]
    gap, nearest = cKDTree(surfels.rest_position[fracture]).query(
        centre, distance_upper_bound=2.0 * float(radius.max()))
    near = gap <= 2.0 * radius
    nearest = fracture[nearest[near]]
    rows, centre, radius = rows[near], centre[near], radius[near]
    near = surfels.body[nearest] == surfels.body[rows]
    rows, centre, radius, nearest = rows[near], centre[near], radius[near], nearest[near]
    # where that plane meets the disc: along u, the disc's direction of steepest approach
    normal, plane = surfels.rest_normal[rows], surfels.rest_normal[nearest]
    u = plane - np.einsum("ij,ij->i", plane, normal)[:, None] * normal
    slope = np.linalg.norm(u, axis=1)
    u = np.divide(u, slope[:, None], out=np.zeros_like(u), where=slope[:, None] > 1e-6)
    height = np.einsum("ij,ij->i", surfels.rest_position[nearest] - centre, plane)
    offset = np.divide(height, slope, out=np.full_like(height, np.inf), where=slope > 1e-6)
    cut = np.abs(offset) < radius  # the line crosses the disc
    if not cut.any():
        return np.zeros(0, np.int64)
    rows, radius, offset, u = rows[cut], radius[cut], offset[cut], u[cut]
    point, plane = surfels.rest_position[nearest[cut]], plane[cut]
    # the copy: a quarter radius beyond the line, away from the centre
    away = np.where(offset < 0, -1.0, 1.0)[:, None] * u
    copy = surfels.rest_position[rows] + (offset[:, None] * u
                                          + BEYOND * radius[:, None] * away)
    body = surfels.body[rows]
    # a copy across an edge of the outer surface would stick out of the solid (and grow at
    # render time, clipped by one sheet too few, to a sail three radii wide): only copies
    # whose centre and rim lie on the surface are made
    side = np.cross(surfels.rest_normal[rows], away)
    rim = copy[:, None] + radius[:, None, None] * np.stack([away, -away, side, -side], axis=1)
    probe = np.concatenate([copy[:, None], rim], axis=1)  # (m, 5, 3)
    on = np.zeros(len(rows), bool)
    for b in np.unique(body):
        mine = np.flatnonzero(body == b)
        gap = world.model.bodies[b].signed_distance(probe[mine].reshape(-1, 3))
        on[mine] = (np.abs(gap).reshape(-1, 5) <= ON_SURFACE * radius[mine, None]).all(axis=1)
    rows, radius, copy, point, plane, body = (a[on] for a in (rows, radius, copy, point,
                                                              plane, body))
    if len(rows) == 0:
        return np.zeros(0, np.int64)
    more = build_embedding(copy, body, nodes.rest_position, nodes.support_radius, nodes.body)
    # it sees what the nearest node on its side of the plane sees (as a new fracture
    # surfel does, ``surfels.emit_surfels``); a copy with no node there is not made
    source = more.source()
    ends = nodes.rest_position[more.indices]
    side = np.einsum("ij,ij->i", ends - point[source], plane[source]) * \
        np.einsum("ij,ij->i", copy - point, plane)[source] > 0.0
    distance = np.where(side, np.linalg.norm(ends - copy[source], axis=1), np.inf)
    order = np.lexsort((distance, source))
    first = order[more.offsets[:-1][np.diff(more.offsets) > 0]]
    anchor = np.full(len(rows), -1, np.int64)
    has = np.isfinite(distance[first])
    anchor[source[first[has]]] = more.indices[first[has]]
    keep = anchor >= 0
    if not keep.all():
        rows, radius, copy, anchor, body = (a[keep] for a in (rows, radius, copy, anchor, body))
        if len(rows) == 0:
            return np.zeros(0, np.int64)
        more = build_embedding(copy, body, nodes.rest_position, nodes.support_radius,
                               nodes.body)
    more.raw *= visible_from_anchor(world.neighborhood, more.offsets, more.indices, anchor)
    normalise(more, np.arange(len(rows)))
    surfels.split[rows] = 1
    added = surfels.append(rest_position=copy, rest_normal=surfels.rest_normal[rows],
                           radius=radius, sheet=surfels.sheet[rows], kind=surfels.kind[rows],
                           body=body, split=np.ones(len(rows), np.int8))
    world.embedding = append_embedding(world.embedding, more)
    world.surfel_cuts.extend(len(more.indices))
    return added
