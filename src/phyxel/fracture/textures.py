"""Volumetric fracture-threshold textures (Pauly et al. 2005, §5 "Control": "volumetric
textures for adjusting the fracture thresholds within the material").

A texture is a positive factor field f(x) over body coordinates; the threshold at a rest
point is the material's fracture threshold × f. Three kinds:

- noise: f = 1 + a · n(x / s), n the fractal sum of seeded gradient noise (Perlin 2002),
  normalised to [−1, 1], so f ∈ [1 − a, 1 + a] with a < 1;
- veins: f = 1 − depth · exp(−(s/width)²), s the distance to the nearest vein, the veins
  being level sets of a noise-perturbed linear phase (the classic marble texture,
  Perlin 1985 "An image synthesizer");
- voxels: f trilinear in a grid read from a ``.npy`` file.

The same seed gives the same field, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from phyxel.fracture import _texture_kernels as k

__all__ = ["NoiseField", "VeinField", "VoxelField", "make_texture", "TextureError"]


class TextureError(ValueError):
    """A voxel file that cannot be used; the message says which and why."""


@dataclass(frozen=True)
class NoiseField:
    scale: float
    octaves: int
    amplitude: float
    perm: np.ndarray

    def factor(self, local: np.ndarray) -> np.ndarray:
        """(m,) threshold factor at body-coordinate points (m, 3) [m]."""
        points = np.ascontiguousarray(local, float).reshape(-1, 3)
        out = np.empty(len(points))
        k.fbm_field(self.perm, points, self.scale, self.octaves, out)
        return 1.0 + self.amplitude * out


@dataclass(frozen=True)
class VeinField:
    direction: np.ndarray
    offset: float
    spacing: float
    width: float
    depth: float
    turbulence: float
    scale: float
    octaves: int
    perm: np.ndarray

    def factor(self, local: np.ndarray) -> np.ndarray:
        points = np.ascontiguousarray(local, float).reshape(-1, 3)
        out = np.empty(len(points))
        k.vein_field(self.perm, points, self.direction, self.offset, self.spacing, self.width,
                     self.turbulence, self.scale, self.octaves, out)
        return 1.0 - self.depth * out


@dataclass(frozen=True)
class VoxelField:
    values: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    def factor(self, local: np.ndarray) -> np.ndarray:
        points = np.ascontiguousarray(local, float).reshape(-1, 3)
        out = np.empty(len(points))
        k.trilinear_field(self.values, self.lo, self.hi, points, out)
        return out


def make_texture(spec, base_dir: str | Path = "."):
    """The factor field a scene's ``threshold_texture`` describes (None: uniform)."""
    if spec is None:
        return None
    if spec.kind == "noise":
        return NoiseField(spec.scale, spec.octaves, spec.amplitude, k.permutation(spec.seed))
    if spec.kind == "veins":
        return VeinField(np.asarray(spec.direction, float), spec.offset, spec.spacing,
                         spec.width, spec.depth, spec.turbulence, spec.scale, spec.octaves,
                         k.permutation(spec.seed))
    path = (Path(base_dir) / Path(spec.path).expanduser()).resolve()
    try:
        values = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise TextureError(f"voxel file {path}: cannot read it as .npy ({error})") from None
    if values.ndim != 3 or min(values.shape) < 2:
        raise TextureError(f"voxel file {path}: expected a 3D array with at least 2 values "
                           f"along each axis, got shape {values.shape}")
    values = values.astype(float)
    if np.isnan(values).any() or (values <= 0).any():
        raise TextureError(f"voxel file {path}: threshold factors must be > 0 (inf allowed), "
                           f"got min {np.nanmin(values):.3g}"
                           f"{' and NaN' if np.isnan(values).any() else ''}")
    return VoxelField(np.ascontiguousarray(values), np.asarray(spec.min, float),
                      np.asarray(spec.max, float))
