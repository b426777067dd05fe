"""Procedural solids built as closed meshes: a pierced, hollow cube.

The paper's Figure 1 explodes a hollow stone sculpture. Where the shared holey-sculpture mesh
is not at hand, :func:`pierced_cube` gives a solid of the same character — hollow inside,
pierced by holes, with creases where the holes meet the faces — from constructive solid
geometry: a cube minus a central sphere and three orthogonal cylinders, computed by trimesh's
boolean operations on the ``manifold3d`` engine.
"""

from __future__ import annotations

import numpy as np
import trimesh

from phyxel.geometry.mesh import MeshShape
from phyxel.geometry.shapes import GeometryError

__all__ = ["pierced_cube"]

SPHERE_SUBDIVISIONS = 4
"""Icosphere refinement of the cavity (5120 faces)."""

CYLINDER_SECTIONS = 64
"""Facets around each tunnel."""


def pierced_cube(size: float, cavity: float, tunnel: float) -> MeshShape:
    """A cube of edge ``size`` [m] centred at the origin, hollowed by a sphere of radius
    ``cavity · size`` and pierced along x, y and z by round tunnels of radius ``tunnel · size``.

    Needs ``0 < tunnel < cavity < 0.5``: the tunnels open into the cavity and the cavity
    stays inside the cube.
    """
    if not 0.0 < tunnel < cavity < 0.5:
        raise GeometryError(
            f"pierced cube needs 0 < tunnel < cavity < 0.5 (fractions of the edge), got "
            f"tunnel = {tunnel}, cavity = {cavity}"
        )
    cube = trimesh.creation.box(extents=(size, size, size))
    sphere = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=cavity * size)
    tunnels = []
    for axis in np.eye(3):
        turn = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis)
        tunnels.append(trimesh.creation.cylinder(radius=tunnel * size, height=2.0 * size,
                                                 sections=CYLINDER_SECTIONS, transform=turn))
    solid = trimesh.boolean.difference([cube, sphere, *tunnels], engine="manifold")
    return MeshShape(solid.vertices, solid.faces, name="pierced cube")
