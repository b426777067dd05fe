"""Fracture control (Pauly et al. 2005, §5 "Control"): threshold textures, painted cracks,
pre-scoring and pre-cut notches.

Positions of textures, painted cracks and pre-scoring level sets are in body coordinates:
the shape's own frame, before the body's rotation and position. Notches are in rest space.
"""

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from phyxel.scene.constraints import Region
from phyxel.scene.obstacles import PlaneObstacle
from phyxel.scene.shapes import MeshShape
from phyxel.scene.values import (
    NonNegative,
    Positive,
    UnitInterval,
    Vec3,
    _issues,
    _Range,
    _show,
    _Strict,
)


def _unit(vector: tuple[float, float, float], key: str = "normal") -> tuple[float, float, float]:
    length = math.sqrt(sum(component * component for component in vector))
    if not length > 1e-12:
        raise PydanticCustomError(
            "scene_normal", "{key} must be non-zero, got {got}", {"key": key, "got": _show(vector)}
        )
    return (vector[0] / length, vector[1] / length, vector[2] / length)


def _unit_normal(cls, normal):
    return _unit(normal, "normal")


def _unit_direction(cls, direction):
    return _unit(direction, "direction")


Octaves = Annotated[int, _Range(lo=1, hi=8)]
Seed = Annotated[int, _Range(lo=0)]
Amplitude = Annotated[float, _Range(lo=0, hi=1, hi_open=True)]


class NoiseTexture(_Strict):
    """Fractal gradient noise (Perlin 2002, a sum of `octaves` octaves of lacunarity 2 and
    gain ½): the threshold is multiplied by 1 + `amplitude` · n(x / `scale`), n in [−1, 1]."""

    kind: Literal["noise"] = "noise"
    scale: Positive = Field(description="Feature size of the first octave [m] (> 0).")
    octaves: Octaves = Field(4, description="Number of octaves, in [1, 8].")
    amplitude: Amplitude = Field(
        0.3, description="Relative modulation of the threshold, in [0, 1) (it stays > 0)."
    )
    seed: Seed = Field(0, description="Seed of the noise's permutation table, >= 0.")


class VeinTexture(_Strict):
    """Marble-like veins: weak sheets, the planes x · `direction` = `offset` + k `spacing`
    bent by fractal noise (phase turbulence, Perlin 1985). At distance s from a vein the
    threshold is multiplied by 1 − `depth` · exp(−(s / `width`)²)."""

    kind: Literal["veins"] = "veins"
    direction: Vec3 = Field(description="Normal of the undisturbed vein planes (non-zero).")
    spacing: Positive = Field(description="Distance between neighbouring veins [m] (> 0).")
    width: Positive = Field(description="Half-width of a vein [m] (> 0).")
    depth: Amplitude = Field(
        0.5, description="Relative weakening at a vein's centre, in [0, 1)."
    )
    offset: float = Field(0.0, description="Position of one vein along `direction` [m].")
    turbulence: NonNegative = Field(
        0.0, description="How far the veins meander, in vein spacings, >= 0; 0 = flat planes."
    )
    scale: Positive = Field(0.1, description="Feature size of the meander noise [m] (> 0).")
    octaves: Octaves = Field(3, description="Octaves of the meander noise, in [1, 8].")
    seed: Seed = Field(0, description="Seed of the meander noise, >= 0.")

    _unit_direction = field_validator("direction")(_unit_direction)


class VoxelTexture(_Strict):
    """A regular grid of threshold factors from a `.npy` file, shape (nx, ny, nz), each >= 2,
    values > 0 (inf allowed: unbreakable). Value [i, j, k] sits at `min` + (i, j, k) ·
    (`max` − `min`) / (n − 1); in between trilinear, outside the bounds the nearest value."""

    kind: Literal["voxels"] = "voxels"
    path: str = Field(description="The .npy file, relative to the scene file's directory.")
    min: Vec3 = Field(description="Body coordinates of value [0, 0, 0] [m].")
    max: Vec3 = Field(description="Body coordinates of the last value [m], > `min` in each "
                      "component.")

    @field_validator("path")
    @classmethod
    def _npy(cls, path: str) -> str:
        if Path(path).suffix.lower() != ".npy":
            raise PydanticCustomError(
                "scene_npy", "voxel file must end in .npy, got {got}", {"got": _show(path)}
            )
        return path

    _ordered = model_validator(mode="after")(lambda self: Region._ordered(self))


ThresholdTexture = Annotated[
    NoiseTexture | VeinTexture | VoxelTexture, Field(discriminator="kind")
]
"""A volumetric modulation of a body's fracture threshold: noise | veins | voxels."""


