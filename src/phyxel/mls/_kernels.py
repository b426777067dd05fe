"""numba kernels for MLS shape functions (Müller et al. 2004, §3; Pauly et al. 2005, §2); the
transparency method's kernels are in ``mls._transparency_kernels``.

Arrays in, ``out=`` arrays written. ``i`` is the node being evaluated, ``j`` its neighbour,
``k`` a pair index into the CSR arrays ``offsets`` / ``indices``.
"""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange
from phyxel.geometry.linalg3 import cofactor


@njit
def weight(r):
    """ω(r) = 1 − 6r² + 8r³ − 3r⁴ for r ≤ 1, else 0 (Pauly et al. 2005, §2)."""
    if r >= 1.0:
        return 0.0
    r2 = r * r
    return 1.0 - 6.0 * r2 + 8.0 * r2 * r - 3.0 * r2 * r2


@njit_parallel
def base_weights(offsets, indices, X, h, out_w):
    """out_w[k] = ω(|X_j − X_i| / h_i) for every pair k = (i, j)."""
    n = offsets.shape[0] - 1
    for i in prange(n):
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            dx = X[j, 0] - X[i, 0]
            dy = X[j, 1] - X[i, 1]
            dz = X[j, 2] - X[i, 2]
            out_w[k] = weight(np.sqrt(dx * dx + dy * dy + dz * dz) / h[i])


@njit_parallel
def visibility(offsets, transparency_weight, weight, node_mask, out):
    """Ω_i = Σ_j ω'_ij / ω_ij (Pauly et al. 2005, §4) into ``out`` for the masked nodes."""
    n = offsets.shape[0] - 1
    for i in prange(n):
        if not node_mask[i]:
            continue
        total = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            if weight[k] > 0.0:
                total += transparency_weight[k] / weight[k]
        out[i] = total


@njit
def _robust_inverse(A, rcond, out):
    """Regularised inverse of the symmetric 3×3 ``A``: eigenvalues below rcond·λ_max are
    lifted to rcond·λ_max, so cond ≤ 1/rcond and |d_ij| stays bounded when cracks leave a node
    few, nearly coplanar neighbours (a bounded d keeps the explicit step stable). Exact
    inverse for every well-conditioned A. Returns the number of lifted directions."""
    lam, vec = np.linalg.eigh(A)
    top = max(lam[2], 0.0)
    dropped = 0
    for a in range(3):
        for b in range(3):
            out[a, b] = 0.0
    if top <= 0.0:
        return 3
    for m in range(3):
        value = lam[m]
        if value < rcond * top:
            dropped += 1
            value = rcond * top
        inv = 1.0 / value
        for a in range(3):
            for b in range(3):
                out[a, b] += inv * vec[a, m] * vec[b, m]
    return dropped


@njit_parallel
def shape_derivatives(offsets, indices, X, w, node_weight, rcond, node_mask, out_A, out_Ainv,
                      out_d, out_dsum, out_rank, out_w):
    """Moment matrices and MLS derivative vectors for the nodes where ``node_mask`` is set.

    Weighted MLS: each neighbour counts by its node weight s_j (its share of the initial
    sample it came from, ``neighborhood.node_weights``), relative to s_i so that A keeps the
    size of Σ ω' X Xᵀ: w̃_ij = ω'_ij s_j / s_i,  A_i = Σ_j w̃_ij X_ij X_ijᵀ,
    d_ij = A_i⁻¹ X_ij w̃_ij,  dsum_i = Σ_j d_ij (Müller et al. 2004, eq. 7; DESIGN.md's
    conventions when all s are equal). A node split into k nodes of 1/k its share then leaves
    the operator of its neighbours unchanged. ``out_w`` gets w̃ (the weights the forces'
    stabilisation must use with this A); ``out_rank`` gets 3 − dropped.
    """
    n = offsets.shape[0] - 1
    for i in prange(n):
        if not node_mask[i]:
            continue
        own = node_weight[i]
        scale = 1.0 / own if own > 0.0 else 1.0
        A = np.zeros((3, 3))
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            wk = w[k] * node_weight[j] * scale
            out_w[k] = wk
            for a in range(3):
                xa = X[j, a] - X[i, a]
                for b in range(3):
                    A[a, b] += wk * xa * (X[j, b] - X[i, b])
        Ainv = np.empty((3, 3))
        out_rank[i] = 3 - _robust_inverse(A, rcond, Ainv)
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            x0 = X[j, 0] - X[i, 0]
            x1 = X[j, 1] - X[i, 1]
            x2 = X[j, 2] - X[i, 2]
            wk = out_w[k]
            d0 = wk * (Ainv[0, 0] * x0 + Ainv[0, 1] * x1 + Ainv[0, 2] * x2)
            d1 = wk * (Ainv[1, 0] * x0 + Ainv[1, 1] * x1 + Ainv[1, 2] * x2)
            d2 = wk * (Ainv[2, 0] * x0 + Ainv[2, 1] * x1 + Ainv[2, 2] * x2)
            out_d[k, 0] = d0
            out_d[k, 1] = d1
            out_d[k, 2] = d2
            s0 += d0
            s1 += d1
            s2 += d2
        out_dsum[i, 0] = s0
        out_dsum[i, 1] = s1
        out_dsum[i, 2] = s2
        for a in range(3):
            for b in range(3):
                out_A[i, a, b] = A[a, b]
                out_Ainv[i, a, b] = Ainv[a, b]


