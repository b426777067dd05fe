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


def _pulled_bar(painted: dict, size=(0.36, 0.12, 0.12), surfels: int = 4000) -> Scene:
    """A bar pulled along x by its ends; only the painted curve can break."""
    return Scene.from_dict({
        "name": "pulled_bar",
        "simulation": {"frames": 10, "fps": 100, "gravity": [0, 0, 0], "crack_samples": 0},
        "materials": {"glass": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3,
                                "damping": 0.002, "crack_speed": 10.0}},
        "bodies": [{"name": "bar", "material": "glass",
                    "shape": {"kind": "box", "size": list(size)},
                    "resolution": 5, "surfels": surfels,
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


TILES = [(0, -0.04), (0, 0.04), (2, -0.04), (2, 0.04)]
"""A painted network: four planes (axis x or z, offset), cutting a slab into 3 × 3 tiles."""


def _tiled_slab() -> Scene:
    """A slab whose material never breaks, with the painted network TILES, blown apart
    from its centre (scenes/painted_tiles.toml: the blast after two frames on the ground)."""
    return Scene.from_dict({
        "name": "tiles",
        "simulation": {"frames": 5, "fps": 60, "crack_samples": 0},
        "materials": {"stone": {"density": 2000.0, "young": 1.0e6, "poisson": 0.25,
                                "damping": 0.0005}},
        "bodies": [{"name": "slab", "material": "stone",
                    "shape": {"kind": "box", "size": [0.24, 0.05, 0.24]},
                    "position": [0.0, 0.031, 0.0], "resolution": 4, "surfels": 8000,
                    "painted_cracks": [
                        {"plane": {"point": [c if a == 0 else 0.0, 0.0, c if a == 2 else 0.0],
                                   "normal": [1.0 if a == 0 else 0.0, 0.0,
                                              1.0 if a == 2 else 0.0]},
                         "threshold": 3000.0, "history": 1.0} for a, c in TILES]}],
        "forces": [{"kind": "explosion", "center": [0.0, 0.031, 0.0], "strength": 2.5,
                    "radius": 0.4, "time": 0.035}],
        "obstacles": [{"kind": "plane", "normal": [0.0, 1.0, 0.0], "friction": 0.5}],
    })


@pytest.mark.slow
def test_every_painted_plane_of_a_network_is_cut_whole_across_the_others():
    """Each painted plane is crossed by two others. Once they are cut, its pieces between
    and beyond them must start their own cracks: before, a piece within three support radii
    of a front of another curve, or one support radius of its face, never started one, and
    the middle of a plane stayed whole (70% of it cut)."""
    sim = Simulation(_tiled_slab())
    spacing = float(np.median(sim.nodes.spacing))
    for _ in range(6):
        sim.advance(1.0 / 60)
    vertices = _crack_vertices(sim, 0)
    tree = cKDTree(vertices)
    lo, hi = sim.nodes.rest_position.min(axis=0), sim.nodes.rest_position.max(axis=0)
    s = np.linspace(-0.12 + 0.5 * spacing, 0.12 - 0.5 * spacing, 60)
    y = np.linspace(lo[1], hi[1], 8)  # the nodes' span of the thickness
    S, Y = (g.ravel() for g in np.meshgrid(s, y))
    for axis, offset in TILES:
        grid = np.zeros((len(S), 3))
        grid[:, axis], grid[:, 2 - axis], grid[:, 1] = offset, S, Y
        gap, nearest = tree.query(grid)
        # the painted plane's whole section is cut, by a crack on the plane
        cut = gap < 0.5 * spacing
        assert cut.mean() > 0.95, (axis, offset, cut.mean(), grid[~cut][:5])
        assert np.abs(vertices[nearest[cut], axis] - offset).max() < 0.25 * spacing


THIN = 0.05
"""A thin slab's thickness [m]: four node spacings."""
THIN_ZIGZAG = [[-0.02, THIN / 2, -0.11], [0.02, THIN / 2, -0.055], [-0.02, THIN / 2, 0.0],
               [0.02, THIN / 2, 0.055], [-0.02, THIN / 2, 0.11]]
"""A zig-zag across the whole top of the thin slab: three cracks start on it and meet."""


@pytest.mark.slow
def test_the_fronts_of_a_painted_zigzag_stop_once_it_is_cut_through():
    """The merge churn of Fig. 12: on a thin slab, cracks of one painted zig-zag meet and
    their fronts come to run along themselves (a γ = 1 front keeps its direction, and a
    front cut through the slab lies along it). Such a front cuts nothing, but its nodes
    used to slide on for good, out of the slab and back: its ends split off and merged
    again, and it swept triangles at every step. Once the path is cut through, nothing
    may change any more."""
    sim = Simulation(_pulled_bar({"points": THIN_ZIGZAG}, (0.36, THIN, 0.24), 6000))
    w = sim._world
    spacing = float(sim.nodes.spacing.mean())
    for _ in range(180):
        sim.step()
    events = dict(w.fracture_events.as_dict())
    triangles = sum(len(s.triangles) for s in w.crack_surfaces)
    vertices = _crack_vertices(sim, 0)
    corners = np.array(THIN_ZIGZAG)[:, [0, 2]]
    s = np.linspace(0.0, 1.0, 80)
    path = np.concatenate([a + s[:, None] * (b - a) for a, b in zip(corners[:-1], corners[1:],
                                                                  strict=True)])
    path = path[np.abs(path[:, 1]) < 0.12 - spacing]
    tree = cKDTree(vertices)
    for y in np.linspace(-THIN / 2 + 0.002, THIN / 2 - 0.002, 5):  # cut through, edge to edge
        gap, _ = tree.query(np.column_stack([path[:, 0], np.full(len(path), y), path[:, 1]]))
        assert (gap < 0.5 * spacing).all(), (y, gap.max())
    assert events["merges"] <= 8, events  # the cracks meet: a few merges, not one a step
    for _ in range(120):
        sim.step()
    assert w.fracture_events.as_dict() == events
    assert sum(len(s.triangles) for s in w.crack_surfaces) == triangles
