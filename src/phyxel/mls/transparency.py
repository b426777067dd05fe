"""Transparency weights: how crack surfaces cut the coupling of nodes (and of surfels).

Pauly et al. 2005, §2.1 and §3.2, after Organ et al. 1996: a pair whose rest segment crosses
a crack surface at x_s gets ω'_ij = ω(|X_ij|/h_i + (2 d_s/(κ h_i))²), d_s the distance from x_s
to the crack front, κ = 1. Far behind the front a pair is cut (ω' = 0); near it the coupling
fades continuously, so shape functions stay continuous ahead of the tip. Only pairs near the
given surfaces are tested, and only the nodes whose weights changed get new shape functions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from phyxel.fracture.surface import CrackSet, CrackSurface
from phyxel.mls import _transparency_kernels as _kernels
from phyxel.mls.embedding import Embedding
from phyxel.mls.neighborhood import Neighborhood

__all__ = ["KAPPA", "PairCuts", "cut_pairs", "cut_neighborhood", "cut_embedding",
           "transparent_weights", "normalise",
           "visible_from_anchor"]

KAPPA = 1.0
"""Opacity of crack surfaces (Pauly et al. use κ = 1 in all their computations)."""


@dataclass
class PairCuts:
    """Per pair of a CSR (node pairs or surfel embeddings): the crack that cuts it partly
    (−1: uncut or cut fully) and the crossing point x_s, so that when the fronts move only
    d_s is measured again, without new segment tests (Pauly et al. 2005, §3.2: "only a small
    fraction of the weights need to be updated in every time step").

    ``extend`` grows the arrays in place with doubling capacity (``crack`` and ``point``
    are views of larger buffers), so appending surfels does not copy them every step."""

    crack: np.ndarray
    point: np.ndarray
    _store: tuple | None = field(default=None, repr=False, compare=False)

    @classmethod
    def empty(cls, count: int) -> PairCuts:
        return cls(np.full(count, -1, np.int32), np.zeros((count, 3)))

    def extend(self, count: int) -> None:
        n = len(self.crack)
        store = self._store
        if store is None or self.crack.base is not store[0] or self.point.base is not store[1] \
                or len(store[0]) < n + count:
            capacity = max(2 * (n + count), 16)
            crack, point = np.empty(capacity, np.int32), np.empty((capacity, 3))
            crack[:n], point[:n] = self.crack, self.point
            store = self._store = (crack, point)
        self.crack, self.point = store[0][: n + count], store[1][: n + count]
        self.crack[n:] = -1
        self.point[n:] = 0.0

    def partial(self) -> np.ndarray:
        return np.flatnonzero(self.crack >= 0)


def _front_grid(cracks: CrackSet, h: np.ndarray) -> tuple:
    """The cracks' front segments in a grid with cells of κ h_max / 4 (a crossing at
    d_s ≥ κ h/2 from the front cuts fully: ω(r + (2 d_s/(κ h))²) = 0, so the kernels
    search no farther)."""
    h_max = float(np.max(h)) if len(h) else 1.0
    return cracks.segment_grid(0.25 * KAPPA * h_max)


def _segment_tests(offsets, indices, rows, P, X, h_pair, cracks: CrackSet, reach, weights,
                   cut_crack, cut_point, h_of_neighbour: bool = False) -> np.ndarray:
    """``_transparency_kernels.transparency_weights`` for the sources ``rows`` of a CSR
    (P (len(rows), 3) their points, ``reach`` (len(rows),) how far their segments go)
    against the runs of triangles of ``cracks``; returns the (len(rows),) bool mask of the
    rows whose weights fell. ``h_pair``: the support radius per pair, or with
    ``h_of_neighbour`` per node (a pair's is its node's)."""
    rows = np.ascontiguousarray(rows, np.int64)
    P = np.ascontiguousarray(P, float).reshape(-1, 3)
    lowered = np.zeros(len(rows), bool)
    if len(rows) == 0 or len(cracks) == 0:
        return lowered
    cand_offsets, cand, _ = cracks.group_candidates(P, reach)
    groups = cracks.groups()
    _kernels.transparency_weights(offsets, indices, rows, P, X, h_pair, h_of_neighbour,
                                  cand_offsets, cand,
                                  groups.start, groups.plane, groups.bounds, groups.slab,
                                  groups.box, groups.sphere, groups.triangles, groups.crack,
                                  cracks.front_segments, cracks.front_offsets, KAPPA, weights,
                                  cut_crack, cut_point, lowered,
                                  *_front_grid(cracks, h_pair))
    return lowered


def cut_pairs(cracks: CrackSet, offsets, indices, P, X, h_pair, reach, weights: np.ndarray,
              cuts: PairCuts | None = None, sources=None) -> None:
    """Lower ``weights`` (nnz,) in place for the CSR pairs (p, j), p over points P and j over
    nodes X, whose segments cross the triangles of ``cracks``; only the sources in the (m,)
    bool mask ``sources`` are tested. ``reach`` (m,) bounds each source's segment length.
    Partly cut pairs are recorded in ``cuts``."""
    m = len(offsets) - 1
    if len(cracks) == 0 or m == 0:
        return
    rows = np.arange(m) if sources is None else np.flatnonzero(sources)
    if cuts is None:
        cuts = PairCuts.empty(len(indices))
    _segment_tests(offsets, indices, rows, P[rows], X, h_pair, cracks,
                   np.broadcast_to(reach, (m,))[rows], weights, cuts.crack, cuts.point)


def visible_from_anchor(nbr: Neighborhood, offsets: np.ndarray, nodes: np.ndarray,
                        anchor: np.ndarray) -> np.ndarray:
    """(nnz,) bool for the candidate pairs (p, j) of a CSR over points: node j is seen from
    point p as its anchor node (a node next to p, on its side of every crack) sees it. A
    cheap visibility for points near nodes, with no segment tests."""
    out = np.zeros(len(nodes), bool)
    _kernels.visible_through_nodes(offsets, np.asarray(nodes, np.int64),
                                   np.asarray(anchor, np.int64), nbr.offsets, nbr.indices,
                                   nbr.transparency_weight, out)
    return out


def transparent_weights(cracks: CrackSet, offsets, indices, P, X, h_pair, reach, base,
                        sources=None) -> np.ndarray:
    """The transparency weights (a new array) of CSR pairs from their base weights."""
    out = np.array(base, float)
    cut_pairs(cracks, offsets, indices, P, X, h_pair, reach, out, None, sources)
    return out


def _refresh_partial(cuts: PairCuts, cracks: CrackSet, pairs: np.ndarray, source: np.ndarray,
                     indices, P, X, h: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Re-weight the partly cut pairs ``pairs`` (source[q] the row of P of pair q, h (q,) its
    support radius) after the fronts moved; returns the pairs that changed."""
    if len(pairs) == 0:
        return pairs
    before = weights[pairs].copy()
    _kernels.refresh_partial_cuts(pairs, source, indices, P, X, h, cracks.front_segments,
                                  cracks.front_offsets, KAPPA, weights, cuts.crack, cuts.point,
                                  *_front_grid(cracks, h))
    return pairs[weights[pairs] != before]


