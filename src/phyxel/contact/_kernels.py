"""numba kernels of the contact stage: penalty contact with obstacles, node–node contact
between parts that are not connected (fragments, bodies), and rigid-fragment motion.

Obstacles. Each obstacle is a row of ``geometry`` (m, 7): plane = point(3), unit normal(3), 0;
sphere = center(3), 0, 0, 0, radius; box = center(3), half size(3), 0. ``kind`` 0/1/2; an
obstacle moves with ``obstacle_velocity`` (m, 3) (kinematic, prescribed). A node of contact
radius r penetrates when φ = sdf(x) − r < 0. The normal force is k m (−φ) n − c m (w·n) n
(spring and damper, w = v − v_obstacle the relative velocity); friction is Coulomb,
regularised so it can at most stop the tangential relative motion within one step.
"""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange
from phyxel.geometry.linalg3 import cofactor

PLANE, SPHERE, BOX = 0, 1, 2


@njit(inline="always")
def _obstacle_sdf(kind, geo, x0, x1, x2):
    """Signed distance of point x to the obstacle (positive outside) and its unit normal,
    as (φ, n0, n1, n2) (scalars: no allocation per node)."""
    if kind == PLANE:
        return ((x0 - geo[0]) * geo[3] + (x1 - geo[1]) * geo[4] + (x2 - geo[2]) * geo[5],
                geo[3], geo[4], geo[5])
    if kind == SPHERE:
        r0 = x0 - geo[0]
        r1 = x1 - geo[1]
        r2 = x2 - geo[2]
        dist = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if dist > 0.0:
            return dist - geo[6], r0 / dist, r1 / dist, r2 / dist
        return dist - geo[6], 0.0, 1.0, 0.0
    # box: exact signed distance of an axis-aligned box
    q0 = abs(x0 - geo[0]) - geo[3]
    q1 = abs(x1 - geo[1]) - geo[4]
    q2 = abs(x2 - geo[2]) - geo[5]
    s0 = 1.0 if x0 >= geo[0] else -1.0
    s1 = 1.0 if x1 >= geo[1] else -1.0
    s2 = 1.0 if x2 >= geo[2] else -1.0
    p0, p1, p2 = max(q0, 0.0), max(q1, 0.0), max(q2, 0.0)
    outside = p0 * p0 + p1 * p1 + p2 * p2
    if outside > 0.0:
        dist = np.sqrt(outside)
        return dist, s0 * p0 / dist, s1 * p1 / dist, s2 * p2 / dist
    if q0 >= q1 and q0 >= q2:
        return q0, s0, 0.0, 0.0
    if q1 >= q2:
        return q1, 0.0, s1, 0.0
    return q2, 0.0, 0.0, s2


@njit_parallel
def obstacle_forces(X, u, v, mass, contact_radius, constraint, kind, geometry,
                    obstacle_velocity, friction, stiffness, damping, dt, out_force):
    """Add penalty contact forces [N] at the positions x = X + u to ``out_force``.

    obstacle_velocity : (m, 3) [m/s]; stiffness : k [1/s²] and damping : c [1/s], both per
    unit mass.
    """
    n = X.shape[0]
    for i in prange(n):
        if constraint[i] >= 0:
            continue
        x0 = X[i, 0] + u[i, 0]
        x1 = X[i, 1] + u[i, 1]
        x2 = X[i, 2] + u[i, 2]
        for o in range(kind.shape[0]):
            phi, n0, n1, n2 = _obstacle_sdf(kind[o], geometry[o], x0, x1, x2)
            phi -= contact_radius[i]
            if phi >= 0.0:
                continue
            w0 = v[i, 0] - obstacle_velocity[o, 0]
            w1 = v[i, 1] - obstacle_velocity[o, 1]
            w2 = v[i, 2] - obstacle_velocity[o, 2]
            vn = w0 * n0 + w1 * n1 + w2 * n2
            fn = mass[i] * (-stiffness * phi - damping * min(vn, 0.0))
            if fn < 0.0:
                fn = 0.0
            t0 = w0 - vn * n0
            t1 = w1 - vn * n1
            t2 = w2 - vn * n2
            vt = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            ft = 0.0
            if vt > 0.0:
                ft = min(friction[o] * fn, mass[i] * vt / dt) / vt
            out_force[i, 0] += fn * n0 - ft * t0
            out_force[i, 1] += fn * n1 - ft * t1
            out_force[i, 2] += fn * n2 - ft * t2


