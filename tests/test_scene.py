"""The scene format: parsing, defaults, and the wording of every class of user error."""

import copy
import json
import math
from pathlib import Path

import pytest
import trimesh

from phyxel.scene import (
    Body,
    BoxShape,
    Constraint,
    ExplosionForce,
    Material,
    MeshShape,
    PlaneObstacle,
    Scene,
    SceneError,
    SphereShape,
    load_scene,
)

# The example of DESIGN.md, "Scene format" (comments wrapped to 100 columns).
DESIGN_EXAMPLE = """
name = "bar"
[simulation]
frames = 60          # output frames
fps = 30
cfl = 0.4            # time step = cfl × stable step; optional
gravity = [0.0, -9.81, 0.0]
seed = 0

[materials.clay]
density = 1500.0     # kg/m³
young = 2.0e6        # Pa
poisson = 0.3
volume_stiffness = 0.0
damping = 0.0        # s: Kelvin–Voigt damping time
plastic_yield = 0.0  # elastic limit (strain norm); 0 = no plasticity
plastic_creep = 0.0  # 1/s
plastic_max = 0.0    # max plastic strain norm
fracture_threshold = inf  # Pa, tensile; inf = never breaks
crack_speed = 0.0    # α
propagation_history = 0.0  # γ in [0, 1]

[[bodies]]
name = "bar"
material = "clay"
shape = { kind = "box", size = [1.0, 0.1, 0.1] }   # box (size) | sphere (radius) | cylinder
                                      # (radius, height; axis along y) | mesh (path, scale)
position = [0.0, 0.5, 0.0]
rotation = [0.0, 0.0, 0.0]            # degrees, XYZ
velocity = [0.0, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 0.0]    # rad/s about the body's centre of mass
resolution = 5                         # octree level
surfels = 20000                        # target surfel count

[[constraints]]                        # nodes inside the box at t = 0
kind = "fixed"                         # fixed | moving
body = "bar"
region = { min = [-0.6, 0.4, -0.1], max = [-0.45, 0.6, 0.1] }
velocity = [0.0, 0.0, 0.0]             # moving: linear velocity
angular_velocity = [0.0, 0.0, 0.0]     # moving: rotation about `center`
center = [0.0, 0.0, 0.0]

[[obstacles]]
kind = "plane"                         # plane | sphere | box
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
friction = 0.5

[[forces]]
kind = "explosion"                     # radial velocity impulse at `time`
center = [0.0, 0.5, 0.0]
strength = 10.0                        # m/s given to nodes at the centre, pointing away from it
radius = 0.5                           # optional: falls linearly to 0 here; absent = uniform
time = 0.0

[output]
directory = "runs/bar"

[render]                               # optional; a sensible automatic camera otherwise
width = 960
height = 540
background = [1.0, 1.0, 1.0]
camera = { position = [0.0, 0.8, 2.5], look_at = [0.0, 0.3, 0.0], fov = 40.0 }  # vertical fov
"""

MINIMAL = """
name = "drop"
[materials.glass]
density = 2500.0
young = 6.0e10
poisson = 0.2
[[bodies]]
name = "ball"
material = "glass"
shape = { kind = "sphere", radius = 0.1 }
"""


def minimal() -> dict:
    """The smallest valid scene as plain data, a fresh copy each call."""
    return {
        "name": "drop",
        "materials": {"glass": {"density": 2500.0, "young": 6.0e10, "poisson": 0.2}},
        "bodies": [
            {"name": "ball", "material": "glass", "shape": {"kind": "sphere", "radius": 0.1}}
        ],
    }


def error_of(data: dict, base_dir: Path | str = ".") -> str:
    """The SceneError message for invalid scene data, checked to be free of pydantic text."""
    with pytest.raises(SceneError) as caught:
        Scene.from_dict(data, base_dir=base_dir)
    message = str(caught.value)
    for leak in ("pydantic", "Input should", "validation error", "For further information"):
        assert leak not in message
    return message


