"""Embedding of surface points (surfels) in the node field: free-form deformation.

Müller et al. 2004, §5 and Pauly et al. 2005, §3.2 (Fig. 4): a surfel's displacement is the
weighted average of its nodes' first-order Taylor expansions, u(P) = Σ_j w_j (u_j + G_j (P − X_j)),
and its normal is transformed by F⁻ᵀ with F = I + Σ_j w_j G_j.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from phyxel.mls import _kernels

__all__ = ["Embedding", "build_embedding", "node_grid", "nodes_near", "deform",
           "append_embedding",
           "point_gradient", "point_jacobian"]


@dataclass
class Embedding:
    """CSR over points: offsets (m+1,) int64, indices (nnz,) int32 node j, weight (nnz,)
    float64 normalised FFD weights (each point's weights sum to 1), raw (nnz,) the weights
    before normalisation (ω(|P − X_j|/h_j), lowered by the cracks that cut the pair)."""

    offsets: np.ndarray
    indices: np.ndarray
    weight: np.ndarray
    raw: np.ndarray
    _source: np.ndarray | None = None
    _store: dict | None = field(default=None, repr=False, compare=False)

    def source(self) -> np.ndarray:
        """(nnz,) int64 the point of each pair."""
        if self._source is None or len(self._source) != len(self.indices):
            self._source = np.repeat(np.arange(len(self.offsets) - 1), np.diff(self.offsets))
        return self._source


MAX_CELLS = 1 << 22
"""The node grid of :func:`build_embedding` has at most this many cells (larger cells
beyond it: a few far-flung nodes must not make the grid huge)."""


def node_grid(rest_position: np.ndarray, reach: float):
    """A dense grid over the nodes with cells at least ``reach`` [m] wide: (lo, cell, dims,
    cell_start, cell_nodes), the nodes of cell c = (ix · dims[1] + iy) · dims[2] + iz being
    cell_nodes[cell_start[c]:cell_start[c + 1]]."""
    lo = rest_position.min(axis=0)
    extent = rest_position.max(axis=0) - lo
    cell = max(reach, float(np.cbrt(np.prod(extent + reach) / MAX_CELLS)), 1e-12)
    dims = (np.floor(extent / cell).astype(np.int64) + 1)
    cell_start = np.empty(int(dims[0] * dims[1] * dims[2]) + 1, np.int64)
    cell_nodes = np.empty(len(rest_position), np.int64)
    _kernels.sort_into_cells(np.ascontiguousarray(rest_position, np.float64), lo, cell, dims,
                             cell_start, cell_nodes)
    return lo, cell, dims, cell_start, cell_nodes


def nodes_near(rest_position: np.ndarray, points: np.ndarray, reach: float,
               group: np.ndarray | None = None, grid: tuple | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """(n,) bool the nodes within ``reach`` [m] of any of the rest ``points`` (m, 3)
    (|P − X_j| ≤ reach), and (n,) bool those within reach of a point whose ``group`` (m,)
    is 0 (all points, without groups), through the dense node grid (``grid``: one of
    ``node_grid`` with cells of at least ``reach``, to share between queries)."""
    X = np.ascontiguousarray(rest_position, np.float64)
    points = np.ascontiguousarray(points, np.float64).reshape(-1, 3)
    group = np.zeros(len(points), np.int64) if group is None else \
        np.ascontiguousarray(group, np.int64)
    near, first = np.zeros(len(X), bool), np.zeros(len(X), bool)
    if len(points) and len(X):
        grid = node_grid(X, reach) if grid is None else grid
        _kernels.mark_near_nodes(points, group, X, reach, *grid, first, near)
    return near, first


def build_embedding(points: np.ndarray, point_body: np.ndarray, rest_position: np.ndarray,
                    support_radius: np.ndarray, node_body: np.ndarray) -> Embedding:
    """Embed rest-space points (m, 3) [m] in the nodes j of their own body whose support
    covers them, |P − X_j| < h_j; a point no support reaches takes its nearest node of its
    body. The pairs are found in a grid over the nodes (``_kernels.embed_pairs``),
    each point's nodes in increasing order."""
    m = len(points)
    points = np.ascontiguousarray(points, np.float64)
    point_body = np.ascontiguousarray(point_body, np.int64)
    node_body = np.ascontiguousarray(node_body, np.int64)
    counts = np.zeros(m, np.int64)
    offsets = np.zeros(m + 1, dtype=np.int64)
    indices = np.zeros(0, np.int64)
    if m and len(rest_position):
        X = np.ascontiguousarray(rest_position, np.float64)
        h = np.ascontiguousarray(support_radius, np.float64)
        grid = node_grid(X, float(h.max()))
        _kernels.embed_pairs(points, point_body, X, h, node_body, *grid, False, offsets,
                             indices)
        counts = offsets[1:].copy()
        np.cumsum(counts, out=offsets[1:])
        indices = np.empty(int(offsets[-1]), np.int64)
        _kernels.embed_pairs(points, point_body, X, h, node_body, *grid, True, offsets,
                             indices)
    lonely = np.flatnonzero(counts == 0)
    if len(lonely):  # these take their nearest node of their own body
        nearest = np.full(len(lonely), -1, np.int64)
        for body in np.unique(point_body[lonely]):
            members = np.flatnonzero(node_body == body)
            if len(members) == 0:
                continue
            mine = point_body[lonely] == body
            nearest[mine] = members[cKDTree(rest_position[members]).query(
                points[lonely[mine]])[1]]
        found = nearest >= 0
        counts[lonely[found]] = 1
        offsets = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        merged = np.empty(int(offsets[-1]), np.int64)
        alone = np.zeros(m, bool)
        alone[lonely[found]] = True
        slot = np.repeat(alone, counts)
        merged[slot] = nearest[found]
        merged[~slot] = indices
        indices = merged
    indices = indices.astype(np.int32)
    weight, raw = np.empty(len(indices)), np.empty(len(indices))
    _kernels.embed_weights(offsets, indices, points, rest_position, support_radius, weight, raw)
    single = counts == 1
    weight[offsets[:-1][single]] = 1.0
    raw[offsets[:-1][single]] = np.maximum(raw[offsets[:-1][single]], 1e-12)
    return Embedding(offsets, indices, weight, raw)


def deform(embedding: Embedding, points: np.ndarray, normals: np.ndarray,
           rest_position: np.ndarray, displacement: np.ndarray,
           gradient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (m, 3) [m] and unit normals (m, 3) of embedded rest-space points."""
    x = np.empty_like(points)
    n = np.empty_like(normals)
    _kernels.deform_points(embedding.offsets, embedding.indices, embedding.weight, points,
                           normals, rest_position, displacement, gradient, x, n)
    return x, n


def append_embedding(embedding: Embedding, more: Embedding) -> Embedding:
    """The embedding of the points of ``embedding`` followed by those of ``more``.

    The arrays grow in buffers of doubling capacity: the result's arrays are views of
    them, and the next append fills the spare room instead of copying everything (surfels
    are appended at every fracture step). ``embedding``'s own arrays keep their contents
    but share them with the result."""
    m, nnz = len(embedding.offsets) - 1, len(embedding.indices)
    dm, dnnz = len(more.offsets) - 1, len(more.indices)
    names = ("offsets", "indices", "weight", "raw", "_source")
    current = {"offsets": embedding.offsets, "indices": embedding.indices,
               "weight": embedding.weight, "raw": embedding.raw, "_source": embedding.source()}
    length = {"offsets": m + 1, "indices": nnz, "weight": nnz, "raw": nnz, "_source": nnz}
    grow = {"offsets": dm, "indices": dnnz, "weight": dnnz, "raw": dnnz, "_source": dnnz}
    store = embedding._store
    if store is None or any(current[k].base is not store[k] or
                            len(store[k]) < length[k] + grow[k] for k in names):
        store = {}
        for k in names:
            buffer = np.empty(max(2 * (length[k] + grow[k]), 16), current[k].dtype)
            buffer[: length[k]] = current[k]
            store[k] = buffer
    view = {k: store[k][: length[k] + grow[k]] for k in names}
    view["offsets"][m + 1:] = more.offsets[1:] + embedding.offsets[-1]
    view["indices"][nnz:] = more.indices
    view["weight"][nnz:] = more.weight
    view["raw"][nnz:] = more.raw
    view["_source"][nnz:] = more.source() + m
    return Embedding(view["offsets"], view["indices"], view["weight"], view["raw"],
                     view["_source"], store)


def point_gradient(embedding: Embedding, gradient: np.ndarray) -> np.ndarray:
    """(m, 3, 3) float64 deformation gradient F = I + Σ_j w_j G_j at the embedded points,
    from the node gradients ``gradient`` (n, 3, 3) ∂u/∂X; it carries tangent vectors and
    rest-space planes of a point to world space."""
    out = np.empty((len(embedding.offsets) - 1, 3, 3))
    _kernels.point_gradients(embedding.offsets, embedding.indices, embedding.weight, gradient,
                             out)
    return out


def point_jacobian(embedding: Embedding, points: np.ndarray, rest_position: np.ndarray,
                   support_radius: np.ndarray, displacement: np.ndarray,
                   gradient: np.ndarray) -> np.ndarray:
    """(m, 3, 3) float64 the whole derivative ∂x/∂P of the map that moves the embedded
    rest-space points ``points`` (:func:`deform`), weight gradients included
    (``_kernels.point_jacobians``). Where the nodes' first-order expansions agree it is
    :func:`point_gradient`'s F; where they do not (the kink where a drawn rod leaves a rigid
    grip) neighbouring points spread further apart than F says. A surfel re-sized by F there
    falls short of its neighbours a little at every re-reference of a highly plastic body,
    and the shortfalls compound into holes (``scenes/bubble_gum.toml``: 1.08 at the 99th
    percentile per re-reference)."""
    out = np.empty((len(embedding.offsets) - 1, 3, 3))
    _kernels.point_jacobians(embedding.offsets, embedding.indices, embedding.raw,
                             np.ascontiguousarray(points, np.float64), rest_position,
                             support_radius, displacement, gradient, out)
    return out