# --- node–node contact between parts that are not connected -------------------------------
HASH_X, HASH_Y, HASH_Z = 73856093, 19349663, 83492791
"""Large primes of the spatial hash (Teschner et al. 2003)."""


@njit(inline="always")
def _bucket(ix, iy, iz, table_size):
    """Bucket of cell (ix, iy, iz) in a table of ``table_size`` buckets, a power of two (a
    mask, not an integer division: the search computes 27 buckets per node)."""
    return ((ix * HASH_X) ^ (iy * HASH_Y) ^ (iz * HASH_Z)) & (table_size - 1)


def hash_table_size(points: int) -> int:
    """Buckets of the spatial hash of ``points`` points: the power of two ≥ 2 × points."""
    return 1 << max(1, int(2 * points - 1).bit_length())


PLANES = 3
"""Surface planes kept per contact node: a face, an edge (2) or a corner (3)."""
PLANE_COSINE = 0.8
"""Two surfel planes are the same face of a node when their normals are closer than this
cosine (≈ 37°)."""


@njit
def add_crack_planes(X, nodes, closest, distance, spacing, out_normal, out_depth):
    """Add to the planes of each node i = nodes[s] the tangent plane of the closest point
    q = closest[s] on the crack triangles near it, at ``distance[s]`` (inf: none; normal
    (q − X_i)/|q − X_i|, depth |q − X_i|): the
    fracture face of its part even where no fracture surfel was sampled (a prescribed cut).
    A plane of the same direction as a kept one (cosine > PLANE_COSINE) replaces it if
    shallower; otherwise it takes a free slot or the deepest one's. The crack plane always
    gets a slot: it is the surface between this part and the fragment just cut from it, and
    without it a node next to a crack reads as reaching a whole spacing into its former
    neighbour (a freshly cut one-node fragment was shot off at ~100 m/s that way)."""
    for s in range(nodes.shape[0]):
        i = nodes[s]
        best = distance[s]
        q0, q1, q2 = closest[s, 0], closest[s, 1], closest[s, 2]
        if best == np.inf or best == 0.0 or best >= spacing[i]:
            continue
        n0, n1, n2 = (q0 - X[i, 0]) / best, (q1 - X[i, 1]) / best, (q2 - X[i, 2]) / best
        slot = -1
        deepest = 0
        for p in range(PLANES):
            if out_depth[i, p] == np.inf:
                if slot < 0:
                    slot = p
                break
            cosine = (out_normal[i, p, 0] * n0 + out_normal[i, p, 1] * n1
                      + out_normal[i, p, 2] * n2)
            if cosine > PLANE_COSINE:
                slot = p if best < out_depth[i, p] else -2
                break
            if out_depth[i, p] > out_depth[i, deepest]:
                deepest = p
        if slot == -2:
            continue
        if slot < 0:
            slot = deepest
        out_depth[i, slot] = best
        out_normal[i, slot, 0], out_normal[i, slot, 1], out_normal[i, slot, 2] = n0, n1, n2


@njit_parallel
def contact_points(candidates, X, u, G, rest_normal, rest_depth, out_position, out_normal,
                   out_depth):
    """World positions x = X + u, unit outward normals and depths of the candidate nodes'
    planes (out_* indexed by candidate).

    A rest normal n maps like a surface normal, to cof(F) n = det F · F⁻ᵀ n with F = I + G
    (G = ∂u/∂X, (n, 3, 3)); candidates (m,) int64 index the nodes.
    """
    for a in prange(candidates.shape[0]):
        i = candidates[a]
        for c in range(3):
            out_position[a, c] = X[i, c] + u[i, c]
        c00, c01, c02, c10, c11, c12, c20, c21, c22 = cofactor(
            1.0 + G[i, 0, 0], G[i, 0, 1], G[i, 0, 2], G[i, 1, 0], 1.0 + G[i, 1, 1], G[i, 1, 2],
            G[i, 2, 0], G[i, 2, 1], 1.0 + G[i, 2, 2])
        for p in range(PLANES):
            out_depth[a, p] = rest_depth[i, p]
            n0, n1, n2 = rest_normal[i, p, 0], rest_normal[i, p, 1], rest_normal[i, p, 2]
            m0 = c00 * n0 + c01 * n1 + c02 * n2
            m1 = c10 * n0 + c11 * n1 + c12 * n2
            m2 = c20 * n0 + c21 * n1 + c22 * n2
            length = np.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
            if length > 0.0:
                m0, m1, m2 = m0 / length, m1 / length, m2 / length
            out_normal[a, p, 0], out_normal[a, p, 1], out_normal[a, p, 2] = m0, m1, m2


