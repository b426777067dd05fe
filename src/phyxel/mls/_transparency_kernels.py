"""numba kernels of the transparency method (Pauly et al. 2005, §2.1): node pairs and
embedded points against crack triangles (segment–triangle tests) and their distance to the
crack fronts (a uniform grid of front segments), giving the weights ω' of the cut pairs.

Arrays in, ``out=`` arrays written, as in ``mls._kernels`` (whose weight function ω this uses).
"""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange
from phyxel.mls._kernels import weight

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
