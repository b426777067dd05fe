"""Scalar 3×3 helpers for kernels (STYLE.md §3): small pure functions numba inlines."""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit

__all__ = ["RANK_ONE", "cofactor", "jacobi_rotate", "nearest_rotation", "symmetric_eigen"]


@njit(inline="always")
def cofactor(f00, f01, f02, f10, f11, f12, f20, f21, f22):
    """The cofactor matrix of F (row by row), cof F = det(F) F⁻ᵀ; det F = f00 c00 + f01 c01 +
    f02 c02."""
    return (f11 * f22 - f12 * f21, f12 * f20 - f10 * f22, f10 * f21 - f11 * f20,
            f02 * f21 - f01 * f22, f00 * f22 - f02 * f20, f01 * f20 - f00 * f21,
            f01 * f12 - f02 * f11, f02 * f10 - f00 * f12, f00 * f11 - f01 * f10)


@njit(inline="always")
def jacobi_rotate(a, q, p, r):
    """One Jacobi rotation zeroing a[p, r] of the symmetric 3×3 ``a``; q accumulates the
    eigenvectors (columns)."""
    apr = a[p, r]
    if apr == 0.0:
        return
    theta = (a[r, r] - a[p, p]) / (2.0 * apr)
    t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
    if theta < 0.0:
        t = -t
    c = 1.0 / np.sqrt(t * t + 1.0)
    s = t * c
    for k in range(3):
        akp = a[k, p]
        akr = a[k, r]
        a[k, p] = c * akp - s * akr
        a[k, r] = s * akp + c * akr
    for k in range(3):
        apk = a[p, k]
        ark = a[r, k]
        a[p, k] = c * apk - s * ark
        a[r, k] = s * apk + c * ark
    for k in range(3):
        qkp = q[k, p]
        qkr = q[k, r]
        q[k, p] = c * qkp - s * qkr
        q[k, r] = s * qkp + c * qkr


@njit(inline="always")
def symmetric_eigen(a, q):
    """Eigen-decomposition of the symmetric 3×3 ``a`` in place by cyclic Jacobi sweeps
    (Golub and Van Loan, §8.5): a becomes diagonal (the eigenvalues, unordered) and q, which
    must start as the identity, holds the eigenvectors as columns."""
    for _sweep in range(50):
        off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
        diag = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
        if off <= 1e-30 * diag:
            break
        jacobi_rotate(a, q, 0, 1)
        jacobi_rotate(a, q, 0, 2)
        jacobi_rotate(a, q, 1, 2)


RANK_ONE = 1e-10
"""``nearest_rotation`` reads h as of rank 1 where its second eigenvalue of hᵀh is below
this share of the first (σ₂/σ₁ < 1e-5): below it the squared conditioning leaves v₂ and u₂
to round-off."""


@njit
def nearest_rotation(h):
    """The rotation R maximising tr(Rᵀ h) for a 3×3 ``h`` (a new array): the rotation of the
    Kabsch / orthogonal Procrustes fit. From the eigenpairs (σ_k², v_k) of hᵀh, largest
    first, and u_k = h v_k / σ_k: R = u₁v₁ᵀ + u₂v₂ᵀ + (u₁ × u₂)(v₁ × v₂)ᵀ, which is
    U diag(1, 1, det(U Vᵀ)) Vᵀ of h = U Σ Vᵀ (Golub and Van Loan, §6.4) without an SVD,
    and proper also where h has rank 2 (a plane of offsets). Of rank 1 (``RANK_ONE``: the
    offsets on a line), the turn about the line is free: R is the smallest rotation taking
    v₁ to u₁ (I at rest, continuous in time). Rank 0 gives I."""
    a = h.T @ h
    q = np.eye(3)
    symmetric_eigen(a, q)
    first = 0  # the two largest eigenvalues
    for k in range(3):
        if a[k, k] > a[first, first]:
            first = k
    second = (first + 1) % 3
    for k in range(3):
        if k != first and a[k, k] > a[second, second]:
            second = k
    top = a[first, first]
    out = np.eye(3)
    if not top > 0.0:
        return out
    v1, v2 = q[:, first].copy(), q[:, second].copy()
    u1 = h @ v1
    u1 /= np.sqrt(u1 @ u1)
    if not a[second, second] > RANK_ONE * top:
        return _smallest_turn(v1, u1)
    u2 = h @ v2
    u2 -= (u2 @ u1) * u1  # orthonormal to round-off
    u2 /= np.sqrt(u2 @ u2)
    u3, v3 = np.cross(u1, u2), np.cross(v1, v2)
    for r in range(3):
        for c in range(3):
            out[r, c] = u1[r] * v1[c] + u2[r] * v2[c] + u3[r] * v3[c]
    return out


@njit
def _half_turn(n):
    """The rotation by π about the unit axis n: 2 n nᵀ − I."""
    out = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            out[r, c] = 2.0 * n[r] * n[c] - (1.0 if r == c else 0.0)
    return out


@njit
def _smallest_turn(a, b):
    """The rotation by the smallest angle taking the unit vector a to the unit vector b: the
    half turn about the bisector m = (a + b)/|a + b| after the half turn about a (each maps
    a as it should, and their product is the turn about a × b by the angle between them).
    Where b is nearly −a the bisector is ill-defined: a half turn about an axis normal to a
    first takes a to −a, which is near b."""
    if a @ b >= -0.9:
        m = a + b
        return _half_turn(m / np.sqrt(m @ m)) @ _half_turn(a)
    p = np.cross(a, np.array([1.0, 0.0, 0.0]))
    if p @ p < 0.1:
        p = np.cross(a, np.array([0.0, 1.0, 0.0]))
    return _smallest_turn(-a, b) @ _half_turn(p / np.sqrt(p @ p))
