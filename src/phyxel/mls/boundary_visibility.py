"""The body's boundary is opaque, like a crack (the visibility criterion of Belytschko et al.
1996, which the transparency method smooths at crack fronts only).

Node pairs are all pairs within a support radius, so where a body is not convex (a rim, a
hole of the holey sculpture, the gap between a bunny's ears) a pair's segment can leave the
material and come back: the two nodes would couple through the air. A crack that reaches
the surface ends there, so such a pair also runs around the end of every crack: in the
Fig. 1 sculpture 46 of the 50 node pairs still coupling pieces that had flown apart
(stretched 2–230×, so "fragment 0" was seven chunks spread over 2.5 m) passed outside the
body by 0.09–0.43 spacings and were cut by no crack. A pair whose segment leaves the body by
more than a tolerance is therefore cut (ω' = 0) when the body is built, and so is a surfel's
embedding pair that does.

The test marches along the segment with the signed distance φ, which is 1-Lipschitz: at a
point with φ < tol, no point nearer than tol − φ is outside by more than tol (sphere
tracing). A pair whose ends lie deeper than half its length in all (d_a + d_b ≥ L − 2 tol)
cannot leave the body at all and is not marched.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from phyxel.mls.transparency import normalise

__all__ = ["TOLERANCE", "MAX_MARCH", "leaves_body", "cut_through_boundary"]

TOLERANCE = 0.1
"""How far outside the body [node spacings] a segment must pass to count as leaving it (the
distance of a mesh is exact, a sampled surface's is not: below this a segment only grazes
a curved surface between its samples)."""
MAX_MARCH = 64
"""Marching steps per segment at most (each at least TOLERANCE/2 long)."""


def leaves_body(geometry, start: np.ndarray, end: np.ndarray, tolerance: np.ndarray,
                start_depth: np.ndarray | None = None,
                end_depth: np.ndarray | None = None) -> np.ndarray:
    """(m,) bool: whether the segment start→end (m, 3) passes outside ``geometry`` (its
    ``signed_distance``, < 0 inside) by more than ``tolerance`` (m,) [m]; an excursion of
    1.5 tolerances or more is always found. ``start_depth``/``end_depth``, −φ at the ends,
    are computed if not given."""
    start = np.asarray(start, float).reshape(-1, 3)
    end = np.asarray(end, float).reshape(-1, 3)
    m = len(start)
    out = np.zeros(m, bool)
    if m == 0:
        return out
    tolerance = np.broadcast_to(np.asarray(tolerance, float), (m,))
    if start_depth is None:
        start_depth = -geometry.signed_distance(start)
    if end_depth is None:
        end_depth = -geometry.signed_distance(end)
    length = np.linalg.norm(end - start, axis=1)
    # φ ≤ min(φ_a + s, φ_b + L − s) ≤ (L − d_a − d_b)/2 along the segment
    rows = np.flatnonzero((start_depth + end_depth < length - 2.0 * tolerance) & (length > 0))
    out[start_depth < -tolerance] = True  # an end outside already
    out[end_depth < -tolerance] = True
    rows = rows[~out[rows]]
    if len(rows) == 0:
        return out
    direction = (end[rows] - start[rows]) / length[rows, None]
    t = np.zeros(len(rows))
    active = np.arange(len(rows))
    for _ in range(MAX_MARCH):
        if len(active) == 0:
            break
        phi = geometry.signed_distance(start[rows[active]]
                                       + t[active, None] * direction[active])
        tol = tolerance[rows[active]]
        outside = phi > tol
        out[rows[active[outside]]] = True
        t[active] += np.maximum(tol - phi, 0.5 * tol)
        active = active[~outside & (t[active] < length[rows[active]])]
    return out


def cut_through_boundary(geometries, nodes, nbr, surfels=None, embedding=None) -> int:
    """Cut the node pairs of every body whose segment leaves the body (``leaves_body``,
    tolerance TOLERANCE node spacings) and refresh the shape functions of their nodes; a
    surfel's embedding pair (p, j) is cut where the pair (a, j) of its anchor a, its
    nearest node, was (the anchor lies within a spacing of the surfel: marching the
    million surfel pairs of the Fig. 1 sculpture cost 10 s). Returns the node pairs cut."""
    X = nodes.rest_position
    depth = np.zeros(nodes.count)
    for b, geometry in enumerate(geometries):
        members = np.flatnonzero(nodes.body == b)
        depth[members] = -geometry.signed_distance(X[members])
    source = nbr.sources()
    target = nbr.indices
    cut = np.zeros(nbr.pair_count, bool)
    for b, geometry in enumerate(geometries):
        rows = np.flatnonzero(nodes.body[source] == b)
        tolerance = TOLERANCE * np.minimum(nodes.spacing[source[rows]],
                                           nodes.spacing[target[rows]])
        cut[rows] = leaves_body(geometry, X[source[rows]], X[target[rows]], tolerance,
                                depth[source[rows]], depth[target[rows]])
    if not cut.any():
        return 0
    nbr.transparency_weight[cut] = 0.0
    changed = np.zeros(nodes.count, bool)
    changed[source[cut]] = True
    changed[target[cut]] = True
    nbr.refresh(X, changed)
    if surfels is not None and embedding is not None and surfels.count:
        keys = np.sort(source[cut] * np.int64(nodes.count) + target[cut])
        _cut_embedding(nodes, surfels, embedding, changed, keys)
    return int(np.count_nonzero(cut))


def _cut_embedding(nodes, surfels, embedding, near: np.ndarray, keys: np.ndarray) -> None:
    """Cut the surfel pairs (p, j) whose anchor pair (a, j) is among the sorted pair
    ``keys`` (a·n + j); only surfels embedded in a node of ``near`` can have one."""
    point = embedding.source()
    node = embedding.indices.astype(np.int64)
    rows = np.flatnonzero(near[node])
    if len(rows) == 0:
        return
    anchor = np.full(surfels.count, -1, np.int64)
    mine = np.unique(point[rows])
    for b in np.unique(surfels.body[mine]):
        members = np.flatnonzero(nodes.body == b)
        which = mine[surfels.body[mine] == b]
        anchor[which] = members[cKDTree(nodes.rest_position[members]).query(
            surfels.rest_position[which])[1]]
    key = anchor[point[rows]] * np.int64(nodes.count) + node[rows]
    at = np.minimum(np.searchsorted(keys, key), len(keys) - 1)
    cut = keys[at] == key
    if not cut.any():
        return
    embedding.raw[rows[cut]] = 0.0
    normalise(embedding, np.unique(point[rows[cut]]))