@njit
def near_other_parts(position, part, part_count, reach, out_active):
    """Broad phase by bounding boxes: out_active[a] is True where candidate a lies within
    ``reach`` of the box of another part's candidates (part (m,) int32 labels < part_count).
    Returns the number of active candidates."""
    m = position.shape[0]
    lo = np.full((part_count, 3), np.inf)
    hi = np.full((part_count, 3), -np.inf)
    for a in range(m):
        p = part[a]
        for c in range(3):
            lo[p, c] = min(lo[p, c], position[a, c])
            hi[p, c] = max(hi[p, c], position[a, c])
    count = 0
    for a in range(m):
        out_active[a] = False
        for p in range(part_count):
            if p == part[a] or lo[p, 0] > hi[p, 0]:
                continue
            inside = True
            for c in range(3):
                if position[a, c] < lo[p, c] - reach or position[a, c] > hi[p, c] + reach:
                    inside = False
                    break
            if inside:
                out_active[a] = True
                count += 1
                break
    return count


@njit
def build_hash(position, active, cell, table_size, out_cells, out_offsets, out_entries):
    """Spatial hash (Teschner et al. 2003) of the points ``active`` (k,) int64 of
    ``position``: their integer cells out_cells (m, 3) int64 (rows ``active`` written) and
    the points of each bucket as CSR (out_offsets (T+1,), out_entries (≥ k,)); the table
    size T is a power of two (:func:`hash_table_size`)."""
    out_offsets[:] = 0
    k = active.shape[0]
    bucket = np.empty(k, np.int64)
    for q in range(k):
        a = active[q]
        for c in range(3):
            out_cells[a, c] = np.int64(np.floor(position[a, c] / cell))
        bucket[q] = _bucket(out_cells[a, 0], out_cells[a, 1], out_cells[a, 2], table_size)
        out_offsets[bucket[q] + 1] += 1
    for b in range(table_size):
        out_offsets[b + 1] += out_offsets[b]
    fill = out_offsets[:-1].copy()
    for q in range(k):
        out_entries[fill[bucket[q]]] = active[q]
        fill[bucket[q]] += 1


REACH_FLOOR = 0.05
"""A plane's depth counts as at least this fraction of the reach cap (a spacing) in
:func:`_reach`, so that the reach is continuous in the direction: a plane at depth 0 (a node
on its face, a crack through it) would otherwise switch the reach from 0 to the cap as the
direction turns past the plane's tangent."""


@njit(inline="always")
def _reach(normal, depth, a, d0, d1, d2, cap):
    """How far candidate a's part reaches from it along the unit direction d: the distance
    max(r_p, REACH_FLOOR cap) / (n_p·d) to the nearest of its planes facing d (n_p·d > 0), at
    most ``cap``. It is continuous in d and in the planes: a plane turning away from d takes
    the reach smoothly to the cap (an earlier cut-off at n_p·d = 0.2 jumped it from
    r_p / 0.2 to the cap: in the wall shot a wall node on a crack read the ball as 0 and
    then 3 cm deep on alternate steps, and the penalty spring fired it off at 30 m/s)."""
    reach = cap
    floor = REACH_FLOOR * cap
    for p in range(PLANES):
        if depth[a, p] == np.inf:
            break
        facing = normal[a, p, 0] * d0 + normal[a, p, 1] * d1 + normal[a, p, 2] * d2
        if facing > REACH_FLOOR:  # else max(r_p, floor) / facing ≥ cap
            reach = min(reach, max(depth[a, p], floor) / facing)
    return reach


APPROACH_SLACK = 2.0
"""The effective gap of a contact may drop by at most this many max(−w·n, 0) Δt per step
(w the relative velocity of the pair, n its axis): twice what the approach of the two nodes
does, so that the leap-frog's half-step velocities never hold back a real approach."""


