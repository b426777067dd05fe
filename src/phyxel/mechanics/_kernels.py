"""numba kernels for strain, stress and internal forces of MLS point collocation.

Conventions (DESIGN.md): G_i = Σ_j (u_j − u_i) d_ijᵀ, F = I + G, Green strain
E = ½(FᵀF − I), elastic strain E_e = E − E_p, St. Venant–Kirchhoff stress
S = λ tr(E_e) I + 2μ E_e, node energy W_i = V_i (½ S:E_e + ½ k_v (det F − 1)²) plus the
zero-energy-mode stabilisation ½ c_i Σ_j w̃_ij |r_ij|² with the non-affine residual
r_ij = u_j − u_i − G_i X_ij (Ganzenmüller 2015). Forces are the exact negative gradient:
with P_i = F_i S_i + k_v (det F_i − 1) cof F_i the pair term
∂W_i/∂u_j = V_i P_i d_ij + c_i w̃_ij r_ij and ∂W_i/∂u_i = −Σ_j ∂W_i/∂u_j (the residual is
orthogonal to the linear basis, so the stabilisation's dependence on G_i drops out).
With Kelvin–Voigt damping (time τ) the residual's rate ṙ_ij = v_j − v_i − L_i X_ij is damped
too, along the current pair direction e_ij (central, so free of torque): pair term
c_i τ w̃_ij (ṙ_ij·e_ij) e_ij / |e_ij|² (zero for any affine motion, so for rigid motion).

Voigt order for symmetric tensors: xx, yy, zz, yz, xz, xy (tensor components, no factor 2).
Material parameter columns: see ``MATERIAL_COLUMNS``.
"""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange
from phyxel.geometry.linalg3 import cofactor, nearest_rotation, symmetric_eigen
from phyxel.mls._kernels import nodal_gradient

# columns of the (m, 8) material parameter table
LAMBDA, MU, VOLUME_STIFFNESS, DAMPING, YIELD, CREEP, PLASTIC_MAX, YOUNG = range(8)
MATERIAL_COLUMNS = ("lambda", "mu", "volume_stiffness", "damping", "plastic_yield",
                    "plastic_creep", "plastic_max", "young")


@njit
def sym_norm(e0, e1, e2, e3, e4, e5):
    """Frobenius norm of a symmetric tensor in Voigt order (off-diagonals counted twice)."""
    return np.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + 2.0 * (e3 * e3 + e4 * e4 + e5 * e5))


