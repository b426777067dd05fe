"""Outer surfels cut by a crack get a copy across it.

A surfel follows one piece (``surfel_parts``). An outer surfel whose disc a crack cuts covers
both sides of the crack's seam with the outer surface, but moves with the piece its centre
lies in: the strip of the other piece's surface that only this disc covered is open once
the pieces part (Pauly et al. 2005, §3.1: each piece is bounded by its own sheets, which meet
at a crease). So a boundary surfel whose disc a crack cuts gets a copy on the crack's other
side, a quarter radius beyond the crossing along the spoke that meets the crack nearest the
centre, with the same normal, radius and sheet, embedded in the nodes it sees from there.
At render time both are clipped at the crease with the fracture face, each on its own side
(``phyxel.render.creases``). Each surfel is split once (``Surfels.split``).
"""

from __future__ import annotations

import numpy as np

from phyxel.fracture.queries import crack_crossings
from phyxel.mls.embedding import append_embedding, build_embedding
from phyxel.mls.transparency import normalise, visible_from_anchor
from phyxel.state import SHEET_BOUNDARY

__all__ = ["SPOKES", "BEYOND", "split_cut_surfels"]

SPOKES = 8
"""Radii of a disc tested against the crack triangles."""
BEYOND = 0.25
"""Distance of a copy's centre beyond the crack, in surfel radii."""


def _spokes(normal: np.ndarray) -> np.ndarray:
    """(m, SPOKES, 3) unit directions in the tangent planes of the unit ``normal`` (m, 3)."""
    helper = np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(normal, u)
    angle = 2 * np.pi * np.arange(SPOKES) / SPOKES
    return np.cos(angle)[None, :, None] * u[:, None] + np.sin(angle)[None, :, None] * v[:, None]


def _anchors(world, points: np.ndarray, body: np.ndarray, cracks) -> np.ndarray:
    """(m,) for each rest point (m, 3) of a body (m,), the nearest node that embeds it and
    that it reaches without crossing a crack (−1: none)."""
    nodes = world.nodes
    more = build_embedding(points, body, nodes.rest_position, nodes.support_radius, nodes.body)
    source = more.source()
    ends = nodes.rest_position[more.indices]
    clear = ~np.isfinite(crack_crossings(cracks, points[source], ends,
                                         np.full(len(source), -1, np.int64))[0])
    distance = np.where(clear, np.linalg.norm(ends - points[source], axis=1), np.inf)
    order = np.lexsort((distance, source))
    nearest = order[more.offsets[:-1][np.diff(more.offsets) > 0]]
    anchor = np.full(len(points), -1, np.int64)
    has = np.isfinite(distance[nearest])
    anchor[source[nearest[has]]] = more.indices[nearest[has]]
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
    centre, radius = surfels.rest_position[rows], surfels.radius[rows]
    spoke = _spokes(surfels.rest_normal[rows]).reshape(-1, 3)
    start = np.repeat(centre, SPOKES, axis=0)
    t, _, point = crack_crossings(swept, start, start + np.repeat(radius, SPOKES)[:, None]
                                  * spoke, np.full(len(start), -1, np.int64))
    t = t.reshape(-1, SPOKES)
    cut = np.isfinite(t).any(axis=1)
    if not cut.any():
        return np.zeros(0, np.int64)
    first = np.argmin(t, axis=1)[cut]
    which = np.flatnonzero(cut) * SPOKES + first
    rows, radius = rows[cut], radius[cut]
    copy = point[which] + BEYOND * radius[:, None] * spoke[which]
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
