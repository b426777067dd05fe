"""Outer surfels cut by a crack get a copy across it.

A surfel follows one piece (``surfel_parts``). An outer surfel whose disc a crack cuts covers
both sides of the crack's seam with the outer surface, but moves with the piece its centre
lies in: the strip of the other piece's surface that only this disc covered is open once
the pieces part (Pauly et al. 2005, §3.1: each piece is bounded by its own sheets, which meet
at a crease). So a boundary surfel whose disc a crack cuts gets a copy on the crack's other
side, a quarter radius beyond the crossing nearest the centre on one of ``DIAMETERS``
diameters, away from the centre, with the same normal, radius and sheet, embedded in the
nodes it sees from there. At render time both are clipped at the crease with the fracture
face, each on its own side (``phyxel.render.creases``). Each surfel is split once
(``Surfels.split``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from phyxel.fracture.queries import crack_crossings
from phyxel.mls.embedding import append_embedding, build_embedding
from phyxel.mls.transparency import normalise, visible_from_anchor
from phyxel.state import SHEET_BOUNDARY, SHEET_FRACTURE

__all__ = ["BEYOND", "CLOSEST", "DIAMETERS", "split_cut_surfels"]

DIAMETERS = 4
"""Diameters of a disc tested against the crack triangles (at right angles): a crack that
misses both cuts off at most the corners beyond 0.71 radii, which the neighbours cover."""
BEYOND = 0.25
"""Distance of a copy's centre beyond the crack, in surfel radii."""
CLOSEST = 6
"""Nodes tested, nearest first, for the one a copy sees the others through."""


def _diameters(normal: np.ndarray) -> np.ndarray:
    """(m, DIAMETERS, 3) unit directions in the tangent planes of the unit ``normal`` (m, 3),
    half a turn around."""
    helper = np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(normal, u)
    angle = np.pi * np.arange(DIAMETERS) / DIAMETERS
    return np.cos(angle)[None, :, None] * u[:, None] + np.sin(angle)[None, :, None] * v[:, None]


def _anchors(world, points: np.ndarray, body: np.ndarray, cracks) -> np.ndarray:
    """(m,) for each rest point (m, 3) of a body (m,), the nearest of the ``CLOSEST`` nodes
    that embed it that it reaches without crossing a crack (−1: none): the nearest first,
    the next only for the points whose nearer ones were across a crack."""
    nodes = world.nodes
    more = build_embedding(points, body, nodes.rest_position, nodes.support_radius, nodes.body)
    source = more.source()
    distance = np.linalg.norm(nodes.rest_position[more.indices] - points[source], axis=1)
    order = np.lexsort((distance, source))  # per point, nearest node first
    count = np.diff(more.offsets)
    anchor = np.full(len(points), -1, np.int64)
    open_ = np.flatnonzero(count > 0)
    for rank in range(CLOSEST):
        open_ = open_[count[open_] > rank]
        if len(open_) == 0:
            break
        pairs = order[more.offsets[open_] + rank]
        crossed = np.isfinite(crack_crossings(cracks, points[open_],
                                              nodes.rest_position[more.indices[pairs]],
                                              np.full(len(open_), -1, np.int64))[0])
        anchor[open_[~crossed]] = more.indices[pairs[~crossed]]
        open_ = open_[crossed]
    return anchor


def split_cut_surfels(world, swept, candidates: np.ndarray, cracks) -> np.ndarray:
    """Copy the boundary surfels among ``candidates`` (indices) not split before whose disc
    the triangles ``swept`` (a CrackSet) cut, across the crack (see the module docstring);
    ``cracks`` (every crack, a CrackIndex) decides the node a copy sees the others from.
    Returns the rows of the copies."""
    surfels, nodes = world.surfels, world.nodes
    rows = np.asarray(candidates, np.int64)
    rows = rows[(surfels.kind[rows] == SHEET_BOUNDARY) & (surfels.split[rows] == 0)]
    if len(rows) == 0 or len(swept) == 0:
        return np.zeros(0, np.int64)
    # a disc the crack cuts has a point of the crack within a radius of its centre, so a
    # fracture surfel within two (the fracture sheets cover the crack to a radius)
    fracture = surfels.kind == SHEET_FRACTURE
    if not fracture.any():
        return np.zeros(0, np.int64)
    reach = 2.0 * surfels.radius[rows]
    gap, _ = cKDTree(surfels.rest_position[fracture]).query(
        surfels.rest_position[rows], distance_upper_bound=float(reach.max()))
    rows = rows[gap <= reach]
    if len(rows) == 0:
        return np.zeros(0, np.int64)
    centre, radius = surfels.rest_position[rows], surfels.radius[rows]
    axis = _diameters(surfels.rest_normal[rows]).reshape(-1, 3)
    reach = np.repeat(radius, DIAMETERS)[:, None] * axis
    middle = np.repeat(centre, DIAMETERS, axis=0)
    t, _, point = crack_crossings(swept, middle - reach, middle + reach,
                                  np.full(len(axis), -1, np.int64))
    offset = np.einsum("ij,ij->i", point - middle, axis)  # signed, along the diameter
    offset = np.where(np.isfinite(t), offset, np.inf).reshape(-1, DIAMETERS)
    cut = np.isfinite(offset).any(axis=1)
    if not cut.any():
        return np.zeros(0, np.int64)
    # the crossing nearest the centre; the copy goes on beyond it, away from the centre
    nearest = np.argmin(np.abs(offset), axis=1)[cut]
    which = np.flatnonzero(cut) * DIAMETERS + nearest
    rows, radius = rows[cut], radius[cut]
    away = np.where(offset[cut, nearest] < 0, -1.0, 1.0)[:, None] * axis[which]
    copy = point[which] + BEYOND * radius[:, None] * away
    anchor = _anchors(world, copy, surfels.body[rows], cracks)
    keep = anchor >= 0  # a copy that reaches no node without crossing a crack is not made
    rows, radius, copy, anchor = rows[keep], radius[keep], copy[keep], anchor[keep]
    if len(rows) == 0:
        return np.zeros(0, np.int64)
    body = surfels.body[rows]
    more = build_embedding(copy, body, nodes.rest_position, nodes.support_radius, nodes.body)
    more.raw *= visible_from_anchor(world.neighborhood, more.offsets, more.indices, anchor)
    normalise(more, np.arange(len(rows)))
    surfels.split[rows] = 1
    added = surfels.append(rest_position=copy, rest_normal=surfels.rest_normal[rows],
                           radius=radius, sheet=surfels.sheet[rows], kind=surfels.kind[rows],
                           body=body, split=np.ones(len(rows), np.int8))
    world.embedding = append_embedding(world.embedding, more)
    world.surfel_cuts.extend(len(more.indices))
    return added
