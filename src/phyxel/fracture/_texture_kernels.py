"""numba kernels of the volumetric threshold textures (``phyxel.fracture.textures``):
seeded gradient noise, its fractal sum, marble-like veins and trilinear voxel lookup.

Kept apart from ``fracture/_kernels.py`` (the crack-geometry kernels): one purpose per file.
"""

from __future__ import annotations

import math

import numpy as np

from phyxel._jit import njit, njit_parallel, prange

__all__ = ["permutation", "fbm_field", "vein_field", "trilinear_field"]


def permutation(seed: int) -> np.ndarray:
    """(512,) int64: a seeded permutation of 0..255, repeated twice (Perlin 2002)."""
    table = np.random.default_rng([seed, 2002]).permutation(256).astype(np.int64)
    return np.concatenate([table, table])


@njit
def _fade(t):
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@njit
def _grad(h, x, y, z):
    # dot product with one of Perlin's 12 edge gradients (16 with repeats)
    h = h & 15
    u = x if h < 8 else y
    if h < 4:
        v = y
    elif h == 12 or h == 14:
        v = x
    else:
        v = z
    return (u if (h & 1) == 0 else -u) + (v if (h & 2) == 0 else -v)


@njit
def gradient_noise(perm, x, y, z):
    """Improved gradient noise (Perlin 2002) at (x, y, z), in [−1, 1]; 0 at integer points."""
    fx, fy, fz = math.floor(x), math.floor(y), math.floor(z)
    X, Y, Z = int(fx) & 255, int(fy) & 255, int(fz) & 255
    x -= fx
    y -= fy
    z -= fz
    u, v, w = _fade(x), _fade(y), _fade(z)
    A = perm[X] + Y
    AA = perm[A] + Z
    AB = perm[A + 1] + Z
    B = perm[X + 1] + Y
    BA = perm[B] + Z
    BB = perm[B + 1] + Z
    g000 = _grad(perm[AA], x, y, z)
    g100 = _grad(perm[BA], x - 1, y, z)
    g010 = _grad(perm[AB], x, y - 1, z)
    g110 = _grad(perm[BB], x - 1, y - 1, z)
    g001 = _grad(perm[AA + 1], x, y, z - 1)
    g101 = _grad(perm[BA + 1], x - 1, y, z - 1)
    g011 = _grad(perm[AB + 1], x, y - 1, z - 1)
    g111 = _grad(perm[BB + 1], x - 1, y - 1, z - 1)
    l1 = g000 + u * (g100 - g000)
    l2 = g010 + u * (g110 - g010)
    l3 = g001 + u * (g101 - g001)
    l4 = g011 + u * (g111 - g011)
    m1 = l1 + v * (l2 - l1)
    m2 = l3 + v * (l4 - l3)
    value = m1 + w * (m2 - m1)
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
