"""The scene format: strict pydantic models, TOML loading, clear errors.

A scene file is TOML in SI units with y up (see DESIGN.md, "Scene format"). It is validated
once, at load, into frozen models; only the builder turns these into arrays. Everything the
user can get wrong raises :class:`SceneError`, whose message names the source, the key path in
TOML terms (``materials.glass.poisson``, ``bodies[0].shape.radius``) and what is allowed, one
problem per line::

    scenes/bar.toml: materials.glass.poisson: Poisson ratio must be in (-1, 0.5), got 0.5
    scenes/bar.toml: materials.glass: unknown key 'densty'; did you mean 'density'?

Unknown keys are errors, numbers must be finite (``fracture_threshold`` may be ``inf``),
integers are not silently made from floats, and relative paths (meshes, the output directory)
are relative to the directory of the scene file. Meshes are only checked for existence and
extension here; :mod:`phyxel.geometry` loads them.
"""

import difflib
import json
import math
import re
import tomllib
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError, core_schema

__all__ = [
    "MESH_EXTENSIONS",
    "Body",
    "BoxObstacle",
    "BoxShape",
    "Camera",
    "Constraint",
    "CylinderShape",
    "ExplosionForce",
    "Force",
    "Light",
    "Material",
    "MeshFallback",
    "MeshScore",
    "PiercedCubeShape",
    "MeshShape",
    "NoiseTexture",
    "Obstacle",
    "OutputSettings",
    "PaintedCrack",
    "PaintedPath",
    "PaintedPlane",
    "PlaneObstacle",
    "PlaneScore",
    "Region",
    "RenderSettings",
    "Scene",
    "SceneError",
    "Shape",
    "SimulationSettings",
    "SphereObstacle",
    "SphereScore",
    "SphereShape",
    "VeinTexture",
    "VoxelTexture",
    "load_scene",
]

MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off")
"""Mesh file extensions a :class:`MeshShape` accepts (compared case-insensitively)."""


class SceneError(Exception):
    """A mistake in a scene: bad TOML, a missing file, or a value that fails validation.

    ``source`` is the scene file path (or ``"<scene>"``); ``issues`` is a list of
    ``(where, message)`` pairs, ``where`` being a TOML key path such as ``bodies[0].shape``,
    ``"top level"``, or a ``line L, column C`` position. ``str(error)`` has one issue per line.
    """

    def __init__(self, source: str, issues: list[tuple[str, str]]):
        self.source = source
        self.issues = list(dict.fromkeys(issues))
        super().__init__(
            "\n".join(
                f"{source}: {where}: {message}" if where else f"{source}: {message}"
                for where, message in self.issues
            )
        )


# ---------------------------------------------------------------------------------------------
# value types


