"""A painted crack follows its curve (``phyxel.fracture.painted_guide``; Pauly et al. 2005,
§5 "Control"): the crack surface is compared with the painted geometry."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from phyxel import Simulation
from phyxel.scene import Scene

ZIGZAG = [[-0.02, 0.06, -0.07], [0.02, 0.06, -0.035], [-0.02, 0.06, 0.0],
          [0.02, 0.06, 0.035], [-0.02, 0.06, 0.07]]
"""A zig-zag across the top of the bar, corners of 97°, segments 0.053 m (4 node spacings)."""


def _pulled_bar(painted: dict) -> Scene:
    """A bar pulled along x by its ends; only the painted curve can break."""
    return Scene.from_dict({
        "name": "pulled_bar",
        "simulation": {"frames": 10, "fps": 100, "gravity": [0, 0, 0], "crack_samples": 0},
        "materials": {"glass": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3,
                                "damping": 0.002, "crack_speed": 10.0}},
        "bodies": [{"name": "bar", "material": "glass",
                    "shape": {"kind": "box", "size": [0.36, 0.12, 0.12]},
                    "resolution": 5, "surfels": 4000,
                    "painted_cracks": [{"threshold": 1000.0, "history": 1.0, **painted}]}],
        "constraints": [
            {"kind": "moving", "body": "bar", "velocity": [-0.3, 0, 0],
             "region": {"min": [-0.3, -0.2, -0.2], "max": [-0.13, 0.2, 0.2]}},
            {"kind": "moving", "body": "bar", "velocity": [0.3, 0, 0],
             "region": {"min": [0.13, -0.2, -0.2], "max": [0.3, 0.2, 0.2]}},
        ],
    })


def _polyline_distance(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    best = np.full(len(points), np.inf)
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        ab = b - a
        t = np.clip((points - a) @ ab / (ab @ ab), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * ab), axis=1))
    return best


def _crack_vertices(sim, steps: int) -> np.ndarray:
    for _ in range(steps):
        sim.step()
    w = sim._world
    tris = [s.triangles.reshape(-1, 3) for s in w.crack_surfaces if len(s.triangles)]
    assert tris, "no crack started"
    return np.concatenate(tris)


@pytest.mark.slow
def test_a_geometric_crack_follows_a_painted_zigzag_round_its_corners():
    sim = Simulation(_pulled_bar({"points": ZIGZAG}))
    spacing = float(sim.nodes.spacing.mean())
    vertices = _crack_vertices(sim, 330)
    corners = np.array(ZIGZAG)[:, [0, 2]]
    top = vertices[vertices[:, 1] > 0.06 - spacing][:, [0, 2]]
    # on the top face, the crack is the painted zig-zag (a straight γ = 1 crack from one
    # segment runs on past the corner: up to 0.03 m, 2.3 spacings, off it at the bar's side)
    assert _polyline_distance(top, corners).max() < 0.6 * spacing
    # and it has run along it, round a corner: the painted points with the crack near
    s = np.linspace(0.0, 1.0, 60)
    path = np.concatenate([a + s[:, None] * (b - a) for a, b in zip(corners[:-1], corners[1:],
                                                                  strict=True)])
    segment = np.repeat(np.arange(len(corners) - 1), len(s))
    inside = np.abs(path[:, 1]) < 0.06 - spacing
    gap, _ = cKDTree(top).query(path[inside])
    reached = gap < 0.5 * spacing
    assert reached.mean() > 0.4, reached.mean()
    assert len(np.unique(segment[inside][reached])) >= 2
    # and it cut through the bar: to the bottom face, below the painted path
    bottom = vertices[vertices[:, 1] < -0.06 + spacing][:, [0, 2]]
    assert len(bottom) and _polyline_distance(bottom, corners).max() < spacing