@njit(inline="always")
def nodal_gradient(i, start, stop, indices, d, w, field):
    """G = Σ_k (f_j − f_i) d_kᵀ over the pairs k = start..stop of node i (Pauly et al. 2005,
    eq. 2; G_ab = ∂f_a/∂X_b), row by row, and Σ_k ω'_k |f_j − f_i|² (for the stabilisation)."""
    g00 = g01 = g02 = g10 = g11 = g12 = g20 = g21 = g22 = 0.0
    square = 0.0
    for k in range(start, stop):
        j = indices[k]
        f0 = field[j, 0] - field[i, 0]
        f1 = field[j, 1] - field[i, 1]
        f2 = field[j, 2] - field[i, 2]
        d0 = d[k, 0]
        d1 = d[k, 1]
        d2 = d[k, 2]
        g00 += f0 * d0
        g01 += f0 * d1
        g02 += f0 * d2
        g10 += f1 * d0
        g11 += f1 * d1
        g12 += f1 * d2
        g20 += f2 * d0
        g21 += f2 * d1
        g22 += f2 * d2
        square += w[k] * (f0 * f0 + f1 * f1 + f2 * f2)
    return g00, g01, g02, g10, g11, g12, g20, g21, g22, square


@njit_parallel
def displacement_gradients(offsets, indices, d, w, u, out_G):
    """G_i = Σ_j (u_j − u_i) d_ijᵀ, so G_ab = ∂u_a/∂X_b (Pauly et al. 2005, eq. 2)."""
    n = offsets.shape[0] - 1
    for i in prange(n):
        g = nodal_gradient(i, offsets[i], offsets[i + 1], indices, d, w, u)
        for a in range(3):
            for b in range(3):
                out_G[i, a, b] = g[3 * a + b]


@njit_parallel
def embed_weights(offsets, indices, P, X, h, out_w, out_raw):
    """Free-form-deformation weights of points P on nodes X (CSR over points): ω(|P − X_j|/h_j)
    normalised to sum 1 per point (Müller et al. 2004, §5) in out_w, and before normalising
    in out_raw."""
    m = offsets.shape[0] - 1
    for p in prange(m):
        total = 0.0
        for k in range(offsets[p], offsets[p + 1]):
            j = indices[k]
            dx = P[p, 0] - X[j, 0]
            dy = P[p, 1] - X[j, 1]
            dz = P[p, 2] - X[j, 2]
            wk = weight(np.sqrt(dx * dx + dy * dy + dz * dz) / h[j])
            out_w[k] = wk
            out_raw[k] = wk
            total += wk
        if total > 0.0:
            for k in range(offsets[p], offsets[p + 1]):
                out_w[k] /= total


