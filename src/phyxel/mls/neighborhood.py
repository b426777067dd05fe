"""Rest-space neighbourhoods and cached MLS shape-function derivatives.

Pauly et al. 2005, §5 "Data Structures": for elastic and moderately plastic materials the
coupling of nodes is fixed in the reference configuration, stored as a sparse neighbourhood
graph (here CSR), and only updated locally where cracks pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from phyxel.mls import _kernels

__all__ = ["Neighborhood", "build_neighborhood", "node_weights", "PASSIVE_OMEGA", "PASSIVE_RCOND",
           "RCOND"]

RCOND = 1e-3
"""Eigenvalues of A_i below RCOND·λ_max are lifted to it (cond(A_i) ≤ 1/RCOND). The sampler
gives cond < 1e3 to every node of an uncut body, so this acts only where cracks cut."""
PASSIVE_OMEGA = 1.0
"""A node whose visible neighbours weigh less than this many uncut ones (Ω_i, §4) goes
passive, like a node whose neighbours no longer span 3D: its fit would rest on the last,
nearly cut pairs, which reach across an opened crack (Fig. 11: 1% of their weight, stretched
to 8–19× their rest length, gave one node G ≈ 12 and 300 J)."""
PASSIVE_RCOND = 1e-2
"""A node whose A_i has an eigenvalue below PASSIVE_RCOND·λ_max goes passive too: its fit
along that direction rests on the offsets of its nearly coplanar neighbours off their plane,
a measurement so poor that a crushed node read G ≈ 4.5 there (Fig. 11, eigenvalue ratio
0.0012–0.0033: 340 → 17,000 J of unweighted energy in one cut)."""
STIFFNESS_CAP = 2.0
"""A cut node is at most this many times as stiff (tr A⁻¹) as it was uncut."""


@dataclass
class Neighborhood:
    """Derived data over node pairs (i, j) with |X_j − X_i| < h_i, j ≠ i, same body.

    offsets : (n+1,) int64 CSR row starts; pairs of node i are offsets[i]:offsets[i+1]
    indices : (nnz,) int32 neighbour j of each pair
    weight : (nnz,) float64 base weight ω_ij
    transparency_weight : (nnz,) float64 ω'_ij (= ω_ij until a crack cuts the pair)
    A : (n, 3, 3) float64 moment matrices A_i = Σ_j w̃_ij X_ij X_ijᵀ [m²]
    A_inv : (n, 3, 3) float64 their (pseudo-)inverses [1/m²]
    d : (nnz, 3) float64 shape-derivative vectors d_ij = A_i⁻¹ X_ij w̃_ij [1/m]
    d_sum : (n, 3) float64 Σ_j d_ij [1/m]
    rank : (n,) int8 3 minus the directions the robust inverse lifted (3 = well conditioned)
    incoming_offsets, incoming_pairs : the transpose: the pairs (i, j) whose j is a given node,
        so forces can be gathered without write races.
    stiffness_ref : (n,) tr A_i⁻¹ of the uncut body, against which cut nodes are capped.
    stiffness_weight : (n,) float64 in [0, 1], the weight of each node's elastic energy (its
        volume's share in the forces): 1, or STIFFNESS_CAP / (tr A_i⁻¹ / stiffness_ref) for
        a node cut stiffer than the cap allows, or 0 for a passive node (an eigenvalue of A_i
        below PASSIVE_RCOND·λ_max, or Ω_i < PASSIVE_OMEGA), which has no stabilisation
        either.
    refreshed : (n,) bool or None; like ``touched``, for whoever set it (the cut continuity
        of ``mechanics.cut_continuity`` over one fracture update).
    touched : (n,) bool or None; when set, every refresh marks the nodes it recomputed, so
        resampling (§4) checks Ω only where cracks changed the weights.
    node_weight : (n,) float64 s_j, each node's share of the initial sample it came from
        (``node_weights``), or None (all 1). The MLS weight of a pair is
        w̃_ij = ω'_ij s_j / s_i: a node split into k nodes of 1/k its mass (resampling, §4,
        or the stretch filler) leaves its neighbours' operator unchanged. Counted fully,
        the light new nodes were as stiff as their parent at a fraction of its mass and
        lowered the stable step by up to √k. The initial sampling has s = 1, so its operator
        is DESIGN.md's A_i = Σ_j ω'_ij X_ij X_ijᵀ (see ``node_weights`` for why not V_j).
    mls_weight : (nnz,) float64 w̃_ij, written by ``refresh`` (the force kernel's
        stabilisation uses it with A and d).
    """

    offsets: np.ndarray
    indices: np.ndarray
    weight: np.ndarray
    transparency_weight: np.ndarray
    A: np.ndarray
    A_inv: np.ndarray
    d: np.ndarray
    d_sum: np.ndarray
    rank: np.ndarray
    incoming_offsets: np.ndarray
    incoming_pairs: np.ndarray
    stiffness_ref: np.ndarray | None = None
    stiffness_weight: np.ndarray | None = None
    touched: np.ndarray | None = None
    refreshed: np.ndarray | None = None
    node_weight: np.ndarray | None = None
    mls_weight: np.ndarray | None = None

    @property
    def pair_count(self) -> int:
        return int(self.indices.shape[0])

    def sources(self) -> np.ndarray:
        """(nnz,) int64 node i of each pair."""
        return np.repeat(np.arange(len(self.offsets) - 1), np.diff(self.offsets))

    def neighbor_count(self) -> np.ndarray:
        """(n,) int64 number of neighbours per node."""
        return np.diff(self.offsets)

    def omega(self) -> np.ndarray:
        """(n,) float64 Ω_i = Σ_j ω'_ij / ω_ij, the normalised weight sum (§4)."""
        n = len(self.offsets) - 1
        out = np.zeros(n)
        _kernels.visibility(self.offsets, self.transparency_weight, self.weight,
                            np.ones(n, dtype=np.bool_), out)
        return out

    def refresh(self, rest_position: np.ndarray, node_mask: np.ndarray | None = None) -> None:
        """Recompute A⁻¹, d_ij and Σ d_ij (for the masked nodes only, if a mask is given)."""
        n = len(self.offsets) - 1
        mask = np.ones(n, dtype=np.bool_) if node_mask is None else node_mask
        if self.touched is not None:
            self.touched |= mask
        if self.refreshed is not None:
            self.refreshed |= mask
        if self.mls_weight is None or len(self.mls_weight) != self.pair_count:
            self.mls_weight = self.transparency_weight.copy()
        share = np.ones(n) if self.node_weight is None else self.node_weight
        _kernels.shape_derivatives(
            self.offsets, self.indices, rest_position, self.transparency_weight, share,
            RCOND, mask, self.A, self.A_inv, self.d, self.d_sum, self.rank, self.mls_weight,
        )
        # A node whose visible neighbours no longer span 3D (a sliver left by cracks:
        # PASSIVE_RCOND), or weigh less than PASSIVE_OMEGA uncut ones, cannot measure its
        # strain: it goes passive (d = 0 and stiffness_weight = 0: no stress, no strain
        # energy). Its stabilisation, which with G = 0 would resist a rigid turn, measures
        # the rotation of its visible neighbours instead (``mechanics.forces``: a tether
        # that is zero for any rigid motion), and its G is that rotation's R − I.
        # A node cut so that its visible neighbours barely span a direction would be far
        # stiffer than the time step allows (its stiffness scales with tr A⁻¹): its energy
        # counts by stiffness_weight ≤ 1 so it is never more than STIFFNESS_CAP times as
        # stiff as uncut, which keeps the step stable until resampling (paper §4) gives it
        # neighbours again. Its d_ij stay as they are: a shrunken d would measure a rigid
        # rotation R as F = I + s (R − I), a strain from nothing that grows with the turn.
        inverse_trace = np.trace(self.A_inv, axis1=1, axis2=2)
        if self.stiffness_ref is None:
            self.stiffness_ref = inverse_trace.copy()
        if self.stiffness_weight is None or len(self.stiffness_weight) != n:
            self.stiffness_weight = np.ones(n)
            mask = np.ones(n, dtype=np.bool_)
        ratio = np.divide(inverse_trace, self.stiffness_ref,
                          out=np.ones_like(inverse_trace), where=self.stiffness_ref > 0)
        self.stiffness_weight[mask] = np.minimum(1.0, STIFFNESS_CAP / np.maximum(ratio[mask],
                                                                                   1e-300))
        visible = np.full(n, np.inf)  # Ω_i of the masked nodes
        _kernels.visibility(self.offsets, self.transparency_weight, self.weight, mask, visible)
        passive = mask & ((self.rank < 3) | (visible < PASSIVE_OMEGA))
        rows = np.flatnonzero(mask & ~passive)
        if len(rows):
            spread = np.linalg.eigvalsh(self.A[rows])
            passive[rows] = spread[:, 0] < PASSIVE_RCOND * spread[:, 2]
        for i in np.flatnonzero(passive):
            self.d[self.offsets[i]:self.offsets[i + 1]] = 0.0
            self.d_sum[i] = 0.0
            self.stiffness_weight[i] = 0.0


