"""Rendering run directories: splat frames written with the run, PLY round trip, POV-Ray
export, and the ``phyxel render`` / ``phyxel run --render`` commands."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel import Simulation
from phyxel.cli import EXIT_USER_ERROR, main
from phyxel.io.ply import read_surfels
from phyxel.render import povray
from phyxel.render.run import RenderError, RenderSetup, RunFrames, parse_frames
from phyxel.render.splat_frame import splat_frame
from phyxel.render.video import read_png
from phyxel.scene import Scene

SCENE = """
name = "tiny"
[simulation]
frames = 2
[materials.rubber]
density = 1000.0
young = 1.0e5
poisson = 0.3
color = [0.2, 0.5, 0.8]
[[bodies]]
name = "cube"
material = "rubber"
shape = { kind = "box", size = [0.2, 0.2, 0.2] }
position = [0.0, 0.3, 0.0]
rotation = [0.0, 30.0, 0.0]
resolution = 3
surfels = 800
[[obstacles]]
kind = "plane"
[render]
width = 64
height = 48
supersampling = 1
"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("runs") / "tiny"
    sim = Simulation(Scene.from_toml(SCENE))
    sim.run(out_dir=path)
    return path


def test_splat_axes_follow_an_affine_deformation():
    sim = Simulation(Scene.from_toml(SCENE))
    rest = splat_frame(sim)
    A = np.array([[1.3, 0.2, 0.0], [0.0, 0.8, 0.1], [0.05, 0.0, 1.1]])
    X = sim.nodes.rest_position
    sim.nodes.displacement[:] = X @ (A - np.eye(3)).T
    moved = splat_frame(sim)
    assert np.allclose(moved.position, rest.position @ A.T, atol=1e-9)
    assert np.allclose(moved.axis_u, rest.axis_u @ A.T, atol=1e-9)
    assert np.allclose(moved.axis_v, rest.axis_v @ A.T, atol=1e-9)
    assert np.allclose(np.sum(moved.normal * moved.axis_u, axis=1), 0.0, atol=1e-9)
    assert np.array_equal(moved.clip, rest.clip)     # crease lines live in disc coordinates
    assert np.any(rest.clip[:, 0, :2] != 0.0)


def test_frames_carry_the_splats_and_keep_the_base_properties(run_dir):
    from plyfile import PlyData

    names = PlyData.read(str(run_dir / "frames" / "surfels_0001.ply"))["vertex"].data.dtype.names
    assert names[:9] == ("x", "y", "z", "nx", "ny", "nz", "radius", "sheet", "kind")
    data = read_surfels(run_dir / "frames" / "surfels_0001.ply")
    assert data["clip"].shape == (len(data["radius"]), 2, 3)
    for key in ("axis_u", "axis_v", "rest_position", "rest_axis_u", "rest_axis_v"):
        assert data[key].shape == (len(data["radius"]), 3)
    assert np.allclose(np.linalg.norm(data["rest_axis_u"], axis=1) >= data["radius"] * 0.999, 1)


def test_frames_range_parsing():
    assert parse_frames(None, 5) == range(5)
    assert parse_frames("1:3", 5) == range(1, 3)
    assert parse_frames("2:", 5) == range(2, 5)
    assert parse_frames(":2", 5) == range(0, 2)
    assert parse_frames("4", 5) == range(4, 5)
    assert parse_frames("3:99", 5) == range(3, 5)
    for bad in ("a:b", "3:1", "-1:2", "7", "1.5"):
        with pytest.raises(RenderError, match="--frames"):
            parse_frames(bad, 5)


def test_colours_come_from_the_materials(run_dir):
    run = RunFrames(run_dir)
    frame = run.frame(0)
    assert np.allclose(run.albedo(frame), [0.2, 0.5, 0.8])