@njit_parallel
def deform_points(offsets, indices, w, P, Pn, X, u, G, out_x, out_n):
    """World positions and normals of embedded points by first-order Taylor expansion of the
    node displacements: u(P) = Σ_j w_j (u_j + G_j (P − X_j)); F(P) = I + Σ_j w_j G_j;
    n = F⁻ᵀ n₀ / |F⁻ᵀ n₀| (Müller et al. 2004, §5)."""
    m = offsets.shape[0] - 1
    for p in prange(m):
        ux = 0.0
        uy = 0.0
        uz = 0.0
        F = np.eye(3)
        for k in range(offsets[p], offsets[p + 1]):
            j = indices[k]
            wk = w[k]
            r0 = P[p, 0] - X[j, 0]
            r1 = P[p, 1] - X[j, 1]
            r2 = P[p, 2] - X[j, 2]
            ux += wk * (u[j, 0] + G[j, 0, 0] * r0 + G[j, 0, 1] * r1 + G[j, 0, 2] * r2)
            uy += wk * (u[j, 1] + G[j, 1, 0] * r0 + G[j, 1, 1] * r1 + G[j, 1, 2] * r2)
            uz += wk * (u[j, 2] + G[j, 2, 0] * r0 + G[j, 2, 1] * r1 + G[j, 2, 2] * r2)
            for a in range(3):
                for b in range(3):
                    F[a, b] += wk * G[j, a, b]
        out_x[p, 0] = P[p, 0] + ux
        out_x[p, 1] = P[p, 1] + uy
        out_x[p, 2] = P[p, 2] + uz
        # cofactor(F) = det(F) F^-T; its direction is what we need and it never divides
        c00, c01, c02, c10, c11, c12, c20, c21, c22 = cofactor(
            F[0, 0], F[0, 1], F[0, 2], F[1, 0], F[1, 1], F[1, 2], F[2, 0], F[2, 1], F[2, 2])
        n0 = Pn[p, 0]
        n1 = Pn[p, 1]
        n2 = Pn[p, 2]
        a0 = c00 * n0 + c01 * n1 + c02 * n2
        a1 = c10 * n0 + c11 * n1 + c12 * n2
        a2 = c20 * n0 + c21 * n1 + c22 * n2
        det = F[0, 0] * c00 + F[0, 1] * c01 + F[0, 2] * c02
        if det < 0.0:
            a0 = -a0
            a1 = -a1
            a2 = -a2
        norm = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if norm > 0.0:
            out_n[p, 0] = a0 / norm
            out_n[p, 1] = a1 / norm
            out_n[p, 2] = a2 / norm
        else:
            out_n[p, 0] = n0
            out_n[p, 1] = n1
            out_n[p, 2] = n2


@njit_parallel
def point_gradients(offsets, indices, w, G, out_F):
    """Deformation gradient at embedded points, F(P) = I + Σ_j w_j G_j, the same field that
    moves them in :func:`deform_points` (Müller et al. 2004, §5); out_F (m, 3, 3)."""
    m = offsets.shape[0] - 1
    for p in prange(m):
        for a in range(3):
            for b in range(3):
                out_F[p, a, b] = 1.0 if a == b else 0.0
        for k in range(offsets[p], offsets[p + 1]):
            j = indices[k]
            wk = w[k]
            for a in range(3):
                for b in range(3):
                    out_F[p, a, b] += wk * G[j, a, b]


@njit_parallel
def rows_with_any(offsets, indices, mask, out):
    """out[p] = True if some pair (p, j) of the CSR has mask[j]."""
    for p in prange(offsets.shape[0] - 1):
        for k in range(offsets[p], offsets[p + 1]):
            if mask[indices[k]]:
                out[p] = True
                break


@njit
def weight_slope(r):
    """dω/dr = −12 r (1 − r)² for r < 1, else 0 (the derivative of :func:`weight`)."""
    if r >= 1.0:
        return 0.0
    s = 1.0 - r
    return -12.0 * r * s * s


