"""Derived data after the nodes changed (new nodes, resized supports, a new rest shape).

Pauly et al. 2005, §4–5: after resampling or re-referencing, neighbourhoods, moment matrices,
shape-function vectors, stabilisation stiffness and surfel embeddings must agree with the new
nodes. The node graph is rebuilt from a KD-tree over the rest positions (the paper's spatial
hash, Teschner et al. 2003: a KD-tree answers the same fixed-radius queries), which is cheap
and vectorised; what is expensive to recompute, the transparency weights of node pairs and
surfel pairs cut by cracks, is carried over for every pair whose two ends did not change, and
only the new pairs are tested against the crack triangles.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from phyxel.fracture.surface import CrackSet
from phyxel.fracture.surfels import own_side, visibility_points
from phyxel.mechanics.forces import ForceBuffers, node_stabilization
from phyxel.mls.embedding import Embedding, build_embedding
from phyxel.mls.neighborhood import build_neighborhood, node_weights
from phyxel.mls.transparency import PairCuts, cut_pairs, normalise
from phyxel.state import SHEET_FRACTURE

__all__ = ["rebuild_derived", "matching_pairs", "splice_rows"]


def matching_pairs(old_source, old_index, keep_old, new_source, new_index, keep_new,
                   columns: int) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of a new CSR that also exist in an old one: (new pair indices, old pair indices).

    Sources and indices of each CSR are sorted by (source, index); only old pairs in the mask
    ``keep_old`` and new pairs in ``keep_new`` are matched; ``columns`` bounds the indices."""
    old_keys = old_source.astype(np.int64) * columns + old_index
    new_keys = new_source.astype(np.int64) * columns + new_index
    candidates = np.flatnonzero(keep_old)
    keys = old_keys[candidates]
    order = np.argsort(keys, kind="stable")
    keys, candidates = keys[order], candidates[order]
    wanted = np.flatnonzero(keep_new)
    at = np.searchsorted(keys, new_keys[wanted])
    inside = at < len(keys)
    hit = np.zeros(len(wanted), bool)
    hit[inside] = keys[at[inside]] == new_keys[wanted[inside]]
    return wanted[hit], candidates[at[hit]]


def splice_rows(offsets: np.ndarray, rows: np.ndarray, sub_offsets: np.ndarray,
                old: dict[str, np.ndarray], new: dict[str, np.ndarray]):
    """Replace the CSR rows ``rows`` (sorted, unique) by the rows of a sub-CSR: returns the new
    offsets and the per-pair arrays (same keys in ``old`` and ``new``) in row order."""
    m = len(offsets) - 1
    counts = np.diff(offsets)
    old_source = np.repeat(np.arange(m), counts)
    replaced = np.zeros(m, bool)
    replaced[rows] = True
    keep = ~replaced[old_source]
    sub_counts = np.diff(sub_offsets)
    counts = counts.copy()
    counts[rows] = sub_counts
    out_offsets = np.zeros(m + 1, np.int64)
    np.cumsum(counts, out=out_offsets[1:])
    source = np.concatenate([old_source[keep], np.repeat(rows, sub_counts)])
    order = np.argsort(source, kind="stable")
    arrays = {key: np.concatenate([old[key][keep], new[key]])[order] for key in old}
    return out_offsets, arrays, source[order]


def _keep_cut_for_good(old, old_source: np.ndarray, nbr, source: np.ndarray, cuts: PairCuts,
                       columns: int) -> None:
    """Pairs that a crack had cut fully stay cut in the rebuilt graph, also those of nodes
    that changed (whose pairs were tested again from their base weights).

    The transparency weights only ever fall (§3.2;
    ``mls._transparency_kernels.transparency_weights``): a pair whose ω' reached 0 is cut
    for good, and the fronts that cut it are not asked again. Tested afresh, the same
    segment can cross the crack close to where a front is now (fronts that merged, split or
    slid along the surface) and come out partly transparent: a parent whose support shrank
    saw across a crack the material had opened long ago (18 pairs healed in one resampling
    of the Fig. 11 bar at frame 8)."""
    cut = np.flatnonzero((old.transparency_weight <= 0.0) & (old.weight > 0.0))
    if len(cut) == 0:
        return
    keep_old = np.zeros(len(old.indices), bool)
    keep_old[cut] = True
    fresh, _ = matching_pairs(old_source, old.indices, keep_old, source, nbr.indices,
                              nbr.transparency_weight > 0.0, columns)
    nbr.transparency_weight[fresh] = 0.0
    cuts.crack[fresh] = -1


def _cracks(world) -> CrackSet:
    return CrackSet(world.crack_surfaces)