def cut_neighborhood(nbr: Neighborhood, rest_position: np.ndarray, support_radius: np.ndarray,
                     surfaces: list[CrackSurface] | CrackSet, near: np.ndarray | None = None,
                     cuts: PairCuts | None = None) -> np.ndarray:
    """Lower the transparency weights of the node pairs the surfaces' triangles cut (only the
    nodes in ``near`` (n,) bool are tested when it is given), re-weight the pairs ``cuts``
    records as partly cut, and refresh the shape functions of the nodes that changed.
    Returns the (n,) bool mask of the nodes that changed."""
    n = len(rest_position)
    cracks = surfaces if isinstance(surfaces, CrackSet) else CrackSet(surfaces)
    if n == 0 or (len(cracks) == 0 and cuts is None):
        return np.zeros(n, bool)
    before = nbr.transparency_weight.copy()
    sources = nbr.sources()
    if cuts is not None:
        pairs = cuts.partial()
        _refresh_partial(cuts, cracks, pairs, sources[pairs], nbr.indices, rest_position,
                         rest_position, support_radius[sources[pairs]], nbr.transparency_weight)
    cut_pairs(cracks, nbr.offsets, nbr.indices, rest_position, rest_position,
              support_radius[sources], support_radius, nbr.transparency_weight, cuts, near)
    changed = np.zeros(n, bool)
    changed[sources[nbr.transparency_weight != before]] = True
    if changed.any():
        nbr.refresh(rest_position, changed)
    return changed