def _show(value: Any) -> str:
    """A value as the user wrote it, in TOML spelling, kept short."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, dict):
        return "a table"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(_show(item) for item in value) + "]"
    else:
        text = str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(value: float) -> str:
    return repr(value) if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class _Range:
    """Annotation: the number must lie in an interval; the error states the interval.

    Written as ``(lo, hi]`` style intervals rather than separate ``gt``/``le`` checks so the
    message always shows the whole allowed range. NaN fails every range.
    """

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    label: str = ""

    def allowed(self) -> str:
        if self.lo is not None and self.hi is not None:
            left = "(" if self.lo_open else "["
            right = ")" if self.hi_open else "]"
            return f"in {left}{_number(self.lo)}, {_number(self.hi)}{right}"
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {_number(self.lo)}"
        return f"{'<' if self.hi_open else '<='} {_number(self.hi)}"

    def check(self, value: float) -> float:
        ok = True
        if self.lo is not None:
            ok = value > self.lo if self.lo_open else value >= self.lo
        if ok and self.hi is not None:
            ok = value < self.hi if self.hi_open else value <= self.hi
        if not ok:
            raise PydanticCustomError(
                "scene_out_of_range",
                f"{self.label} must be {{allowed}}, got {{got}}".lstrip(),
                {"allowed": self.allowed(), "got": _show(value)},
            )
        return value

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> Any:
        return core_schema.no_info_after_validator_function(self.check, handler(source))

    def __get_pydantic_json_schema__(self, schema: Any, handler: Any) -> Any:
        result = handler(schema)
        if self.lo is not None:
            result["exclusiveMinimum" if self.lo_open else "minimum"] = self.lo
        if self.hi is not None:
            result["exclusiveMaximum" if self.hi_open else "maximum"] = self.hi
        return result


def _three(value: Any) -> Any:
    if not isinstance(value, list | tuple):
        raise PydanticCustomError(
            "scene_vector", "expected 3 numbers, got {got}", {"got": _show(value)}
        )
    if len(value) != 3:
        raise PydanticCustomError(
            "scene_vector",
            "expected 3 numbers, got {count}: {got}",
            {"count": len(value), "got": _show(value)},
        )
    return tuple(value)


def _infinity_word(value: Any) -> Any:
    if isinstance(value, str) and value.strip().lower() in ("inf", "+inf", "infinity"):
        return math.inf
    return value


def _non_empty_text(value: str) -> str:
    if not value.strip():
        raise PydanticCustomError("scene_empty", "must not be empty")
    return value


Positive = Annotated[float, _Range(lo=0, lo_open=True)]
NonNegative = Annotated[float, _Range(lo=0)]
UnitInterval = Annotated[float, _Range(lo=0, hi=1)]

Vec3 = Annotated[tuple[float, float, float], BeforeValidator(_three)]
"""Three finite floats (a TOML array of 3 numbers)."""
PositiveVec3 = Annotated[tuple[Positive, Positive, Positive], BeforeValidator(_three)]
"""Three finite floats, each > 0."""
Color = Annotated[tuple[UnitInterval, UnitInterval, UnitInterval], BeforeValidator(_three)]
"""Linear RGB, each channel in [0, 1]."""


class _Strict(BaseModel):
    """Base of every scene model: unknown keys rejected, immutable, finite floats, no coercion."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


def _issues(*issues: tuple[tuple[str | int, ...], str]) -> PydanticCustomError:
    """One validation error carrying several problems, each at a location below the raiser."""
    return PydanticCustomError(
        "scene_issues",
        "{summary}",
        {"summary": "; ".join(message for _, message in issues), "issues": list(issues)},
    )


# ---------------------------------------------------------------------------------------------
# simulation and materials


class SimulationSettings(_Strict):
    """Global settings of a run: output frames, time step safety, gravity, randomness."""

    frames: Annotated[int, _Range(lo=0, lo_open=True)] = Field(
        60, description="Number of output frames (> 0)."
    )
    fps: Annotated[float, _Range(lo=0, lo_open=True)] = Field(
        30.0, description="Output frames per second [1/s] (> 0)."
    )
    cfl: Annotated[float, _Range(lo=0, hi=1, lo_open=True)] = Field(
        0.4,
        description="Time step as a fraction of the stable leap-frog step, which phyxel "
        "measures on the discretised operator (2/ω_max), in (0, 1]; never set dt by hand.",
    )
    gravity: Vec3 = Field((0.0, -9.81, 0.0), description="Gravitational acceleration [m/s²].")
    seed: Annotated[int, _Range(lo=0)] = Field(
        0, description="Seed of every random choice (sampling jitter), >= 0."
    )
    crack_samples: Annotated[int, _Range(lo=0)] = Field(
        16,
        description="Random surface and interior points per step where the stress is tested "
        "for crack initiation, besides every node (Pauly et al. 2005, §3.2), >= 0.",
    )
    contact_friction: NonNegative = Field(
        0.5,
        description="Coulomb friction coefficient between parts that touch (fragments, "
        "bodies), >= 0.",
    )
    self_contact: bool = Field(
        False,
        description="Also let far-apart parts of one connected piece collide (a bar folded "
        "onto itself); costs a contact search every step even for a single piece.",
    )
    rigid_fragment_nodes: Annotated[int, _Range(lo=0)] = Field(
        8,
        description="Pieces with fewer nodes than this move as rigid bodies (Pauly et al. "
        "2005, §6), >= 0; 0 = never.",
    )
    stabilization: Annotated[float, _Range(lo=0)] = Field(
        0.1,
        description="Strength of the zero-energy-mode (hourglass) stabilization, >= 0, "
        "dimensionless: the penalty on the non-affine displacement u_j - u_i - G_i X_ij as a "
        "fraction of the elastic stiffness (Ganzenmüller 2015). 0 turns it off.",
    )
    resample_omega: Annotated[float, _Range(lo=0)] = Field(
        0.0,
        description="Ω_min of dynamic resampling (Pauly et al. 2005, §4; the paper uses 10): a "
        "node whose normalised weight sum Ω falls below it (and below its initial Ω) gets new "
        "nodes in its support, >= 0; 0 (the default) turns resampling off.",
    )
    resample_min_radius: Annotated[float, _Range(lo=0, hi=1, lo_open=True)] = Field(
        0.85,
        description="Smallest support radius resampling gives a node, as a fraction of the "
        "body's smallest initial support radius, in (0, 1]; raised to 1.25 × cfl so the time "
        "step stays stable.",
    )


