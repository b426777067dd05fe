"""Sampling of fracture surfaces with surfels (Pauly et al. 2005, §3.2, Fig. 3).

A crack node that has moved farther than the surfel radius since its last pair emits a new
pair: two surfels with the same position and radius and opposite normals, one on each of
the crack's two sheets. Spline insertion keeps crack nodes closer than a radius along the
front, so the sheets stay hole-free. Each new surfel is embedded in the nodes it sees from
its own side (its visibility point is offset a hair along its normal, DESIGN.md "Sides").
"""

from __future__ import annotations

import numpy as np

from phyxel.fracture.front import CrackFront, tangents
from phyxel.mls.embedding import append_embedding, build_embedding
from phyxel.mls.transparency import normalise, visible_from_anchor
from phyxel.state import SHEET_FRACTURE

__all__ = ["SIDE_OFFSET", "emit_surfels", "visibility_points"]

SIDE_OFFSET = 1e-3
"""Offset of a fracture surfel's visibility point along its normal, in surfel radii."""


def visibility_points(surfels, rows: np.ndarray) -> np.ndarray:
    """Rest points (len(rows), 3) from which the surfels ``rows`` see the nodes: boundary
    surfels from where they are, fracture surfels from just off their own face."""
    offset = np.where(surfels.kind[rows] == SHEET_FRACTURE, SIDE_OFFSET * surfels.radius[rows],
                      0.0)
    return surfels.rest_position[rows] + offset[:, None] * surfels.rest_normal[rows]


def _pairs(world, front: CrackFront, radius: float, reference_normal: np.ndarray):
    """Positions, normals, sheets and body of the surfel pairs one front emits now."""
    emit = front.travel >= radius
    if not emit.any():
        return None
    t = tangents(front.nodes, front.closed)[emit]
    normal = np.cross(t, front.direction[emit])
    length = np.linalg.norm(normal, axis=1)
    flat = length < 1e-9 * np.maximum(np.linalg.norm(front.direction[emit], axis=1), 1e-300)
    normal[flat] = reference_normal
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal[normal @ reference_normal < 0] *= -1.0
    points = front.nodes[emit]
    sheet = world.crack_sheets[front.crack]
    front.travel[emit] = 0.0
    return (np.concatenate([points, points]), np.concatenate([normal, -normal]),
            np.repeat([sheet, sheet + 1], len(points)), world.sheets[sheet].body)


def emit_surfels(world, fronts: list[CrackFront], radii, reference_normals) -> int:
    """Emit surfel pairs at the crack nodes that travelled at least their front's surfel
    radius [m] since their last pair; the normals are the front's local plane normal t × d,
    oriented along the crack's reference normal for the + sheet. All fronts are appended in
    one go. Returns the number of surfels added."""
    parts = [(p, r) for f, r, n in zip(fronts, radii, reference_normals, strict=True)
             if (p := _pairs(world, f, r, n)) is not None]
    if not parts:
        return 0
    positions = np.concatenate([p[0] for p, _ in parts])
    normals = np.concatenate([p[1] for p, _ in parts])
    sheets = np.concatenate([p[2] for p, _ in parts])
    bodies = np.concatenate([np.full(len(p[0]), p[3]) for p, _ in parts])
    radius = np.concatenate([np.full(len(p[0]), r) for p, r in parts])
    count = len(positions)
    rows = world.surfels.append(rest_position=positions, rest_normal=normals, radius=radius,
                                sheet=sheets, kind=np.full(count, SHEET_FRACTURE), body=bodies)
    nodes = world.nodes
    probe = visibility_points(world.surfels, rows)
    more = build_embedding(probe, bodies, nodes.rest_position, nodes.support_radius,
                           nodes.body, tree=world.rest_tree)
    # its own crack: the nodes on the surfel's side of the local plane; the other cracks:
    # what the nearest node on that side sees
    source = more.source()
    ahead = np.einsum("ij,ij->i", nodes.rest_position[more.indices] - probe[source],
                      normals[source])
    side = ahead > 0.0
    anchor = np.full(count, -1, np.int64)
    distance = np.linalg.norm(nodes.rest_position[more.indices] - probe[source], axis=1)
    candidate = np.where(side, distance, np.inf)
    order = np.lexsort((candidate, source))
    first = order[more.offsets[:-1][np.diff(more.offsets) > 0]]
    has = np.isfinite(candidate[first])
    anchor[source[first[has]]] = more.indices[first[has]]
    more.raw *= side & visible_from_anchor(world.neighborhood, more.offsets, more.indices, anchor)
    normalise(more, np.arange(count))
    world.embedding = append_embedding(world.embedding, more)
    world.surfel_cuts.extend(len(more.indices))
    return count
