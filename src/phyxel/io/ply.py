"""Binary PLY surfel clouds (x y z nx ny nz radius sheet kind), readable by MeshLab,
CloudCompare and Blender."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyElement

__all__ = ["SURFEL_DTYPE", "write_surfels", "read_surfels"]

SURFEL_DTYPE = np.dtype([
    ("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
    ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
    ("radius", "<f4"), ("sheet", "<i4"), ("kind", "u1"),
])


def write_surfels(path: str | Path, position: np.ndarray, normal: np.ndarray,
                  radius: np.ndarray, sheet: np.ndarray, kind: np.ndarray) -> None:
    """Write k surfels: position (k, 3) [m], unit normal (k, 3), radius (k,) [m], sheet (k,),
    kind (k,) (0 boundary, 1 fracture) as a binary little-endian PLY vertex element."""
    data = np.empty(len(radius), dtype=SURFEL_DTYPE)
    data["x"], data["y"], data["z"] = position.T
    data["nx"], data["ny"], data["nz"] = normal.T
    data["radius"], data["sheet"], data["kind"] = radius, sheet, kind
    element = PlyElement.describe(data, "vertex")
    PlyData([element], text=False, byte_order="<",
            comments=["phyxel surfels: radius = splat radius [m], sheet id, kind 0/1"]).write(
        str(path))


def read_surfels(path: str | Path) -> dict[str, np.ndarray]:
    """Read a surfel PLY back: position (k, 3), normal (k, 3), radius, sheet, kind."""
    vertex = PlyData.read(str(path))["vertex"].data
    return {
        "position": np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(float),
        "normal": np.stack([vertex["nx"], vertex["ny"], vertex["nz"]], axis=1).astype(float),
        "radius": np.asarray(vertex["radius"], float),
        "sheet": np.asarray(vertex["sheet"], np.int32),
        "kind": np.asarray(vertex["kind"], np.int8),
    }
