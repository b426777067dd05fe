"""Numba kernels of the fracture stage: segment and closest-point queries against crack
triangles (rest space), over CSR candidate lists from ``CrackSet.candidates``."""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange
from phyxel.geometry._kernels import closest_point_triangle
from phyxel.geometry.linalg3 import symmetric_eigen
from phyxel.mls._kernels import weight
from phyxel.mls._transparency_kernels import segment_triangle


@njit_parallel
def first_crossings(p0, p1, cand_offsets, cand, triangles, triangle_crack, skip_crack,
                    out_t, out_crack, out_point):
    """For each segment p0[s]→p1[s], the smallest parameter t ∈ [0, 1] at which it meets a
    candidate triangle whose crack differs from skip_crack[s] (out_t = inf, out_crack = −1
    when none), the crack hit and the point."""
    for s in prange(p0.shape[0]):
        hit = np.empty(3)
        out_t[s] = np.inf
        out_crack[s] = -1
        for q in range(cand_offsets[s], cand_offsets[s + 1]):
            k = cand[q]
            if triangle_crack[k] == skip_crack[s]:
                continue
            t = segment_triangle(p0[s], p1[s], triangles[k, 0], triangles[k, 1],
                                 triangles[k, 2], hit)
            if t > 1e-6 and t < out_t[s]:  # a node starting on a surface does not hit it
                out_t[s] = t
                out_crack[s] = triangle_crack[k]
                for c in range(3):
                    out_point[s, c] = hit[c]


