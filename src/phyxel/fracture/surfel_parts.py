"""Every surfel follows one part.

The crack surfaces cut a surfel's embedding pairs (the transparency method, Pauly et al.
2005, Fig. 4), but a surfel right where a crack meets the surface lies on the crack's edge:
its segments to the nodes on either side may pass just beside the crack's last triangles,
and it keeps weights on two pieces. When the pieces part, it is interpolated between them
and hangs in the air between flying fragments (260 such specks in the Fig. 1 sculpture six
frames after the burst, every one of them weighted across two or more fragments). And a
surfel whose every pair was cut kept its last weights, across the crack, for the same
effect.

So once the cracks changed, a surfel with weight on several parts keeps only the part that
holds most of its raw weight, and a surfel with no visible node at all follows its nearest
node alone: it belongs to the edge of that node's piece. For a fracture surfel that is the
nearest node on its own side, behind its face (``surfels.own_side``): the pairs a front
leaves where it meets the outer surface lie on the crack's edge, where the swept triangles
fold, and may see no node at all; the nearest node regardless of side put half of them on
the piece across the crack (22 of 1,620 fracture surfels of the pulled penny bar), facing
into it, and left the seam of the other piece open.

The parts are the components of the node graph over ω' > 0, and a pair keeps a little
weight as long as one of its two nodes sees the other. A node that cracks left without a
visible neighbour of its own is still in its piece's part when a neighbour sees it, faintly,
yet nothing holds it there, and it flies off. The surfels that weighed it were drawn out
between it and its piece, in lines of specks (Fig. 11: 608 surfels more than a support
radius from any node at frame 30). So, at every read, a surfel of a passive node
(``mls.neighborhood``; an active node is held to its piece by its strain energy) that has
moved apart from all its neighbours, and whose nodes' expansions put it at places more than PARTED
support radii apart, keeps only the nodes that agree with the group holding most of its
weight (``follow_parted_nodes``).
"""

from __future__ import annotations

import numpy as np

from phyxel.fracture.surfels import own_side, visibility_points
from phyxel.mechanics.forces import displacement_gradients, passive_nodes
from phyxel.mls import _kernels as mls_kernels
from phyxel.mls.transparency import _sub_csr, normalise
from phyxel.state import SHEET_FRACTURE

__all__ = ["PARTED", "follow_one_part", "follow_parted_nodes"]

PARTED = 2.0
"""Nodes whose expansions place a surfel more than this many support radii apart have
parted (a smooth field, even a gum stretched tenfold, places it within a fraction of one)."""


def follow_one_part(world) -> np.ndarray:
    """Restrict every surfel's embedding to one part (see the module docstring); returns
    the surfels whose weights changed."""
    from phyxel.contact.topology import fragment_labels  # contact builds on fracture

    embedding = world.embedding
    if len(embedding.indices) == 0:
        return np.zeros(0, np.int64)
    labels = fragment_labels(world).astype(np.int64)
    if labels.max(initial=0) == 0:
        return np.zeros(0, np.int64)
    # the part holding most of each surfel's raw weight, and how many parts it weighs
    best = np.empty(world.surfels.count, np.int64)
    parts_per_surfel = np.empty(world.surfels.count, np.int64)
    mls_kernels.heaviest_parts(embedding.offsets, embedding.indices, embedding.raw, labels,
                               best, parts_per_surfel)
    mixed = np.flatnonzero(parts_per_surfel > 1)
    changed = [mixed]
    if len(mixed):
        sub_offsets, pairs = _sub_csr(embedding.offsets, mixed)
        rows = np.repeat(mixed, np.diff(sub_offsets))
        drop = (embedding.raw[pairs] > 0.0) & (labels[embedding.indices[pairs]] != best[rows])
        embedding.raw[pairs[drop]] = 0.0
        normalise(embedding, mixed)
    # surfels that see no node: their nearest node alone (by rest distance), for a fracture
    # surfel the nearest on its own side (if any)
    blind = np.flatnonzero((parts_per_surfel == 0) & (np.diff(embedding.offsets) > 0))
    if len(blind):
        surfels = world.surfels
        sub_offsets, pairs = _sub_csr(embedding.offsets, blind)
        rows = np.repeat(blind, np.diff(sub_offsets))
        node = world.nodes.rest_position[embedding.indices[pairs]]
        distance = np.linalg.norm(node - surfels.rest_position[rows], axis=1)
        fracture = surfels.kind[blind] == SHEET_FRACTURE
        if fracture.any():
            probe = visibility_points(surfels, blind)[np.repeat(np.arange(len(blind)),
                                                                np.diff(sub_offsets))]
            across = ~own_side(node - probe, surfels.rest_normal[rows])
            across &= np.repeat(fracture, np.diff(sub_offsets))
            # the other side only where a surfel has no node on its own
            own = np.add.reduceat((~across).astype(np.int64), sub_offsets[:-1]) > 0
            distance = np.where(across & np.repeat(own, np.diff(sub_offsets)), np.inf,
                                distance)
        by_distance = np.lexsort((distance, rows))  # per surfel, nearest node first
        single = np.zeros(len(pairs))
        single[by_distance[np.flatnonzero(np.diff(rows[by_distance], prepend=-1))]] = 1.0
        moved = np.add.reduceat(np.abs(embedding.weight[pairs] - single), sub_offsets[:-1]) > 0
        embedding.weight[pairs] = single
        changed.append(blind[moved])
    return np.unique(np.concatenate(changed))


