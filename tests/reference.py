"""Slow, obviously correct numpy references for the numba kernels (STYLE.md §11)."""

from __future__ import annotations

import numpy as np

from phyxel.mechanics import _kernels as mech


def lattice(shape=(6, 5, 4), spacing=0.1, jitter=0.2, seed=0):
    """Jittered lattice points (n, 3) [m]."""
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), -1)
    grid = grid.reshape(-1, 3) * spacing
    return grid + rng.uniform(-jitter, jitter, grid.shape) * spacing


def weight(r):
    r = np.asarray(r, float)
    return np.where(r < 1.0, 1 - 6 * r**2 + 8 * r**3 - 3 * r**4, 0.0)


def neighbours(X, h):
    """Dense pair list: for each i, sorted j ≠ i with |X_j − X_i| < h_i."""
    dist = np.linalg.norm(X[None, :, :] - X[:, None, :], axis=2)
    return [np.flatnonzero((dist[i] < h[i]) & (np.arange(len(X)) != i)) for i in range(len(X))]


def shape_derivatives(X, h, rows, share=None):
    """Per node: A_i, d_ij (list of (k,3)); neighbours weighted by share_j / share_i."""
    A_all, d_all = [], []
    for i, js in enumerate(rows):
        Xij = X[js] - X[i]
        w = weight(np.linalg.norm(Xij, axis=1) / h[i])
        if share is not None:
            w = w * share[js] / share[i]
        A = (w[:, None, None] * Xij[:, :, None] * Xij[:, None, :]).sum(0)
        Ainv = np.linalg.inv(A)
        A_all.append(A)
        d_all.append((Ainv @ (Xij * w[:, None]).T).T)
    return A_all, d_all


def to_voigt(T):
    return np.array([T[0, 0], T[1, 1], T[2, 2], T[1, 2], T[0, 2], T[0, 1]])


def from_voigt(v):
    return np.array([[v[0], v[5], v[4]], [v[5], v[1], v[3]], [v[4], v[3], v[2]]])


def node_terms(X, u, v, rows, d_all, h, volume, stab, params, mat, Ep, share=None):
    """G_i, S_i (elastic, Voigt), W_i and pair terms ∂W_i/∂u_j — no plastic update."""
    n = len(X)
    G = np.zeros((n, 3, 3))
    S_out = np.zeros((n, 6))
    W = np.zeros(n)
    pairs = []
    for i, js in enumerate(rows):
        lam, mu, kv, tau = (params[mat[i], c] for c in (mech.LAMBDA, mech.MU,
                                                        mech.VOLUME_STIFFNESS, mech.DAMPING))
        d = d_all[i]
        g = (u[js] - u[i]).T @ d
        gd = (v[js] - v[i]).T @ d
        F = np.eye(3) + g
        E = 0.5 * (F.T @ F - np.eye(3)) - from_voigt(Ep[i])
        S = lam * np.trace(E) * np.eye(3) + 2 * mu * E
        Ed = 0.5 * (gd.T @ F + F.T @ gd)
        Sv = tau * (lam * np.trace(Ed) * np.eye(3) + 2 * mu * Ed)
        J = np.linalg.det(F)
        cof = J * np.linalg.inv(F).T
        P = F @ (S + Sv) + kv * (J - 1) * cof
        Xij = X[js] - X[i]
        w = weight(np.linalg.norm(Xij, axis=1) / h[i])
        if share is not None:
            w = w * share[js] / share[i]
        r = u[js] - u[i] - Xij @ g.T
        G[i] = g
        S_out[i] = to_voigt(S)
        W[i] = volume[i] * (0.5 * np.sum(S * E) + 0.5 * kv * (J - 1) ** 2) \
            + 0.5 * stab[i] * np.sum(w * np.sum(r * r, axis=1))
        rv = v[js] - v[i] - Xij @ gd.T  # the non-affine motion's rate, damped with τ
        e = Xij + u[js] - u[i]          # along the current pair direction
        rv = (np.sum(rv * e, axis=1) / np.sum(e * e, axis=1))[:, None] * e
        pairs.append(volume[i] * d @ P.T + stab[i] * w[:, None] * (r + tau * rv))
    return G, S_out, W, pairs


def forces(rows, pairs, n):
    f = np.zeros((n, 3))
    for i, js in enumerate(rows):
        f[i] += pairs[i].sum(0)
        np.subtract.at(f, js, pairs[i])
    return f
