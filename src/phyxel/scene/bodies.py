"""The ``[[bodies]]`` array: one solid each, a shape filled with one material.
"""

from typing import Annotated

from pydantic import Field, field_validator

from phyxel.scene.control import PaintedCrack, Prescore, ThresholdTexture
from phyxel.scene.shapes import Shape
from phyxel.scene.values import Vec3, _non_empty_text, _Range, _Strict


class Body(_Strict):
    """One solid: a shape filled with one material, placed and set in motion at t = 0."""

    name: str = Field(description="Unique name, used by constraints and in outputs.")
    material: str = Field(description="Key of the material in [materials].")
    shape: Shape = Field(description="Rest shape: box | sphere | cylinder | pierced_cube | mesh.")
    position: Vec3 = Field((0.0, 0.0, 0.0), description="Position of the shape's origin [m].")
    rotation: Vec3 = Field((0.0, 0.0, 0.0), description="Rotation as XYZ Euler angles [degrees].")
    velocity: Vec3 = Field((0.0, 0.0, 0.0), description="Initial linear velocity [m/s].")
    angular_velocity: Vec3 = Field(
        (0.0, 0.0, 0.0),
        description="Initial angular velocity about the body's centre of mass [rad/s].",
    )
    resolution: Annotated[float, _Range(lo=1, hi=9)] = Field(
        5,
        description="Octree level of the volume sampling, in [1, 9] (about 2^level nodes "
        "across the bounding box; fractional levels such as 5.5 give sizes in between).",
    )
    surfels: Annotated[int, _Range(lo=100, hi=5_000_000)] = Field(
        20000, description="Target number of boundary surfels, in [100, 5000000]."
    )
    threshold_texture: ThresholdTexture | None = Field(
        None, description="Volumetric modulation of the fracture threshold: noise | veins | "
        "voxels; absent = uniform."
    )
    painted_cracks: list[PaintedCrack] = Field(
        default=[], description="[[bodies.painted_cracks]] array: cracks painted on the surface."
    )
    prescoring: list[Prescore] = Field(
        default=[], description="[[bodies.prescoring]] array: level sets that cracks follow."
    )

    @field_validator("name", "material")
    @classmethod
    def _not_empty(cls, value: str) -> str:
        return _non_empty_text(value)