class Material(_Strict):
    """Elastic, plastic and fracture parameters of one material (Pauly et al. 2005, §2–3)."""

    density: Positive = Field(description="Mass density ρ [kg/m³] (> 0).")
    young: Positive = Field(description="Young's modulus E [Pa] (> 0).")
    poisson: Annotated[
        float, _Range(lo=-1, hi=0.5, lo_open=True, hi_open=True, label="Poisson ratio")
    ] = Field(description="Poisson ratio ν, dimensionless, in (-1, 0.5).")
    volume_stiffness: NonNegative = Field(
        0.0, description="Volume-conservation stiffness k_v [Pa] on (det F - 1)², >= 0."
    )
    damping: NonNegative = Field(
        0.0, description="Kelvin–Voigt (strain-rate) damping time [s], >= 0; 0 = undamped."
    )
    plastic_yield: NonNegative = Field(
        0.0, description="Elastic limit (Frobenius norm of elastic strain), >= 0; 0 = elastic."
    )
    plastic_creep: NonNegative = Field(
        0.0, description="Rate at which strain beyond the yield becomes plastic [1/s], >= 0."
    )
    plastic_max: NonNegative = Field(
        0.0, description="Largest norm of the plastic strain, dimensionless, >= 0; 0 = no cap."
    )
    fracture_threshold: Annotated[
        float,
        BeforeValidator(_infinity_word),
        _Range(lo=0, lo_open=True, label="fracture threshold"),
    ] = Field(
        math.inf,
        allow_inf_nan=True,
        description="Tensile principal stress that starts a crack [Pa], > 0; inf (or the "
        'string "inf") = never breaks.',
    )
    crack_speed: NonNegative | None = Field(
        None,
        description="Crack propagation factor α [m/(Pa·s)] in d = α λ (v × t), >= 0; absent = "
        "a crack at the threshold stress runs at half the Rayleigh wave speed.",
    )
    propagation_history: UnitInterval = Field(
        0.0, description="Weight γ of the previous propagation direction, in [0, 1]."
    )
    rereference_strain: Annotated[
        float,
        BeforeValidator(_infinity_word),
        _Range(lo=0, lo_open=True, label="re-reference strain"),
    ] = Field(
        math.inf,
        allow_inf_nan=True,
        description="Norm of the plastic strain flowed since a body's last re-reference at "
        "which a body of this material takes its current shape as its new rest shape (highly "
        "plastic materials, Pauly et al. 2005, §5; at most once in a quarter frame), "
        '> 0; inf (or "inf") = never. A body with cracks no longer re-references.',
    )
    ductile_strain: Annotated[
        float,
        BeforeValidator(_infinity_word),
        _Range(lo=0, lo_open=True, label="ductile strain"),
    ] = Field(
        math.inf,
        allow_inf_nan=True,
        description="Accumulated true (Hencky) strain norm that a re-referencing material "
        "can be drawn to before it tears: where it is exceeded the fracture threshold drops to "
        "the yield stress young × plastic_yield, so the drawing stress starts a crack, > 0; "
        'inf (or "inf") = never.',
    )
    color: Color = Field((0.75, 0.72, 0.68), description="Linear RGB albedo, each in [0, 1].")

    @property
    def lame_lambda(self) -> float:
        """First Lamé parameter λ = Eν / ((1 + ν)(1 - 2ν)) [Pa]."""
        nu = self.poisson
        return self.young * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @property
    def lame_mu(self) -> float:
        """Shear modulus μ = E / (2(1 + ν)) [Pa]."""
        return self.young / (2.0 * (1.0 + self.poisson))

    @property
    def wave_speed(self) -> float:
        """Pressure wave speed c = sqrt((λ + 2μ + k_v) / ρ) [m/s] used by the CFL step."""
        stiffness = self.lame_lambda + 2.0 * self.lame_mu + self.volume_stiffness
        return math.sqrt(stiffness / self.density)

    @property
    def rayleigh_speed(self) -> float:
        """Rayleigh surface wave speed c_R ≈ c_s (0.862 + 1.14 ν) / (1 + ν) [m/s] (Viktorov's
        approximation), the limiting speed of a running crack."""
        shear = math.sqrt(self.lame_mu / self.density)
        return shear * (0.862 + 1.14 * self.poisson) / (1.0 + self.poisson)

    @property
    def crack_speed_factor(self) -> float:
        """α [m/(Pa·s)]: ``crack_speed`` if given, else ½ c_R / threshold (0 if unbreakable)."""
        if self.crack_speed is not None:
            return self.crack_speed
        if not math.isfinite(self.fracture_threshold):
            return 0.0
        return 0.5 * self.rayleigh_speed / self.fracture_threshold


