"""The ``[render]`` table: image size, camera, lights and look of rendered frames.
"""

import math
from typing import Annotated

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from phyxel.scene.values import Color, NonNegative, Positive, Vec3, _issues, _Range, _show, _Strict


class Camera(_Strict):
    """Pinhole camera looking from `position` at `look_at`, y up."""

    position: Vec3 = Field(description="Eye position [m].")
    look_at: Vec3 = Field(description="Point looked at [m], different from `position`.")
    fov: Annotated[float, _Range(lo=0, hi=180, lo_open=True, hi_open=True)] = Field(
        40.0, description="Vertical field of view [degrees], in (0, 180)."
    )

    @model_validator(mode="after")
    def _looks_somewhere(self) -> "Camera":
        if self.position == self.look_at:
            raise _issues((("look_at",), "look_at must differ from the camera position"))
        return self


class Light(_Strict):
    """A directional light (the sun, a far lamp), lighting the scene from `direction`."""

    direction: Vec3 = Field(
        description="Direction from the scene towards the light (non-zero; need not be unit)."
    )
    color: Color = Field((1.0, 1.0, 1.0), description="Linear RGB, each in [0, 1].")
    intensity: NonNegative = Field(1.0, description="Multiplies `color`, >= 0.")
    shadows: bool = Field(True, description="Casts shadows (on the bodies and the ground).")

    @field_validator("direction")
    @classmethod
    def _nonzero_direction(cls, direction: tuple[float, float, float]):
        if not math.sqrt(sum(c * c for c in direction)) > 1e-12:
            raise PydanticCustomError(
                "scene_direction", "direction must be non-zero, got {got}",
                {"got": _show(direction)},
            )
        return direction


class RenderSettings(_Strict):
    """Image size, background, camera, lights and look of rendered frames."""

    width: Annotated[int, _Range(lo=0, lo_open=True)] = Field(
        960, description="Image width [pixels] (> 0)."
    )
    height: Annotated[int, _Range(lo=0, lo_open=True)] = Field(
        540, description="Image height [pixels] (> 0)."
    )
    background: Color = Field((1.0, 1.0, 1.0), description="Linear RGB, each in [0, 1].")
    camera: Camera | None = Field(
        None, description="Camera; absent = framed automatically around the bodies at frame 0 "
        "and the ground below them."
    )
    lights: list[Light] | None = Field(
        None, description="[[render.lights]] array; absent = a key light with shadows from "
        "above left of the camera and a fill light from the right."
    )
    ground: bool = Field(
        True, description="Draw a ground plane: the first plane obstacle, else a horizontal "
        "plane under the bodies at frame 0."
    )
    ground_color: Color = Field((0.62, 0.62, 0.6), description="Linear RGB, each in [0, 1].")
    supersampling: Annotated[int, _Range(lo=1, hi=4)] = Field(
        2, description="Samples per pixel along each axis (antialiasing), in [1, 4]."
    )
    bump_amplitude: NonNegative = Field(
        0.5, description="Roughness of fracture faces: typical slope of the 3D-noise bumps "
        "that tilt their normals, >= 0; 0 = smooth."
    )
    bump_scale: Positive = Field(
        0.01, description="Feature size of the fracture-face bumps [m] (> 0)."
    )
