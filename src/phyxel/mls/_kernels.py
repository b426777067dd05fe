"""numba kernels for MLS shape functions (Müller et al. 2004, §3; Pauly et al. 2005, §2).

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


EDGE_SLACK = 1e-9
"""Barycentric slack of the segment–triangle tests: a segment through the shared edge of two
triangles must hit one of them, whatever the rounding (otherwise a crack surface leaks along
its edges)."""


@njit
def segment_triangle(p0, p1, a, b, c, out_point):
    """Intersection parameter t ∈ [0, 1] of the segment p0→p1 with triangle abc, or −1
    (Möller–Trumbore); writes the intersection point."""
    e1 = b - a
    e2 = c - a
    d = p1 - p0
    pv = np.cross(d, e2)
    det = np.dot(e1, pv)
    if abs(det) < 1e-300:
        return -1.0
    inv = 1.0 / det
    tv = p0 - a
    u = np.dot(tv, pv) * inv
    if u < -EDGE_SLACK or u > 1.0 + EDGE_SLACK:
        return -1.0
    qv = np.cross(tv, e1)
    v = np.dot(d, qv) * inv
    if v < -EDGE_SLACK or u + v > 1.0 + EDGE_SLACK:
        return -1.0
    t = np.dot(e2, qv) * inv
    if t < 0.0 or t > 1.0:
        return -1.0
    for k in range(3):
        out_point[k] = p0[k] + t * d[k]
    return t


@njit(inline="always")
def _distance(a, b):
    return np.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


@njit
def distance_to_segments(x, segments):
    """Shortest distance from point x to a set of segments (s, 2, 3); inf if there are none.
    Scalar arithmetic only: no temporaries in the loop (it runs for every partly cut pair)."""
    best2 = np.inf
    x0, x1, x2 = x[0], x[1], x[2]
    for s in range(segments.shape[0]):
        best2 = min(best2, _segment_distance2(x0, x1, x2, segments, s))
    return np.sqrt(best2)


@njit(inline="always")
def _segment_distance2(x0, x1, x2, segments, s):
    """Squared distance from the point (x0, x1, x2) to segment s of (s, 2, 3) segments."""
    a0, a1, a2 = segments[s, 0, 0], segments[s, 0, 1], segments[s, 0, 2]
    b0, b1, b2 = segments[s, 1, 0] - a0, segments[s, 1, 1] - a1, segments[s, 1, 2] - a2
    d0, d1, d2 = x0 - a0, x1 - a1, x2 - a2
    length2 = b0 * b0 + b1 * b1 + b2 * b2
    t = 0.0
    if length2 > 0.0:
        t = min(max((d0 * b0 + d1 * b1 + d2 * b2) / length2, 0.0), 1.0)
    e0, e1, e2 = d0 - t * b0, d1 - t * b1, d2 - t * b2
    return e0 * e0 + e1 * e1 + e2 * e2


@njit
def segment_grid(segments, lo, cell, dims):
    """A dense grid over segments (s, 2, 3): cell (ix, iy, iz) of edge ``cell`` from corner
    ``lo`` lists the segments whose bounding box overlaps it, items[start[c]:start[c+1]]
    with c = (ix·dims[1] + iy)·dims[2] + iz. Returns (start, items)."""
    n = dims[0] * dims[1] * dims[2]
    start = np.zeros(n + 1, np.int64)
    for fill in range(2):
        cursor = start.copy()
        items = np.empty(start[n] if fill else 0, np.int64)
        for q in range(segments.shape[0]):
            a = np.empty(3, np.int64)
            b = np.empty(3, np.int64)
            for c in range(3):
                low = min(segments[q, 0, c], segments[q, 1, c])
                high = max(segments[q, 0, c], segments[q, 1, c])
                a[c] = min(max(np.int64(np.floor((low - lo[c]) / cell)), 0), dims[c] - 1)
                b[c] = min(max(np.int64(np.floor((high - lo[c]) / cell)), 0), dims[c] - 1)
            for ix in range(a[0], b[0] + 1):
                for iy in range(a[1], b[1] + 1):
                    for iz in range(a[2], b[2] + 1):
                        k = (ix * dims[1] + iy) * dims[2] + iz
                        if fill:
                            items[cursor[k]] = q
                            cursor[k] += 1
                        else:
                            start[k + 1] += 1
        if not fill:
            for k in range(n):
                start[k + 1] += start[k]
    return start, items


@njit(inline="always")
def _cut_reach(r, kappa_h):
    """The distance d_s from the front beyond which ω(r + (2 d_s/(κh))²) is exactly 0, with
    a margin for rounding: (2 d_s/(κh))² ≥ 1 − r + 1e-12 there."""
    return 0.5 * kappa_h * np.sqrt(max(1.0 - r, 0.0) + 1e-12) * (1.0 + 1e-9)


@njit
def front_distance(x, first, stop, bound, segments, lo, cell, dims, start, items):
    """``distance_to_segments`` of x to the segments first:stop where it is below
    ``bound``, through ``segment_grid``: the same value whenever the distance is below the
    bound (the nearest segment is among those listed near x), else some value ≥ bound or
    inf."""
    if stop <= first:
        return np.inf
    a = np.empty(3, np.int64)
    b = np.empty(3, np.int64)
    for c in range(3):
        a[c] = np.int64(np.floor((x[c] - bound - lo[c]) / cell))
        b[c] = np.int64(np.floor((x[c] + bound - lo[c]) / cell))
        if b[c] < 0 or a[c] > dims[c] - 1:
            return np.inf
        a[c] = max(a[c], 0)
        b[c] = min(b[c], dims[c] - 1)
    best2 = np.inf
    x0, x1, x2 = x[0], x[1], x[2]
    for ix in range(a[0], b[0] + 1):
        for iy in range(a[1], b[1] + 1):
            for iz in range(a[2], b[2] + 1):
                k = (ix * dims[1] + iy) * dims[2] + iz
                for q in range(start[k], start[k + 1]):
                    s = items[q]
                    if s < first or s >= stop:
                        continue
                    best2 = min(best2, _segment_distance2(x0, x1, x2, segments, s))
    return np.sqrt(best2)


@njit(inline="always")
def _segment_point_distance2(p, q, c):
    """Squared distance from point c[:3] to the segment p→q."""
    dx, dy, dz = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    cx, cy, cz = c[0] - p[0], c[1] - p[1], c[2] - p[2]
    length2 = dx * dx + dy * dy + dz * dz
    t = 0.0
    if length2 > 0.0:
        t = min(1.0, max(0.0, (cx * dx + cy * dy + cz * dz) / length2))
    ex, ey, ez = cx - t * dx, cy - t * dy, cz - t * dz
    return ex * ex + ey * ey + ez * ez


@njit(inline="always")
def _segment_hits_triangle(p, q, tri, out_point):
    """segment_triangle without temporaries, after an axis-aligned box reject: the
    parameter t ∈ [0, 1] where segment p→q meets triangle tri (3, 3), or −1."""
    for c in range(3):
        lo = min(p[c], q[c])
        hi = max(p[c], q[c])
        if max(tri[0, c], tri[1, c], tri[2, c]) < lo or min(tri[0, c], tri[1, c], tri[2, c]) > hi:
            return -1.0
    return _segment_meets_triangle(p, q, tri, out_point)


@njit(inline="always")
def _segment_meets_triangle(p, q, tri, out_point):
    """``_segment_hits_triangle`` without its box reject (Möller–Trumbore)."""
    e1x, e1y, e1z = tri[1, 0] - tri[0, 0], tri[1, 1] - tri[0, 1], tri[1, 2] - tri[0, 2]
    e2x, e2y, e2z = tri[2, 0] - tri[0, 0], tri[2, 1] - tri[0, 1], tri[2, 2] - tri[0, 2]
    dx, dy, dz = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    px_, py_, pz_ = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
    det = e1x * px_ + e1y * py_ + e1z * pz_
    if abs(det) < 1e-300:
        return -1.0
    inv = 1.0 / det
    tx, ty, tz = p[0] - tri[0, 0], p[1] - tri[0, 1], p[2] - tri[0, 2]
    u = (tx * px_ + ty * py_ + tz * pz_) * inv
    if u < -EDGE_SLACK or u > 1.0 + EDGE_SLACK:
        return -1.0
    qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x
    v = (dx * qx + dy * qy + dz * qz) * inv
    if v < -EDGE_SLACK or u + v > 1.0 + EDGE_SLACK:
        return -1.0
    t = (e2x * qx + e2y * qy + e2z * qz) * inv
    if t < 0.0 or t > 1.0:
        return -1.0
    out_point[0] = p[0] + t * dx
    out_point[1] = p[1] + t * dy
    out_point[2] = p[2] + t * dz
    return t


CHUNKS = 64
"""Rows of a CSR are processed in this many chunks."""


@njit_parallel
def transparency_weights(offsets, indices, rows, P, X, h, h_of_neighbour, candidate_offsets,
                         candidates, group_start, plane, bounds, slab, box, sphere, triangles,
                         triangle_crack, front_segments, front_offsets, kappa, weight_inout,
                         cut_crack, cut_point, out_lowered, grid_lo, grid_cell, grid_dims,
                         grid_start, grid_items):
    """Transparency weights for the pairs (p, j) of the sources p = rows[q] of a CSR, P[q]
    the point of source rows[q] (Organ et al. 1996; Pauly et al. 2005, §2.1): if the segment
    P_p→X_j crosses a crack surface at x_s, at
    distance d_s from that crack's front, ω' = ω(|X_j − P_p|/h + (2 d_s/(κ h))²), h = h[k] per
    pair (or, with ``h_of_neighbour``, h = h[j] per node: the support radius of the pair's
    node); the most opaque crossing counts, and weights only ever decrease (cuts never
    heal); a crack with no front cuts fully. Node pairs use P = X and h_k = h_i; surfel
    embeddings P = surfels and the nodes' radii with h_of_neighbour (no pair-sized copy).

    The triangles come in runs (``CrackSet.groups``: group_start, per-triangle plane and
    bounds, per-run slab, box and sphere); ``candidates`` (CSR per source, increasing) lists
    the runs to test for source rows[q]; out_lowered[q] tells whether any of its weights fell.
    A pair skips a run when both its ends lie beyond the same
    face of the run's slab, or its segment misses the run's box or sphere, and a triangle when
    its segment misses the triangle's box or both ends lie strictly on one side of its plane.
    The front segments of crack c are ``front_segments[front_offsets[c]:front_offsets[c+1]]``.
    A pair left partly cut records its crack and x_s in ``cut_crack``/``cut_point`` (so later
    front motion can update it without new segment tests); a pair cut fully gets cut_crack =
    −1. d_s is found through ``segment_grid`` (grid_*), with cells of at least κ h/2: beyond
    that ω' = 0 anyway.

    Nearly every (pair, run) test rejects (96% in the Fig. 1 burst's surfel re-cut), so they
    are made first, per source, run by run over its pairs: branch-free over contiguous
    copies of the pair ends, with the source's own terms hoisted out (its side of each
    triangle's plane too). The pairs then visit the runs that passed in the same order as
    before, so the weights are the same."""
    m = rows.shape[0]
    chunks = min(m, CHUNKS)
    most_pairs, most_runs = 0, 0
    for q in range(m):
        most_pairs = max(most_pairs, offsets[rows[q] + 1] - offsets[rows[q]])
        most_runs = max(most_runs, candidate_offsets[q + 1] - candidate_offsets[q])
    longest = 0
    for g in range(group_start.shape[0] - 1):
        longest = max(longest, group_start[g + 1] - group_start[g])
    for chunk in prange(chunks):
        hit = np.empty(3)
        ends = np.empty((6, most_pairs))  # X_j and X_j − P_p, coordinate-major
        pads = np.empty(most_pairs)
        length2 = np.empty(most_pairs)
        passed = np.empty((most_runs, most_pairs), np.bool_)
        sides = np.empty((most_runs, longest))  # the source's side of each triangle's plane
        for q in range(chunk * m // chunks, (chunk + 1) * m // chunks):
            out_lowered[q] = False
            first, runs = candidate_offsets[q], candidate_offsets[q + 1] - candidate_offsets[q]
            if runs == 0:
                continue
            base, count = offsets[rows[q]], offsets[rows[q] + 1] - offsets[rows[q]]
            for a in range(count):
                k = base + a
                j = indices[k]
                for c in range(3):
                    ends[c, a] = X[j, c]
                    ends[3 + c, a] = X[j, c] - P[q, c]
                pads[a] = 1e-6 * (h[indices[k]] if h_of_neighbour else h[k])
                length2[a] = ends[3, a] * ends[3, a] + ends[4, a] * ends[4, a] \
                    + ends[5, a] * ends[5, a]
            for b in range(runs):
                g = candidates[first + b]
                if _run_rejects(P[q], count, g, slab, box, sphere, ends, pads, length2,
                                passed[b]):
                    for t in range(group_start[g], group_start[g + 1]):
                        sides[b, t - group_start[g]] = plane[t, 0] * P[q, 0] \
                            + plane[t, 1] * P[q, 1] + plane[t, 2] * P[q, 2] - plane[t, 3]
            for a in range(count):
                k = base + a
                before = weight_inout[k]
                if before > 0.0:
                    h_k = h[indices[k]] if h_of_neighbour else h[k]
                    _pair_weight(q, k, indices[k], P, X, h_k, first, runs, candidates,
                                 passed, sides, a, group_start, plane, bounds, triangles,
                                 triangle_crack, front_segments, front_offsets, kappa,
                                 weight_inout, cut_crack, cut_point, hit, grid_lo, grid_cell,
                                 grid_dims, grid_start, grid_items)
                    if weight_inout[k] < before:
                        out_lowered[q] = True


@njit_parallel
def row_reach(offsets, indices, raw, rows, P, X, out_reach):
    """out_reach[q]: the length of the longest pair of source rows[q] (point P[q]) that still
    couples (raw weight > 0), 0 if none does: how far its segments reach."""
    for q in prange(rows.shape[0]):
        p = rows[q]
        longest = 0.0
        for k in range(offsets[p], offsets[p + 1]):
            if raw[k] > 0.0:
                longest = max(longest, _distance(X[indices[k]], P[q]))
        out_reach[q] = longest


@njit(inline="always")
def _run_rejects(p, count, g, slab, box, sphere, ends, pads, length2, out_passed):
    """``out_passed[a]``: whether the segment p→X_j of pair a of the source at p may meet a
    triangle of run g: not when both ends lie beyond the same face of the run's slab, or
    the segment misses its box or its bounding sphere (pads[a] of slack). ``ends`` holds
    X_j (rows 0–2) and X_j − p (rows 3–5); p's own terms are taken once. Branch-free.
    Returns whether any pair passed."""
    has_slab = slab[g, 5] > 0.0
    s_p = slab[g, 0] * p[0] + slab[g, 1] * p[1] + slab[g, 2] * p[2]
    n0, n1, n2, low, high = slab[g, 0], slab[g, 1], slab[g, 2], slab[g, 3], slab[g, 4]
    b0, b1, b2, b3, b4, b5 = box[g, 0], box[g, 1], box[g, 2], box[g, 3], box[g, 4], box[g, 5]
    p0, p1, p2 = p[0], p[1], p[2]
    cx, cy, cz = sphere[g, 0] - p0, sphere[g, 1] - p1, sphere[g, 2] - p2
    radius = sphere[g, 3]
    anything = False
    for a in range(count):
        pad = pads[a]
        x0, x1, x2 = ends[0, a], ends[1, a], ends[2, a]
        s_x = n0 * x0 + n1 * x1 + n2 * x2
        apart = has_slab & (((s_p > high + pad) & (s_x > high + pad))
                            | ((s_p < low - pad) & (s_x < low - pad)))
        apart |= (max(p0, x0) < b0 - pad) | (min(p0, x0) > b3 + pad)
        apart |= (max(p1, x1) < b1 - pad) | (min(p1, x1) > b4 + pad)
        apart |= (max(p2, x2) < b2 - pad) | (min(p2, x2) > b5 + pad)
        dx, dy, dz = ends[3, a], ends[4, a], ends[5, a]
        l2 = length2[a]
        t = min(1.0, max(0.0, (cx * dx + cy * dy + cz * dz) / max(l2, 1e-300)))
        t = t if l2 > 0.0 else 0.0
        ex, ey, ez = cx - t * dx, cy - t * dy, cz - t * dz
        apart |= ex * ex + ey * ey + ez * ez > (radius + pad) ** 2
        out_passed[a] = not apart
        anything |= not apart
    return anything


@njit
def _pair_weight(p, k, j, P, X, h, first, runs, candidates, passed, sides, a,
                 group_start, plane, bounds, triangles, triangle_crack, front_segments,
                 front_offsets,
                 kappa, weight_inout, cut_crack, cut_point, hit, grid_lo, grid_cell, grid_dims,
                 grid_start, grid_items):
    """``transparency_weights`` for pair k = (P[p], X[j]) of support radius h, the a-th of its
    source, over the runs ``passed`` left to it (``sides``: the source's side of their
    triangles' planes)."""
    best = weight_inout[k]
    r = _distance(X[j], P[p]) / h
    lo0, hi0 = min(P[p, 0], X[j, 0]), max(P[p, 0], X[j, 0])
    lo1, hi1 = min(P[p, 1], X[j, 1]), max(P[p, 1], X[j, 1])
    lo2, hi2 = min(P[p, 2], X[j, 2]), max(P[p, 2], X[j, 2])
    for b in range(runs):
        if not passed[b, a]:
            continue
        g = candidates[first + b]
        for t in range(group_start[g], group_start[g + 1]):
            if bounds[t, 3] < lo0 or bounds[t, 0] > hi0 or bounds[t, 4] < lo1 \
                    or bounds[t, 1] > hi1 or bounds[t, 5] < lo2 or bounds[t, 2] > hi2:
                continue
            side = sides[b, t - group_start[g]]
            s_j = plane[t, 0] * X[j, 0] + plane[t, 1] * X[j, 1] + plane[t, 2] * X[j, 2] \
                - plane[t, 3]
            if s_j * side > 0.0:
                continue
            if _segment_meets_triangle(P[p], X[j], triangles[t], hit) < 0.0:
                continue
            crack = triangle_crack[t]
            d_s = front_distance(hit, front_offsets[crack], front_offsets[crack + 1],
                                 _cut_reach(r, kappa * h), front_segments,
                                 grid_lo, grid_cell, grid_dims, grid_start, grid_items)
            value = 0.0
            if d_s < np.inf:
                value = weight(r + (2.0 * d_s / (kappa * h)) ** 2)
            if value < best:
                best = value
                cut_crack[k] = crack if value > 0.0 else -1
                for c in range(3):
                    cut_point[k, c] = hit[c]
            if best <= 0.0:
                weight_inout[k] = best
                return
    weight_inout[k] = best


@njit_parallel
def refresh_partial_cuts(pairs, source, indices, P, X, h_pair, front_segments, front_offsets,
                         kappa, weight_inout, cut_crack, cut_point, grid_lo, grid_cell,
                         grid_dims, grid_start, grid_items):
    """The partly cut pairs ``pairs`` after their cracks' fronts moved: d_s is measured again
    from the recorded crossing x_s; weights only decrease; a pair whose crack has no front
    left is cut fully (cut_crack = −1). source (q,) and h_pair (q,) are per listed pair:
    the row of P it starts from and its support radius. d_s through ``segment_grid``."""
    for q in prange(pairs.shape[0]):
        k = pairs[q]
        crack = cut_crack[k]
        if crack < 0:
            continue
        p = source[q]
        j = indices[k]
        r = _distance(X[j], P[p]) / h_pair[q]
        d_s = front_distance(cut_point[k], front_offsets[crack], front_offsets[crack + 1],
                             _cut_reach(r, kappa * h_pair[q]), front_segments, grid_lo,
                             grid_cell, grid_dims, grid_start, grid_items)
        value = 0.0
        if d_s < np.inf:
            value = weight(r + (2.0 * d_s / (kappa * h_pair[q])) ** 2)
        if value < weight_inout[k]:
            weight_inout[k] = value
        if weight_inout[k] <= 0.0:
            cut_crack[k] = -1


@njit_parallel
def visible_through_nodes(point_offsets, point_nodes, anchor, offsets, indices,
                          transparency_weight, out_visible):
    """For the candidate pairs (p, j) of a CSR over points, whether node j is seen from
    point p as its anchor node i = anchor[p] sees it: j == i, or the pair (i, j) still
    couples (ω'_ij > 0). Rows of ``indices`` are sorted (binary search)."""
    for p in prange(point_offsets.shape[0] - 1):
        i = anchor[p]
        for k in range(point_offsets[p], point_offsets[p + 1]):
            j = point_nodes[k]
            if i < 0:
                out_visible[k] = False
                continue
            if j == i:
                out_visible[k] = True
                continue
            lo = offsets[i]
            hi = offsets[i + 1]
            while lo < hi:
                mid = (lo + hi) // 2
                if indices[mid] < j:
                    lo = mid + 1
                else:
                    hi = mid
            out_visible[k] = lo < offsets[i + 1] and indices[lo] == j and \
                transparency_weight[lo] > 0.0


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