def follow_parted_nodes(world) -> np.ndarray:
    """Drop the embedding pairs of the nodes that have parted from the group holding most of
    a surfel's weight (see the module docstring; ``mls._kernels.parted_pairs``); returns the
    surfels whose weights changed. Nothing to do before the first crack, nor again for the
    same displacement, passive nodes and embedding (``World.parted_key``, which whatever
    changes the surfels' weights clears)."""
    embedding, nbr, nodes = world.embedding, world.neighborhood, world.nodes
    if not world.crack_surfaces or len(embedding.indices) == 0 or nbr.stiffness_weight is None:
        return np.zeros(0, np.int64)
    # the surfels are read several times a frame (the frame, its PLY, its splat axes)
    key = (id(embedding), len(embedding.indices), hash(nodes.displacement.tobytes()),
           hash(nbr.stiffness_weight.tobytes()))
    if world.parted_key == key:
        return np.zeros(0, np.int64)
    world.parted_key = key
    # an active node is held to its piece by its strain energy: only a passive one parts,
    # and only the surfels of a passive node that moved apart from all its neighbours are
    # tested
    passive = passive_nodes(nbr)
    if len(passive) == 0:
        return np.zeros(0, np.int64)
    X, u, G = nodes.rest_position, nodes.displacement, displacement_gradients(nodes, nbr)
    reach = PARTED * nodes.support_radius
    adrift = np.zeros(len(passive), np.bool_)
    mls_kernels.nodes_adrift(passive, nbr.offsets, nbr.indices, X, u, G, reach, adrift)
    if not adrift.any():
        return np.zeros(0, np.int64)
    loose = np.zeros(nodes.count, np.bool_)
    loose[passive[adrift]] = True
    suspects = np.zeros(world.surfels.count, np.bool_)
    mls_kernels.rows_with_any(embedding.offsets, embedding.indices, loose, suspects)
    drop = np.zeros(len(embedding.indices), np.bool_)
    mls_kernels.parted_pairs(np.flatnonzero(suspects), embedding.offsets, embedding.indices,
                             embedding.weight, world.surfels.rest_position, X, u, G, reach,
                             drop)
    pairs = np.flatnonzero(drop)
    if len(pairs) == 0:
        return np.zeros(0, np.int64)
    embedding.raw[pairs] = 0.0
    embedding.weight[pairs] = 0.0
    rows = np.unique(embedding.source()[pairs])
    # the weights left, renormalised (they are the raw weights' shares, or a blind surfel's)
    sub_offsets, sub = _sub_csr(embedding.offsets, rows)
    total = np.add.reduceat(embedding.weight[sub], sub_offsets[:-1])
    embedding.weight[sub] /= np.repeat(total, np.diff(sub_offsets))
    return rows