def node_weights(nodes) -> np.ndarray:
    """(n,) float64 s_i = m_i × ``weight_per_mass``: the share of its initial sample that a
    node carries (1 for every node of the initial sampling; a node split in k carries 1/k of
    its parent's share; a stretch filler node the sum of the shares it took from its ends).
    Rows without a weight per mass count as whole samples.

    Why not the volume V_j (a quadrature of the continuous moment Σ ω V X Xᵀ ≈ ∫ ω X Xᵀ dV),
    which would also be invariant under splitting: the first-order MLS gradient is exact at
    the weighted centroid of a node's neighbours, not at the node. The octree sampling is
    fine at the boundary and coarse inside, and V-weights pull a surface node's centroid
    towards the heavy interior nodes, so it under-measures bending strain: a cantilever
    (tests/test_physics.py) came out 51% too soft with V-weights, 14% with equal weights
    (measured; the energy of an imposed pure bending field was 0.81 of the continuum's,
    against 0.98). Shares keep the validated operator of the initial sampling and make a
    split leave it unchanged."""
    per = nodes.weight_per_mass
    return np.where(per > 0.0, nodes.mass * per, 1.0)


def build_neighborhood(rest_position: np.ndarray, support_radius: np.ndarray,
                       group: np.ndarray, node_weight: np.ndarray | None = None
                       ) -> Neighborhood:
    """All pairs within each node's support radius, among nodes of the same ``group`` (body).

    rest_position : (n, 3) float64 [m]; support_radius : (n,) float64 h_i [m];
    group : (n,) int, nodes of different groups never interact; node_weight : (n,) float64
    the nodes' MLS weights (``node_weights``; None: all 1).
    """
    n = len(rest_position)
    rows: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * n
    for g in np.unique(group):
        members = np.flatnonzero(group == g)
        tree = cKDTree(rest_position[members])
        found = tree.query_ball_point(rest_position[members], r=support_radius[members])
        for local, hits in enumerate(found):
            hits = members[np.asarray(hits, dtype=np.int64)]
            i = members[local]
            rows[i] = np.sort(hits[hits != i])
    counts = np.array([len(r) for r in rows], dtype=np.int64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    indices = (np.concatenate(rows) if n else np.empty(0, np.int64)).astype(np.int32)
    nnz = len(indices)

    weight = np.empty(nnz)
    _kernels.base_weights(offsets, indices, rest_position, support_radius, weight)
    order = np.argsort(indices, kind="stable")
    incoming_offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(indices, minlength=n), out=incoming_offsets[1:])
    nbr = Neighborhood(
        offsets=offsets,
        indices=indices,
        weight=weight,
        transparency_weight=weight.copy(),
        A=np.zeros((n, 3, 3)),
        A_inv=np.zeros((n, 3, 3)),
        d=np.zeros((nnz, 3)),
        d_sum=np.zeros((n, 3)),
        rank=np.zeros(n, dtype=np.int8),
        incoming_offsets=incoming_offsets,
        incoming_pairs=order.astype(np.int64),
        node_weight=None if node_weight is None else np.array(node_weight, dtype=np.float64),
    )
    nbr.refresh(rest_position)
    return nbr
