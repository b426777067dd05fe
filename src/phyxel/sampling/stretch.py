"""Filling the gaps that strong stretching opens between nodes (Pauly et al. 2005, §4–5).

§4: "strong deformations of the model can lead to a poor spatial discretization of the
simulation volume, which also requires a dynamic adaptation of the sampling resolution. This
is particularly important for highly plastic materials". With fixed support radii (§5: the
neighbours of a highly plastic body are found anew around its current shape), a node loses
the neighbours that the flow carried out of its support. The Ω criterion does not see this
when the stretch keeps the volume: the node's own layer is squeezed as much as its
neighbouring layers are pulled away, so it still counts Ω_min nodes, but they lie in a plane
(the initial octree sampling is close to a lattice), the moment matrix loses rank and the
layers come apart.

So at a re-reference every node pair of the old graph that the flow stretched (its length
grew by more than STRETCHED and it now spans more than REACH of the smaller support) gets a
node at its midpoint, unless another node (old or new) is within SEPARATION support radii of
it. The new node is made of a share of each free end: an end that gives to c new nodes keeps
1/(c + 1) of its mass and volume and gives 1/(c + 1) to each, so total mass is conserved
exactly, and each share carries its end's velocity, so linear momentum is too. Displacement
and plastic strain are the mass-weighted mean of the ends' (the linear interpolation along
the pair, exact for an affine field); supports and spacings keep the ratio h³/V of the ends
(the density rule of §4), never below the body's minimum support radius, and shrink only as
far as the nodes around allow (``sampling.supports``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from phyxel.mls.neighborhood import node_weights
from phyxel.sampling.supports import adapted_supports

__all__ = ["fill_stretched_gaps", "STRETCHED", "REACH", "SEPARATION"]

STRETCHED = 1.05
"""A pair counts as stretched when the flow lengthened it by more than this factor."""
REACH = 0.8
"""...and it now spans more than this fraction of the smaller support (ω(0.8) ≈ 0.03: the
two ends barely see each other any more)."""
MIN_SHARE = 1.0 / 64.0
"""A node that carries no more than this share of its initial sample gives no more: in the
clay drop's spreading top, a node that gave at every re-reference was down to 1/1100 of a
sample and jittered at 7 m/s in the resting lump."""
OMEGA_MIN = 10.0
"""Ω_min of the paper (§4), for the support radii when resampling is off."""
SEPARATION = 0.3
"""A new node keeps at least this fraction of its ends' support radius from every other node
(supports stop shrinking at the body's minimum radius, so this bounds the refinement)."""


def _greedy(points: np.ndarray, radius: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Indices of a subset of ``points`` no two of which are closer than the larger of their
    ``radius``; visited in ``order`` (earlier wins)."""
    tree = cKDTree(points)
    alive = np.ones(len(points), bool)
    keep = []
    for c in order:
        if not alive[c]:
            continue
        keep.append(c)
        for other in tree.query_ball_point(points[c], 2.0 * radius[c]):
            if np.linalg.norm(points[other] - points[c]) < max(radius[c], radius[other]):
                alive[other] = False
    return np.array(keep, np.int64)


def stretched_pairs(old_rest: np.ndarray, rest: np.ndarray, support: np.ndarray,
                    source: np.ndarray, index: np.ndarray, live: np.ndarray,
                    members: np.ndarray) -> np.ndarray:
    """(p, 2) the unordered pairs (i < j) of the old graph (``source``→``index``, ``live``
    ones) between ``members`` that the flow from ``old_rest`` to ``rest`` stretched."""
    keep = live & members[source] & members[index] & (source != index)
    a, b = source[keep], index[keep]
    pairs = np.unique(np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1), axis=0)
    if len(pairs) == 0:
        return pairs
    i, j = pairs[:, 0], pairs[:, 1]
    before = np.linalg.norm(old_rest[j] - old_rest[i], axis=1)
    after = np.linalg.norm(rest[j] - rest[i], axis=1)
    far = (after > STRETCHED * before) & (after > REACH * np.minimum(support[i], support[j]))
    return pairs[far]


def fill_stretched_gaps(world, old_rest: np.ndarray, members: np.ndarray) -> np.ndarray:
    """Insert a node at the midpoint of each stretched pair of the old node graph between
    ``members`` ((n,) bool), whose rest positions moved from ``old_rest`` to the nodes' current
    ``rest_position`` (see the module docstring). Call it before the graph is rebuilt.
    Returns the indices of the new nodes."""
    nodes, nbr = world.nodes, world.neighborhood
    X = nodes.rest_position
    pairs = stretched_pairs(old_rest, X, nodes.support_radius, nbr.sources(), nbr.indices,
                            nbr.transparency_weight > 0, members)
    free = (nodes.constraint < 0) & (node_weights(nodes) > MIN_SHARE)
    if len(pairs):
        pairs = pairs[free[pairs[:, 0]] | free[pairs[:, 1]]]
    if len(pairs) == 0:
        return np.zeros(0, np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    mid = 0.5 * (X[i] + X[j])
    gap = SEPARATION * 0.5 * (nodes.support_radius[i] + nodes.support_radius[j])
    clear = cKDTree(X).query(mid)[0] > gap
    if clear.any():
        from phyxel.sampling.resample import inside_body  # noqa: PLC0415 (no import cycle)

        rows = np.flatnonzero(clear)
        clear[rows] = inside_body(world, mid[rows], nodes.body[i[rows]])
    pairs, mid, gap = pairs[clear], mid[clear], gap[clear]
    if len(pairs) == 0:
        return np.zeros(0, np.int64)
    length = np.linalg.norm(X[pairs[:, 1]] - X[pairs[:, 0]], axis=1)
    chosen = _greedy(mid, gap, np.argsort(-length, kind="stable"))
    pairs, mid = pairs[chosen], mid[chosen]
    new, givers, high = _insert(nodes, pairs, mid, world.model.min_support_radius)
    # the radii shrink only as far as the nodes around allow (``sampling.supports``)
    family = np.concatenate([givers, new])
    omega_min = world.model.resample_omega if world.model.resample_omega > 0 else OMEGA_MIN
    floor = np.minimum(omega_min, nodes.initial_omega[family])
    nodes.support_radius[family] = adapted_supports(
        nodes.rest_position, family, floor, nodes.support_radius[family], high)
    return new


def _insert(nodes, pairs: np.ndarray, points: np.ndarray, min_radius: np.ndarray):
    """Append one node per pair at ``points``, made of shares of the pair's free ends
    (at least one end of each pair is free). Their radii and the givers' follow the density
    rule (h³/V kept); returns the new nodes, the givers and the radii each of them (givers,
    then new nodes) may keep at most (the giver's before, the larger of the new node's
    ends')."""
    k = len(pairs)
    donor = pairs.reshape(-1)                        # (2k,) both ends of every new node
    owner = np.repeat(np.arange(k), 2)
    # every pair has an end free to give (fill_stretched_gaps)
    gives = (nodes.constraint[donor] < 0) & (node_weights(nodes)[donor] > MIN_SHARE)
    count = np.bincount(donor[gives], minlength=nodes.count)
    share = np.zeros(2 * k)
    share[gives] = 1.0 / (count[donor[gives]] + 1.0)
    mass_share = share * nodes.mass[donor]
    volume_share = share * nodes.volume[donor]
    mass = np.bincount(owner, weights=mass_share, minlength=k)
    volume = np.bincount(owner, weights=volume_share, minlength=k)
    weight = (mass_share / mass[owner])[:, None]

    def mean(column: np.ndarray) -> np.ndarray:
        out = np.zeros((k, *column.shape[1:]))
        np.add.at(out, owner, weight.reshape(-1, *([1] * (column.ndim - 1))) * column[donor])
        return out

    first = np.where(gives.reshape(k, 2)[:, 0], pairs[:, 0], pairs[:, 1])
    rows = {name: nodes._view(name)[first].copy() for name in nodes._columns}
    density_h = mean(nodes.support_radius ** 3 / nodes.volume)
    density_s = mean(nodes.spacing ** 3 / nodes.volume)
    rows["rest_position"] = points
    rows["origin"] = mean(nodes.origin)
    rows["displacement"] = mean(nodes.displacement)
    rows["velocity"] = mean(nodes.velocity)      # each share carries its end's momentum
    rows["plastic_strain"] = mean(nodes.plastic_strain)
    rows["reference_plastic_strain"] = mean(nodes.reference_plastic_strain)
    rows["drawn_strain"] = mean(nodes.drawn_strain)
    # its MLS weight is the sum of the sample shares it took (mass shares × weight per mass)
    rows["weight_per_mass"] = mean(nodes.weight_per_mass)
    rows["mass"] = mass
    rows["volume"] = volume
    floor = min_radius[rows["body"]]
    rows["support_radius"] = np.maximum(floor, np.cbrt(density_h * volume))
    rows["spacing"] = np.cbrt(density_s * volume)
    rows["contact_radius"] = np.minimum(rows["contact_radius"], rows["spacing"])
    rows["threshold"] = np.maximum(nodes.threshold[pairs[:, 0]], nodes.threshold[pairs[:, 1]])
    rows["constraint"] = np.full(k, -1)
    # each giving end keeps the exact remainder of its mass and volume
    givers = np.flatnonzero(count > 0)
    kept = 1.0 / (count[givers] + 1.0)
    gave_mass = np.bincount(donor[gives], weights=mass_share[gives], minlength=nodes.count)
    gave_volume = np.bincount(donor[gives], weights=volume_share[gives],
                              minlength=nodes.count)
    scale = np.cbrt(kept)
    high = np.concatenate([nodes.support_radius[givers],
                           np.maximum(nodes.support_radius[pairs[:, 0]],
                                      nodes.support_radius[pairs[:, 1]])])
    nodes.mass[givers] -= gave_mass[givers]
    nodes.volume[givers] -= gave_volume[givers]
    nodes.support_radius[givers] = np.maximum(min_radius[nodes.body[givers]],
                                              nodes.support_radius[givers] * scale)
    nodes.spacing[givers] *= scale
    return nodes.append(**rows), givers, high
