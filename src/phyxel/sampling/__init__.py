"""Sampling of solids: octree volume nodes (Pauly et al. 2005, §4) and boundary surfels (§3.1).
"""

from phyxel.sampling.octree import VolumeSamples, moment_condition, neighbor_count, sample_volume
from phyxel.sampling.surface import SurfaceSamples, sample_surface

__all__ = [
    "SurfaceSamples",
    "VolumeSamples",
    "moment_condition",
    "neighbor_count",
    "sample_surface",
    "sample_volume",
]