@njit_parallel
def point_jacobians(offsets, indices, raw, P, X, h, u, G, out_J):
    """The whole derivative of the embedding map at points P (m, 3):
    x(P) = P + Σ_j w_j(P) (u_j + G_j (P − X_j)) with w_j = raw_j / Σ_k raw_k gives
    J = I + Σ_j w_j G_j + Σ_j (u_j + G_j (P − X_j)) ⊗ ∇w_j,
    ∇w_j = (∇raw_j − w_j Σ_k ∇raw_k) / Σ_k raw_k, ∇raw_j = c_j ω'(d_j/h_j) / h_j (P − X_j)/d_j,
    c_j = raw_j / ω(d_j/h_j) the pair's transparency factor, taken as locally constant.
    The first two terms are :func:`point_gradients`' F; the last is where the nodes' Taylor
    expansions disagree (a kink in the field), which F alone does not see. out_J (m, 3, 3)."""
    m = offsets.shape[0] - 1
    for p in prange(m):
        start, stop = offsets[p], offsets[p + 1]
        for a in range(3):
            for b in range(3):
                out_J[p, a, b] = 1.0 if a == b else 0.0
        total = 0.0
        for k in range(start, stop):
            total += raw[k]
        if total <= 0.0:
            continue
        # one pass: Σ_j v_j ⊗ ∇w_j = (Σ_j v_j ⊗ g_j − (Σ_j w_j v_j) ⊗ Σ_j g_j) / Σ raw,
        # v_j = u_j + G_j r_j, g_j = ∇raw_j
        outer = np.zeros((3, 3))
        mean = np.zeros(3)
        sum_grad = np.zeros(3)
        value = np.zeros(3)
        r = np.zeros(3)
        for k in range(start, stop):
            j = indices[k]
            for a in range(3):
                r[a] = P[p, a] - X[j, a]
            d = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
            wk = raw[k] / total
            for a in range(3):
                value[a] = u[j, a] + G[j, a, 0] * r[0] + G[j, a, 1] * r[1] + G[j, a, 2] * r[2]
                mean[a] += wk * value[a]
                for b in range(3):
                    out_J[p, a, b] += wk * G[j, a, b]
            if stop - start == 1 or d <= 0.0:
                continue
            base = weight(d / h[j])
            if base <= 0.0:
                continue
            slope = raw[k] / base * weight_slope(d / h[j]) / (h[j] * d)
            for b in range(3):
                sum_grad[b] += slope * r[b]
                for a in range(3):
                    outer[a, b] += value[a] * slope * r[b]
        for a in range(3):
            for b in range(3):
                out_J[p, a, b] += (outer[a, b] - mean[a] * sum_grad[b]) / total


@njit
def _cell_range(p, lo, cell, dims, out_first, out_last):
    """The cells (clipped to the grid) a point ``p`` (3,) can reach within one cell size."""
    for a in range(3):
        c = int(np.floor((p[a] - lo[a]) / cell))
        out_first[a] = max(c - 1, 0)
        out_last[a] = min(c + 1, dims[a] - 1)


@njit
def sort_into_cells(X, lo, cell, dims, out_start, out_nodes):
    """A counting sort of the points X (n, 3) into the dense grid of ``embed_pairs``: the
    points of cell c = (ix · dims[1] + iy) · dims[2] + iz, ix = min(floor((X − lo) / cell),
    dims − 1), are out_nodes[out_start[c]:out_start[c + 1]], in increasing order."""
    n = X.shape[0]
    key = np.empty(n, np.int64)
    out_start[:] = 0
    for i in range(n):
        k = 0
        for c in range(3):
            k = k * dims[c] + min(np.int64(np.floor((X[i, c] - lo[c]) / cell)), dims[c] - 1)
        key[i] = k
        out_start[k + 1] += 1
    for c in range(out_start.shape[0] - 1):
        out_start[c + 1] += out_start[c]
    cursor = out_start[:-1].copy()
    for i in range(n):
        out_nodes[cursor[key[i]]] = i
        cursor[key[i]] += 1


@njit
def mark_near_nodes(P, group, X, radius, lo, cell, dims, cell_start, cell_nodes, out_first,
                    out_any):
    """The nodes within ``radius`` [m] of some point P[p] (|P_p − X_j| ≤ radius), found in
    the dense node grid of ``embed_pairs`` (cells of at least ``radius``): out_any[j] set
    for every such node, out_first[j] for those near a point of group 0."""
    r2 = radius * radius
    first = np.empty(3, np.int64)
    last = np.empty(3, np.int64)
    for p in range(P.shape[0]):
        _cell_range(P[p], lo, cell, dims, first, last)
        for ix in range(first[0], last[0] + 1):
            for iy in range(first[1], last[1] + 1):
                for iz in range(first[2], last[2] + 1):
                    c = (ix * dims[1] + iy) * dims[2] + iz
                    for s in range(cell_start[c], cell_start[c + 1]):
                        j = cell_nodes[s]
                        dx = P[p, 0] - X[j, 0]
                        dy = P[p, 1] - X[j, 1]
                        dz = P[p, 2] - X[j, 2]
                        if dx * dx + dy * dy + dz * dz <= r2:
                            out_any[j] = True
                            if group[p] == 0:
                                out_first[j] = True


