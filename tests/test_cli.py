"""The command line as a user meets it: info, run, clear errors without tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from phyxel.cli import EXIT_BLOW_UP, EXIT_USER_ERROR, main

SCENE = """
name = "tiny"
[simulation]
frames = 3
[materials.rubber]
density = 1000.0
young = 1.0e5
poisson = 0.3
[[bodies]]
name = "cube"
material = "rubber"
shape = { kind = "box", size = [0.2, 0.2, 0.2] }
position = [0.0, 0.3, 0.0]
resolution = 3
surfels = 600
[[obstacles]]
kind = "plane"
"""


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(SCENE, encoding="utf-8")
    return path


def test_info_prints_sizes(scene_file, capsys):
    assert main(["info", str(scene_file)]) == 0
    out = capsys.readouterr().out
    for word in ("nodes", "surfels", "time step", "steps per frame", "memory"):
        assert word in out


def test_run_writes_the_run_directory(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(scene_file), "-o", str(out), "--frames", "2"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["frames_written"] == 3 and manifest["command"].startswith("phyxel")
    assert (out / "frames" / "surfels_0002.ply").exists()
    assert "run complete" in capsys.readouterr().out


def test_preview_runs_coarser_into_a_preview_directory(scene_file, capsys):
    from phyxel import Simulation, load_scene

    assert main(["run", str(scene_file), "--preview", "--frames", "1"]) == 0
    manifest = json.loads((scene_file.parent / "runs" / "tiny-preview" / "manifest.json")
                          .read_text())
    assert manifest["scene"]["bodies"][0]["resolution"] == 2
    assert manifest["nodes"] < Simulation(load_scene(scene_file)).nodes.count


@pytest.mark.parametrize("text,needle", [
    (SCENE.replace("poisson = 0.3", "poisson = 0.5"), "materials.rubber.poisson"),
    (SCENE.replace("young", "yung"), "did you mean"),
    (SCENE.replace('kind = "box"', 'kind = "cube"'), "box"),
])
def test_bad_scene_is_a_clear_error(tmp_path, text, needle, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["info", str(path)]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_missing_scene_file(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == EXIT_USER_ERROR
    assert "nope.toml" in capsys.readouterr().err


def test_open_mesh_is_a_clear_error(tmp_path, capsys):
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box()
    mesh = trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)  # one side missing
    mesh.export(tmp_path / "open.stl")
    text = SCENE.replace('{ kind = "box", size = [0.2, 0.2, 0.2] }',
                         '{ kind = "mesh", path = "open.stl", scale = 0.2 }')
    path = tmp_path / "open.toml"
    path.write_text(text, encoding="utf-8")
    status = main(["info", str(path)])
    err = capsys.readouterr().err
    # either repaired (a box missing one triangle pair is fixable) or refused clearly
    assert status in (0, EXIT_USER_ERROR)
    assert "Traceback" not in err
    if status == EXIT_USER_ERROR:
        assert "open.stl" in err and "closed" in err


def test_blow_up_stops_with_a_message_and_keeps_frames(scene_file, tmp_path, monkeypatch,
                                                       capsys):
    import dataclasses

    from phyxel import simulation

    original = simulation.build_world

    def unstable(scene):
        world = original(scene)
        world.model = dataclasses.replace(world.model, time_step=world.model.time_step * 8)
        return world

    monkeypatch.setattr(simulation, "build_world", unstable)
    out = tmp_path / "boom"
    status = main(["run", str(scene_file), "-o", str(out), "--frames", "3"])
    err = capsys.readouterr().err
    assert status == EXIT_BLOW_UP
    assert "frame" in err and "Traceback" not in err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "blew up"
    assert (out / "frames" / "surfels_0000.ply").exists()


def _stage_that_fails(monkeypatch, poison: bool):
    """Make the contact stage raise at the 5th step, after turning the velocities NaN when
    ``poison``: what a blown-up state does to the crack geometry (a grid of NaN extent)."""
    from phyxel import simulation

    original = simulation.contact_stage

    def failing(world):
        if world.step_count == 5:
            if poison:
                world.nodes.velocity[:] = np.nan
            raise ValueError("negative dimensions not allowed")
        return original(world)

    monkeypatch.setattr(simulation, "contact_stage", failing)


def test_a_stage_broken_by_a_blown_up_state_reports_the_blow_up(scene_file, tmp_path,
                                                                monkeypatch, capsys):
    _stage_that_fails(monkeypatch, poison=True)
    out = tmp_path / "nan"
    status = main(["run", str(scene_file), "-o", str(out), "--frames", "3"])
    err = capsys.readouterr().err
    assert status == EXIT_BLOW_UP
    assert "NaN" in err and "negative dimensions" in err and "Traceback" not in err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "blew up"
    assert (out / "frames" / "surfels_0000.ply").exists()


def test_a_stage_failing_on_a_sound_state_is_not_called_a_blow_up(scene_file, monkeypatch):
    from phyxel import Simulation, SimulationBlowUp, load_scene

    _stage_that_fails(monkeypatch, poison=False)
    sim = Simulation(load_scene(scene_file))
    with pytest.raises(ValueError, match="negative dimensions") as caught:
        sim.advance(10 * sim.time_step)
    assert not isinstance(caught.value, SimulationBlowUp)


def test_python_dash_m_is_the_phyxel_command(scene_file):
    done = subprocess.run([sys.executable, "-m", "phyxel", "info", str(scene_file)],
                          capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 0, done.stderr
    assert "nodes" in done.stdout
