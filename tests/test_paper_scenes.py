"""The paper's scenes (scenes/paper/, issue: Figs. 1, 10, 11, 12): each runs two frames in
preview, and at full resolution each samples about the paper's number of nodes."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from phyxel import Simulation, load_scene
from phyxel.builder import _shape_spec
from phyxel.geometry import make_shape
from phyxel.sampling.octree import sample_volume

ROOT = Path(__file__).resolve().parents[1]
PAPER_SCENES = sorted((ROOT / "scenes" / "paper").glob("*.toml"))
MESHES = ROOT.parent / "shared" / "data" / "meshes"

PAPER_START = {  # nodes and surfels at the start, from the paper's captions
    "fig01_sculpture": (4.3e3, 249e3),
    "fig10_bubble_gum": (2.2e3, 134e3),
    "fig11_twisted_bar": (2.0e3, 29e3),
    "fig12_controlled": (4.6e3, 49e3),
}


def test_every_paper_figure_has_a_scene():
    assert sorted(p.stem for p in PAPER_SCENES) == sorted(PAPER_START)


@pytest.mark.parametrize("path", PAPER_SCENES, ids=[p.stem for p in PAPER_SCENES])
def test_paper_scene_runs_two_frames_in_preview(path, tmp_path):
    full = load_scene(path)
    scene = full.preview()
    assert all(b.resolution == max(2.0, f.resolution - 1)
               for b, f in zip(scene.bodies, full.bodies, strict=True))
    sim = Simulation(scene)
    out = sim.run(out_dir=tmp_path / "run", frames=2)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["frames_written"] == 3
    last = json.loads((out / "stats.jsonl").read_text().splitlines()[-1])
    assert last["frame"] == 2 and np.isfinite(last["total"])
    assert np.isfinite(sim.nodes.position).all()


@pytest.mark.parametrize("path", PAPER_SCENES, ids=[p.stem for p in PAPER_SCENES])
def test_paper_scene_has_the_papers_size(path):
    """Full resolution: nodes within 30% of the paper's start count (octree levels come in
    steps: a bar's thickness is a whole number of cells), surfels as the paper."""
    scene = load_scene(path)
    nodes_paper, surfels_paper = PAPER_START[path.stem]
    body = scene.bodies[0]
    spec, resolution = _shape_spec(body, scene.base_dir)
    nodes = len(sample_volume(make_shape(spec), resolution, np.random.default_rng(0)).position)
    assert abs(nodes / nodes_paper - 1.0) < 0.3, nodes
    assert sum(b.surfels for b in scene.bodies) == surfels_paper


def test_sculpture_stand_in_when_the_mesh_is_missing(tmp_path, caplog):
    """Without ../shared/data/meshes/ the Fig. 1 scene samples its procedural stand-in, with a
    warning, at about the paper's node count."""
    text = (ROOT / "scenes" / "paper" / "fig01_sculpture.toml").read_text(encoding="utf-8")
    moved = tmp_path / "fig01.toml"
    moved.write_text(text, encoding="utf-8")  # the relative mesh path now points nowhere
    scene = load_scene(moved)
    spec, resolution = _shape_spec(scene.bodies[0], scene.base_dir)
    assert spec.kind == "pierced_cube"
    with caplog.at_level(logging.WARNING, logger="phyxel.builder"):
        sim = Simulation(scene.preview())
    assert "fallback" in caplog.text
    assert sim.nodes.count > 100
    nodes = len(sample_volume(make_shape(spec), resolution, np.random.default_rng(0)).position)
    assert abs(nodes / PAPER_START["fig01_sculpture"][0] - 1.0) < 0.3, nodes