@njit_parallel
def pair_contacts(active, candidates, position, normal, depth, label, rest_position,
                  self_distance, velocity, mass, spacing, reach, cells, offsets, entries,
                  table_size, stiffness, damping, friction, dt, tolerance, origin, last_gap,
                  out_partner, out_force, out_energy):
    """The penalty force of each active candidate node i on itself from the nearest
    candidate j of another part (−force on j); out_partner = −1 where there is no contact.

    Node i against the surface of the other part near j (Keiser et al. 2004 use its signed
    distance). Each node's planes (normal n_p, depth r_p) bound its part locally; along a
    unit axis e (from j's part to i's), j's part reaches r_j(e) = min r_p / (n_p·e) over its
    planes facing e, i's part r_i(−e) towards it, and the gap along e is
    (x_i − x_j)·e − r_i(−e) − r_j(e). The gap g is the largest over the axes of both nodes'
    planes (separating axes: the two local convex regions overlap only if no axis separates
    them), n its axis; g = 0 where the surfaces touch, exactly for flat faces, edges and
    corners whatever the sampling jitter. For g < 0 the force is
    μ (k (−g) − c min(w·n, 0)) n on the reduced mass μ = m_i m_j / (m_i + m_j), w = v_i − v_j,
    with Coulomb friction against the tangential part of w (capped so it can at most halve
    it in a step). Another part: another label, or, when self_distance > 0, the same label
    and rest positions farther apart than self_distance [m].

    tolerance : (n,) float64 per node, the penetration [m] (≤ 0) its part was born with: a
    piece a crack has just cut off can lie inside its neighbour's planes (their local
    surface model need not bound a fresh fracture face exactly), and a penalty spring on
    that depth would fire it off with energy it never had. The force acts on g − tolerance;
    NaN means "measure it now" (tolerance = min(g, 0), 0 without a partner), and it only
    ratchets towards 0 (tolerance = min(0, max(tolerance, g))), so once the pieces part,
    they collide as any others. Bodies start with 0. The birth tolerance is measured only
    against a partner from the same former part (``origin`` (n,) int32, the part label
    before the split; −1: a node without one, e.g. just added): the wall a chip broke off
    is a new part too, but the ball pressing into it was there before, and forgiving it that
    penetration let the ball sink in by centimetres.

    The penalty spring may only be loaded by the nodes' motion: ``last_gap`` (n,) holds the
    effective gap g − tolerance of each node's last contact search (written here; NaN: the
    node was not searched, its first reading is measured from 0; −inf: no bound, the bodies
    as placed at the first step).
    The gap is a maximum over axes, so the motion changes it at the rate w·n of the axis n
    it is measured along; where the effective gap has dropped by more than
    APPROACH_SLACK max(−w·n, 0) Δt since, the surface model moved without the nodes (a
    partner switch, planes rebuilt at a crack, normals turned by the strain of a node with
    few visible neighbours) and the excess goes into the tolerance: a penalty force on such
    a drop does work no motion paid for (energy created). Bounding by the approach speed
    and not by |w| matters: in the wall shot a pair separating at 10 m/s along its axis
    still read a gap falling by 0.3–3 mm a step (a loose node's normals turning as the
    force drove it), and the penalty pumped 17 J into it in eight steps. out_energy (m,)
    gets the spring's energy ½ μ k (g − tolerance)² of each contact pair [J], 0 elsewhere.

    active : (k,) int64 rows of the candidate arrays to treat (and the hash holds);
    position, normal, depth, label : per candidate (m, 3), (m, PLANES, 3), (m, PLANES), (m,);
    rest_position, velocity, mass, spacing : per node; cells, offsets, entries :
    :func:`build_hash` with cell ≥ reach (the 27 cells around a point hold every point
    within reach of it).
    """
    self_d2 = self_distance * self_distance
    for q in prange(active.shape[0]):
        a = active[q]
        i = candidates[a]
        out_partner[a] = -1
        out_energy[a] = 0.0
        best_d2 = reach * reach
        best = -1
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    bkt = _bucket(cells[a, 0] + dx, cells[a, 1] + dy, cells[a, 2] + dz,
                                  table_size)
                    for e in range(offsets[bkt], offsets[bkt + 1]):
                        b = entries[e]
                        if b == a:
                            continue
                        if label[b] == label[a]:
                            if self_d2 <= 0.0:
                                continue
                            j = candidates[b]
                            r2 = 0.0
                            for c in range(3):
                                r2 += (rest_position[i, c] - rest_position[j, c]) ** 2
                            if r2 <= self_d2:
                                continue
                        d2 = 0.0
                        for c in range(3):
                            d2 += (position[a, c] - position[b, c]) ** 2
                        if d2 < best_d2:
                            best_d2 = d2
                            best = b
        if best < 0:
            if np.isnan(tolerance[i]):
                tolerance[i] = 0.0
            last_gap[i] = np.nan
            continue
        b = best
        j = candidates[b]
        # separating axes: the planes' normals of both (j's as they are, i's reversed)
        gap = -np.inf
        n0 = n1 = n2 = 0.0
        for side in range(2):
            for p in range(PLANES):
                own = b if side == 0 else a
                if depth[own, p] == np.inf:
                    break
                sign = 1.0 if side == 0 else -1.0
                e0 = sign * normal[own, p, 0]
                e1 = sign * normal[own, p, 1]
                e2 = sign * normal[own, p, 2]
                g = ((position[a, 0] - position[b, 0]) * e0
                     + (position[a, 1] - position[b, 1]) * e1
                     + (position[a, 2] - position[b, 2]) * e2
                     - _reach(normal, depth, a, -e0, -e1, -e2, spacing[i])
                     - _reach(normal, depth, b, e0, e1, e2, spacing[j]))
                if g > gap:
                    gap = g
                    n0, n1, n2 = e0, e1, e2
        if np.isnan(tolerance[i]):
            sibling = origin[i] < 0 or origin[j] < 0 or origin[i] == origin[j]
            tolerance[i] = min(gap, 0.0) if sibling else 0.0
        else:
            tolerance[i] = min(0.0, max(tolerance[i], gap))
        w0 = velocity[i, 0] - velocity[j, 0]
        w1 = velocity[i, 1] - velocity[j, 1]
        w2 = velocity[i, 2] - velocity[j, 2]
        wn = w0 * n0 + w1 * n1 + w2 * n2
        # a node not searched at the last step (NaN) cannot have moved from beyond the
        # search reach into its partner in one step: a negative first reading is a change
        # of the model (a fresh surface, a new candidate) and is measured from 0
        previous = 0.0 if np.isnan(last_gap[i]) else last_gap[i]
        lowest = previous - APPROACH_SLACK * dt * max(-wn, 0.0)
        if gap - tolerance[i] < lowest:  # (never for a last gap of −inf: the first step)
            tolerance[i] = gap - lowest
        gap -= tolerance[i]
        last_gap[i] = gap
        if gap >= 0.0:
            continue
        mu = mass[i] * mass[j] / (mass[i] + mass[j])
        out_energy[a] = 0.5 * mu * stiffness * gap * gap
        fn = mu * (-stiffness * gap - damping * min(wn, 0.0))
        if fn <= 0.0:
            continue
        t0, t1, t2 = w0 - wn * n0, w1 - wn * n1, w2 - wn * n2
        wt = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        ft = 0.0
        if wt > 0.0:
            ft = min(friction * fn, 0.5 * mu * wt / dt) / wt
        out_partner[a] = j
        out_force[a, 0] = fn * n0 - ft * t0
        out_force[a, 1] = fn * n1 - ft * t1
        out_force[a, 2] = fn * n2 - ft * t2