@njit_parallel(fastmath={"contract", "arcp", "nsz"})
def internal_forces(offsets, indices, d, w, A, u, v, volume, stab_coef, material, params,
                    dt, update_plastic, plastic_strain, out_G, out_stress, out_energy,
                    out_pair, out_self):
    """Strain, plastic flow, stress, node energies and the pair force terms, one node per
    iteration (race free: every write is to row i or to pairs of row i).

    d : (nnz, 3) shape derivatives; w : (nnz,) the MLS weights w̃_ij of A and d (the
    transparency weights ω'_ij, volume-weighted: ``Neighborhood.mls_weight``);
    A : (n, 3, 3) moment matrices Σ_j w̃_ij X_ij X_ijᵀ [m²];
    u, v : (n, 3) displacements [m], velocities [m/s];
    volume : (n,) V_i [m³]; stab_coef : (n,) c_i [N/m]; material : (n,) int32;
    params : (m, 8) material table; dt : time step [s] for plastic flow;
    update_plastic : bool, advance E_p (only in a real step);
    plastic_strain : (n, 6) E_p, updated in place when ``update_plastic``;
    out_G : (n, 3, 3) displacement gradients; out_stress : (n, 6) elastic 2nd Piola–Kirchhoff
    stress S [Pa]; out_energy : (n,) W_i [J]; out_pair : (nnz, 3) ∂W_i/∂u_j [N];
    out_self : (n, 3) Σ_j ∂W_i/∂u_j [N].
    """
    n = offsets.shape[0] - 1
    for i in prange(n):
        m = material[i]
        lam = params[m, LAMBDA]
        mu = params[m, MU]
        kv = params[m, VOLUME_STIFFNESS]
        tau = params[m, DAMPING]
        start = offsets[i]
        stop = offsets[i + 1]

        # displacement gradient (and velocity gradient for damping)
        g00, g01, g02, g10, g11, g12, g20, g21, g22, wsq = nodal_gradient(
            i, start, stop, indices, d, w, u)
        h00 = h01 = h02 = h10 = h11 = h12 = h20 = h21 = h22 = 0.0
        if tau > 0.0:
            h00, h01, h02, h10, h11, h12, h20, h21, h22, _ = nodal_gradient(
                i, start, stop, indices, d, w, v)
        out_G[i, 0, 0] = g00
        out_G[i, 0, 1] = g01
        out_G[i, 0, 2] = g02
        out_G[i, 1, 0] = g10
        out_G[i, 1, 1] = g11
        out_G[i, 1, 2] = g12
        out_G[i, 2, 0] = g20
        out_G[i, 2, 1] = g21
        out_G[i, 2, 2] = g22
        f00 = 1.0 + g00
        f01 = g01
        f02 = g02
        f10 = g10
        f11 = 1.0 + g11
        f12 = g12
        f20 = g20
        f21 = g21
        f22 = 1.0 + g22

        # Green strain E = ½(FᵀF − I)
        e0 = 0.5 * (f00 * f00 + f10 * f10 + f20 * f20 - 1.0)
        e1 = 0.5 * (f01 * f01 + f11 * f11 + f21 * f21 - 1.0)
        e2 = 0.5 * (f02 * f02 + f12 * f12 + f22 * f22 - 1.0)
        e3 = 0.5 * (f01 * f02 + f11 * f12 + f21 * f22)
        e4 = 0.5 * (f00 * f02 + f10 * f12 + f20 * f22)
        e5 = 0.5 * (f00 * f01 + f10 * f11 + f20 * f21)

        # plastic flow (O'Brien et al. 2002; Müller et al. 2004, §4.2)
        p0 = plastic_strain[i, 0]
        p1 = plastic_strain[i, 1]
        p2 = plastic_strain[i, 2]
        p3 = plastic_strain[i, 3]
        p4 = plastic_strain[i, 4]
        p5 = plastic_strain[i, 5]
        if update_plastic and params[m, YIELD] > 0.0 and params[m, CREEP] > 0.0:
            if sym_norm(e0 - p0, e1 - p1, e2 - p2, e3 - p3, e4 - p4, e5 - p5) > params[m, YIELD]:
                rate = dt * params[m, CREEP]
                if rate > 1.0:
                    rate = 1.0
                p0 += rate * (e0 - p0)
                p1 += rate * (e1 - p1)
                p2 += rate * (e2 - p2)
                p3 += rate * (e3 - p3)
                p4 += rate * (e4 - p4)
                p5 += rate * (e5 - p5)
            pn = sym_norm(p0, p1, p2, p3, p4, p5)
            pmax = params[m, PLASTIC_MAX]
            if pmax > 0.0 and pn > pmax:
                s = pmax / pn
                p0 *= s
                p1 *= s
                p2 *= s
                p3 *= s
                p4 *= s
                p5 *= s
            plastic_strain[i, 0] = p0
            plastic_strain[i, 1] = p1
            plastic_strain[i, 2] = p2
            plastic_strain[i, 3] = p3
            plastic_strain[i, 4] = p4
            plastic_strain[i, 5] = p5
        e0 -= p0
        e1 -= p1
        e2 -= p2
        e3 -= p3
        e4 -= p4
        e5 -= p5

        # St. Venant–Kirchhoff stress
        tr = e0 + e1 + e2
        s0 = lam * tr + 2.0 * mu * e0
        s1 = lam * tr + 2.0 * mu * e1
        s2 = lam * tr + 2.0 * mu * e2
        s3 = 2.0 * mu * e3
        s4 = 2.0 * mu * e4
        s5 = 2.0 * mu * e5
        out_stress[i, 0] = s0
        out_stress[i, 1] = s1
        out_stress[i, 2] = s2
        out_stress[i, 3] = s3
        out_stress[i, 4] = s4
        out_stress[i, 5] = s5

        # cofactor and determinant
        c00, c01, c02, c10, c11, c12, c20, c21, c22 = cofactor(f00, f01, f02, f10, f11, f12,
                                                              f20, f21, f22)
        det = f00 * c00 + f01 * c01 + f02 * c02
        vi = volume[i]
        energy = vi * (0.5 * (s0 * e0 + s1 * e1 + s2 * e2 + 2.0 * (s3 * e3 + s4 * e4 + s5 * e5))
                       + 0.5 * kv * (det - 1.0) ** 2)

        # Kelvin–Voigt damping from the strain rate Ė = ½(ḞᵀF + FᵀḞ): zero for rigid motion
        if tau > 0.0:
            r0 = h00 * f00 + h10 * f10 + h20 * f20
            r1 = h01 * f01 + h11 * f11 + h21 * f21
            r2 = h02 * f02 + h12 * f12 + h22 * f22
            r3 = 0.5 * (h01 * f02 + h11 * f12 + h21 * f22 + f01 * h02 + f11 * h12 + f21 * h22)
            r4 = 0.5 * (h00 * f02 + h10 * f12 + h20 * f22 + f00 * h02 + f10 * h12 + f20 * h22)
            r5 = 0.5 * (h00 * f01 + h10 * f11 + h20 * f21 + f00 * h01 + f10 * h11 + f20 * h21)
            trd = r0 + r1 + r2
            s0 += tau * (lam * trd + 2.0 * mu * r0)
            s1 += tau * (lam * trd + 2.0 * mu * r1)
            s2 += tau * (lam * trd + 2.0 * mu * r2)
            s3 += tau * 2.0 * mu * r3
            s4 += tau * 2.0 * mu * r4
            s5 += tau * 2.0 * mu * r5

        # first Piola–Kirchhoff stress P = F S + k_v (det F − 1) cof F, times V_i
        q = kv * (det - 1.0)
        P00 = vi * (f00 * s0 + f01 * s5 + f02 * s4 + q * c00)
        P01 = vi * (f00 * s5 + f01 * s1 + f02 * s3 + q * c01)
        P02 = vi * (f00 * s4 + f01 * s3 + f02 * s2 + q * c02)
        P10 = vi * (f10 * s0 + f11 * s5 + f12 * s4 + q * c10)
        P11 = vi * (f10 * s5 + f11 * s1 + f12 * s3 + q * c11)
        P12 = vi * (f10 * s4 + f11 * s3 + f12 * s2 + q * c12)
        P20 = vi * (f20 * s0 + f21 * s5 + f22 * s4 + q * c20)
        P21 = vi * (f20 * s5 + f21 * s1 + f22 * s3 + q * c21)
        P22 = vi * (f20 * s4 + f21 * s3 + f22 * s2 + q * c22)

        # stabilisation: with X_ij = A_i d_ij / w̃_ij (d_ij = A_i⁻¹ X_ij w̃_ij) the pair term
        # c w̃ r_ij = c w̃ (u_j − u_i) − c G A d_ij, and Σ w̃|r|² = Σ w̃|u_j − u_i|² − tr(GᵀG A)
        ci = stab_coef[i]
        if ci > 0.0:
            ga00 = g00 * A[i, 0, 0] + g01 * A[i, 1, 0] + g02 * A[i, 2, 0]
            ga01 = g00 * A[i, 0, 1] + g01 * A[i, 1, 1] + g02 * A[i, 2, 1]
            ga02 = g00 * A[i, 0, 2] + g01 * A[i, 1, 2] + g02 * A[i, 2, 2]
            ga10 = g10 * A[i, 0, 0] + g11 * A[i, 1, 0] + g12 * A[i, 2, 0]
            ga11 = g10 * A[i, 0, 1] + g11 * A[i, 1, 1] + g12 * A[i, 2, 1]
            ga12 = g10 * A[i, 0, 2] + g11 * A[i, 1, 2] + g12 * A[i, 2, 2]
            ga20 = g20 * A[i, 0, 0] + g21 * A[i, 1, 0] + g22 * A[i, 2, 0]
            ga21 = g20 * A[i, 0, 1] + g21 * A[i, 1, 1] + g22 * A[i, 2, 1]
            ga22 = g20 * A[i, 0, 2] + g21 * A[i, 1, 2] + g22 * A[i, 2, 2]
            trace = (g00 * ga00 + g10 * ga10 + g20 * ga20 + g01 * ga01 + g11 * ga11
                     + g21 * ga21 + g02 * ga02 + g12 * ga12 + g22 * ga22)
            energy += 0.5 * ci * max(wsq - trace, 0.0)
            P00 -= ci * ga00
            P01 -= ci * ga01
            P02 -= ci * ga02
            P10 -= ci * ga10
            P11 -= ci * ga11
            P12 -= ci * ga12
            P20 -= ci * ga20
            P21 -= ci * ga21
            P22 -= ci * ga22
        # pair terms ∂W_i/∂u_j = (V P − c G A) d_ij + c w̃_ij (u_j − u_i), and the damping
        # of the stabilised motion: the non-affine rate ṙ_ij = v_j − v_i − L_i X_ij along the
        # current pair direction e (a central pair force: no torque), c τ w̃ (ṙ·e) e / |e|².
        # A node its neighbours barely weigh (a small share) is held by its stabilisation
        # alone, and its strain rate does not see its own jitter (Σ d small)
        ct = ci * tau
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for k in range(start, stop):
            j = indices[k]
            d0 = d[k, 0]
            d1 = d[k, 1]
            d2 = d[k, 2]
            cw = ci * w[k]
            q0 = P00 * d0 + P01 * d1 + P02 * d2 + cw * (u[j, 0] - u[i, 0])
            q1 = P10 * d0 + P11 * d1 + P12 * d2 + cw * (u[j, 1] - u[i, 1])
            q2 = P20 * d0 + P21 * d1 + P22 * d2 + cw * (u[j, 2] - u[i, 2])
            if ct > 0.0 and w[k] > 0.0:
                # X_ij = A_i d_ij / w̃_ij (d_ij = A_i⁻¹ X_ij w̃_ij)
                x0 = (A[i, 0, 0] * d0 + A[i, 0, 1] * d1 + A[i, 0, 2] * d2) / w[k]
                x1 = (A[i, 1, 0] * d0 + A[i, 1, 1] * d1 + A[i, 1, 2] * d2) / w[k]
                x2 = (A[i, 2, 0] * d0 + A[i, 2, 1] * d1 + A[i, 2, 2] * d2) / w[k]
                r0 = v[j, 0] - v[i, 0] - (h00 * x0 + h01 * x1 + h02 * x2)
                r1 = v[j, 1] - v[i, 1] - (h10 * x0 + h11 * x1 + h12 * x2)
                r2 = v[j, 2] - v[i, 2] - (h20 * x0 + h21 * x1 + h22 * x2)
                e0 = x0 + u[j, 0] - u[i, 0]
                e1 = x1 + u[j, 1] - u[i, 1]
                e2 = x2 + u[j, 2] - u[i, 2]
                ee = e0 * e0 + e1 * e1 + e2 * e2
                if ee > 0.0:
                    sd = ct * w[k] * (r0 * e0 + r1 * e1 + r2 * e2) / ee
                    q0 += sd * e0
                    q1 += sd * e1
                    q2 += sd * e2
            out_pair[k, 0] = q0
            out_pair[k, 1] = q1
            out_pair[k, 2] = q2
            a0 += q0
            a1 += q1
            a2 += q2
        out_self[i, 0] = a0
        out_self[i, 1] = a1
        out_self[i, 2] = a2
        out_energy[i] = energy


