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

from dataclasses import dataclass

import numpy as np

from phyxel.fracture.front import CrackFront
from phyxel.mls.embedding import append_embedding, build_embedding
from phyxel.mls.transparency import normalise, visible_from_anchor
from phyxel.state import SHEET_FRACTURE

__all__ = ["LAST_TRAVEL", "SIDE_OFFSET", "LastPairs", "emit_surfels", "last_pairs", "own_side",
           "visibility_points"]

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


@dataclass
class LastPairs:
    """Crack nodes that leave their front this step (they reached a surface, or their front
    ended) and have travelled since their last pair: each leaves a last pair where it
    stopped, so the sheets reach the surface the front ran into (see ``last_pairs``).

    points : (m, 3) float64 rest positions [m]; tangents, directions : (m, 3) float64 the
    front's tangent and last propagation direction there; radius : (m,) float64 [m];
    crack : (m,) int64 the crack."""

    points: np.ndarray
    tangents: np.ndarray
    directions: np.ndarray
    radius: np.ndarray
    crack: np.ndarray

    @staticmethod
    def concatenate(parts: list[LastPairs]) -> LastPairs:
        fields = ("points", "tangents", "directions", "radius", "crack")
        if not parts:
            return LastPairs(*(np.zeros((0, 3)),) * 3, np.zeros(0), np.zeros(0, np.int64))
        return LastPairs(*(np.concatenate([getattr(p, name) for p in parts])
                           for name in fields))


LAST_TRAVEL = 0.25
"""A node leaving its front leaves a last pair if it travelled this many surfel radii since
its last pair: the points of its final row are then within √(1/16 + 1/4) ≈ 0.56 radii of
the pairs before (its own, and its neighbours' at most a radius apart along the front).
(At half a radius, 1 ray of 192,000 still left the pulled penny bar at a corner where the
crack ended.)"""


def last_pairs(front: CrackFront, rows: np.ndarray, points: np.ndarray, radius: float,
               travel: float = LAST_TRAVEL) -> LastPairs:
    """The last pairs of ``front``'s nodes ``rows`` (k,) at ``points`` (k, 3) [m], those that
    travelled ``travel`` surfel radii (``radius`` [m]) since their last pair (any distance
    at all with ``travel`` 0)."""
    rows = np.asarray(rows, np.int64)
    keep = (front.travel[rows] >= travel * radius) & (front.travel[rows] > 0.0)
    rows, points = rows[keep], np.asarray(points, float).reshape(-1, 3)[keep]
    if len(rows) == 0:
        return LastPairs.concatenate([])
    return LastPairs(points, _flat_tangents([front])[rows], front.direction[rows],
                     np.full(len(rows), radius), np.full(len(rows), front.crack, np.int64))


def emit_surfels(world, fronts: list[CrackFront], radii, reference_normals,
                 last: LastPairs | None = None) -> int:
    """Emit surfel pairs at the crack nodes that travelled at least their front's surfel
    radius [m] since their last pair, and the ``last`` pairs of nodes that left their
    fronts; the normals are the front's local plane normal t × d, oriented along the
    crack's reference normal for the + sheet. All are appended in one go. Returns the
    number of surfels added."""
    last = LastPairs.concatenate([]) if last is None else last
    if not fronts and not len(last.points):
        return 0
    sizes = np.array([f.count for f in fronts], np.int64)
    radius_of = np.repeat(np.asarray(radii, float), sizes)
    travel = np.concatenate([f.travel for f in fronts] or [np.zeros(0)])
    emit = travel >= radius_of
    if not emit.any() and not len(last.points):
        return 0
    owner = np.repeat(np.arange(len(fronts)), sizes)[emit]
    crack = np.concatenate([np.array([f.crack for f in fronts], np.int64)[owner], last.crack])
    direction = np.concatenate([f.direction for f in fronts] or [np.zeros((0, 3))])[emit]
    direction = np.concatenate([direction, last.directions])
    tangent = np.concatenate([_flat_tangents(fronts)[emit] if fronts else np.zeros((0, 3)),
                              last.tangents])
    reference = np.concatenate([np.asarray(reference_normals, float).reshape(-1, 3)[owner],
                                np.array([world.crack_surfaces[c].normal for c in last.crack],
                                         float).reshape(-1, 3)])
    normal = np.cross(tangent, direction)
    length = np.linalg.norm(normal, axis=1)
    flat = length < 1e-9 * np.maximum(np.linalg.norm(direction, axis=1), 1e-300)
    normal[flat] = reference[flat]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal[np.einsum("ij,ij->i", normal, reference) < 0] *= -1.0
    points = np.concatenate([np.concatenate([f.nodes for f in fronts] or [np.zeros((0, 3))])[emit],
                             last.points])
    sheet = np.array([world.crack_sheets[c] for c in crack], np.int64).reshape(-1)
    body = np.array([world.sheets[s].body for s in sheet], np.int64).reshape(-1)
    radius = np.concatenate([radius_of[emit], last.radius])
    owner = np.concatenate([owner, np.full(len(last.points), len(fronts))])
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
    radius = np.concatenate([radius, radius])[order]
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