@njit
def scatter_pairs(active, candidates, partner, force, out_force):
    """out_force[i] += f, out_force[j] −= f for every contact pair (serial: no write races;
    equal and opposite, so the contact forces sum to zero). Returns the number of pairs."""
    pairs = 0
    for q in range(active.shape[0]):
        a = active[q]
        j = partner[a]
        if j < 0:
            continue
        i = candidates[a]
        pairs += 1
        for c in range(3):
            out_force[i, c] += force[a, c]
            out_force[j, c] -= force[a, c]
    return pairs


# --- rigid fragments ---------------------------------------------------------------------
@njit
def _rigid_frame(members, X, u, v, mass, r, out):
    """Mass, centre of mass c (3), linear momentum P (3) and angular momentum L about c (3)
    of the nodes ``members``, into out[0], out[1:4], out[4:7], out[7:10]; r (k, 3) gets
    x − c."""
    M = 0.0
    c = np.zeros(3)
    for q in range(members.shape[0]):
        i = members[q]
        M += mass[i]
        for a in range(3):
            c[a] += mass[i] * (X[i, a] + u[i, a])
    for a in range(3):
        c[a] /= M
    P = np.zeros(3)
    L = np.zeros(3)
    for q in range(members.shape[0]):
        i = members[q]
        for a in range(3):
            r[q, a] = X[i, a] + u[i, a] - c[a]
            P[a] += mass[i] * v[i, a]
        L[0] += mass[i] * (r[q, 1] * v[i, 2] - r[q, 2] * v[i, 1])
        L[1] += mass[i] * (r[q, 2] * v[i, 0] - r[q, 0] * v[i, 2])
        L[2] += mass[i] * (r[q, 0] * v[i, 1] - r[q, 1] * v[i, 0])
    out[0] = M
    out[1:4] = c
    out[4:7] = P
    out[7:10] = L


