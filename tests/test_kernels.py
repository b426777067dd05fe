"""Every numba kernel against its plain numpy reference (STYLE.md §11, first tier)."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel.contact import _kernels as contact_kernels
from phyxel.mechanics import _kernels as mech
from phyxel.mechanics.forces import ForceBuffers, compute_internal_forces
from phyxel.mls import _kernels as mls_kernels
from phyxel.mls.embedding import build_embedding, deform
from phyxel.mls.neighborhood import build_neighborhood
from phyxel.state import Nodes
from tests import reference as ref


def _setup(seed=0, plastic=False, damping=0.0, kv=0.0, share=None):
    X = ref.lattice(seed=seed)
    n = len(X)
    rng = np.random.default_rng(seed + 1)
    h = np.full(n, 0.21) * rng.uniform(0.95, 1.1, n)
    E, nu = 1e6, 0.3
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    params = np.array([[lam, mu, kv, damping, 0.01 if plastic else 0.0, 50.0, 0.05, E],
                       [2 * lam, 0.5 * mu, kv, damping, 0.0, 0.0, 0.0, E]])
    nodes = Nodes(n, rest_position=X, volume=rng.uniform(0.8, 1.2, n) * 1e-3,
                  mass=np.ones(n), material=rng.integers(0, 2, n))
    nodes.displacement[:] = rng.normal(size=(n, 3)) * 0.01
    nodes.velocity[:] = rng.normal(size=(n, 3)) * 0.1
    nodes.plastic_strain[:] = rng.normal(size=(n, 6)) * 1e-3
    nbr = build_neighborhood(X, h, np.zeros(n, int), share)
    return X, h, nodes, nbr, params


def _shares(seed=0):
    """Unequal node weights (shares of an initial sample) for the lattice of ``_setup``."""
    return np.random.default_rng(seed + 7).uniform(0.2, 1.0, len(ref.lattice(seed=seed)))


def test_neighbourhood_and_shape_derivatives_match_numpy():
    X, h, nodes, nbr, _ = _setup()
    rows = ref.neighbours(X, h)
    _, d_ref = ref.shape_derivatives(X, h, rows)
    assert np.all(nbr.rank == 3)
    for i, js in enumerate(rows):
        sl = slice(nbr.offsets[i], nbr.offsets[i + 1])
        np.testing.assert_array_equal(nbr.indices[sl], js)
        np.testing.assert_allclose(nbr.weight[sl], ref.weight(
            np.linalg.norm(X[js] - X[i], axis=1) / h[i]), rtol=0, atol=1e-13)
        np.testing.assert_allclose(nbr.d[sl], d_ref[i], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(nbr.d_sum[i], d_ref[i].sum(0), rtol=1e-9, atol=1e-9)


def test_weighted_shape_derivatives_match_numpy():
    share = _shares()
    X, h, nodes, nbr, _ = _setup(share=share)
    rows = ref.neighbours(X, h)
    A_ref, d_ref = ref.shape_derivatives(X, h, rows, share)
    for i, js in enumerate(rows):
        sl = slice(nbr.offsets[i], nbr.offsets[i + 1])
        np.testing.assert_allclose(nbr.mls_weight[sl], nbr.weight[sl] * share[js] / share[i],
                                   rtol=1e-13)
        np.testing.assert_allclose(nbr.A[i], A_ref[i], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(nbr.d[sl], d_ref[i], rtol=1e-9, atol=1e-9)


def test_a_node_split_into_shares_leaves_its_neighbours_operator_unchanged():
    """Node j replaced by two half-share nodes at its place: every other node's A_i is the
    same, each half carries d_ij / 2, so the displacement gradient of any field (the halves
    moving with j) is unchanged; with equal weights j would count twice."""
    X, h, nodes, nbr, _ = _setup()
    j, n = 17, len(X)
    X2 = np.vstack([X, X[j:j + 1]])
    h2 = np.append(h, h[j])
    share = np.ones(n + 1)
    share[[j, n]] = 0.5
    split = build_neighborhood(X2, h2, np.zeros(n + 1, int), share)
    u = np.random.default_rng(2).normal(size=(n, 3)) * 0.01
    G = np.empty((n, 3, 3))
    G2 = np.empty((n + 1, 3, 3))
    mls_kernels.displacement_gradients(nbr.offsets, nbr.indices, nbr.d, nbr.weight, u, G)
    mls_kernels.displacement_gradients(split.offsets, split.indices, split.d, split.weight,
                                       np.vstack([u, u[j:j + 1]]), G2)
    others = np.setdiff1d(np.arange(n), [j])
    np.testing.assert_allclose(split.A[others], nbr.A[others], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(G2[others], G[others], rtol=1e-9, atol=1e-14)
    unweighted = build_neighborhood(X2, h2, np.zeros(n + 1, int))
    sees = np.unique(nbr.sources()[nbr.indices == j])
    assert not np.allclose(unweighted.A[sees], nbr.A[sees], rtol=1e-3)


def test_robust_inverse_lifts_degenerate_directions():
    """cond(A) is capped at 1/rcond by lifting small eigenvalues; well-conditioned A exact."""
    A = np.diag([2.0, 1.0, 1e-12])
    out = np.empty((3, 3))
    lifted = mls_kernels._robust_inverse(A, 1e-3, out)
    assert lifted == 1
    np.testing.assert_allclose(out, np.diag([0.5, 1.0, 1.0 / 2e-3]), rtol=1e-12)
    B = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.1], [0.0, 0.1, 0.5]])
    assert mls_kernels._robust_inverse(B, 1e-3, out) == 0
    np.testing.assert_allclose(out, np.linalg.inv(B), rtol=1e-12)


@pytest.mark.parametrize("damping,kv,weighted", [(0.0, 0.0, False), (0.01, 5e5, False),
                                                (0.01, 5e5, True)])
def test_internal_forces_match_numpy(damping, kv, weighted):
    share = _shares() if weighted else None
    X, h, nodes, nbr, params = _setup(damping=damping, kv=kv, share=share)
    n = nodes.count
    rng = np.random.default_rng(3)
    buffers = ForceBuffers.allocate(n, nbr.pair_count)
    buffers.stab_coef[:] = rng.uniform(0.0, 100.0, n)
    rows = ref.neighbours(X, h)
    _, d_ref = ref.shape_derivatives(X, h, rows, share)
    G, S, W, pairs = ref.node_terms(X, nodes.displacement, nodes.velocity, rows, d_ref, h,
                                    nodes.volume, buffers.stab_coef, params, nodes.material,
                                    nodes.plastic_strain, share)
    f_ref = ref.forces(rows, pairs, n)
    compute_internal_forces(nodes, nbr, params, buffers)
    np.testing.assert_allclose(buffers.G, G, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(buffers.stress, S, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(buffers.energy, W, rtol=1e-9, atol=1e-15)
    scale = np.abs(f_ref).max()
    np.testing.assert_allclose(buffers.force, f_ref, rtol=1e-8, atol=1e-10 * scale)


def test_plastic_flow_matches_numpy():
    """E_p += Δt·creep·(E − E_p) above yield, then capped at plastic_max (O'Brien 2002)."""
    X, h, nodes, nbr, params = _setup(plastic=True)
    nodes.displacement[:] *= 5.0
    buffers = ForceBuffers.allocate(nodes.count, nbr.pair_count)
    Ep0 = nodes.plastic_strain.copy()
    dt = 1e-3
    compute_internal_forces(nodes, nbr, params, buffers, dt=dt, update_plastic=True)
    yield_, creep, pmax = params[0, mech.YIELD], params[0, mech.CREEP], params[0, mech.PLASTIC_MAX]
    changed = 0
    for i in range(nodes.count):
        F = np.eye(3) + buffers.G[i]
        E = 0.5 * (F.T @ F - np.eye(3))
        Ep = ref.from_voigt(Ep0[i])
        if nodes.material[i] == 0:
            if np.linalg.norm(E - Ep) > yield_:
                Ep = Ep + dt * creep * (E - Ep)
                changed += 1
            if np.linalg.norm(Ep) > pmax:
                Ep *= pmax / np.linalg.norm(Ep)
        np.testing.assert_allclose(nodes.plastic_strain[i], ref.to_voigt(Ep), atol=1e-15)
    assert changed > 10


def test_embedding_and_deformation_match_numpy():
    X, h, nodes, nbr, params = _setup()
    buffers = ForceBuffers.allocate(nodes.count, nbr.pair_count)
    compute_internal_forces(nodes, nbr, params, buffers)
    rng = np.random.default_rng(5)
    P = X[:20] + rng.normal(size=(20, 3)) * 0.03
    Pn = rng.normal(size=(20, 3))
    Pn /= np.linalg.norm(Pn, axis=1, keepdims=True)
    emb = build_embedding(P, np.zeros(20, int), X, h, np.zeros(len(X), int))
    x, nrm = deform(emb, P, Pn, X, nodes.displacement, buffers.G)
    for p in range(20):
        dist = np.linalg.norm(X - P[p], axis=1)
        js = np.flatnonzero(dist < h)
        w = ref.weight(dist[js] / h[js])
        w /= w.sum()
        u = sum(w[k] * (nodes.displacement[j] + buffers.G[j] @ (P[p] - X[j]))
                for k, j in enumerate(js))
        F = np.eye(3) + np.tensordot(w, buffers.G[js], axes=1)
        n_ref = np.linalg.inv(F).T @ Pn[p]
        np.testing.assert_allclose(x[p], P[p] + u, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(nrm[p], n_ref / np.linalg.norm(n_ref), atol=1e-10)


def test_obstacle_forces_match_numpy():
    rng = np.random.default_rng(7)
    n = 200
    x = rng.uniform(-1, 1, (n, 3))
    v = rng.normal(size=(n, 3))
    mass = rng.uniform(0.5, 2, n)
    radius = rng.uniform(0, 0.05, n)
    kinds = np.array([contact_kernels.PLANE, contact_kernels.SPHERE, contact_kernels.BOX],
                     np.int32)
    normal = np.array([0.2, 1.0, 0.1]) / np.linalg.norm([0.2, 1.0, 0.1])
    geo = np.array([[0, -0.2, 0, *normal, 0], [0.3, 0.3, 0, 0, 0, 0, 0.4],
                    [-0.5, 0.4, 0.2, 0.3, 0.2, 0.25, 0]])
    friction = np.array([0.5, 0.3, 0.0])
    obstacle_velocity = rng.normal(size=(3, 3))
    k, c, dt = 1e4, 20.0, 1e-3
    out = np.zeros((n, 3))
    contact_kernels.obstacle_forces(x - 0.1, np.full_like(x, 0.1), v, mass, radius,
                                    np.full(n, -1, np.int32), kinds, geo, obstacle_velocity,
                                    friction, k, c, dt, out)

    def sdf(o, p):
        if o == 0:
            return (p - geo[0, :3]) @ normal, normal
        if o == 1:
            r = p - geo[1, :3]
            return np.linalg.norm(r) - geo[1, 6], r / np.linalg.norm(r)
        q = np.abs(p - geo[2, :3]) - geo[2, 3:6]
        s = np.sign(p - geo[2, :3])
        if (q > 0).any():
            qq = np.maximum(q, 0)
            return np.linalg.norm(qq), s * qq / np.linalg.norm(qq)
        a = np.argmax(q)
        nn = np.zeros(3)
        nn[a] = s[a]
        return q[a], nn

    expected = np.zeros((n, 3))
    for i in range(n):
        for o in range(3):
            phi, nn = sdf(o, x[i])
            phi -= radius[i]
            if phi >= 0:
                continue
            w = v[i] - obstacle_velocity[o]
            vn = w @ nn
            fn = max(mass[i] * (-k * phi - c * min(vn, 0.0)), 0.0)
            vt = w - vn * nn
            ft = min(friction[o] * fn, mass[i] * np.linalg.norm(vt) / dt)
            expected[i] += fn * nn - ft * vt / max(np.linalg.norm(vt), 1e-300)
    assert (np.abs(expected).sum(1) > 0).sum() > 20
    np.testing.assert_allclose(out, expected, rtol=1e-10, atol=1e-9)
