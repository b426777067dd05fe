"""Scalar 3×3 helpers for kernels (STYLE.md §3): small pure functions numba inlines."""

from __future__ import annotations

from phyxel._jit import njit

__all__ = ["cofactor"]


@njit(inline="always")
def cofactor(f00, f01, f02, f10, f11, f12, f20, f21, f22):
    """The cofactor matrix of F (row by row), cof F = det(F) F⁻ᵀ; det F = f00 c00 + f01 c01 +
    f02 c02."""
    return (f11 * f22 - f12 * f21, f12 * f20 - f10 * f22, f10 * f21 - f11 * f20,
            f02 * f21 - f01 * f22, f00 * f22 - f02 * f20, f01 * f20 - f00 * f21,
            f01 * f12 - f02 * f11, f02 * f10 - f00 * f12, f00 * f11 - f01 * f10)