@njit_parallel
def embed_pairs(P, point_body, X, h, node_body, lo, cell, dims, cell_start, cell_nodes, fill,
                offsets, out_indices):
    """The nodes j of point p's body with |P_p − X_j| < h_j, found in a dense grid of cells
    of size ``cell`` ≥ max h over the nodes (nodes sorted by cell, the nodes of cell c are
    cell_nodes[cell_start[c]:cell_start[c + 1]], c = (ix · dims[1] + iy) · dims[2] + iz,
    the cell of a node floor((X − lo) / cell)). With fill = False, counts them into
    offsets[p + 1]; with fill = True writes them to out_indices[offsets[p]:offsets[p + 1]],
    each point's nodes in increasing order."""
    m = P.shape[0]
    for p in prange(m):
        first = np.empty(3, np.int64)
        last = np.empty(3, np.int64)
        _cell_range(P[p], lo, cell, dims, first, last)
        start = offsets[p] if fill else 0
        k = start
        for ix in range(first[0], last[0] + 1):
            for iy in range(first[1], last[1] + 1):
                for iz in range(first[2], last[2] + 1):
                    c = (ix * dims[1] + iy) * dims[2] + iz
                    for s in range(cell_start[c], cell_start[c + 1]):
                        j = cell_nodes[s]
                        if node_body[j] != point_body[p]:
                            continue
                        dx = P[p, 0] - X[j, 0]
                        dy = P[p, 1] - X[j, 1]
                        dz = P[p, 2] - X[j, 2]
                        if np.sqrt(dx * dx + dy * dy + dz * dz) < h[j]:
                            if fill:
                                out_indices[k] = j
                            k += 1
        if not fill:
            offsets[p + 1] = k
            continue
        for a in range(start + 1, k):  # insertion sort: a point has a few tens of nodes
            value = out_indices[a]
            b = a - 1
            while b >= start and out_indices[b] > value:
                out_indices[b + 1] = out_indices[b]
                b -= 1
            out_indices[b + 1] = value


@njit_parallel
def heaviest_parts(offsets, indices, raw, labels, out_best, out_parts):
    """Per point p of an embedding CSR: the number of distinct parts ``labels[j]`` among its
    pairs with raw weight > 0 (out_parts[p]) and the part holding most of its raw weight
    (out_best[p]; the smallest label among equal sums, −1 with no such pair). Each part's
    sum is added up in pair order."""
    m = offsets.shape[0] - 1
    for p in prange(m):
        start, stop = offsets[p], offsets[p + 1]
        first = -1
        single = True
        for k in range(start, stop):
            if raw[k] > 0.0:
                if first < 0:
                    first = k
                elif labels[indices[k]] != labels[indices[first]]:
                    single = False
                    break
        if first < 0:
            out_best[p] = -1
            out_parts[p] = 0
            continue
        if single:
            out_best[p] = labels[indices[first]]
            out_parts[p] = 1
            continue
        parts = 0
        best = -1
        best_mass = 0.0
        for k in range(start, stop):
            if not raw[k] > 0.0:
                continue
            part = labels[indices[k]]
            seen = False
            for q in range(start, k):
                if raw[q] > 0.0 and labels[indices[q]] == part:
                    seen = True
                    break
            if seen:
                continue
            parts += 1
            mass = 0.0
            for q in range(k, stop):
                if raw[q] > 0.0 and labels[indices[q]] == part:
                    mass += raw[q]
            if best < 0 or mass > best_mass or (mass == best_mass and part < best):
                best, best_mass = part, mass
        out_best[p] = best
        out_parts[p] = parts