def test_cli_render_writes_pngs_and_a_video(run_dir, capsys):
    assert main(["render", str(run_dir)]) == 0
    for frame in range(3):
        image = read_png(run_dir / "render" / f"{frame:04d}.png")
        assert image.shape == (48, 64, 3)
    assert (run_dir / "animation.mp4").stat().st_size > 1000
    assert "render complete" in capsys.readouterr().out


def test_cli_run_render(tmp_path, capsys):
    scene = tmp_path / "tiny.toml"
    scene.write_text(SCENE.replace("frames = 2", "frames = 1"), encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(scene), "-o", str(out), "--render"]) == 0
    assert (out / "render" / "0001.png").exists() and (out / "animation.mp4").exists()


@pytest.mark.parametrize("args,needle", [
    (["render", "{missing}"], "no such run directory"),
    (["render", "{run}", "--frames", "5:2"], "--frames"),
    (["render", "{run}", "--frames", "x"], "--frames"),
    (["render", "{run}", "--frames", "40:50"], "frames 0 to 2"),
])
def test_cli_render_errors_are_clear(run_dir, tmp_path, args, needle, capsys):
    args = [a.format(missing=tmp_path / "nope", run=run_dir) for a in args]
    assert main(args) == EXIT_USER_ERROR
    err = " ".join(capsys.readouterr().err.split())     # rich wraps long lines
    assert needle in err and "Traceback" not in err


def test_povray_missing_is_a_clear_error(run_dir, monkeypatch, capsys):
    monkeypatch.setattr(povray, "executable", lambda: None)
    assert main(["render", str(run_dir), "--engine", "povray"]) == EXIT_USER_ERROR
    assert "POV-Ray is not installed" in " ".join(capsys.readouterr().err.split())


def test_pov_file_has_clipped_discs_ground_and_lights(run_dir, tmp_path):
    run = RunFrames(run_dir)
    frame = run.frame(1)
    frame.kind[:50] = 1
    setup = RenderSetup.from_scene(run.scene, run.frame(0))
    text = povray.write_pov(tmp_path / "f.pov", frame, run.albedo(frame), setup).read_text()
    assert text.count("disc {") == frame.count
    assert "clipped_by" in text and "plane { <0, 1, 0>, 0" in text
    assert text.count("light_source") == len(setup.lights) and "normal { bumps" in text


OBSTACLES = """
[[obstacles]]
kind = "sphere"
center = [-0.45, 0.3, 0.0]
radius = 0.08
velocity = [0.9, 0.0, 0.0]
[[obstacles]]
kind = "box"
center = [0.0, 0.62, 0.0]
size = [0.3, 0.06, 0.1]
[[obstacles]]
kind = "plane"
point = [0.0, 0.0, 5.0]
normal = [0.0, 0.0, -1.0]
"""


def _obstacle_scene() -> tuple:
    from phyxel.render.obstacles import obstacle_shapes

    scene = Scene.from_toml(SCENE.replace("[render]", OBSTACLES + "[render]\n"
                                          "camera = { position = [0.0, 0.3, 2.0], "
                                          "look_at = [0.0, 0.3, 0.0], fov = 40.0 }"))
    frame = splat_frame(Simulation(scene))
    return scene, frame, RenderSetup.from_scene(scene, frame), obstacle_shapes(scene, 1.0,
                                                                           ground=False)


def test_pov_file_has_the_obstacles_where_they_are_at_the_frame(tmp_path):
    """Spheres (moved by v t), boxes and planes other than the ground are POV-Ray
    primitives; the ground plane is written once."""
    scene, frame, setup, shapes = _obstacle_scene()
    albedo = np.full((frame.count, 3), 0.5)
    text = povray.write_pov(tmp_path / "f.pov", frame, albedo, setup, shapes).read_text()
    assert "sphere { <0.45, 0.3, 0>, 0.08 texture" in text
    assert "box { <-0.15, 0.59, -0.05>, <0.15, 0.65, 0.05> texture" in text
    assert "plane { <0, 0, -1>, -5 texture" in text
    assert text.count("plane { <0, 1, 0>, 0 ") == 1  # the ground, not again as an obstacle
    assert text.count("{") == text.count("}")