@njit_parallel
def closest_on_triangles(points, cand_offsets, cand, triangles, triangle_crack, only_crack,
                         out_point, out_distance):
    """Closest point to points[s] on the candidate triangles of crack only_crack[s]
    (out_distance = inf when there is none)."""
    for s in prange(points.shape[0]):
        out_distance[s] = np.inf
        px, py, pz = points[s, 0], points[s, 1], points[s, 2]
        for q in range(cand_offsets[s], cand_offsets[s + 1]):
            k = cand[q]
            if triangle_crack[k] != only_crack[s]:
                continue
            qx, qy, qz, _ = closest_point_triangle(
                px, py, pz, triangles[k, 0, 0], triangles[k, 0, 1], triangles[k, 0, 2],
                triangles[k, 1, 0], triangles[k, 1, 1], triangles[k, 1, 2],
                triangles[k, 2, 0], triangles[k, 2, 1], triangles[k, 2, 2])
            d = np.sqrt((qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2)
            if d < out_distance[s]:
                out_distance[s] = d
                out_point[s, 0], out_point[s, 1], out_point[s, 2] = qx, qy, qz


# --- a spatial hash of triangles (Teschner et al. 2003's hashing of a uniform grid) ---------
@njit_parallel
def triangle_spheres(triangles, out_centre, out_radius):
    """Bounding sphere of each triangle: its centroid and the largest vertex distance."""
    for t in prange(triangles.shape[0]):
        for c in range(3):
            out_centre[t, c] = (triangles[t, 0, c] + triangles[t, 1, c] + triangles[t, 2, c]) / 3.0
        r2 = 0.0
        for v in range(3):
            d2 = 0.0
            for c in range(3):
                d2 += (triangles[t, v, c] - out_centre[t, c]) ** 2
            r2 = max(r2, d2)
        out_radius[t] = np.sqrt(r2)


@njit(inline="always")
def _bucket(ix, iy, iz, size):
    return ((ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)) & (size - 1)


@njit(inline="always")
def _spheres_apart(points, p, reach, centres, q, radius):
    """Whether the ball of radius ``reach`` about points[p] misses the sphere of ``radius``
    about centres[q] (squared centre distance > (reach + radius)²)."""
    d2 = 0.0
    for c in range(3):
        d2 += (points[p, c] - centres[q, c]) ** 2
    limit = reach + radius
    return d2 > limit * limit


@njit(inline="always")
def _cell_range(points, p, span, cell):
    """The first and last grid cells (3,) int64 within ``span`` of points[p]."""
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for c in range(3):
        lo[c] = np.int64(np.floor((points[p, c] - span) / cell))
        hi[c] = np.int64(np.floor((points[p, c] + span) / cell))
    return lo, hi


@njit
def hash_grid(centres, cell, size, out_cell, out_start, out_order):
    """Counting sort of points into ``size`` (a power of two) buckets of the cells of edge
    ``cell`` they fall in: bucket b holds out_order[out_start[b]:out_start[b+1]];
    out_cell (m, 3) int64 is each point's cell."""
    m = centres.shape[0]
    count = np.zeros(size + 1, np.int64)
    for t in range(m):
        for c in range(3):
            out_cell[t, c] = np.int64(np.floor(centres[t, c] / cell))
        count[_bucket(out_cell[t, 0], out_cell[t, 1], out_cell[t, 2], size) + 1] += 1
    for b in range(size):
        count[b + 1] += count[b]
    out_start[:] = count
    for t in range(m):
        b = _bucket(out_cell[t, 0], out_cell[t, 1], out_cell[t, 2], size)
        out_order[count[b]] = t
        count[b] += 1


@njit_parallel
def grid_candidates(points, reach, centres, radius, max_radius, cells, cell, start, order,
                    fill, offsets, out):
    """Triangles whose bounding sphere comes within reach[p] of points[p], from the hash
    grid (``hash_grid``); max_radius ≥ every radius. With fill = False, counts them into
    offsets[p + 1]; with fill = True writes them to out[offsets[p]:offsets[p + 1]] in
    increasing order."""
    size = start.shape[0] - 1
    for p in prange(points.shape[0]):
        lo, hi = _cell_range(points, p, reach[p] + max_radius, cell)
        found = 0
        base = offsets[p] if fill else 0
        for ix in range(lo[0], hi[0] + 1):
            for iy in range(lo[1], hi[1] + 1):
                for iz in range(lo[2], hi[2] + 1):
                    b = _bucket(ix, iy, iz, size)
                    for q in range(start[b], start[b + 1]):
                        t = order[q]
                        if cells[t, 0] != ix or cells[t, 1] != iy or cells[t, 2] != iz:
                            continue  # another cell hashed to the same bucket
                        if _spheres_apart(points, p, reach[p], centres, t, radius[t]):
                            continue
                        if fill:
                            out[base + found] = t
                        found += 1
        if fill:  # candidates in triangle order, whatever the hashing
            out[base:base + found] = np.sort(out[base:base + found])
        else:
            offsets[p + 1] = found


@njit
def stress_bounds(stress, out):
    """out[i]: the Frobenius norm of the Voigt stress row i (6,), an upper bound of its
    largest principal value."""
    for i in range(stress.shape[0]):
        s = stress[i]
        normal = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
        shear = s[3] * s[3] + s[4] * s[4] + s[5] * s[5]
        out[i] = np.sqrt(normal + 2 * shear)


@njit
def front_centres(nodes, sizes, out):
    """out[i]: the mean of the nodes of the front holding row i, the fronts' rows being
    consecutive in ``nodes`` (k, 3), ``sizes`` rows each (summed in row order, as numpy's
    ``mean(axis=0)`` does for C-ordered rows, which fronts' nodes are)."""
    start = 0
    for f in range(sizes.shape[0]):
        stop = start + sizes[f]
        total = np.zeros(3)
        for i in range(start, stop):
            for c in range(3):
                total[c] += nodes[i, c]
        for i in range(start, stop):
            for c in range(3):
                out[i, c] = total[c] / sizes[f]
        start = stop


@njit
def smooth_rows(values, closed, passes):
    """``passes`` rounds of (¼, ½, ¼) averaging of the rows of values (k, c) in place, in
    polyline order (one-sided at the ends of an open one)."""
    k, width = values.shape
    if k == 0:
        return
    previous = np.empty(width)
    for _ in range(passes):
        for c in range(width):
            previous[c] = values[k - 1, c] if closed else values[0, c]
        first = values[0].copy()
        for i in range(k):
            for c in range(width):
                if i + 1 < k:
                    after = values[i + 1, c]
                else:
                    after = first[c] if closed else values[i, c]
                current = values[i, c]
                values[i, c] = 0.25 * previous[c] + 0.5 * current + 0.25 * after
                previous[c] = current


@njit(inline="always")
def _add_stress(point, j, X, h, stress, acc):
    """acc += ω(|point − X_j|/h_j) S_j; returns the weight."""
    d = np.sqrt((point[0] - X[j, 0]) ** 2 + (point[1] - X[j, 1]) ** 2
                + (point[2] - X[j, 2]) ** 2)
    if d >= h[j]:
        return 0.0
    w = weight(d / h[j])
    for c in range(6):
        acc[c] += w * stress[j, c]
    return w


@njit_parallel
def sample_stress(points, nearest, offsets, indices, transparency_weight, X, h, stress,
                  out, out_anchor):
    """Stress at points p: Σ_j ω(|p − X_j|/h_j) S_j / Σ_j ω(…) over j = a and the nodes
    the anchor a = nearest[p] still couples to (ω'_aj > 0), in increasing j (the rows of
    ``indices`` are sorted); out (m, 6), out_anchor[p] = a (−1 where no weight is left)."""
    for p in prange(points.shape[0]):
        a = nearest[p]
        total = 0.0
        acc = np.zeros(6)
        own = False  # a itself is added at its place in the increasing order
        for k in range(offsets[a], offsets[a + 1]):
            j = indices[k]
            if not own and j > a:
                total += _add_stress(points[p], a, X, h, stress, acc)
                own = True
            if transparency_weight[k] > 0.0:
                total += _add_stress(points[p], j, X, h, stress, acc)
        if not own:
            total += _add_stress(points[p], a, X, h, stress, acc)
        if total > 0.0:
            out_anchor[p] = a
            for c in range(6):
                out[p, c] = acc[c] / total


@njit
def principal_stresses(stress, out_value, out_vector):
    """Largest eigenvalue and its unit eigenvector of each symmetric stress, given in Voigt
    order xx yy zz yz xz xy (m, 6), by cyclic Jacobi (``geometry.linalg3.symmetric_eigen``):
    out_value (m,), out_vector (m, 3)."""
    a = np.empty((3, 3))
    q = np.empty((3, 3))
    for i in range(stress.shape[0]):
        a[0, 0], a[1, 1], a[2, 2] = stress[i, 0], stress[i, 1], stress[i, 2]
        a[1, 2] = a[2, 1] = stress[i, 3]
        a[0, 2] = a[2, 0] = stress[i, 4]
        a[0, 1] = a[1, 0] = stress[i, 5]
        q[:] = 0.0
        for c in range(3):
            q[c, c] = 1.0
        symmetric_eigen(a, q)
        k = 0
        for c in range(1, 3):
            if a[c, c] > a[k, k]:
                k = c
        out_value[i] = a[k, k]
        for c in range(3):
            out_vector[i, c] = q[c, k]


@njit(inline="always")
def _norm3(x, y, z):
    return np.sqrt(x * x + y * y + z * z)


@njit
def _front_activity(nodes, a, b, closed, lam, threshold, smoothing, out_active):
    """The rows a:b of one front: its λ smoothed along it over ``smoothing`` [m] (passes of
    (¼, ½, ¼), ``propagation.propagate_all``), out_active[i] = whether node i's smoothed λ
    reaches its threshold. Returns (smoothed λ (k, 1), passes, whether any node is active);
    a front of fewer than two nodes is inactive."""
    k = b - a
    smooth_lam = np.empty((k, 1))
    if k < 2:
        for i in range(a, b):
            out_active[i] = False
        return smooth_lam, 0, False
    gap = 0.0
    for i in range(a, b - 1):
        gap += _norm3(nodes[i + 1, 0] - nodes[i, 0], nodes[i + 1, 1] - nodes[i, 1],
                      nodes[i + 1, 2] - nodes[i, 2])
    gap /= k - 1
    passes = int(np.ceil(2.0 * (smoothing / max(gap, 1e-300)) ** 2))
    passes = min(passes, 4 * k)
    for i in range(a, b):
        smooth_lam[i - a, 0] = lam[i]
    smooth_rows(smooth_lam, closed, passes)
    any_active = False
    for i in range(a, b):
        out_active[i] = smooth_lam[i - a, 0] >= threshold[i]
        any_active = any_active or out_active[i]
    return smooth_lam, passes, any_active


@njit
def _raw_tangents(nodes, a, b, closed, out):
    """out (k, 3): the unit tangents (c_{i+1} − c_{i−1}) of the rows a:b of one front,
    clamped at open ends (0 where two neighbours coincide)."""
    for i in range(a, b):
        nxt = i + 1 if i + 1 < b else (a if closed else i)
        prv = i - 1 if i > a else (b - 1 if closed else i)
        tx = nodes[nxt, 0] - nodes[prv, 0]
        ty = nodes[nxt, 1] - nodes[prv, 1]
        tz = nodes[nxt, 2] - nodes[prv, 2]
        tn = _norm3(tx, ty, tz)
        if tn > 0.0:
            tx, ty, tz = tx / tn, ty / tn, tz / tn
        else:
            tx, ty, tz = 0.0, 0.0, 0.0
        out[i - a, 0], out[i - a, 1], out[i - a, 2] = tx, ty, tz


@njit
def _smoothed_tangents(tangent, closed, passes):
    """The raw tangents (k, 3) smoothed along the front over ``passes`` and normalised, in
    place: the tangent a node's step is measured against."""
    smooth_rows(tangent, closed, passes)
    for q in range(tangent.shape[0]):
        tn = _norm3(tangent[q, 0], tangent[q, 1], tangent[q, 2])
        for c in range(3):
            tangent[q, c] = tangent[q, c] / tn if tn > 0.0 else 0.0


@njit(inline="always")
def _across(ux, uy, uz, tangent, q):
    """The sine of the angle between the unit direction u and the unit tangent row q."""
    along = ux * tangent[q, 0] + uy * tangent[q, 1] + uz * tangent[q, 2]
    return np.sqrt(max(0.0, 1.0 - along * along))


@njit
def fronts_awake(offsets, closed, nodes, direction, lam, threshold, spacing, smoothing,
                 history, cap, still_tolerance, out_active, out_awake):
    """Which fronts ``propagate_fronts`` (same arguments) would move: out_active[i] whether
    node i's smoothed λ reaches its threshold, out_awake[f] whether front f has such a
    node that can move farther than still_tolerance[f] [m]. A node cannot when its front's
    γ is 1 (its direction is its last one, whatever the stress) and that direction lies so
    nearly along the front that even a capped step, times the sine of the angle to the
    tangent, stays within the tolerance."""
    for f in range(offsets.shape[0] - 1):
        a, b = offsets[f], offsets[f + 1]
        _, passes, awake = _front_activity(nodes, a, b, closed[f], lam, threshold,
                                           smoothing[f], out_active)
        if awake and history[f] >= 1.0:
            tangent = np.empty((b - a, 3))
            _raw_tangents(nodes, a, b, closed[f], tangent)
            _smoothed_tangents(tangent, closed[f], passes)
            awake = False
            for i in range(a, b):
                pn = _norm3(direction[i, 0], direction[i, 1], direction[i, 2])
                if not out_active[i] or pn <= 0.0:
                    awake = awake or out_active[i]
                    continue
                ux, uy, uz = direction[i, 0] / pn, direction[i, 1] / pn, direction[i, 2] / pn
                mn = _norm3(ux, uy, uz)
                ux, uy, uz = ux / mn, uy / mn, uz / mn
                awake = awake or _across(ux, uy, uz, tangent, i - a) * cap * spacing[i] \
                    > still_tolerance[f]
        out_awake[f] = awake


@njit
def propagate_fronts(offsets, closed, nodes, direction, travel, lam, v, threshold, spacing,
                     smoothing, speed, history, dt, cap, out_old, out_active):
    """One propagation step of every front f, the rows offsets[f]:offsets[f+1] of the flat
    arrays (``propagation.propagate_all`` documents the rule): nodes, direction and travel
    (k, 3), (k, 3), (k,) are updated in place, out_old gets the old positions and
    out_active whether a node's smoothed λ reached its threshold. lam, v : the principal
    stress and direction per node; spacing : local node spacing; per front: closed,
    smoothing length, speed factor α, history γ; cap : the step cap in node spacings."""
    for f in range(offsets.shape[0] - 1):
        a, b = offsets[f], offsets[f + 1]
        k = b - a
        for i in range(a, b):
            for c in range(3):
                out_old[i, c] = nodes[i, c]
        # λ first: a front none of whose nodes reaches its threshold stays as it is, and
        # needs neither its directions nor its tangents (most fronts, once they arrest)
        smooth_lam, passes, any_active = _front_activity(nodes, a, b, closed[f], lam,
                                                         threshold, smoothing[f], out_active)
        if not any_active:
            continue
        centre = np.zeros(3)
        for i in range(a, b):
            for c in range(3):
                centre[c] += nodes[i, c]
        for c in range(3):
            centre[c] /= k
        unit = np.empty((k, 3))
        tangent = np.empty((k, 3))
        _raw_tangents(nodes, a, b, closed[f], tangent)
        for i in range(a, b):
            tx, ty, tz = tangent[i - a, 0], tangent[i - a, 1], tangent[i - a, 2]
            dx = v[i, 1] * tz - v[i, 2] * ty
            dy = v[i, 2] * tx - v[i, 0] * tz
            dz = v[i, 0] * ty - v[i, 1] * tx
            if _norm3(direction[i, 0], direction[i, 1], direction[i, 2]) > 0.0:
                ax, ay, az = direction[i, 0], direction[i, 1], direction[i, 2]
            else:  # a new loop grows outwards
                ax, ay, az = nodes[i, 0] - centre[0], nodes[i, 1] - centre[1], \
                    nodes[i, 2] - centre[2]
            if dx * ax + dy * ay + dz * az < 0.0:
                dx, dy, dz = -dx, -dy, -dz
            unit[i - a, 0], unit[i - a, 1], unit[i - a, 2] = dx, dy, dz
        smooth_rows(unit, closed[f], passes)
        _smoothed_tangents(tangent, closed[f], passes)  # over the same length as the direction
        for i in range(a, b):
            q = i - a
            un = _norm3(unit[q, 0], unit[q, 1], unit[q, 2])
            ux, uy, uz = 0.0, 0.0, 0.0
            if un > 0.0:
                ux, uy, uz = unit[q, 0] / un, unit[q, 1] / un, unit[q, 2] / un
            pn = _norm3(direction[i, 0], direction[i, 1], direction[i, 2])
            if pn > 0.0:  # the history blend of the directions (blend_directions)
                ux = history[f] * (direction[i, 0] / pn) + (1.0 - history[f]) * ux
                uy = history[f] * (direction[i, 1] / pn) + (1.0 - history[f]) * uy
                uz = history[f] * (direction[i, 2] / pn) + (1.0 - history[f]) * uz
                mn = _norm3(ux, uy, uz)
                if mn > 0.0:
                    ux, uy, uz = ux / mn, uy / mn, uz / mn
                else:
                    ux, uy, uz = 0.0, 0.0, 0.0
            rate = speed[f] * max(smooth_lam[q, 0], 0.0)
            dx, dy, dz = ux * rate, uy * rate, uz * rate
            # a node advances the crack only across the front: moving along the front's
            # tangent t it cuts nothing. It keeps its direction, its (capped) step times the
            # sine of the angle to t: a node running along its front stops
            across = _across(ux, uy, uz, tangent, q)
            sx, sy, sz = dx * dt, dy * dt, dz * dt
            length = _norm3(sx, sy, sz)
            scale = across * min(1.0, cap * spacing[i] / max(length, 1e-300))
            sx, sy, sz = sx * scale, sy * scale, sz * scale
            if not out_active[i]:
                sx, sy, sz = 0.0, 0.0, 0.0
            moved = _norm3(sx, sy, sz)
            nodes[i, 0] += sx
            nodes[i, 1] += sy
            nodes[i, 2] += sz
            if out_active[i] and moved > 0.0:
                direction[i, 0], direction[i, 1], direction[i, 2] = dx, dy, dz
            travel[i] += moved


@njit
def block_spheres(centres, radius, block, out_centre, out_radius):
    """Bounding spheres of the blocks of ``block`` consecutive triangle spheres (the
    triangles a front sweeps in one step are consecutive and close together)."""
    t = centres.shape[0]
    for b in range(out_radius.shape[0]):
        lo, hi = b * block, min(t, (b + 1) * block)
        for c in range(3):
            out_centre[b, c] = 0.0
            for q in range(lo, hi):
                out_centre[b, c] += centres[q, c]
            out_centre[b, c] /= hi - lo
        r = 0.0
        for q in range(lo, hi):
            d = np.sqrt((centres[q, 0] - out_centre[b, 0]) ** 2
                        + (centres[q, 1] - out_centre[b, 1]) ** 2
                        + (centres[q, 2] - out_centre[b, 2]) ** 2)
            r = max(r, d + radius[q])
        out_radius[b] = r


@njit_parallel
def block_candidates(points, reach, centres, radius, block, block_centre, block_radius, fill,
                     offsets, out):
    """The triangles of ``grid_candidates`` (bounding sphere within reach[p] of points[p])
    by a scan over blocks of consecutive triangles, for few triangles: with fill = False
    counts them into offsets[p + 1], with fill = True writes them to
    out[offsets[p]:offsets[p + 1]], in increasing order."""
    t = centres.shape[0]
    for p in prange(points.shape[0]):
        found = 0
        base = offsets[p] if fill else 0
        for b in range(block_radius.shape[0]):
            if _spheres_apart(points, p, reach[p], block_centre, b, block_radius[b]):
                continue
            for q in range(b * block, min(t, (b + 1) * block)):
                if _spheres_apart(points, p, reach[p], centres, q, radius[q]):
                    continue
                if fill:
                    out[base + found] = q
                found += 1
        if not fill:
            offsets[p + 1] = found


@njit(inline="always")
def _keep_closest(points, p, k, triangles, out_index, out_point, out_distance):
    """The closest point on triangle k to points[p] replaces out_*[p] if it is closer (at
    equal distance, if k is the smaller index)."""
    qx, qy, qz, _ = closest_point_triangle(
        points[p, 0], points[p, 1], points[p, 2], triangles[k, 0, 0], triangles[k, 0, 1],
        triangles[k, 0, 2], triangles[k, 1, 0], triangles[k, 1, 1], triangles[k, 1, 2],
        triangles[k, 2, 0], triangles[k, 2, 1], triangles[k, 2, 2])
    d = np.sqrt((qx - points[p, 0]) ** 2 + (qy - points[p, 1]) ** 2 + (qz - points[p, 2]) ** 2)
    if d < out_distance[p] or (d == out_distance[p] and k < out_index[p]):
        out_distance[p] = d
        out_index[p] = k
        out_point[p, 0], out_point[p, 1], out_point[p, 2] = qx, qy, qz


@njit_parallel
def grid_closest(points, reach, centres, radius, max_radius, cells, cell, start, order,
                 members, first, triangles, out_index, out_point, out_distance):
    """Per point p, the closest point on the triangles first + members[t] whose bounding
    sphere (centres[t], radius[t]: the hash grid of ``grid_candidates``) comes within
    reach[p], kept in out_index/out_point/out_distance where closer than what they hold
    (ties: the smaller triangle index); ``triangles`` is indexed by that index."""
    size = start.shape[0] - 1
    for p in prange(points.shape[0]):
        lo, hi = _cell_range(points, p, reach[p] + max_radius, cell)
        for ix in range(lo[0], hi[0] + 1):
            for iy in range(lo[1], hi[1] + 1):
                for iz in range(lo[2], hi[2] + 1):
                    b = _bucket(ix, iy, iz, size)
                    for q in range(start[b], start[b + 1]):
                        t = order[q]
                        if cells[t, 0] != ix or cells[t, 1] != iy or cells[t, 2] != iz:
                            continue  # another cell hashed to the same bucket
                        if _spheres_apart(points, p, reach[p], centres, t, radius[t]):
                            continue
                        _keep_closest(points, p, first + members[t], triangles, out_index,
                                      out_point, out_distance)


@njit_parallel
def block_closest(points, reach, centres, radius, block, block_centre, block_radius, first,
                  triangles, out_index, out_point, out_distance):
    """``grid_closest`` by the block scan of ``block_candidates`` (sphere q is triangle
    first + q)."""
    t = centres.shape[0]
    for p in prange(points.shape[0]):
        for b in range(block_radius.shape[0]):
            if _spheres_apart(points, p, reach[p], block_centre, b, block_radius[b]):
                continue
            for q in range(b * block, min(t, (b + 1) * block)):
                if not _spheres_apart(points, p, reach[p], centres, q, radius[q]):
                    _keep_closest(points, p, first + q, triangles, out_index, out_point,
                                  out_distance)


@njit
def thin_front(nodes, closed, spacing, out_keep, out_corners):
    """Node removal of ``front._thin``: in order, a node (not an open front's end) whose
    previous kept neighbour and next node are both closer than spacing/3 is dropped while
    more than three remain; out_keep (k,) the kept nodes, out_corners (k, 3) the (previous,
    dropped, next) rows of each removal. Returns the number of removals."""
    n = nodes.shape[0]
    kept = n
    removed = 0
    for i in range(n):
        out_keep[i] = True
    for i in range(n):
        if not closed and (i == 0 or i == n - 1):
            continue
        prev = (i - 1) % n
        nxt = (i + 1) % n
        while not out_keep[prev] and prev != i:
            prev = (prev - 1) % n
        if _norm3(nodes[i, 0] - nodes[prev, 0], nodes[i, 1] - nodes[prev, 1],
                  nodes[i, 2] - nodes[prev, 2]) < spacing / 3 and \
                _norm3(nodes[nxt, 0] - nodes[i, 0], nodes[nxt, 1] - nodes[i, 1],
                       nodes[nxt, 2] - nodes[i, 2]) < spacing / 3 and kept > 3:
            out_keep[i] = False
            kept -= 1
            out_corners[removed, 0], out_corners[removed, 1] = prev, i
            out_corners[removed, 2] = nxt
            removed += 1
    return removed


@njit
def crack_groups(triangle_crack, group, out_start):
    """Split the triangles into runs of at most ``group`` consecutive triangles of one crack
    (strips of one sweep: nearly flat and compact): run g holds triangles
    out_start[g]:out_start[g+1] (out_start has room for t + 1 entries). Returns the count."""
    t = triangle_crack.shape[0]
    groups = 0
    for q in range(t):
        if groups == 0 or q - out_start[groups - 1] >= group \
                or triangle_crack[out_start[groups - 1]] != triangle_crack[q]:
            out_start[groups] = q
            groups += 1
    out_start[groups] = t
    return groups


@njit_parallel
def group_bounds(triangles, start, out_plane, out_slab, out_box, out_sphere, out_bounds):
    """Per triangle its plane (unnormalised normal n and offset n·v₀: out_plane (t, 4)) and
    its bounding box (lo, hi: out_bounds (t, 6)); per
    run of ``crack_groups`` a slab (unit normal m, the area-weighted mean of its triangles'
    normals each turned to agree with its first, the smallest and largest m·v over its
    vertices, and 1.0 where usable, 0.0 where the normals cancel), a bounding box (lo, hi)
    and a bounding sphere (centre of the box, radius)."""
    for g in prange(start.shape[0] - 1):
        first, stop = start[g], start[g + 1]
        for a in range(6):
            out_slab[g, a] = 0.0
        for a in range(3):
            out_box[g, a], out_box[g, 3 + a] = np.inf, -np.inf
        for q in range(first, stop):
            tri = triangles[q]
            e1x, e1y, e1z = tri[1, 0] - tri[0, 0], tri[1, 1] - tri[0, 1], tri[1, 2] - tri[0, 2]
            e2x, e2y, e2z = tri[2, 0] - tri[0, 0], tri[2, 1] - tri[0, 1], tri[2, 2] - tri[0, 2]
            nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
            out_plane[q, 0], out_plane[q, 1], out_plane[q, 2] = nx, ny, nz
            out_plane[q, 3] = nx * tri[0, 0] + ny * tri[0, 1] + nz * tri[0, 2]
            sign = 1.0
            if nx * out_plane[first, 0] + ny * out_plane[first, 1] \
                    + nz * out_plane[first, 2] < 0.0:
                sign = -1.0
            out_slab[g, 0] += sign * nx
            out_slab[g, 1] += sign * ny
            out_slab[g, 2] += sign * nz
            for a in range(3):
                out_bounds[q, a] = min(tri[0, a], tri[1, a], tri[2, a])
                out_bounds[q, 3 + a] = max(tri[0, a], tri[1, a], tri[2, a])
            for v in range(3):
                for a in range(3):
                    out_box[g, a] = min(out_box[g, a], tri[v, a])
                    out_box[g, 3 + a] = max(out_box[g, 3 + a], tri[v, a])
        length = np.sqrt(out_slab[g, 0] ** 2 + out_slab[g, 1] ** 2 + out_slab[g, 2] ** 2)
        if length > 0.0:
            for a in range(3):
                out_slab[g, a] /= length
            out_slab[g, 3], out_slab[g, 4], out_slab[g, 5] = np.inf, -np.inf, 1.0
        for a in range(3):
            out_sphere[g, a] = 0.5 * (out_box[g, a] + out_box[g, 3 + a])
        radius2 = 0.0
        for q in range(first, stop):
            for v in range(3):
                d2 = 0.0
                for a in range(3):
                    d2 += (triangles[q, v, a] - out_sphere[g, a]) ** 2
                radius2 = max(radius2, d2)
                if out_slab[g, 5] != 0.0:
                    d = out_slab[g, 0] * triangles[q, v, 0] + out_slab[g, 1] \
                        * triangles[q, v, 1] + out_slab[g, 2] * triangles[q, v, 2]
                    out_slab[g, 3] = min(out_slab[g, 3], d)
                    out_slab[g, 4] = max(out_slab[g, 4], d)
        out_sphere[g, 3] = np.sqrt(radius2)


@njit
def merge_mapped(offsets_a, a, map_a, offsets_b, b, map_b, out_offsets, out):
    """Row by row, the union of map_a[a] and map_b[b] in increasing order, for increasing
    rows of a and b and increasing maps (two disjoint subsets' candidates in the indices of
    the whole set): out_offsets (m+1,), out (len a + len b,)."""
    m = offsets_a.shape[0] - 1
    k = 0
    out_offsets[0] = 0
    for p in range(m):
        i, i_end = offsets_a[p], offsets_a[p + 1]
        j, j_end = offsets_b[p], offsets_b[p + 1]
        while i < i_end or j < j_end:
            if j == j_end or (i < i_end and map_a[a[i]] < map_b[b[j]]):
                out[k] = map_a[a[i]]
                i += 1
            else:
                out[k] = map_b[b[j]]
                j += 1
            k += 1
        out_offsets[p + 1] = k


@njit
def merge_candidates(offsets_a, a, offsets_b, b, shift, out_offsets, out):
    """Row by row, the CSR a followed by the CSR b shifted by ``shift`` (b's indices come
    after a's, so increasing rows stay increasing): out_offsets (m+1,), out (len a + len b,)."""
    m = offsets_a.shape[0] - 1
    k = 0
    out_offsets[0] = 0
    for p in range(m):
        for q in range(offsets_a[p], offsets_a[p + 1]):
            out[k] = a[q]
            k += 1
        for q in range(offsets_b[p], offsets_b[p + 1]):
            out[k] = b[q] + shift
            k += 1
        out_offsets[p + 1] = k