class PaintedPlane(_Strict):
    """The curve where a plane cuts the body surface."""

    point: Vec3 = Field(description="A point on the plane, body coordinates [m].")
    normal: Vec3 = Field(description="Normal of the plane (non-zero; stored unit).")

    _unit_normal = field_validator("normal")(_unit_normal)


class PaintedPath(_Strict):
    """A path on the surface between two surface points (the chord projected onto it)."""

    start: Vec3 = Field(description="First point, body coordinates [m].")
    end: Vec3 = Field(description="Last point, body coordinates [m].")


class PaintedCrack(_Strict):
    """A crack painted on the body surface (Pauly et al. 2005, §5 "Control"): one of
    `points`, `plane` or `path`. Where the stress across the curve (normal to the plane of
    the curve's tangent and the inward surface normal) exceeds `threshold`, a crack starts
    in that plane, pointing into the material, and grows with history `history`."""

    points: list[Vec3] | None = Field(
        None, description="Polyline, body coordinates [m], at least 2 points; projected onto "
        "the surface."
    )
    plane: PaintedPlane | None = Field(None, description="{ point, normal }: plane ∩ surface.")
    path: PaintedPath | None = Field(None, description="{ start, end }: a surface path.")
    threshold: Positive = Field(description="Stress across the curve that starts a crack "
                                "here, and that keeps it growing [Pa] (> 0).")
    history: UnitInterval | None = Field(
        None, description="γ of the cracks started here, in [0, 1]; absent = the material's "
        "propagation_history."
    )

    @model_validator(mode="after")
    def _one_curve(self) -> "PaintedCrack":
        given = [key for key in ("points", "plane", "path") if getattr(self, key) is not None]
        if len(given) != 1:
            raise PydanticCustomError(
                "scene_painted",
                "give exactly one of points, plane, path; got {got}",
                {"got": ", ".join(given) if given else "none"},
            )
        if self.points is not None and len(self.points) < 2:
            raise _issues((("points",), "a painted polyline needs at least 2 points"))
        return self


class _ScoreBand(_Strict):
    """What every pre-scoring level set has: how strongly, and how near it, the stress is
    modified."""

    strength: NonNegative = Field(
        2.0, description="k: the stress normal to the level set is amplified by 1 + k on it, >= 0."
    )
    width: Positive = Field(description="Half-width of the band where the stress is modified [m].")


class PlaneScore(_ScoreBand):
    """Pre-scoring level set: a plane."""

    kind: Literal["plane"] = "plane"
    point: Vec3 = Field(description="A point on the plane, body coordinates [m].")
    normal: Vec3 = Field(description="Normal of the plane (non-zero; stored unit).")

    _unit_normal = field_validator("normal")(_unit_normal)


class SphereScore(_ScoreBand):
    """Pre-scoring level set: a sphere."""

    kind: Literal["sphere"] = "sphere"
    center: Vec3 = Field(description="Centre, body coordinates [m].")
    radius: Positive = Field(description="Radius [m] (> 0).")


class MeshScore(_ScoreBand):
    """Pre-scoring level set: a closed mesh's surface (its signed distance)."""

    kind: Literal["mesh"] = "mesh"
    path: str = Field(description="Closed mesh (.obj, .ply, .stl or .off), relative to the "
                      "scene file's directory.")
    scale: Positive = Field(1.0, description="Uniform scale of the file's coordinates.")
    position: Vec3 = Field((0.0, 0.0, 0.0), description="Where the mesh's bounding-box centre "
                           "goes, body coordinates [m].")

    _known_extension = field_validator("path")(MeshShape._known_extension.__func__)

    def resolved_path(self, base_dir: str | Path) -> Path:
        return (Path(base_dir) / Path(self.path).expanduser()).resolve()


Prescore = Annotated[PlaneScore | SphereScore | MeshScore, Field(discriminator="kind")]
"""An embedded level set that cracks follow (Molino et al. 2004): plane | sphere | mesh."""



class Notch(_Strict):
    """A pre-cut crack: the disc of `radius` about `center` in the plane of `normal`, cut
    into the body where it lies inside it. Its front (the disc's rim inside the body) is a
    crack front like any other and grows when the stress there exceeds the threshold; a
    centre on the surface gives the classic semicircular surface notch."""

    body: str = Field(description="Name of the notched body.")
    center: Vec3 = Field(description="Centre of the notch disc in rest space [m].")
    normal: Vec3 = Field(description="Normal of the notch plane (non-zero; stored unit).")
    radius: Positive = Field(description="Radius of the notch disc [m] (> 0).")

    _unit_normal = field_validator("normal")(PlaneObstacle._unit_normal.__func__)
