"""The whole scene: :class:`Scene` (its tables, cross-references, preview), :func:`load_scene`."""

import math
import tomllib
from pathlib import Path
from typing import Any

from pydantic import Field, PrivateAttr, ValidationInfo, field_validator, model_validator
from pydantic_core import PydanticCustomError

from phyxel.scene.bodies import Body
from phyxel.scene.constraints import Constraint
from phyxel.scene.control import MeshScore, Notch, VoxelTexture
from phyxel.scene.errors import SceneError, _did_you_mean, _names, _toml_syntax_issue, _validate
from phyxel.scene.forces import Force
from phyxel.scene.materials import Material
from phyxel.scene.obstacles import Obstacle
from phyxel.scene.output import OutputSettings
from phyxel.scene.render import RenderSettings
from phyxel.scene.settings import SimulationSettings
from phyxel.scene.shapes import MeshShape
from phyxel.scene.values import _issues, _non_empty_text, _show, _Strict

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