# ---------------------------------------------------------------------------------------------
# shapes and bodies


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


# ---------------------------------------------------------------------------------------------
# fracture control (Pauly et al. 2005, §5 "Control"): threshold textures, painted cracks,
# pre-scoring. Positions are in body coordinates: the shape's own frame, before the body's
# rotation and position.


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


# ---------------------------------------------------------------------------------------------
# constraints, obstacles, forces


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


class ExplosionForce(_Strict):
    """Radial velocity impulse given once, at `time`, to every node (Pauly et al. 2005, Fig. 1).

    A node at distance r from `center` gains ``strength · (1 - r / radius)`` (clamped at 0)
    along the direction away from the centre, or ``strength`` everywhere without a radius.
    """

    kind: Literal["explosion"] = "explosion"
    center: Vec3 = Field(description="Centre of the explosion [m].")
    strength: float = Field(
        description="Speed given at the centre, pointing away from it [m/s]; negative implodes."
    )
    radius: Positive | None = Field(
        None,
        description="Distance where the impulse has fallen linearly to 0 [m]; "
        "absent = same strength everywhere.",
    )
    time: NonNegative = Field(0.0, description="Simulation time of the impulse [s], >= 0.")


def _require_kind(value: Any) -> Any:
    if isinstance(value, dict) and "kind" not in value:
        raise PydanticCustomError(
            "scene_missing_kind", "required key 'kind' is missing; allowed kinds: explosion"
        )
    return value


Force = Annotated[ExplosionForce, BeforeValidator(_require_kind)]
"""An external force event, chosen by ``kind``: explosion (the only kind so far)."""


# ---------------------------------------------------------------------------------------------
# output and rendering


