"""Sampling of fracture surfaces with surfels (Pauly et al. 2005, §3.2, Fig. 3).

A crack node that has moved farther than the surfel radius since its last pair emits a new
pair: two surfels with the same position and radius and opposite normals, one on each of
the crack's two sheets. Spline insertion keeps crack nodes closer than a radius along the
front, so the sheets stay hole-free. Each new surfel is embedded in the nodes it sees from
its own side: its normal points out of the piece it moves with, so it sees the nodes behind
its face (its visibility point is offset a hair against its normal). The + surfel of a pair
(normal along the crack's reference normal) is the face of the material on the − side.
"""

from __future__ import annotations

import numpy as np

from phyxel.fracture.front import CrackFront
from phyxel.mls.embedding import append_embedding, build_embedding
from phyxel.mls.transparency import normalise, visible_from_anchor
from phyxel.state import SHEET_FRACTURE

__all__ = ["SIDE_OFFSET", "emit_surfels", "own_side", "visibility_points"]

SIDE_OFFSET = 1e-3
"""Offset of a fracture surfel's visibility point against its normal, in surfel radii."""


def visibility_points(surfels, rows: np.ndarray) -> np.ndarray:
    """Rest points (len(rows), 3) from which the surfels ``rows`` see the nodes: boundary
    surfels from where they are, fracture surfels from just behind their own face (inside
    the piece their outward normal bounds)."""
    offset = np.where(surfels.kind[rows] == SHEET_FRACTURE, -SIDE_OFFSET * surfels.radius[rows],
                      0.0)
    return surfels.rest_position[rows] + offset[:, None] * surfels.rest_normal[rows]


def own_side(offset: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(m,) bool: whether the node at ``offset`` (m, 3) [m] from a fracture surfel's
    visibility point lies on the surfel's own side of its face, behind its outward unit
    ``normal`` (m, 3)."""
    return np.einsum("ij,ij->i", offset, normal) < 0.0


def _flat_tangents(fronts: list[CrackFront]) -> np.ndarray:
    """``tangents`` of every front, concatenated in front order."""
    sizes = np.array([f.count for f in fronts], np.int64)
    start = np.repeat(np.cumsum(sizes) - sizes, sizes)
    stop = start + np.repeat(sizes, sizes)
    closed = np.repeat([f.closed for f in fronts], sizes)
    i = np.arange(int(sizes.sum()))
    last, first = i + 1 >= stop, i == start
    forward = np.where(last, np.where(closed, start, i), i + 1)
    backward = np.where(first, np.where(closed, stop - 1, i), i - 1)
    nodes = np.concatenate([f.nodes for f in fronts])
    t = nodes[forward] - nodes[backward]
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    return np.divide(t, norm, out=np.zeros_like(t), where=norm > 0)


def emit_surfels(world, fronts: list[CrackFront], radii, reference_normals) -> int:
    """Emit surfel pairs at the crack nodes that travelled at least their front's surfel
    radius [m] since their last pair; the normals are the front's local plane normal t × d,
    oriented along the crack's reference normal for the + sheet. All fronts are appended in
    one go. Returns the number of surfels added."""
    if not fronts:
        return 0
    sizes = np.array([f.count for f in fronts], np.int64)
    radius_of = np.repeat(np.asarray(radii, float), sizes)
    travel = np.concatenate([f.travel for f in fronts])
    emit = travel >= radius_of
    if not emit.any():
        return 0
    owner = np.repeat(np.arange(len(fronts)), sizes)[emit]
    direction = np.concatenate([f.direction for f in fronts])[emit]
    reference = np.asarray(reference_normals, float).reshape(-1, 3)[owner]
    normal = np.cross(_flat_tangents(fronts)[emit], direction)
    length = np.linalg.norm(normal, axis=1)
    flat = length < 1e-9 * np.maximum(np.linalg.norm(direction, axis=1), 1e-300)
    normal[flat] = reference[flat]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal[np.einsum("ij,ij->i", normal, reference) < 0] *= -1.0
    points = np.concatenate([f.nodes for f in fronts])[emit]
    sheet = np.array([world.crack_sheets[f.crack] for f in fronts], np.int64)[owner]
    body = np.array([world.sheets[world.crack_sheets[f.crack]].body for f in fronts])[owner]
    start = 0
    for f, k in zip(fronts, sizes, strict=True):
        f.travel = np.where(emit[start:start + k], 0.0, f.travel)
        start += k
    # per front, its + surfels then its − surfels
    order = np.lexsort((np.arange(2 * len(owner)), np.repeat([0, 1], len(owner)),
                        np.concatenate([owner, owner])))
    positions = np.concatenate([points, points])[order]
    normals = np.concatenate([normal, -normal])[order]
    sheets = np.concatenate([sheet, sheet + 1])[order]
    bodies = np.concatenate([body, body])[order]
    radius = np.concatenate([radius_of[emit], radius_of[emit]])[order]
    count = len(positions)
    rows = world.surfels.append(rest_position=positions, rest_normal=normals, radius=radius,
                                sheet=sheets, kind=np.full(count, SHEET_FRACTURE), body=bodies)
    nodes = world.nodes
    probe = visibility_points(world.surfels, rows)
    more = build_embedding(probe, bodies, nodes.rest_position, nodes.support_radius,
                           nodes.body)
    # its own crack: the nodes on the surfel's side of the local plane (behind its outward
    # normal); the other cracks: what the nearest node on that side sees
    source = more.source()
    side = own_side(nodes.rest_position[more.indices] - probe[source], normals[source])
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
