"""Body shapes: the primitives (box, sphere, cylinder, pierced cube) and meshes from files.
"""

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from phyxel.scene.values import Positive, PositiveVec3, _Range, _show, _Strict

MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off")
"""Mesh file extensions a :class:`MeshShape` accepts (compared case-insensitively)."""


class BoxShape(_Strict):
    """Axis-aligned box centred on the body position (before rotation)."""

    kind: Literal["box"] = "box"
    size: PositiveVec3 = Field(description="Edge lengths along x, y, z [m], each > 0.")


class SphereShape(_Strict):
    """Sphere centred on the body position."""

    kind: Literal["sphere"] = "sphere"
    radius: Positive = Field(description="Radius [m] (> 0).")


class CylinderShape(_Strict):
    """Solid cylinder centred on the body position, axis along y."""

    kind: Literal["cylinder"] = "cylinder"
    radius: Positive = Field(description="Radius [m] (> 0).")
    height: Positive = Field(description="Height along y [m] (> 0).")


class PiercedCubeShape(_Strict):
    """Cube hollowed by a central spherical cavity and pierced along x, y and z by round
    tunnels that open into it: a procedural hollow sculpture."""

    kind: Literal["pierced_cube"] = "pierced_cube"
    size: Positive = Field(description="Edge length [m] (> 0).")
    cavity: Annotated[float, _Range(lo=0, hi=0.5, lo_open=True, hi_open=True)] = Field(
        0.42, description="Radius of the central cavity as a fraction of the edge, in (0, 0.5)."
    )
    tunnel: Annotated[float, _Range(lo=0, hi=0.5, lo_open=True, hi_open=True)] = Field(
        0.25, description="Radius of the tunnels as a fraction of the edge, in (0, 0.5), "
        "less than `cavity`."
    )

    @model_validator(mode="after")
    def _tunnels_open_into_cavity(self) -> "PiercedCubeShape":
        if not self.tunnel < self.cavity:
            raise PydanticCustomError(
                "scene_pierced_cube",
                "tunnel must be less than cavity (the tunnels open into the cavity), got "
                "tunnel = {tunnel}, cavity = {cavity}",
                {"tunnel": _show(self.tunnel), "cavity": _show(self.cavity)},
            )
        return self


Primitive = Annotated[BoxShape | SphereShape | CylinderShape | PiercedCubeShape,
                      Field(discriminator="kind")]
"""A shape that needs no file: box | sphere | cylinder | pierced_cube."""


class MeshFallback(_Strict):
    """What a body is made of when its mesh file is missing."""

    shape: Primitive = Field(description="The stand-in shape: box | sphere | cylinder | "
                             "pierced_cube.")
    resolution: Annotated[float, _Range(lo=1, hi=9)] | None = Field(
        None, description="Octree level for the stand-in, in [1, 9]; absent = the body's."
    )


class MeshShape(_Strict):
    """Closed triangle mesh from a file, scaled, with its bounding-box centre at the body
    position (and rotated about it)."""

    kind: Literal["mesh"] = "mesh"
    path: str = Field(
        description="Mesh file (.obj, .ply, .stl or .off), relative to the scene file's "
        "directory unless absolute."
    )
    scale: Positive = Field(1.0, description="Uniform scale applied to the file's coordinates.")
    fallback: MeshFallback | None = Field(
        None, description="Stand-in used (with a warning) when the file does not exist, e.g. "
        "for scenes that use ../shared/data/meshes/; absent = a missing file is an error."
    )

    @field_validator("path")
    @classmethod
    def _known_extension(cls, path: str) -> str:
        suffix = Path(path).suffix.lower()
        if suffix not in MESH_EXTENSIONS:
            raise PydanticCustomError(
                "scene_mesh_extension",
                "mesh file must end in .obj, .ply, .stl or .off (any case), got {got}",
                {"got": _show(path)},
            )
        return path

    def resolved_path(self, base_dir: str | Path) -> Path:
        """The mesh file as an absolute path, ``path`` taken relative to ``base_dir``."""
        return (Path(base_dir) / Path(self.path).expanduser()).resolve()


Shape = Annotated[BoxShape | SphereShape | CylinderShape | PiercedCubeShape | MeshShape,
                  Field(discriminator="kind")]
"""A body's rest shape, chosen by ``kind``: box | sphere | cylinder | pierced_cube | mesh."""