class OutputSettings(_Strict):
    """Where a run writes its directory and what goes in it."""

    directory: str | None = Field(
        None,
        description='Run directory, relative to the scene file; default "runs/<scene name>".',
    )
    nodes: bool = Field(True, description="Write frames/nodes_NNNN.npz for every frame.")

    def resolved_directory(self, base_dir: str | Path, scene_name: str = "scene") -> Path:
        """The run directory as an absolute path, taken relative to ``base_dir``."""
        directory = self.directory if self.directory is not None else f"runs/{scene_name}"
        return (Path(base_dir) / Path(directory).expanduser()).resolve()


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


# ---------------------------------------------------------------------------------------------
# the scene


def _did_you_mean(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _names(names: list[str]) -> str:
    return ", ".join(names) if names else "(none)"


PREVIEW_MIN_SURFELS = 2000
"""A preview keeps at least this many surfels per body (or all it had, if fewer)."""


class Scene(_Strict):
    """A whole scene file: simulation settings, materials, bodies and what acts on them.

    Build one with :meth:`from_toml`, :func:`load_scene` or :meth:`from_dict`; these raise
    :class:`SceneError`. ``base_dir`` (not a field) is the directory relative paths are
    resolved against: the scene file's directory.
    """

    name: str = Field(description="Scene name; names the default run directory.")
    simulation: SimulationSettings = Field(
        default_factory=SimulationSettings, description="[simulation] table."
    )
    materials: dict[str, Material] = Field(description="[materials.<name>] tables, at least one.")
    bodies: list[Body] = Field(description="[[bodies]] array, at least one.")
    constraints: list[Constraint] = Field(default=[], description="[[constraints]] array.")
    obstacles: list[Obstacle] = Field(default=[], description="[[obstacles]] array.")
    forces: list[Force] = Field(default=[], description="[[forces]] array.")
    notches: list[Notch] = Field(default=[], description="[[notches]] array (pre-cut cracks).")
    output: OutputSettings = Field(default_factory=OutputSettings, description="[output] table.")
    render: RenderSettings | None = Field(
        None, description="[render] table; absent = defaults with an automatic camera."
    )

    _base_dir: Path = PrivateAttr(default_factory=Path.cwd)

    @model_validator(mode="before")
    @classmethod
    def _default_output_directory(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("name"), str):
            output = data.get("output", {})
            if isinstance(output, dict) and "directory" not in output:
                data = {**data, "output": {**output, "directory": f"runs/{data['name']}"}}
        return data

    @field_validator("name")
    @classmethod
    def _name_not_empty(cls, name: str) -> str:
        return _non_empty_text(name)

    @field_validator("materials")
    @classmethod
    def _some_material(cls, materials: dict[str, Material]) -> dict[str, Material]:
        if not materials:
            raise PydanticCustomError(
                "scene_empty", "at least one material is required, as [materials.<name>]"
            )
        return materials

    @field_validator("bodies")
    @classmethod
    def _some_body(cls, bodies: list[Body]) -> list[Body]:
        if not bodies:
            raise PydanticCustomError("scene_empty", "at least one body is required, as [[bodies]]")
        return bodies

    @model_validator(mode="after")
    def _cross_references(self, info: ValidationInfo) -> "Scene":
        context = info.context or {}
        self._base_dir = Path(context.get("base_dir", Path.cwd())).expanduser().resolve()
        problems = _reference_problems(self)
        if problems:
            raise _issues(*problems)
        return self

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def from_toml(cls, text: str, base_dir: str | Path = ".", source: str = "<scene>") -> "Scene":
        """Parse and validate scene TOML; relative paths are taken from ``base_dir``.

        ``source`` names the text in error messages (the file path, by :func:`load_scene`).
        Raises :class:`SceneError`.
        """
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise SceneError(source, [_toml_syntax_issue(error)]) from None
        return _validate(cls, data, base_dir, source)

    @classmethod
    def from_dict(
        cls, data: dict[str, Any], base_dir: str | Path | None = None, source: str = "<scene>"
    ) -> "Scene":
        """Validate a scene given as plain data, e.g. the output of :meth:`to_dict`.

        A ``"base_dir"`` entry (as written by :meth:`to_dict`) is used when ``base_dir`` is
        not given. Raises :class:`SceneError`.
        """
        if not isinstance(data, dict):
            raise SceneError(source, [("top level", f"must be a table, got {_show(data)}")])
        data = dict(data)
        stored = data.pop("base_dir", None)
        if base_dir is None:
            base_dir = stored if isinstance(stored, str | Path) else "."
        return _validate(cls, data, base_dir, source)

    # -- queries -----------------------------------------------------------------------------

    @property
    def base_dir(self) -> Path:
        """Absolute directory that relative paths in the scene are resolved against."""
        return self._base_dir

    def resolve_path(self, path: str | Path) -> Path:
        """``path`` as an absolute path, taken relative to :attr:`base_dir`."""
        return (self._base_dir / Path(path).expanduser()).resolve()

    def output_directory(self) -> Path:
        """Absolute run directory (``output.directory``, default ``runs/<name>``)."""
        return self.output.resolved_directory(self._base_dir, self.name)

    def material_of(self, body: Body) -> Material:
        """The material a body is made of."""
        return self.materials[body.material]

    def preview(self, levels: int = 1) -> "Scene":
        """The same scene sampled coarser, for a quick look (``phyxel run --preview``).

        Each body's octree level drops by ``levels`` (not below 2), so there are about
        8^levels times fewer nodes, and its surfel count by 4^levels (surface samples go with
        area over spacing squared), not below :data:`PREVIEW_MIN_SURFELS`. Materials, forces,
        control and timing are unchanged; the run directory gets a ``-preview`` suffix.
        """
        if levels < 1:
            raise ValueError(f"preview levels must be at least 1, got {levels}")
        def coarser(level: float) -> float:
            return max(2.0, level - levels)

        bodies = []
        for body in self.bodies:
            update: dict[str, Any] = {
                "resolution": coarser(body.resolution),
                "surfels": max(min(body.surfels, PREVIEW_MIN_SURFELS), body.surfels // 4**levels),
            }
            fallback = getattr(body.shape, "fallback", None)
            if fallback is not None and fallback.resolution is not None:
                update["shape"] = body.shape.model_copy(update={"fallback": fallback.model_copy(
                    update={"resolution": coarser(fallback.resolution)})})
            bodies.append(body.model_copy(update=update))
        directory = self.output.resolved_directory(self._base_dir, self.name)
        output = self.output.model_copy(
            update={"directory": str(directory.with_name(directory.name + "-preview"))})
        coarse = self.model_copy(update={"bodies": bodies, "output": output})
        coarse._base_dir = self._base_dir
        return coarse

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready data for the run manifest, loadable again by :meth:`from_dict`.

        Tuples become lists, paths strings, and infinite numbers the strings ``"inf"`` and
        ``"-inf"``; ``base_dir`` is included as a string.
        """
        data = _json_safe(self.model_dump(mode="python"))
        data["base_dir"] = str(self._base_dir)
        return data


def _reference_problems(scene: "Scene") -> list[tuple[tuple[str | int, ...], str]]:
    """Names that must match across tables, and mesh files that must exist."""
    problems: list[tuple[tuple[str | int, ...], str]] = []
    materials = list(scene.materials)
    first: dict[str, int] = {}
    for index, body in enumerate(scene.bodies):
        if body.name in first:
            duplicate = f"duplicate body name {body.name!r} (also bodies[{first[body.name]}])"
            problems.append((("bodies", index, "name"), duplicate))
        first.setdefault(body.name, index)
        if body.material not in scene.materials:
            unknown = (
                f"unknown material {body.material!r}; defined materials: {_names(materials)}"
                f"{_did_you_mean(body.material, materials)}"
            )
            problems.append((("bodies", index, "material"), unknown))
        files = [(("shape", "path"), body.shape, "mesh")] \
            if isinstance(body.shape, MeshShape) and body.shape.fallback is None else []
        if isinstance(body.threshold_texture, VoxelTexture):
            files.append((("threshold_texture", "path"), body.threshold_texture, "voxel"))
        files += [(("prescoring", k, "path"), s, "mesh") for k, s in enumerate(body.prescoring)
                  if isinstance(s, MeshScore)]
        for where, spec, what in files:
            path = (scene.base_dir / Path(spec.path).expanduser()).resolve()
            if not path.is_file():
                missing = (
                    f"{what} file not found: {path} (relative paths start at the scene file's "
                    f"directory, {scene.base_dir})"
                )
                problems.append((("bodies", index, *where), missing))
    bodies = list(first)
    for table, entries in (("constraints", scene.constraints), ("notches", scene.notches)):
        for index, entry in enumerate(entries):
            if entry.body not in first:
                unknown = (
                    f"unknown body {entry.body!r}; defined bodies: {_names(bodies)}"
                    f"{_did_you_mean(entry.body, bodies)}"
                )
                problems.append(((table, index, "body"), unknown))
    return problems


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file; its directory becomes the scene's ``base_dir``.

    Raises :class:`SceneError` when the file cannot be read or the scene is invalid.
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(source, [("", "scene file not found")]) from None
    except IsADirectoryError:
        raise SceneError(source, [("", "is a directory, not a scene file")]) from None
    except UnicodeDecodeError as error:
        raise SceneError(source, [("", f"not UTF-8 text ({error.reason})")]) from None
    except OSError as error:
        raise SceneError(source, [("", f"cannot read the scene file: {error.strerror}")]) from None
    return Scene.from_toml(text, base_dir=path.parent, source=source)


# ---------------------------------------------------------------------------------------------
# validation and error translation


def _validate(cls: type[Scene], data: dict[str, Any], base_dir: str | Path, source: str) -> Scene:
    try:
        return cls.model_validate(data, context={"base_dir": Path(base_dir)})
    except ValidationError as error:
        issues: list[tuple[str, str]] = []
        for detail in error.errors(include_url=False):
            issues.extend(_translate(detail))
        raise SceneError(source, issues) from None


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(key): _json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(item) for item in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def _toml_syntax_issue(error: tomllib.TOMLDecodeError) -> tuple[str, str]:
    message = str(error)
    match = re.search(r"\s*\(at line (\d+), column (\d+)\)\s*$", message)
    if match is None:
        match = re.search(r"\s*\(at end of document\)\s*$", message)
        where = "end of document" if match else ""
    else:
        where = f"line {match.group(1)}, column {match.group(2)}"
    reason = message[: match.start()] if match else message
    return where, f"invalid TOML: {reason}"


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _unwrap(annotation: Any) -> Any:
    """Strip Annotated and Optional to the type that validates the value."""
    while True:
        if get_origin(annotation) is Annotated:
            annotation = get_args(annotation)[0]
            continue
        if get_origin(annotation) in (Union, types.UnionType):
            members = [arg for arg in get_args(annotation) if arg is not type(None)]
            if len(members) == 1:
                annotation = members[0]
                continue
        return annotation


def _kinds(annotation: Any) -> dict[str, type[BaseModel]]:
    """For a union of models told apart by a ``kind`` literal: kind -> model."""
    if get_origin(annotation) not in (Union, types.UnionType):
        return {}
    kinds = {}
    for member in map(_unwrap, get_args(annotation)):
        if isinstance(member, type) and issubclass(member, BaseModel):
            field = member.model_fields.get("kind")
            if field is not None and get_origin(field.annotation) is Literal:
                kinds.update(dict.fromkeys(get_args(field.annotation), member))
    return kinds


def _child(annotation: Any, key: str | int) -> Any:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        field = annotation.model_fields.get(key) if isinstance(key, str) else None
        return field.annotation if field is not None else None
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is dict and len(args) == 2:
        return args[1]
    if origin is list and args:
        return args[0]
    if origin is tuple and args and isinstance(key, int):
        return args[key] if key < len(args) else None
    return None


def _locate(loc: tuple[str | int, ...]) -> tuple[str, Any]:
    """A pydantic location as a TOML key path, and the (unwrapped) type expected there.

    Pydantic puts the ``kind`` tag of a discriminated union into the location
    (``bodies.0.shape.sphere.radius``); it is dropped from the path.
    """
    parts: list[str | int] = []
    annotation: Any = Scene
    for key in loc:
        annotation = _unwrap(annotation)
        kinds = _kinds(annotation)
        if isinstance(key, str) and key in kinds:
            annotation = kinds[key]
            continue
        parts.append(key)
        annotation = _child(annotation, key)
    path = ""
    for part in parts:
        if isinstance(part, int):
            path += f"[{part}]"
        else:
            text = part if _BARE_KEY.match(part) else json.dumps(part, ensure_ascii=False)
            path += f".{text}" if path else text
    return path or "top level", _unwrap(annotation)


_TYPE_NAMES = {
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "int_from_float": "an integer",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "string_type": "a string",
    "finite_number": "a finite number",
    "list_type": "an array",
    "tuple_type": "an array",
    "dict_type": "a table",
    "model_type": "a table",
    "model_attributes_type": "a table",
}


def _translate(detail: dict[str, Any]) -> list[tuple[str, str]]:
    """One pydantic error as ``(key path, message)`` issues in the scene's own terms."""
    kind, loc = detail["type"], tuple(detail["loc"])
    ctx = detail.get("ctx") or {}
    value = detail.get("input")

    if kind == "scene_issues":
        return [(_locate(loc + tuple(at))[0], message) for at, message in ctx["issues"]]
    if kind == "missing":
        where, parent = _locate(loc[:-1])
        message = f"required key {loc[-1]!r} is missing"
        choices = get_args(_unwrap(_child(parent, loc[-1])))
        if loc[-1] == "kind" and choices:
            message += f"; allowed kinds: {', '.join(choices)}"
        return [(where, message)]
    if kind == "extra_forbidden":
        where, parent = _locate(loc[:-1])
        key = str(loc[-1])
        allowed = (
            list(parent.model_fields)
            if isinstance(parent, type) and issubclass(parent, BaseModel)
            else []
        )
        hint = _did_you_mean(key, allowed) or (
            f"; allowed keys: {', '.join(allowed)}" if allowed else ""
        )
        return [(where, f"unknown key {key!r}{hint}")]

    where, annotation = _locate(loc)
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        kinds = list(_kinds(annotation))
        allowed = f"allowed kinds: {', '.join(kinds)}"
        if kind == "union_tag_not_found":
            if not isinstance(value, dict):
                return [(where, f"must be a table with a 'kind' key, got {_show(value)}")]
            return [(where, f"required key 'kind' is missing; {allowed}")]
        tag = str(ctx.get("tag", value.get("kind") if isinstance(value, dict) else value))
        return [(where, f"unknown kind {_show(tag)}; {allowed}{_did_you_mean(tag, kinds)}")]
    if kind == "literal_error":
        choices = (
            [str(choice) for choice in get_args(annotation)]
            if get_origin(annotation) is Literal
            else []
        )
        if loc and loc[-1] == "kind":
            where = _locate(loc[:-1])[0]
            return [
                (
                    where,
                    f"unknown kind {_show(value)}; allowed kinds: {', '.join(choices)}"
                    f"{_did_you_mean(str(value), choices)}",
                )
            ]
        return [(where, f"must be one of {', '.join(map(repr, choices))}, got {_show(value)}")]
    if kind in _TYPE_NAMES:
        return [(where, f"must be {_TYPE_NAMES[kind]}, got {_show(value)}")]
    message = detail["msg"]
    if kind == "value_error":
        message = message.removeprefix("Value error, ")
    elif not kind.startswith("scene_"):
        message = re.sub(r"^Input should be", "must be", message) + f", got {_show(value)}"
    return [(where, message)]