@pytest.mark.skipif(povray.executable() is None, reason="povray is not installed")
def test_povray_draws_the_obstacles_at_the_frame(tmp_path):
    """POV-Ray parses the obstacles; the sphere shows where it has moved to at t = 1 s and
    not where it started, the box where it is."""
    from dataclasses import replace

    scene, frame, base, shapes = _obstacle_scene()
    setup = replace(base, ground=None, look=replace(base.look, background=(0.0, 0.0, 0.0)))
    albedo = np.full((frame.count, 3), 0.5)
    pov = povray.write_pov(tmp_path / "f.pov", frame, albedo, setup, shapes)
    png = povray.render_pov(pov, tmp_path / "f.png", 64, 48, antialias=False)
    lit = read_png(png).max(axis=-1) > 10
    (now, start, box), _ = setup.view.project([[0.45, 0.3, 0.0], [-0.45, 0.3, 0.0],
                                               [0.0, 0.62, 0.0]])
    for point, expected in ((now, True), (start, False), (box, True)):
        column, row = np.round(point).astype(int)
        assert lit[row, column] == expected


@pytest.mark.skipif(povray.executable() is None, reason="povray is not installed")
def test_povray_renders_the_same_silhouette(run_dir, tmp_path):
    """POV-Ray parses and renders the exported frame; its object mask matches the built-in
    renderer's (same camera) to within a few percent."""
    from dataclasses import replace

    from phyxel.render import render_splats, to_srgb8

    run = RunFrames(run_dir)
    frame = run.frame(1)
    base = RenderSetup.from_scene(run.scene, run.frame(0))
    setup = replace(base, ground=None, look=replace(base.look, background=(0.0, 0.0, 0.0)))
    pov = povray.write_pov(tmp_path / "f.pov", frame, run.albedo(frame), setup)
    png = povray.render_pov(pov, tmp_path / "f.png", 64, 48, antialias=False)
    theirs = read_png(png).max(axis=-1) > 10
    ours = to_srgb8(render_splats(frame, run.albedo(frame), setup.view, setup.lights, None,
                                  setup.look)).max(axis=-1) > 10
    assert ours.sum() > 200
    assert np.sum(theirs != ours) < 0.05 * ours.sum()


@pytest.mark.parametrize("table,needle", [
    ('[[render.lights]]\ndirection = [0.0, 0.0, 0.0]', "render.lights[0].direction"),
    ("[render]\nsupersampling = 9", "render.supersampling"),
    ("[render]\nbump_scale = 0.0", "render.bump_scale"),
    ("[render]\nshadow = true", "unknown key 'shadow'"),
])
def test_render_table_errors_name_the_key(table, needle):
    from phyxel.scene import SceneError

    text = SCENE.split("[render]")[0] + table
    with pytest.raises(SceneError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        Scene.from_toml(text)


def test_render_table_lights_and_camera_are_used():
    text = SCENE + """camera = { position = [0.0, 1.0, 2.0], look_at = [0.0, 0.2, 0.0], fov = 30.0 }
ground = false
[[render.lights]]
direction = [0.0, 2.0, 0.0]
intensity = 0.5
shadows = false
"""
    scene = Scene.from_toml(text)
    sim = Simulation(scene)
    setup = RenderSetup.from_scene(scene, splat_frame(sim))
    assert setup.ground is None and len(setup.lights) == 1
    assert np.allclose(setup.lights[0].direction, [0.0, 1.0, 0.0])
    assert np.allclose(setup.lights[0].color, 0.5) and not setup.lights[0].shadows
    assert setup.view.fov == pytest.approx(30.0) and setup.view.width == 64
    assert np.allclose(setup.view.origin, [0.0, 1.0, 2.0])
