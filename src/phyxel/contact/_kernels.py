"""numba kernel for penalty contact with static obstacles (plane, sphere, box).

Each obstacle is a row of ``geometry`` (m, 7): plane = point(3), unit normal(3), 0;
sphere = center(3), 0, 0, 0, radius; box = center(3), half size(3), 0. ``kind`` 0/1/2.
A node of contact radius r penetrates when φ = sdf(x) − r < 0. The normal force is
k m (−φ) n − c m (v·n) n (spring and damper); friction is Coulomb, regularised so it can
at most stop the tangential motion within one step.
"""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange

PLANE, SPHERE, BOX = 0, 1, 2


@njit
def _obstacle_sdf(kind, geo, x0, x1, x2, out_n):
    """Signed distance of point x to the obstacle (positive outside) and its normal."""
    if kind == PLANE:
        out_n[0] = geo[3]
        out_n[1] = geo[4]
        out_n[2] = geo[5]
        return (x0 - geo[0]) * geo[3] + (x1 - geo[1]) * geo[4] + (x2 - geo[2]) * geo[5]
    if kind == SPHERE:
        r0 = x0 - geo[0]
        r1 = x1 - geo[1]
        r2 = x2 - geo[2]
        dist = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if dist > 0.0:
            out_n[0] = r0 / dist
            out_n[1] = r1 / dist
            out_n[2] = r2 / dist
        else:
            out_n[0] = 0.0
            out_n[1] = 1.0
            out_n[2] = 0.0
        return dist - geo[6]
    # box: exact signed distance of an axis-aligned box
    q = np.empty(3)
    q[0] = abs(x0 - geo[0]) - geo[3]
    q[1] = abs(x1 - geo[1]) - geo[4]
    q[2] = abs(x2 - geo[2]) - geo[5]
    s = np.empty(3)
    s[0] = 1.0 if x0 >= geo[0] else -1.0
    s[1] = 1.0 if x1 >= geo[1] else -1.0
    s[2] = 1.0 if x2 >= geo[2] else -1.0
    outside = 0.0
    for a in range(3):
        if q[a] > 0.0:
            outside += q[a] * q[a]
    if outside > 0.0:
        dist = np.sqrt(outside)
        for a in range(3):
            out_n[a] = s[a] * max(q[a], 0.0) / dist
        return dist
    best = 0
    for a in range(1, 3):
        if q[a] > q[best]:
            best = a
    for a in range(3):
        out_n[a] = 0.0
    out_n[best] = s[best]
    return q[best]


@njit_parallel
def obstacle_forces(X, u, v, mass, contact_radius, constraint, kind, geometry, friction,
                    stiffness, damping, dt, out_force):
    """Add penalty contact forces [N] at the positions x = X + u to ``out_force``.

    stiffness : k [1/s²] and damping : c [1/s], both per unit mass.
    """
    n = X.shape[0]
    for i in prange(n):
        if constraint[i] >= 0:
            continue
        normal = np.empty(3)
        x0 = X[i, 0] + u[i, 0]
        x1 = X[i, 1] + u[i, 1]
        x2 = X[i, 2] + u[i, 2]
        for o in range(kind.shape[0]):
            phi = _obstacle_sdf(kind[o], geometry[o], x0, x1, x2, normal)
            phi -= contact_radius[i]
            if phi >= 0.0:
                continue
            vn = v[i, 0] * normal[0] + v[i, 1] * normal[1] + v[i, 2] * normal[2]
            fn = mass[i] * (-stiffness * phi - damping * min(vn, 0.0))
            if fn < 0.0:
                fn = 0.0
            t0 = v[i, 0] - vn * normal[0]
            t1 = v[i, 1] - vn * normal[1]
            t2 = v[i, 2] - vn * normal[2]
            vt = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            ft = 0.0
            if vt > 0.0:
                ft = min(friction[o] * fn, mass[i] * vt / dt) / vt
            for a in range(3):
                out_force[i, a] += fn * normal[a]
            out_force[i, 0] -= ft * t0
            out_force[i, 1] -= ft * t1
            out_force[i, 2] -= ft * t2
