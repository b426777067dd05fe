"""The ``[[obstacles]]`` array: planes, spheres and boxes, static or moving.
"""

import math
from typing import Annotated, Literal

from pydantic import Field, field_validator
from pydantic_core import PydanticCustomError

from phyxel.scene.values import NonNegative, Positive, PositiveVec3, Vec3, _show, _Strict


class _Moving(_Strict):
    """Prescribed (kinematic) motion of an obstacle: it moves at `velocity` until
    `stop_time`, then stays where it is."""

    velocity: Vec3 = Field(
        (0.0, 0.0, 0.0),
        description="Velocity [m/s] of the obstacle's prescribed motion (a projectile, a "
        "press); 0 = static.",
    )
    stop_time: NonNegative | None = Field(
        None, description="Time [s] at which a moving obstacle stops (>= 0); absent = never."
    )


class PlaneObstacle(_Moving):
    """Infinite plane; the solid side is opposite the normal."""

    kind: Literal["plane"] = "plane"
    point: Vec3 = Field((0.0, 0.0, 0.0), description="A point on the plane [m].")
    normal: Vec3 = Field(
        (0.0, 1.0, 0.0), description="Normal pointing into free space (non-zero; stored unit)."
    )
    friction: NonNegative = Field(0.5, description="Coulomb friction coefficient, >= 0.")

    @field_validator("normal")
    @classmethod
    def _unit_normal(cls, normal: tuple[float, float, float]) -> tuple[float, float, float]:
        length = math.sqrt(sum(component * component for component in normal))
        if not length > 1e-12:
            raise PydanticCustomError(
                "scene_normal", "normal must be non-zero, got {got}", {"got": _show(normal)}
            )
        return (normal[0] / length, normal[1] / length, normal[2] / length)


class SphereObstacle(_Moving):
    """Solid sphere, static or moving (a projectile: `velocity`)."""

    kind: Literal["sphere"] = "sphere"
    center: Vec3 = Field(description="Centre [m].")
    radius: Positive = Field(description="Radius [m] (> 0).")
    friction: NonNegative = Field(0.5, description="Coulomb friction coefficient, >= 0.")


class BoxObstacle(_Moving):
    """Solid axis-aligned box, static or moving (a press: `velocity`, `stop_time`)."""

    kind: Literal["box"] = "box"
    center: Vec3 = Field(description="Centre [m].")
    size: PositiveVec3 = Field(description="Edge lengths along x, y, z [m], each > 0.")
    friction: NonNegative = Field(0.5, description="Coulomb friction coefficient, >= 0.")


Obstacle = Annotated[PlaneObstacle | SphereObstacle | BoxObstacle, Field(discriminator="kind")]
"""A collider, chosen by ``kind``: plane | sphere | box; static or moving."""
