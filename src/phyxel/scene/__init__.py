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

One table per module: :mod:`~phyxel.scene.settings` ``[simulation]``,
:mod:`~phyxel.scene.materials`, :mod:`~phyxel.scene.shapes` and :mod:`~phyxel.scene.bodies`,
:mod:`~phyxel.scene.control` (textures, painted cracks, pre-scoring, notches),
:mod:`~phyxel.scene.constraints`, :mod:`~phyxel.scene.obstacles`, :mod:`~phyxel.scene.forces`,
:mod:`~phyxel.scene.output`, :mod:`~phyxel.scene.render`; :mod:`~phyxel.scene.scene_file` holds
:class:`Scene` and :func:`load_scene`, :mod:`~phyxel.scene.errors` :class:`SceneError` and the
wording of messages, :mod:`~phyxel.scene.values` the checked value types. Import from
``phyxel.scene``.
"""

# Re-exports. Besides __all__, the names the single-module phyxel.scene had stay importable
# from here: Notch, the annotated value types (Vec3, Positive, ...), PREVIEW_MIN_SURFELS.
# ruff: noqa: F401
from phyxel.scene.bodies import Body
from phyxel.scene.constraints import Constraint, Region
from phyxel.scene.control import (
    Amplitude,
    MeshScore,
    NoiseTexture,
    Notch,
    Octaves,
    PaintedCrack,
    PaintedPath,
    PaintedPlane,
    PlaneScore,
    Prescore,
    Seed,
    SphereScore,
    ThresholdTexture,
    VeinTexture,
    VoxelTexture,
)
from phyxel.scene.errors import SceneError
from phyxel.scene.forces import ExplosionForce, Force
from phyxel.scene.materials import Material
from phyxel.scene.obstacles import BoxObstacle, Obstacle, PlaneObstacle, SphereObstacle
from phyxel.scene.output import OutputSettings
from phyxel.scene.render import Camera, Light, RenderSettings
from phyxel.scene.scene_file import PREVIEW_MIN_SURFELS, Scene, load_scene
from phyxel.scene.settings import SimulationSettings
from phyxel.scene.shapes import (
    MESH_EXTENSIONS,
    BoxShape,
    CylinderShape,
    MeshFallback,
    MeshShape,
    PiercedCubeShape,
    Primitive,
    Shape,
    SphereShape,
)
from phyxel.scene.values import Color, NonNegative, Positive, PositiveVec3, UnitInterval, Vec3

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
