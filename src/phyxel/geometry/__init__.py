"""Geometry of solids in their body frame: primitives, closed meshes, sheets, signed distance.

See :mod:`phyxel.geometry.shapes` (the :class:`Shape` interface and primitives) and
:mod:`phyxel.geometry.mesh` (loading, validation and repair of triangle meshes).
"""

from phyxel.geometry.mesh import MeshShape, load_mesh, segment_sheets
from phyxel.geometry.shapes import (
    BoxShape,
    CylinderShape,
    GeometryError,
    Shape,
    SheetInfo,
    SphereShape,
    make_shape,
)

__all__ = [
    "BoxShape",
    "CylinderShape",
    "GeometryError",
    "MeshShape",
    "Shape",
    "SheetInfo",
    "SphereShape",
    "load_mesh",
    "make_shape",
    "segment_sheets",
]