def write_cube_mesh(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box(extents=(0.2, 0.2, 0.2)).export(path)
    return path


# ---------------------------------------------------------------------------------------------
# valid scenes


def test_design_example_parses_with_its_values():
    scene = Scene.from_toml(DESIGN_EXAMPLE, base_dir="/tmp/scenes")
    assert scene.name == "bar"
    assert scene.simulation.frames == 60 and scene.simulation.fps == 30.0
    assert scene.simulation.gravity == (0.0, -9.81, 0.0)
    clay = scene.materials["clay"]
    assert clay.young == 2.0e6 and clay.fracture_threshold == math.inf
    body = scene.bodies[0]
    assert isinstance(body.shape, BoxShape) and body.shape.size == (1.0, 0.1, 0.1)
    assert body.position == (0.0, 0.5, 0.0)
    assert scene.material_of(body) is clay
    constraint = scene.constraints[0]
    assert constraint.kind == "fixed" and constraint.region.max == (-0.45, 0.6, 0.1)
    assert isinstance(scene.obstacles[0], PlaneObstacle)
    force = scene.forces[0]
    assert isinstance(force, ExplosionForce) and force.radius == 0.5 and force.strength == 10.0
    assert scene.render is not None and scene.render.camera is not None
    assert scene.render.camera.fov == 40.0
    assert scene.base_dir == Path("/tmp/scenes").resolve()
    assert scene.output_directory() == Path("/tmp/scenes/runs/bar").resolve()


def test_defaults_of_a_minimal_scene(tmp_path):
    scene = Scene.from_toml(MINIMAL, base_dir=tmp_path)
    simulation = scene.simulation
    assert (simulation.frames, simulation.fps, simulation.cfl, simulation.seed) == (60, 30, 0.4, 0)
    assert simulation.gravity == (0.0, -9.81, 0.0) and simulation.stabilization == 0.1
    glass = scene.materials["glass"]
    for key in ("volume_stiffness", "damping", "plastic_yield", "plastic_creep", "plastic_max"):
        assert getattr(glass, key) == 0.0
    assert glass.fracture_threshold == math.inf and glass.crack_speed is None
    assert glass.crack_speed_factor == 0.0  # unbreakable: nothing propagates
    assert glass.propagation_history == 0.0 and glass.color == (0.75, 0.72, 0.68)
    body = scene.bodies[0]
    assert body.position == body.rotation == body.velocity == body.angular_velocity == (0, 0, 0)
    assert (body.resolution, body.surfels) == (5, 20000)
    assert scene.constraints == [] and scene.obstacles == [] and scene.forces == []
    assert scene.render is None
    assert scene.output.directory == "runs/drop" and scene.output.nodes is True
    assert scene.output_directory() == (tmp_path / "runs" / "drop").resolve()


def test_lame_parameters():
    material = Material(density=1000.0, young=1.0e6, poisson=0.25)
    assert material.lame_lambda == pytest.approx(1.0e6 * 0.25 / (1.25 * 0.5))
    assert material.lame_mu == pytest.approx(1.0e6 / 2.5)
    expected_speed = math.sqrt((material.lame_lambda + 2 * material.lame_mu) / 1000.0)
    assert material.wave_speed == pytest.approx(expected_speed)


def test_plane_normal_is_normalized_and_primitives_parse():
    data = minimal()
    data["obstacles"] = [{"kind": "plane", "normal": [0.0, 2.0, 0.0]}]
    data["bodies"].append(
        {
            "name": "can",
            "material": "glass",
            "shape": {"kind": "cylinder", "radius": 1, "height": 2},
        }
    )
    scene = Scene.from_dict(data)
    assert scene.obstacles[0].normal == (0.0, 1.0, 0.0)
    assert scene.bodies[1].shape.height == 2.0 and isinstance(scene.bodies[0].shape, SphereShape)


def test_models_are_frozen():
    scene = Scene.from_toml(MINIMAL)
    with pytest.raises(ValueError):
        scene.name = "other"


def test_mesh_path_is_relative_to_the_scene_file(tmp_path, monkeypatch):
    scene_dir = tmp_path / "project" / "scenes"
    mesh = write_cube_mesh(scene_dir / "meshes" / "cube.obj")
    scene_file = scene_dir / "cube.toml"
    scene_file.write_text(
        MINIMAL.replace(
            '{ kind = "sphere", radius = 0.1 }',
            '{ kind = "mesh", path = "meshes/cube.obj", scale = 2.0 }',
        )
    )
    monkeypatch.chdir(tmp_path)  # somewhere the relative mesh path does not exist
    scene = load_scene(scene_file)
    shape = scene.bodies[0].shape
    assert isinstance(shape, MeshShape) and shape.scale == 2.0
    assert scene.base_dir == scene_dir.resolve()
    assert shape.resolved_path(scene.base_dir) == mesh.resolve()
    assert scene.output_directory() == (scene_dir / "runs" / "drop").resolve()


def test_mesh_extension_is_case_insensitive(tmp_path):
    write_cube_mesh(tmp_path / "cube.stl")
    (tmp_path / "cube.stl").rename(tmp_path / "CUBE.STL")
    data = minimal()
    data["bodies"][0]["shape"] = {"kind": "mesh", "path": "CUBE.STL"}
    assert Scene.from_dict(data, base_dir=tmp_path).bodies[0].shape.path == "CUBE.STL"


def test_missing_mesh_file_names_the_body_and_the_path(tmp_path):
    data = minimal()
    data["bodies"][0]["shape"] = {"kind": "mesh", "path": "meshes/bunny.ply"}
    message = error_of(data, base_dir=tmp_path)
    assert "bodies[0].shape.path" in message and "not found" in message
    assert str(tmp_path.resolve() / "meshes" / "bunny.ply") in message


def test_unsupported_mesh_extension_lists_the_allowed_ones(tmp_path):
    (tmp_path / "bunny.fbx").write_text("not a mesh")
    data = minimal()
    data["bodies"][0]["shape"] = {"kind": "mesh", "path": "bunny.fbx"}
    message = error_of(data, base_dir=tmp_path)
    assert "bodies[0].shape.path" in message
    assert all(extension in message for extension in (".obj", ".ply", ".stl", ".off"))


# ---------------------------------------------------------------------------------------------
# values out of range, wrong types, wrong kinds


def set_key(data: dict, path: tuple, value) -> dict:
    target = data
    for key in path[:-1]:
        target = target.setdefault(key, {}) if isinstance(key, str) else target[key]
    target[path[-1]] = value
    return data


ERROR_CASES = [
    (
        ("materials", "glass", "poisson"),
        0.5,
        ["materials.glass.poisson", "Poisson ratio must be in (-1, 0.5), got 0.5"],
    ),
    (("materials", "glass", "poisson"), -1.0, ["materials.glass.poisson", "(-1, 0.5)"]),
    (("materials", "glass", "density"), -1.0, ["materials.glass.density", "> 0", "-1.0"]),
    (("materials", "glass", "young"), 0.0, ["materials.glass.young", "> 0"]),
    (("materials", "glass", "damping"), -0.5, ["materials.glass.damping", ">= 0"]),
    (("materials", "glass", "fracture_threshold"), 0.0, ["fracture_threshold", "> 0"]),
    (
        ("materials", "glass", "propagation_history"),
        1.5,
        ["materials.glass.propagation_history", "[0, 1]"],
    ),
    (("materials", "glass", "color"), [1.2, 0.0, 0.0], ["materials.glass.color[0]", "[0, 1]"]),
    (("materials", "glass", "young"), "stiff", ["materials.glass.young", "must be a number"]),
    (("materials", "glass", "young"), math.inf, ["materials.glass.young", "finite"]),
    (("simulation", "cfl"), 0.0, ["simulation.cfl", "(0, 1]"]),
    (("simulation", "cfl"), 1.5, ["simulation.cfl", "(0, 1]", "1.5"]),
    (("simulation", "frames"), 0, ["simulation.frames", "> 0"]),
    (("simulation", "frames"), 60.0, ["simulation.frames", "must be an integer"]),
    (("simulation", "fps"), math.inf, ["simulation.fps", "finite"]),
    (("simulation", "seed"), -3, ["simulation.seed", ">= 0"]),
    (("simulation", "stabilization"), -0.1, ["simulation.stabilization", ">= 0"]),
    (("simulation", "gravity"), [0.0, -9.81], ["simulation.gravity", "expected 3 numbers"]),
    (("simulation", "gravity"), 9.81, ["simulation.gravity", "expected 3 numbers"]),
    (("simulation", "gravity"), [0.0, math.nan, 0.0], ["simulation.gravity[1]", "finite"]),
    (("bodies", 0, "shape", "radius"), -1.0, ["bodies[0].shape.radius", "> 0"]),
    (
        ("bodies", 0, "shape", "kind"),
        "cube",
        ["bodies[0].shape", "unknown kind", "cube", "box, sphere, cylinder, pierced_cube, mesh"],
    ),
    (("bodies", 0, "shape"), {"radius": 1.0}, ["bodies[0].shape", "'kind'", "box, sphere"]),
    (("bodies", 0, "resolution"), 12, ["bodies[0].resolution", "[1, 9]", "12"]),
    (("bodies", 0, "surfels"), 10, ["bodies[0].surfels", "[100, 5000000]"]),
    (("bodies", 0, "position"), [0, 0, 0, 0], ["bodies[0].position", "expected 3 numbers"]),
    (("obstacles",), [{"kind": "plane", "normal": [0, 0, 0]}], ["obstacles[0].normal", "non-zero"]),
    (("obstacles",), [{"kind": "cone"}], ["obstacles[0]", "unknown kind", "plane, sphere, box"]),
    (
        ("obstacles",),
        [{"kind": "sphere", "center": [0, 0, 0], "radius": 0.0}],
        ["obstacles[0].radius", "> 0"],
    ),
    (("obstacles",), [{"kind": "plane", "friction": -1.0}], ["obstacles[0].friction", ">= 0"]),
    (
        ("obstacles",),
        [{"kind": "box", "center": [0, 0, 0], "size": [1, 0, 1]}],
        ["obstacles[0].size[1]", "> 0"],
    ),
    (
        ("forces",),
        [{"kind": "explosion", "center": [0, 0, 0], "strength": 1, "radius": 0}],
        ["forces[0].radius", "> 0"],
    ),
    (
        ("forces",),
        [{"kind": "explosion", "center": [0, 0, 0], "strength": 1, "time": -1}],
        ["forces[0].time", ">= 0"],
    ),
    (
        ("forces",),
        [{"kind": "wind", "center": [0, 0, 0], "strength": 1}],
        ["forces[0]", "unknown kind", "explosion"],
    ),
    (("forces",), [{"center": [0, 0, 0], "strength": 1}], ["forces[0]", "'kind'", "explosion"]),
    (("render",), {"width": 0}, ["render.width", "> 0"]),
    (("render",), {"background": [0, 0, 2]}, ["render.background[2]", "[0, 1]"]),
    (
        ("render",),
        {"camera": {"position": [0, 0, 1], "look_at": [0, 0, 0], "fov": 180}},
        ["render.camera.fov", "(0, 180)"],
    ),
    (("output", "nodes"), "yes", ["output.nodes", "true or false"]),
    (("bodies",), [], ["bodies", "at least one body"]),
    (("materials",), {}, ["materials", "at least one material"]),
    (("name",), "", ["name", "empty"]),
]


@pytest.mark.parametrize(("path", "value", "expected"), ERROR_CASES)
def test_error_names_the_key_and_what_is_allowed(path, value, expected):
    message = error_of(set_key(minimal(), path, value))
    for fragment in expected:
        assert fragment in message
    assert message.startswith("<scene>: ")


CONSTRAINT = {"kind": "fixed", "body": "ball", "region": {"min": [0, 0, 0], "max": [1, 1, 1]}}


def test_fixed_constraint_that_moves_is_an_error():
    data = minimal()
    data["constraints"] = [{**CONSTRAINT, "velocity": [0, 1, 0]}]
    message = error_of(data)
    assert "constraints[0].velocity" in message and 'kind = "moving"' in message
    data["constraints"][0]["kind"] = "moving"
    assert Scene.from_dict(data).constraints[0].velocity == (0, 1, 0)


def test_constraint_region_must_be_ordered_and_kind_known():
    data = minimal()
    data["constraints"] = [
        {**CONSTRAINT, "region": {"min": [0, 0, 0], "max": [1, 0, 1]}},
        {**CONSTRAINT, "kind": "pinned"},
    ]
    message = error_of(data)
    assert "constraints[0].region" in message and "min must be less than max" in message
    assert "constraints[1]" in message and "fixed, moving" in message
    assert len(message.splitlines()) == 2
    del data["constraints"][1]["kind"]
    assert "constraints[1]: required key 'kind' is missing; allowed kinds: fixed, moving" in (
        error_of(data)
    )


def test_missing_required_key_says_which_and_where():
    data = minimal()
    del data["materials"]["glass"]["density"]
    del data["bodies"][0]["shape"]["radius"]
    del data["name"]
    lines = error_of(data).splitlines()
    assert "<scene>: materials.glass: required key 'density' is missing" in lines
    assert "<scene>: bodies[0].shape: required key 'radius' is missing" in lines
    assert "<scene>: top level: required key 'name' is missing" in lines


def test_unknown_key_suggests_a_close_match():
    data = minimal()
    data["materials"]["glass"]["densty"] = 2500.0
    data["simulaton"] = {}
    message = error_of(data)
    assert "materials.glass: unknown key 'densty'; did you mean 'density'?" in message
    assert "top level: unknown key 'simulaton'; did you mean 'simulation'?" in message


def test_unknown_key_without_close_match_lists_allowed_keys():
    data = minimal()
    data["bodies"][0]["shape"]["zzz"] = 1
    message = error_of(data)
    assert "bodies[0].shape: unknown key 'zzz'" in message and "did you mean" not in message
    assert "radius" in message


def test_several_errors_come_one_per_line_with_the_source(tmp_path):
    text = MINIMAL.replace("poisson = 0.2", "poisson = 0.7").replace("radius = 0.1", "radius = 0")
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as caught:
        load_scene(path)
    lines = str(caught.value).splitlines()
    assert len(lines) == 2 and all(line.startswith(f"{path}: ") for line in lines)
    assert caught.value.source == str(path)
    assert [where for where, _ in caught.value.issues] == [
        "materials.glass.poisson",
        "bodies[0].shape.radius",
    ]


# ---------------------------------------------------------------------------------------------
# cross references, syntax, files


def test_unknown_material_suggests_the_defined_one():
    data = minimal()
    data["bodies"][0]["material"] = "glas"
    message = error_of(data)
    assert "bodies[0].material" in message and "unknown material 'glas'" in message
    assert "did you mean 'glass'?" in message


def test_constraint_on_unknown_body():
    data = minimal()
    data["constraints"] = [CONSTRAINT, {**CONSTRAINT, "body": "wall"}]
    message = error_of(data)
    assert "constraints[1].body" in message and "unknown body 'wall'" in message
    assert "constraints[0]" not in message


def test_duplicate_body_names():
    data = minimal()
    data["bodies"].append(copy.deepcopy(data["bodies"][0]))
    message = error_of(data)
    assert "bodies[1].name" in message and "duplicate body name 'ball'" in message


def test_bad_toml_syntax_gives_line_and_column():
    with pytest.raises(SceneError) as caught:
        Scene.from_toml('name = "x"\n[simulation]\nframes = = 3\n', source="bad.toml")
    message = str(caught.value)
    assert message.startswith("bad.toml: line 3, column") and "invalid TOML" in message


def test_missing_scene_file(tmp_path):
    with pytest.raises(SceneError, match="not found"):
        load_scene(tmp_path / "nowhere.toml")


def test_python_construction_still_validates():
    body = Body(name="b", material="m", shape=BoxShape(size=(1, 1, 1)))
    assert body.shape.kind == "box"
    with pytest.raises(ValueError):
        Constraint(kind="fixed", body="b", region={"min": [1, 1, 1], "max": [0, 0, 0]})


# ---------------------------------------------------------------------------------------------
# manifest data


def test_to_dict_is_json_and_round_trips(tmp_path):
    mesh = write_cube_mesh(tmp_path / "cube.off")
    scene = Scene.from_toml(DESIGN_EXAMPLE, base_dir=tmp_path)
    data = scene.model_dump()
    data["bodies"].append(
        {**data["bodies"][0], "name": "cube", "shape": {"kind": "mesh", "path": mesh.name}}
    )
    scene = Scene.from_dict(data, base_dir=tmp_path)

    text = json.dumps(scene.to_dict(), allow_nan=False)
    loaded = json.loads(text)
    assert loaded["name"] == "bar" and list(loaded["materials"]) == ["clay"]
    assert [body["name"] for body in loaded["bodies"]] == ["bar", "cube"]
    assert loaded["materials"]["clay"]["fracture_threshold"] == "inf"
    assert loaded["base_dir"] == str(tmp_path.resolve())
    again = Scene.from_dict(loaded)
    assert again == scene and again.base_dir == scene.base_dir


def test_json_schema_carries_the_ranges():
    schema = Scene.model_json_schema()
    poisson = schema["$defs"]["Material"]["properties"]["poisson"]
    assert poisson["exclusiveMinimum"] == -1 and poisson["exclusiveMaximum"] == 0.5
    assert "description" in poisson


def test_preview_is_one_octree_level_coarser_with_a_quarter_of_the_surfels(tmp_path):
    scene = Scene.from_toml(
        'name = "p"\n[materials.m]\ndensity = 1000.0\nyoung = 1e5\npoisson = 0.3\n'
        '[[bodies]]\nname = "a"\nmaterial = "m"\nshape = { kind = "sphere", radius = 0.1 }\n'
        'resolution = 5.5\nsurfels = 40000\n'
        '[[bodies]]\nname = "b"\nmaterial = "m"\nshape = { kind = "sphere", radius = 0.1 }\n'
        'resolution = 2\nsurfels = 1500\n', base_dir=tmp_path)
    preview = scene.preview()
    assert [(b.resolution, b.surfels) for b in preview.bodies] == [(4.5, 10000), (2, 1500)]
    assert preview.output_directory() == tmp_path / "runs" / "p-preview"
    assert preview.base_dir == scene.base_dir
    assert [(b.resolution, b.surfels) for b in scene.bodies] == [(5.5, 40000), (2, 1500)]


def test_pierced_cube_needs_tunnels_narrower_than_the_cavity():
    data = {"name": "p", "materials": {"m": {"density": 1.0, "young": 1.0, "poisson": 0.3}},
            "bodies": [{"name": "a", "material": "m",
                        "shape": {"kind": "pierced_cube", "size": 0.2, "cavity": 0.2,
                                  "tunnel": 0.3}}]}
    with pytest.raises(SceneError) as error:
        Scene.from_dict(data)
    assert "bodies[0].shape" in str(error.value) and "tunnel must be less than cavity" in \
        str(error.value)