# --- passive nodes: held by the rotation of their neighbours ------------------------------
@njit
def neighbour_rotation(i, start, stop, indices, w, X, u):
    """The rotation R_i that best maps node i's visible rest offsets X_ij onto their current
    x_ij = X_ij + u_j − u_i (weights w, orthogonal Procrustes), and the weight sum Σ_j w_ij
    (0: no visible neighbour, R = I). Exact for any rigid motion of offsets that span a
    plane or more (a passive node may have rank 2); for offsets on a line, the smallest turn
    (``linalg3.nearest_rotation``)."""
    h = np.zeros((3, 3))
    total = 0.0
    for k in range(start, stop):
        j = indices[k]
        wk = w[k]
        if wk <= 0.0 or j == i:
            continue
        total += wk
        for a in range(3):
            xa = X[j, a] - X[i, a] + u[j, a] - u[i, a]
            for b in range(3):
                h[a, b] += wk * xa * (X[j, b] - X[i, b])
    if total == 0.0:
        return np.eye(3), 0.0
    return nearest_rotation(h), total


@njit(inline="always")
def _store_turn(out_G, i, R):
    """out_G[i] = R − I."""
    for a in range(3):
        for b in range(3):
            out_G[i, a, b] = R[a, b] - (1.0 if a == b else 0.0)