@njit
def _angular_velocity(members, mass, r, L):
    """ω = I⁺ L with I = Σ m (|r|² 1 − r rᵀ) (pseudo-inverse: a fragment of one node or of
    collinear nodes has no inertia about some axes, and no rotation about them)."""
    inertia = np.zeros((3, 3))
    for q in range(members.shape[0]):
        m = mass[members[q]]
        rr = r[q, 0] ** 2 + r[q, 1] ** 2 + r[q, 2] ** 2
        for a in range(3):
            inertia[a, a] += m * rr
            for b in range(3):
                inertia[a, b] -= m * r[q, a] * r[q, b]
    values, vectors = np.linalg.eigh(inertia)
    top = max(values[2], 0.0)
    omega = np.zeros(3)
    mass_sum = 0.0
    for q in range(members.shape[0]):
        mass_sum += mass[members[q]]
    if top <= 1e-16 * mass_sum:  # one node (radius of gyration ~ round-off): no rotation
        return omega
    for k in range(3):
        if values[k] > 1e-10 * top:
            proj = vectors[0, k] * L[0] + vectors[1, k] * L[1] + vectors[2, k] * L[2]
            for a in range(3):
                omega[a] += vectors[a, k] * proj / values[k]
    return omega


@njit
def _rotate(r, theta, out):
    """out = R(θ) r for every row (Rodrigues: rotation by |θ| about θ/|θ|)."""
    angle = np.sqrt(theta[0] ** 2 + theta[1] ** 2 + theta[2] ** 2)
    if angle == 0.0:
        out[:] = r
        return
    k = theta / angle
    s, cs = np.sin(angle), np.cos(angle)
    for q in range(r.shape[0]):
        kr = k[0] * r[q, 0] + k[1] * r[q, 1] + k[2] * r[q, 2]
        x0 = k[1] * r[q, 2] - k[2] * r[q, 1]
        x1 = k[2] * r[q, 0] - k[0] * r[q, 2]
        x2 = k[0] * r[q, 1] - k[1] * r[q, 0]
        out[q, 0] = r[q, 0] * cs + x0 * s + k[0] * kr * (1.0 - cs)
        out[q, 1] = r[q, 1] * cs + x1 * s + k[1] * kr * (1.0 - cs)
        out[q, 2] = r[q, 2] * cs + x2 * s + k[2] * kr * (1.0 - cs)


@njit
def _load(members, mass, r, force, gravity, M, out):
    """Total force F = Σ f + M g (out[0:3]) and torque τ = Σ r × f about the centre
    (out[3:6]) of the nodes' forces ``force`` (gravity has no torque about the centre)."""
    for a in range(3):
        out[a] = M * gravity[a]
        out[3 + a] = 0.0
    for q in range(members.shape[0]):
        i = members[q]
        for a in range(3):
            out[a] += force[i, a]
        out[3] += r[q, 1] * force[i, 2] - r[q, 2] * force[i, 1]
        out[4] += r[q, 2] * force[i, 0] - r[q, 0] * force[i, 2]
        out[5] += r[q, 0] * force[i, 1] - r[q, 1] * force[i, 0]