@njit(inline="always")
def _taylor_point(j, p, P, X, u, G):
    """Where node j's first-order expansion puts point p: X_j + u_j + (I + G_j)(P − X_j)."""
    r0 = P[p, 0] - X[j, 0]
    r1 = P[p, 1] - X[j, 1]
    r2 = P[p, 2] - X[j, 2]
    return (P[p, 0] + u[j, 0] + G[j, 0, 0] * r0 + G[j, 0, 1] * r1 + G[j, 0, 2] * r2,
            P[p, 1] + u[j, 1] + G[j, 1, 0] * r0 + G[j, 1, 1] * r1 + G[j, 1, 2] * r2,
            P[p, 2] + u[j, 2] + G[j, 2, 0] * r0 + G[j, 2, 1] * r1 + G[j, 2, 2] * r2)


@njit(inline="always")
def _agree(k, g, places, indices, reach):
    """Whether rows k and g of ``places`` lie within the larger reach of their nodes."""
    limit = max(reach[indices[k]], reach[indices[g]])
    gap = 0.0
    for a in range(3):
        gap += (places[k, a] - places[g, a]) ** 2
    return gap <= limit * limit


@njit_parallel
def parted_pairs(rows, offsets, indices, weight, P, X, u, G, reach, out_drop):
    """Per point p in ``rows`` of an embedding CSR, the pairs whose node has parted from the point's
    other nodes: where node j's expansion puts p (``_taylor_point``) lies farther than
    reach (the larger of the two nodes') from where the group holding most of p's weight
    puts it. The group of a node g is the nodes that agree with g's place; the group of the
    largest weight wins (the first among equals). out_drop (nnz,) is set for the pairs of
    weight > 0 outside it; a point whose places all agree with its heaviest node's keeps
    every pair (and costs one pass). Pairs of the other points are left as they are."""
    for t in prange(rows.shape[0]):
        p = rows[t]
        start, stop = offsets[p], offsets[p + 1]
        heavy = -1
        for k in range(start, stop):
            out_drop[k] = False
            if weight[k] > 0.0 and (heavy < 0 or weight[k] > weight[heavy]):
                heavy = k
        if heavy < 0:
            continue
        hx, hy, hz = _taylor_point(indices[heavy], p, P, X, u, G)
        parted = False
        for k in range(start, stop):
            if weight[k] > 0.0 and k != heavy:
                x, y, z = _taylor_point(indices[k], p, P, X, u, G)
                limit = max(reach[indices[k]], reach[indices[heavy]])
                if (x - hx) ** 2 + (y - hy) ** 2 + (z - hz) ** 2 > limit * limit:
                    parted = True
                    break
        if not parted:
            continue
        places = np.empty((stop - start, 3))
        for k in range(start, stop):
            places[k - start, 0], places[k - start, 1], places[k - start, 2] = \
                _taylor_point(indices[k], p, P, X, u, G)
        local = indices[start:stop]
        best = -1
        best_mass = -1.0
        for g in range(stop - start):  # the heaviest group
            if not weight[start + g] > 0.0:
                continue
            mass = 0.0
            for k in range(stop - start):
                if weight[start + k] > 0.0 and _agree(k, g, places, local, reach):
                    mass += weight[start + k]
            if mass > best_mass:
                best, best_mass = g, mass
        for k in range(stop - start):
            if weight[start + k] > 0.0:
                out_drop[start + k] = not _agree(k, best, places, local, reach)


@njit
def nodes_adrift(candidates, offsets, indices, X, u, G, reach, out):
    """out[t] = True if node i = candidates[t] lies farther than reach_i from where every
    node j of its row (cut or not) puts it by j's expansion, X_j + u_j + (I + G_j)(X_i − X_j):
    it moved apart from all its neighbours (``parted_pairs`` then decides for its points).
    A node on a crack's face, held by the neighbours on its side, is not adrift."""
    for t in range(candidates.shape[0]):  # the passive nodes, a few: serial
        i = candidates[t]
        adrift = offsets[i + 1] > offsets[i]
        limit = reach[i] * reach[i]
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            x, y, z = _taylor_point(j, i, X, X, u, G)
            gap = ((x - X[i, 0] - u[i, 0]) ** 2 + (y - X[i, 1] - u[i, 1]) ** 2
                   + (z - X[i, 2] - u[i, 2]) ** 2)
            if gap <= limit:
                adrift = False
                break
        out[t] = adrift
