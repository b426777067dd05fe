"""Every shipped scene runs two frames and writes a complete run directory (STYLE.md §11:
examples as tests)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from phyxel import Simulation, load_scene
from phyxel.io.ply import read_surfels

ROOT = Path(__file__).resolve().parents[1]
SCENES = sorted(p for p in (ROOT / "scenes").glob("**/*.toml") if "paper" not in p.parts)
"""The paper's scenes run in preview instead (tests/test_paper_scenes.py)."""
MESHES = ROOT.parent / "shared" / "data" / "meshes"


def _needs_shared(path: Path) -> bool:
    return "shared/data/meshes" in path.read_text(encoding="utf-8")


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_shipped_scene_runs_two_frames(path, tmp_path):
    if _needs_shared(path) and not MESHES.is_dir():
        pytest.skip(f"{path.name} uses the shared test meshes, absent at {MESHES}")
    sim = Simulation(load_scene(path))
    out = sim.run(out_dir=tmp_path / "run", frames=2)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["frames_written"] == 3
    lines = (out / "stats.jsonl").read_text().splitlines()
    assert [json.loads(line)["frame"] for line in lines] == [0, 1, 2]
    surfels = read_surfels(out / "frames" / "surfels_0002.ply")
    assert len(surfels["radius"]) == sim.surfels.count
    assert np.isfinite(surfels["position"]).all()
    cracks = json.loads((out / "frames" / "cracks_0002.json").read_text())
    assert cracks["frame"] == 2 and isinstance(cracks["fronts"], list)
    nodes = np.load(out / "frames" / "nodes_0002.npz")
    assert nodes["position"].shape == (sim.nodes.count, 3)
    checkpoint = np.load(out / "checkpoint.npz")
    assert float(checkpoint["time"]) == sim.time
    np.testing.assert_array_equal(checkpoint["nodes_displacement"], sim.nodes.displacement)


def test_default_demo_needs_no_external_file():
    text = (ROOT / "scenes" / "demo.toml").read_text(encoding="utf-8")
    assert 'kind = "mesh"' not in text