@njit
def passive_gradients(passive, offsets, indices, w, X, u, out_G):
    """G_i = R_i − I for the passive nodes (``neighbour_rotation``; 0 with no visible
    neighbour): the gradient the surfels and the contact normals move with where the node
    cannot measure a strain."""
    for t in range(passive.shape[0]):  # a few nodes: serial (no thread wake-ups)
        i = passive[t]
        R, _ = neighbour_rotation(i, offsets[i], offsets[i + 1], indices, w, X, u)
        _store_turn(out_G, i, R)


@njit
def passive_tether(passive, offsets, indices, w, X, u, v, stab_coef, material, params,
                   out_G, out_energy, out_pair, out_self):
    """Energy and pair terms of the passive nodes (they measure no strain): the
    stabilisation with the neighbours' rotation for the gradient,
    W_i = ½ c_i Σ_j w̃_ij |x_ij − R_i X_ij|², R_i its argmin over rotations (the same
    weights w̃, the MLS ones). R_i minimises W_i, so ∂W_i/∂u_j = c_i w̃_ij r_ij exactly
    (envelope theorem; the pair term of the stabilisation with G_i = R_i − I): conservative,
    zero for any rigid motion, free of net force and torque. Damped like the stabilisation,
    by the central rate c_i τ w̃_ij ((v_j − v_i)·x_ij) x_ij / |x_ij|² (zero for a rigid turn)."""
    for t in range(passive.shape[0]):  # a few nodes: serial (no thread wake-ups)
        i = passive[t]
        start = offsets[i]
        stop = offsets[i + 1]
        R, total = neighbour_rotation(i, start, stop, indices, w, X, u)
        _store_turn(out_G, i, R)
        ci = stab_coef[i]
        ct = ci * params[material[i], DAMPING]
        energy = 0.0
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for k in range(start, stop):
            j = indices[k]
            q0 = 0.0
            q1 = 0.0
            q2 = 0.0
            if total > 0.0 and w[k] > 0.0 and j != i:
                X0 = X[j, 0] - X[i, 0]
                X1 = X[j, 1] - X[i, 1]
                X2 = X[j, 2] - X[i, 2]
                e0 = X0 + u[j, 0] - u[i, 0]
                e1 = X1 + u[j, 1] - u[i, 1]
                e2 = X2 + u[j, 2] - u[i, 2]
                r0 = e0 - (R[0, 0] * X0 + R[0, 1] * X1 + R[0, 2] * X2)
                r1 = e1 - (R[1, 0] * X0 + R[1, 1] * X1 + R[1, 2] * X2)
                r2 = e2 - (R[2, 0] * X0 + R[2, 1] * X1 + R[2, 2] * X2)
                cw = ci * w[k]
                energy += 0.5 * cw * (r0 * r0 + r1 * r1 + r2 * r2)
                q0 = cw * r0
                q1 = cw * r1
                q2 = cw * r2
                ee = e0 * e0 + e1 * e1 + e2 * e2
                if ct > 0.0 and ee > 0.0:
                    sd = ct * w[k] * ((v[j, 0] - v[i, 0]) * e0 + (v[j, 1] - v[i, 1]) * e1
                                      + (v[j, 2] - v[i, 2]) * e2) / ee
                    q0 += sd * e0
                    q1 += sd * e1
                    q2 += sd * e2
            out_pair[k, 0] = q0
            out_pair[k, 1] = q1
            out_pair[k, 2] = q2
            a0 += q0
            a1 += q1
            a2 += q2
        out_self[i, 0] = a0
        out_self[i, 1] = a1
        out_self[i, 2] = a2
        out_energy[i] = energy


