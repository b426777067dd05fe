"""The ``[[constraints]]`` array: fixed and moving nodes of a body, selected by a region.
"""

from typing import Literal

from pydantic import Field, model_validator
from pydantic_core import PydanticCustomError

from phyxel.scene.values import Vec3, _issues, _show, _Strict


class Region(_Strict):
    """Axis-aligned box in world space at t = 0 [m]."""

    min: Vec3 = Field(description="Lower corner [m].")
    max: Vec3 = Field(description="Upper corner [m], greater than `min` in every component.")

    @model_validator(mode="after")
    def _ordered(self) -> "Region":
        if not all(lo < hi for lo, hi in zip(self.min, self.max, strict=True)):
            raise PydanticCustomError(
                "scene_region",
                "min must be less than max in every component, got min = {lo}, max = {hi}",
                {"lo": _show(self.min), "hi": _show(self.max)},
            )
        return self


class Constraint(_Strict):
    """Prescribed motion of the nodes of one body that lie inside `region` at t = 0.

    ``fixed`` holds them in place; ``moving`` moves them rigidly with `velocity` plus a
    rotation at `angular_velocity` about `center`.
    """

    kind: Literal["fixed", "moving"] = Field(description="fixed | moving.")
    body: str = Field(description="Name of the constrained body.")
    region: Region = Field(description="Box selecting the constrained nodes at t = 0 [m].")
    velocity: Vec3 = Field((0.0, 0.0, 0.0), description="moving: linear velocity [m/s].")
    angular_velocity: Vec3 = Field(
        (0.0, 0.0, 0.0), description="moving: angular velocity about `center` [rad/s]."
    )
    center: Vec3 = Field((0.0, 0.0, 0.0), description="moving: centre of rotation [m].")

    @model_validator(mode="after")
    def _fixed_does_not_move(self) -> "Constraint":
        if self.kind == "fixed":
            moving = [
                ((key,), f'a fixed constraint cannot have a non-zero {key}; use kind = "moving"')
                for key in ("velocity", "angular_velocity")
                if any(component != 0.0 for component in getattr(self, key))
            ]
            if moving:
                raise _issues(*moving)
        return self
