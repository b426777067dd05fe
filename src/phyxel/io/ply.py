"""Binary PLY surfel clouds, readable by MeshLab, CloudCompare and Blender.

Every frame has the vertex properties ``x y z nx ny nz radius sheet kind``. Frames written
for rendering append the elliptical splat (:mod:`phyxel.render.splat_frame`), properties that
other tools ignore or import as extra attributes:

    ux uy uz vx vy vz                 world splat axes U, V [m] (disc: x + a U + b V, a²+b² ≤ 1)
    rx ry rz                          rest centre [m]
    rux ruy ruz rvx rvy rvz           rest splat axes [m]
    l0a l0b l0c l1a l1b l1c           crease lines: keep a·l0a + b·l0b ≤ l0c (unused: 0 0 1)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyElement

__all__ = ["SURFEL_DTYPE", "SPLAT_FIELDS", "write_surfels", "read_surfels"]

SURFEL_DTYPE = np.dtype([
    ("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
    ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
    ("radius", "<f4"), ("sheet", "<i4"), ("kind", "u1"),
])

SPLAT_FIELDS = {
    "axis_u": ("ux", "uy", "uz"), "axis_v": ("vx", "vy", "vz"),
    "rest_position": ("rx", "ry", "rz"),
    "rest_axis_u": ("rux", "ruy", "ruz"), "rest_axis_v": ("rvx", "rvy", "rvz"),
    "clip": ("l0a", "l0b", "l0c", "l1a", "l1b", "l1c"),
}
"""Optional splat columns: reader key -> PLY properties (float32)."""


def write_surfels(path: str | Path, position: np.ndarray, normal: np.ndarray,
                  radius: np.ndarray, sheet: np.ndarray, kind: np.ndarray,
                  splat: dict[str, np.ndarray] | None = None) -> None:
    """Write k surfels: position (k, 3) [m], unit normal (k, 3), radius (k,) [m], sheet (k,),
    kind (k,) (0 boundary, 1 fracture) as a binary little-endian PLY vertex element; ``splat``
    optionally adds the :data:`SPLAT_FIELDS` (axis_u, axis_v, rest_position, rest_axis_u,
    rest_axis_v (k, 3) and clip (k, 2, 3))."""
    splat = splat or {}
    extra = [(name, "<f4") for key in SPLAT_FIELDS if key in splat for name in SPLAT_FIELDS[key]]
    data = np.empty(len(radius), dtype=np.dtype(SURFEL_DTYPE.descr + extra))
    data["x"], data["y"], data["z"] = position.T
    data["nx"], data["ny"], data["nz"] = normal.T
    data["radius"], data["sheet"], data["kind"] = radius, sheet, kind
    for key, names in SPLAT_FIELDS.items():
        if key in splat:
            columns = np.asarray(splat[key]).reshape(len(radius), -1)
            for index, name in enumerate(names):
                data[name] = columns[:, index]
    element = PlyElement.describe(data, "vertex")
    comments = ["phyxel surfels: radius = splat radius [m], sheet id, kind 0/1"]
    if extra:
        comments.append("splat axes u v, rest centre r, rest axes ru rv, crease lines l0 l1")
    PlyData([element], text=False, byte_order="<", comments=comments).write(str(path))


def read_surfels(path: str | Path) -> dict[str, np.ndarray]:
    """Read a surfel PLY back: position (k, 3), normal (k, 3), radius, sheet, kind, and those
    :data:`SPLAT_FIELDS` the file has (clip as (k, 2, 3))."""
    vertex = PlyData.read(str(path))["vertex"].data
    out = {
        "position": np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(float),
        "normal": np.stack([vertex["nx"], vertex["ny"], vertex["nz"]], axis=1).astype(float),
        "radius": np.asarray(vertex["radius"], float),
        "sheet": np.asarray(vertex["sheet"], np.int32),
        "kind": np.asarray(vertex["kind"], np.int8),
    }
    present = set(vertex.dtype.names)
    for key, names in SPLAT_FIELDS.items():
        if set(names) <= present:
            columns = np.stack([vertex[name] for name in names], axis=1).astype(float)
            out[key] = columns.reshape(-1, 2, 3) if key == "clip" else columns
    return out