@njit_parallel
def gather_forces(incoming_offsets, incoming_pairs, pair, self_term, out_force):
    """f_j = Σ_k ∂W_j/∂u_k (self term) − Σ_{i: j ∈ N(i)} ∂W_i/∂u_j, i.e. f = −∇Σ W [N]."""
    n = incoming_offsets.shape[0] - 1
    for j in prange(n):
        f0 = self_term[j, 0]
        f1 = self_term[j, 1]
        f2 = self_term[j, 2]
        for t in range(incoming_offsets[j], incoming_offsets[j + 1]):
            k = incoming_pairs[t]
            f0 -= pair[k, 0]
            f1 -= pair[k, 1]
            f2 -= pair[k, 2]
        out_force[j, 0] = f0
        out_force[j, 1] = f1
        out_force[j, 2] = f2


# --- ductile tearing: the drawn strain (mechanics/ductile.py) -------------------------------
@njit_parallel
def drawn_strain_norms(G, H, out):
    """out[i] = |H_i + ln U_i| (Frobenius) with F_i = I + G_i = R U: the true strain of the
    deformation a node went through (H (n, 6) Voigt, accumulated over the re-references)
    and since its last re-reference. ln U = Q diag(½ ln c_k) Qᵀ from the eigenpairs of
    C = FᵀF (cyclic Jacobi). A node whose G is not finite gets |H_i|."""
    n = G.shape[0]
    for i in prange(n):
        a = np.empty((3, 3))
        q = np.zeros((3, 3))
        finite = True
        for r in range(3):
            q[r, r] = 1.0
            for c in range(3):
                total = 0.0
                for k in range(3):
                    fkr = G[i, k, r] + (1.0 if k == r else 0.0)
                    fkc = G[i, k, c] + (1.0 if k == c else 0.0)
                    total += fkr * fkc
                a[r, c] = total
                if not np.isfinite(total):
                    finite = False
        h00 = H[i, 0]
        h11 = H[i, 1]
        h22 = H[i, 2]
        h12 = H[i, 3]
        h02 = H[i, 4]
        h01 = H[i, 5]
        if finite:
            symmetric_eigen(a, q)
            for k in range(3):
                lk = 0.5 * np.log(max(a[k, k], 1e-300))
                h00 += lk * q[0, k] * q[0, k]
                h11 += lk * q[1, k] * q[1, k]
                h22 += lk * q[2, k] * q[2, k]
                h12 += lk * q[1, k] * q[2, k]
                h02 += lk * q[0, k] * q[2, k]
                h01 += lk * q[0, k] * q[1, k]
        out[i] = np.sqrt(h00 * h00 + h11 * h11 + h22 * h22
                         + 2.0 * (h12 * h12 + h02 * h02 + h01 * h01))


@njit_parallel
def support_mean(offsets, indices, weight, share, values, out):
    """out[i] = (s_i v_i + Σ_j ω'_ij s_j v_j) / (s_i + Σ_j ω'_ij s_j): the mean of ``values``
    over node i's support (CSR ``offsets``/``indices``, ``weight`` ω'_ij, ``share`` s)."""
    n = offsets.shape[0] - 1
    for i in prange(n):
        total = share[i]
        summed = share[i] * values[i]
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            wk = weight[k] * share[j]
            total += wk
            summed += wk * values[j]
        out[i] = summed / total if total > 0.0 else values[i]
