"""numba kernels of the volumetric threshold textures (``phyxel.fracture.textures``):
seeded gradient noise, its fractal sum, marble-like veins and trilinear voxel lookup.

Kept apart from ``fracture/_kernels.py`` (the crack-geometry kernels): one purpose per file.
"""

from __future__ import annotations

import math

import numpy as np

from phyxel._jit import njit, njit_parallel, prange
from phyxel.geometry._kernels import perlin

__all__ = ["permutation", "fbm_field", "vein_field", "trilinear_field"]


def permutation(seed: int) -> np.ndarray:
    """(512,) int64: a seeded permutation of 0..255, repeated twice (Perlin 2002)."""
    table = np.random.default_rng([seed, 2002]).permutation(256).astype(np.int64)
    return np.concatenate([table, table])


@njit
def gradient_noise(perm, x, y, z):
    """Improved gradient noise (Perlin 2002) at (x, y, z), in [−1, 1]; 0 at integer points."""
    value = perlin(perm, x, y, z)
    return min(1.0, max(-1.0, value))


@njit
def fbm(perm, x, y, z, octaves):
    """Fractal sum of ``octaves`` octaves (lacunarity 2, gain ½), normalised to [−1, 1]."""
    total = 0.0
    norm = 0.0
    amplitude = 1.0
    frequency = 1.0
    for _ in range(octaves):
        total += amplitude * gradient_noise(perm, x * frequency, y * frequency, z * frequency)
        norm += amplitude
        amplitude *= 0.5
        frequency *= 2.0
    return total / norm


@njit_parallel
def fbm_field(perm, points, scale, octaves, out):
    """fbm(points / scale) at points (m, 3) [m], into out (m,)."""
    for p in prange(points.shape[0]):
        out[p] = fbm(perm, points[p, 0] / scale, points[p, 1] / scale, points[p, 2] / scale,
                     octaves)


@njit_parallel
def vein_field(perm, points, direction, offset, spacing, width, turbulence, scale, octaves,
               out):
    """Distance-to-vein profile exp(−(s/width)²) in [0, 1] at points (m, 3), into out (m,).

    The vein phase is ψ = (x·direction − offset)/spacing + turbulence · fbm(x/scale); veins
    are the integer level sets of ψ and s = spacing · |ψ − round(ψ)|."""
    for p in prange(points.shape[0]):
        x, y, z = points[p, 0], points[p, 1], points[p, 2]
        phase = (x * direction[0] + y * direction[1] + z * direction[2] - offset) / spacing
        if turbulence > 0.0:
            phase += turbulence * fbm(perm, x / scale, y / scale, z / scale, octaves)
        s = spacing * abs(phase - math.floor(phase + 0.5))
        out[p] = math.exp(-(s / width) ** 2)


@njit_parallel
def trilinear_field(values, lo, hi, points, out):
    """Trilinear interpolation of a grid values (nx, ny, nz) whose corners are lo, hi (3,)
    at points (m, 3), clamped to the grid, into out (m,)."""
    nx, ny, nz = values.shape
    for p in prange(points.shape[0]):
        idx = np.empty(3, np.int64)
        frac = np.empty(3)
        for a in range(3):
            n = values.shape[a]
            t = (points[p, a] - lo[a]) / (hi[a] - lo[a]) * (n - 1)
            t = min(max(t, 0.0), n - 1.0)
            i = min(int(math.floor(t)), n - 2)
            idx[a] = i
            frac[a] = t - i
        i, j, k = idx[0], idx[1], idx[2]
        fx, fy, fz = frac[0], frac[1], frac[2]
        total = 0.0
        for di in range(2):
            wx = fx if di else 1.0 - fx
            if wx == 0.0:
                continue
            for dj in range(2):
                wy = fy if dj else 1.0 - fy
                if wy == 0.0:
                    continue
                for dk in range(2):
                    wz = fz if dk else 1.0 - fz
                    if wz == 0.0:
                        continue
                    total += wx * wy * wz * values[i + di, j + dj, k + dk]
        out[p] = total
    return out
