"""The rules that decide where cracks start and whether fronts grow (Pauly et al. 2005, §3.2),
checked on prescribed stress fields with closed-form answers: the pure shear of a twisted
bar's faces (Fig. 11)."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel import Simulation
from phyxel.fracture import stage
from phyxel.fracture.initiation import find_sites
from phyxel.scene import Scene

THRESHOLD = 6000.0


def _block(notch=None, size=(0.36, 0.12, 0.12)) -> Simulation:
    scene = {
        "name": "block",
        "simulation": {"frames": 1, "fps": 100, "gravity": [0, 0, 0], "crack_samples": 0},
        "materials": {"glass": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3,
                                "fracture_threshold": THRESHOLD}},
        "bodies": [{"name": "bar", "material": "glass",
                    "shape": {"kind": "box", "size": list(size)},
                    "resolution": 5, "surfels": 3000}],
    }
    if notch is not None:
        scene["notches"] = [{"body": "bar", **notch}]
    return Simulation(Scene.from_dict(scene))


def _voigt(tensor: np.ndarray) -> np.ndarray:
    """(…, 3, 3) → (…, 6) in the order xx yy zz yz xz xy."""
    t = np.asarray(tensor, float)
    return np.stack([t[..., 0, 0], t[..., 1, 1], t[..., 2, 2], t[..., 1, 2], t[..., 0, 2],
                     t[..., 0, 1]], axis=-1)


def _prescribe(sim: Simulation, stress: np.ndarray) -> None:
    sim._world.buffers.stress[:] = stress


def test_a_crack_in_pure_shear_starts_and_grows_at_45_degrees_to_the_shear():
    """The faces of a twisted bar are in pure shear τ (σ_xy = τ): the largest principal
    stress is τ along (1, 1, 0)/√2, so a crack starts in the plane of that normal, 45° to
    the bar's axis (a helical crack), and grows in that plane (d = α λ v × t ⊥ v) while the
    stress stays above the threshold: every triangle it sweeps has that normal, and its
    surface grows at every update."""
    sim = _block()
    tau = 2.5 * THRESHOLD
    shear = np.zeros((3, 3))
    shear[0, 1] = shear[1, 0] = tau
    _prescribe(sim, _voigt(shear))
    w = sim._world
    sites = find_sites(w, np.random.default_rng(0), 0)
    assert sites
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    for site in sites:
        assert abs(site.normal @ axis) > np.cos(np.radians(0.5))
        assert site.stress == pytest.approx(tau, rel=1e-9)
    areas = []
    for _ in range(6):
        stage.fracture_stage(w, sim.model.time_step)
        areas.append(sum(_area(s.triangles) for s in w.crack_surfaces))
    assert w.fracture_events.initiated >= 1
    assert np.all(np.diff(areas) > 0), areas  # the fronts never arrest
    # every crack node moves in the 45° plane: d ∝ v × t ⊥ v, to round-off
    moving = [f for f in w.fronts if f.active.any()]
    assert moving
    d = np.concatenate([f.direction[f.active] for f in moving])
    assert (np.abs(d @ axis) <= 1e-9 * np.linalg.norm(d, axis=1)).all()
    # and so the swept surface lies in it, inside the body, where no node was projected
    # onto the boundary (off the plane by up to a snapping distance); spline-resampled
    # nodes next to such projected ones tilt a few triangles, so the test is area-weighted
    geometry = sim.model.bodies[0]
    snap = float(sim.model.crack_spacing[0])
    tri = np.concatenate([s.triangles for s in w.crack_surfaces])
    inside = (geometry.signed_distance(tri.reshape(-1, 3)).reshape(-1, 3) < -snap).all(axis=1)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    keep = inside & (area > 1e-14)
    assert area[keep].sum() > 0.2 * area.sum()  # a good part of it, not a few slivers
    cosine = np.abs(n[keep] @ axis) / (2 * area[keep])
    flat = area[keep][cosine > np.cos(np.radians(2.0))].sum() / area[keep].sum()
    assert flat > 0.8, flat


def _area(triangles: np.ndarray) -> float:
    if len(triangles) == 0:
        return 0.0
    n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    return 0.5 * float(np.linalg.norm(n, axis=1).sum())