@njit
def _set_velocities(members, v, r, P, M, omega):
    for q in range(members.shape[0]):
        i = members[q]
        v[i, 0] = P[0] / M + omega[1] * r[q, 2] - omega[2] * r[q, 1]
        v[i, 1] = P[1] / M + omega[2] * r[q, 0] - omega[0] * r[q, 2]
        v[i, 2] = P[2] / M + omega[0] * r[q, 1] - omega[1] * r[q, 0]


@njit
def _kicked_momenta(group, X, u, v, mass, force, gravity, half_dt, r, frame, load):
    """A rigid fragment's mass M, linear and angular momentum P, L from its nodes (r, frame
    filled as by ``_rigid_frame``), after a half kick P += ½Δt F, L += ½Δt τ."""
    _rigid_frame(group, X, u, v, mass, r, frame)
    M = frame[0]
    P = frame[4:7].copy()
    L = frame[7:10].copy()
    _load(group, mass, r, force, gravity, M, load)
    for a in range(3):
        P[a] += half_dt * load[a]
        L[a] += half_dt * load[3 + a]
    return M, P, L


@njit_parallel
def rigid_kick_drift(offsets, members, X, u, v, mass, force, gravity, half_dt, dt):
    """First half of a rigid leap-frog step for every rigid fragment (CSR ``offsets``,
    ``members``): momenta from the nodes' velocities, P += ½Δt F, L += ½Δt τ (forces [N] at
    the nodes, gravity), the centre drifts by Δt P/M and the nodes turn about it by the
    rotation of angular velocity I⁻¹L (implicit midpoint: I at the half-turned shape), so
    they move rigidly; u and v of the nodes are written (v = the rigid velocity field)."""
    for f in prange(offsets.shape[0] - 1):
        group = members[offsets[f]:offsets[f + 1]]
        k = group.shape[0]
        r = np.empty((k, 3))
        turned = np.empty((k, 3))
        frame = np.empty(10)
        load = np.empty(6)
        M, P, L = _kicked_momenta(group, X, u, v, mass, force, gravity, half_dt, r, frame,
                                  load)
        omega = _angular_velocity(group, mass, r, L)
        _rotate(r, 0.5 * dt * omega, turned)
        omega = _angular_velocity(group, mass, turned, L)
        _rotate(r, dt * omega, turned)
        omega = _angular_velocity(group, mass, turned, L)
        for q in range(k):
            i = group[q]
            for a in range(3):
                u[i, a] = frame[1 + a] + dt * P[a] / M + turned[q, a] - X[i, a]
        _set_velocities(group, v, turned, P, M, omega)


@njit_parallel
def rigid_kick(offsets, members, X, u, v, mass, force, gravity, half_dt):
    """Second half of a rigid leap-frog step: P += ½Δt F, L += ½Δt τ from the nodes'
    forces at the new positions; v of the nodes set to the rigid velocity field."""
    for f in prange(offsets.shape[0] - 1):
        group = members[offsets[f]:offsets[f + 1]]
        r = np.empty((group.shape[0], 3))
        frame = np.empty(10)
        load = np.empty(6)
        M, P, L = _kicked_momenta(group, X, u, v, mass, force, gravity, half_dt, r, frame,
                                  load)
        _set_velocities(group, v, r, P, M, _angular_velocity(group, mass, r, L))



@njit
def _root(parent, i):
    while parent[i] != i:  # path halving
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit
def live_components(offsets, indices, weight, out_labels):
    """Connected components of the graph of pairs (i, indices[q]), q in
    offsets[i]:offsets[i+1], with weight[q] > 0, edges taken both ways: union–find,
    then out_labels (n,) numbered in order of each component's lowest node (as
    ``scipy.sparse.csgraph.connected_components`` numbers them); nodes past the CSR's rows
    are alone. Returns the count."""
    n = out_labels.shape[0]
    parent = np.arange(n)
    for i in range(offsets.shape[0] - 1):
        for q in range(offsets[i], offsets[i + 1]):
            if weight[q] > 0.0:
                a, b = _root(parent, i), _root(parent, indices[q])
                if a != b:  # the lower root wins, so a root is its component's lowest node
                    if a < b:
                        parent[b] = a
                    else:
                        parent[a] = b
    count = 0
    for i in range(n):
        r = _root(parent, i)
        if r == i:
            out_labels[i] = count
            count += 1
        else:
            out_labels[i] = out_labels[r]
    return count