def cut_embedding(embedding: Embedding, points, rest_position: np.ndarray,
                  support_radius: np.ndarray, surfaces: list[CrackSurface] | CrackSet,
                  only: np.ndarray | None = None, cuts: PairCuts | None = None) -> np.ndarray:
    """Re-weight the surfel → node embedding so a surfel follows only the nodes it sees
    (Pauly et al. 2005, Fig. 4): the pairs of the surfels ``only`` (indices; all if None)
    are tested against the surfaces' triangles, the partly cut pairs in ``cuts`` follow the
    fronts, and the weights of every touched surfel are renormalised (a surfel that sees no
    node keeps its weights). ``points`` are the rest points whose visibility counts: an
    (m, 3) array over all surfels, or a function of surfel indices giving theirs (fracture
    surfels look from just off their own face). Returns the surfels whose weights changed."""
    cracks = surfaces if isinstance(surfaces, CrackSet) else CrackSet(surfaces)
    offsets, indices, raw = embedding.offsets, embedding.indices, embedding.raw
    m = len(offsets) - 1
    rows = np.arange(m) if only is None else np.asarray(only, np.int64)

    def visible_from(r):
        return points(r) if callable(points) else np.asarray(points, float)[r]

    touched = [np.zeros(0, np.int64)]
    if cuts is not None:  # the partly cut pairs follow the fronts
        pairs = cuts.partial()
        if len(pairs):
            owners, local = np.unique(embedding.source()[pairs], return_inverse=True)
            moved = _refresh_partial(cuts, cracks, pairs, local.astype(np.int64), indices,
                                     visible_from(owners), rest_position,
                                     support_radius[indices[pairs]], raw)
            touched.append(embedding.source()[moved])
    if len(rows) and len(cracks):
        # this step's triangles against the pairs of the surfels near one only, each surfel
        # searching only as far as its longest pair still uncut
        probe = np.ascontiguousarray(visible_from(rows), float).reshape(-1, 3)
        reach = np.zeros(len(rows))
        _kernels.row_reach(offsets, indices, raw, rows, probe, rest_position, reach)
        if cuts is None:
            cuts = PairCuts.empty(len(indices))
        # the kernel writes a pair's crack and crossing only where it lowers the weight
        lowered = _segment_tests(offsets, indices, rows, probe, rest_position,
                                 support_radius, cracks, reach, raw, cuts.crack, cuts.point,
                                 h_of_neighbour=True)
        touched.append(rows[lowered])
    touched = np.unique(np.concatenate(touched))
    normalise(embedding, touched)
    return touched


def _sub_csr(offsets: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows ``rows`` of a CSR as a CSR of their own: (sub_offsets, pair), pair (nnz,)
    the positions of their entries in the full CSR."""
    counts = offsets[rows + 1] - offsets[rows]
    sub_offsets = np.zeros(len(rows) + 1, np.int64)
    np.cumsum(counts, out=sub_offsets[1:])
    pair = np.repeat(offsets[rows] - sub_offsets[:-1], counts) + np.arange(sub_offsets[-1])
    return sub_offsets, pair


def normalise(embedding: Embedding, rows: np.ndarray) -> None:
    """Weights of the points ``rows`` = their raw weights over their sum (kept where the
    sum is zero)."""
    if len(rows) == 0:
        return
    starts, stops = embedding.offsets[rows], embedding.offsets[rows + 1]
    counts = stops - starts
    local = np.repeat(np.arange(len(rows)), counts)
    pairs = np.repeat(starts, counts) + (np.arange(counts.sum())
                                         - np.repeat(np.cumsum(counts) - counts, counts))
    total = np.bincount(local, weights=embedding.raw[pairs], minlength=len(rows))
    keep = total > 0
    embedding.weight[pairs] = np.where(keep[local],
                                       embedding.raw[pairs] / np.where(keep, total, 1)[local],
                                       embedding.weight[pairs])