def rebuild_derived(world, changed: np.ndarray, surfel_rows: np.ndarray | None = None) -> None:
    """Rebuild the node graph and everything derived from it after the nodes ``changed``
    ((n,) bool: new, moved or resized) changed; re-embed the surfels near them (and the
    surfels ``surfel_rows``, whose rest positions changed)."""
    nodes, model = world.nodes, world.model
    X, h = nodes.rest_position, nodes.support_radius
    n = nodes.count
    old, old_cuts = world.neighborhood, world.pair_cuts
    nbr = build_neighborhood(X, h, nodes.body, node_weights(nodes))
    stabilization = node_stabilization(model.stabilization, model.material_params, nodes, nbr)
    source = nbr.sources()
    old_source = old.sources()
    fresh, before = matching_pairs(
        old_source, old.indices, ~changed[old_source] & ~changed[old.indices],
        source, nbr.indices, ~changed[source] & ~changed[nbr.indices], n)
    cuts = PairCuts.empty(nbr.pair_count)
    nbr.transparency_weight[fresh] = old.transparency_weight[before]
    cuts.crack[fresh] = old_cuts.crack[before]
    cuts.point[fresh] = old_cuts.point[before]
    cracks = _cracks(world)
    if len(cracks):
        new_pair = np.ones(nbr.pair_count, bool)
        new_pair[fresh] = False
        rows = np.zeros(n, bool)
        rows[source[new_pair]] = True
        cut_pairs(cracks, nbr.offsets, nbr.indices, X, X, h[source], h,
                  nbr.transparency_weight, cuts, rows)
        _keep_cut_for_good(old, old_source, nbr, source, cuts, n)
    nbr.refresh(X)
    if old.touched is not None:
        nbr.touched = np.zeros(n, bool)
    world.neighborhood = nbr
    world.pair_cuts = cuts
    world.buffers = ForceBuffers.allocate(n, nbr.pair_count)
    world.buffers.stab_coef[:] = stabilization
    world.contact_force = np.zeros((n, 3))
    world.scratch = None
    # a new tree, always: the fracture stage's caches (fracture.front_stress.ReadingPlaces,
    # fracture.nearest.NearestNodes) hold while the tree is theirs, so every change of the
    # nodes' rest positions, spacings or count must come through here
    world.rest_tree = cKDTree(X)
    _rebuild_embedding(world, changed, surfel_rows, cracks)


def _rebuild_embedding(world, changed: np.ndarray, extra: np.ndarray | None,
                       cracks: CrackSet) -> None:
    """Re-embed the surfels that used a changed node, lie in a changed node's support, or are
    listed in ``extra``; pairs to unchanged nodes keep their (crack-lowered) weights, new pairs
    are cut by the cracks (a fracture surfel also sees only its own side of its face)."""
    nodes, surfels = world.nodes, world.surfels
    embedding = world.embedding
    if surfels.count == 0:
        return
    X, h = nodes.rest_position, nodes.support_radius
    moved = np.flatnonzero(changed)
    old_source = embedding.source()
    own = np.zeros(surfels.count, bool)
    if extra is not None:
        own[np.asarray(extra, np.int64)] = True
    if not own.all():  # a re-reference lists all its bodies' surfels: nothing to add
        own[old_source[changed[embedding.indices]]] = True
    rest = np.flatnonzero(~own)
    if len(moved) and len(rest):
        near = cKDTree(X[moved]).sparse_distance_matrix(
            cKDTree(surfels.rest_position[rest]), float(h[moved].max()), output_type="ndarray")
        own[rest[np.asarray(near["j"], np.int64)]] = True
    rows = np.flatnonzero(own)
    if len(rows) == 0:
        return
    probe = visibility_points(surfels, rows)
    sub = build_embedding(probe, surfels.body[rows], X, h, nodes.body)
    sub_source = sub.source()
    still = own.copy()
    if extra is not None:
        still[np.asarray(extra, np.int64)] = False  # moved surfels keep nothing
    if still.any():
        fresh, before = matching_pairs(old_source, embedding.indices,
                                       still[old_source] & ~changed[embedding.indices],
                                       rows[sub_source], sub.indices,
                                       still[rows[sub_source]] & ~changed[sub.indices],
                                       nodes.count)
    else:  # every re-embedded surfel moved: no pair carries over
        fresh = before = np.zeros(0, np.int64)
    cut = PairCuts.empty(len(sub.indices))
    sub.raw[fresh] = embedding.raw[before]
    cut.crack[fresh] = world.surfel_cuts.crack[before]
    cut.point[fresh] = world.surfel_cuts.point[before]
    new_pair = np.ones(len(sub.indices), bool)
    new_pair[fresh] = False
    fracture = surfels.kind[rows[sub_source]] == SHEET_FRACTURE
    side_test = new_pair & fracture
    lowered = len(fresh) > 0 or side_test.any() or bool(len(cracks) and new_pair.any())
    if side_test.any():  # a fracture surfel sees its own side of its face only
        normal = surfels.rest_normal[rows[sub_source[side_test]]]
        sub.raw[side_test] *= own_side(X[sub.indices[side_test]]
                                       - probe[sub_source[side_test]], normal)
    if len(cracks) and new_pair.any():
        test = np.zeros(len(rows), bool)
        test[sub_source[new_pair]] = True
        # each probe's segments are no longer than its farthest node: a tight reach keeps
        # the crack triangle candidates local (one large support must not widen them all)
        reach = np.zeros(len(rows))
        np.maximum.at(reach, sub_source,
                      np.linalg.norm(X[sub.indices] - probe[sub_source], axis=1))
        cut_pairs(cracks, sub.offsets, sub.indices, probe, X, h[sub.indices],
                  reach * (1 + 1e-9), sub.raw, cut, test)
    if lowered:  # else build_embedding's weights are the raw ones normalised already
        normalise(sub, np.arange(len(rows)))
    new = {"indices": sub.indices, "weight": sub.weight, "raw": sub.raw, "crack": cut.crack,
           "point": cut.point}
    if len(rows) == surfels.count:  # all of them (a re-reference): the sub-CSR is the CSR
        offsets, arrays, source = sub.offsets, new, sub_source
    else:
        offsets, arrays, source = splice_rows(
            embedding.offsets, rows, sub.offsets,
            {"indices": embedding.indices, "weight": embedding.weight, "raw": embedding.raw,
             "crack": world.surfel_cuts.crack, "point": world.surfel_cuts.point}, new)
    world.embedding = Embedding(offsets, arrays["indices"].astype(np.int32), arrays["weight"],
                                arrays["raw"], source)
    world.surfel_cuts = PairCuts(arrays["crack"].astype(np.int32), arrays["point"])
